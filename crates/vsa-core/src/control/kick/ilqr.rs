//! The VSA kick (Garabini et al., ICRA 2012, *the VSA Kick paper*, §II, eqs. (1)-(3), Table II)
//! solved by the box-constrained iLQR of [`crate::control::ilqr`] (Braun et al., *Robots driven
//! by compliant actuators: optimal control under actuation constraints*, §VI, eqs. (43)-(45)).
//!
//! # The discrete problem
//! State `x = [q, q̇]`, input `u = [θ, k]`, boxes `|θ| ≤ θ_max`, `k ∈ [k_min, k_max]`, `N`
//! control periods of `h = T/N` with `(θ, k)` held over each. [`KickDynamics::step`] is the
//! **exact** solution of eq. (1), `m q̈ = k(θ − q)`, over one period (the harmonic oscillator
//! about `θ` with `ω = √(k/m)`, Remark 1's eq. (10)):
//!
//! `q⁺ = θ + (q − θ) cos ωh + q̇ sin(ωh)/ω`, `q̇⁺ = q̇ cos ωh − ω(q − θ) sin ωh`,
//!
//! and [`KickDynamics::jacobians`] its exact derivatives in `q`, `q̇`, `θ` and `k` (the last
//! through `ω`, `∂ω/∂k = 1/(2mω)`).
//!
//! # The cost and the terminal constraint
//! Eq. (2)-(3): maximize `q̇(T)` subject to `q(T) = 0`. The iLQR minimizes
//!
//! `J = −q̇_N + ν q_N + ½ρ q_N² + Σ_k ½ε h (‖(u_k − u_c)/s‖²)`,
//!
//! an **augmented Lagrangian** of the terminal constraint: [`plan_ilqr`] solves the inner
//! problem with the iLQR for a multiplier `ν`, then sets `ν ← ν + ρ q_N` (the first-order
//! multiplier update) and solves again from the last trajectory, until `|q_N| ≤`
//! [`KickIlqrOptions::position_tolerance_rad`]. When an update shrinks `|q_N|` by less than 4×,
//! `ρ` grows by [`RHO_GROWTH`] (up to [`RHO_MAX`]): with almost every control at a bound the
//! multiplier alone can creep. At convergence the penalty term is below `½ρ·tol²` and `ν` is
//! the constraint's multiplier: the speed is that of the constrained discrete problem, not of a
//! penalized one. Defaults: `ρ = 10` (per rad², the cost being in rad/s), tolerance `1e-7` rad.
//!
//! The running term is a tiny Tikhonov regularization about the box centre `u_c` scaled by the
//! half-widths `s` (both inputs in box units), `ε = 1e-6` by default: it keeps `Q_uu` positive
//! definite where the dynamics give it rank one (the terminal Hessian `diag(ρ, 0)` is rank one,
//! the step is linear in `θ`); summed over the horizon it is at most `εT`. The test
//! `regularization_changes_the_speed_by_less_than_1e_4` finds `ε = 1e-6` against `ε = 0`
//! within 3e-11 relative at 1.5, 2 and 2.5 s.
//!
//! **The ε continuation** ([`KickIlqrOptions::continuation`], for the neutral start): the
//! first inner solve uses `ε = 1`, each next one a hundredth of the last, down to `ε = 1e-6`
//! (intermediate solves to `tol_cost = 1e-4`), the multiplier updated between them. (A tenth
//! per stage and intermediate solves to `1e-6` reach the same optimum with 21 iterations at
//! 2 s instead of 15.) Without it
//! the neutral start crawls: at rest every Newton step in `θ` is far outside the box, the
//! clamped step overshoots `q(T) = 0` and the line search cuts `α` to tiny steps (with `ρ = 100`: 103
//! iterations at 2 s, none of 200 converging at 1.5 s or with 400 steps). A large `ε`
//! makes the first steps interior; the later stages sharpen them to bang-bang.
//!
//! # Starts ([`KickStart`])
//! - `Neutral`: `θ = 0`, `k = (k_min + k_max)/2` at every step (the link stays at rest: nothing
//!   of the answer is given).
//! - `Theorem1`: Theorem 1's plan ([`super::vsa::plan`], `{S₂; S₁,₂}` or the stiff SEA)
//!   sampled on the grid (each period's `θ` and `k` are the policy's averages over the period,
//!   so a switch inside a period becomes an intermediate value).
//! - `Policy`: a [`super::check::Policy`] (e.g. class (b)'s best, [`super::check::search`] with
//!   [`super::check::Relaxation::Free`]) sampled the same way.
//! - `Given`: the controls already in the workspace's `u`.
//!
//! # Findings (Fig. 6 joint: `m = 1`, `θ_max = π`, `k ∈ [1, 6.25]`, 200 steps; tests below)
//! Class (b) is [`super::check::search`] with [`super::check::Relaxation::Free`] (continuous
//! time); the iLQR's speeds are of the 200-step discrete problem, so slightly below it:
//!
//! | T (s) | class (b) | iLQR, neutral start | iLQR, warm from (b) | iLQR, warm from Theorem 1 |
//! |---|---|---|---|---|
//! | 1.5 | 20.437997 | 20.437521 (−2.3e-5, 38 it.) | 20.437521 (3 it.) | 20.437521 (3 it.) |
//! | 2.0 | 28.916630 | 28.914995 (−5.7e-5, 21 it.) | 28.914995 (7 it.) | 28.914995 (7 it.) |
//! | 2.5 | 35.187888 | 35.183892 (−1.1e-4, 43 it.) | 35.185118 (−7.9e-5, 6 it.) | **33.842150** (9 it.) |
//!
//! The neutral start alone reaches class (b) within 1.2e-4 at all three `T`, with its
//! structure (one `θ` switch at 1.5 and 2 s; at 2.5 s the wind-up: `θ = +θ_max` first, two `θ`
//! switches). At `T = 2.5 s` the start from Theorem 1's plan stops at the paper's structure
//! `{S₂; S₁,₂}` (`θ = −θ_max`, one switch; Theorem 1's 33.844971 less the discretization), a
//! local optimum 3.8 % below class (b). `|q_N| ≤ 1e-7` rad in every case.

