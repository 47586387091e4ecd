//! SEA kick with one switching: models P, S and A of the VSA Kick paper, §III-A, Table I.
//!
//! # The models (VSA Kick paper, Table I, row "State space definition")
//! The link obeys `q̈ = ω²(θ − q)`, `ω = √(k/m)` (eq. (1)), from rest at 0 with the motor at rest
//! at 0, and the bounded input `|u| ≤ u_max` is
//! - **P**: the motor position, `θ = u` (`u_max` in rad);
//! - **S**: the motor speed, `θ̇ = u` (`u_max` in rad/s; default 3 rad/s);
//! - **A**: the motor acceleration, `θ̈ = u` (`u_max` in rad/s²; default 30 rad/s²).
//!
//! The Maximum Principle makes `u` bang-bang, `u = u_max·sign(λ_n)` (Table I, "Optimal control
//! law"), ending at `+u_max`; with one switching (Proposition 1, eq. (8))
//!
//! `u(t) = −u_max` on `[0, t₁)`, `u(t) = +u_max` on `[t₁, T]`,
//!
//! and the terminal constraint `q(T) = 0` (eq. (3), (9)) fixes `t₁`.
//!
//! # Derivation (checked against Table I)
//! Let `n` = 0, 1, 2 for P, S, A: `θ` is the `n`-th integral of `u`. The link's response from rest
//! to `θ(t) = tⁿ/n!` is `q = ω⁻ⁿ Rₙ(ωt)` with
//!
//! `R₀(x) = 1 − cos x`, `R₁(x) = x − sin x`, `R₂(x) = x²/2 − (1 − cos x)`,
//!
//! (each `Rₙ` the integral of `Rₙ₋₁`, `R₋₁ = sin`), and `u = −u_max + 2u_max·H(t − t₁)` gives by
//! superposition, with the phases `τ = ωT` and `s = ω(T − t₁)`,
//!
//! `q(T) = u_max ω⁻ⁿ (2Rₙ(s) − Rₙ(τ))`, `q̇(T) = u_max ω¹⁻ⁿ (2Rₙ₋₁(s) − Rₙ₋₁(τ))`.
//!
//! So `t₁ = T − s/ω` where `s` solves **`2Rₙ(s) = Rₙ(τ)`**, and `v_max = q̇(T)`. Expanded, these
//! are exactly the paper's rows:
//! - P: `cos s = (1 + cos τ)/2`, `t₁ = (ωT − arccos((cos ωT + 1)/2))/ω`,
//!   `v_max = u_max ω (2√(1 − cos⁴(ωT/2)) − sin ωT)` (Table I, model P);
//! - S: `ω(T − 2t₁) − 2 sin(ω(T − t₁)) + sin ωT = 0`,
//!   `v_max = u_max (−2cos(ω(T − t₁)) + cos ωT + 1)` (Table I, model S);
//! - A: `−ω²(T² − 4Tt₁ + 2t₁²) − 4cos(ω(T − t₁)) + 2cos ωT + 2 = 0`,
//!   `v_max = (u_max/ω)(ω(T − 2t₁) − 2 sin(ω(T − t₁)) + sin ωT)` (Table I, model A).
//!
//! The printed switching times and final speeds agree with this derivation and with RK4
//! simulation (tests below); no correction to them was needed. Two OCR defects of Table I are
//! noted: model S's state equation lost its first row (`ẋ₁ = x₂`; it reads
//! `ẋ = [α²(x₃ − x₁); u]` with `α` for `ω`), and the `λ̇ᵀ` rows of P and S carry a stray `egin`.
//!
//! # Computing the switch
//! - **P**, closed form: `4 sin²(s/2) = 2 sin²(τ/2)`, i.e. `s = 2 asin(|sin(τ/2)|/√2)`, the same
//!   `s` as the paper's `arccos(cos²(τ/2))` without its cancellation near `τ = 0`; `s ≤ π/2`.
//!   For `τ > 2π` other phases `2πj + s < τ` also give `q(T) = 0` with the **same** speed (and
//!   `2πj − s` a smaller one); the plan returns the latest switch, `s` itself. When `τ` is a
//!   multiple of `2π`, `s = 0`: no switch, and [`plan`] returns
//!   [`KickError::NoSwitchingTime`].
//! - **S, A**, implicit: `f(s) = 2Rₙ(s) − Rₙ(τ)` has `f(0) = −Rₙ(τ) < 0`, `f(τ) = Rₙ(τ) > 0` and
//!   `f′(s) = 2Rₙ₋₁(s) ≥ 0` (`R₀, R₁ ≥ 0`), so for every `τ > 0` it has exactly one root in
//!   `(0, τ)`, found by [`super::root::find_root`] on that bracket. A root can only be missing
//!   through floating-point underflow (`Rₙ(τ)` rounding to 0 for `τ` below ~1e-100), which
//!   [`plan`] reports as [`KickError::NoSwitchingTime`]. `R₁` and `R₂` are summed as series for
//!   `|x| < 1`, where the closed forms cancel.
//!
//! # Note on optimality
//! The plan is the optimum among one-switch plans (the paper's assumption, §II). It is also an
//! extremal of the Maximum Principle only while the switching function of Table I (with `ν` set
//! by `λₙ(t₁) = 0`, proof of Proposition 1) keeps its sign on `[0, t₁)`. Checked numerically
//! (test `switching_functions_of_table_i_change_sign_once_at_t1`), this holds for
//! `ωT ≤ s + π ≈ 4.3726` (P, where `λ₂ ∝ sin(s − ω(T − t))`), `ωT ≤ 2π` (S) and
//! `ωT ≲ 7.3554` (A); beyond, `λₙ` changes sign again before `t = 0` and a plan with more
//! switchings would do better. The paper does not state these limits.

