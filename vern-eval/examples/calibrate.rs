//! Calibrates a trained classifier on labelled tiles it did not train on: its confidence
//! becomes how often a tile at that distance from the references is classified right, and a
//! tile farther from every reference than those tiles gets a chance-level confidence. The
//! network and the references are unchanged. It is `vern-classify calibrate` (the same code).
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

use std::process::ExitCode;

use vern_classify::cli::{CalibrateArgs, calibrate};
use vern_eval::cli;

fn main() -> ExitCode {
    let args: CalibrateArgs = cli::parse_as("calibrate");
    // SAFETY: first thing after parsing the flags, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        cli::set_candle_threads(args.compute.threads())
    };
    let (mut out, mut log) = (std::io::stdout(), std::io::stderr());
    cli::exit_code(calibrate(&args, &mut out, &mut log).map_err(Into::into))
}