use nalgebra::{SMatrix, SVector};

use super::KickError;
use super::check::Policy;
use super::vsa::{self, VsaKickParams};
use crate::control::ilqr::{
    Cost, Dynamics, Ilqr, IlqrError, IlqrReport, IlqrWorkspace, Problem, RunningDerivatives,
};
use crate::error::{Allowed, ConfigError, positive};

/// A step at a stiffness that is not a finite positive number (the box keeps `k ≥ k_min > 0`,
/// so the solver never asks for one; a caller's direct `step` might).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NonPositiveStiffness {
    /// The stiffness asked for (N m/rad).
    pub k_nm_per_rad: f64,
}

/// The kick's link, eq. (1) `m q̈ = k(θ − q)`, over one control period of `h_secs`, exactly
/// (module docs). `x = [q, q̇]`, `u = [θ, k]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickDynamics {
    /// `m` (kg m²).
    inertia_kg_m2: f64,
    /// `h` (s).
    h_secs: f64,
}

impl KickDynamics {
    /// The link of inertia `inertia_kg_m2` over periods of `h_secs` (both finite, `> 0`).
    pub fn new(inertia_kg_m2: f64, h_secs: f64) -> Result<Self, ConfigError> {
        positive("inertia_kg_m2", inertia_kg_m2)?;
        positive("h_secs", h_secs)?;
        Ok(Self {
            inertia_kg_m2,
            h_secs,
        })
    }

    /// The control period (s).
    pub fn h_secs(&self) -> f64 {
        self.h_secs
    }

    /// `ω = √(k/m)`, or the error for a stiffness that is not finite and positive.
    fn omega(&self, k: f64) -> Result<f64, NonPositiveStiffness> {
        let w = libm::sqrt(k / self.inertia_kg_m2);
        if k.is_finite() && k > 0.0 && w.is_finite() && w > 0.0 {
            Ok(w)
        } else {
            Err(NonPositiveStiffness { k_nm_per_rad: k })
        }
    }
}

impl Dynamics<2, 2> for KickDynamics {
    type Error = NonPositiveStiffness;

