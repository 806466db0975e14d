//! Audits the lethal cells of the navigator's cost map against the world's truth: for each
//! source (the lidar's vertical-surface and continuous-surface detectors, bumps, the
//! recovery's unsafe spots, and the vegetation cost map itself, `C_low` as clear() leaves it,
//! by the class the memory holds of the cell), how many of its cells lie on a solid (a trunk,
//! bush or person, within two cells of its footprint), in grass, or on bare ground.
//!
//! Two counts a source:
//! - the distinct cells it made lethal within `--near` of the robot, over each trial (a
//!   detector's precision: how often what it calls solid is solid);
//! - the lethal cells within `--near` on the cycles the planner stood (commanded under 0.05
//!   m/s, no recovery running), summed over those cycles: what held the robot where it stood.
//!
//! ```sh
//! cargo run --release -p vern-eval --example solid_audit -- --worlds 20
//! ```
//!
//! Flags: `--family paper|mixed|occluded` (repeatable; default all three), `--seed S`
//! (default: development seeds, below the report seeds), `--worlds N` [20], `--method ID`
//! [vern], `--weights DIR`, `--near M` [1.5], `--out DIR` [`out/solid_audit`] (where
//! `audit.json` goes).

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use rayon::prelude::*;
use vern_classify::{DeviceChoice, VegetationClassifier};
use vern_core::{Costmap, Grid, Odom, Point2, Pose2, Twist2, VegetationClass};
use vern_costmap::{UnsafeSpot, draw_unsafe_spots};
use vern_eval::cli;
use vern_eval::eval::{EvalConfig, Method, Target, TrialCycle, WorldFamily, run_trial_observed};
use vern_eval::progress::ProgressBar;
use vern_nav::Status;
use vern_sim::World;

/// Audits the cost map's lethal cells by source against the world's truth.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// A family of worlds (paper, mixed, occluded); repeatable [default: all three].
    #[arg(long, value_name = "NAME")]
    family: Vec<WorldFamily>,
    /// The first world's seed; worlds S, S+1, ... (below 10000: development seeds).
    #[arg(long, value_name = "S", default_value_t = 9000)]
    seed: u64,
    /// Worlds a family.
    #[arg(long, value_name = "N", default_value_t = 20,
          value_parser = clap::value_parser!(u64).range(1..))]
    worlds: u64,
    /// The method, by id.
    #[arg(long, value_name = "ID", default_value = "vern")]
    method: Method,
    /// The classifier folder [default: the committed weights/vern-small].
    #[arg(long, value_name = "DIR")]
    weights: Option<PathBuf>,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// Cells within this distance of the robot's centre are audited, m.
    #[arg(long, value_name = "M", default_value_t = 1.5, value_parser = cli::parse_positive)]
    near: f64,
    /// Where audit.json goes.
    #[arg(long, value_name = "DIR", default_value = "out/solid_audit")]
    out: PathBuf,
}

/// Where a lethal cell came from, in the order a cell is attributed (the first that covers it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Source {
    Bump,
    Recovery,
    Vertical,
    Continuous,
    /// `C_VA` where the class memory holds bush or tree.
    MapSolidClass,
    /// `C_VA` where it holds a grass class (the height rule or a confident grass tile kept it).
    MapGrassClass,
    /// `C_VA` where no tile has classified the cell: `C_low` as the lidar gave it.
    MapUnclassified,
}

impl Source {
    const ALL: [Source; 7] = [
        Source::Bump,
        Source::Recovery,
        Source::Vertical,
        Source::Continuous,
        Source::MapSolidClass,
        Source::MapGrassClass,
        Source::MapUnclassified,
    ];

    fn name(self) -> &'static str {
        match self {
            Source::Bump => "bump memory",
            Source::Recovery => "recovery's unsafe spots",
            Source::Vertical => "vertical-surface detector",
            Source::Continuous => "continuous-surface detector",
            Source::MapSolidClass => "cost map, cell classed bush or tree",
            Source::MapGrassClass => "cost map, cell classed grass",
            Source::MapUnclassified => "cost map, cell never classified",
        }
    }

    fn id(self) -> &'static str {
        match self {
            Source::Bump => "bump",
            Source::Recovery => "recovery",
            Source::Vertical => "vertical",
            Source::Continuous => "continuous",
            Source::MapSolidClass => "map_solid_class",
            Source::MapGrassClass => "map_grass_class",
            Source::MapUnclassified => "map_unclassified",
        }
    }
}

/// What the world has at a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Truth {
    Solid,
    Grass,
    Ground,
}

/// A cell lies on a solid when it is within this of the solid's footprint, m: two 5 cm cells,
/// the error of a return's cell and of the disc drawn around it.
const ON_SOLID: f64 = 0.1;

/// Commanded planar speed below which the planner stood, m/s.
const STOOD: f64 = 0.05;

