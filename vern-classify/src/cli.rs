//! The `vern-classify` command (feature `cli`): train a classifier on a folder of photos,
//! calibrate it, swap its reference photos, report on it and classify an image's tiles.
//!
//! ```text
//! cargo install vern-classify --features cli
//! vern-classify train --data photos --out my-classifier
//! vern-classify classify --weights my-classifier --image view.jpg --out view-classes.png
//! ```
//!
//! Each subcommand is a type here ([`TrainArgs`], [`CalibrateArgs`], [`RefsArgs`],
//! [`ReportArgs`], [`ClassifyArgs`]) and a function that runs it, writing its results to one
//! writer and its progress to another (the command gives them stdout and stderr), so that
//! other programs (the workspace's examples) run the same code. The helpers the command
//! line needs ([`exit_code`], [`set_candle_threads`], the flag parsers) are here too.

use std::error::Error;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};
use serde_json::{Value, json};
use vern_core::{RgbImageView, TileGrid};

use crate::calibrate::{CalibrationConfig, OOD_CONFIDENCE};
use crate::classifier::VegetationClassifier;
use crate::data::{FolderDataset, ImageSet};
use crate::device::DeviceChoice;
use crate::error::ClassifyError;
use crate::params::read_safetensors;
use crate::progress::ProgressBar;
use crate::report::{draw_text, outline, set_report, write_pictures, write_predictions};
use crate::train::{TrainConfig, Trainer};
use crate::{Arch, Augment};

/// What a subcommand can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// The classifier, its data or its files.
    #[error(transparent)]
    Classify(#[from] ClassifyError),
    /// A torchvision backbone that does not fit the network asked for.
    #[error("the backbone {} does not fit MobileNetV3-{arch} at width {width}: {source}", .file.display())]
    Backbone {
        /// The backbone's file.
        file: PathBuf,
        /// The architecture asked for.
        arch: String,
        /// The width asked for.
        width: f64,
        /// What does not fit.
        source: Box<ClassifyError>,
    },
    /// Flags that cannot go together, or a folder that cannot serve.
    #[error("{0}")]
    Usage(String),
}

/// `Result` with [`CliError`].
pub type CliResult<T = ()> = Result<T, CliError>;

/// Trains, calibrates and runs VERN's few-shot vegetation classifier (sparse grass, dense
/// grass, bush, tree) on folders of images, one folder a class.
#[derive(Debug, Parser)]
#[command(name = "vern-classify", version)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Trains a classifier on a folder a class and writes it with its report.
    Train(TrainArgs),
    /// Refits a trained classifier's confidence on labelled images it did not train on.
    Calibrate(CalibrateArgs),
    /// Replaces a trained classifier's reference images with a new folder a class (the
    /// network is left alone) and recalibrates it on a labelled folder.
    Refs(RefsArgs),
    /// Reports a classifier on a labelled folder: accuracy, macro F1, the confusion matrix,
    /// each class's scores, the calibration error, each image's prediction.
    Report(ReportArgs),
    /// Classifies the tiles of an image and draws each one's class and confidence on it.
    Classify(ClassifyArgs),
}

impl Command {
    /// Where the subcommand runs the network.
    pub fn compute(&self) -> &Compute {
        match self {
            Self::Train(a) => &a.compute,
            Self::Calibrate(a) => &a.compute,
            Self::Refs(a) => &a.compute,
            Self::Report(a) => &a.compute,
            Self::Classify(a) => &a.compute,
        }
    }

    /// Runs the subcommand: its results go to `out`, its progress and remarks to `log`.
    ///
    /// # Errors
    /// The subcommand's.
    pub fn run(&self, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
        match self {
            Self::Train(a) => train(a, out, log),
            Self::Calibrate(a) => calibrate(a, out, log),
            Self::Refs(a) => refs(a, out, log),
            Self::Report(a) => report(a, out, log),
            Self::Classify(a) => classify(a, out, log),
        }
    }
}

