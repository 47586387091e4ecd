//! Fixed-step fourth-order Runge-Kutta over fixed-size state, with optional location of mode
//! changes (switching events) inside a step.
//!
//! # Stability bound
//! On the test equation `ẋ = λx` RK4 is stable while `λ·h` lies in its stability region, which
//! reaches `±2√2 ≈ 2.83` along the imaginary axis. For a lightly damped oscillator of natural
//! frequency `ω = √(σ/I)` this means `ω·h ≤ 2.8` ([`RK4_OMEGA_DT_MAX`]); configurations are
//! checked against it with [`check_step`] before anything runs. Stability is not accuracy: the
//! per-period amplitude error of RK4 is about `(ω·h)⁶/144·…`; at 1 kHz and the §2.4.1 joint
//! (`ω·h ≈ 0.018`) it is far below 1e-9, which is what the paper reproductions rely on.
//!
//! # Event location
//! A bang-bang law switches when a switching function changes sign. Sampled at the step rate,
//! the switch lands up to one step late, which can inject energy (the damping law's Lyapunov
//! argument, D3.2.2 eq. (24)-(25), assumes the switch happens exactly at the crossing).
//! [`rk4_step_located`] integrates a step under a constant input and, if a caller-given
//! `mode(x)` differs at the end from the start, bisects (each trial a fresh RK4 sub-step from the
//! start of the step) to the first instant the mode changes, and stops just past it.

use crate::error::{Allowed, ConfigError, positive};
use nalgebra::SVector;

/// The largest `ω·h` for which RK4 stays stable on an undamped oscillator (just under `2√2`).
pub const RK4_OMEGA_DT_MAX: f64 = 2.8;

/// A state that RK4 can combine: `self + h·d`.
pub trait OdeState: Copy {
    /// `self + h·d`.
    fn add_scaled(&self, h: f64, d: &Self) -> Self;
    /// Whether every component is finite.
    fn is_finite(&self) -> bool;
}

impl<const D: usize> OdeState for SVector<f64, D> {
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        let mut out = *self;
        for i in 0..D {
            out[i] += h * d[i];
        }
        out
    }
    fn is_finite(&self) -> bool {
        self.iter().all(|x| x.is_finite())
    }
}

/// A continuous-time system `ẋ = f(t, x, u)`.
pub trait Dynamics {
    /// The state.
    type State: OdeState;
    /// The input held or interpolated over a step.
    type Input;
    /// `f(t, x, u)`.
    fn derivative(&self, t_secs: f64, x: &Self::State, u: &Self::Input) -> Self::State;
}

/// One classical RK4 step of length `h_secs` from `(t, x)`.
///
/// `u` holds the input at the three instants RK4 samples: the step's start, its middle and its
/// end (`[u(t), u(t + h/2), u(t + h)]`); for a held input pass the same value three times.
#[inline]
pub fn rk4_step<S: Dynamics>(
    sys: &S,
    t_secs: f64,
    x: &S::State,
    h_secs: f64,
    u: &[S::Input; 3],
) -> S::State {
    let half = 0.5 * h_secs;
    let k1 = sys.derivative(t_secs, x, &u[0]);
    let k2 = sys.derivative(t_secs + half, &x.add_scaled(half, &k1), &u[1]);
    let k3 = sys.derivative(t_secs + half, &x.add_scaled(half, &k2), &u[1]);
    let k4 = sys.derivative(t_secs + h_secs, &x.add_scaled(h_secs, &k3), &u[2]);
    let sixth = h_secs / 6.0;
    let third = h_secs / 3.0;
    x.add_scaled(sixth, &k1)
        .add_scaled(third, &k2)
        .add_scaled(third, &k3)
        .add_scaled(sixth, &k4)
}

/// The result of [`rk4_step_located`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Located<X> {
    /// The state at the end of the part of the step that was taken.
    pub state: X,
    /// How much of the step was taken (s): the full step, or up to just past the mode change.
    pub taken_secs: f64,
    /// Whether the step stopped at a mode change.
    pub event: bool,
}

/// Bisection iterations of [`rk4_step_located`]: locates a crossing to `h·2⁻⁴⁸` (≈ 4 fs at
/// 1 kHz), far below any physical time scale here.
pub const LOCATE_ITERATIONS: u32 = 48;

