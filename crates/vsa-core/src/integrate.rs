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
//!
//! # Sliding
//! Where the switching surface attracts from both sides, re-evaluating the law just past each
//! located crossing switches back and forth without advancing (see [`rk4_step_located`]). The
//! solution there is Filippov's sliding motion: [`Filippov`] is its vector field (the convex
//! combination of the two sides' fields that is tangent to the surface) and
//! [`rk4_step_sliding`] follows it until the surface stops holding the state or a caller's mode
//! changes.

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
/// events with vanishing `taken_secs`, or directly: the surface attracts from both sides) and
/// follow the sliding (Filippov) solution instead: [`Filippov`] is the vector field that keeps
/// the state on the surface and [`rk4_step_sliding`] integrates it until sliding ends. A 1-DoF
/// joint cannot slide under eq. (23) (`q̈ = −k q / I`).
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

/// Filippov's sliding vector field on a switching surface `s(x) = 0` of `sys`, between the two
/// inputs `lo` and `hi` that a switching law applies on either side of it.
///
/// With `f_lo = f(t, x, lo)`, `f_hi = f(t, x, hi)` and the surface's rate along each,
/// `ṡ_lo = ∇s(x)·f_lo` and `ṡ_hi = ∇s(x)·f_hi` (given by `rate(x, f)`), the sliding field is
/// Filippov's convex combination
///
/// `f = (1 − λ) f_lo + λ f_hi`, with `λ = ṡ_lo / (ṡ_lo − ṡ_hi)`,
///
/// the one member of the segment `[f_lo, f_hi]` along which `ṡ = 0`, so the state stays on the
/// surface (A. F. Filippov, *Differential Equations with Discontinuous Righthand Sides*,
/// Kluwer, 1988: the solution of a discontinuous system on a surface that attracts from both
/// sides). In [`Dynamics::derivative`] `λ` is clamped into `[0, 1]` (and taken as ½ where it is
/// undefined, `ṡ_lo = ṡ_hi`), so the field is always a convex combination;
/// [`weight`](Self::weight) gives the unclamped `λ`, which leaves `[0, 1]` when the surface
/// stops holding the state (sliding ends) — [`rk4_step_sliding`] stops there.
///
/// **Equivalent control.** For a system affine in the switched input,
/// `f(t, x, u) = a(t, x) + B(t, x) u`, the combination is the system under the *equivalent
/// control* `u_eq = (1 − λ) lo + λ hi`, the input that keeps `ṡ = 0` (Utkin): `f = f(t, x, u_eq)`.
/// The arm of D3.2.2 §2.1 with the linear spring of eq. (2) is affine in each joint's stiffness
/// `k_i` (`M q̈ = −K (q − θ) − B q̇ − C q̇ − G + τ_ext`, `K = diag(k)`), so on `q̇_i = 0` with
/// `lo = k_min`, `hi = k_max` this is the arm held at `q̇_i = 0` by the equivalent stiffness in
/// `[k_min, k_max]`. The damping law needs it because of D3.2.2 eq. (23)–(25): under eq. (23)
/// in a multi-joint arm the inertial coupling can make `q̇_i = 0` attract from both sides (see
/// [`rk4_step_located`]), so only the sliding solution lets time advance there; and on the
/// surface the Lyapunov argument of eq. (24)–(25) still holds, since joint `i`'s term
/// `q̇_i (k_i − k_min)(q_i − θ_i)` vanishes whatever `k_i`.
///
/// Which input is in force on which side is the law's business, not this type's: `λ ∈ [0, 1]`
/// only says that `ṡ_lo` and `ṡ_hi` have opposite signs (or one vanishes). The surface
/// *attracts* when, in addition, the input in force where `s < 0` gives `ṡ > 0` and the other
/// `ṡ < 0`; check it with [`rates`](Self::rates) before entering the sliding motion. Along a
/// continuous motion that starts attracting, the first change is one of the rates reaching zero,
/// i.e. `λ` leaving `[0, 1]` through 0 or 1.
///
/// For a surface linear in the state (`s = q̇_i`) the RK4 stages keep `s` constant to rounding;
/// for a curved surface `s` drifts by RK4's local error per step, which a caller may project out.
pub struct Filippov<'a, D: Dynamics, F> {
    /// The switched system.
    pub sys: &'a D,
    /// One of the two inputs of the switching law (the weight `λ = 0` end).
    pub lo: D::Input,
    /// The other input (the weight `λ = 1` end).
    pub hi: D::Input,
    /// `rate(x, f) = ∇s(x)·f`: the surface's rate of change at `x` along the field `f`.
    pub rate: F,
}

