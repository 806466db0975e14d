//! The JSON files of a classifier folder (`classifier.json`) and of a training checkpoint
//! (`checkpoint.json`), as serde specs. Every field is named and typed; a field this crate
//! does not know is refused by name, so that a typo in a hand-edited file is an error rather
//! than a default. Files of every earlier format still load: the fields they lack are
//! optional or have the default they were written with.
//!
//! The specs hold values as written; the checks that give them meaning (an architecture's
//! name, a calibration's knots, a configuration's ranges) stay with the types they build.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::arch::Arch;
use crate::augment::Augment;
use crate::calibrate::{Calibration, ColourRange};
use crate::embed::EmbeddingConfig;
use crate::net::MobileNetConfig;
use crate::train::TrainConfig;

/// A spec read from JSON; the error names the field it failed on
/// (`calibration.ood_distance: invalid type: string "far", expected f32`).
pub(crate) fn from_value<T: DeserializeOwned>(v: Value) -> Result<T, String> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." {
            inner.to_string()
        } else {
            format!("{path}: {inner}")
        }
    })
}

/// torchvision's batch-norm momentum, which files written before it was saved used.
fn default_bn_momentum() -> f64 {
    0.1
}

/// The architecture by its name.
fn arch(name: &str) -> Result<Arch, String> {
    Arch::parse(name).ok_or_else(|| format!("arch: {name:?} is not small or large"))
}

fn embedding(
    arch_name: &str,
    width: f64,
    bn_momentum: f64,
    dim: usize,
    input_size: usize,
) -> Result<EmbeddingConfig, String> {
    Ok(EmbeddingConfig {
        backbone: MobileNetConfig {
            arch: arch(arch_name)?,
            width,
            num_classes: None,
            bn_momentum,
        },
        dim,
        input_size,
    })
}

/// `classifier.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ClassifierSpec {
    /// 2 since the weights' digest; 1 before; absent in the first folders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<u64>,
    pub arch: String,
    pub width: f64,
    #[serde(default = "default_bn_momentum")]
    pub bn_momentum: f64,
    pub dim: usize,
    pub input_size: usize,
    /// Absent in the first folders: [`crate::DEFAULT_ALPHA`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_files: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_digest: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptation: Option<AdaptationSpec>,
}

/// An adapted classifier's record of what it was built with: the first
/// `original_references` references are its own, and `original_calibration` its calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AdaptationSpec {
    pub original_references: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub original_calibration: Option<CalibrationSpec>,
    pub held_out: usize,
    #[serde(default)]
    pub margin: f32,
}

impl ClassifierSpec {
    /// The spec of a classifier's network configuration and confidence.
    pub(crate) fn new(config: &EmbeddingConfig, alpha: f32) -> Self {
        Self {
            format: Some(2),
            arch: config.backbone.arch.name().to_owned(),
            width: config.backbone.width,
            bn_momentum: config.backbone.bn_momentum,
            dim: config.dim,
            input_size: config.input_size,
            alpha: Some(alpha),
            calibration: None,
            reference_files: None,
            weights_digest: None,
            adaptation: None,
        }
    }

    /// The network configuration it names.
    ///
    /// # Errors
    /// A sentence naming an architecture that is not small or large.
    pub(crate) fn embedding(&self) -> Result<EmbeddingConfig, String> {
        embedding(
            &self.arch,
            self.width,
            self.bn_momentum,
            self.dim,
            self.input_size,
        )
    }
}

/// A calibration: `knots` as `[distance, confidence]`, `ood_distance`, and the colour range
/// where it was fitted with one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CalibrationSpec {
    pub knots: Vec<[f32; 2]>,
    pub ood_distance: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour: Option<ColourSpec>,
}

/// A colour range: the lowest and highest mean chroma and luma.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ColourSpec {
    pub chroma: [f32; 2],
    pub luma: [f32; 2],
}

impl From<&Calibration> for CalibrationSpec {
    fn from(c: &Calibration) -> Self {
        Self {
            knots: c.knots().iter().map(|&(d, k)| [d, k]).collect(),
            ood_distance: c.ood_distance(),
            colour: c.colour_range().map(|r| ColourSpec {
                chroma: [r.chroma.0, r.chroma.1],
                luma: [r.luma.0, r.luma.1],
            }),
        }
    }
}