/// One RK4 step under a held input `u`, stopped just past the first instant at which
/// `mode(x)` differs from `mode(x₀)`. See the [module docs](self).
///
/// The caller re-evaluates its law on the returned state and calls again for the rest of the
/// step (`h − taken_secs`). If the mode changes more than once inside a step, the first change
/// found by bisection is returned.
///
/// **Sliding.** A bang-bang law can hold the state *on* a switching surface: in a multi-joint arm
/// under D3.2.2 eq. (23), the inertial coupling can push `q̇_i` back to 0 from both sides (`k_max`
/// on one side, `k_min` on the other), and re-evaluating just past each crossing then flips the
/// mode back a few femtoseconds later, so time stops advancing. A caller must detect this (many
/// events with vanishing `taken_secs`) and follow the sliding (Filippov) solution, e.g. with the
/// equivalent control that keeps the state on the surface; `tests/lyapunov.rs` does so for the
/// two-link arm. A 1-DoF joint cannot slide under eq. (23) (`q̈ = −k q / I`).
pub fn rk4_step_located<S, M, F>(
    sys: &S,
    t_secs: f64,
    x: &S::State,
    h_secs: f64,
    u: &S::Input,
    mode: F,
) -> Located<S::State>
where
    S: Dynamics,
    S::Input: Copy,
    M: PartialEq,
    F: Fn(&S::State) -> M,
{
    let uu = [*u, *u, *u];
    let start = mode(x);
    let end = rk4_step(sys, t_secs, x, h_secs, &uu);
    if mode(&end) == start {
        return Located {
            state: end,
            taken_secs: h_secs,
            event: false,
        };
    }
    // Invariant: mode at `lo` equals the start mode; at `hi` it differs.
    let (mut lo, mut hi) = (0.0_f64, h_secs);
    let mut hi_state = end;
    for _ in 0..LOCATE_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let s = rk4_step(sys, t_secs, x, mid, &uu);
        if mode(&s) == start {
            lo = mid;
        } else {
            hi = mid;
            hi_state = s;
        }
    }
    Located {
        state: hi_state,
        taken_secs: hi,
        event: true,
    }
}

/// Check a step size against the RK4 stability bound for the fastest natural frequency
/// `omega_rad_per_sec` the configuration can reach: `ω·dt ≤` [`RK4_OMEGA_DT_MAX`].
///
/// The error names `field` (e.g. `"dt_secs"`), the value and the largest allowed step.
pub fn check_step(
    field: &'static str,
    dt_secs: f64,
    omega_rad_per_sec: f64,
) -> Result<f64, ConfigError> {
    positive(field, dt_secs)?;
    let max = RK4_OMEGA_DT_MAX / omega_rad_per_sec;
    if dt_secs > max {
        return Err(ConfigError::new(
            field,
            dt_secs,
            Allowed::AtMost {
                max,
                reason: "RK4 stability bound ω·dt ≤ 2.8 at the stiffest configured spring",
            },
        ));
    }
    Ok(dt_secs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    struct Oscillator {
        omega: f64,
    }
    impl Dynamics for Oscillator {
        type State = Vector2<f64>;
        type Input = ();
        fn derivative(&self, _t: f64, x: &Vector2<f64>, _u: &()) -> Vector2<f64> {
            Vector2::new(x[1], -self.omega * self.omega * x[0])
        }
    }

    #[test]
    fn rk4_is_fourth_order_on_the_oscillator() {
        // Global error at t = 1 should fall by ~16x when h halves.
        let sys = Oscillator { omega: 3.0 };
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut x = Vector2::new(1.0, 0.0);
            for i in 0..n {
                x = rk4_step(&sys, i as f64 * h, &x, h, &[(), (), ()]);
            }
            (x[0] - libm::cos(3.0)).abs()
        };
        let order = libm::log2(err(50) / err(100));
        assert!((order - 4.0).abs() < 0.3, "observed order {order}");
    }

    #[test]
    fn stability_bound_is_where_rk4_stops_being_stable() {
        // Just inside the bound the oscillator's amplitude stays bounded; well outside it grows.
        let grow = |omega_h: f64| {
            let sys = Oscillator { omega: 1.0 };
            let mut x = Vector2::new(1.0, 0.0);
            for _ in 0..2000 {
                x = rk4_step(&sys, 0.0, &x, omega_h, &[(), (), ()]);
            }
            x.norm()
        };
        assert!(grow(RK4_OMEGA_DT_MAX) < 10.0);
        assert!(grow(2.9) > 1e3);
        let e = check_step("dt_secs", 0.5, 10.0).expect_err("too big");
        assert_eq!(e.field, "dt_secs");
        assert!(check_step("dt_secs", 0.279, 10.0).is_ok());
        assert!(check_step("dt_secs", -1.0, 10.0).is_err());
    }

    #[test]
    fn located_step_stops_at_the_zero_crossing() {
        // x = cos(t): mode = sign of x changes at π/2.
        let sys = Oscillator { omega: 1.0 };
        let mut x = Vector2::new(1.0, 0.0);
        let h = 0.01;
        let mut t = 0.0;
        loop {
            let r = rk4_step_located(&sys, t, &x, h, &(), |s: &Vector2<f64>| s[0] > 0.0);
            t += r.taken_secs;
            x = r.state;
            if r.event {
                break;
            }
        }
        assert!((t - core::f64::consts::FRAC_PI_2).abs() < 1e-9, "t = {t}");
        assert!(x[0] <= 0.0 && x[0] > -1e-9);
    }
}
