//! A bracketed scalar root finder: Illinois (modified regula falsi) with a bisection safeguard.
//!
//! `no_std`, allocation-free, and it never panics: every failure is a [`RootError`].
//!
//! # Method
//! Given `f(lo)` and `f(hi)` of opposite signs, each iteration takes the regula-falsi point of
//! the current bracket; when the same end has been kept twice in a row its `f` value is halved
//! (the Illinois modification, which restores superlinear convergence). A bisection step is taken
//! instead whenever the secant point is not strictly inside the bracket or the bracket did not at
//! least halve over the last two iterations, so the bracket halves at least every three
//! iterations whatever `f` does.
//!
//! # Tolerances
//! The search stops with success when
//! - `f(x) == 0` exactly at an evaluated point, or
//! - the bracket is no wider than `x_abs + x_rel·max(|lo|, |hi|)` ([`Tolerance`]), or
//! - no floating-point number lies strictly between the ends (the root is then known to the
//!   resolution of `f64`),
//!
//! and returns the end with the smaller `|f|`. The default ([`Tolerance::DEFAULT`]) is
//! `x_abs = 0`, `x_rel = 4ε` (`ε = f64::EPSILON`) and 200 iterations: a few ulps of the root.
//! With `x_abs = 0` a root at exactly 0 is approached through the subnormals and may need more
//! iterations than allowed ([`RootError::NoConvergence`]); give `x_abs > 0` for such roots.

use core::fmt;

use crate::error::{ConfigError, non_negative};

/// When [`find_root`] stops (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Absolute bracket width accepted (same unit as `x`), `≥ 0`.
    pub x_abs: f64,
    /// Bracket width accepted relative to `max(|lo|, |hi|)`, `≥ 0`.
    pub x_rel: f64,
    /// Iterations (evaluations of `f` after the two ends) before [`RootError::NoConvergence`].
    pub max_iterations: u32,
}

impl Tolerance {
    /// `x_abs = 0`, `x_rel = 4ε`, 200 iterations.
    pub const DEFAULT: Self = Self {
        x_abs: 0.0,
        x_rel: 4.0 * f64::EPSILON,
        max_iterations: 200,
    };
}

impl Default for Tolerance {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A root found by [`find_root`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    /// The root.
    pub x: f64,
    /// `f(x)`.
    pub f_x: f64,
    /// Evaluations of `f` after the two ends.
    pub iterations: u32,
}

/// Why [`find_root`] found no root.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RootError {
    /// The bracket is not two finite numbers with `lo < hi`.
    InvalidBracket {
        /// Lower end given.
        lo: f64,
        /// Upper end given.
        hi: f64,
    },
    /// A tolerance is out of range.
    Tolerance(ConfigError),
    /// `f(lo)` and `f(hi)` have the same (non-zero) sign: no sign change, so no root is
    /// bracketed in `(lo, hi)`.
    NoRoot {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
        /// `f(lo)`.
        f_lo: f64,
        /// `f(hi)`.
        f_hi: f64,
    },
    /// `f` returned NaN or an infinity.
    NotFinite {
        /// Where.
        x: f64,
        /// What it returned.
        f_x: f64,
    },
    /// The tolerance was not met within [`Tolerance::max_iterations`].
    NoConvergence {
        /// Lower end of the last bracket.
        lo: f64,
        /// Upper end of the last bracket.
        hi: f64,
        /// Iterations done.
        iterations: u32,
    },
}

impl fmt::Display for RootError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RootError::InvalidBracket { lo, hi } => write!(
                f,
                "invalid bracket [{lo}, {hi}]: must be finite with lo < hi"
            ),
            RootError::Tolerance(e) => write!(f, "root tolerance: {e}"),
            RootError::NoRoot { lo, hi, f_lo, f_hi } => write!(
                f,
                "no root in ({lo}, {hi}): f(lo) = {f_lo} and f(hi) = {f_hi} have the same sign"
            ),
            RootError::NotFinite { x, f_x } => write!(f, "f({x}) = {f_x} is not finite"),
            RootError::NoConvergence { lo, hi, iterations } => write!(
                f,
                "no convergence after {iterations} iterations (bracket [{lo}, {hi}])"
            ),
        }
    }
}

