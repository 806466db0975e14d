//! The paper's Table I in simulation: every method on the four scenarios, seeded trials.
//!
//! ```sh
//! cargo run --release --example evaluate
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

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_eval::eval::{
    EvalConfig, Method, Target, draw_trial, markdown_table, run_all, summaries_json, summarise,
};
use vern_eval::progress::ProgressBar;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut cfg = EvalConfig::default();
    let mut worlds: Vec<PathBuf> = Vec::new();
    let mut scenarios: Vec<u8> = vec![1, 2, 3, 4];
    let mut methods: Vec<Method> = Method::ALL.to_vec();
    let mut weights = PathBuf::from(vern_eval::DEFAULT_WEIGHTS);
    let mut out = PathBuf::from("out/evaluate");
    let mut json: Option<PathBuf> = None;
    let mut threads: Option<usize> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--world" => worlds.push(v("--world")?.into()),
            "--scenarios" => {
                scenarios = v("--scenarios")?
                    .split(',')
                    .map(|s| s.trim().parse::<u8>())
                    .collect::<Result<_, _>>()?
            }
            "--trials" => cfg.trials = v("--trials")?.parse()?,
            "--seed" => cfg.seed = v("--seed")?.parse()?,
            "--time-limit" => cfg.time_limit = v("--time-limit")?.parse()?,
            "--tiles" => {
                let (r, c) = pair(&v("--tiles")?, 'x')?;
                cfg.tiles = vern_core::TileGrid::new(r as usize, c as usize)?;
            }
            "--camera" => cfg.camera_size = pair(&v("--camera")?, 'x')?,
            "--methods" => {
                methods = v("--methods")?
                    .split(',')
                    .map(|m| {
                        Method::parse(m.trim()).ok_or(format!(
                            "unknown method {m:?}; methods: {}",
                            Method::ALL.map(Method::id).join(", ")
                        ))
                    })
                    .collect::<Result<_, _>>()?
            }
            "--weights" => weights = v("--weights")?.into(),
            "--out" => out = v("--out")?.into(),
            "--json" => json = Some(v("--json")?.into()),
            "--threads" => threads = Some(v("--threads")?.parse()?),
            "-h" | "--help" => {
                println!(
                    "usage: evaluate [--world FILE].. [--scenarios 1,2,3,4] [--trials N] [--seed S] \
                     [--methods {}] [--weights DIR] [--out DIR] [--json PATH] [--time-limit S] [--threads N]",
                    Method::ALL.map(Method::id).join(",")
                );
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?} (try --help)").into()),
        }
    }
    if cfg.trials == 0 {
        return Err("--trials must be at least 1".into());
    }
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()?;
    }
    let targets: Vec<Target> = if worlds.is_empty() {
        scenarios
            .iter()
            .map(|&n| Target::scenario(n).ok_or(format!("no scenario {n}: scenarios are 1 to 4")))
            .collect::<Result<_, _>>()?
    } else {
        worlds
            .iter()
            .map(Target::world_file)
            .collect::<Result<_, _>>()?
    };
    let classifier = if methods.iter().any(|m| m.uses_classifier()) {
        Some(
            VegetationClassifier::load(&weights, &Device::Cpu)
                .map_err(|e| format!("{}: {e}", weights.display()))?,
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

/// `"AxB"` as two numbers.
fn pair(s: &str, sep: char) -> Result<(u32, u32), Box<dyn std::error::Error>> {
    let (a, b) = s
        .split_once(sep)
        .ok_or(format!("{s:?}: expected two numbers like 2{sep}2"))?;
    Ok((a.trim().parse()?, b.trim().parse()?))
}