/// Where the network runs.
#[derive(Clone, Debug, Args)]
pub struct Compute {
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    pub device: DeviceChoice,
    /// CPU threads of candle's matrix products (RAYON_NUM_THREADS wins when it is set)
    /// [default: the machine's available parallelism].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

impl Compute {
    /// The thread count asked for, else the machine's ([`available_threads`]).
    pub fn threads(&self) -> usize {
        self.threads.unwrap_or_else(available_threads).max(1)
    }
}

/// How a calibration is fitted.
#[derive(Clone, Copy, Debug, Args)]
pub struct CalibrationArgs {
    /// Calibration tiles a bin of the monotone fit.
    #[arg(long, value_name = "N", default_value_t = 40)]
    pub tiles_per_bin: usize,
    /// The share of calibration tiles within the out-of-distribution distance, in (0, 1].
    #[arg(long, value_name = "Q", default_value = "0.99", value_parser = parse_unit)]
    pub ood_quantile: f64,
}

impl CalibrationArgs {
    /// The calibration's configuration.
    pub fn config(&self) -> CalibrationConfig {
        CalibrationConfig {
            tiles_per_bin: self.tiles_per_bin,
            ood_quantile: self.ood_quantile,
            ..CalibrationConfig::default()
        }
    }
}

/// Trains the siamese vegetation classifier on a folder a class and writes the classifier
/// (weights and cached references), calibrated on the validation split, with its report.
#[derive(Debug, Parser)]
#[command(version)]
pub struct TrainArgs {
    /// The training set: DATA/sparse_grass, DATA/dense_grass, DATA/bush, DATA/tree, each of
    /// PNG, JPEG, WebP or BMP images.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// A held-out folder set to report accuracy, macro F1 and the confusion matrix on at the
    /// end.
    #[arg(long, value_name = "DIR")]
    pub eval: Option<PathBuf>,
    /// Where checkpoint files (every epoch), classifier.safetensors and classifier.json (at
    /// the end), report.json, history.csv, predictions.csv, reliability.png and tiles.png go.
    #[arg(long, value_name = "DIR", default_value = "out/classifier")]
    pub out: PathBuf,
    /// Continue the run whose checkpoint is in OUT (its configuration wins over the flags).
    #[arg(long)]
    pub resume: bool,
    /// Start the backbone from this torchvision MobileNetV3 checkpoint (safetensors); ARCH
    /// and WIDTH must match it.
    #[arg(long, value_name = "FILE")]
    pub backbone: Option<PathBuf>,
    /// Reference images, a folder per class, instead of REFS training images a class.
    #[arg(long, value_name = "DIR")]
    pub refs_dir: Option<PathBuf>,
    /// MobileNetV3 architecture: small or large.
    #[arg(long, value_name = "ARCH", default_value = "small", value_parser = parse_arch)]
    pub arch: Arch,
    /// Width multiplier of the backbone.
    #[arg(long, value_name = "W", default_value = "0.5", value_parser = parse_positive)]
    pub width: f64,
    /// Input size, px (tiles are resized to SIZE x SIZE).
    #[arg(long, value_name = "PX", default_value_t = 64)]
    pub size: usize,
    /// Embedding dimension.
    #[arg(long, value_name = "D", default_value_t = 64)]
    pub dim: usize,
    /// Epochs.
    #[arg(long, value_name = "E", default_value_t = 30)]
    pub epochs: usize,
    /// Steps an epoch.
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub steps: usize,
    /// Pairs a step (a batch holds twice as many images).
    #[arg(long, value_name = "P", default_value_t = 8)]
    pub pairs: usize,
    /// AdamW's learning rate.
    #[arg(long, value_name = "LR", default_value = "0.003", value_parser = parse_positive)]
    pub lr: f64,
    /// AdamW's decoupled weight decay.
    #[arg(long, value_name = "WD", default_value = "0.0001", value_parser = parse_unit)]
    pub weight_decay: f64,
    /// The contrastive loss's margin, for distances in [0, 2].
    #[arg(long, value_name = "M", default_value = "1.0", value_parser = parse_positive)]
    pub margin: f64,
    /// Epochs without a lower validation loss before training stops and the best epoch's
    /// weights are kept (0: train every epoch, keep the last).
    #[arg(long, value_name = "P", default_value_t = 8)]
    pub patience: usize,
    /// Share of each class held out for validation, in [0, 1).
    #[arg(long, value_name = "F", default_value = "0.15", value_parser = parse_unit)]
    pub val: f64,
    /// References a class for validation and for the exported classifier.
    #[arg(long, value_name = "K", default_value_t = 16)]
    pub refs: usize,
    /// Confidence sharpness of an uncalibrated classifier, kappa = exp(-alpha d) (used only
    /// when there is no validation split to calibrate on).
    #[arg(long, value_name = "A", default_value = "2.0", value_parser = parse_positive)]
    pub alpha: f64,
    /// Seed of the initial weights, the split and the pairs.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Augmentations of the training images.
    #[arg(long, value_enum, default_value = "full")]
    pub augment: AugmentChoice,
    /// Where the network trains.
    #[command(flatten)]
    pub compute: Compute,
}

/// The `--augment` choices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AugmentChoice {
    /// Flips, crops at 60-100 % of the area, rotations up to 10 degrees, and brightness,
    /// contrast and saturation within 25 %.
    Full,
    /// Left-right flips only.
    Flip,
    /// None.
    None,
}

