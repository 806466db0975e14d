//! A tour: one navigator walks `--worlds` worlds of a family one after another, in a season
//! the classifier was not trained on, its memories of odom reset between worlds and its
//! experience kept. Run with the classifier adapting to what its legs met (`on`), without
//! (`off`), and in the season it was trained in (`trained`: the accuracy to reach), on the
//! same worlds; prints the classifier's closed-loop accuracy and macro F1 and VERN's success
//! (both rules) and freezing per block of worlds.
//!
//! ```sh
//! cargo run --release -p vern-eval --example tour -- --seed 100
//! ```
//!
//! Writes into `--out` [`out/tour`]: `tour.jsonl` (a record a world and mode), `tour.json`
//! (the run and the blocks), `tour.png` (accuracy per block, a line a mode) and `adapted/`
//! (the classifier adapted to the `on` tour's last experience, as `vern-classify` and
//! `Navigator::with_weights` load it).
//!
//! Flags: `--family NAME` [mixed]; `--worlds N` [30]; `--block N` [5]; `--seed S` [20030,
//! the published tour's first world in the report range; development runs take seeds below
//! 10000]; `--season NAME` [autumn]; `--modes a,b` [trained,off,on]; `--weights DIR`;
//! `--device DEVICE` [cpu]; `--time-limit S` [90]; `--drag-above SHARE`, `--per-class N`
//! [the experience's defaults]; `--margin D` [the classifier's experience margin];
//! `--from FILE`: run nothing, print the tables and draw the plot again from a `tour.jsonl`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::Parser;
use rayon::prelude::*;
use vern_classify::{DeviceChoice, VegetationClassifier};
use vern_eval::cli;
use vern_eval::eval::{EvalConfig, WorldFamily};
use vern_eval::progress::ProgressBar;
use vern_eval::tour::{TourBlock, TourConfig, TourMode, TourWorld, blocks, run_tour, tour_plot};