    fn step(
        &self,
        _k: usize,
        x: &SVector<f64, 2>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 2>, NonPositiveStiffness> {
        let w = self.omega(u[1])?;
        let (s, c) = (libm::sin(w * self.h_secs), libm::cos(w * self.h_secs));
        let d = x[0] - u[0];
        Ok(SVector::<f64, 2>::new(
            u[0] + d * c + x[1] * s / w,
            x[1] * c - w * d * s,
        ))
    }

    fn jacobians(
        &self,
        _k: usize,
        x: &SVector<f64, 2>,
        u: &SVector<f64, 2>,
    ) -> Result<(SMatrix<f64, 2, 2>, SMatrix<f64, 2, 2>), NonPositiveStiffness> {
        let w = self.omega(u[1])?;
        let h = self.h_secs;
        let (s, c) = (libm::sin(w * h), libm::cos(w * h));
        let d = x[0] - u[0];
        let v = x[1];
        let a = SMatrix::<f64, 2, 2>::new(c, s / w, -w * s, c);
        // ∂/∂ω of q⁺ and q̇⁺ (d cos ωh/dω = −h sin ωh, d sin ωh/dω = h cos ωh).
        let dq_dw = -d * h * s + v * (h * c * w - s) / (w * w);
        let dv_dw = -v * h * s - d * (s + w * h * c);
        let dw_dk = 0.5 / (self.inertia_kg_m2 * w);
        let b = SMatrix::<f64, 2, 2>::new(1.0 - c, dq_dw * dw_dk, w * s, dv_dw * dw_dk);
        Ok((a, b))
    }
}

/// The kick's cost for a multiplier `ν` (module docs): terminal `−q̇ + νq + ½ρq²`, running
/// `½εh‖(u − u_c)/s‖²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickCost {
    /// `ρ`, the augmented Lagrangian's penalty weight (`≥ 0`).
    pub rho: f64,
    /// `ν`, the multiplier of `q(T) = 0`.
    pub multiplier: f64,
    /// `ε·h`: the running regularization's weight per step.
    pub epsilon_h: f64,
    /// `u_c`: the box centre `[0, (k_min + k_max)/2]`.
    pub u_center: [f64; 2],
    /// `s`: the box half-widths `[θ_max, (k_max − k_min)/2]`.
    pub u_scale: [f64; 2],
}

impl Cost<2, 2> for KickCost {
    fn running(&self, _k: usize, _x: &SVector<f64, 2>, u: &SVector<f64, 2>) -> f64 {
        let a = (u[0] - self.u_center[0]) / self.u_scale[0];
        let b = (u[1] - self.u_center[1]) / self.u_scale[1];
        0.5 * self.epsilon_h * (a * a + b * b)
    }

    fn running_derivatives(
        &self,
        _k: usize,
        _x: &SVector<f64, 2>,
        u: &SVector<f64, 2>,
    ) -> RunningDerivatives<2, 2> {
        let w0 = self.epsilon_h / (self.u_scale[0] * self.u_scale[0]);
        let w1 = self.epsilon_h / (self.u_scale[1] * self.u_scale[1]);
        RunningDerivatives {
            l_x: SVector::zeros(),
            l_u: SVector::<f64, 2>::new(
                w0 * (u[0] - self.u_center[0]),
                w1 * (u[1] - self.u_center[1]),
            ),
            l_xx: SMatrix::zeros(),
            l_uu: SMatrix::<f64, 2, 2>::new(w0, 0.0, 0.0, w1),
            l_ux: SMatrix::zeros(),
        }
    }

    fn terminal(&self, x: &SVector<f64, 2>) -> f64 {
        -x[1] + self.multiplier * x[0] + 0.5 * self.rho * x[0] * x[0]
    }

    fn terminal_derivatives(&self, x: &SVector<f64, 2>) -> (SVector<f64, 2>, SMatrix<f64, 2, 2>) {
        (
            SVector::<f64, 2>::new(self.multiplier + self.rho * x[0], -1.0),
            SMatrix::<f64, 2, 2>::new(self.rho, 0.0, 0.0, 0.0),
        )
    }
}

/// `ρ` grows by this factor in [`plan_ilqr`] when `|q_N|` falls by less than 4× over a
/// multiplier update (at the final `ε`).
pub const RHO_GROWTH: f64 = 10.0;
/// The largest `ρ` [`plan_ilqr`] grows to.
pub const RHO_MAX: f64 = 1e8;

/// Where [`plan_ilqr`] starts (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KickStart {
    /// `θ = 0`, `k = (k_min + k_max)/2`.
    Neutral,
    /// Theorem 1's plan ([`vsa::plan`]) averaged over each period.
    Theorem1,
    /// A bang-bang policy of [`super::check`] averaged over each period.
    Policy(Policy),
    /// The controls already in [`IlqrWorkspace::u`].
    Given,
}

