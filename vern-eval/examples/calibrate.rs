//! Calibrates a trained classifier on labelled tiles it did not train on: its confidence
//! becomes how often a tile at that distance from the references is classified right, and a
//! tile farther from every reference than those tiles gets a chance-level confidence. The
//! network and the references are unchanged.
//!
//! ```text
//! cargo run --release -p vern-eval --example calibrate -- --weights DIR --data LABELLED_DIR [--eval HELD_OUT_DIR] [--out DIR]
//! ```
//!
//! The tiles to calibrate on must come from worlds (or photos) the network did not train on;
//! `weights/vern-small/README.md` gives the commands that calibrated the committed weights.
//!
//! Writes the calibrated classifier, `report.json` (accuracy, macro F1, the confusion matrix
//! and the expected calibration error on `--eval`, before and after), `predictions.csv` (a
//! line a tile of `--eval`), `reliability.png` and `tiles.png` to `--out`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use serde_json::json;
use vern_classify::{
    CalibrationConfig, DeviceChoice, FolderDataset, ImageSet, VegetationClassifier,
};
use vern_eval::cli;

#[path = "shared/classifier_report.rs"]
mod classifier_report;
use classifier_report::{set_report, write_pictures, write_predictions};

/// Calibrates a trained classifier's confidence on a labelled folder of tiles it did not
/// train on, and reports the calibration error on a held-out folder before and after.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The classifier folder (classifier.safetensors and classifier.json).
    #[arg(long, value_name = "DIR")]
    weights: PathBuf,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// The labelled tiles to calibrate on: DATA/sparse_grass, dense_grass, bush, tree.
    #[arg(long, value_name = "DIR")]
    data: PathBuf,
    /// A held-out labelled folder to report on (else the calibration tiles themselves).
    #[arg(long, value_name = "DIR")]
    eval: Option<PathBuf>,
    /// Where the calibrated classifier and its report go.
    #[arg(long, value_name = "DIR", default_value = "out/calibrated")]
    out: PathBuf,
    /// Calibration tiles a bin of the monotone fit.
    #[arg(long, value_name = "N", default_value_t = 40)]
    tiles_per_bin: usize,
    /// The share of calibration tiles within the out-of-distribution distance, in (0, 1].
    #[arg(long, value_name = "Q", default_value = "0.99", value_parser = cli::parse_unit)]
    ood_quantile: f64,
    /// CPU threads of candle's matrix products (RAYON_NUM_THREADS wins when it is set)
    /// [default: the machine's available parallelism].
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    // SAFETY: first thing after parsing the flags, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        cli::set_candle_threads(args.threads.unwrap_or_else(cli::available_threads))
    };
    cli::exit_code(run(args))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut classifier = VegetationClassifier::load(&args.weights, &args.device.open()?)?;
    let size = classifier.net().config().input_size;
    let cal_set = ImageSet::load(FolderDataset::open(&args.data)?.files(), size);
    let (eval_set, name) = match &args.eval {
        Some(dir) => (
            ImageSet::load(FolderDataset::open(dir)?.files(), size),
            format!("held-out {}", dir.display()),
        ),
        None => (cal_set.clone(), "calibration tiles".to_string()),
    };
    let mut rep = json!({ "calibrated_on": args.data, "calibration_images": cal_set.len() });
    let was = classifier.calibration().cloned();
    classifier.set_calibration(None);
    let (before, _) = set_report(&classifier, &eval_set)?;
    classifier.set_calibration(was);
    let config = CalibrationConfig {
        tiles_per_bin: args.tiles_per_bin,
        ood_quantile: args.ood_quantile,
        ..CalibrationConfig::default()
    };
    let cal = classifier.calibrate(&cal_set, config)?;
    let (after, m) = set_report(&classifier, &eval_set)?;
    eprintln!(
        "{} calibration tiles: {} knots, out of distribution beyond d = {:.3}",
        cal_set.len(),
        cal.knots().len(),
        cal.ood_distance()
    );
    println!(
        "{name} ({} images): {m}; expected calibration error {:.3} uncalibrated, {:.3} calibrated",
        eval_set.len(),
        before["ece"].as_f64().unwrap_or(f64::NAN),
        after["ece"].as_f64().unwrap_or(f64::NAN)
    );
    rep["uncalibrated"] = before;
    rep["calibrated"] = after;
    rep["report_on"] = json!(name);
    classifier.save(&args.out)?;
    write_pictures(&classifier, &eval_set, &name, &args.out)?;
    write_predictions(&classifier, &eval_set, &args.out.join("predictions.csv"))?;
    let path = args.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&rep)? + "\n")?;
    println!(
        "calibrated classifier and report written to {}",
        args.out.display()
    );
    Ok(())
}
