//! Checks of configuration values, shared by the crates' constructors so that every crate
//! rejects NaN and out-of-range values the same way and names the field.

/// A configuration value that breaks its constraint: which field, its value, and the rule.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {value} is invalid: {reason}")]
pub struct ConfigViolation {
    /// The field, by name.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What it must satisfy.
    pub reason: &'static str,
}

impl ConfigViolation {
    /// The violation of `reason` by `field`'s `value`.
    ///
    /// # Examples
    /// ```
    /// let v = vern_core::ConfigViolation::new("dt", -1.0, "must be > 0");
    /// assert_eq!(v.to_string(), "dt = -1 is invalid: must be > 0");
    /// ```
    pub const fn new(field: &'static str, value: f64, reason: &'static str) -> Self {
        Self {
            field,
            value,
            reason,
        }
    }
}

/// `Ok` when `value` is finite and `> 0` (NaN is rejected on purpose).
///
/// # Errors
/// [`ConfigViolation`] naming `field`.
///
/// # Examples
/// ```
/// assert!(vern_core::require_positive("dt", 0.1).is_ok());
/// assert_eq!(vern_core::require_positive("dt", f64::NAN).unwrap_err().field, "dt");
/// ```
pub fn require_positive(field: &'static str, value: f64) -> Result<(), ConfigViolation> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigViolation::new(field, value, "must be finite and > 0"))
    }
}

/// `Ok` when `value` is finite and `>= 0`.
///
/// # Errors
/// [`ConfigViolation`] naming `field`.
pub fn require_non_negative(field: &'static str, value: f64) -> Result<(), ConfigViolation> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigViolation::new(
            field,
            value,
            "must be finite and >= 0",
        ))
    }
}

/// `Ok` when `value` is finite.
///
/// # Errors
/// [`ConfigViolation`] naming `field`.
pub fn require_finite(field: &'static str, value: f64) -> Result<(), ConfigViolation> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ConfigViolation::new(field, value, "must be finite"))
    }
}
