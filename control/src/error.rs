//! Typed, `Copy` errors of configuration and runtime changes. Every variant names the field
//! (a `&'static str` matching the config struct's field name) so the daemon can report it.

use core::fmt;

/// A parameter set was refused at construction (or by a `set_*` that re-validates it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigError {
    /// The field is NaN or infinite.
    NotFinite {
        /// Field name.
        field: &'static str,
    },
    /// The field must be strictly positive.
    NotPositive {
        /// Field name.
        field: &'static str,
        /// The refused value.
        value: f64,
    },
    /// The field must not be zero.
    Zero {
        /// Field name.
        field: &'static str,
    },
    /// The field must not be negative.
    Negative {
        /// Field name.
        field: &'static str,
        /// The refused value.
        value: f64,
    },
    /// A `[min, max]` pair with `min > max`.
    EmptyRange {
        /// Field name of the pair.
        field: &'static str,
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// A value lies outside the range it must respect (e.g. a gain outside its bounds).
    OutOfRange {
        /// Field name.
        field: &'static str,
        /// The refused value.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
    },
    /// A spring curve has fewer than 2 or more than [`crate::MAX_CURVE_POINTS`] points.
    CurvePointCount {
        /// Number of points given.
        len: usize,
    },
    /// Spring curve points must rise strictly in deflection and in force; point `index`
    /// does not rise above point `index − 1`.
    CurveNotMonotonic {
        /// Index of the offending point.
        index: usize,
    },
    /// A spring curve must contain the point (0 m, 0 N) exactly: a calibrated sensor at zero
    /// deflection reads zero force.
    CurveWithoutOrigin,
    /// A frequency is at or above the Nyquist frequency `1/(2T)` of the loop period.
    AboveNyquist {
        /// Field name.
        field: &'static str,
        /// The frequency, Hz.
        frequency: f64,
        /// The Nyquist frequency of the period, Hz.
        nyquist: f64,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotFinite { field } => write!(f, "{field} must be a finite number"),
            Self::NotPositive { field, value } => write!(f, "{field} must be > 0 (got {value})"),
            Self::Zero { field } => write!(f, "{field} must not be zero"),
            Self::Negative { field, value } => write!(f, "{field} must be >= 0 (got {value})"),
            Self::EmptyRange { field, min, max } => {
                write!(f, "{field}: minimum {min} is above maximum {max}")
            }
            Self::OutOfRange {
                field,
                value,
                min,
                max,
            } => {
                write!(f, "{field} = {value} is outside [{min}, {max}]")
            }
            Self::CurvePointCount { len } => write!(
                f,
                "spring curve has {len} points; it needs 2 to {} points",
                crate::MAX_CURVE_POINTS
            ),
            Self::CurveNotMonotonic { index } => write!(
                f,
                "spring curve point {index} does not rise above point {} in both deflection \
                 and force",
                index.saturating_sub(1)
            ),
            Self::CurveWithoutOrigin => {
                write!(f, "spring curve must contain the point (0 m, 0 N)")
            }
            Self::AboveNyquist {
                field,
                frequency,
                nyquist,
            } => write!(
                f,
                "{field} = {frequency} Hz is not below the Nyquist frequency {nyquist} Hz of \
                 the loop period"
            ),
        }
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::NotFinite { field })
    }
}

/// Checks that `value` is finite and `> 0`.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ConfigError> {
    let value = finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::NotPositive { field, value })
    }
}

/// Checks that `value` is finite and `>= 0`.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<f64, ConfigError> {
    let value = finite(field, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::Negative { field, value })
    }
}

/// Checks a finite `[min, max]` pair with `min <= max`.
pub(crate) fn range(field: &'static str, min: f64, max: f64) -> Result<(), ConfigError> {
    finite(field, min)?;
    finite(field, max)?;
    if min <= max {
        Ok(())
    } else {
        Err(ConfigError::EmptyRange { field, min, max })
    }
}
