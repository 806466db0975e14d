//! Parity with torchvision's MobileNetV3, from the fixtures `tools/torchvision_fixture.py`
//! writes: eval-mode features and logits, train-mode features and running statistics, and
//! the siamese loss and gradients, each to 1e-4 relative.

use std::collections::HashMap;
use std::path::PathBuf;

use candle_core::Tensor;
use vern_classify::*;

fn fixture(name: &str) -> HashMap<String, Tensor> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name);
    read_safetensors(&path, &best_device()).unwrap()
}

/// Largest |a - b| over the largest |b| (relative to the tensor's scale).
fn rel_err(a: &Tensor, b: &Tensor) -> f32 {
    assert_eq!(a.dims(), b.dims());
    let diff = (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    let scale = b
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap()
        .max(1e-6);
    diff / scale
}

fn net(arch: Arch, width: f64, weights: &str) -> (ParamStore, MobileNetV3) {
    let mut ps = ParamStore::new(&best_device(), 0);
    let config = MobileNetConfig {
        arch,
        width,
        num_classes: Some(10),
        bn_momentum: BN_MOMENTUM,
    };
    let net = MobileNetV3::new(config, ps.var_builder()).unwrap();
    let unused = ps.load_from(&fixture(weights), "").unwrap();
    assert!(
        unused.iter().all(|k| k.starts_with("embedding.")),
        "{unused:?}"
    );
    (ps, net)
}

fn check(arch: Arch, width: f64, name: &str) {
    let (ps, net) = net(arch, width, &format!("{name}.safetensors"));
    let io = fixture(&format!("{name}_io.safetensors"));
    let x = &io["input"];
    let out = net.forward(x, false).unwrap();
    let e = rel_err(&out.features, &io["eval_features"]);
    assert!(e < 1e-4, "{name} eval features: {e}");
    let e = rel_err(out.logits.as_ref().unwrap(), &io["eval_logits"]);
    assert!(e < 1e-4, "{name} eval logits: {e}");
    let train = net.forward(x, true).unwrap();
    let e = rel_err(&train.features, &io["train_features"]);
    assert!(e < 1e-4, "{name} train features: {e}");
    let mut checked = 0;
    for (k, want) in &io {
        for (stat, suffix) in [
            ("train_running_mean.", "running_mean"),
            ("train_running_var.", "running_var"),
        ] {
            if let Some(bn) = k.strip_prefix(stat) {
                let got = ps.tensor(&format!("{bn}.{suffix}")).unwrap();
                let e = rel_err(&got, want);
                assert!(e < 1e-4, "{name} {k}: {e}");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 4);
}

#[test]
fn small_width_half_matches_torchvision() {
    check(Arch::Small, 0.5, "small_w050");
}

#[test]
fn large_width_035_matches_torchvision() {
    check(Arch::Large, 0.35, "large_w035");
}

#[test]
fn a_checkpoint_through_candle_nns_own_var_builder_gives_torchvisions_logits() {
    // The candle way: the checkpoint's tensors straight into a VarBuilder, no store.
    let vb = candle_nn::VarBuilder::from_tensors(
        fixture("small_w050.safetensors"),
        candle_core::DType::F32,
        &best_device(),
    );
    let config = MobileNetConfig {
        arch: Arch::Small,
        width: 0.5,
        num_classes: Some(10),
        bn_momentum: BN_MOMENTUM,
    };
    let net = MobileNetV3::new(config, vb).unwrap();
    let io = fixture("small_w050_io.safetensors");
    let out = net.forward(&io["input"], false).unwrap();
    let e = rel_err(out.logits.as_ref().unwrap(), &io["eval_logits"]);
    assert!(e < 1e-4, "eval logits: {e}");
    // A builder that lacks a tensor is an error naming it.
    let mut partial = fixture("small_w050.safetensors");
    partial.remove("features.3.block.1.0.weight");
    let vb = candle_nn::VarBuilder::from_tensors(partial, candle_core::DType::F32, &best_device());
    let err = MobileNetV3::new(config, vb).unwrap_err().to_string();
    assert!(err.contains("features.3.block.1.0.weight"), "{err}");
}

#[test]
fn siamese_loss_and_gradients_match() {
    let mut ps = ParamStore::new(&best_device(), 0);
    let config = EmbeddingConfig {
        backbone: MobileNetConfig {
            arch: Arch::Small,
            width: 0.5,
            num_classes: None,
            bn_momentum: BN_MOMENTUM,
        },
        dim: 16,
        input_size: 64,
    };
    let net = EmbeddingNet::new(config, ps.var_builder()).unwrap();
    let unused = ps
        .load_from(&fixture("small_w050.safetensors"), "")
        .unwrap();
    assert!(
        unused.iter().all(|k| k.starts_with("classifier.")),
        "{unused:?}"
    );
    let io = fixture("small_w050_io.safetensors");
    let e = net.embed(&io["siamese_input"], true).unwrap();
    let (a, b) = (e.narrow(0, 0, 2).unwrap(), e.narrow(0, 2, 2).unwrap());
    let y = Tensor::new(&[1f32, 0.0], &best_device()).unwrap();
    let loss = contrastive_loss(&pair_distance(&a, &b).unwrap(), &y, 1.0).unwrap();
    let err = rel_err(&loss.reshape(1).unwrap(), &io["loss"]);
    assert!(err < 1e-4, "loss: {err}");
    let grads = loss.backward().unwrap();
    let mut n = 0;
    for (name, var) in ps.trainable() {
        if let Some(want) = io.get(&format!("grad.{name}")) {
            let got = grads.get(var.as_tensor()).unwrap();
            let err = rel_err(got, want);
            assert!(err < 1e-4, "grad {name}: {err}");
            n += 1;
        }
    }
    assert_eq!(n, 5);
}

#[test]
fn weight_errors_name_the_tensor() {
    let mut ps = ParamStore::new(&best_device(), 0);
    let config = MobileNetConfig {
        arch: Arch::Small,
        width: 0.5,
        num_classes: Some(10),
        bn_momentum: BN_MOMENTUM,
    };
    MobileNetV3::new(config, ps.var_builder()).unwrap();
    let mut w = fixture("small_w050.safetensors");
    w.remove("features.3.block.1.1.running_var");
    match ps.load_from(&w, "") {
        Err(ClassifyError::MissingTensor { name, expected }) => {
            assert_eq!(name, "features.3.block.1.1.running_var");
            assert_eq!(expected, vec![48]);
        }
        other => panic!("{other:?}"),
    }
    // A Large checkpoint into a Small network: the first differing shape is named.
    let large = fixture("large_w035.safetensors");
    let err = ps.load_from(&large, "").unwrap_err();
    assert!(
        matches!(
            err,
            ClassifyError::ShapeMismatch { .. } | ClassifyError::MissingTensor { .. }
        ),
        "{err}"
    );
    // Not safetensors, truncated: errors, not panics.
    let dir = std::env::temp_dir().join(format!("vern-classify-w-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.safetensors");
    std::fs::write(&junk, b"definitely not safetensors").unwrap();
    assert!(matches!(
        read_safetensors(&junk, &best_device()),
        Err(ClassifyError::WeightsFile { .. })
    ));
    let full = std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/small_w050.safetensors"),
    )
    .unwrap();
    let cut = dir.join("cut.safetensors");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    assert!(matches!(
        read_safetensors(&cut, &best_device()),
        Err(ClassifyError::WeightsFile { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn any_input_size_runs_and_bad_inputs_are_errors() {
    let (_, net) = net(Arch::Small, 0.5, "small_w050.safetensors");
    for (h, w) in [(1, 1), (17, 23), (96, 72)] {
        let x = Tensor::zeros((1, 3, h, w), candle_core::DType::F32, &best_device()).unwrap();
        let out = net.forward(&x, false).unwrap();
        assert_eq!(out.features.dims(), &[1, 288]);
    }
    let bad = Tensor::zeros((1, 4, 16, 16), candle_core::DType::F32, &best_device()).unwrap();
    assert!(matches!(
        net.forward(&bad, false),
        Err(ClassifyError::Input(_))
    ));
    let empty = Tensor::zeros((0, 3, 16, 16), candle_core::DType::F32, &best_device()).unwrap();
    assert!(matches!(
        net.forward(&empty, false),
        Err(ClassifyError::Input(_))
    ));
}

/// `train --backbone`: a torchvision checkpoint starts the backbone (every `features.*`
/// tensor equals the file's before the first step), the projection starts fresh, the head
/// is left unused, and training moves the loaded backbone. A checkpoint of another width is
/// refused, naming the tensor, and changes nothing.
#[test]
fn training_starts_from_a_torchvision_backbone() {
    let root = std::env::temp_dir().join(format!("vern-backbone-{}", std::process::id()));
    for (i, class) in vern_core::VegetationClass::ALL.iter().enumerate() {
        let dir = root.join(class.name());
        std::fs::create_dir_all(&dir).unwrap();
        for k in 0..4u32 {
            let img = image::RgbImage::from_fn(24, 24, |x, y| {
                let v = ((x * (i as u32 + 1) + y * k) % 7 * 36) as u8;
                image::Rgb([v, 255 - v, (i * 60) as u8])
            });
            img.save(dir.join(format!("{k}.png"))).unwrap();
        }
    }
    let ds = FolderDataset::open(&root).unwrap();
    let config = TrainConfig {
        embedding: EmbeddingConfig {
            backbone: MobileNetConfig {
                arch: Arch::Small,
                width: 0.5,
                num_classes: None,
                bn_momentum: BN_MOMENTUM,
            },
            dim: 16,
            input_size: 32,
        },
        steps_per_epoch: 1,
        pairs_per_step: 4,
        val_fraction: 0.25,
        refs_per_class: 2,
        ..TrainConfig::default()
    };
    let weights = fixture("small_w050.safetensors");
    let first = "features.0.0.weight";
    let mut t = Trainer::new(config, &ds, &best_device()).unwrap();
    assert!(rel_err(&t.params().tensor(first).unwrap(), &weights[first]) > 0.1);
    let unused = t.load_backbone(&weights).unwrap();
    assert!(
        unused.iter().all(|k| !k.starts_with("features.")),
        "{unused:?}"
    );
    assert!(
        unused.iter().any(|k| k.starts_with("classifier.")),
        "{unused:?}"
    );
    for (name, _, _) in t.params().names() {
        let got = t.params().tensor(&name).unwrap();
        if name.starts_with("features.") {
            assert_eq!(rel_err(&got, &weights[&name]), 0.0, "{name}");
        } else if let Some(w) = weights.get(&name) {
            assert!(
                rel_err(&got, w) > 0.1,
                "{name} was loaded but should start fresh"
            );
        }
    }
    t.run_epoch(|_, _, _| {}).unwrap();
    assert!(rel_err(&t.params().tensor(first).unwrap(), &weights[first]) > 0.0);
    let mut narrow = Trainer::new(
        TrainConfig {
            embedding: EmbeddingConfig {
                backbone: MobileNetConfig {
                    width: 0.25,
                    ..config.embedding.backbone
                },
                ..config.embedding
            },
            ..config
        },
        &ds,
        &best_device(),
    )
    .unwrap();
    let before = narrow.params().tensor(first).unwrap();
    match narrow.load_backbone(&weights) {
        Err(ClassifyError::ShapeMismatch { name, .. }) => assert!(name.starts_with("features.")),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        rel_err(&narrow.params().tensor(first).unwrap(), &before),
        0.0
    );
    let _ = std::fs::remove_dir_all(&root);
}