impl<'a, D, F> Filippov<'a, D, F>
where
    D: Dynamics,
    D::Input: Copy,
    F: Fn(&D::State, &D::State) -> f64,
{
    /// The sliding field of `sys` between inputs `lo` and `hi` on the surface whose rate along a
    /// field `f` at `x` is `rate(x, f)`.
    pub fn new(sys: &'a D, lo: D::Input, hi: D::Input, rate: F) -> Self {
        Self { sys, lo, hi, rate }
    }

    /// `(ṡ_lo, ṡ_hi)`: the surface's rate at `(t, x)` under `lo` and under `hi`.
    pub fn rates(&self, t_secs: f64, x: &D::State) -> (f64, f64) {
        let (f_lo, f_hi) = self.fields(t_secs, x);
        ((self.rate)(x, &f_lo), (self.rate)(x, &f_hi))
    }

    /// Filippov's weight `λ = ṡ_lo / (ṡ_lo − ṡ_hi)` at `(t, x)`, unclamped: in `[0, 1]` while
    /// a convex combination of the two fields keeps the state on the surface; NaN where
    /// `ṡ_lo = ṡ_hi` (the input does not move the surface).
    pub fn weight(&self, t_secs: f64, x: &D::State) -> f64 {
        let (s_lo, s_hi) = self.rates(t_secs, x);
        weight_of(s_lo, s_hi)
    }

    fn fields(&self, t_secs: f64, x: &D::State) -> (D::State, D::State) {
        (
            self.sys.derivative(t_secs, x, &self.lo),
            self.sys.derivative(t_secs, x, &self.hi),
        )
    }
}

/// `λ = ṡ_lo / (ṡ_lo − ṡ_hi)`, NaN where `ṡ_lo = ṡ_hi`.
fn weight_of(s_lo: f64, s_hi: f64) -> f64 {
    if s_lo == s_hi {
        f64::NAN
    } else {
        s_lo / (s_lo - s_hi)
    }
}

/// Whether a weight keeps the state on the surface: `λ ∈ [0, 1]` (false for NaN).
fn holds(weight: f64) -> bool {
    (0.0..=1.0).contains(&weight)
}

impl<D, F> Dynamics for Filippov<'_, D, F>
where
    D: Dynamics,
    D::Input: Copy,
    F: Fn(&D::State, &D::State) -> f64,
{
    type State = D::State;
    type Input = ();
    /// `(1 − λ) f_lo + λ f_hi` with `λ` clamped into `[0, 1]` (½ where undefined).
    fn derivative(&self, t_secs: f64, x: &D::State, _u: &()) -> D::State {
        let (f_lo, f_hi) = self.fields(t_secs, x);
        let w = weight_of((self.rate)(x, &f_lo), (self.rate)(x, &f_hi));
        let w = if w.is_nan() { 0.5 } else { w.clamp(0.0, 1.0) };
        // f_lo − λ f_lo + λ f_hi: exactly f_lo at λ = 0 and f_hi at λ = 1.
        f_lo.add_scaled(-w, &f_lo).add_scaled(w, &f_hi)
    }
}

/// A state with its time, so that a mode function sees `t` at every bisection trial.
#[derive(Clone, Copy)]
struct Timed<X> {
    t_secs: f64,
    x: X,
}

