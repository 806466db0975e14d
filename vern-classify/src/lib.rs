//! # vern-classify
//!
//! The few-shot vegetation classifier of VERN-rs (the VERN paper's "Vegetation
//! Classification"): image tiles are embedded by a siamese MobileNetV3 and classified by
//! their distance to cached references of the four classes (sparse grass, dense grass,
//! bush, tree).
//!
//! - [`MobileNetV3`] ([`MobileNetConfig`], [`Arch`], [`Layout`]): torchvision's
//!   `mobilenet_v3_small` / `mobilenet_v3_large`, any width multiplier and input size, batch
//!   norm with torchvision's eps 1e-3; built from a candle-nn `VarBuilder` under
//!   torchvision's state_dict names (`features.N.block.M...`), so a converted torchvision
//!   checkpoint loads through any candle-nn builder or [`ParamStore::load_from`]; a missing
//!   tensor or a wrong shape is an error that names it. [`ParamStore`] is the builder's
//!   backend for training: seeded initial weights in creation order, buffers apart.
//! - [`EmbeddingNet`]: backbone, global pooling, a linear projection to `D` dimensions, L2
//!   normalisation; [`contrastive_loss`] `y d^2 + (1 - y) max(margin - d, 0)^2`.
//! - [`Trainer`] ([`TrainConfig`], [`FolderDataset`], [`Augment`], [`AdamW`], [`Metrics`]):
//!   balanced seeded pairs from `root/<class>/*.png`, flips, crops, rotations and colour
//!   jitter, batch norm in training mode, a validation split with early stopping on its
//!   loss, a backbone from a torchvision checkpoint ([`Trainer::load_backbone`]),
//!   checkpoints that resume exactly, accuracy, macro F1 and the confusion matrix.
//! - [`VegetationClassifier`] ([`ReferenceSet`]): per frame, each tile resized and
//!   normalised, embedded in one batch, `V[i][j] = min_r ||q_i - r|| / 2` over the references
//!   of class `j`, `v_i = argmin_j V[i][j]`, `d_i = V[i][v_i]`, and the confidence
//!   `kappa_i`: its [`Calibration`]'s (a monotone map from `d_i` fitted on held-out tiles,
//!   the chance level for a tile unlike all of them), else `exp(-alpha d_i)`; it implements
//!   [`vern_core::TileClassifier`].
//! - [`Reliability`]: the expected calibration error of a set of confidences; [`report`]
//!   draws its reliability diagram and a grid of labelled tiles.
//!
//! Depthwise convolutions run as one custom operation with its backward pass (candle runs a
//! grouped convolution as one convolution a group), 1 x 1 convolutions as one matrix
//! product. Set `RAYON_NUM_THREADS` before the first tensor operation: candle reads it before
//! every CPU matrix product and, unset, works the thread count out from the system each time.
//!
//! # Examples
//! ```
//! use vern_classify::candle_core::{Device, Tensor};
//! use vern_classify::{Arch, EmbeddingConfig, EmbeddingNet, MobileNetConfig, ParamStore};
//!
//! let ps = ParamStore::new(&Device::Cpu, 0);
//! let config = EmbeddingConfig {
//!     backbone: MobileNetConfig { arch: Arch::Small, width: 0.25, ..MobileNetConfig::default() },
//!     dim: 16,
//!     input_size: 32,
//! };
//! let net = EmbeddingNet::new(config, ps.var_builder())?;
//! let x = Tensor::zeros((2, 3, 32, 32), vern_classify::candle_core::DType::F32, &Device::Cpu)?;
//! let e = net.embed(&x, false)?;
//! assert_eq!(e.dims(), &[2, 16]);
//! # Ok::<(), vern_classify::ClassifyError>(())
//! ```
//!
//! # Features
//! - `cuda`: candle's CUDA backend (the depthwise convolution then runs as candle's grouped
//!   convolution).
//! - `cli`: the `vern-classify` command (`cargo install vern-classify --features cli`:
//!   `train`, `calibrate`, `refs`, `report`, `classify`), whose bodies are [`cli`]'s
//!   functions, and the [`progress`] bar it draws.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod adapt;
mod arch;
mod augment;
mod calibrate;
mod classifier;
#[cfg(feature = "cli")]
pub mod cli;
mod data;
mod device;
mod embed;
mod error;
mod files;
mod metrics;
mod net;
mod ops;
mod params;
#[cfg(feature = "cli")]
pub mod progress;
pub mod report;
mod rng;
mod spec;
mod train;

pub use adapt::{ADAPT_MIN_HELD_OUT, AdaptationSummary, DEFAULT_EXPERIENCE_MARGIN};
pub use arch::{Arch, BlockSpec, Layout, make_divisible};
pub use augment::Augment;
pub use calibrate::{
    Calibration, CalibrationConfig, ColourRange, OOD_CONFIDENCE, Reliability, ReliabilityBin,
    TileColour,
};
pub use candle_core;
pub use candle_nn;
pub use classifier::{DEFAULT_ALPHA, ReferenceSet, VegetationClassifier};
pub use data::{
    FolderDataset, IMAGE_EXTENSIONS, IMAGENET_MEAN, IMAGENET_STD, ImageSet, LabelledFile,
    preprocess_into,
};
pub use device::{DeviceChoice, ParseDeviceError};
pub use embed::{EmbeddingConfig, EmbeddingNet, contrastive_loss, pair_distance};
pub use error::{ClassifyError, Result};
pub use files::weights_digest;
pub use metrics::{ClassScores, Metrics};
pub use net::{BN_EPS, BN_MOMENTUM, MobileNetConfig, MobileNetOutput, MobileNetV3};
pub use params::{
    MAX_WEIGHTS_BYTES, ParamKind, ParamStore, check_values, read_safetensors, write_safetensors,
};
pub use train::{AdamW, EpochReport, TrainConfig, Trainer};

/// The device the examples and tests run on: the first CUDA GPU when the crate is built with
/// the `cuda` feature and one is present, else the CPU.
pub fn best_device() -> candle_core::Device {
    #[cfg(feature = "cuda")]
    {
        if let Ok(d) = candle_core::Device::cuda_if_available(0) {
            return d;
        }
    }
    candle_core::Device::Cpu
}