use crate::error::{Allowed, ConfigError, positive};
use crate::math::{sin_cos, sqrt};

use super::KickError;
use super::root::{Tolerance, find_root};

/// Default `u_max` of model S (rad/s), the default motor speed bound.
pub const DEFAULT_SPEED_U_MAX_RAD_PER_SEC: f64 = 3.0;
/// Default `u_max` of model A (rad/s²), the default motor acceleration bound.
pub const DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2: f64 = 30.0;
/// The largest phase `ω·T` (rad) accepted: beyond it `sin`/`cos` of the phase lose too many
/// digits for a meaningful switching time.
pub const OMEGA_T_MAX_RAD: f64 = 1e6;

/// Which motor quantity is the bounded input (VSA Kick paper, Table I, the three columns).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SeaModel {
    /// Model P: `u = θ`, the motor (equilibrium) position; `u_max` in rad.
    Position,
    /// Model S: `u = θ̇`, the motor speed; `u_max` in rad/s.
    Speed,
    /// Model A: `u = θ̈`, the motor acceleration; `u_max` in rad/s².
    Acceleration,
}

impl SeaModel {
    /// `n`: `θ` is the `n`-th integral of `u` (0 for P, 1 for S, 2 for A).
    pub const fn order(self) -> u32 {
        match self {
            SeaModel::Position => 0,
            SeaModel::Speed => 1,
            SeaModel::Acceleration => 2,
        }
    }

    /// The unit of `u_max` for this model: `"rad"`, `"rad/s"` or `"rad/s²"`.
    pub const fn u_max_unit(self) -> &'static str {
        match self {
            SeaModel::Position => "rad",
            SeaModel::Speed => "rad/s",
            SeaModel::Acceleration => "rad/s²",
        }
    }
}

/// The inputs of [`plan`]: a plain struct (no CLI types).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaKickParams {
    /// Which motor quantity is bounded.
    pub model: SeaModel,
    /// Spring stiffness `k` (N m/rad), `> 0`.
    pub stiffness_nm_per_rad: f64,
    /// Link inertia `m` (kg m²), `> 0`.
    pub inertia_kg_m2: f64,
    /// The fixed terminal time `T` (s), `> 0`.
    pub final_time_secs: f64,
    /// The input bound `u_max > 0`, in the unit of [`SeaModel::u_max_unit`] (rad, rad/s or
    /// rad/s² for P, S, A).
    pub u_max: f64,
}

impl SeaKickParams {
    /// Model P with the motor position bound `|θ| ≤ theta_max_rad`.
    pub const fn position(
        stiffness_nm_per_rad: f64,
        inertia_kg_m2: f64,
        final_time_secs: f64,
        theta_max_rad: f64,
    ) -> Self {
        Self {
            model: SeaModel::Position,
            stiffness_nm_per_rad,
            inertia_kg_m2,
            final_time_secs,
            u_max: theta_max_rad,
        }
    }

    /// Model S with the default `|θ̇| ≤ 3 rad/s` ([`DEFAULT_SPEED_U_MAX_RAD_PER_SEC`]).
    pub const fn speed(
        stiffness_nm_per_rad: f64,
        inertia_kg_m2: f64,
        final_time_secs: f64,
    ) -> Self {
        Self {
            model: SeaModel::Speed,
            stiffness_nm_per_rad,
            inertia_kg_m2,
            final_time_secs,
            u_max: DEFAULT_SPEED_U_MAX_RAD_PER_SEC,
        }
    }