impl CalibrationSpec {
    /// The calibration, checked as [`Calibration::new`] checks it.
    ///
    /// # Errors
    /// [`crate::ClassifyError::Calibration`] for knots that break a rule, or a colour range
    /// whose lowest value lies above its highest.
    pub(crate) fn calibration(&self) -> crate::Result<Calibration> {
        let colour = match self.colour {
            None => None,
            Some(c) if c.chroma[0] <= c.chroma[1] && c.luma[0] <= c.luma[1] => Some(ColourRange {
                chroma: (c.chroma[0], c.chroma[1]),
                luma: (c.luma[0], c.luma[1]),
            }),
            Some(_) => {
                return Err(crate::ClassifyError::Calibration(
                    "colour: chroma and luma are each [lowest, highest]".into(),
                ));
            }
        };
        let knots = self.knots.iter().map(|&[d, k]| (d, k)).collect();
        Ok(Calibration::new(knots, self.ood_distance)?.with_colour_range(colour))
    }
}

/// The augmentations of a training run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AugmentSpec {
    pub flip: bool,
    pub min_crop_area: f64,
    pub max_rotation_deg: f64,
    pub jitter: f64,
}

impl From<Augment> for AugmentSpec {
    fn from(a: Augment) -> Self {
        Self {
            flip: a.flip,
            min_crop_area: a.min_crop_area,
            max_rotation_deg: a.max_rotation_deg,
            jitter: a.jitter,
        }
    }
}

impl From<AugmentSpec> for Augment {
    fn from(a: AugmentSpec) -> Self {
        Self {
            flip: a.flip,
            min_crop_area: a.min_crop_area,
            max_rotation_deg: a.max_rotation_deg,
            jitter: a.jitter,
        }
    }
}

/// A training run's configuration, in `checkpoint.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TrainConfigSpec {
    pub arch: String,
    pub width: f64,
    #[serde(default = "default_bn_momentum")]
    pub bn_momentum: f64,
    pub dim: usize,
    pub input_size: usize,
    pub pairs_per_step: usize,
    pub steps_per_epoch: usize,
    pub epochs: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub margin: f64,
    pub val_fraction: f64,
    pub refs_per_class: usize,
    /// Whether the run flips: all the first runs could do, kept beside `augment`.
    pub flip: bool,
    /// Absent in runs from before the other augmentations: they flipped or did nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augment: Option<AugmentSpec>,
    /// Absent in runs from before early stopping, which never stopped early.
    #[serde(default)]
    pub patience: usize,
    pub seed: u64,
}

impl From<&TrainConfig> for TrainConfigSpec {
    fn from(c: &TrainConfig) -> Self {
        let e = c.embedding;
        Self {
            arch: e.backbone.arch.name().to_owned(),
            width: e.backbone.width,
            bn_momentum: e.backbone.bn_momentum,
            dim: e.dim,
            input_size: e.input_size,
            pairs_per_step: c.pairs_per_step,
            steps_per_epoch: c.steps_per_epoch,
            epochs: c.epochs,
            lr: c.lr,
            weight_decay: c.weight_decay,
            margin: c.margin,
            val_fraction: c.val_fraction,
            refs_per_class: c.refs_per_class,
            flip: c.augment.flip,
            augment: Some(c.augment.into()),
            patience: c.patience,
            seed: c.seed,
        }
    }
}

impl TrainConfigSpec {
    /// The configuration (unchecked: [`TrainConfig::validate`] checks it).
    ///
    /// # Errors
    /// A sentence naming an architecture that is not small or large.
    pub(crate) fn config(&self) -> Result<TrainConfig, String> {
        Ok(TrainConfig {
            embedding: embedding(
                &self.arch,
                self.width,
                self.bn_momentum,
                self.dim,
                self.input_size,
            )?,
            pairs_per_step: self.pairs_per_step,
            steps_per_epoch: self.steps_per_epoch,
            epochs: self.epochs,
            lr: self.lr,
            weight_decay: self.weight_decay,
            margin: self.margin,
            val_fraction: self.val_fraction,
            refs_per_class: self.refs_per_class,
            augment: match self.augment {
                Some(a) => a.into(),
                None if self.flip => Augment::FLIP_ONLY,
                None => Augment::NONE,
            },
            patience: self.patience,
            seed: self.seed,
        })
    }
}