impl<X: OdeState> OdeState for Timed<X> {
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        Timed {
            t_secs: self.t_secs + h * d.t_secs,
            x: self.x.add_scaled(h, &d.x),
        }
    }
    fn is_finite(&self) -> bool {
        self.t_secs.is_finite() && self.x.is_finite()
    }
}

/// A system without input, with time carried in the state (`ṫ = 1`).
struct Clocked<'s, S>(&'s S);

impl<S: Dynamics<Input = ()>> Dynamics for Clocked<'_, S> {
    type State = Timed<S::State>;
    type Input = ();
    fn derivative(&self, t_secs: f64, x: &Self::State, _u: &()) -> Self::State {
        Timed {
            t_secs: 1.0,
            x: self.0.derivative(t_secs, &x.x, &()),
        }
    }
}

/// Up to `h_secs` of Filippov's sliding motion ([`Filippov`]) from `(t, x)` on the surface,
/// stopped just past the first instant the surface stops holding the state (the unclamped
/// [`Filippov::weight`] leaves `[0, 1]`) or the caller's extra `mode(x)` changes (e.g. another
/// joint's decision), located by [`rk4_step_located`].
///
/// `event` is true when the step stopped early; the caller then re-evaluates on the returned
/// state (`weight` outside `[0, 1]`: sliding ended; otherwise its own mode changed) and goes on
/// for the rest of the step. If the weight is already outside `[0, 1]` (or NaN) at the start,
/// nothing is integrated: the result is `x` itself with `taken_secs = 0` and `event = true`.
pub fn rk4_step_sliding<D, F, M, G>(
    sliding: &Filippov<'_, D, F>,
    t_secs: f64,
    x: &D::State,
    h_secs: f64,
    mode: G,
) -> Located<D::State>
where
    D: Dynamics,
    D::Input: Copy,
    F: Fn(&D::State, &D::State) -> f64,
    M: PartialEq,
    G: Fn(&D::State) -> M,
{
    if !holds(sliding.weight(t_secs, x)) {
        return Located {
            state: *x,
            taken_secs: 0.0,
            event: true,
        };
    }
    let start = Timed { t_secs, x: *x };
    let r = rk4_step_located(
        &Clocked(sliding),
        t_secs,
        &start,
        h_secs,
        &(),
        |s: &Timed<D::State>| (holds(sliding.weight(s.t_secs, &s.x)), mode(&s.x)),
    );
    Located {
        state: r.state.x,
        taken_secs: r.taken_secs,
        event: r.event,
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

    /// The relay `ṡ = u + c(t, y)`, `ẏ = 1` with `u ∈ {−1, +1}` (the law `u = −sign(s)`), on
    /// `x = (s, y)`; the surface is `s = 0`, so `ṡ = f[0]`.
    struct Relay<C> {
        c: C,
    }
    impl<C: Fn(f64, f64) -> f64> Dynamics for Relay<C> {
        type State = Vector2<f64>;
        type Input = f64;
        fn derivative(&self, t: f64, x: &Vector2<f64>, u: &f64) -> Vector2<f64> {
            Vector2::new(u + (self.c)(t, x[1]), 1.0)
        }
    }
    fn surface_rate(_x: &Vector2<f64>, f: &Vector2<f64>) -> f64 {
        f[0]
    }

    #[test]
    fn relay_chatters_under_located_switching() {
        // The control that motivates the sliding step: from s = 0 the law u = −sign(s) flips at
        // every located crossing and time hardly advances.
        let sys = Relay { c: |_t, _y| 0.5 };
        let mut x = Vector2::new(0.0, 0.0);
        let mut t = 0.0;
        for _ in 0..64 {
            let u = if x[0] > 0.0 { -1.0 } else { 1.0 };
            let r = rk4_step_located(&sys, t, &x, 0.01, &u, |s: &Vector2<f64>| s[0] > 0.0);
            t += r.taken_secs;
            x = r.state;
        }
        assert!(t < 1e-6, "64 located steps advanced {t} s");
    }

    #[test]
    fn relay_with_constant_drift_slides_forever() {
        // ṡ_lo = −1 + 0.5 = −0.5, ṡ_hi = 1 + 0.5 = 1.5: λ = 0.25, the equivalent input −0.5.
        let sys = Relay { c: |_t, _y| 0.5 };
        let fil = Filippov::new(&sys, -1.0, 1.0, surface_rate);
        let x0 = Vector2::new(0.0, 0.0);
        assert_eq!(fil.weight(0.0, &x0), 0.25);
        assert_eq!(fil.rates(0.0, &x0), (-0.5, 1.5));
        assert_eq!(fil.derivative(0.0, &x0, &()), Vector2::new(0.0, 1.0));
        let mut x = x0;
        let mut t = 0.0;
        for _ in 0..1000 {
            let r = rk4_step_sliding(&fil, t, &x, 0.01, |_: &Vector2<f64>| ());
            assert!(!r.event, "sliding ended at t = {t}");
            assert_eq!(r.taken_secs, 0.01);
            t += r.taken_secs;
            x = r.state;
        }
        assert!(x[0].abs() < 1e-15, "s = {}", x[0]);
        assert!((x[1] - 10.0).abs() < 1e-12, "y = {}", x[1]);
        assert_eq!(fil.weight(t, &x), 0.25);
    }

    #[test]
    fn relay_sliding_ends_where_the_drift_reaches_the_relay() {
        // c = y/2, y = t: λ = (1 − y/2)/2 leaves [0, 1] (through 0) at y = 2; meanwhile
        // ṡ = −1 + c + 2λ = 0, so s stays at 0.
        let sys = Relay {
            c: |_t, y: f64| 0.5 * y,
        };
        let fil = Filippov::new(&sys, -1.0, 1.0, surface_rate);
        let mut x = Vector2::new(0.0, 0.0);
        let mut t = 0.0;
        let mut steps = 0;
        loop {
            let r = rk4_step_sliding(&fil, t, &x, 0.01, |_: &Vector2<f64>| ());
            assert!(r.taken_secs > 0.0);
            t += r.taken_secs;
            x = r.state;
            steps += 1;
            assert!(steps < 1000, "no exit by t = {t}");
            if r.event {
                break;
            }
        }
        assert!((t - 2.0).abs() < 1e-9, "exit at t = {t}");
        assert!((x[1] - 2.0).abs() < 1e-9, "exit at y = {}", x[1]);
        assert!(x[0].abs() < 1e-12, "s = {}", x[0]);
        // Just past the exit the weight is below 0: u = −1 alone now drives ṡ ≥ 0 (away).
        let w = fil.weight(t, &x);
        assert!(w < 0.0 && w > -1e-9, "λ = {w}");
        // A further call takes nothing.
        let r = rk4_step_sliding(&fil, t, &x, 0.01, |_: &Vector2<f64>| ());
        assert!(r.event && r.taken_secs == 0.0 && r.state == x);
    }

    #[test]
    fn sliding_weight_sees_the_time_of_each_trial() {
        // c = t/2 (time, not state): the exit is at t = 2 from t = 1, so only a weight
        // evaluated at each bisection trial's own time finds it.
        let sys = Relay {
            c: |t: f64, _y| 0.5 * t,
        };
        let fil = Filippov::new(&sys, -1.0, 1.0, surface_rate);
        let x = Vector2::new(0.0, 5.0);
        let r = rk4_step_sliding(&fil, 1.0, &x, 1.5, |_: &Vector2<f64>| ());
        assert!(r.event);
        assert!((r.taken_secs - 1.0).abs() < 1e-9, "took {}", r.taken_secs);
        assert!((r.state[1] - 6.0).abs() < 1e-9);
    }

    #[test]
    fn sliding_stops_at_the_callers_mode_change() {
        let sys = Relay { c: |_t, _y| 0.5 };
        let fil = Filippov::new(&sys, -1.0, 1.0, surface_rate);
        let x = Vector2::new(0.0, 0.0);
        let r = rk4_step_sliding(&fil, 0.0, &x, 1.0, |s: &Vector2<f64>| s[1] > 0.3);
        assert!(r.event);
        assert!((r.taken_secs - 0.3).abs() < 1e-9, "took {}", r.taken_secs);
        assert!(holds(fil.weight(r.taken_secs, &r.state)));
    }

    #[test]
    fn sliding_does_not_start_where_the_surface_does_not_hold() {
        // c = 1.5: both inputs drive ṡ > 0 (λ = (1 − 1.5)/2 = −0.25).
        let sys = Relay { c: |_t, _y| 1.5 };
        let fil = Filippov::new(&sys, -1.0, 1.0, surface_rate);
        let x = Vector2::new(0.0, 0.0);
        assert_eq!(fil.weight(0.0, &x), -0.25);
        let r = rk4_step_sliding(&fil, 0.0, &x, 0.01, |_: &Vector2<f64>| ());
        assert_eq!((r.taken_secs, r.event, r.state), (0.0, true, x));
        // The field clamps λ to 0 there: it is f(−1).
        assert_eq!(fil.derivative(0.0, &x, &()), sys.derivative(0.0, &x, &-1.0));
    }

    #[test]
    fn weight_is_nan_where_the_input_does_not_move_the_surface() {
        // Surface y = const: ẏ = 1 under both inputs.
        let sys = Relay { c: |_t, _y| 0.0 };
        let fil = Filippov::new(&sys, -1.0, 1.0, |_x: &Vector2<f64>, f: &Vector2<f64>| f[1]);
        let x = Vector2::new(0.3, 0.0);
        assert!(fil.weight(0.0, &x).is_nan());
        let r = rk4_step_sliding(&fil, 0.0, &x, 0.01, |_: &Vector2<f64>| ());
        assert_eq!((r.taken_secs, r.event), (0.0, true));
        // The field is the midpoint.
        assert_eq!(fil.derivative(0.0, &x, &()), Vector2::new(0.0, 1.0));
    }

    /// `q̇ = v`, `v̇ = −k q − 0.1 v + sin q`: affine in the stiffness `k` with a state-dependent
    /// gain, like the arm.
    struct SwitchedSpring;
    impl Dynamics for SwitchedSpring {
        type State = Vector2<f64>;
        type Input = f64;
        fn derivative(&self, _t: f64, x: &Vector2<f64>, k: &f64) -> Vector2<f64> {
            Vector2::new(x[1], -k * x[0] - 0.1 * x[1] + libm::sin(x[0]))
        }
    }

    #[test]
    fn for_an_input_affine_system_the_combination_is_the_equivalent_control() {
        // Surface s = v + 0.3 q: ṡ = v̇ + 0.3 q̇.
        let sys = SwitchedSpring;
        let (k_lo, k_hi) = (0.3, 1.0);
        let rate = |_x: &Vector2<f64>, f: &Vector2<f64>| f[1] + 0.3 * f[0];
        let fil = Filippov::new(&sys, k_lo, k_hi, rate);
        let x = Vector2::new(0.4, -0.12);
        let w = fil.weight(0.0, &x);
        assert!(w > 0.0 && w < 1.0, "λ = {w}");
        let k_eq = (1.0 - w) * k_lo + w * k_hi;
        let f_eq = sys.derivative(0.0, &x, &k_eq);
        let f = fil.derivative(0.0, &x, &());
        assert!((f - f_eq).amax() < 1e-15, "{f} vs {f_eq}");
        assert!(rate(&x, &f).abs() < 1e-15);
        // The equivalent stiffness in closed form: v̇ + 0.3 v = 0.
        let closed = (-0.1 * x[1] + libm::sin(x[0]) + 0.3 * x[1]) / x[0];
        assert!((k_eq - closed).abs() < 1e-14, "{k_eq} vs {closed}");
    }
}
