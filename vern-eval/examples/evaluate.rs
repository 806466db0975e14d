//! VERN against the paper's method and DWA on three families of generated worlds, each trial
//! a world never tuned on; or the paper's Table I on its four scenarios.
//!
//! ```sh
//! cargo run --release -p vern-eval --example evaluate
//! cargo run --release -p vern-eval --example evaluate -- --help
//! ```
//!
//! With no flags: the families `paper` (the four scenarios in turn), `mixed` and `occluded`,
//! 20 worlds each from the report seeds 20100-20119 (one trial a world), the methods `dwa`,
//! `vern_paper` and `vern`; under 10 minutes on 2 cores. It prints the table in
//! markdown with both rules side by side (the paper's: success without any contact with a
//! bush, tree or person, freezing as the trials that ended short of the goal, collision as any
//! contact; ours: success with slow bumps allowed, trials that froze at some point, collisions
//! that ended a trial, trials with a bump), each rate with its 95 % Wilson interval; per
//! method the classifier's accuracy
//! and macro F1 on the tiles it labelled, the grass tiles it called bush or tree, the
//! collisions and contacts, `occluded` split by whether a free way exists, and a line for
//! each trial that failed or froze; writes `results.json` (the run: command line, commit,
//! the weights' SHA-256, every method's navigator configuration; then the summaries),
//! `trials.jsonl` (one record a trial, for pairing two runs world by world), `<family>.png` (world 0 from above,
//! each method's path in its colour, its recovery's stretches, where each freeze began, its
//! bumps and its collision, with a title, a legend and a 1 m scale bar) and
//! `trials/<family>_<k>.png` (every world) into `out/evaluate/`.
//!
//! Flags:
//! - `--family NAME` (repeatable or `a,b`) [paper,mixed,occluded]; `--worlds N` [20];
//!   `--seed S` [20100: world k of a family is seed S + k; seeds below 10000 are for
//!   development, 10000-19999 are spent, 20000-29999 are the report range, from 30000
//!   reserved];
//! - `--scenarios 1,2,..`: the paper's scenarios instead, `--trials N` [10] each, trial k of
//!   seed S [1] on world 1000 S + k (the paper's Table I);
//! - `--world FILE` (repeatable): a world file instead, `--trials N` times;
//! - `--methods a,b,..` [dwa,vern_paper,vern]; also `vern_oracle` (VERN with the true tile
//!   classes), the paper's ablations of its own method `paper_no_height` and
//!   `paper_no_recovery` (Table I's "VERN w/o height estimation" and "w/o recovery
//!   behavior"), and ours of VERN-rs `vern_no_height`, `vern_no_recovery` and
//!   `vern_holonomic`;
//! - `--weights DIR` [`weights/vern-small`]: the classifier (`classifier.safetensors` and
//!   `classifier.json`, as `train` writes them);
//! - `--out DIR` [`out/evaluate`], `--json PATH` [`DIR/results.json`];
//! - `--time-limit S` [90];
//! - `--tiles RxC` [2x2]: the tile grid; `--camera WxH` [192x144]: the rendered image;
//! - `--season NAME` [each world's own]: every world seen in `summer` or `autumn`;
//! - `--threads N` [the machine's cores]: trials run in parallel;
//! - `--shard K/N` [1/1]: only the K-th of N disjoint parts of the run (a Slurm job array's
//!   `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`), without pictures;
//!   `--merge A.jsonl --merge B.jsonl ...` then prints and writes the tables of the whole run
//!   from the parts' `trials.jsonl`, running nothing.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::{DeviceChoice, Metrics, VegetationClassifier};
use vern_core::TileGrid;
use vern_eval::cli;
use vern_eval::eval::{
    EvalConfig, Method, Shard, Target, TrialResult, WorldFamily, draw_trial, file_sha256,
    markdown_table, navigator_config_for, parse_trials_jsonl, run_shard, summarise, trials_jsonl,
    wilson,
};
use vern_eval::progress::ProgressBar;

/// The first spent report seed: seeds below it are for development and tuning.
const REPORT_SEED: u64 = 10_000;

/// The first world of the headline table's block of report seeds (20100-20149). The block
/// 20000-20099 holds the tour's worlds, so that no report world is run by two evaluations.
const DEFAULT_SEED: u64 = 20_100;

