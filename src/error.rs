//! Configuration errors: invalid physical parameters are refused with a named field and reason.

use std::fmt;

/// A configuration value that the engine refuses, with the field that holds it and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted path of the offending field, e.g. `string.impedance_kg_per_s`.
    pub field: &'static str,
    /// Human-readable reason, including the value and the accepted range.
    pub reason: String,
}

impl ConfigError {
    /// Builds an error for `field` with `reason`.
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        Self {
            field,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ConfigError {}

/// Checks that `value` is finite and inside `[lo, hi]`; names `field` in the error otherwise.
pub fn check_range(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::new(
            field,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value < lo || value > hi {
        return Err(ConfigError::new(
            field,
            format!("{value} is outside the accepted range [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

/// Checks that `value` is finite and strictly positive, at most `hi`.
pub fn check_positive(field: &'static str, value: f64, hi: f64) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::new(
            field,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value <= 0.0 || value > hi {
        return Err(ConfigError::new(
            field,
            format!("{value} must be greater than 0 and at most {hi}"),
        ));
    }
    Ok(())
}
