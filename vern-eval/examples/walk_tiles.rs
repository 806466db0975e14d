//! Tiles from the robot's own camera, along closed-loop walks of development worlds, in
//! `make_dataset`'s layout (`OUT/<class>/*.png`): the tiles a classifier meets in closed loop
//! (the camera 0.85 m up, pitched down, walking its own paths through grass that its body
//! pushes aside), labelled by the rule `evaluate` scores the classifier by
//! ([`vern_sim::LabelRule`], the rule `make_dataset` keeps its tiles by).
//!
//! The robot is driven by `--method` [`vern_oracle`: VERN given the tiles' true classes], so
//! the walks go where a classifier that is right would take it, whatever the classifier being
//! trained now says.
//!
//! ```sh
//! cargo run --release -p vern-eval --example walk_tiles -- --out out/walks --worlds 20 --seed 0
//! ```
//!
//! Flags: `--family NAME` (repeatable or `a,b`) [paper,mixed,occluded]; `--worlds N` [20]
//! a family, worlds S, S+1, ... of `--seed S` [0]; the seeds must stay below 10000 (the
//! development range: the worlds evaluated on are never trained on); `--every N` [1]: keep
//! the tiles of every N-th camera frame; `--per-class N` [5000]: at most this many tiles a
//! class; `--method ID` [vern_oracle]; `--weights DIR` for a method that runs the classifier;
//! `--season NAME` [summer]: the worlds seen in `summer` or `autumn`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::Parser;
use rayon::prelude::*;
use vern_classify::{DeviceChoice, VegetationClassifier};
use vern_core::VegetationClass;
use vern_eval::cli;
use vern_eval::eval::{EvalConfig, Method, Target, TrialCycle, WorldFamily, run_trial_observed};
use vern_eval::progress::ProgressBar;

/// Tiles from the robot's own camera along closed-loop walks of development worlds.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Where the class folders go.
    #[arg(long, value_name = "DIR", default_value = "out/walks")]
    out: PathBuf,
    /// Which families of generated worlds (repeatable, or a,b).
    #[arg(
        long,
        value_name = "NAME",
        value_delimiter = ',',
        default_value = "paper,mixed,occluded"
    )]
    family: Vec<WorldFamily>,
    /// Worlds a family: worlds S, S+1, ... of --seed S.
    #[arg(long, value_name = "N", default_value_t = 20)]
    worlds: usize,
    /// The first world's seed; every world's seed must stay below 10000.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// Keep the tiles of every N-th camera frame (1: all).
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
    /// At most this many tiles a class.
    #[arg(long, value_name = "N", default_value_t = 5000)]
    per_class: usize,
    /// The method that drives the walks, by id.
    #[arg(long, value_name = "ID", default_value = "vern_oracle")]
    method: Method,
    /// The classifier folder, for a method that runs it.
    #[arg(long, value_name = "DIR", default_value = vern_eval::DEFAULT_WEIGHTS)]
    weights: PathBuf,
    /// The season the worlds are seen in (summer, autumn).
    #[arg(long, value_name = "SEASON", default_value = "summer")]
    season: vern_sim::Season,
    /// Where the network runs, for a method that runs it: cpu, cuda or cuda:N.
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let last = args.seed.saturating_add(args.worlds as u64);
    if last > 10_000 {
        return Err(format!(
            "worlds {}..{last} reach past 9999: walks are for development seeds only, so that \
             no world evaluated on is trained on",
            args.seed
        )
        .into());
    }
    let cfg = EvalConfig {
        seed: args.seed,
        season: Some(args.season),
        ..EvalConfig::default()
    };
    let classifier = if args.method.uses_classifier() {
        Some(VegetationClassifier::load(
            &args.weights,
            &args.device.open()?,
        )?)
    } else {
        None
    };
    for class in VegetationClass::ALL {
        std::fs::create_dir_all(args.out.join(class.name()))?;
    }
    let jobs: Vec<(WorldFamily, usize)> = args
        .family
        .iter()
        .flat_map(|&f| (0..args.worlds).map(move |k| (f, k)))
        .collect();
    let kept = Mutex::new([0usize; VegetationClass::COUNT]);
    let bar = Mutex::new(ProgressBar::new("walks", jobs.len()));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let failures: Vec<String> = jobs
        .par_iter()
        .filter_map(|&(family, k)| {
            let r = walk(&args, &cfg, classifier.as_ref(), family, k, &kept).err();
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Ok(mut b) = bar.lock() {
                b.set(n, &mut std::io::stderr());
            }
            r
        })
        .collect();
    if let Some(f) = failures.first() {
        return Err(format!("{} walks failed; the first: {f}", failures.len()).into());
    }
    let kept = kept.into_inner().unwrap_or_default();
    for class in VegetationClass::ALL {
        println!("{}: {} tiles", class.name(), kept[class.index()]);
    }
    println!(
        "{} walks ({} worlds a family, seeds {}..{last}) into {}",
        jobs.len(),
        args.worlds,
        args.seed,
        args.out.display()
    );
    Ok(())
}

/// Walks world `k` of `family` and writes its labelled tiles.
fn walk(
    args: &Args,
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
    family: WorldFamily,
    k: usize,
    kept: &Mutex<[usize; VegetationClass::COUNT]>,
) -> Result<(), String> {
    let target = Target::Family(family);
    let seed = target.trial_seed(cfg.seed, k);
    let mut frame = 0u64;
    let mut failure: Option<String> = None;
    let mut observe = |c: &TrialCycle<'_>| {
        let Some(image) = c.image else { return };
        frame += 1;
        if !(frame - 1).is_multiple_of(args.every) || failure.is_some() {
            return;
        }
        let rgb = image.to_image();
        for (i, truth) in c.truth.iter().enumerate() {
            let Some(class) = truth.label(&cfg.label) else {
                continue;
            };
            let Ok(Some(r)) = cfg.tiles.tile_rect(i, image.width, image.height) else {
                continue;
            };
            // A slot is taken before the file is written, so that the cap holds across walks.
            let taken = kept.lock().is_ok_and(|mut n| {
                let ok = n[class.index()] < args.per_class;
                n[class.index()] += usize::from(ok);
                ok
            });
            if !taken {
                continue;
            }
            let tile = image::imageops::crop_imm(&rgb, r.u0, r.v0, r.width(), r.height());
            let path = args.out.join(class.name()).join(format!(
                "{}_{seed}_{:04}_{i}.png",
                family.name(),
                (c.time * 10.0).round() as u64
            ));
            if let Err(e) = tile.to_image().save(&path) {
                failure.get_or_insert(format!("{}: {e}", path.display()));
            }
        }
    };
    run_trial_observed(&target, args.method, k, cfg, classifier, &mut observe)
        .map_err(|e| format!("{} world {seed}: {e}", family.name()))?;
    failure.map_or(Ok(()), Err)
}
