//! The classifier's hot paths, as `tools/pytorch_timing.py` times them in PyTorch:
//!
//! - `classify/frame_4x224_small`: one frame's classification, 4 tiles of a 640 x 480
//!   image resized to 224 x 224, MobileNetV3-Small at width 1, a 64-dimension embedding,
//!   against 8 cached references a class (preprocessing included);
//!   `classify/frame_4x224_small_calibrated` the same with a calibration (the confidence map
//!   and each tile's colour bounds);
//! - `classify/train_step_8pairs_112`: one training step, 8 pairs (16 images) at 112 x 112,
//!   the same network: forward in training mode, contrastive loss, backward, AdamW, with
//!   flips only; `classify/train_step_8pairs_112_augmented` with the default augmentation
//!   (crops, rotations, colour jitter).
//!
//! - `classify/preprocess_96x72_to_64`: a simulated camera's quadrant to the committed
//!   weights' input (two-tap bilinear); `classify/preprocess_2000x1500_to_224`: a 4000 x 3000
//!   phone photo's quadrant to 224 x 224 (the antialiased resize).
//!
//! - `classify/adamw_step_ours` and `classify/adamw_step_candle_nn`: one optimiser update of
//!   MobileNetV3-Small's parameters from one batch's gradients, ours against candle-nn's.
//!
//! All with 2 CPU threads (`RAYON_NUM_THREADS=2`, set here when unset).
//!
//! ```text
//! cargo bench -p vern-classify --bench classify
//! python3 tools/pytorch_timing.py
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items.

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use vern_classify::candle_core::{Device, Tensor};
use vern_classify::*;
use vern_core::{RgbImageView, TileGrid, VegetationClass};

fn config(size: usize) -> EmbeddingConfig {
    EmbeddingConfig {
        backbone: MobileNetConfig {
            arch: Arch::Small,
            width: 1.0,
            num_classes: None,
            bn_momentum: 0.1,
        },
        dim: 64,
        input_size: size,
    }
}

