//! Configuration errors: every one names the field, the value and the allowed range.

use core::fmt;

/// A parameter outside its allowed range, found before anything runs.
///
/// `Display` reads like `"dt_secs = 0.5 is out of range: must be ≤ 0.0131 (RK4 stability bound
/// ω·dt ≤ 2.8 for ω = 213.9 rad/s)"`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigError {
    /// The field's name as the user spells it (config key or flag, e.g. `"k_min_nm_per_rad"`).
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What was allowed.
    pub allowed: Allowed,
}

/// The allowed range of a [`ConfigError`]'s field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allowed {
    /// A finite number `> 0`.
    Positive,
    /// A finite number `≥ 0`.
    NonNegative,
    /// Any finite number.
    Finite,
    /// `[min, max]`.
    Range {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// `≤ max`, with the reason the bound exists.
    AtMost {
        /// Upper bound.
        max: f64,
        /// Why (e.g. "RK4 stability bound ω·dt ≤ 2.8").
        reason: &'static str,
    },
    /// `≥ min`, with the reason the bound exists.
    AtLeast {
        /// Lower bound.
        min: f64,
        /// Why.
        reason: &'static str,
    },
}

impl ConfigError {
    /// Shorthand constructor.
    pub const fn new(field: &'static str, value: f64, allowed: Allowed) -> Self {
        Self {
            field,
            value,
            allowed,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {} is out of range: ", self.field, self.value)?;
        match self.allowed {
            Allowed::Positive => write!(f, "must be a finite number > 0"),
            Allowed::NonNegative => write!(f, "must be a finite number ≥ 0"),
            Allowed::Finite => write!(f, "must be a finite number"),
            Allowed::Range { min, max } => write!(f, "must be in [{min}, {max}]"),
            Allowed::AtMost { max, reason } => write!(f, "must be ≤ {max} ({reason})"),
            Allowed::AtLeast { min, reason } => write!(f, "must be ≥ {min} ({reason})"),
        }
    }
}

impl core::error::Error for ConfigError {}

/// `Ok(x)` if `x` is finite and `> 0`.
pub fn positive(field: &'static str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::Positive))
    }
}

/// `Ok(x)` if `x` is finite and `≥ 0`.
pub fn non_negative(field: &'static str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::NonNegative))
    }
}

/// `Ok(x)` if `x` is finite.
pub fn finite(field: &'static str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::Finite))
    }
}

/// `Ok(x)` if `x` is in `[min, max]`.
pub fn in_range(field: &'static str, x: f64, min: f64, max: f64) -> Result<f64, ConfigError> {
    if x >= min && x <= max {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::Range { min, max }))
    }
}