impl AugmentChoice {
    /// The augmentation it stands for.
    pub fn augment(self) -> Augment {
        match self {
            Self::Full => Augment::default(),
            Self::Flip => Augment::FLIP_ONLY,
            Self::None => Augment::NONE,
        }
    }
}

impl TrainArgs {
    /// The training configuration the flags ask for.
    pub fn config(&self) -> TrainConfig {
        let mut c = TrainConfig::default();
        c.embedding.backbone.arch = self.arch;
        c.embedding.backbone.width = self.width;
        c.embedding.input_size = self.size;
        c.embedding.dim = self.dim;
        c.epochs = self.epochs;
        c.steps_per_epoch = self.steps;
        c.pairs_per_step = self.pairs;
        c.lr = self.lr;
        c.weight_decay = self.weight_decay;
        c.margin = self.margin;
        c.val_fraction = self.val;
        c.refs_per_class = self.refs;
        c.seed = self.seed;
        c.augment = self.augment.augment();
        c.patience = self.patience;
        c
    }
}

/// Refits a trained classifier's confidence on labelled tiles it did not train on: its
/// confidence becomes how often a tile at that distance from the references is classified
/// right, and a tile unlike all of them gets a chance-level confidence. The network and the
/// references are unchanged.
#[derive(Debug, Parser)]
#[command(version)]
pub struct CalibrateArgs {
    /// The classifier folder (classifier.safetensors and classifier.json).
    #[arg(long, value_name = "DIR")]
    pub weights: PathBuf,
    /// The labelled tiles to calibrate on: DATA/sparse_grass, dense_grass, bush, tree.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// A held-out labelled folder to report on (else the calibration tiles themselves).
    #[arg(long, value_name = "DIR")]
    pub eval: Option<PathBuf>,
    /// Where the calibrated classifier and its report go.
    #[arg(long, value_name = "DIR", default_value = "out/calibrated")]
    pub out: PathBuf,
    /// How the calibration is fitted.
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    /// Where the network runs.
    #[command(flatten)]
    pub compute: Compute,
}

/// Replaces a trained classifier's references with the images of a new folder a class,
/// embedded by its network (left unchanged), and recalibrates it on a labelled folder: the
/// few-shot way to teach it a field's look without training.
#[derive(Debug, Parser)]
#[command(version)]
pub struct RefsArgs {
    /// The classifier folder (classifier.safetensors and classifier.json).
    #[arg(long, value_name = "DIR")]
    pub weights: PathBuf,
    /// The new reference images: REFS/sparse_grass, dense_grass, bush, tree (at least one
    /// a class, unless --keep; a few to a few dozen).
    #[arg(long, value_name = "DIR")]
    pub refs: PathBuf,
    /// Keep the classifier's own references and add the new images to them (a class may
    /// then have none), rather than replace them.
    #[arg(long)]
    pub keep: bool,
    /// Labelled images, not among the references, to calibrate the confidence on; without
    /// it the classifier is written uncalibrated (kappa = exp(-alpha d)).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// A held-out labelled folder to report on (else DATA, if given).
    #[arg(long, value_name = "DIR")]
    pub eval: Option<PathBuf>,
    /// Where the classifier with its new references, and its report, go.
    #[arg(long, value_name = "DIR", default_value = "out/refs")]
    pub out: PathBuf,
    /// How the calibration is fitted.
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    /// Where the network runs.
    #[command(flatten)]
    pub compute: Compute,
}

/// Reports a classifier on a labelled folder: report.json (accuracy, macro F1, the
/// confusion matrix, each class's precision, recall and F1, the calibration error and its
/// bins), predictions.csv, reliability.png and tiles.png.
#[derive(Debug, Parser)]
#[command(version)]
pub struct ReportArgs {
    /// The classifier folder (classifier.safetensors and classifier.json).
    #[arg(long, value_name = "DIR")]
    pub weights: PathBuf,
    /// The labelled images: DATA/sparse_grass, dense_grass, bush, tree.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Where the report goes.
    #[arg(long, value_name = "DIR", default_value = "out/report")]
    pub out: PathBuf,
    /// Where the network runs.
    #[command(flatten)]
    pub compute: Compute,
}