/// The options of [`plan_ilqr`]. Each field's default is in its doc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickIlqrOptions {
    /// `ρ` (`> 0`); default 10.
    pub rho: f64,
    /// `ε` of the running regularization (`≥ 0`); default `1e-6`.
    pub epsilon: f64,
    /// The continuation's first `ε` (`≥ epsilon`): the first inner solve uses it, each next
    /// one `epsilon_factor` times the last, down to `epsilon`; default `1e-6` (none).
    pub epsilon_start: f64,
    /// The continuation's factor, in `(0, 1)`; default `0.01`.
    pub epsilon_factor: f64,
    /// The inner solves' `tol_cost` while `ε > epsilon` (the last ones use
    /// `solver.tol_cost`); default `1e-6`.
    pub continuation_tol_cost: f64,
    /// Stop the multiplier updates when `|q_N|` is at most this (rad, `> 0`); default `1e-7`.
    pub position_tolerance_rad: f64,
    /// The most inner solves (multiplier values), `≥ 1`; default 20.
    pub max_outer_iterations: usize,
    /// The inner solver; default [`Ilqr::default`] with `tol_cost = 1e-12`, 200 iterations.
    pub solver: Ilqr,
}

impl Default for KickIlqrOptions {
    fn default() -> Self {
        Self {
            rho: 10.0,
            epsilon: 1e-6,
            epsilon_start: 1e-6,
            epsilon_factor: 0.01,
            continuation_tol_cost: 1e-6,
            position_tolerance_rad: 1e-7,
            max_outer_iterations: 20,
            solver: Ilqr {
                tol_cost: 1e-12,
                max_iterations: 200,
                ..Ilqr::default()
            },
        }
    }
}

impl KickIlqrOptions {
    /// The options for a start far from the optimum ([`KickStart::Neutral`]): the default ones
    /// with the `ε` continuation `1, 1e-2, 1e-4, 1e-6`, the intermediate solves to
    /// `tol_cost = 1e-4` (module docs).
    pub fn continuation() -> Self {
        Self {
            epsilon_start: 1.0,
            epsilon_factor: 0.01,
            continuation_tol_cost: 1e-4,
            ..Self::default()
        }
    }
}

/// What [`plan_ilqr`] found. The workspace holds the trajectory (`x`, `u`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickIlqrPlan {
    /// `q̇_N` (rad/s), the kick's speed.
    pub final_speed_rad_per_sec: f64,
    /// `q_N` (rad).
    pub final_position_rad: f64,
    /// `ν` at the end (the multiplier of `q(T) = 0`).
    pub multiplier: f64,
    /// Inner solves done (multiplier values).
    pub outer_iterations: usize,
    /// Accepted iLQR steps over all inner solves.
    pub iterations: usize,
    /// Backward passes over all inner solves.
    pub backward_passes: usize,
    /// Whether `|q_N| ≤ position_tolerance_rad` and the last inner solve converged.
    pub converged: bool,
    /// The last inner solve's report.
    pub report: IlqrReport<NonPositiveStiffness>,
    /// `N`.
    pub steps: usize,
    /// `h = T/N` (s).
    pub h_secs: f64,
}

/// Why [`plan_ilqr`] could not run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KickIlqrError {
    /// A parameter or option out of range.
    Config(ConfigError),
    /// Theorem 1's plan for the `Theorem1` start failed.
    Kick(KickError),
    /// The iLQR refused the problem (buffers too short, …).
    Ilqr(IlqrError),
}

impl From<ConfigError> for KickIlqrError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<KickError> for KickIlqrError {
    fn from(e: KickError) -> Self {
        Self::Kick(e)
    }
}

impl From<IlqrError> for KickIlqrError {
    fn from(e: IlqrError) -> Self {
        Self::Ilqr(e)
    }
}

impl core::fmt::Display for KickIlqrError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::Kick(e) => write!(f, "Theorem 1 start: {e}"),
            Self::Ilqr(e) => write!(f, "iLQR: {e}"),
        }
    }
}

impl core::error::Error for KickIlqrError {}

