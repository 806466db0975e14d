//! The error type of vern-planner.

/// Everything that can go wrong in the planner: invalid configuration or malformed input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlannerError {
    /// A configuration value is out of its valid range (NaN included).
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// The goal is not finite.
    #[error("goal ({x}, {y}) is not finite")]
    InvalidGoal {
        /// Goal x, m.
        x: f64,
        /// Goal y, m.
        y: f64,
    },
    /// The current velocity is not finite.
    #[error("current velocity ({vx}, {vy}, {wz}) is not finite")]
    InvalidVelocity {
        /// Forward speed, m/s.
        vx: f64,
        /// Sideways speed, m/s.
        vy: f64,
        /// Yaw rate, rad/s.
        wz: f64,
    },
    /// The request's lethal threshold is NaN or not positive.
    #[error("lethal threshold {0} must be > 0 (inf: only INFINITY is lethal)")]
    InvalidLethalThreshold(f32),
    /// The cost map holds NaN or negative costs.
    #[error("cost map cell {index} holds {value}, not a cost (costs are >= 0 or +inf)")]
    InvalidCost {
        /// Row-major index of the cell.
        index: usize,
        /// The value found.
        value: f32,
    },
}

/// `Result` with [`PlannerError`] as its default error.
pub type Result<T, E = PlannerError> = std::result::Result<T, E>;

impl From<PlannerError> for vern_core::Error {
    fn from(e: PlannerError) -> Self {
        vern_core::Error::component(e)
    }
}

/// The shared checks of vern-core, under short names; their errors convert with `?`.
pub(crate) use vern_core::{require_non_negative as non_negative, require_positive as positive};
