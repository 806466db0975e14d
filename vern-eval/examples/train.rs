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
//! - `--backbone FILE`: start the backbone from a torchvision MobileNetV3 checkpoint in
//!   safetensors (`tools/torchvision_to_safetensors.py` writes one); its `--arch` and
//!   `--width` must match;
//! - `--epochs E` [30], `--steps N` (a epoch) [50], `--pairs P` (a step) [8], `--lr LR`
//!   [0.003], `--weight-decay WD` [0.0001], `--margin M` [1.0], `--val F` [0.15],
//!   `--patience P` (epochs without a lower validation loss before stopping; 0 never
//!   stops early) [8], `--refs K` (references a class) [16], `--refs-dir DIR` (reference
//!   images, a folder per class, instead of `K` training images), `--alpha A` (the
//!   confidence sharpness of an uncalibrated classifier) [2.0], `--seed S` [0];
//! - `--augment full|flip|none` [full]: flips, crops, small rotations and brightness,
//!   contrast and saturation jitter; flips only; nothing;
//! - `--resume`: continue the run whose checkpoint is in `--out`;
//! - `--threads N` [the machine's available parallelism]: the CPU threads of candle's matrix
//!   products;
//! - `--device cpu|cuda|cuda:N` [cpu]: where the network trains.
//!
//! At the end the classifier is calibrated on the validation split and written with its
//! references, and the report goes to `--out`: `report.json` (accuracy, macro F1, the
//! confusion matrix, each class's precision, recall and F1, the expected calibration error
//! and the reliability bins, on the validation split and on `--eval`), `history.csv` (a line
//! an epoch: training and validation loss, accuracy, macro F1, learning rate, seconds),
//! `predictions.csv` (a line a tile of `--eval`, else of the validation split: file, true
//! and predicted class, confidence, distance, out of distribution), `reliability.png` (the
//! reliability diagram on the same tiles) and `tiles.png` (those tiles with their class and
//! confidence, the wrong ones crossed out).
//!
//! With the defaults on 200 simulator tiles a class (`make_dataset --per-class 200`), the run
//! takes about 4 minutes on 2 cores.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use serde_json::json;
use vern_classify::{
    Arch, Augment, CalibrationConfig, DeviceChoice, FolderDataset, ImageSet, TrainConfig, Trainer,
    read_safetensors,
};
use vern_eval::cli;
use vern_eval::progress::ProgressBar;

#[path = "shared/classifier_report.rs"]
mod classifier_report;
use classifier_report::{set_report, write_pictures, write_predictions};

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
    /// Start the backbone from this torchvision MobileNetV3 checkpoint (safetensors, as
    /// tools/torchvision_to_safetensors.py writes it); ARCH and WIDTH must match it.
    #[arg(long, value_name = "FILE")]
    backbone: Option<PathBuf>,
    /// Reference images, a folder per class, instead of REFS training images a class.
    #[arg(long, value_name = "DIR")]
    refs_dir: Option<PathBuf>,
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
    /// Epochs without a lower validation loss before training stops and the best epoch's
    /// weights are kept (0: train every epoch, keep the last).
    #[arg(long, value_name = "P", default_value_t = 8)]
    patience: usize,
    /// Share of each class held out for validation, in [0, 1).
    #[arg(long, value_name = "F", default_value = "0.15", value_parser = cli::parse_unit)]
    val: f64,
    /// References a class for validation and for the exported classifier.
    #[arg(long, value_name = "K", default_value_t = 16)]
    refs: usize,
    /// Confidence sharpness of an uncalibrated classifier, kappa = exp(-alpha d) (used only
    /// when there is no validation split to calibrate on).
    #[arg(long, value_name = "A", default_value = "2.0", value_parser = cli::parse_positive)]
    alpha: f64,
    /// Seed of the initial weights, the split and the pairs.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// Augmentations of the training images: full (flips, crops, small rotations,
    /// brightness, contrast and saturation jitter), flip (flips only) or none.
    #[arg(long, value_enum, default_value = "full")]
    augment: AugmentArg,
    /// Where the network trains: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// CPU threads of candle's matrix products (RAYON_NUM_THREADS wins when it is set)
    /// [default: the machine's available parallelism].
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

/// The `--augment` choices.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum AugmentArg {
    /// Flips, crops at 60-100 % of the area, rotations up to 10 degrees, and brightness,
    /// contrast and saturation within 25 %.
    Full,
    /// Left-right flips only.
    Flip,
    /// None.
    None,
}

impl AugmentArg {
    fn augment(self) -> Augment {
        match self {
            Self::Full => Augment::default(),
            Self::Flip => Augment::FLIP_ONLY,
            Self::None => Augment::NONE,
        }
    }
}

