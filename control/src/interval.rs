//! Closed intervals of allowed values (gain bounds, command limits, position ranges).

use crate::error::{ConfigError, range};

/// A validated closed interval `[min, max]` of finite numbers with `min <= max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    min: f64,
    max: f64,
}

impl Interval {
    /// Validates the pair; `field` names it in the error.
    pub fn new(field: &'static str, min: f64, max: f64) -> Result<Self, ConfigError> {
        range(field, min, max)?;
        Ok(Self { min, max })
    }

    /// The symmetric interval `[−limit, limit]` (`limit` finite, ≥ 0).
    pub fn symmetric(field: &'static str, limit: f64) -> Result<Self, ConfigError> {
        Self::new(field, -limit, limit)
    }

    /// Lower end.
    #[inline]
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Upper end.
    #[inline]
    pub fn max(&self) -> f64 {
        self.max
    }

    /// True if `value` lies in the interval (false for NaN).
    #[inline]
    pub fn contains(&self, value: f64) -> bool {
        value >= self.min && value <= self.max
    }

    /// `value` clamped into the interval; NaN stays NaN.
    #[inline]
    pub fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.min, self.max)
    }

    /// Checks that `value` lies in the interval, naming `field` in the error.
    pub fn check(&self, field: &'static str, value: f64) -> Result<f64, ConfigError> {
        if !value.is_finite() {
            return Err(ConfigError::NotFinite { field });
        }
        if self.contains(value) {
            Ok(value)
        } else {
            Err(ConfigError::OutOfRange {
                field,
                value,
                min: self.min,
                max: self.max,
            })
        }
    }
}