/// `checkpoint.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CheckpointSpec {
    /// 2 since checkpoints name their files; absent before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<u64>,
    pub step: u64,
    pub epoch: usize,
    /// The pair sampler's state, as a decimal string (a u64 does not survive every JSON
    /// reader as a number).
    pub rng_state: String,
    pub config: TrainConfigSpec,
    /// The weights and optimiser file; the first format used `checkpoint.safetensors`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_epoch: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_loss: Option<f64>,
    /// The best epoch's weights; the first format used `best.safetensors`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_weights: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_field_is_refused_by_name_at_every_level() {
        let ok = r#"{"arch": "small", "width": 0.5, "dim": 8, "input_size": 32}"#;
        let spec: ClassifierSpec = serde_json::from_str(ok).unwrap();
        assert_eq!(spec.bn_momentum, 0.1);
        assert_eq!((spec.format, spec.alpha), (None, None));
        for bad in [
            r#"{"arch": "small", "width": 0.5, "dim": 8, "input_size": 32, "alhpa": 2}"#,
            r#"{"arch": "small", "width": 0.5, "dim": 8, "input_size": 32,
                "calibration": {"knots": [[0.1, 0.9]], "ood_distance": 0.3, "odd": 1}}"#,
            r#"{"arch": "small", "width": 0.5, "dim": 8, "input_size": 32,
                "calibration": {"knots": [[0.1, 0.9]], "ood_distance": 0.3,
                                "colour": {"chroma": [0, 1], "luma": [0, 1], "hue": [0, 1]}}}"#,
        ] {
            let e = serde_json::from_str::<ClassifierSpec>(bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains("unknown field"), "{e}");
            let name = ["alhpa", "odd", "hue"]
                .into_iter()
                .find(|n| bad.contains(n));
            assert!(e.contains(name.unwrap()), "{e}");
        }
        let e = serde_json::from_str::<ClassifierSpec>(r#"{"arch": "small", "width": "wide"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid type"), "{e}");
        let v = serde_json::json!({"arch": "small", "width": 0.5, "dim": 8, "input_size": 32,
            "calibration": {"knots": [[0.1, 0.9]], "ood_distance": "far"}});
        let e = from_value::<ClassifierSpec>(v).unwrap_err();
        assert!(
            e.starts_with("calibration.ood_distance: invalid type"),
            "{e}"
        );
    }

    #[test]
    fn a_training_configuration_round_trips_and_old_runs_read_as_they_ran() {
        let c = TrainConfig {
            augment: Augment::default(),
            patience: 5,
            ..TrainConfig::default()
        };
        let text = serde_json::to_string(&TrainConfigSpec::from(&c)).unwrap();
        let back: TrainConfigSpec = serde_json::from_str(&text).unwrap();
        assert_eq!(back.config().unwrap(), c);
        // A run from before the other augmentations and early stopping.
        let mut v = serde_json::to_value(TrainConfigSpec::from(&c)).unwrap();
        let m = v.as_object_mut().unwrap();
        m.remove("augment");
        m.remove("patience");
        m.remove("bn_momentum");
        let old: TrainConfigSpec = serde_json::from_value(v).unwrap();
        let old = old.config().unwrap();
        assert_eq!(old.augment, Augment::FLIP_ONLY);
        assert_eq!(old.patience, 0);
        let mut v = serde_json::to_value(TrainConfigSpec::from(&c)).unwrap();
        v["augment"]["jiter"] = 0.1.into();
        let e = serde_json::from_value::<TrainConfigSpec>(v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("jiter"), "{e}");
    }

    #[test]
    fn a_calibration_round_trips_and_its_rules_still_hold() {
        let spec = CalibrationSpec {
            knots: vec![[0.1, 0.9], [0.4, 0.5]],
            ood_distance: 0.5,
            colour: Some(ColourSpec {
                chroma: [0.0, 0.2],
                luma: [-1.0, 1.0],
            }),
        };
        let cal = spec.calibration().unwrap();
        assert_eq!(CalibrationSpec::from(&cal), spec);
        let flipped = CalibrationSpec {
            colour: Some(ColourSpec {
                chroma: [0.2, 0.0],
                luma: [-1.0, 1.0],
            }),
            ..spec.clone()
        };
        assert!(flipped.calibration().is_err());
        let rising = CalibrationSpec {
            knots: vec![[0.1, 0.5], [0.4, 0.9]],
            ..spec
        };
        assert!(
            rising.calibration().is_err(),
            "confidence must not rise with distance"
        );
    }
}