/// One navigator walks world after world in a season its classifier was not trained on,
/// adapting to what its legs met or not; prints accuracy, success and freezing per block.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The family of generated worlds.
    #[arg(long, value_name = "NAME", default_value = "mixed")]
    family: WorldFamily,
    /// Worlds in the tour: worlds S, S+1, ... of --seed S.
    #[arg(long, value_name = "N", default_value_t = 30,
          value_parser = clap::value_parser!(u64).range(1..=10_000))]
    worlds: u64,
    /// Worlds a block of the tables and the plot.
    #[arg(long, value_name = "N", default_value_t = 5,
          value_parser = clap::value_parser!(u64).range(1..=10_000))]
    block: u64,
    /// The first world's seed (20000-20099: the tours' block of the report range, 20030 the
    /// published tour's first world; below 10000: development).
    #[arg(long, value_name = "S", default_value_t = 20_030)]
    seed: u64,
    /// The tour's season (summer, autumn); the committed classifier was trained in summer.
    #[arg(long, value_name = "SEASON", default_value = "autumn")]
    season: vern_sim::Season,
    /// Which tours: trained (the trained season, no adaptation), off (no adaptation), on
    /// (adaptation).
    #[arg(
        long,
        value_name = "MODE",
        value_delimiter = ',',
        default_value = "trained,off,on"
    )]
    modes: Vec<TourMode>,
    /// The classifier folder.
    #[arg(long, value_name = "DIR", default_value = vern_eval::DEFAULT_WEIGHTS)]
    weights: PathBuf,
    /// Where the network runs: cpu, cuda or cuda:N.
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// A trial that has not reached the goal after this long ends, s.
    #[arg(long, value_name = "S", default_value_t = 90.0)]
    time_limit: f64,
    /// The experience's threshold of resistance: grass that took more than this share of the
    /// commanded speed a metre of its height is dense [default: ExperienceConfig's].
    #[arg(long, value_name = "SHARE")]
    drag_above: Option<f64>,
    /// How much farther an experienced reference counts than its distance [default: the
    /// classifier's].
    #[arg(long, value_name = "D")]
    margin: Option<f32>,
    /// Experienced tiles kept a class to classify by (as many again held out) [default:
    /// ExperienceConfig's].
    #[arg(long, value_name = "N")]
    per_class: Option<usize>,
    /// Run nothing: print the tables and draw the plot again from this `tour.jsonl`.
    #[arg(long, value_name = "FILE")]
    from: Option<PathBuf>,
    /// Where the records, the plot and the adapted classifier go.
    #[arg(long, value_name = "DIR", default_value = "out/tour")]
    out: PathBuf,
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    if (30_000..).contains(&args.seed.saturating_add(args.worlds)) {
        return Err("seeds from 30000 are reserved: the tour stops below them".into());
    }
    if let Some(from) = &args.from {
        std::fs::create_dir_all(&args.out)?;
        return replot(&args, from);
    }
    let mut classifier = VegetationClassifier::load(&args.weights, &args.device.open()?)?;
    if let Some(m) = args.margin {
        classifier.set_experience_margin(m)?;
    }
    let cfg = TourConfig {
        family: args.family,
        eval: EvalConfig {
            trials: args.worlds as usize,
            seed: args.seed,
            time_limit: args.time_limit,
            ..EvalConfig::default()
        },
        season: args.season,
        ..TourConfig::default()
    };
    let mut cfg = cfg;
    if let Some(d) = args.drag_above {
        cfg.experience.drag_above = d;
    }
    if let Some(n) = args.per_class {
        cfg.experience.per_class = n;
    }
    let mut modes = args.modes.clone();
    modes.dedup();
    std::fs::create_dir_all(&args.out)?;
    let bar = Mutex::new(ProgressBar::new(
        "worlds",
        modes.len() * args.worlds as usize,
    ));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let tours: Vec<_> = modes
        .par_iter()
        .map(|&mode| {
            run_tour(mode, &cfg, &classifier, &mut |_| {
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if let Ok(mut b) = bar.lock() {
                    b.set(n, &mut std::io::stderr());
                }
            })
        })
        .collect::<Result<_, _>>()?;
    let mut records = String::new();
    let mut all_blocks: Vec<TourBlock> = Vec::new();
    for (worlds, _) in &tours {
        for w in worlds {
            records.push_str(&w.to_json().to_string());
            records.push('\n');
        }
        all_blocks.extend(blocks(worlds, args.block as usize));
    }
    std::fs::write(args.out.join("tour.jsonl"), records)?;
    print_table(&all_blocks);
    print_totals(tours.iter().map(|(w, _)| w.as_slice()));
    if let Some((worlds, nav)) = modes
        .iter()
        .position(|&m| m == TourMode::On)
        .map(|i| &tours[i])
    {
        print_experience(worlds);
        if let Some(e) = nav.experience() {
            let mut adapted = classifier.clone();
            let (refs, held) = e.selection();
            let summary = adapted.adapt(&refs, &held)?;
            adapted.save(args.out.join("adapted"))?;
            println!(
                "adapted classifier: {} references of its own, {:?} experienced (sparse, dense, bush, tree), {} held out -> {}",
                summary.original_references,
                summary.experienced,
                summary.held_out,
                args.out.join("adapted").display()
            );
        }
    }
    let title = format!(
        "{} worlds of {} in {} (seeds {}-{}), blocks of {}",
        args.worlds,
        args.family.name(),
        args.season,
        args.seed,
        args.seed + args.worlds - 1,
        args.block
    );
    tour_plot(&all_blocks, &title).save(args.out.join("tour.png"))?;
    let summary = serde_json::json!({
        "run": {
            "command": std::env::args().collect::<Vec<String>>(),
            "family": args.family.name(),
            "worlds": args.worlds,
            "seed": args.seed,
            "season": args.season.to_string(),
            "trained_season": cfg.trained.to_string(),
            "block": args.block,
            "time_limit": args.time_limit,
            "weights": args.weights.display().to_string(),
            "weights_sha256": vern_eval::eval::file_sha256(&args.weights.join("classifier.safetensors")).ok(),
            "experience": format!("{:?}", cfg.experience),
        },
        "blocks": all_blocks.iter().map(TourBlock::to_json).collect::<Vec<_>>(),
    });
    std::fs::write(
        args.out.join("tour.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    println!(
        "wrote {0}/tour.jsonl, {0}/tour.json and {0}/tour.png",
        args.out.display()
    );
    Ok(())
}