fn parse_arch(s: &str) -> Result<Arch, String> {
    Arch::parse(s).ok_or_else(|| format!("{s:?} is no architecture: small or large"))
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
    c.augment = args.augment.augment();
    c.patience = args.patience;
    let (data, eval, out, resume) = (args.data, args.eval, args.out, args.resume);
    let alpha = args.alpha as f32;
    let dataset = FolderDataset::open(&data)?;
    let device = args.device.open()?;
    let mut trainer = if resume {
        if args.backbone.is_some() {
            eprintln!("--backbone is not used with --resume: the checkpoint holds the network");
        }
        Trainer::resume(&out, &dataset, &device)?
    } else {
        let mut t = Trainer::new(c, &dataset, &device)?;
        if let Some(file) = &args.backbone {
            let tensors = read_safetensors(file, &device)?;
            let unused = t.load_backbone(&tensors).map_err(|e| {
                format!(
                    "the backbone {} does not fit MobileNetV3-{} at width {}: {e}",
                    file.display(),
                    c.embedding.backbone.arch.name(),
                    c.embedding.backbone.width
                )
            })?;
            eprintln!(
                "backbone from {} ({} of its tensors unused: the ImageNet head)",
                file.display(),
                unused.len()
            );
        }
        t
    };
    let c = *trainer.config();
    if let Some(dir) = &args.refs_dir {
        let refs = FolderDataset::open(dir)?;
        let set = ImageSet::load(refs.files(), c.embedding.input_size);
        trainer.set_reference_images(set)?;
    }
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
    // A resumed run appends to the history its first part wrote.
    let history_path = out.join("history.csv");
    if !resume || !history_path.exists() {
        std::fs::create_dir_all(&out)?;
        std::fs::write(
            &history_path,
            "epoch,train_loss,val_loss,accuracy,macro_f1,lr,seconds\n",
        )?;
    }
    while trainer.epoch() < c.epochs && !trainer.should_stop() {
        let started = std::time::Instant::now();
        let mut bar = ProgressBar::new(
            format!("epoch {}/{}", trainer.epoch() + 1, c.epochs),
            c.steps_per_epoch,
        );
        let report = trainer.run_epoch(|k, _, _| bar.set(k, &mut stderr))?;
        match (report.val, report.val_loss) {
            (Some(m), Some(l)) => eprintln!(
                "epoch {}: loss {:.4}, validation loss {l:.4}{}, accuracy {:.3}, macro F1 {:.3}",
                report.epoch,
                report.loss,
                if report.best { " (best)" } else { "" },
                m.accuracy,
                m.macro_f1
            ),
            _ => eprintln!("epoch {}: loss {:.4}", report.epoch, report.loss),
        }
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
        let line = format!(
            "{},{:.6},{},{},{},{},{:.2}\n",
            report.epoch,
            report.loss,
            opt(report.val_loss),
            opt(report.val.map(|m| m.accuracy)),
            opt(report.val.map(|m| m.macro_f1)),
            c.lr,
            started.elapsed().as_secs_f64()
        );
        std::fs::OpenOptions::new()
            .append(true)
            .open(&history_path)
            .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()))
            .map_err(|e| format!("{}: {e}", history_path.display()))?;
        trainer.save_checkpoint(&out)?;
    }
    if let Some(e) = trainer.restore_best()? {
        eprintln!("kept the weights of epoch {e}, the lowest validation loss");
    }
    let (_, val) = trainer.images();
    let val = val.clone();
    let classifier = if val.len() >= 2 {
        let (classifier, cal) =
            trainer.calibrated_classifier(alpha, CalibrationConfig::default())?;
        eprintln!(
            "calibrated on {} validation tiles: {} knots, out of distribution beyond d = {:.3}",
            val.len(),
            cal.knots().len(),
            cal.ood_distance()
        );
        classifier
    } else {
        eprintln!("no validation split: the confidence stays exp(-{alpha} d), uncalibrated");
        trainer.classifier(alpha)?
    };
    classifier.save(&out)?;
    println!("classifier written to {}", out.display());
    let mut rep =
        json!({ "epochs": trainer.epoch(), "best_epoch": trainer.best_epoch().map(|b| b.0) });
    if !val.is_empty() {
        rep["validation"] = set_report(&classifier, &val)?.0;
    }
    let shown = match eval {
        Some(eval) => {
            let held = FolderDataset::open(&eval)?;
            let set = ImageSet::load(held.files(), c.embedding.input_size);
            let (r, m) = set_report(&classifier, &set)?;
            println!("held-out {} ({} images): {m}", eval.display(), set.len());
            rep["held_out"] = r;
            Some((set, format!("held-out {}", eval.display())))
        }
        None => (!val.is_empty()).then(|| (val, "validation split (calibrated on it)".to_string())),
    };
    if let Some((set, name)) = shown {
        write_pictures(&classifier, &set, &name, &out)?;
        write_predictions(&classifier, &set, &out.join("predictions.csv"))?;
    }
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&rep)? + "\n")?;
    println!("report written to {}", path.display());
    Ok(())
}
