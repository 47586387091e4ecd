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

/// A bound printed to 6 significant digits (`0.159870`, not `0.15986994714454622`).
struct Bound(f64);

impl fmt::Display for Bound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = if x < 0.0 { -x } else { x };
        if x == 0.0 || !x.is_finite() || (1e-3..1e6).contains(&a) {
            // Fixed notation with 6 significant digits, trailing zeros trimmed.
            let mut digits = 6usize;
            let mut p = 1.0;
            while p <= a && digits > 0 {
                p *= 10.0;
                digits -= 1;
            }
            let mut buf = [0u8; 48];
            let mut w = Buf {
                buf: &mut buf,
                len: 0,
            };
            let _ = fmt::write(&mut w, format_args!("{x:.digits$}"));
            let len = w.len;
            let s = core::str::from_utf8(&buf[..len]).unwrap_or("?");
            let s = if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.')
            } else {
                s
            };
            f.write_str(s)
        } else {
            write!(f, "{x:.5e}")
        }
    }
}

struct Buf<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl fmt::Write for Buf<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let b = s.as_bytes();
        let end = self.len + b.len();
        if end > self.buf.len() {
            return Err(fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(b);
        self.len = end;
        Ok(())
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {} is out of range: {}",
            self.field, self.value, self.allowed
        )
    }
}

/// What was allowed, as the end of an error sentence: `must be a finite number > 0`.
impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Allowed::Positive => write!(f, "must be a finite number > 0"),
            Allowed::NonNegative => write!(f, "must be a finite number ≥ 0"),
            Allowed::Finite => write!(f, "must be a finite number"),
            Allowed::Range { min, max } => {
                write!(f, "must be in [{}, {}]", Bound(min), Bound(max))
            }
            Allowed::AtMost { max, reason } => write!(f, "must be ≤ {} ({reason})", Bound(max)),
            Allowed::AtLeast { min, reason } => write!(f, "must be ≥ {} ({reason})", Bound(min)),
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

/// `Ok(())` if `0 < k_min ≤ k_max`, both finite (fields `k_min_nm_per_rad`, `k_max_nm_per_rad`).
pub fn stiffness_pair(k_min: f64, k_max: f64) -> Result<(), ConfigError> {
    positive("k_min_nm_per_rad", k_min)?;
    positive("k_max_nm_per_rad", k_max)?;
    if k_min > k_max {
        return Err(ConfigError::new(
            "k_min_nm_per_rad",
            k_min,
            Allowed::AtMost {
                max: k_max,
                reason: "k_min must not exceed k_max",
            },
        ));
    }
    Ok(())
}

/// `Ok(x)` if `x` is in `[min, max]`.
pub fn in_range(field: &'static str, x: f64, min: f64, max: f64) -> Result<f64, ConfigError> {
    if x >= min && x <= max {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::Range { min, max }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::string::ToString;

    #[test]
    fn messages_name_field_value_and_a_readable_range() {
        let e = ConfigError::new(
            "dt_secs",
            0.2,
            Allowed::AtMost {
                max: 0.15986994714454622,
                reason: "RK4",
            },
        );
        assert_eq!(
            e.to_string(),
            "dt_secs = 0.2 is out of range: must be ≤ 0.15987 (RK4)"
        );
        let e = ConfigError::new(
            "k",
            0.3,
            Allowed::Range {
                min: 0.79893,
                max: 7.6912345,
            },
        );
        assert_eq!(
            e.to_string(),
            "k = 0.3 is out of range: must be in [0.79893, 7.69123]"
        );
        let e = ConfigError::new(
            "dt_secs",
            1.0,
            Allowed::AtMost {
                max: 8.8e-5,
                reason: "r",
            },
        );
        assert_eq!(
            e.to_string(),
            "dt_secs = 1 is out of range: must be ≤ 8.80000e-5 (r)"
        );
        let e = ConfigError::new("n", 5.0, Allowed::Range { min: 0.0, max: 2.0 });
        assert_eq!(e.to_string(), "n = 5 is out of range: must be in [0, 2]");
    }
}