/// Classifies the tiles of an image with a trained classifier and draws the result, as the
/// VERN paper's Fig. 3 does: each tile outlined in green (pliable: grass) or red (bush,
/// tree), labelled with its class and confidence ("unsure" where the calibration finds the
/// tile unlike every tile it was fitted on). Writes one JSON line a tile.
#[derive(Debug, Parser)]
#[command(version)]
pub struct ClassifyArgs {
    /// The classifier folder (classifier.safetensors and classifier.json).
    #[arg(long, value_name = "DIR")]
    pub weights: PathBuf,
    /// The image: PNG, JPEG, WebP or BMP, any size.
    #[arg(long, value_name = "FILE")]
    pub image: PathBuf,
    /// Where the drawn image goes (PNG).
    #[arg(long, value_name = "FILE", default_value = "classified.png")]
    pub out: PathBuf,
    /// The tile grid, rows x columns (2x2: the paper's quadrants).
    #[arg(long, value_name = "RxC", default_value = "2x2", value_parser = parse_tiles)]
    pub grid: TileGrid,
    /// Where the network runs.
    #[command(flatten)]
    pub compute: Compute,
}

/// Writes a line to a log or an output; a closed pipe must not stop the work.
macro_rules! say {
    ($w:expr, $($t:tt)*) => {{
        let _ = writeln!($w, $($t)*);
    }};
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> CliError + '_ {
    move |source| {
        ClassifyError::Io {
            path: path.to_owned(),
            source,
        }
        .into()
    }
}

fn write_json(path: &Path, value: &Value) -> CliResult {
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other);
    text.and_then(|t| std::fs::write(path, t + "\n"))
        .map_err(io_error(path))
}

/// A labelled folder, loaded at `size` px; the files that could not be read are said.
fn load_folder(dir: &Path, size: usize, log: &mut dyn Write) -> CliResult<ImageSet> {
    let set = ImageSet::load(FolderDataset::open(dir)?.files(), size);
    Ok(loaded(dir, set, log))
}

/// `set`, read from `dir`, after saying how many of its images were skipped.
fn loaded(dir: &Path, set: ImageSet, log: &mut dyn Write) -> ImageSet {
    if !set.skipped.is_empty() {
        say!(
            log,
            "{}: {} images skipped, the first: {} ({})",
            dir.display(),
            set.skipped.len(),
            set.skipped[0].0.display(),
            set.skipped[0].1
        );
    }
    set
}

fn load_classifier(dir: &Path, compute: &Compute) -> CliResult<VegetationClassifier> {
    Ok(VegetationClassifier::load(dir, &compute.device.open()?)?)
}

/// Writes `predictions.csv`, `reliability.png` and `tiles.png` of `classifier` on `set`
/// (`name` says which set) into `out`.
fn write_outputs(
    classifier: &VegetationClassifier,
    set: &ImageSet,
    name: &str,
    out: &Path,
    log: &mut dyn Write,
) -> CliResult {
    let ece = write_pictures(classifier, set, name, out)?;
    write_predictions(classifier, set, &out.join("predictions.csv"))?;
    say!(
        log,
        "wrote predictions.csv, reliability.png (expected calibration error {ece:.3}) and tiles.png to {}",
        out.display()
    );
    Ok(())
}