impl core::error::Error for RootError {}

fn finite_value(x: f64, f_x: f64) -> Result<f64, RootError> {
    if f_x.is_finite() {
        Ok(f_x)
    } else {
        Err(RootError::NotFinite { x, f_x })
    }
}

/// The end with the smaller `|f|`.
fn best(a: f64, fa: f64, b: f64, fb: f64, iterations: u32) -> Root {
    if fa.abs() <= fb.abs() {
        Root {
            x: a,
            f_x: fa,
            iterations,
        }
    } else {
        Root {
            x: b,
            f_x: fb,
            iterations,
        }
    }
}

/// A root of `f` in `[lo, hi]`, given that `f(lo)` and `f(hi)` differ in sign (see the
/// [module docs](self) for the method and the stopping rule).
///
/// If `f(lo)` or `f(hi)` is exactly 0, that end is returned. `f` should be continuous on the
/// bracket; if it is not, a sign change (a jump) is located instead.
pub fn find_root<F: FnMut(f64) -> f64>(
    mut f: F,
    lo: f64,
    hi: f64,
    tol: Tolerance,
) -> Result<Root, RootError> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(RootError::InvalidBracket { lo, hi });
    }
    non_negative("x_abs", tol.x_abs).map_err(RootError::Tolerance)?;
    non_negative("x_rel", tol.x_rel).map_err(RootError::Tolerance)?;
    let (mut a, mut b) = (lo, hi);
    let mut fa = finite_value(a, f(a))?;
    let mut fb = finite_value(b, f(b))?;
    if fa == 0.0 {
        return Ok(Root {
            x: a,
            f_x: fa,
            iterations: 0,
        });
    }
    if fb == 0.0 {
        return Ok(Root {
            x: b,
            f_x: fb,
            iterations: 0,
        });
    }
    if (fa < 0.0) == (fb < 0.0) {
        return Err(RootError::NoRoot {
            lo,
            hi,
            f_lo: fa,
            f_hi: fb,
        });
    }
    // Which end was replaced last: +1 = b, −1 = a, 0 = none yet.
    let mut last = 0i8;
    // Bracket widths one and two iterations ago (for the bisection safeguard).
    let mut width_prev = b - a;
    let mut width_prev2 = f64::INFINITY;
    let mut iterations = 0u32;
    while iterations < tol.max_iterations {
        let width = b - a;
        let scale = if a.abs() > b.abs() { a.abs() } else { b.abs() };
        if width <= tol.x_abs + tol.x_rel * scale {
            return Ok(best(a, fa, b, fb, iterations));
        }
        let force_bisection = width > 0.5 * width_prev2;
        let mut c = b - fb * (b - a) / (fb - fa);
        if force_bisection || !(c > a && c < b) {
            c = a + 0.5 * (b - a);
        }
        if !(c > a && c < b) {
            // No f64 strictly between the ends: the root is resolved to f64 precision.
            return Ok(best(a, fa, b, fb, iterations));
        }
        iterations += 1;
        let fc = finite_value(c, f(c))?;
        if fc == 0.0 {
            return Ok(Root {
                x: c,
                f_x: fc,
                iterations,
            });
        }
        if (fc < 0.0) == (fb < 0.0) {
            b = c;
            fb = fc;
            if last == 1 {
                fa *= 0.5;
            }
            last = 1;
        } else {
            a = c;
            fa = fc;
            if last == -1 {
                fb *= 0.5;
            }
            last = -1;
        }
        width_prev2 = width_prev;
        width_prev = width;
    }
    Err(RootError::NoConvergence {
        lo: a,
        hi: b,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_sqrt_2_to_a_few_ulps() {
        let r = find_root(|x| x * x - 2.0, 0.0, 2.0, Tolerance::DEFAULT).expect("root");
        assert!((r.x - core::f64::consts::SQRT_2).abs() <= 8.0 * f64::EPSILON);
        assert!(r.iterations < 20, "iterations {}", r.iterations);
    }

    #[test]
    fn finds_the_dottie_number_and_kepler() {
        // cos x = x: 0.739085133215160641655312087673873404...
        let r = find_root(|x| libm::cos(x) - x, 0.0, 1.0, Tolerance::DEFAULT).expect("root");
        assert!((r.x - 0.739_085_133_215_160_6).abs() <= 4.0 * f64::EPSILON);
        // Kepler: E − e sin E = M with e = 0.9, M = 0.1 (a hard, flat case).
        let r = find_root(
            |e| e - 0.9 * libm::sin(e) - 0.1,
            0.0,
            core::f64::consts::PI,
            Tolerance::DEFAULT,
        )
        .expect("root");
        assert!((r.x - 0.9 * libm::sin(r.x) - 0.1).abs() <= 1e-15);
    }

    #[test]
    fn badly_scaled_functions_still_converge_by_the_safeguard() {
        // Regula falsi alone crawls on this one-sided, very flat function.
        let r = find_root(
            |x| libm::pow(x, 19.0) - 1e-19,
            0.0,
            10.0,
            Tolerance::DEFAULT,
        )
        .expect("root");
        assert!((r.x - 0.1).abs() <= 1e-15, "{}", r.x);
        assert!(r.iterations <= 200);
    }

    #[test]
    fn no_sign_change_is_no_root() {
        let e = find_root(|x| x * x + 1.0, -1.0, 1.0, Tolerance::DEFAULT);
        assert_eq!(
            e,
            Err(RootError::NoRoot {
                lo: -1.0,
                hi: 1.0,
                f_lo: 2.0,
                f_hi: 2.0
            })
        );
    }

    #[test]
    fn bad_brackets_tolerances_and_values_are_typed_errors() {
        let t = Tolerance::DEFAULT;
        assert!(matches!(
            find_root(|x| x, 1.0, 0.0, t),
            Err(RootError::InvalidBracket { .. })
        ));
        assert!(matches!(
            find_root(|x| x, f64::NAN, 1.0, t),
            Err(RootError::InvalidBracket { .. })
        ));
        assert!(matches!(
            find_root(|x| x, -1.0, f64::INFINITY, t),
            Err(RootError::InvalidBracket { .. })
        ));
        let bad = Tolerance { x_rel: -1.0, ..t };
        assert!(matches!(
            find_root(|x| x, -1.0, 1.0, bad),
            Err(RootError::Tolerance(ConfigError { field: "x_rel", .. }))
        ));
        assert!(matches!(
            find_root(|x| if x > 0.5 { f64::NAN } else { x - 0.75 }, 0.0, 1.0, t),
            Err(RootError::NotFinite { .. })
        ));
        let few = Tolerance {
            max_iterations: 2,
            ..t
        };
        assert!(matches!(
            find_root(|x| libm::pow(x, 19.0) - 1e-19, 0.0, 10.0, few),
            Err(RootError::NoConvergence { iterations: 2, .. })
        ));
    }

    #[test]
    fn an_exact_zero_at_an_end_is_returned() {
        let r = find_root(|x| x - 1.0, 1.0, 2.0, Tolerance::DEFAULT).expect("root");
        assert_eq!((r.x, r.iterations), (1.0, 0));
        // A jump is located as a sign change.
        let r = find_root(
            |x| if x < 0.3 { -1.0 } else { 1.0 },
            0.0,
            1.0,
            Tolerance::DEFAULT,
        )
        .expect("root");
        assert!((r.x - 0.3).abs() <= 1e-15);
    }
}