    /// Model A with the default `|θ̈| ≤ 30 rad/s²` ([`DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2`]).
    pub const fn acceleration(
        stiffness_nm_per_rad: f64,
        inertia_kg_m2: f64,
        final_time_secs: f64,
    ) -> Self {
        Self {
            model: SeaModel::Acceleration,
            stiffness_nm_per_rad,
            inertia_kg_m2,
            final_time_secs,
            u_max: DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2,
        }
    }
}

/// The one-switch bang-bang plan (VSA Kick paper, Proposition 1, eq. (8)) and what it achieves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaKickPlan {
    /// The model planned for.
    pub model: SeaModel,
    /// `ω = √(k/m)` (rad/s).
    pub omega_rad_per_sec: f64,
    /// The terminal time `T` (s).
    pub final_time_secs: f64,
    /// The switching time `t₁ ∈ (0, T)` (s).
    pub t1_secs: f64,
    /// The input on `[0, t₁)`: `−u_max` (unit of [`SeaModel::u_max_unit`]).
    pub u_before: f64,
    /// The input on `[t₁, T]`: `+u_max`.
    pub u_after: f64,
    /// The link speed at `T`, `v_max = q̇(T)` (rad/s), reached with `q(T) = 0`.
    pub final_speed_rad_per_sec: f64,
    /// The phase `s = ω(T − t₁)` (rad) solving `2Rₙ(s) = Rₙ(ωT)` (see the [module docs](self)).
    pub switch_phase_rad: f64,
    /// Root-finder iterations (0 for the closed form of model P).
    pub root_iterations: u32,
}

impl SeaKickPlan {
    /// The input `u(t)`: `u_before` for `t < t₁`, `u_after` from `t₁` on (eq. (8)). The plan is
    /// meant for `[0, T]`; outside it the same two levels are held (a NaN `t` gives `u_before`).
    #[inline]
    pub fn sample(&self, t_secs: f64) -> f64 {
        if t_secs >= self.t1_secs {
            self.u_after
        } else {
            self.u_before
        }
    }

    /// `out[i] = u(t0 + i·dt)` ([`Self::sample`]) for every element of the caller's buffer.
    pub fn sample_into(&self, t0_secs: f64, dt_secs: f64, out: &mut [f64]) {
        let mut i = 0.0;
        for o in out.iter_mut() {
            *o = self.sample(t0_secs + i * dt_secs);
            i += 1.0;
        }
    }

    /// The motor position `θ(t)` (rad) the plan produces from `θ(0) = 0` (and rest):
    /// `u_max (−tⁿ + 2(t − t₁)₊ⁿ)/n!` for `t ≥ 0`.
    pub fn motor_rad(&self, t_secs: f64) -> f64 {
        let u = self.u_after;
        let t = t_secs;
        let d = if t > self.t1_secs {
            t - self.t1_secs
        } else {
            0.0
        };
        match self.model {
            SeaModel::Position => self.sample(t),
            SeaModel::Speed => u * (2.0 * d - t),
            SeaModel::Acceleration => u * (d * d - 0.5 * t * t),
        }
    }

    /// The link position and speed `(q, q̇)` (rad, rad/s) at `t ∈ [0, T]` in closed form (by
    /// superposition of the step responses, see the [module docs](self)):
    /// `q = u_max ω⁻ⁿ (2Rₙ(ω(t − t₁)₊) − Rₙ(ωt))`, `q̇ = u_max ω¹⁻ⁿ (2Rₙ₋₁(·) − Rₙ₋₁(ωt))`.
    pub fn link_state(&self, t_secs: f64) -> (f64, f64) {
        let w = self.omega_rad_per_sec;
        let n = self.model.order();
        let x = w * t_secs;
        let d = if t_secs > self.t1_secs {
            w * (t_secs - self.t1_secs)
        } else {
            0.0
        };
        let (pos_scale, vel_scale) = scales(n, self.u_after, w);
        (
            pos_scale * (2.0 * response(n as i32, d) - response(n as i32, x)),
            vel_scale * (2.0 * response(n as i32 - 1, d) - response(n as i32 - 1, x)),
        )
    }
}

/// `(u ω⁻ⁿ, u ω¹⁻ⁿ)`: the position and speed scales of `Rₙ`, `Rₙ₋₁`.
fn scales(n: u32, u: f64, w: f64) -> (f64, f64) {
    match n {
        0 => (u, u * w),
        1 => (u / w, u),
        _ => (u / (w * w), u / w),
    }
}

/// `x − sin x` summed as its series `x³/3! − x⁵/5! + …` (11 terms: relative error < 1e-20 for
/// `|x| ≤ 1`).
fn x_minus_sin_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x * x2 / 6.0;
    let mut sum = term;
    let mut k = 4.0;
    for _ in 0..10 {
        term *= -x2 / (k * (k + 1.0));
        sum += term;
        k += 2.0;
    }
    sum
}