/// Runs `vern-classify train`.
///
/// # Errors
/// A dataset that cannot be read, a checkpoint that does not resume, a backbone that does
/// not fit, a file that cannot be written; the classifier's own errors.
pub fn train(args: &TrainArgs, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
    let dir = &args.out;
    let dataset = FolderDataset::open(&args.data)?;
    let device = args.compute.device.open()?;
    let mut trainer = if args.resume {
        if args.backbone.is_some() {
            say!(
                log,
                "--backbone is not used with --resume: the checkpoint holds the network"
            );
        }
        Trainer::resume(dir, &dataset, &device)?
    } else {
        let c = args.config();
        let mut t = Trainer::new(c, &dataset, &device)?;
        if let Some(file) = &args.backbone {
            let tensors = read_safetensors(file, &device)?;
            let unused = t
                .load_backbone(&tensors)
                .map_err(|source| CliError::Backbone {
                    file: file.clone(),
                    arch: c.embedding.backbone.arch.name().to_owned(),
                    width: c.embedding.backbone.width,
                    source: Box::new(source),
                })?;
            say!(
                log,
                "backbone from {} ({} of its tensors unused: the ImageNet head)",
                file.display(),
                unused.len()
            );
        }
        t
    };
    let c = *trainer.config();
    if let Some(refs) = &args.refs_dir {
        let set = load_folder(refs, c.embedding.input_size, log)?;
        trainer.set_reference_images(set)?;
    }
    let (train_set, val) = trainer.images();
    say!(
        log,
        "{} training and {} validation images ({} skipped), {} x {} px; MobileNetV3-{} width {} ({} parameters), embedding {}",
        train_set.len(),
        val.len(),
        train_set.skipped.len() + val.skipped.len(),
        c.embedding.input_size,
        c.embedding.input_size,
        c.embedding.backbone.arch.name(),
        c.embedding.backbone.width,
        trainer.params().parameter_count(),
        c.embedding.dim,
    );
    // A resumed run appends to the history its first part wrote.
    let history = dir.join("history.csv");
    if !args.resume || !history.exists() {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        std::fs::write(
            &history,
            "epoch,train_loss,val_loss,accuracy,macro_f1,lr,seconds\n",
        )
        .map_err(io_error(&history))?;
    }
    while trainer.epoch() < c.epochs && !trainer.should_stop() {
        let started = Instant::now();
        let mut bar = ProgressBar::new(
            format!("epoch {}/{}", trainer.epoch() + 1, c.epochs),
            c.steps_per_epoch,
        );
        let report = trainer.run_epoch(|k, _, _| bar.set(k, &mut *log))?;
        match (report.val, report.val_loss) {
            (Some(m), Some(l)) => say!(
                log,
                "epoch {}: loss {:.4}, validation loss {l:.4}{}, accuracy {:.3}, macro F1 {:.3}",
                report.epoch,
                report.loss,
                if report.best { " (best)" } else { "" },
                m.accuracy,
                m.macro_f1
            ),
            _ => say!(log, "epoch {}: loss {:.4}", report.epoch, report.loss),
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
            .open(&history)
            .and_then(|mut f| f.write_all(line.as_bytes()))
            .map_err(io_error(&history))?;
        trainer.save_checkpoint(dir)?;
    }
    if let Some(e) = trainer.restore_best()? {
        say!(
            log,
            "kept the weights of epoch {e}, the lowest validation loss"
        );
    }
    let val = trainer.images().1;
    let alpha = args.alpha as f32;
    let classifier = if val.len() >= 2 {
        let (classifier, cal) =
            trainer.calibrated_classifier(alpha, CalibrationConfig::default())?;
        say!(
            log,
            "calibrated on {} validation tiles: {} knots, out of distribution beyond d = {:.3}",
            val.len(),
            cal.knots().len(),
            cal.ood_distance()
        );
        classifier
    } else {
        say!(
            log,
            "no validation split: the confidence stays exp(-{alpha} d), uncalibrated"
        );
        trainer.classifier(alpha)?
    };
    classifier.save(dir)?;
    say!(out, "classifier written to {}", dir.display());
    let mut rep =
        json!({ "epochs": trainer.epoch(), "best_epoch": trainer.best_epoch().map(|b| b.0) });
    if !val.is_empty() {
        rep["validation"] = set_report(&classifier, val)?.0;
    }
    let held = args
        .eval
        .as_ref()
        .map(|eval| load_folder(eval, c.embedding.input_size, log))
        .transpose()?;
    let shown = match (&held, &args.eval) {
        (Some(set), Some(eval)) => {
            let (r, m) = set_report(&classifier, set)?;
            say!(
                out,
                "held-out {} ({} images): {m}",
                eval.display(),
                set.len()
            );
            rep["held_out"] = r;
            Some((set, format!("held-out {}", eval.display())))
        }
        _ => (!val.is_empty()).then(|| (val, "validation split (calibrated on it)".to_owned())),
    };
    if let Some((set, name)) = shown {
        write_outputs(&classifier, set, &name, dir, log)?;
    }
    let path = dir.join("report.json");
    write_json(&path, &rep)?;
    say!(out, "report written to {}", path.display());
    Ok(())
}

/// The report of `classifier` on `set` before (uncalibrated) and after calibrating it on
/// `cal_set`; the classifier keeps the new calibration.
fn recalibrate(
    classifier: &mut VegetationClassifier,
    cal_set: &ImageSet,
    eval_set: &ImageSet,
    config: CalibrationConfig,
    log: &mut dyn Write,
) -> CliResult<(Value, Value, String)> {
    let was = classifier.calibration().cloned();
    classifier.set_calibration(None);
    let (before, _) = set_report(classifier, eval_set)?;
    classifier.set_calibration(was);
    let cal = classifier.calibrate(cal_set, config)?;
    let (after, m) = set_report(classifier, eval_set)?;
    say!(
        log,
        "{} calibration tiles: {} knots, out of distribution beyond d = {:.3}",
        cal_set.len(),
        cal.knots().len(),
        cal.ood_distance()
    );
    Ok((before, after, m.to_string()))
}

fn ece(report: &Value) -> f64 {
    report["ece"].as_f64().unwrap_or(f64::NAN)
}

/// Runs `vern-classify calibrate`.
///
/// # Errors
/// A classifier or folder that cannot be read, too few tiles to calibrate on, a file that
/// cannot be written.
pub fn calibrate(args: &CalibrateArgs, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
    let mut classifier = load_classifier(&args.weights, &args.compute)?;
    let size = classifier.net().config().input_size;
    let cal_set = load_folder(&args.data, size, log)?;
    let held = args
        .eval
        .as_ref()
        .map(|dir| load_folder(dir, size, log))
        .transpose()?;
    let (eval_set, name) = match (&held, &args.eval) {
        (Some(set), Some(dir)) => (set, format!("held-out {}", dir.display())),
        _ => (&cal_set, "calibration tiles".to_owned()),
    };
    let (before, after, m) = recalibrate(
        &mut classifier,
        &cal_set,
        eval_set,
        args.calibration.config(),
        log,
    )?;
    say!(
        out,
        "{name} ({} images): expected calibration error {:.3} uncalibrated, {:.3} calibrated; {m}",
        eval_set.len(),
        ece(&before),
        ece(&after)
    );
    let rep = json!({
        "calibrated_on": args.data, "calibration_images": cal_set.len(),
        "uncalibrated": before, "calibrated": after, "report_on": name,
    });
    classifier.save(&args.out)?;
    write_outputs(&classifier, eval_set, &name, &args.out, log)?;
    write_json(&args.out.join("report.json"), &rep)?;
    say!(
        out,
        "calibrated classifier and report written to {}",
        args.out.display()
    );
    Ok(())
}

/// Runs `vern-classify refs`.
///
/// # Errors
/// [`CliError::Usage`] when the calibration folder is the reference folder (every
/// reference would be at distance 0 from itself); a classifier or folder that cannot be
/// read, a class without a reference image, a file that cannot be written.
pub fn refs(args: &RefsArgs, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
    if let Some(data) = &args.data
        && same_folder(data, &args.refs)
    {
        return Err(CliError::Usage(format!(
            "--data {} is the reference folder: calibrate on labelled images that are not references",
            data.display()
        )));
    }
    let mut classifier = load_classifier(&args.weights, &args.compute)?;
    let size = classifier.net().config().input_size;
    let ref_set = if args.keep {
        loaded(
            &args.refs,
            ImageSet::load(FolderDataset::open_some(&args.refs)?.files(), size),
            log,
        )
    } else {
        load_folder(&args.refs, size, log)?
    };
    if args.keep {
        classifier.add_reference_images(&ref_set)?;
    } else {
        classifier.set_reference_images(&ref_set)?;
    }
    let counts: serde_json::Map<String, Value> = ref_set
        .by_class()
        .iter()
        .zip(vern_core::VegetationClass::ALL)
        .map(|(of, c)| (c.name().to_owned(), json!(of.len())))
        .collect();
    say!(
        log,
        "{} reference images from {}{} ({})",
        ref_set.len(),
        args.refs.display(),
        if args.keep {
            ", beside the classifier's own"
        } else {
            ""
        },
        counts
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut rep = json!({
        "references_from": args.refs,
        "references": counts,
        "kept_own": args.keep,
    });
    let cal_set = args
        .data
        .as_ref()
        .map(|d| load_folder(d, size, log))
        .transpose()?;
    let held = args
        .eval
        .as_ref()
        .map(|dir| load_folder(dir, size, log))
        .transpose()?;
    let eval = match (&held, &args.eval, &cal_set) {
        (Some(set), Some(dir), _) => Some((set, format!("held-out {}", dir.display()))),
        (None, _, Some(cal)) => Some((cal, "calibration tiles".to_owned())),
        _ => None,
    };
    match (&cal_set, &eval) {
        (Some(cal), Some((set, name))) => {
            let (before, after, m) =
                recalibrate(&mut classifier, cal, set, args.calibration.config(), log)?;
            say!(
                out,
                "{name} ({} images): expected calibration error {:.3} uncalibrated, {:.3} calibrated; {m}",
                set.len(),
                ece(&before),
                ece(&after)
            );
            rep["calibrated_on"] = json!(args.data);
            rep["calibration_images"] = json!(cal.len());
            rep["uncalibrated"] = before;
            rep["calibrated"] = after;
            rep["report_on"] = json!(name);
        }
        (None, Some((set, name))) => {
            let (r, m) = set_report(&classifier, set)?;
            say!(out, "{name} ({} images): {m}", set.len());
            rep["uncalibrated"] = r;
            rep["report_on"] = json!(name);
        }
        _ => {}
    }
    if cal_set.is_none() {
        say!(
            log,
            "no --data: the classifier is written uncalibrated (its old calibration belonged to the old references)"
        );
    }
    classifier.save(&args.out)?;
    if let Some((set, name)) = &eval {
        write_outputs(&classifier, set, name, &args.out, log)?;
    }
    write_json(&args.out.join("report.json"), &rep)?;
    say!(
        out,
        "classifier with its new references written to {}",
        args.out.display()
    );
    Ok(())
}

fn same_folder(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Runs `vern-classify report`.
///
/// # Errors
/// A classifier or folder that cannot be read, a file that cannot be written.
pub fn report(args: &ReportArgs, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
    let classifier = load_classifier(&args.weights, &args.compute)?;
    let set = load_folder(&args.data, classifier.net().config().input_size, log)?;
    let (mut rep, m) = set_report(&classifier, &set)?;
    rep["weights"] = json!(args.weights);
    rep["data"] = json!(args.data);
    rep["calibrated"] = json!(classifier.calibration().is_some());
    std::fs::create_dir_all(&args.out).map_err(io_error(&args.out))?;
    let name = format!("labelled {}", args.data.display());
    write_outputs(&classifier, &set, &name, &args.out, log)?;
    write_json(&args.out.join("report.json"), &rep)?;
    say!(out, "{name} ({} images): {m}", set.len());
    say!(out, "report written to {}", args.out.display());
    Ok(())
}

/// Runs `vern-classify classify`: the drawn image to `args.out`, a JSON line a tile to
/// `out`.
///
/// # Errors
/// A classifier that cannot be loaded, an image that cannot be read, cut or written.
pub fn classify(args: &ClassifyArgs, out: &mut dyn Write, log: &mut dyn Write) -> CliResult {
    let mut classifier = load_classifier(&args.weights, &args.compute)?;
    let image_error = |path: &Path| {
        let path = path.to_owned();
        move |source| CliError::from(ClassifyError::Image { path, source })
    };
    let mut img = image::open(&args.image)
        .map_err(image_error(&args.image))?
        .to_rgb8();
    let (w, h) = img.dimensions();
    let tiles = {
        let view = RgbImageView::new(w, h, img.as_raw()).map_err(ClassifyError::from)?;
        classifier.classify_tiles(view, args.grid)?
    };
    let t = 2.max(w.min(h) / 160);
    for (i, tile) in tiles.iter().enumerate() {
        let Some(r) = args.grid.tile_rect(i, w, h).map_err(ClassifyError::from)? else {
            continue;
        };
        let color = if tile.class.is_pliable() {
            [40, 210, 60]
        } else {
            [230, 40, 40]
        };
        let inset = |a: u32, b: u32| (a + t, b.saturating_sub(t));
        let (u0, u1) = inset(r.u0, r.u1);
        let (v0, v1) = inset(r.v0, r.v1);
        outline(&mut img, (u0, v0, u1, v1), t, color);
        // Out of distribution: the calibration holds the tile to the chance level.
        let unsure = classifier.calibration().is_some() && tile.kappa <= OOD_CONFIDENCE;
        let label = format!(
            "{} {:.2}{}",
            tile.class.name().replace('_', " "),
            tile.kappa,
            if unsure { " unsure" } else { "" }
        );
        let scale = 1.max(r.width() / 100);
        draw_text(
            &mut img,
            u0 + 2 * t,
            v0 + 2 * t,
            &label,
            scale,
            color,
            Some([20, 20, 20]),
        );
        let line = json!({
            "tile": i, "class": tile.class.name(), "distance": tile.distance,
            "kappa": tile.kappa, "out_of_distribution": unsure,
        });
        say!(out, "{line}");
    }
    img.save(&args.out).map_err(image_error(&args.out))?;
    say!(log, "wrote {}", args.out.display());
    Ok(())
}

/// Turns a command's outcome into the process's exit code: 0, or 1 after `error: ...` and
/// each cause not already in it on stderr. (clap itself exits with 2 on bad usage.)
pub fn exit_code(result: Result<(), Box<dyn Error>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let mut err = std::io::stderr();
            let mut said = e.to_string();
            let _ = writeln!(err, "error: {said}");
            let mut cause = e.source();
            while let Some(c) = cause {
                // Many errors already say their cause in their own message.
                let because = c.to_string();
                if !said.contains(&because) {
                    let _ = writeln!(err, "  because: {because}");
                    said.push_str(&because);
                }
                cause = c.source();
            }
            ExitCode::FAILURE
        }
    }
}

fn parse_arch(s: &str) -> Result<Arch, String> {
    Arch::parse(s).ok_or_else(|| format!("{s:?} is no architecture: small or large"))
}

/// `"AxB"` as two positive whole numbers (`"2x2"`, `"192x144"`).
///
/// # Errors
/// A sentence naming the value and the form expected.
///
/// # Examples
/// ```
/// assert_eq!(vern_classify::cli::parse_pair("192x144"), Ok((192, 144)));
/// assert!(vern_classify::cli::parse_pair("192").is_err());
/// ```
pub fn parse_pair(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not two positive whole numbers like 2x2");
    let (a, b) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let a: u32 = a.trim().parse().map_err(|_| bad())?;
    let b: u32 = b.trim().parse().map_err(|_| bad())?;
    if a == 0 || b == 0 {
        return Err(bad());
    }
    Ok((a, b))
}

/// `"RxC"` as a tile grid of R rows and C columns.
///
/// # Errors
/// As [`parse_pair`].
pub fn parse_tiles(s: &str) -> Result<TileGrid, String> {
    let (rows, cols) = parse_pair(s)?;
    TileGrid::new(rows as usize, cols as usize).map_err(|e| e.to_string())
}

/// A number in `[0, 1]` (a share or a fraction).
///
/// # Errors
/// A sentence naming the value when it is no number or outside `[0, 1]`.
pub fn parse_unit(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a number from 0 to 1")),
    }
}

