//! Trains the siamese vegetation classifier on a folder-per-class dataset and writes the
//! classifier (weights and cached references) that `evaluate`, `trial` and the navigator
//! load. It is `vern-classify train` (the installed command's subcommand, the same code),
//! kept here so that the workspace's commands stay one `cargo run` away:
//!
//! ```text
//! cargo run --release -p vern-eval --example make_dataset -- --out out/dataset --per-class 300
//! cargo run --release -p vern-eval --example train -- --data out/dataset --out out/classifier
//! ```
//!
//! `--help` lists the flags: the data and its held-out set, the network (`--arch`,
//! `--width`, `--size`, `--dim`, `--backbone`), the schedule (`--epochs`, `--steps`,
//! `--pairs`, `--lr`, `--weight-decay`, `--margin`, `--patience`, `--val`), the references
//! (`--refs`, `--refs-dir`), `--augment`, `--seed`, `--resume`, `--device` and `--threads`.
//!
//! At the end the classifier is calibrated on the validation split and written with its
//! references, and the report goes to `--out`: `report.json` (accuracy, macro F1, the
//! confusion matrix, each class's precision, recall and F1, the expected calibration error
//! and the reliability bins, on the validation split and on `--eval`), `history.csv` (a line
//! an epoch), `predictions.csv` (a line a tile of `--eval`, else of the validation split),
//! `reliability.png` and `tiles.png`.
//!
//! With the defaults on 200 simulator tiles a class (`make_dataset --per-class 200`), the run
//! takes about 4 minutes on 2 cores.

use std::process::ExitCode;

use vern_classify::cli::{TrainArgs, train};
use vern_eval::cli;

fn main() -> ExitCode {
    let args: TrainArgs = cli::parse_as("train");
    // SAFETY: first thing after parsing the flags, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        cli::set_candle_threads(args.compute.threads())
    };
    let (mut out, mut log) = (std::io::stdout(), std::io::stderr());
    cli::exit_code(train(&args, &mut out, &mut log).map_err(Into::into))
}