/// The checked parameters: `(k_min, k_max)`.
fn check_params(p: &VsaKickParams, steps: usize) -> Result<(), ConfigError> {
    positive("inertia_kg_m2", p.inertia_kg_m2)?;
    positive("theta_max_rad", p.theta_max_rad)?;
    positive("k_min_nm_per_rad", p.k_min_nm_per_rad)?;
    positive("k_max_nm_per_rad", p.k_max_nm_per_rad)?;
    positive("terminal_time_secs", p.terminal_time_secs)?;
    if p.k_min_nm_per_rad >= p.k_max_nm_per_rad {
        return Err(ConfigError::new(
            "k_min_nm_per_rad",
            p.k_min_nm_per_rad,
            Allowed::AtMost {
                max: p.k_max_nm_per_rad,
                reason: "must be < k_max_nm_per_rad",
            },
        ));
    }
    if steps == 0 {
        return Err(ConfigError::new(
            "steps",
            0.0,
            Allowed::AtLeast {
                min: 1.0,
                reason: "the horizon needs a control period",
            },
        ));
    }
    Ok(())
}

/// The average over `[a, b)` of a piecewise-constant function with levels `lo`/`hi`
/// switching at `switches` (sorted), starting at `start_hi`.
fn average(a: f64, b: f64, switches: &[f64], start_hi: bool, lo: f64, hi: f64) -> f64 {
    let mut level_hi = start_hi;
    let mut t = a;
    let mut acc = 0.0;
    for &s in switches {
        if s <= a {
            level_hi = !level_hi;
            continue;
        }
        if s >= b {
            break;
        }
        acc += (s - t) * if level_hi { hi } else { lo };
        t = s;
        level_hi = !level_hi;
    }
    acc += (b - t) * if level_hi { hi } else { lo };
    acc / (b - a)
}

/// Fills `u` (`steps·2` entries, `[θ_k, k_k]`) with `start` sampled on the grid of
/// `h = T/steps` (each period's average of the policy). `Given` leaves `u` alone.
pub fn fill_start(
    params: &VsaKickParams,
    steps: usize,
    start: &KickStart,
    u: &mut [f64],
) -> Result<(), KickIlqrError> {
    check_params(params, steps)?;
    if u.len() < 2 * steps {
        return Err(IlqrError::BufferTooShort {
            field: "u",
            required: 2 * steps,
            available: u.len(),
        }
        .into());
    }
    let h = params.terminal_time_secs / steps as f64;
    let (th, k_lo, k_hi) = (
        params.theta_max_rad,
        params.k_min_nm_per_rad,
        params.k_max_nm_per_rad,
    );
    match start {
        KickStart::Given => {}
        KickStart::Neutral => {
            for pair in u[..2 * steps].chunks_exact_mut(2) {
                pair[0] = 0.0;
                pair[1] = 0.5 * (k_lo + k_hi);
            }
        }
        KickStart::Theorem1 => {
            let plan = vsa::plan(params)?;
            let theta_sw = [plan.theta_switch_secs];
            let (soft, stiff) = (plan.soften_secs, plan.stiffen_secs);
            let k_sw = [soft, stiff];
            let k_switches: &[f64] = if stiff > soft { &k_sw } else { &[] };
            for (i, pair) in u[..2 * steps].chunks_exact_mut(2).enumerate() {
                let (a, b) = (h * i as f64, h * (i + 1) as f64);
                pair[0] = average(a, b, &theta_sw, false, -th, th);
                pair[1] = average(a, b, k_switches, true, k_lo, k_hi);
            }
        }
        KickStart::Policy(p) => {
            let theta_hi = p.theta_start_rad > 0.0;
            let k_hi_first = p.k_start_nm_per_rad == p.k_max_nm_per_rad;
            for (i, pair) in u[..2 * steps].chunks_exact_mut(2).enumerate() {
                let (a, b) = (h * i as f64, h * (i + 1) as f64);
                pair[0] = average(a, b, p.theta_switches(), theta_hi, -th, th);
                pair[1] = average(a, b, p.k_switches(), k_hi_first, k_lo, k_hi);
            }
        }
    }
    Ok(())
}