/// The tables and the plot again from a `tour.jsonl`, running nothing.
fn replot(args: &Args, from: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(from)?;
    let mut by_mode: Vec<Vec<TourWorld>> = vec![Vec::new(); TourMode::ALL.len()];
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| format!("{}:{}: {e}", from.display(), n + 1))?;
        let w =
            TourWorld::from_json(&v).map_err(|e| format!("{}:{}: {e}", from.display(), n + 1))?;
        let k = TourMode::ALL.iter().position(|&m| m == w.mode).unwrap_or(0);
        by_mode[k].push(w);
    }
    let mut all_blocks = Vec::new();
    for worlds in by_mode.iter_mut() {
        worlds.sort_by_key(|w| w.index);
        all_blocks.extend(blocks(worlds, args.block as usize));
    }
    print_table(&all_blocks);
    print_totals(by_mode.iter().map(Vec::as_slice));
    if let Some(on) = by_mode
        .iter()
        .find(|w| w.first().is_some_and(|w| w.mode == TourMode::On))
    {
        print_experience(on);
    }
    let seeds: Vec<u64> = by_mode
        .iter()
        .flatten()
        .map(|w| w.result.world_seed)
        .collect();
    let (lo, hi) = (
        seeds.iter().min().copied().unwrap_or(0),
        seeds.iter().max().copied().unwrap_or(0),
    );
    let worlds = by_mode.iter().map(Vec::len).max().unwrap_or(0);
    let title = format!(
        "{worlds} worlds of {} in {} (seeds {lo}-{hi}), blocks of {}",
        args.family.name(),
        args.season,
        args.block
    );
    tour_plot(&all_blocks, &title).save(args.out.join("tour.png"))?;
    println!("wrote {}/tour.png", args.out.display());
    Ok(())
}

/// Each mode over the whole tour: accuracy, grass called a solid and solids called grass, and
/// success and freezing by the paper's rule.
fn print_totals<'a>(tours: impl Iterator<Item = &'a [TourWorld]>) {
    println!(
        "| mode | worlds | accuracy | grass called bush or tree | bush or tree called grass | paper: success | paper: freezing |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for worlds in tours {
        let Some(first) = worlds.first() else {
            continue;
        };
        let b = &blocks(worlds, worlds.len())[0];
        let c = b.metrics.confusion;
        let cross = |rows: [usize; 2], cols: [usize; 2]| -> (usize, usize) {
            let n: usize = rows.iter().map(|&r| c[r].iter().sum::<usize>()).sum();
            let k: usize = rows
                .iter()
                .map(|&r| cols.iter().map(|&j| c[r][j]).sum::<usize>())
                .sum();
            (k, n)
        };
        let ((g, gn), (s, sn)) = (cross([0, 1], [2, 3]), cross([2, 3], [0, 1]));
        println!(
            "| {} | {} | {:.3} | {g}/{gn} | {s}/{sn} | {}/{} | {}/{} |",
            first.mode.id(),
            b.trials,
            b.metrics.accuracy,
            b.paper_success,
            b.trials,
            b.paper_freezing,
            b.trials
        );
    }
}

fn print_table(blocks: &[TourBlock]) {
    println!(
        "| mode | worlds | accuracy | macro F1 | paper: success | ours: success | paper: freezing | ours: froze | legs' labels right |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for b in blocks {
        println!(
            "| {} | {}-{} | {:.3} | {:.3} | {}/{} | {}/{} | {}/{} | {}/{} | {} |",
            b.mode.id(),
            b.worlds.0 + 1,
            b.worlds.1 + 1,
            b.metrics.accuracy,
            b.metrics.macro_f1,
            b.paper_success,
            b.trials,
            b.success,
            b.trials,
            b.paper_freezing,
            b.trials,
            b.froze,
            b.trials,
            b.legs_accuracy()
                .map_or("-".to_owned(), |a| format!("{a:.2}")),
        );
    }
}

/// The legs' labels against the label rule over the whole `on` tour.
fn print_experience(worlds: &[TourWorld]) {
    let mut legs = [[0usize; 4]; 4];
    let mut unscored = 0;
    for w in worlds {
        for (row, add) in legs.iter_mut().zip(&w.legs) {
            for (v, a) in row.iter_mut().zip(add) {
                *v += a;
            }
        }
        unscored += w.legs_unscored;
    }
    println!(
        "the legs' labels against the label rule (predicted: the legs' class), {unscored} tiles the rule gives no class:"
    );
    print!("{}", vern_classify::Metrics::from_confusion(legs));
    if let Some(s) = worlds.last().and_then(|w| w.experience) {
        println!(
            "experience: {} tiles seen, {} never reached, {} crossed too slowly to judge, {} crossed freely but called dense, {} crossed beside a solid, {} bumps that labelled nothing, {} adaptations ({} refused)",
            s.seen,
            s.unreached,
            s.unjudged,
            s.ambiguous,
            s.beside_solids,
            s.bumps_unused,
            s.adaptations,
            s.adapt_failures
        );
    }
}