/// A finite number above zero.
///
/// # Errors
/// A sentence naming the value when it is no number, not finite or not positive.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a finite number above 0")),
    }
}

/// Sets `RAYON_NUM_THREADS` to `n` unless the environment already sets it. candle reads it
/// before every CPU matrix product and, when it is unset, works the count out from the system
/// each time (two to three times slower on small products).
///
/// # Safety
/// Call it first thing in `main`, before any other thread exists: it changes the process's
/// environment.
#[allow(unsafe_code)]
pub unsafe fn set_candle_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: the caller guarantees no other thread reads the environment now.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.max(1).to_string()) };
    }
}

/// The threads this process may use: [`std::thread::available_parallelism`], or 1 when the
/// platform cannot tell.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed_and_every_subcommand_parses() {
        Cli::command().debug_assert();
        for (line, threads) in [
            ("vern-classify train --data d", None),
            (
                "vern-classify calibrate --weights w --data d --threads 3",
                Some(3),
            ),
            ("vern-classify refs --weights w --refs r", None),
            ("vern-classify report --weights w --data d", None),
            (
                "vern-classify classify --weights w --image i.png --grid 3x4",
                None,
            ),
        ] {
            let cli = Cli::try_parse_from(line.split(' ')).unwrap();
            assert_eq!(cli.command.compute().threads, threads, "{line}");
            assert_eq!(cli.command.compute().device, DeviceChoice::Cpu);
        }
        assert!(Cli::try_parse_from(["vern-classify", "classify", "--grid", "0x2"]).is_err());
        assert!(
            Cli::try_parse_from(["vern-classify", "train", "--data", "d", "--lr", "-1"]).is_err()
        );
    }

    #[test]
    fn the_flags_become_the_training_configuration() {
        let a = TrainArgs::try_parse_from(
            "train --data d --arch large --width 0.75 --size 96 --epochs 3 --augment none"
                .split(' '),
        )
        .unwrap();
        let c = a.config();
        assert_eq!(c.embedding.backbone.arch, Arch::Large);
        assert_eq!(c.embedding.backbone.width, 0.75);
        assert_eq!(c.embedding.input_size, 96);
        assert_eq!(c.epochs, 3);
        assert_eq!(c.augment, Augment::NONE);
    }

    #[test]
    fn refs_refuses_to_calibrate_on_its_own_references() {
        let a = RefsArgs::try_parse_from("refs --weights w --refs r --data r".split(' ')).unwrap();
        let err = refs(&a, &mut Vec::new(), &mut Vec::new()).unwrap_err();
        assert!(matches!(err, CliError::Usage(_)), "{err}");
    }
}