/// The kick of `params` over `steps` periods by the iLQR with an augmented-Lagrangian outer
/// loop on `q(T) = 0` (module docs), from `start`, in the caller's workspace (`N = steps`,
/// `NX = NU = 2`: `x` `2(N+1)`, `u` `2N`, `gains` `4N`, `feedforward` `2N`, trials as `x`, `u`).
/// On return `ws.x` and `ws.u` hold the trajectory. Never panics, never allocates.
pub fn plan_ilqr(
    params: &VsaKickParams,
    steps: usize,
    start: &KickStart,
    options: &KickIlqrOptions,
    ws: &mut IlqrWorkspace<'_>,
) -> Result<KickIlqrPlan, KickIlqrError> {
    check_params(params, steps)?;
    positive("rho", options.rho)?;
    positive("position_tolerance_rad", options.position_tolerance_rad)?;
    if !(options.epsilon.is_finite() && options.epsilon >= 0.0) {
        return Err(ConfigError::new("epsilon", options.epsilon, Allowed::NonNegative).into());
    }
    if !(options.epsilon_start.is_finite() && options.epsilon_start >= 0.0) {
        return Err(
            ConfigError::new("epsilon_start", options.epsilon_start, Allowed::NonNegative).into(),
        );
    }
    if !(options.epsilon_factor > 0.0 && options.epsilon_factor < 1.0) {
        return Err(ConfigError::new(
            "epsilon_factor",
            options.epsilon_factor,
            Allowed::Range { min: 0.0, max: 1.0 },
        )
        .into());
    }
    if options.max_outer_iterations == 0 {
        return Err(ConfigError::new(
            "max_outer_iterations",
            0.0,
            Allowed::AtLeast {
                min: 1.0,
                reason: "one inner solve at least",
            },
        )
        .into());
    }
    fill_start(params, steps, start, ws.u)?;
    let h = params.terminal_time_secs / steps as f64;
    let dynamics = KickDynamics::new(params.inertia_kg_m2, h)?;
    let (k_lo, k_hi) = (params.k_min_nm_per_rad, params.k_max_nm_per_rad);
    let lo = [-params.theta_max_rad, k_lo];
    let hi = [params.theta_max_rad, k_hi];
    let mut epsilon = options.epsilon_start.max(options.epsilon);
    let mut cost = KickCost {
        rho: options.rho,
        multiplier: 0.0,
        epsilon_h: epsilon * h,
        u_center: [0.0, 0.5 * (k_lo + k_hi)],
        u_scale: [params.theta_max_rad, 0.5 * (k_hi - k_lo)],
    };
    for v in ws.feedforward.iter_mut() {
        *v = 0.0;
    }
    let mut plan = KickIlqrPlan {
        final_speed_rad_per_sec: f64::NAN,
        final_position_rad: f64::NAN,
        multiplier: 0.0,
        outer_iterations: 0,
        iterations: 0,
        backward_passes: 0,
        converged: false,
        report: IlqrReport {
            stop: crate::control::ilqr::Stop::MaxIterations,
            iterations: 0,
            backward_passes: 0,
            initial_cost: f64::NAN,
            cost: f64::NAN,
            last_reduction: 0.0,
            projected_gradient: f64::NAN,
            projected_gradient_relative: f64::NAN,
            active: 0,
            mu: 0.0,
        },
        steps,
        h_secs: h,
    };
    let mut last_q = f64::INFINITY;
    for _ in 0..options.max_outer_iterations {
        let last_stage = epsilon <= options.epsilon;
        cost.epsilon_h = epsilon * h;
        let solver = if last_stage {
            options.solver
        } else {
            Ilqr {
                tol_cost: options.continuation_tol_cost,
                ..options.solver
            }
        };
        let problem = Problem {
            dynamics: &dynamics,
            cost: &cost,
            x0: SVector::<f64, 2>::zeros(),
            u_lo: &lo,
            u_hi: &hi,
            horizon: steps,
        };
        let report = solver.solve(&problem, ws)?;
        plan.outer_iterations += 1;
        plan.iterations += report.iterations;
        plan.backward_passes += report.backward_passes;
        plan.report = report;
        let q = ws.x.get(2 * steps).copied().unwrap_or(f64::NAN);
        let v = ws.x.get(2 * steps + 1).copied().unwrap_or(f64::NAN);
        plan.final_position_rad = q;
        plan.final_speed_rad_per_sec = v;
        plan.multiplier = cost.multiplier;
        if !q.is_finite() || (last_stage && !report.stop.converged()) {
            return Ok(plan);
        }
        if last_stage && q.abs() <= options.position_tolerance_rad {
            plan.converged = true;
            return Ok(plan);
        }
        cost.multiplier += cost.rho * q;
        if last_stage && q.abs() > 0.25 * last_q {
            // Too slow a decrease (the classic augmented-Lagrangian rule): a stiffer penalty.
            cost.rho = (cost.rho * RHO_GROWTH).min(RHO_MAX);
        }
        if last_stage {
            last_q = q.abs();
        }
        epsilon = (epsilon * options.epsilon_factor).max(options.epsilon);
    }
    Ok(plan)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
