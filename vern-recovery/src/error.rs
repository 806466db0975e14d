//! The error type of vern-recovery.

/// Everything that can go wrong in recovery: invalid configuration or malformed input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecoveryError {
    /// A configuration value is out of its valid range (NaN included).
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A pose, goal or time handed to a behaviour is not finite.
    #[error("{what} is not finite")]
    NotFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// A fallback chain needs at least one fallback.
    #[error("a recovery chain needs at least one fallback")]
    EmptyChain,
}

/// `Result` with [`RecoveryError`] as its default error.
pub type Result<T, E = RecoveryError> = std::result::Result<T, E>;

impl From<RecoveryError> for vern_core::Error {
    fn from(e: RecoveryError) -> Self {
        vern_core::Error::component(e)
    }
}

/// The shared checks of vern-core, under short names; their errors convert with `?`.
pub(crate) use vern_core::{require_non_negative as non_negative, require_positive as positive};