/// `x²/2 − (1 − cos x)` summed as `x⁴/4! − x⁶/6! + …` (11 terms, as above).
fn half_x2_minus_versine_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x2 * x2 / 24.0;
    let mut sum = term;
    let mut k = 5.0;
    for _ in 0..10 {
        term *= -x2 / (k * (k + 1.0));
        sum += term;
        k += 2.0;
    }
    sum
}

/// The unit responses `Rₙ` of the [module docs](self): `R₋₁ = sin`, `R₀ = 1 − cos`,
/// `R₁ = x − sin x`, `R₂ = x²/2 − (1 − cos x)` (VSA Kick paper, Table I: the step, ramp and
/// parabola responses behind the "Switching time" and "Link final speed" rows).
fn response(n: i32, x: f64) -> f64 {
    let small = x.abs() < 1.0;
    match n {
        -1 => libm::sin(x),
        0 => {
            let h = libm::sin(0.5 * x);
            2.0 * h * h
        }
        1 if small => x_minus_sin_series(x),
        1 => x - libm::sin(x),
        _ if small => half_x2_minus_versine_series(x),
        _ => {
            let h = libm::sin(0.5 * x);
            0.5 * x * x - 2.0 * h * h
        }
    }
}

fn validate(p: &SeaKickParams) -> Result<(f64, f64), KickError> {
    positive("stiffness_nm_per_rad", p.stiffness_nm_per_rad)?;
    positive("inertia_kg_m2", p.inertia_kg_m2)?;
    positive("final_time_secs", p.final_time_secs)?;
    positive("u_max", p.u_max)?;
    let w = sqrt(p.stiffness_nm_per_rad / p.inertia_kg_m2);
    let tau = w * p.final_time_secs;
    if !(tau.is_finite() && tau <= OMEGA_T_MAX_RAD) {
        return Err(ConfigError::new(
            "final_time_secs",
            p.final_time_secs,
            Allowed::AtMost {
                max: OMEGA_T_MAX_RAD / w,
                reason: "ω·T ≤ 1e6 rad, ω = √(k/m)",
            },
        )
        .into());
    }
    Ok((w, tau))
}

/// The one-switch plan of `params.model` (VSA Kick paper, Table I and Proposition 1): `t₁`
/// (model P: closed form, Table I "Switching time"; S and A: the root of the implicit equation of
/// the same row), the final speed (Table I "Link final speed") and `u(t)` (eq. (8)).
///
/// Allocation-free; one `asin` for P, one root search (typically ~10 evaluations) for S and A.
///
/// # Errors
/// - [`KickError::Config`] for a stiffness, inertia, `T` or `u_max` that is not a finite number
///   `> 0`, or for `ω·T > 1e6 rad` ([`OMEGA_T_MAX_RAD`]; field `final_time_secs`).
/// - [`KickError::NoSwitchingTime`] when no `t₁` lies strictly inside `(0, T)`: model P with
///   `ωT` a multiple of `2π` (to rounding), or an underflowing `ωT` (below ~1e-100).
/// - [`KickError::Root`] if the root finder fails (not expected: the bracket is proven, see the
///   [module docs](self)).
pub fn plan(params: &SeaKickParams) -> Result<SeaKickPlan, KickError> {
    let (w, tau) = validate(params)?;
    let t = params.final_time_secs;
    let n = params.model.order();
    let (s, root_iterations) = match params.model {
        SeaModel::Position => {
            let (sin_half, _) = sin_cos(0.5 * tau);
            (
                2.0 * libm::asin(sin_half.abs() * core::f64::consts::FRAC_1_SQRT_2),
                0,
            )
        }
        SeaModel::Speed | SeaModel::Acceleration => {
            let ni = n as i32;
            let r_tau = response(ni, tau);
            let root = find_root(
                |s| 2.0 * response(ni, s) - r_tau,
                0.0,
                tau,
                Tolerance::DEFAULT,
            )?;
            (root.x, root.iterations)
        }
    };
    let t1 = (tau - s) / w;
    let (_, vel_scale) = scales(n, params.u_max, w);
    let ni = n as i32;
    let v = vel_scale * (2.0 * response(ni - 1, s) - response(ni - 1, tau));
    if !(t1 > 0.0 && t1 < t && v.is_finite() && v > 0.0) {
        return Err(KickError::NoSwitchingTime {
            model: params.model,
            final_time_secs: t,
            omega_rad_per_sec: w,
        });
    }
    Ok(SeaKickPlan {
        model: params.model,
        omega_rad_per_sec: w,
        final_time_secs: t,
        t1_secs: t1,
        u_before: -params.u_max,
        u_after: params.u_max,
        final_speed_rad_per_sec: v,
        switch_phase_rad: s,
        root_iterations,
    })
}

#[cfg(test)]
mod tests;
