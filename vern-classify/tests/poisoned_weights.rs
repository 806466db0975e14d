//! A classifier folder that could not classify truly is refused with the tensor or field that
//! is wrong; the committed weights still load.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use vern_classify::*;

fn committed() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small")
}

/// A copy of the committed folder with its tensors and JSON changed by `tensors` and `json`.
fn poisoned(
    tag: &str,
    tensors: impl FnOnce(&mut HashMap<String, Tensor>),
    json: impl FnOnce(&mut serde_json::Value),
) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vern-poisoned-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut map =
        read_safetensors(&committed().join("classifier.safetensors"), &Device::Cpu).unwrap();
    tensors(&mut map);
    write_safetensors(&dir.join("classifier.safetensors"), &map).unwrap();
    let text = std::fs::read_to_string(committed().join("classifier.json")).unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(&text).unwrap();
    json(&mut meta);
    std::fs::write(dir.join("classifier.json"), meta.to_string()).unwrap();
    dir
}

fn load(dir: &Path) -> Result<VegetationClassifier> {
    let r = VegetationClassifier::load(dir, &Device::Cpu);
    std::fs::remove_dir_all(dir).unwrap();
    r
}

/// `f` applied to the values of tensor `name`, kept in its shape.
fn edit(map: &mut HashMap<String, Tensor>, name: &str, f: impl FnOnce(&mut Vec<f32>)) {
    let t = &map[name];
    let shape = t.dims().to_vec();
    let mut v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    f(&mut v);
    map.insert(
        name.into(),
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap(),
    );
}

#[test]
fn the_committed_weights_load() {
    let c = VegetationClassifier::load(committed(), &Device::Cpu).unwrap();
    assert_eq!(c.net().config().dim, 64);
}

#[test]
fn nan_references_are_refused_naming_the_tensor() {
    let dir = poisoned(
        "nan-refs",
        |m| edit(m, "references.embeddings", |v| v[..64].fill(f32::NAN)),
        |_| {},
    );
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::BadTensorValue { name, index: 0, .. } if name == "references.embeddings"),
        "{e}"
    );
    assert!(e.to_string().contains("must be finite"), "{e}");
}

#[test]
fn a_non_finite_network_weight_is_refused_naming_the_tensor() {
    let dir = poisoned(
        "inf-weight",
        |m| edit(m, "embedding.weight", |v| v[5] = f32::INFINITY),
        |_| {},
    );
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::BadTensorValue { name, index: 5, .. } if name == "embedding.weight"),
        "{e}"
    );
}

#[test]
fn a_negative_running_variance_is_refused() {
    let dir = poisoned(
        "neg-var",
        |m| edit(m, "features.0.1.running_var", |v| v[0] = -0.5),
        |_| {},
    );
    let e = load(&dir).unwrap_err();
    assert!(e.to_string().contains("running variance"), "{e}");
}

#[test]
fn references_that_are_not_unit_vectors_are_refused() {
    let dir = poisoned(
        "long-refs",
        |m| {
            edit(m, "references.embeddings", |v| {
                v[64..128].iter_mut().for_each(|x| *x *= 2.0)
            })
        },
        |_| {},
    );
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::BadTensorValue { index: 1, value, .. } if (*value - 2.0).abs() < 1e-3),
        "{e}"
    );
}

#[test]
fn labels_that_are_no_class_index_are_refused() {
    for (tag, bad) in [
        ("frac", 0.7f32),
        ("neg", -1.0),
        ("big", 4.0),
        ("nan", f32::NAN),
    ] {
        let dir = poisoned(
            &format!("label-{tag}"),
            |m| edit(m, "references.labels", |v| v[2] = bad),
            |_| {},
        );
        let e = load(&dir).unwrap_err();
        assert!(
            matches!(&e, ClassifyError::BadTensorValue { name, index: 2, .. } if name == "references.labels"),
            "label {bad}: {e}"
        );
    }
}

#[test]
fn a_huge_dim_or_input_size_is_invalid_config_before_any_allocation() {
    for (field, value) in [("dim", 1u64 << 40), ("input_size", 1 << 40), ("dim", 0)] {
        let dir = poisoned(
            &format!("{field}-{value}"),
            |_| {},
            |j| j[field] = serde_json::json!(value),
        );
        let e = load(&dir).unwrap_err();
        assert!(
            matches!(&e, ClassifyError::InvalidConfig(v) if v.field == field),
            "{field} = {value}: {e}"
        );
    }
}

#[test]
fn a_dim_the_tensors_do_not_have_is_a_shape_mismatch() {
    let dir = poisoned("dim-32", |_| {}, |j| j["dim"] = serde_json::json!(32));
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::ShapeMismatch { name, .. } if name == "references.embeddings"),
        "{e}"
    );
}

/// Width 16 asks for a network about 200 times the file's: it fails on the first tensor the
/// file holds in another shape, building nothing of its own.
#[test]
fn a_width_the_file_does_not_hold_fails_on_its_first_tensor() {
    let dir = poisoned("width-16", |_| {}, |j| j["width"] = serde_json::json!(16.0));
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::ShapeMismatch { name, .. } if name == "features.0.0.weight"),
        "{e}"
    );
}

#[test]
fn a_missing_tensor_is_named() {
    let dir = poisoned(
        "missing",
        |m| {
            m.remove("features.3.block.0.1.bias");
        },
        |_| {},
    );
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::MissingTensor { name, .. } if name == "features.3.block.0.1.bias"),
        "{e}"
    );
}

#[test]
fn an_unknown_format_or_a_non_numeric_alpha_is_refused() {
    let dir = poisoned("format", |_| {}, |j| j["format"] = serde_json::json!(3));
    assert!(load(&dir).unwrap_err().to_string().contains("format"));
    // A calibration that is not one: an out-of-distribution distance that is no number.
    let dir = poisoned(
        "calibration",
        |_| {},
        |j| j["calibration"]["ood_distance"] = serde_json::json!("far"),
    );
    assert!(load(&dir).unwrap_err().to_string().contains("ood_distance"));
    // A field this crate does not know (a typo of a hand edit) is named, at any depth.
    let dir = poisoned("typo", |_| {}, |j| j["alhpa"] = serde_json::json!(2.0));
    let e = load(&dir).unwrap_err().to_string();
    assert!(e.contains("unknown field `alhpa`"), "{e}");
    let dir = poisoned(
        "typo-cal",
        |_| {},
        |j| j["calibration"]["ood_distanse"] = serde_json::json!(0.3),
    );
    let e = load(&dir).unwrap_err().to_string();
    assert!(
        e.contains("calibration") && e.contains("ood_distanse"),
        "{e}"
    );
    let dir = poisoned("alpha", |_| {}, |j| j["alpha"] = serde_json::json!("two"));
    assert!(load(&dir).unwrap_err().to_string().contains("alpha"));
    let dir = poisoned(
        "alpha-neg",
        |_| {},
        |j| j["alpha"] = serde_json::json!(-1.0),
    );
    assert!(matches!(
        load(&dir).unwrap_err(),
        ClassifyError::InvalidConfig(_)
    ));
}

/// A sparse file over the bound: refused from its length, never read.
#[test]
fn a_weights_file_over_the_size_bound_is_refused_before_it_is_read() {
    let dir = poisoned("huge", |_| {}, |_| {});
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join("classifier.safetensors"))
        .unwrap();
    f.set_len(MAX_WEIGHTS_BYTES + 1).unwrap();
    let e = load(&dir).unwrap_err();
    assert!(
        matches!(&e, ClassifyError::WeightsFile { reason, .. } if reason.contains("more than")),
        "{e}"
    );
}
