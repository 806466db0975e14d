//! Training end to end on a small synthetic folder dataset: the loss falls, checkpoints
//! resume exactly, the exported classifier round trips and classifies tiles.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use vern_classify::*;
use vern_core::{RgbImageView, TileClassifier, TileGrid, VegetationClass};

/// Four textures the classes can only be told apart by (colours are random): vertical
/// stripes, horizontal stripes, a checkerboard, blobs.
fn texture(class: usize, k: u32) -> RgbImage {
    let h = |x: u32| x.wrapping_mul(2_654_435_761).rotate_left(13) ^ 0x9E37_79B9;
    let (ca, cb) = (h(k * 7 + 1), h(k * 7 + 2));
    let col = |c: u32| {
        Rgb([
            (c & 0xFF) as u8,
            ((c >> 8) & 0xFF) as u8,
            ((c >> 16) & 0xFF) as u8,
        ])
    };
    let period = 4 + (h(k) % 4);
    RgbImage::from_fn(40, 40, |x, y| {
        let on = match class {
            0 => (x / period) % 2 == 0,
            1 => (y / period) % 2 == 0,
            2 => ((x / period) + (y / period)) % 2 == 0,
            _ => h(x / 6 + 7 * (y / 6) + 97 * k) % 3 == 0,
        };
        if on { col(ca) } else { col(cb) }
    })
}

fn dataset(tag: &str, per_class: u32) -> PathBuf {
    let root = std::env::temp_dir().join(format!("vern-classify-{tag}-{}", std::process::id()));
    for (i, class) in VegetationClass::ALL.iter().enumerate() {
        let dir = root.join(class.name());
        std::fs::create_dir_all(&dir).unwrap();
        for k in 0..per_class {
            texture(i, k + 100 * i as u32)
                .save(dir.join(format!("{k:03}.png")))
                .unwrap();
        }
    }
    // An unreadable file is skipped and counted, not fatal.
    std::fs::write(root.join("bush").join("broken.png"), b"not a png").unwrap();
    root
}

fn small_config() -> TrainConfig {
    TrainConfig {
        embedding: EmbeddingConfig {
            backbone: MobileNetConfig {
                arch: Arch::Small,
                width: 0.25,
                num_classes: None,
                bn_momentum: 0.1,
            },
            dim: 16,
            input_size: 32,
        },
        pairs_per_step: 8,
        steps_per_epoch: 5,
        epochs: 2,
        lr: 3e-3,
        val_fraction: 0.2,
        refs_per_class: 4,
        seed: 3,
        ..TrainConfig::default()
    }
}

fn cleanup(p: &Path) {
    let _ = std::fs::remove_dir_all(p);
}

#[test]
fn the_loss_falls_and_bad_files_are_skipped() {
    let root = dataset("loss", 12);
    let ds = FolderDataset::open(&root).unwrap();
    let mut t = Trainer::new(small_config(), &ds, &best_device()).unwrap();
    let (train, val) = t.images();
    assert_eq!(train.skipped.len() + val.skipped.len(), 1);
    assert_eq!(train.len() + val.len(), 48);
    let losses: Vec<f32> = (0..40).map(|_| t.step().unwrap()).collect();
    let first: f32 = losses[..8].iter().sum::<f32>() / 8.0;
    let last: f32 = losses[32..].iter().sum::<f32>() / 8.0;
    assert!(last < 0.8 * first, "loss {first} -> {last}");
    let m = t.evaluate(&t.images().0.clone()).unwrap();
    assert!(m.accuracy > 0.4, "{m}");
    cleanup(&root);
}

#[test]
fn a_resumed_run_continues_exactly() {
    let root = dataset("resume", 6);
    let ds = FolderDataset::open(&root).unwrap();
    let ckpt = root.join("ckpt");
    let mut a = Trainer::new(small_config(), &ds, &best_device()).unwrap();
    a.run_epoch(|_, _, _| {}).unwrap();
    a.save_checkpoint(&ckpt).unwrap();
    let la = a.step().unwrap();
    let mut b = Trainer::resume(&ckpt, &ds, &best_device()).unwrap();
    assert_eq!((b.epoch(), b.steps()), (1, 5));
    let lb = b.step().unwrap();
    assert_eq!(la, lb);
    let (pa, pb) = (a.params().to_map().unwrap(), b.params().to_map().unwrap());
    for (name, ta) in &pa {
        let d = (ta - &pb[name])
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap();
        let d = d
            .to_dtype(vern_classify::candle_core::DType::F64)
            .unwrap()
            .to_scalar::<f64>()
            .unwrap();
        assert_eq!(d, 0.0, "{name}");
    }
    // A broken checkpoint is a typed error.
    std::fs::write(ckpt.join("checkpoint.json"), "{\"step\": 1}").unwrap();
    assert!(matches!(
        Trainer::resume(&ckpt, &ds, &best_device()),
        Err(ClassifyError::Checkpoint { .. })
    ));
    cleanup(&root);
}

