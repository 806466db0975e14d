//! Trains the siamese vegetation classifier on a folder-per-class dataset and writes the
//! classifier (weights and cached references) that `classify` and the navigator load.
//!
//! ```text
//! cargo run --release -p vern-eval --example make_dataset -- --out out/dataset --per-class 300
//! cargo run --release -p vern-eval --example train -- --data out/dataset --out out/classifier
//! ```
//!
//! Options (defaults in brackets, sized for a few hundred images a class on a 2-core CPU):
//! - `--data DIR`: the training set, `DIR/sparse_grass/*.png`, `dense_grass`, `bush`, `tree`;
//! - `--out DIR` [`out/classifier`]: where `checkpoint.*` (every epoch) and
//!   `classifier.safetensors` / `classifier.json` (at the end) go;
//! - `--eval DIR`: a held-out folder dataset to report accuracy, macro F1 and the confusion
//!   matrix on at the end;
//! - `--arch small|large` [small], `--width W` [0.5], `--size S` (input px) [64],
//!   `--dim D` (embedding) [64];
//! - `--epochs E` [30], `--steps N` (a epoch) [50], `--pairs P` (a step) [8], `--lr LR`
//!   [0.003], `--weight-decay WD` [0.0001], `--margin M` [1.0], `--val F` [0.15],
//!   `--refs K` (references a class) [16], `--alpha A` (confidence sharpness) [2.0],
//!   `--seed S` [0], `--no-flip`;
//!
//! With the defaults on 200 simulator tiles a class (`make_dataset --per-class 200`), the run
//! takes about 4 minutes on 2 cores and reaches about 0.75 accuracy on a held-out set, with
//! bushes and trees almost never called grass.
//! - `--resume`: continue the run whose checkpoint is in `--out`;
//! - `--threads N` [2]: the CPU threads of candle's matrix products.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::candle_core::Device;
use vern_classify::{Arch, FolderDataset, ImageSet, TrainConfig, Trainer};
use vern_eval::cli;
use vern_eval::progress::ProgressBar;

/// Trains the siamese vegetation classifier on a folder per class and writes the classifier
/// (weights and cached references) that classify, evaluate and the Navigator load.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The training set: DATA/sparse_grass, DATA/dense_grass, DATA/bush, DATA/tree, each of
    /// PNG, JPEG, WebP or BMP images (make one with the make_dataset example).
    #[arg(long, value_name = "DIR")]
    data: PathBuf,
    /// A held-out folder set to report accuracy, macro F1 and the confusion matrix on at the
    /// end.
    #[arg(long, value_name = "DIR")]
    eval: Option<PathBuf>,
    /// Where checkpoint.* (every epoch) and classifier.safetensors / classifier.json (at the
    /// end) go.
    #[arg(long, value_name = "DIR", default_value = "out/classifier")]
    out: PathBuf,
    /// Continue the run whose checkpoint is in OUT (its configuration wins over the flags).
    #[arg(long)]
    resume: bool,
    /// MobileNetV3 architecture: small or large.
    #[arg(long, value_name = "ARCH", default_value = "small", value_parser = parse_arch)]
    arch: Arch,
    /// Width multiplier of the backbone.
    #[arg(long, value_name = "W", default_value = "0.5", value_parser = cli::parse_positive)]
    width: f64,
    /// Input size, px (tiles are resized to SIZE x SIZE).
    #[arg(long, value_name = "PX", default_value_t = 64)]
    size: usize,
    /// Embedding dimension.
    #[arg(long, value_name = "D", default_value_t = 64)]
    dim: usize,
    /// Epochs.
    #[arg(long, value_name = "E", default_value_t = 30)]
    epochs: usize,
    /// Steps an epoch.
    #[arg(long, value_name = "N", default_value_t = 50)]
    steps: usize,
    /// Pairs a step (a batch holds twice as many images).
    #[arg(long, value_name = "P", default_value_t = 8)]
    pairs: usize,
    /// AdamW's learning rate.
    #[arg(long, value_name = "LR", default_value = "0.003", value_parser = cli::parse_positive)]
    lr: f64,
    /// AdamW's decoupled weight decay.
    #[arg(long, value_name = "WD", default_value = "0.0001", value_parser = cli::parse_unit)]
    weight_decay: f64,
    /// The contrastive loss's margin, for distances in [0, 2].
    #[arg(long, value_name = "M", default_value = "1.0", value_parser = cli::parse_positive)]
    margin: f64,
    /// Share of each class held out for validation, in [0, 1).
    #[arg(long, value_name = "F", default_value = "0.15", value_parser = cli::parse_unit)]
    val: f64,
    /// References a class for validation and for the exported classifier.
    #[arg(long, value_name = "K", default_value_t = 16)]
    refs: usize,
    /// Confidence sharpness: kappa = exp(-alpha d).
    #[arg(long, value_name = "A", default_value = "2.0", value_parser = cli::parse_positive)]
    alpha: f64,
    /// Seed of the initial weights, the split and the pairs.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// Do not flip images left to right at random.
    #[arg(long)]
    no_flip: bool,
    /// CPU threads of candle's matrix products (RAYON_NUM_THREADS wins when it is set).
    #[arg(long, value_name = "N", default_value_t = 2)]
    threads: usize,
}

