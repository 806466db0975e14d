//! The simulator's error type.

use std::path::PathBuf;

/// Everything that can go wrong in vern-sim.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value breaks its constraint.
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A command or time step handed to the robot is not finite (or the step not positive).
    #[error("bad robot input: {what} = {value}: {reason}")]
    BadInput {
        /// Which input.
        what: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A world file is not JSON at all (syntax error or truncated).
    #[error("world file is not valid JSON (line {line}, column {column}): {message}")]
    Json {
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What the JSON parser said.
        message: String,
    },
    /// A world file is JSON but a field is missing, of the wrong type, out of range or
    /// inconsistent with another.
    #[error("world file: {}{field}: {reason}", match (.object, .kind) {
        (Some(i), Some(k)) => format!("objects[{i}] ({k}): "),
        (Some(i), None) => format!("objects[{i}]: "),
        _ => String::new(),
    })]
    WorldField {
        /// The object's index in `objects`, or `None` for a top-level field.
        object: Option<usize>,
        /// The object's `kind`, when known.
        kind: Option<String>,
        /// The field, as a JSON path inside the object (`"circle.radius"`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A PNG could not be encoded or written.
    #[error("image {}: {source}", .path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: image::ImageError,
    },
}

/// `Result` with [`SimError`].
pub type Result<T, E = SimError> = core::result::Result<T, E>;

pub(crate) use vern_core::require_non_negative as non_negative;
pub(crate) use vern_core::require_positive as positive;
