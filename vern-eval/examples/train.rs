//! Trains the siamese vegetation classifier on a folder-per-class dataset and writes the
//! classifier (weights and cached references) that `classify` and the navigator load.
//!
//! ```text
//! cargo run --release --example make_dataset -- --out out/dataset --per-class 300
//! cargo run --release --example train -- --data out/dataset --out out/classifier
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

use vern_classify::candle_core::Device;
use vern_classify::{Arch, FolderDataset, ImageSet, TrainConfig, Trainer};
use vern_eval::progress::ProgressBar;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut data: Option<PathBuf> = None;
    let mut eval: Option<PathBuf> = None;
    let mut out = PathBuf::from("out/classifier");
    let mut c = TrainConfig::default();
    let mut resume = false;
    let mut alpha = vern_classify::DEFAULT_ALPHA;
    let mut threads = 2usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--data" => data = Some(v("--data")?.into()),
            "--eval" => eval = Some(v("--eval")?.into()),
            "--out" => out = v("--out")?.into(),
            "--arch" => {
                c.embedding.backbone.arch =
                    Arch::parse(&v("--arch")?).ok_or("--arch is small or large")?
            }
            "--width" => c.embedding.backbone.width = v("--width")?.parse()?,
            "--size" => c.embedding.input_size = v("--size")?.parse()?,
            "--dim" => c.embedding.dim = v("--dim")?.parse()?,
            "--epochs" => c.epochs = v("--epochs")?.parse()?,
            "--steps" => c.steps_per_epoch = v("--steps")?.parse()?,
            "--pairs" => c.pairs_per_step = v("--pairs")?.parse()?,
            "--lr" => c.lr = v("--lr")?.parse()?,
            "--weight-decay" => c.weight_decay = v("--weight-decay")?.parse()?,
            "--margin" => c.margin = v("--margin")?.parse()?,
            "--val" => c.val_fraction = v("--val")?.parse()?,
            "--refs" => c.refs_per_class = v("--refs")?.parse()?,
            "--alpha" => alpha = v("--alpha")?.parse()?,
            "--seed" => c.seed = v("--seed")?.parse()?,
            "--threads" => threads = v("--threads")?.parse()?,
            "--no-flip" => c.flip = false,
            "--resume" => resume = true,
            "-h" | "--help" => {
                println!(
                    "usage: train --data DIR [--out DIR] [--eval DIR] [--resume] [options; see the source's docs]"
                );
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }
    set_threads(threads);
    let data = data.ok_or("--data DIR is required (make one with the make_dataset example)")?;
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

/// candle reads `RAYON_NUM_THREADS` before every CPU matrix product and, when it is unset,
/// works the count out from the system each time (two to three times slower on small
/// products): set it once, first thing.
#[allow(unsafe_code)]
fn set_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: called at the start of main, before any other thread exists.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.max(1).to_string()) };
    }
}
