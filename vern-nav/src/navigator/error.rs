//! The navigator's error type.

use vern_costmap::CostmapError;

/// What can go wrong in a navigator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NavigatorError {
    /// A configuration value breaks a constraint.
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A sensor frame or goal holds a NaN or infinite value, or time went backwards.
    #[error("bad input: {0}")]
    BadInput(&'static str),
    /// The cost-map pipeline refused its input or configuration.
    #[error(transparent)]
    Costmap(#[from] CostmapError),
    /// The standard planner's or the guide path's configuration is invalid.
    #[error(transparent)]
    Planner(#[from] vern_planner::PlannerError),
    /// The standard recovery chain's configuration is invalid.
    #[error(transparent)]
    Recovery(#[from] vern_recovery::RecoveryError),
    /// The classifier, planner or recovery behaviour refused its input.
    #[error(transparent)]
    Component(#[from] vern_core::Error),
    /// A classifier folder could not be loaded.
    #[cfg(feature = "classifier")]
    #[error(transparent)]
    Classifier(#[from] vern_classify::ClassifyError),
}