fn classify_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("classify");
    g.sample_size(20);
    let dev = Device::Cpu;

    // Inference: random weights, 8 random unit references a class.
    let ps = ParamStore::new(&dev, 1);
    let net = EmbeddingNet::new(config(224), ps.var_builder()).unwrap();
    let refs = Tensor::randn(0f32, 1.0, (32, 64), &dev).unwrap();
    let norm = refs.sqr().unwrap().sum_keepdim(1).unwrap().sqrt().unwrap();
    let refs = refs.broadcast_div(&norm).unwrap();
    let labels = (0..32).map(|i| VegetationClass::ALL[i / 8]).collect();
    let refs = ReferenceSet::new(refs, labels).unwrap();
    let mut clf = VegetationClassifier::new(ps, net, refs, DEFAULT_ALPHA).unwrap();
    let pixels: Vec<u8> = (0..640 * 480 * 3).map(|i| (i * 37 % 251) as u8).collect();
    let view = RgbImageView::new(640, 480, &pixels).unwrap();
    for (name, (w, h), size) in [
        ("preprocess_96x72_to_64", (192u32, 144u32), 64usize),
        ("preprocess_2000x1500_to_224", (4000, 3000), 224),
    ] {
        let px: Vec<u8> = (0..w as usize * h as usize * 3)
            .map(|i| (i * 37 % 251) as u8)
            .collect();
        let image = RgbImageView::new(w, h, &px).unwrap();
        let rect = vern_core::PixelRect {
            u0: 0,
            v0: 0,
            u1: w / 2,
            v1: h / 2,
        };
        let mut out = vec![0f32; 3 * size * size];
        g.bench_function(name, |b| {
            b.iter(|| preprocess_into(black_box(image), rect, size, &mut out).unwrap())
        });
    }
    g.bench_function("frame_4x224_small", |b| {
        b.iter(|| {
            clf.classify_tiles(black_box(view), TileGrid::QUADRANTS)
                .unwrap()
        })
    });

    // The same with a calibration: the map and each tile's colour bounds.
    let range = ColourRange {
        chroma: (0.02, 0.3),
        luma: (0.05, 0.6),
    };
    let cal = Calibration::new(vec![(0.01, 0.9), (0.05, 0.75), (0.12, 0.7)], 0.14)
        .unwrap()
        .with_colour_range(Some(range));
    clf.set_calibration(Some(cal));
    g.bench_function("frame_4x224_small_calibrated", |b| {
        b.iter(|| {
            clf.classify_tiles(black_box(view), TileGrid::QUADRANTS)
                .unwrap()
        })
    });

    // Training: a synthetic folder dataset of 112 x 112 images.
    let root = std::env::temp_dir().join(format!("vern-bench-classify-{}", std::process::id()));
    for class in VegetationClass::ALL {
        let dir = root.join(class.name());
        std::fs::create_dir_all(&dir).unwrap();
        for k in 0..8u32 {
            let img = image::RgbImage::from_fn(112, 112, |x, y| {
                image::Rgb([
                    (x * 2 + k) as u8,
                    (y * 3) as u8,
                    ((class.index() as u32 * 60 + x) ^ y) as u8,
                ])
            });
            img.save(dir.join(format!("{k}.png"))).unwrap();
        }
    }
    let ds = FolderDataset::open(&root).unwrap();
    let tc = TrainConfig {
        embedding: config(112),
        pairs_per_step: 8,
        val_fraction: 0.0,
        augment: Augment::FLIP_ONLY,
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(tc, &ds, &dev).unwrap();
    g.bench_function("train_step_8pairs_112", |b| {
        b.iter(|| trainer.step().unwrap())
    });
    // With the crops, rotations and colour jitter of the default augmentation.
    let tc = TrainConfig {
        augment: Augment::default(),
        ..tc
    };
    let mut trainer = Trainer::new(tc, &ds, &dev).unwrap();
    g.bench_function("train_step_8pairs_112_augmented", |b| {
        b.iter(|| trainer.step().unwrap())
    });

    // The optimiser alone, one update of MobileNetV3-Small's (width 1, 64-dimension
    // embedding) parameters from one batch's gradients: ours (one pass over the values a
    // parameter, in parallel) against candle-nn's AdamW (tensor ops), same settings.
    let ps = ParamStore::new(&dev, 2);
    let net = EmbeddingNet::new(config(112), ps.var_builder()).unwrap();
    let x = Tensor::randn(0f32, 1.0, (16, 3, 112, 112), &dev).unwrap();
    let e = net.embed(&x, true).unwrap();
    let d = pair_distance(&e.narrow(0, 0, 8).unwrap(), &e.narrow(0, 8, 8).unwrap()).unwrap();
    let y = Tensor::from_vec((0..8).map(|k| (k % 2) as f32).collect(), 8, &dev).unwrap();
    let grads = contrastive_loss(&d, &y, 1.0).unwrap().backward().unwrap();
    let mut ours = AdamW::new(ps.trainable(), 3e-3, 1e-4).unwrap();
    g.bench_function("adamw_step_ours", |b| b.iter(|| ours.step(&grads).unwrap()));
    let vars = ps.trainable().into_iter().map(|(_, v)| v).collect();
    let params = candle_nn::ParamsAdamW {
        lr: 3e-3,
        weight_decay: 1e-4,
        ..Default::default()
    };
    let mut theirs = <candle_nn::AdamW as candle_nn::Optimizer>::new(vars, params).unwrap();
    g.bench_function("adamw_step_candle_nn", |b| {
        b.iter(|| candle_nn::Optimizer::step(&mut theirs, &grads).unwrap())
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, classify_bench);

fn main() {
    set_threads(2);
    benches();
    Criterion::default().configure_from_args().final_summary();
}

/// candle reads `RAYON_NUM_THREADS` before every CPU matrix product and, unset, works the
/// count out from the system each time: set it once, first thing in `main`.
#[allow(unsafe_code)]
fn set_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: first thing in main, before any other thread exists.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
    }
}
