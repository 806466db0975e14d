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
    // A classifier.json beside weights it was not written with (another run's, or a save
    // cut between its two files) is refused, from the folder and from bytes; one without a
    // digest, as written before the digest existed, loads.
    t.step().unwrap();
    let other = root.join("other");
    t.classifier(DEFAULT_ALPHA).unwrap().save(&other).unwrap();
    std::fs::copy(
        other.join("classifier.safetensors"),
        out.join("classifier.safetensors"),
    )
    .unwrap();
    let refused = |e: Result<VegetationClassifier, ClassifyError>| match e {
        Err(ClassifyError::Checkpoint { reason, .. }) => reason.contains("weights_digest"),
        _ => false,
    };
    assert!(refused(VegetationClassifier::load(&out, &best_device())));
    let json = std::fs::read(out.join("classifier.json")).unwrap();
    let weights = std::fs::read(out.join("classifier.safetensors")).unwrap();
    assert!(refused(VegetationClassifier::from_bytes(
        &json,
        &weights,
        &best_device()
    )));
    let mut meta: serde_json::Value = serde_json::from_slice(&json).unwrap();
    meta.as_object_mut().unwrap().remove("weights_digest");
    std::fs::write(out.join("classifier.json"), meta.to_string()).unwrap();
    assert!(VegetationClassifier::load(&out, &best_device()).is_ok());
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
    // Two epochs with the full augmentations and early stopping, references from a folder
    // of their own, calibration on the validation split, and the saved classifier run on a
    // JPEG photo of its own.
    for _ in 0..2 {
        let r = t.run_epoch(|_, _, _| {}).unwrap();
        assert!(
            r.loss.is_finite() && r.val_loss.is_some_and(f64::is_finite),
            "{r:?}"
        );
    }
    let refs_root = root.join("refs");
    for (i, class) in VegetationClass::ALL.iter().enumerate() {
        let dir = refs_root.join(class.name());
        std::fs::create_dir_all(&dir).unwrap();
        texture(i, 500 + i as u32)
            .save(dir.join("ref.jpg"))
            .unwrap();
    }
    let refs = FolderDataset::open(&refs_root).unwrap();
    t.set_reference_images(ImageSet::load(refs.files(), 32))
        .unwrap();
    assert!(
        t.set_reference_images(ImageSet::load(refs.files(), 48))
            .is_err()
    );
    t.restore_best().unwrap();
    let (c, _) = t
        .calibrated_classifier(DEFAULT_ALPHA, CalibrationConfig::default())
        .unwrap();
    let out = root.join("model");
    c.save(&out).unwrap();
    let mut d = VegetationClassifier::load(&out, &best_device()).unwrap();
    assert_eq!(d.references().sources(), ["ref.jpg"; 4]);
    mosaic().save(root.join("view.jpg")).unwrap();
    let photo = image::open(root.join("view.jpg")).unwrap().to_rgb8();
    let view = RgbImageView::new(80, 80, photo.as_raw()).unwrap();
    let tiles = d.classify(view, TileGrid::QUADRANTS).unwrap();
    assert_eq!(tiles.len(), 4);
    assert!(tiles.iter().all(|t| (0.0..=1.0).contains(&t.kappa)));
    cleanup(&root);
}