fn parse_arch(s: &str) -> Result<Arch, String> {
    Arch::parse(s).ok_or_else(|| format!("{s:?} is no architecture: small or large"))
}

fn main() -> ExitCode {
    let args = Args::parse();
    // SAFETY: first thing after parsing the flags, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        cli::set_candle_threads(args.threads)
    };
    cli::exit_code(run(args))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut c = TrainConfig::default();
    c.embedding.backbone.arch = args.arch;
    c.embedding.backbone.width = args.width;
    c.embedding.input_size = args.size;
    c.embedding.dim = args.dim;
    c.epochs = args.epochs;
    c.steps_per_epoch = args.steps;
    c.pairs_per_step = args.pairs;
    c.lr = args.lr;
    c.weight_decay = args.weight_decay;
    c.margin = args.margin;
    c.val_fraction = args.val;
    c.refs_per_class = args.refs;
    c.seed = args.seed;
    c.flip = !args.no_flip;
    let (data, eval, out, resume) = (args.data, args.eval, args.out, args.resume);
    let alpha = args.alpha as f32;
    let dataset = FolderDataset::open(&data)?;
    let device = Device::Cpu;
    let mut trainer = if resume {
        Trainer::resume(&out, &dataset, &device)?
    } else {
        Trainer::new(c, &dataset, &device)?
    };
    let c = *trainer.config();
    let (train, val) = trainer.images();
    eprintln!(
        "{} training and {} validation images ({} skipped), {} x {} px; MobileNetV3-{} width {} ({} parameters), embedding {}",
        train.len(),
        val.len(),
        train.skipped.len() + val.skipped.len(),
        c.embedding.input_size,
        c.embedding.input_size,
        c.embedding.backbone.arch.name(),
        c.embedding.backbone.width,
        trainer.params().parameter_count(),
        c.embedding.dim,
    );
    let mut stderr = std::io::stderr();
    while trainer.epoch() < c.epochs {
        let mut bar = ProgressBar::new(
            format!("epoch {}/{}", trainer.epoch() + 1, c.epochs),
            c.steps_per_epoch,
        );
        let report = trainer.run_epoch(|k, _, _| bar.set(k, &mut stderr))?;
        match report.val {
            Some(m) => eprintln!(
                "epoch {}: loss {:.4}, validation accuracy {:.3}, macro F1 {:.3}",
                report.epoch, report.loss, m.accuracy, m.macro_f1
            ),
            None => eprintln!("epoch {}: loss {:.4}", report.epoch, report.loss),
        }
        trainer.save_checkpoint(&out)?;
    }
    let classifier = trainer.classifier(alpha)?;
    classifier.save(&out)?;
    println!("classifier written to {}", out.display());
    if let Some(eval) = eval {
        let held = FolderDataset::open(&eval)?;
        let set = ImageSet::load(held.files(), c.embedding.input_size);
        let m = trainer.evaluate(&set)?;
        println!("held-out {} ({} images): {m}", eval.display(), set.len());
    }
    Ok(())
}