/// VERN against the paper's method and DWA on generated worlds of three families (or the
/// paper's four scenarios, or world files), one seeded trial a world, in parallel; prints the
/// table with 95 % intervals and writes results.json and pictures.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Which families of generated worlds: paper (the four scenarios in turn), mixed,
    /// occluded (repeatable, or a,b).
    #[arg(
        long,
        value_name = "NAME",
        value_delimiter = ',',
        default_value = "paper,mixed,occluded"
    )]
    family: Vec<WorldFamily>,
    /// Worlds a family, one trial each: worlds S, S+1, ... of --seed.
    #[arg(long, value_name = "N", default_value_t = 20,
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    worlds: u64,
    /// The paper's scenarios (1 to 4) instead of the families, --trials each.
    #[arg(long, value_name = "N,..", value_delimiter = ',',
          value_parser = clap::value_parser!(u8).range(1..=4), conflicts_with = "world")]
    scenarios: Vec<u8>,
    /// A world file to run instead of the families (repeatable), --trials times.
    #[arg(long, value_name = "FILE")]
    world: Vec<PathBuf>,
    /// Trials per method on each scenario or world file (the families run --worlds).
    #[arg(long, value_name = "N", default_value_t = 10,
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    trials: u64,
    /// The first world's seed [default: 20100, the headline table's report block, for the
    /// families; 1 for scenarios and world files, whose trial k runs seed 1000 S + k].
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Which methods, by id.
    #[arg(
        long,
        value_name = "ID,..",
        value_delimiter = ',',
        default_value = "dwa,vern_paper,vern"
    )]
    methods: Vec<Method>,
    /// The classifier folder (classifier.safetensors and classifier.json, as train writes
    /// them) [default: the committed weights/vern-small].
    #[arg(long, value_name = "DIR")]
    weights: Option<PathBuf>,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// Where the pictures (and results.json) go.
    #[arg(long, value_name = "DIR", default_value = "out/evaluate")]
    out: PathBuf,
    /// Where the results go [default: OUT/results.json].
    #[arg(long, value_name = "PATH")]
    json: Option<PathBuf>,
    /// A trial that has not reached the goal after this long ends, s.
    #[arg(long, value_name = "S", default_value = "90", value_parser = cli::parse_seconds)]
    time_limit: f64,
    /// The tile grid the image is cut into, rows x columns.
    #[arg(long, value_name = "RxC", default_value = "2x2", value_parser = cli::parse_tiles)]
    tiles: TileGrid,
    /// The rendered camera image, width x height in pixels.
    #[arg(long, value_name = "WxH", default_value = "192x144", value_parser = cli::parse_pair)]
    camera: (u32, u32),
    /// Show every world in this season (summer, autumn): colours only, the shapes are the
    /// same [default: each world's own; generated worlds are summer].
    #[arg(long, value_name = "SEASON")]
    season: Option<vern_sim::Season>,
    /// Trials run in parallel on this many threads [default: the machine's cores].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// Run only the K-th of N disjoint parts of the run (a job array's task; 1 <= K <= N);
    /// merge the parts' trials.jsonl with --merge for the tables of the whole run.
    #[arg(long, value_name = "K/N", value_parser = parse_shard, default_value = "1/1")]
    shard: Shard,
    /// Run nothing: read these trials.jsonl (the shards of one run, repeatable) and print and
    /// write the tables of all their trials together.
    #[arg(long, value_name = "FILE")]
    merge: Vec<PathBuf>,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    Shard::parse(text).map_err(|e| e.to_string())
}

