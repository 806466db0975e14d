//! The classifier's error type.

use std::path::PathBuf;

/// Everything that can go wrong in vern-classify.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    /// A configuration value breaks its constraint.
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A weights file lacks a tensor the network needs.
    #[error("weights: missing tensor {name} (expected shape {expected:?})")]
    MissingTensor {
        /// The tensor's name, as torchvision's state_dict spells it.
        name: String,
        /// The shape the network expects.
        expected: Vec<usize>,
    },
    /// A tensor of a weights file holds a value it may not: NaN or infinite, a negative
    /// running variance, a reference that is not a unit vector, a label that is no class.
    #[error("weights: tensor {name} holds {value} at index {index}: {reason}")]
    BadTensorValue {
        /// The tensor's name.
        name: String,
        /// The flat index of the value (the row, for a reference's length).
        index: usize,
        /// The value (the row's length, for a reference).
        value: f32,
        /// What it must be instead.
        reason: &'static str,
    },
    /// A tensor of a weights file has the wrong shape.
    #[error("weights: tensor {name} has shape {got:?}, the network expects {expected:?}")]
    ShapeMismatch {
        /// The tensor's name.
        name: String,
        /// The shape the network expects.
        expected: Vec<usize>,
        /// The shape in the file.
        got: Vec<usize>,
    },
    /// A weights or checkpoint file is not a readable safetensors file (truncated, not
    /// safetensors, unreadable).
    #[error("{}: not a readable safetensors file: {reason}", .path.display())]
    WeightsFile {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A checkpoint's JSON is missing, malformed or inconsistent with its weights.
    #[error("{}: bad checkpoint metadata: {reason}", .path.display())]
    Checkpoint {
        /// The JSON file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A dataset folder cannot be used (missing class folders, too few images).
    #[error("dataset {}: {reason}", .root.display())]
    Dataset {
        /// The dataset's root folder.
        root: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// An image could not be read or decoded.
    #[error("image {}: {source}", .path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The reference set is empty for a class, or holds embeddings of another dimension.
    #[error("references: {0}")]
    References(String),
    /// A calibration that cannot be fitted (too few tiles) or whose knots break a rule.
    #[error("calibration: {0}")]
    Calibration(String),
    /// A device that cannot be opened (a GPU in a build without CUDA, or one CUDA cannot
    /// open).
    #[error("device: {0}")]
    Device(String),
    /// An input tensor or image of the wrong shape.
    #[error("input: {0}")]
    Input(String),
    /// An error of the tensor library.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// An error of vern-core (an image the tile grid cannot cut).
    #[error(transparent)]
    Core(#[from] vern_core::Error),
}

/// `Result` with [`ClassifyError`].
pub type Result<T, E = ClassifyError> = core::result::Result<T, E>;

pub(crate) use vern_core::require_positive as positive;
