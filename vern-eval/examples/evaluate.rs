//! The paper's Table I in simulation: every method on the four scenarios, seeded trials.
//!
//! ```sh
//! cargo run --release -p vern-eval --example evaluate
//! cargo run --release -p vern-eval --example evaluate -- --help
//! ```
//!
//! With no flags: scenarios 1 to 4, the methods `dwa`, `vern_no_height`, `vern_no_recovery`,
//! `vern`, `vern_oracle`, `vern_holonomic`, 10 trials each; prints the table in markdown, per
//! method the grass tiles classified as bush or tree and the collisions with a solid hidden in
//! taller grass, and a line for each trial that failed or froze; writes `results.json`, `scenario_<name>.png` (trial 0's world from above, each method's path
//! in its colour) and `trials/<name>_<k>.png` (every trial) into `out/evaluate/`.
//!
//! Flags:
//! - `--world FILE` (repeatable): a world file instead of the generated scenarios;
//! - `--scenarios 1,2,..` [1,2,3,4]: which generated scenarios;
//! - `--trials N` [10], `--seed S` [1];
//! - `--methods a,b,..` [all six];
//! - `--weights DIR` [`weights/vern-small`]: the classifier (`classifier.safetensors` and
//!   `classifier.json`, as `train` writes them);
//! - `--out DIR` [`out/evaluate`], `--json PATH` [`DIR/results.json`];
//! - `--time-limit S` [90];
//! - `--tiles RxC` [2x2]: the tile grid; `--camera WxH` [192x144]: the rendered image;
//! - `--threads N` [the machine's cores]: trials run in parallel.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_core::TileGrid;
use vern_eval::cli;
use vern_eval::eval::{
    EvalConfig, Method, Target, draw_trial, markdown_table, run_all, summaries_json, summarise,
};
use vern_eval::progress::ProgressBar;

/// The paper's Table I in simulation: every method on the paper's four scenarios (or on world
/// files), seeded trials in parallel; prints the table and writes results.json and pictures.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// A world file to run instead of the generated scenarios (repeatable).
    #[arg(long, value_name = "FILE")]
    world: Vec<PathBuf>,
    /// Which generated scenarios, 1 to 4.
    #[arg(long, value_name = "N,..", value_delimiter = ',', default_value = "1,2,3,4",
          value_parser = clap::value_parser!(u8).range(1..=4))]
    scenarios: Vec<u8>,
    /// Trials per method and scenario.
    #[arg(long, value_name = "N", default_value_t = 10,
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    trials: u64,
    /// The base seed: trial k of seed S runs world, robot and sensor noise of seed 1000 S + k.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Which methods, by id.
    #[arg(
        long,
        value_name = "ID,..",
        value_delimiter = ',',
        default_value = "dwa,vern_no_height,vern_no_recovery,vern,vern_oracle,vern_holonomic"
    )]
    methods: Vec<Method>,
    /// The classifier folder (classifier.safetensors and classifier.json, as train writes
    /// them) [default: the committed weights/vern-small].
    #[arg(long, value_name = "DIR")]
    weights: Option<PathBuf>,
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
    /// Trials run in parallel on this many threads [default: the machine's cores].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = EvalConfig {
        trials: args.trials as usize,
        seed: args.seed,
        time_limit: args.time_limit,
        tiles: args.tiles,
        camera_size: args.camera,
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
    let (worlds, scenarios, json) = (args.world, args.scenarios, args.json);
    let targets: Vec<Target> = if worlds.is_empty() {
        scenarios
            .iter()
            .map(|&n| {
                Target::scenario(n).ok_or(format!("there is no scenario {n}: they are 1 to 4"))
            })
            .collect::<Result<_, _>>()?
    } else {
        worlds
            .iter()
            .map(Target::world_file)
            .collect::<Result<_, _>>()?
    };
    let classifier = if methods.iter().any(|m| m.uses_classifier()) {
        Some(
            VegetationClassifier::load(&weights, &Device::Cpu).map_err(|e| {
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
    let results = run_all(
        &targets,
        &methods,
        &cfg,
        classifier.as_ref(),
        &|done, total| {
            if let Ok(mut b) = bar.lock() {
                if b.total() != total {
                    *b = ProgressBar::new("trials", total);
                }
                b.set(done, &mut std::io::stderr());
            }
        },
    )?;
    let summaries = summarise(&results);
    println!("{}", markdown_table(&summaries));
    println!(
        "{} trials in {:.0} s ({} per method and scenario, seed {}, time limit {} s)",
        results.len(),
        started.elapsed().as_secs_f64(),
        cfg.trials,
        cfg.seed,
        cfg.time_limit
    );

    // How often the classifier raised a false wall (grass called bush or tree), per method.
    for m in &methods {
        let (pv, wall) = results
            .iter()
            .filter(|r| r.method == *m)
            .fold((0, 0), |(a, b), r| (a + r.pv_tiles, b + r.pv_as_npv));
        if m.uses_classifier() && pv > 0 {
            println!(
                "{}: {wall} of {pv} grass tiles classified as bush or tree ({:.3})",
                m.id(),
                wall as f64 / pv as f64
            );
        }
    }
    // Collisions with a solid standing in grass taller than the part the robot touches (the
    // camera sees grass tops there, and dense grass stops the lidar's rays within decimetres),
    // per method.
    for m in &methods {
        let hits: Vec<bool> = results
            .iter()
            .filter(|r| r.method == *m)
            .filter_map(|r| r.collision_with.map(|(_, hidden)| hidden))
            .collect();
        if !hits.is_empty() {
            let n = hits.len();
            println!(
                "{}: {n} collision{}, {} of them with a solid hidden in taller grass",
                m.id(),
                if n == 1 { "" } else { "s" },
                hits.iter().filter(|&&h| h).count()
            );
        }
    }
    let json = json.unwrap_or_else(|| out.join("results.json"));
    std::fs::write(&json, summaries_json(&summaries) + "\n")?;
    for target in &targets {
        let name = target.name();
        draw_trial(
            target,
            0,
            &cfg,
            &results,
            out.join(format!("scenario_{name}.png")),
        )?;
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
                " with a {}{}",
                format!("{s:?}").to_lowercase(),
                if hidden {
                    " standing in tall grass"
                } else {
                    ""
                }
            ),
            None => String::new(),
        };
        println!(
            "  {} {} trial {}: {}{with} at {:.1} s{}, {} recoveries, {} entrapments",
            r.method.id(),
            r.target,
            r.trial,
            r.outcome.name(),
            r.time,
            r.froze_at
                .map_or(String::new(), |t| format!(", froze from {t:.1} s")),
            r.recoveries,
            r.entrapments
        );
    }
    println!(
        "wrote {}, {} and {}",
        json.display(),
        out.join("scenario_*.png").display(),
        out.join("trials").display()
    );
    Ok(())
}