/// `git describe --always --dirty --tags` of the working directory, when git is there.
fn commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--tags"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    // Read before the run: edits made to the tree while it runs are not what it ran.
    let commit = commit();
    let families = args.scenarios.is_empty() && args.world.is_empty();
    let seed = args.seed.unwrap_or(if families { DEFAULT_SEED } else { 1 });
    let cfg = EvalConfig {
        trials: if families {
            args.worlds as usize
        } else {
            args.trials as usize
        },
        seed,
        time_limit: args.time_limit,
        tiles: args.tiles,
        camera_size: args.camera,
        season: args.season,
        ..EvalConfig::default()
    };
    let methods = args.methods;
    let out = args.out;
    let weights = args
        .weights
        .unwrap_or_else(|| PathBuf::from(vern_eval::DEFAULT_WEIGHTS));
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()?;
    }
    let json = args.json;
    let mut targets: Vec<Target> = Vec::new();
    if families {
        for f in &args.family {
            if !targets.contains(&Target::Family(*f)) {
                targets.push(Target::Family(*f));
            }
        }
    } else if args.world.is_empty() {
        for &n in &args.scenarios {
            targets.push(
                Target::scenario(n).ok_or(format!("there is no scenario {n}: they are 1 to 4"))?,
            );
        }
    } else {
        for w in &args.world {
            targets.push(Target::world_file(w)?);
        }
    }
    let merged = !args.merge.is_empty();
    let classifier = if !merged && methods.iter().any(|m| m.uses_classifier()) {
        Some(
            VegetationClassifier::load(&weights, &args.device.open()?).map_err(|e| {
                format!(
                    "the classifier in {} could not be loaded: {e}",
                    weights.display()
                )
            })?,
        )
    } else {
        None
    };
    std::fs::create_dir_all(out.join("trials"))?;

    let bar = std::sync::Mutex::new(ProgressBar::new("trials", 0));
    let started = std::time::Instant::now();
    let results = if merged {
        let mut all = Vec::new();
        for f in &args.merge {
            let text = std::fs::read_to_string(f)
                .map_err(|e| format!("cannot read {}: {e}", f.display()))?;
            all.extend(parse_trials_jsonl(&text).map_err(|e| format!("{}: {e}", f.display()))?);
        }
        all
    } else {
        run_shard(
            &targets,
            &methods,
            &cfg,
            classifier.as_ref(),
            args.shard,
            &|done, total| {
                if let Ok(mut b) = bar.lock() {
                    if b.total() != total {
                        *b = ProgressBar::new("trials", total);
                    }
                    b.set(done, &mut std::io::stderr());
                }
            },
        )?
    };
    let methods: Vec<Method> = if merged {
        Method::ALL
            .into_iter()
            .filter(|m| results.iter().any(|r| r.method == *m))
            .collect()
    } else {
        methods
    };
    let summaries = summarise(&results);
    println!("{}", markdown_table(&summaries));
    let what = if merged {
        format!("merged from {} files", args.merge.len())
    } else if families {
        format!(
            "{} worlds a family, seeds {}-{}{}",
            cfg.trials,
            seed,
            seed + cfg.trials as u64 - 1,
            match seed {
                ..REPORT_SEED => " (development seeds)",
                REPORT_SEED..20_000 => " (spent report seeds: history only)",
                20_000..30_000 => " (report seeds: run once per release of the table)",
                _ => " (reserved seeds, not for use)",
            }
        )
    } else {
        format!("{} trials a method and target, seed {seed}", cfg.trials)
    };
    if merged {
        println!("{} trials ({what})", results.len());
    } else {
        println!(
            "{} trials in {:.0} s ({what}, time limit {} s)",
            results.len(),
            started.elapsed().as_secs_f64(),
            cfg.time_limit
        );
    }

    let of = |m: Method| results.iter().filter(move |r| r.method == m);
    for &m in &methods {
        if !(m.uses_classifier() || m == Method::VernOracle) {
            continue;
        }
        // The classifier on the tiles of the worlds it ran in, against the paper's Table II.
        let mut confusion = [[0usize; 4]; 4];
        for r in of(m) {
            for (row, add) in confusion.iter_mut().zip(&r.confusion) {
                for (c, a) in row.iter_mut().zip(add) {
                    *c += a;
                }
            }
        }
        let scores = Metrics::from_confusion(confusion);
        let (pv, wall) = of(m).fold((0, 0), |(a, b), r| (a + r.pv_tiles, b + r.pv_as_npv));
        if m.uses_classifier() && pv > 0 {
            println!(
                "{}: tiles labelled: accuracy {:.3}, macro F1 {:.3} (the paper's Table II: 0.957, \
                 0.833); {wall} of {pv} grass tiles called bush or tree ({:.3})",
                m.id(),
                scores.accuracy,
                scores.macro_f1,
                wall as f64 / pv as f64
            );
        }
    }
    // Collisions, and with what; contacts; the buried solids.
    for &m in &methods {
        let hits: Vec<(vern_sim::Surface, bool)> = of(m).filter_map(|r| r.collision_with).collect();
        let bumped = of(m).filter(|r| r.bumps > 0).count();
        if hits.is_empty() && bumped == 0 {
            continue;
        }
        let people = hits
            .iter()
            .filter(|(s, _)| *s == vern_sim::Surface::Person)
            .count();
        println!(
            "{}: {} collision{} ({} with a person, {} with a solid buried in grass), {bumped} \
             trial{} with a bump",
            m.id(),
            hits.len(),
            if hits.len() == 1 { "" } else { "s" },
            people,
            hits.iter().filter(|(_, h)| *h).count(),
            if bumped == 1 { "" } else { "s" }
        );
    }
    // The occluded family split by whether the grass can be walked around.
    for &m in &methods {
        for (free, label) in [(true, "with a free way"), (false, "without a free way")] {
            let trials: Vec<&TrialResult> = of(m)
                .filter(|r| r.family == Some(WorldFamily::Occluded) && r.free_way == Some(free))
                .collect();
            if trials.is_empty() {
                continue;
            }
            let ok = trials.iter().filter(|r| r.success()).count();
            let (lo, hi) = wilson(ok, trials.len());
            println!(
                "{}: occluded {label}: {ok} of {} reached the goal ({:.0} %, 95 % CI {:.0}-{:.0})",
                m.id(),
                trials.len(),
                100.0 * ok as f64 / trials.len() as f64,
                100.0 * lo,
                100.0 * hi
            );
        }
    }
    let json = json.unwrap_or_else(|| out.join("results.json"));
    let digest = |name: &str| file_sha256(&weights.join(name)).ok();
    let run = serde_json::json!({
        "command": std::env::args().collect::<Vec<String>>(),
        "commit": commit,
        "weights": classifier.as_ref().map(|_| serde_json::json!({
            "dir": weights.display().to_string(),
            "classifier.safetensors": digest("classifier.safetensors"),
            "classifier.json": digest("classifier.json"),
        })),
        "merged_from": args.merge.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "seed": (!merged).then_some(seed),
        "trials": (!merged).then_some(cfg.trials),
        "targets": targets.iter().map(Target::name).collect::<Vec<_>>(),
        "shard": format!("{}/{}", args.shard.index(), args.shard.count()),
        // A merge ran nothing: each part's results.json holds the configuration it ran.
        "time_limit": (!merged).then_some(cfg.time_limit),
        "tiles": (!merged).then(|| format!("{}x{}", cfg.tiles.rows(), cfg.tiles.cols())),
        "camera": (!merged).then_some([cfg.camera_size.0, cfg.camera_size.1]),
        "season": (!merged).then(|| cfg.season.map(|s| s.to_string())),
        // The rule that gives a tile the true class the classifier is scored against.
        "label_rule": (!merged).then(|| serde_json::json!({
            "min_purity": cfg.label.min_purity,
            "min_purity_non_pliable": cfg.label.min_purity_non_pliable,
            "max_sky": cfg.label.max_sky,
        })),
        "configs": (!merged).then(|| methods
            .iter()
            .map(|&m| {
                let c = serde_json::to_value(navigator_config_for(m, &cfg))
                    .unwrap_or(serde_json::Value::Null);
                (m.id().to_owned(), c)
            })
            .collect::<serde_json::Map<String, serde_json::Value>>()),
    });
    let report = serde_json::json!({
        "run": run,
        "summaries": summaries.iter().map(|s| s.to_json()).collect::<Vec<_>>(),
    });
    std::fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")?;
    let per_trial = out.join("trials.jsonl");
    std::fs::write(&per_trial, trials_jsonl(&results))?;
    // Pictures need the whole run's paths: not for a shard or a merge.
    let whole = !merged && args.shard == Shard::WHOLE;
    for target in targets.iter().filter(|_| whole) {
        let name = target.name();
        let first = if families {
            format!("{name}.png")
        } else {
            format!("scenario_{name}.png")
        };
        draw_trial(target, 0, &cfg, &results, out.join(first))?;
        for k in 0..cfg.trials {
            draw_trial(
                target,
                k,
                &cfg,
                &results,
                out.join("trials").join(format!("{name}_{k}.png")),
            )?;
        }
    }
    // One line per trial that did not reach the goal or froze on its way, for reading its
    // picture or replaying it with the `trial` example.
    for r in results.iter().filter(|r| !r.success() || r.froze) {
        let with = match r.collision_with {
            Some((s, hidden)) => format!(
                " with a {}{} at {:.1} m/s",
                format!("{s:?}").to_lowercase(),
                if hidden { " buried in grass" } else { "" },
                r.contact_speed.unwrap_or(0.0)
            ),
            None => String::new(),
        };
        let world = if r.family.is_some() {
            format!("world {}", r.world_seed)
        } else {
            format!("trial {}", r.trial)
        };
        println!(
            "  {} {} {world}: {}{with} at {:.1} s{}, {} recoveries, {} entrapments, {} bumps",
            r.method.id(),
            r.target,
            r.outcome.name(),
            r.time,
            match (r.froze_at, r.freezes.len()) {
                (None, _) => String::new(),
                (Some(t), n) if n > 1 => format!(", froze from {t:.1} s ({n} freezes)"),
                (Some(t), _) => format!(", froze from {t:.1} s"),
            },
            r.recoveries,
            r.entrapments,
            r.bumps
        );
    }
    if whole {
        println!(
            "wrote {}, {}, {} and {}",
            json.display(),
            per_trial.display(),
            out.join("*.png").display(),
            out.join("trials").display()
        );
    } else {
        println!("wrote {} and {}", json.display(), per_trial.display());
    }
    Ok(())
}