fn truth(world: &World, x: f64, y: f64) -> Truth {
    if world
        .nearest_solid(x, y)
        .is_some_and(|(_, gap)| gap <= ON_SOLID)
    {
        Truth::Solid
    } else if world.grass_at(x, y).is_some() {
        Truth::Grass
    } else {
        Truth::Ground
    }
}

/// Counts by truth: solid, grass, ground.
#[derive(Clone, Copy, Debug, Default)]
struct Counts([u64; 3]);

impl Counts {
    fn add(&mut self, t: Truth) {
        self.0[t as usize] += 1;
    }
    fn merge(&mut self, o: &Counts) {
        for i in 0..3 {
            self.0[i] += o.0[i];
        }
    }
    fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    fn pct(&self, t: Truth) -> f64 {
        let n = self.total();
        if n == 0 {
            0.0
        } else {
            100.0 * self.0[t as usize] as f64 / n as f64
        }
    }
    fn json(&self) -> serde_json::Value {
        serde_json::json!({"solid": self.0[0], "grass": self.0[1], "ground": self.0[2]})
    }
}

/// One family's audit.
#[derive(Clone, Debug, Default)]
struct Audit {
    trials: usize,
    stood_cycles: u64,
    cycles: u64,
    distinct: HashMap<Source, Counts>,
    when_stood: HashMap<Source, Counts>,
}

impl Audit {
    fn merge(&mut self, o: &Audit) {
        self.trials += o.trials;
        self.stood_cycles += o.stood_cycles;
        self.cycles += o.cycles;
        for (s, c) in &o.distinct {
            self.distinct.entry(*s).or_default().merge(c);
        }
        for (s, c) in &o.when_stood {
            self.when_stood.entry(*s).or_default().merge(c);
        }
    }
}