#[test]
fn early_stopping_keeps_the_epoch_of_least_validation_loss() {
    let root = dataset("early", 8);
    let ds = FolderDataset::open(&root).unwrap();
    let cfg = TrainConfig {
        patience: 2,
        epochs: 10,
        lr: 2e-2,
        ..small_config()
    };
    let mut t = Trainer::new(cfg, &ds, &best_device()).unwrap();
    let mut losses: Vec<f64> = Vec::new();
    while t.epoch() < cfg.epochs && !t.should_stop() {
        let r = t.run_epoch(|_, _, _| {}).unwrap();
        let l = r
            .val_loss
            .expect("a validation split gives a validation loss");
        let best_so_far = losses.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(
            r.best,
            l < best_so_far,
            "epoch {}: {l} after {losses:?}",
            r.epoch
        );
        losses.push(l);
    }
    let (epoch, loss) = t.best_epoch().unwrap();
    assert_eq!(loss, losses.iter().copied().fold(f64::INFINITY, f64::min));
    assert_eq!(losses[epoch - 1], loss);
    // It stops exactly `patience` epochs after the best one, or runs out of epochs.
    if t.should_stop() {
        assert_eq!(t.epoch(), epoch + 2);
    } else {
        assert_eq!(t.epoch(), cfg.epochs);
    }
    // Restoring gives back the best epoch's network: its validation loss again.
    assert_eq!(t.restore_best().unwrap(), Some(epoch));
    let again = t.validation_loss().unwrap().unwrap();
    assert!((again - loss).abs() < 1e-5, "{again} vs {loss}");
    cleanup(&root);
}

/// A 2 x 2 mosaic of the four textures.
fn mosaic() -> RgbImage {
    let mut img = RgbImage::new(80, 80);
    for (i, (x, y)) in [(0, 0), (40, 0), (0, 40), (40, 40)].into_iter().enumerate() {
        image::imageops::replace(&mut img, &texture(i, 7), x, y);
    }
    img
}

#[test]
fn a_calibrated_classifier_keeps_its_calibration_and_old_folders_still_load() {
    let root = dataset("cal", 10);
    let ds = FolderDataset::open(&root).unwrap();
    let mut t = Trainer::new(small_config(), &ds, &best_device()).unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    let (c, cal) = t
        .calibrated_classifier(DEFAULT_ALPHA, CalibrationConfig::default())
        .unwrap();
    assert_eq!(c.calibration(), Some(&cal));
    let out = root.join("model");
    c.save(&out).unwrap();
    let mut d = VegetationClassifier::load(&out, &best_device()).unwrap();
    assert_eq!(d.calibration(), Some(&cal));
    // The references' files are saved with the weights: four training images a class.
    let sources = d.references().sources().to_vec();
    assert_eq!(sources.len(), 16);
    assert!(sources.iter().all(|s| s.ends_with(".png")), "{sources:?}");
    let img = mosaic();
    let view = RgbImageView::new(80, 80, img.as_raw()).unwrap();
    for tile in d.classify(view, TileGrid::QUADRANTS).unwrap() {
        // The map's confidence, or the chance level where the tile is out of distribution.
        let map = cal.confidence(tile.distance, None);
        assert!(
            tile.kappa == map || tile.kappa == map.min(OOD_CONFIDENCE),
            "{tile:?}"
        );
    }
    // A folder from before calibration (format 1, no calibration): kappa = exp(-alpha d).
    let json_path = out.join("classifier.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    let obj = meta.as_object_mut().unwrap();
    obj.remove("calibration");
    obj.remove("reference_files");
    obj.insert("format".into(), 1.into());
    std::fs::write(&json_path, meta.to_string()).unwrap();
    let mut old = VegetationClassifier::load(&out, &best_device()).unwrap();
    assert!(old.calibration().is_none() && old.references().sources().is_empty());
    for tile in old.classify(view, TileGrid::QUADRANTS).unwrap() {
        assert!((tile.kappa - (-DEFAULT_ALPHA * tile.distance).exp()).abs() < 1e-6);
    }
    // A calibration whose confidence rises with distance is refused, naming the file.
    obj_insert(
        &json_path,
        "calibration",
        serde_json::json!({"knots": [[0.1, 0.3], [0.4, 0.9]], "ood_distance": 0.5}),
    );
    match VegetationClassifier::load(&out, &best_device()) {
        Err(ClassifyError::Checkpoint { path, reason }) => {
            assert!(
                path.ends_with("classifier.json") && reason.contains("knot 1"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    cleanup(&root);
}

/// Sets `key` of the JSON object in `path` to `value`.
fn obj_insert(path: &Path, key: &str, value: serde_json::Value) {
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    meta[key] = value;
    std::fs::write(path, meta.to_string()).unwrap();
}