#[test]
fn the_classifier_round_trips_and_classifies_tiles() {
    let root = dataset("clf", 6);
    let ds = FolderDataset::open(&root).unwrap();
    let mut t = Trainer::new(small_config(), &ds, &best_device()).unwrap();
    for _ in 0..5 {
        t.step().unwrap();
    }
    let mut c = t.classifier(DEFAULT_ALPHA).unwrap();
    let out = root.join("model");
    c.save(&out).unwrap();
    let mut d = VegetationClassifier::load(&out, &best_device()).unwrap();
    // A 2 x 2 mosaic of the four textures.
    let mut img = RgbImage::new(80, 80);
    for (i, (x, y)) in [(0, 0), (40, 0), (0, 40), (40, 40)].into_iter().enumerate() {
        image::imageops::replace(&mut img, &texture(i, 7), x, y);
    }
    let view = RgbImageView::new(80, 80, img.as_raw()).unwrap();
    let a = c.classify_tiles(view, TileGrid::QUADRANTS).unwrap();
    let b = d.classify(view, TileGrid::QUADRANTS).unwrap();
    assert_eq!(a.len(), 4);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.class, y.class);
        assert!((x.distance - y.distance).abs() < 1e-5);
        assert!((0.0..=1.0).contains(&x.distance));
        assert!((x.kappa - (-DEFAULT_ALPHA * x.distance).exp()).abs() < 1e-5);
    }
    // An image smaller than its grid is an error through the seam, not a panic.
    let tiny = vec![0u8; 3];
    let one = RgbImageView::new(1, 1, &tiny).unwrap();
    assert!(d.classify(one, TileGrid::QUADRANTS).is_err());
    // Missing files are typed errors.
    assert!(matches!(
        VegetationClassifier::load(root.join("nowhere"), &best_device()),
        Err(ClassifyError::Checkpoint { .. })
    ));
    cleanup(&root);
}

#[test]
fn datasets_without_a_class_are_rejected() {
    let root = std::env::temp_dir().join(format!("vern-classify-empty-{}", std::process::id()));
    std::fs::create_dir_all(root.join("sparse_grass")).unwrap();
    match FolderDataset::open(&root) {
        Err(ClassifyError::Dataset { reason, .. }) => {
            assert!(reason.contains("sparse_grass"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    cleanup(&root);
}

#[test]
fn a_folder_of_jpeg_photos_of_any_size_trains() {
    // JPEG (and WebP or BMP) files of several sizes, as a camera or phone writes them.
    let root = std::env::temp_dir().join(format!("vern-classify-jpeg-{}", std::process::id()));
    for (i, class) in VegetationClass::ALL.iter().enumerate() {
        let dir = root.join(class.name());
        std::fs::create_dir_all(&dir).unwrap();
        for k in 0..6u32 {
            let img = texture(i, k + 100 * i as u32);
            let img = image::imageops::resize(
                &img,
                40 + 13 * k,
                30 + 7 * k,
                image::imageops::FilterType::Triangle,
            );
            let ext = ["jpg", "JPEG", "jpg", "bmp", "jpg", "webp"][k as usize];
            img.save(dir.join(format!("{k:03}.{ext}"))).unwrap();
        }
    }
    let ds = FolderDataset::open(&root).unwrap();
    assert_eq!(ds.files().len(), 24);
    let mut t = Trainer::new(small_config(), &ds, &best_device()).unwrap();
    let (train, val) = t.images();
    assert_eq!(
        train.skipped.len() + val.skipped.len(),
        0,
        "every format decodes"
    );
    assert_eq!(train.len() + val.len(), 24);
    let loss = t.run_epoch(|_, _, _| {}).unwrap().loss;
    assert!(loss.is_finite(), "{loss}");
    cleanup(&root);
}