/// Draws `spots` (odom) as the navigator draws them ([`draw_unsafe_spots`]) into `scratch`,
/// and marks the cells they cover on `mask` (a source a cell), keeping a source already there.
fn mark(
    mask: &mut [Option<Source>],
    scratch: &mut Grid<f32>,
    pose: Pose2<Odom>,
    spots: &[UnsafeSpot],
    source: Source,
) {
    scratch.data_mut().fill(0.0);
    draw_unsafe_spots(scratch, pose, spots);
    for (m, v) in mask.iter_mut().zip(scratch.data()) {
        if m.is_none() && v.is_infinite() {
            *m = Some(source);
        }
    }
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let families = if args.family.is_empty() {
        WorldFamily::ALL.to_vec()
    } else {
        args.family.clone()
    };
    let weights = args
        .weights
        .clone()
        .unwrap_or_else(|| PathBuf::from(vern_eval::DEFAULT_WEIGHTS));
    let classifier = if args.method.uses_classifier() {
        Some(VegetationClassifier::load(&weights, &args.device.open()?)?)
    } else {
        None
    };
    let cfg = EvalConfig {
        seed: args.seed,
        ..EvalConfig::default()
    };
    let jobs: Vec<(WorldFamily, usize)> = families
        .iter()
        .flat_map(|&f| (0..args.worlds as usize).map(move |k| (f, k)))
        .collect();
    let bar = std::sync::Mutex::new(ProgressBar::new("trials", jobs.len()));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let audits: Vec<(WorldFamily, Result<Audit, String>)> = jobs
        .par_iter()
        .map(|&(family, k)| {
            let r = audit_trial(family, k, &args, &cfg, classifier.as_ref());
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Ok(mut b) = bar.lock() {
                b.set(n, &mut std::io::stderr());
            }
            (family, r)
        })
        .collect();
    let mut by_family: Vec<(WorldFamily, Audit)> =
        families.iter().map(|&f| (f, Audit::default())).collect();
    for (family, r) in audits {
        let a = r?;
        if let Some((_, total)) = by_family.iter_mut().find(|(f, _)| *f == family) {
            total.merge(&a);
        }
    }
    let last = args.seed + args.worlds - 1;
    println!(
        "{} on worlds {}-{} ({} seeds), cells within {} m of the robot; a cell on a solid lies \
         within {ON_SOLID} m of a trunk's, bush's or person's footprint\n",
        args.method.id(),
        args.seed,
        last,
        if last < 10_000 {
            "development"
        } else if args.seed >= 10_000 {
            "report"
        } else {
            "development and report"
        },
        args.near
    );
    let mut json = serde_json::Map::new();
    for (family, a) in &by_family {
        println!(
            "## {} ({} trials, {} cycles, the planner stood in {})\n",
            family.name(),
            a.trials,
            a.cycles,
            a.stood_cycles
        );
        println!(
            "| source | distinct cells | on a solid % | in grass % | on ground % | cells when \
             it stood | on a solid % | in grass % |"
        );
        println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
        let mut fam = serde_json::Map::new();
        for s in Source::ALL {
            let d = a.distinct.get(&s).copied().unwrap_or_default();
            let w = a.when_stood.get(&s).copied().unwrap_or_default();
            println!(
                "| {} | {} | {:.0} | {:.0} | {:.0} | {} | {:.0} | {:.0} |",
                s.name(),
                d.total(),
                d.pct(Truth::Solid),
                d.pct(Truth::Grass),
                d.pct(Truth::Ground),
                w.total(),
                w.pct(Truth::Solid),
                w.pct(Truth::Grass)
            );
            fam.insert(
                s.id().to_owned(),
                serde_json::json!({"distinct": d.json(), "when_stood": w.json()}),
            );
        }
        println!();
        json.insert(
            family.name().to_owned(),
            serde_json::json!({
                "trials": a.trials,
                "cycles": a.cycles,
                "stood_cycles": a.stood_cycles,
                "sources": fam,
            }),
        );
    }
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join("audit.json");
    let doc = serde_json::json!({
        "method": args.method.id(),
        "first_seed": args.seed,
        "worlds": args.worlds,
        "near": args.near,
        "on_solid": ON_SOLID,
        "families": json,
    });
    std::fs::write(&path, serde_json::to_string_pretty(&doc)?)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn audit_trial(
    family: WorldFamily,
    k: usize,
    args: &Args,
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
) -> Result<Audit, String> {
    let target = Target::Family(family);
    let mut audit = Audit {
        trials: 1,
        ..Audit::default()
    };
    // Distinct cells a source, by their odom cell.
    let mut seen: HashMap<(Source, i64, i64), Truth> = HashMap::new();
    let mut mask: Vec<Option<Source>> = Vec::new();
    let mut spots: Vec<UnsafeSpot> = Vec::new();
    let mut scratch = Grid::new(vern_core::GridGeometry::default(), 0.0f32);
    let near = args.near;
    let mut observe = |c: &TrialCycle<'_>| {
        let nav = c.navigator;
        let map = nav.costmap();
        let g = *map.geometry();
        let lethal = nav.config().vegetation.weights.lethal_threshold();
        let to_world = c.pose.costmap_to_frame();
        let from_costmap = c.odom_pose.costmap_to_frame();
        mask.clear();
        mask.resize(map.data().len(), None);
        if *scratch.geometry() != g {
            scratch = Grid::new(g, 0.0f32);
        }
        let pose = c.odom_pose;
        spots.clear();
        spots.extend(nav.bumped().iter().map(|&(s, _)| s));
        mark(&mut mask, &mut scratch, pose, &spots, Source::Bump);
        let recovery_spots = nav.recovery().map_or(&[][..], |r| r.unsafe_spots());
        mark(
            &mut mask,
            &mut scratch,
            pose,
            recovery_spots,
            Source::Recovery,
        );
        let solids = nav.solids();
        mark(
            &mut mask,
            &mut scratch,
            pose,
            solids.vertical_spots(),
            Source::Vertical,
        );
        mark(
            &mut mask,
            &mut scratch,
            pose,
            solids.surface_spots(),
            Source::Continuous,
        );
        let cmd: Twist2 = c.output.command;
        let stood = !matches!(c.output.status, Status::Recovering(_) | Status::Reached)
            && cmd.vx.hypot(cmd.vy) < STOOD;
        audit.cycles += 1;
        audit.stood_cycles += u64::from(stood);
        let res = g.resolution();
        for (i, &v) in map.data().iter().enumerate() {
            if v.is_nan() || v < lethal {
                continue;
            }
            let Some(p) = g.cell(i).and_then(|cell| g.cell_center(cell)) else {
                continue;
            };
            if p.x.hypot(p.y) > near {
                continue;
            }
            let cp = Point2::<Costmap>::new(p.x, p.y);
            let o = from_costmap.apply(cp);
            let source = mask.get(i).copied().flatten().unwrap_or_else(|| {
                match nav
                    .vegetation()
                    .memory()
                    .and_then(|m| m.lookup(o, c.time))
                    .map(|r| r.class)
                {
                    Some(VegetationClass::Bush | VegetationClass::Tree) => Source::MapSolidClass,
                    Some(_) => Source::MapGrassClass,
                    None => Source::MapUnclassified,
                }
            });
            let w = to_world.apply(cp);
            let t = truth(c.world, w.x, w.y);
            let key = (
                source,
                (o.x / res).floor() as i64,
                (o.y / res).floor() as i64,
            );
            seen.entry(key).or_insert(t);
            if stood {
                audit.when_stood.entry(source).or_default().add(t);
            }
        }
    };
    run_trial_observed(&target, args.method, k, cfg, classifier, &mut observe)
        .map_err(|e| format!("{} world {}: {e}", family.name(), cfg.seed + k as u64))?;
    for ((source, _, _), t) in seen {
        audit.distinct.entry(source).or_default().add(t);
    }
    Ok(audit)
}
