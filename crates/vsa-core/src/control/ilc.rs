//! Anticipatory iterative learning control for soft robots: D3.2.2 §4, eq. (69)-(87).
//!
//! One trial `k` plays the whole input `r^k(t) = ff^k(t) + K_on(t)·e^k(t)` (feed-forward plus
//! the on-line TVLQR feedback of eq. (79)); after the trial the off-line law of eq. (69)-(71)
//! learns the next feed-forward from what was applied and the error it left:
//!
//! `ff^{k+1}(t) = r^k(t) + K_off(t)·[e_q^k(t), e_q̇^k(t)]`, with `e = x_d − x`.
//!
//! So `r^{k+1} = r^k + K_off e^k + K_on (e^{k+1} − e^k)`: eq. (69)-(70)'s `c(e^k, e^{k+1}, t)`
//! with `ILC_off` entering off-line and `ILC_on` on-line at the control rate.
//!
//! # Pieces
//! - [`DecentralizedJoint`]: joint `i` of the arm seen alone, eq. (72)-(73), with its
//!   linearization along the desired trajectory, eq. (76)-(77) ([`DecentralizedJoint::linearize`])
//!   and the nominal feed-forward `r⁰(t)` of §4.4 ([`DecentralizedJoint::nominal_feedforward`]).
//! - [`offline_gains`]: `K_off(t)` of eq. (83), (85), (86) from the Riccati solution `S(t)`
//!   (computed elsewhere: `control::lqr`), `B(t)`, `R` and `ε`, with the eq. (82) convergence
//!   factor ([`convergence_factor`]).
//! - [`update`]: the off-line learning step over caller slices; [`q_filter`]: the zero-phase
//!   low-pass that makes it robust (see *Robustness* below).
//! - [`IlcTrial`]: a whole-arm [`Controller`] that plays one trial and records `r^k` and the
//!   measured state, so the learner gets `r^k` and `e^k` afterwards.
//!
//! # Sign convention
//! Eq. (72) adds `+G τ_i`: the paper's `τ_i` is the torque the spring exerts *on the link*. In
//! this crate `τ_e` is the spring's restoring torque ([`crate::model::spring`]), so the paper's
//! `τ_i` is `−τ_e(q − r, d)`, and eq. (72) reads `I q̈ = −β q̇ − τ_e(q − r, d) + I Δ`. (With
//! `+τ_e` the model would be unstable.) Then `∂τ_i/∂q = −σ` and `∂τ_i/∂r = +σ`, with the
//! stiffness `σ = ∂τ_e/∂q > 0`, so eq. (77) is
//! `A(t) = [[0, 1], [−σ/I, −β/I]]`, `B(t) = [0, σ/I]ᵀ` with `σ` at `(q_d(t) − r⁰(t), d(t))`.
//!
//! # Units: continuous time
//! `S(t)`, `B(t)` and the gains are those of the *continuous-time* problem eq. (78)-(80):
//! `B = [0, b]ᵀ` with `b = σ/I` in (rad/s²)/rad, `K_doff = (1 + α)/b` in seconds,
//! `K_poff` dimensionless. The learning law applies them to errors sampled at the control
//! period `T`. Read in discrete time instead (`B_d ≈ B T`, `S` of the discrete Riccati
//! equation), `K_off = (1 + α) B_d†` is `1/T` times larger (at 200 Hz, 200 times): the update
//! then overcorrects the error every sample by two orders of magnitude and diverges in the
//! first iteration. Eq. (82) is a statement about the continuous input-to-velocity gain `b`;
//! it holds for the sampled law when `bT ≪ 1` and the sampled error approximates the
//! continuous one.
//!
//! # Robustness
//! Eq. (81) assumes the linear model (76) with the equilibrium `r` applied instantly. A real
//! motor is a servo (bandwidth 30-50 rad/s for a qbmove): it adds phase lag at high
//! frequency, where the learning gain `K_off` is large compared with the plant's gain, and the
//! literal law then amplifies high-frequency error from trial to trial until it diverges (our
//! simulation: within a few iterations with a 40 rad/s servo; on hardware the error "grows
//! again after ~20 iterations at high stiffness"). [`q_filter`] removes those frequencies from
//! the learned feed-forward `ff − r⁰` every trial (the standard Q-filter of robust ILC), at the
//! price of a residual error at frequencies above its cut-off.

#[cfg(test)]
mod tests;

use core::fmt;

use crate::control::Controller;
use crate::error::{Allowed, ConfigError, finite, non_negative, positive};
use crate::hal::{JointCommand, JointLimits, JointState};
use crate::model::actuation::Actuation;
use crate::model::discrete::{JointModel, ModelError};
use crate::model::joint::JointParams;
use crate::model::spring::Spring;
use nalgebra::Vector2;

/// The default `ε` of eq. (85): "We heuristically found that for our experimental setup a good
/// choice is ε = 0.9" (D3.2.2 §4.6).
pub const DEFAULT_EPSILON: f64 = 0.9;

/// A 2×2 matrix, row-major: `m[row][col]`.
pub type Mat2 = [[f64; 2]; 2];

/// Why an ILC routine refused its input. Every variant names what and where.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum IlcError {
    /// A scalar parameter out of range (`R`, `ε`, the Q-filter's cut-off, the period, …).
    Config(ConfigError),
    /// A caller buffer shorter than the horizon (or than it must be).
    BufferLength {
        /// The buffer's name (`"q_rad"`, `"k_on"`, …).
        buffer: &'static str,
        /// The joint it belongs to, for the whole-arm controller.
        joint: Option<usize>,
        /// Its length.
        len: usize,
        /// The length it needs.
        required: usize,
    },
    /// A value in a buffer that cannot be used (not finite, a zero input gain, …).
    BadSample {
        /// The buffer's name.
        buffer: &'static str,
        /// The joint it belongs to, for the whole-arm controller.
        joint: Option<usize>,
        /// The sample index.
        sample: usize,
        /// The value found.
        value: f64,
        /// What is allowed.
        allowed: Allowed,
    },
    /// The nominal feed-forward `r⁰` could not be solved at this sample.
    Feedforward {
        /// The sample index.
        sample: usize,
        /// Why.
        failure: NewtonFailure,
    },
    /// The model layer refused the linearization point at this sample.
    Model {
        /// The sample index.
        sample: usize,
        /// The model's error.
        source: ModelError,
    },
    /// The spring is not set by a preset (an ideal linear VSA), but the decentralized model
    /// and [`IlcTrial`] command `(r, d)`.
    SpringWithoutPreset,
    /// A command outside the device's limits: refused, never sent.
    Limit {
        /// The joint.
        joint: usize,
        /// The sample index.
        sample: usize,
        /// `"equilibrium_rad"` or `"preset_rad"`.
        field: &'static str,
        /// The value that would have been commanded.
        value: f64,
        /// The allowed range's lower end.
        min: f64,
        /// The allowed range's upper end.
        max: f64,
    },
    /// Eq. (86) is undefined: the integral of `K_don` over the horizon is zero or not finite
    /// (`S₂₂ = 0`, e.g. `Q = 0`).
    Eq86Undefined {
        /// `∫K_pon` (trapezoidal sum over samples).
        k_pon_integral: f64,
        /// `∫K_don` (trapezoidal sum over samples).
        k_don_integral: f64,
    },
    /// A tick whose sample index is beyond a record buffer.
    TickBeyondBuffers {
        /// The joint.
        joint: usize,
        /// The buffer (`"applied_rad"` or `"measured"`).
        buffer: &'static str,
        /// The tick's sample index.
        sample: usize,
        /// The buffer's length.
        len: usize,
    },
}

impl From<ConfigError> for IlcError {
    fn from(e: ConfigError) -> Self {
        IlcError::Config(e)
    }
}

struct Joint(Option<usize>);

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(j) => write!(f, "joint {j}: "),
            None => Ok(()),
        }
    }
}

impl fmt::Display for IlcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            IlcError::Config(e) => write!(f, "{e}"),
            IlcError::BufferLength {
                buffer,
                joint,
                len,
                required,
            } => write!(
                f,
                "{}buffer {buffer} has {len} samples, needs at least {required}",
                Joint(joint)
            ),
            IlcError::BadSample {
                buffer,
                joint,
                sample,
                value,
                allowed,
            } => write!(f, "{}{buffer}[{sample}] = {value}: {allowed}", Joint(joint)),
            IlcError::Feedforward { sample, failure } => {
                write!(f, "nominal feed-forward r0 at sample {sample}: {failure}")
            }
            IlcError::Model { sample, source } => {
                write!(f, "linearization at sample {sample}: {source}")
            }
            IlcError::SpringWithoutPreset => write!(
                f,
                "the spring is not set by a preset; the decentralized ILC commands (r, d)"
            ),
            IlcError::Limit {
                joint,
                sample,
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "joint {joint}, sample {sample}: {}; refused",
                ConfigError::new(field, value, Allowed::Range { min, max })
            ),
            IlcError::Eq86Undefined {
                k_pon_integral,
                k_don_integral,
            } => write!(
                f,
                "eq. (86) K_poff = (∫K_pon / ∫K_don)·K_doff is undefined: ∫K_pon = \
                 {k_pon_integral}, ∫K_don = {k_don_integral} (samples)"
            ),
            IlcError::TickBeyondBuffers {
                joint,
                buffer,
                sample,
                len,
            } => write!(
                f,
                "joint {joint}: tick at sample {sample} is beyond buffer {buffer} ({len} samples)"
            ),
        }
    }
}

impl core::error::Error for IlcError {}

/// Why the Newton solve for `r⁰` failed at a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NewtonFailure {
    /// An input of the solve is not finite.
    NonFinite {
        /// Which (`"q_rad"`, `"qd_rad_per_sec"`, `"qdd_rad_per_s2"`, `"preset_rad"`).
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// No deflection gives the torque the trajectory needs (the spring saturates, or its
    /// torque stops being finite before the root is bracketed).
    NoBracket {
        /// The spring torque `τ_e` the inverse dynamics asks for (N m).
        required_torque_nm: f64,
        /// The largest deflection tried (rad).
        deflection_tried_rad: f64,
    },
    /// The spring is not set by a preset (an ideal linear VSA): no stiffness input for `d`.
    SpringWithoutPreset,
    /// The iteration limit was reached before the tolerance.
    NotConverged {
        /// Iterations done.
        iterations: u32,
        /// The torque residual left (N m).
        residual_nm: f64,
        /// The bracket's width left (rad).
        bracket_rad: f64,
    },
}

impl fmt::Display for NewtonFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            NewtonFailure::NonFinite { field, value } => {
                write!(f, "{field} = {value} is not finite")
            }
            NewtonFailure::SpringWithoutPreset => write!(f, "the spring is not set by a preset"),
            NewtonFailure::NoBracket {
                required_torque_nm,
                deflection_tried_rad,
            } => write!(
                f,
                "no deflection up to {deflection_tried_rad} rad gives the required spring torque \
                 {required_torque_nm} N m"
            ),
            NewtonFailure::NotConverged {
                iterations,
                residual_nm,
                bracket_rad,
            } => write!(
                f,
                "not converged after {iterations} iterations (residual {residual_nm} N m, \
                 bracket {bracket_rad} rad)"
            ),
        }
    }
}

/// The guarded Newton iteration of [`DecentralizedJoint::nominal_equilibrium`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonConfig {
    /// Stop when a step or the bracket is smaller than this (rad). Default `1e-12`.
    pub tolerance_rad: f64,
    /// Iterations allowed after bracketing. Default 60 (bisection alone halves a bracket of
    /// 1 rad to `1e-18` in 60).
    pub max_iterations: u32,
}

impl Default for NewtonConfig {
    fn default() -> Self {
        Self {
            tolerance_rad: 1e-12,
            max_iterations: 60,
        }
    }
}

/// The desired trajectory of one joint, sampled at the control period `T` (`t_n = n T`).
///
/// `qdd_rad_per_s2` is the desired acceleration `q̈_d`, given by the caller per sample (the
/// analytic derivative where the trajectory has one, as for eq. (88); otherwise a central
/// difference of `q̇_d`). It enters only the nominal feed-forward `r⁰` (§4.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory<'a> {
    /// `q_d(t_n)` (rad).
    pub q_rad: &'a [f64],
    /// `q̇_d(t_n)` (rad/s).
    pub qd_rad_per_sec: &'a [f64],
    /// `q̈_d(t_n)` (rad/s²).
    pub qdd_rad_per_s2: &'a [f64],
    /// The stiffness preset `d(t_n)` (rad), the stiffness input of eq. (87).
    pub preset_rad: &'a [f64],
}

/// `Err` unless `buf.len() >= required`.
fn need(
    buffer: &'static str,
    joint: Option<usize>,
    len: usize,
    required: usize,
) -> Result<(), IlcError> {
    if len >= required {
        Ok(())
    } else {
        Err(IlcError::BufferLength {
            buffer,
            joint,
            len,
            required,
        })
    }
}

impl Trajectory<'_> {
    /// Check that every buffer holds at least `horizon` samples.
    pub fn check(&self, horizon: usize) -> Result<(), IlcError> {
        need("q_rad", None, self.q_rad.len(), horizon)?;
        need("qd_rad_per_sec", None, self.qd_rad_per_sec.len(), horizon)?;
        need("qdd_rad_per_s2", None, self.qdd_rad_per_s2.len(), horizon)?;
        need("preset_rad", None, self.preset_rad.len(), horizon)
    }
}

/// The linearization of eq. (76)-(77) at one sample: `ẋ ≈ A x + B r + W`, `B = [0, b]ᵀ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Linearization {
    /// `A(t) = [[0, 1], [−σ/I, −β/I]]`.
    pub a: Mat2,
    /// `b(t) = σ/I` ((rad/s²)/rad), the only non-zero entry of `B(t) = [0, b]ᵀ`.
    pub b_rad_per_s2_per_rad: f64,
}

/// Joint `i` of a soft robot seen alone, D3.2.2 eq. (72)-(73):
///
/// `ẋ = F x + G τ_i(q, r) + D`, `F = [[0, 1], [0, −β/I]]`, `G = [0, 1/I]ᵀ`, `D = [0, Δ + η]ᵀ`,
///
/// with `τ_i = −τ_e(q − r, d)` in this crate's convention (see the [module docs](self)), so
/// `I q̈ = −β q̇ − τ_e(q − r, d) + I Δ`. `η(t)` (coupling, unmodelled dynamics) is what the
/// learning compensates; it is not part of the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecentralizedJoint<S> {
    /// `I_i`, the inertia seen from the joint (kg m²).
    pub inertia_kg_m2: f64,
    /// `β_i`, the damping seen from the joint (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// The elastic transmission (eq. (87) for a qbmove: [`crate::model::spring::QbmoveSpring`]).
    pub spring: S,
    /// `Δ_i`, the constant disturbance of eq. (73) (rad/s²: it adds to `q̈` directly, so a
    /// constant external torque `τ` is `Δ = τ/I`).
    pub disturbance_rad_per_s2: f64,
}

impl<S: Spring + Clone> DecentralizedJoint<S> {
    /// Checked parameters: `I > 0`, `β ≥ 0`, `Δ` finite.
    pub fn new(
        inertia_kg_m2: f64,
        damping_nm_s_per_rad: f64,
        spring: S,
        disturbance_rad_per_s2: f64,
    ) -> Result<Self, ConfigError> {
        positive("inertia_kg_m2", inertia_kg_m2)?;
        non_negative("damping_nm_s_per_rad", damping_nm_s_per_rad)?;
        finite("disturbance_rad_per_s2", disturbance_rad_per_s2)?;
        Ok(Self {
            inertia_kg_m2,
            damping_nm_s_per_rad,
            spring,
            disturbance_rad_per_s2,
        })
    }

    fn input(&self, preset_rad: f64) -> Result<f64, IlcError> {
        self.spring
            .input_for_preset(preset_rad)
            .ok_or(IlcError::SpringWithoutPreset)
    }

    /// Eq. (72): `ẋ = [q̇, (−β q̇ − τ_e(q − r, d))/I + Δ]`.
    pub fn derivative(
        &self,
        q_rad: f64,
        qd_rad_per_sec: f64,
        equilibrium_rad: f64,
        preset_rad: f64,
    ) -> Result<[f64; 2], IlcError> {
        let u = self.input(preset_rad)?;
        let tau_e = self.spring.torque(q_rad - equilibrium_rad, u);
        Ok([
            qd_rad_per_sec,
            (-self.damping_nm_s_per_rad * qd_rad_per_sec - tau_e) / self.inertia_kg_m2
                + self.disturbance_rad_per_s2,
        ])
    }

    /// Eq. (76)-(77) at one point `(q_d, q̇_d, r⁰, d)`, taken from the model layer: the
    /// continuous linearization [`crate::model::discrete::DiscreteModel::continuous`] of the
    /// 1-DoF joint `JointParams { I, β, spring }` with instant actuation, at `x = [q_d, q̇_d]`,
    /// `u = [r⁰, d]`: `A` is its `A_c`, `b` the `r` column of its `B_c`. (`Δ` is constant and
    /// drops out of the Jacobians.) The tests check it against eq. (87)'s closed form
    /// `σ = 2ak·cosh(ad)·cosh(a(q − r)) + m`.
    pub fn linearize(
        &self,
        q_rad: f64,
        qd_rad_per_sec: f64,
        equilibrium_rad: f64,
        preset_rad: f64,
    ) -> Result<Linearization, ModelError> {
        let u = match self.spring.input_for_preset(preset_rad) {
            Some(u) => u,
            None => {
                return Err(ModelError::Actuation {
                    field: "spring",
                    expected: "a spring set by a preset",
                });
            }
        };
        let params = JointParams {
            inertia_kg_m2: self.inertia_kg_m2,
            damping_nm_s_per_rad: self.damping_nm_s_per_rad,
            spring: self.spring.clone(),
        };
        let model = JointModel::new(params, Actuation::INSTANT, Actuation::INSTANT)?;
        let (a, b) = model.continuous(
            &Vector2::new(q_rad, qd_rad_per_sec),
            &Vector2::new(equilibrium_rad, u),
        )?;
        Ok(Linearization {
            a: [[a[(0, 0)], a[(0, 1)]], [a[(1, 0)], a[(1, 1)]]],
            b_rad_per_s2_per_rad: b[(1, 0)],
        })
    }

    /// [`linearize`](Self::linearize) at every sample of `trajectory` about `r⁰`: `A(t_n)`
    /// into `a_out[n]`, `b(t_n)` into `b_out[n]`. The horizon is `b_out.len()`; `a_out`,
    /// `r0_rad` and the trajectory must be at least as long.
    pub fn linearize_along(
        &self,
        trajectory: &Trajectory<'_>,
        r0_rad: &[f64],
        a_out: &mut [Mat2],
        b_out: &mut [f64],
    ) -> Result<(), IlcError> {
        let n = b_out.len();
        trajectory.check(n)?;
        need("r0_rad", None, r0_rad.len(), n)?;
        need("a_out", None, a_out.len(), n)?;
        for (sample, (a, b)) in a_out.iter_mut().zip(b_out.iter_mut()).enumerate() {
            let l = self
                .linearize(
                    trajectory.q_rad[sample],
                    trajectory.qd_rad_per_sec[sample],
                    r0_rad[sample],
                    trajectory.preset_rad[sample],
                )
                .map_err(|source| IlcError::Model { sample, source })?;
            *a = l.a;
            *b = l.b_rad_per_s2_per_rad;
        }
        Ok(())
    }

    /// The nominal equilibrium `r⁰` at one sample (§4.4). The paper prints
    /// `0 = F x_d + G τ(q_d, r⁰) + [0, Δ]ᵀ`, which lost its derivative: it must be
    /// `ẋ_d = F x_d + G τ(q_d, r⁰) + [0, Δ]ᵀ` (its first row, `q̇_d = q̇_d`, holds anyway; the
    /// printed form would force `q̇_d = 0`). The second row is the inverse dynamics
    ///
    /// `τ_e(q_d − r⁰, d) = I (Δ − q̈_d) − β q̇_d`,
    ///
    /// solved for the deflection `φ = q_d − r⁰` by Newton's method guarded by a bracket:
    /// `τ_e` increases with `φ` (`σ > 0`), so the root is bracketed by stepping out from the
    /// linear guess `τ*/σ(0)` with doubling steps; every Newton step that leaves the bracket
    /// (or meets `σ ≤ 0`, or a non-finite value) is replaced by bisection.
    pub fn nominal_equilibrium(
        &self,
        q_rad: f64,
        qd_rad_per_sec: f64,
        qdd_rad_per_s2: f64,
        preset_rad: f64,
        newton: &NewtonConfig,
    ) -> Result<f64, NewtonFailure> {
        for (field, value) in [
            ("q_rad", q_rad),
            ("qd_rad_per_sec", qd_rad_per_sec),
            ("qdd_rad_per_s2", qdd_rad_per_s2),
            ("preset_rad", preset_rad),
        ] {
            if !value.is_finite() {
                return Err(NewtonFailure::NonFinite { field, value });
            }
        }
        let u = self
            .spring
            .input_for_preset(preset_rad)
            .ok_or(NewtonFailure::SpringWithoutPreset)?;
        let target = self.inertia_kg_m2 * (self.disturbance_rad_per_s2 - qdd_rad_per_s2)
            - self.damping_nm_s_per_rad * qd_rad_per_sec;
        let phi = solve_deflection(&self.spring, u, target, newton)?;
        Ok(q_rad - phi)
    }

    /// [`nominal_equilibrium`](Self::nominal_equilibrium) at every sample: `r⁰(t_n)` into
    /// `r0_out[n]`. The horizon is `r0_out.len()`; the trajectory must be at least as long.
    /// Fails at the first sample that does not converge, naming it.
    pub fn nominal_feedforward(
        &self,
        trajectory: &Trajectory<'_>,
        newton: &NewtonConfig,
        r0_out: &mut [f64],
    ) -> Result<(), IlcError> {
        trajectory.check(r0_out.len())?;
        for (sample, r0) in r0_out.iter_mut().enumerate() {
            *r0 = self
                .nominal_equilibrium(
                    trajectory.q_rad[sample],
                    trajectory.qd_rad_per_sec[sample],
                    trajectory.qdd_rad_per_s2[sample],
                    trajectory.preset_rad[sample],
                    newton,
                )
                .map_err(|failure| IlcError::Feedforward { sample, failure })?;
        }
        Ok(())
    }
}

/// The deflection `φ` with `τ_e(φ, u) = target`, by bracketed Newton (see
/// [`DecentralizedJoint::nominal_equilibrium`]).
fn solve_deflection<S: Spring>(
    spring: &S,
    u: f64,
    target: f64,
    newton: &NewtonConfig,
) -> Result<f64, NewtonFailure> {
    let h = |phi: f64| spring.torque(phi, u) - target;
    let sigma0 = spring.stiffness(0.0, u);
    let mut phi = if sigma0 > 0.0 && sigma0.is_finite() {
        target / sigma0
    } else {
        0.0
    };
    let h0 = h(phi);
    if h0 == 0.0 {
        return Ok(phi);
    }
    // Bracket [lo, hi] with h(lo) < 0 < h(hi), stepping out from the guess.
    let (mut lo, mut hi) = (phi, phi);
    let dir = if h0 < 0.0 { 1.0 } else { -1.0 };
    let mut step = phi.abs().max(1e-3);
    let mut found = false;
    for _ in 0..64 {
        let next = phi + dir * step;
        let hn = h(next);
        if !hn.is_finite() {
            return Err(NewtonFailure::NoBracket {
                required_torque_nm: target,
                deflection_tried_rad: next,
            });
        }
        if (hn >= 0.0) == (dir > 0.0) {
            if dir > 0.0 {
                lo = phi;
                hi = next;
            } else {
                lo = next;
                hi = phi;
            }
            found = true;
            break;
        }
        phi = next;
        step *= 2.0;
    }
    if !found {
        return Err(NewtonFailure::NoBracket {
            required_torque_nm: target,
            deflection_tried_rad: phi,
        });
    }
    // Newton from the bracket's midpoint; every step that leaves the bracket bisects.
    let mut x = 0.5 * (lo + hi);
    let mut residual = h(x);
    for _ in 0..newton.max_iterations {
        if residual == 0.0 {
            return Ok(x);
        }
        if residual < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let sigma = spring.stiffness(x, u);
        let newton_x = x - residual / sigma;
        let next = if sigma > 0.0 && newton_x.is_finite() && newton_x > lo && newton_x < hi {
            newton_x
        } else {
            0.5 * (lo + hi)
        };
        let moved = (next - x).abs();
        x = next;
        residual = h(x);
        if moved <= newton.tolerance_rad || hi - lo <= newton.tolerance_rad {
            return Ok(x);
        }
    }
    Err(NewtonFailure::NotConverged {
        iterations: newton.max_iterations,
        residual_nm: residual,
        bracket_rad: hi - lo,
    })
}

/// What [`offline_gains`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GainReport {
    /// The largest eq. (82) convergence factor `|1 − K_off B| / |1 + R⁻¹BᵀSB|` over the
    /// horizon (equals `ε` for the choice (83), (85)).
    pub max_convergence_factor: f64,
    /// The sample where it is largest.
    pub worst_sample: usize,
    /// The ratio `∫K_pon dt / ∫K_don dt` of eq. (86) (1/s), by the trapezoidal rule.
    pub position_velocity_ratio_per_sec: f64,
}

/// `ε ∈ [0, 1)` and `R > 0`, finite.
fn check_weights(r: f64, epsilon: f64) -> Result<(), IlcError> {
    positive("r", r)?;
    if !(epsilon.is_finite() && (0.0..1.0).contains(&epsilon)) {
        let allowed = if epsilon < 0.0 {
            Allowed::AtLeast {
                min: 0.0,
                reason: "ε ∈ [0, 1), eq. (85)",
            }
        } else {
            Allowed::AtMost {
                max: 1.0,
                reason: "ε ∈ [0, 1), eq. (85): strictly below 1",
            }
        };
        return Err(IlcError::Config(ConfigError::new(
            "epsilon", epsilon, allowed,
        )));
    }
    Ok(())
}

/// The eq. (82) convergence factor at one sample: `|1 − K_off B| / |1 + R⁻¹BᵀSB|`, with
/// `B = [0, b]ᵀ` (so `K_off B = K_doff b` and `BᵀSB = b² S₂₂`). Below 1 the ILC converges
/// (eq. (81)).
pub fn convergence_factor(k_off: [f64; 2], b: f64, s: &Mat2, r: f64) -> f64 {
    let num = 1.0 - k_off[1] * b;
    let den = 1.0 + b * b * s[1][1] / r;
    (num / den).abs()
}

/// The off-line gains `K_off(t) = [K_poff, K_doff]` of eq. (83), (85), (86) into `k_off_out`,
/// from the continuous Riccati solution `S(t)` (eq. (80), from `control::lqr`), the input
/// column `B(t) = [0, b(t)]ᵀ` (eq. (77), [`DecentralizedJoint::linearize_along`]), the input
/// weight `R > 0` (constant, as in all of the paper's experiments: 3, 1, 2, 3; the paper allows
/// `R(t)`) and `ε ∈ [0, 1)` ([`DEFAULT_EPSILON`]); all in continuous-time units (see
/// the [module docs](self)).
///
/// Per sample: `B† = [0, 1/b]` (the Moore-Penrose pseudo-inverse of `[0, b]ᵀ`),
/// `α = ε (1 + R⁻¹BᵀSB)` (eq. (85)), `K_doff = (1 + α)/b` (eq. (83)); `Γ = [K_poff, 0]` spans
/// `ker Bᵀ`, with `K_poff = (∫K_pon / ∫K_don)·K_doff` (eq. (86)) and
/// `K_on = R⁻¹BᵀS = (b/R)[S₂₁, S₂₂]` (eq. (79)). The horizon is `k_off_out.len()`; `s` and `b`
/// must be at least as long. Errors: `R ≤ 0`, `ε ∉ [0, 1)`, a short buffer, `b` zero or not
/// finite at a sample, `S` not finite, or `∫K_don = 0` (eq. (86) undefined).
pub fn offline_gains(
    s: &[Mat2],
    b: &[f64],
    r: f64,
    epsilon: f64,
    k_off_out: &mut [[f64; 2]],
) -> Result<GainReport, IlcError> {
    check_weights(r, epsilon)?;
    let n = k_off_out.len();
    if n == 0 {
        return Err(IlcError::BufferLength {
            buffer: "k_off_out",
            joint: None,
            len: 0,
            required: 1,
        });
    }
    need("s", None, s.len(), n)?;
    need("b", None, b.len(), n)?;
    // Pass 1: K_doff, and the trapezoidal integrals of K_pon, K_don (uniform sampling: the
    // period cancels in their ratio).
    let (mut int_p, mut int_d) = (0.0, 0.0);
    for (sample, ((k, s), &b)) in k_off_out.iter_mut().zip(s).zip(b).enumerate() {
        if !(b.is_finite() && b != 0.0) {
            return Err(IlcError::BadSample {
                buffer: "b",
                joint: None,
                sample,
                value: b,
                allowed: Allowed::Finite,
            });
        }
        for &v in s.iter().flatten() {
            if !v.is_finite() {
                return Err(IlcError::BadSample {
                    buffer: "s",
                    joint: None,
                    sample,
                    value: v,
                    allowed: Allowed::Finite,
                });
            }
        }
        let alpha = epsilon * (1.0 + b * b * s[1][1] / r);
        let weight = if sample == 0 || sample + 1 == n {
            0.5
        } else {
            1.0
        };
        int_p += weight * b * s[1][0] / r;
        int_d += weight * b * s[1][1] / r;
        *k = [0.0, (1.0 + alpha) / b];
    }
    if n == 1 {
        // One sample: the "integrals" are the values.
        int_p = b[0] * s[0][1][0] / r;
        int_d = b[0] * s[0][1][1] / r;
    }
    let ratio = int_p / int_d;
    if !ratio.is_finite() {
        return Err(IlcError::Eq86Undefined {
            k_pon_integral: int_p,
            k_don_integral: int_d,
        });
    }
    // Pass 2: K_poff, and the convergence factor.
    let mut report = GainReport {
        max_convergence_factor: 0.0,
        worst_sample: 0,
        position_velocity_ratio_per_sec: ratio,
    };
    for (sample, ((k, s), &b)) in k_off_out.iter_mut().zip(s).zip(b).enumerate() {
        k[0] = ratio * k[1];
        let f = convergence_factor(*k, b, s, r);
        if f > report.max_convergence_factor {
            report.max_convergence_factor = f;
            report.worst_sample = sample;
        }
    }
    Ok(report)
}

/// One off-line learning step of eq. (69)-(71) for one joint:
/// `ff_next[n] = applied[n] + K_off[n]·[q_d[n] − q[n], q̇_d[n] − q̇[n]]`.
///
/// `applied_rad` is `r^k`, the whole input of trial `k` (feed-forward plus feedback, as
/// [`IlcTrial`] records it); `measured[n] = [q, q̇]` the state measured at sample `n`. The
/// horizon is `ff_next.len()`; every input must be at least as long. A non-finite result
/// (an incomplete or diverged trial) is an error naming the sample.
pub fn update(
    applied_rad: &[f64],
    measured: &[[f64; 2]],
    desired_q_rad: &[f64],
    desired_qd_rad_per_sec: &[f64],
    k_off: &[[f64; 2]],
    ff_next: &mut [f64],
) -> Result<(), IlcError> {
    let n = ff_next.len();
    need("applied_rad", None, applied_rad.len(), n)?;
    need("measured", None, measured.len(), n)?;
    need("q_rad", None, desired_q_rad.len(), n)?;
    need("qd_rad_per_sec", None, desired_qd_rad_per_sec.len(), n)?;
    need("k_off", None, k_off.len(), n)?;
    let mut bad = false;
    for (((((out, &r), x), &q), &qd), k) in ff_next
        .iter_mut()
        .zip(applied_rad)
        .zip(measured)
        .zip(desired_q_rad)
        .zip(desired_qd_rad_per_sec)
        .zip(k_off)
    {
        let v = r + k[0] * (q - x[0]) + k[1] * (qd - x[1]);
        bad |= !v.is_finite();
        *out = v;
    }
    if bad && let Some((sample, &value)) = ff_next.iter().enumerate().find(|(_, v)| !v.is_finite())
    {
        return Err(IlcError::BadSample {
            buffer: "ff_next",
            joint: None,
            sample,
            value,
            allowed: Allowed::Finite,
        });
    }
    Ok(())
}

/// The second-order Butterworth low-pass of the Q-filter, by the bilinear transform with the
/// cut-off pre-warped (`K = tan(π f_c T)`), in transposed direct form II.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Butterworth2 {
    /// Numerator `b₀, b₁, b₂`.
    pub b: [f64; 3],
    /// Denominator `a₁, a₂` (`a₀ = 1`).
    pub a: [f64; 2],
}

impl Butterworth2 {
    /// The filter with cut-off `cutoff_hz` (−3 dB) at sampling period `period_secs`;
    /// `0 < f_c < 1/(2T)` (below Nyquist).
    pub fn new(cutoff_hz: f64, period_secs: f64) -> Result<Self, ConfigError> {
        positive("period_secs", period_secs)?;
        let nyquist = 0.5 / period_secs;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist) {
            return Err(ConfigError::new(
                "cutoff_hz",
                cutoff_hz,
                Allowed::Range {
                    min: 0.0,
                    max: nyquist,
                },
            ));
        }
        let k = libm::tan(core::f64::consts::PI * cutoff_hz * period_secs);
        let k2 = k * k;
        let s2 = core::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + s2 * k + k2);
        let b0 = k2 * norm;
        Ok(Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k2 - 1.0) * norm, (1.0 - s2 * k + k2) * norm],
        })
    }

    /// The state `(z₁, z₂)` in which a constant input `x` gives the output `x` from the first
    /// sample on (unit DC gain): `z₁ = (1 − b₀)x`, `z₂ = (b₂ − a₂)x`.
    pub fn steady_state(&self, x: f64) -> [f64; 2] {
        [(1.0 - self.b[0]) * x, (self.b[2] - self.a[1]) * x]
    }

    /// One sample through the filter in state `z`.
    #[inline]
    pub fn step(&self, z: &mut [f64; 2], x: f64) -> f64 {
        let y = self.b[0] * x + z[0];
        z[0] = self.b[1] * x - self.a[0] * y + z[1];
        z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// The Q-filter of robust ILC on the learned feed-forward: `ff ← r⁰ + Q(ff − r⁰)`, with `Q` a
/// zero-phase low-pass: the 2nd-order Butterworth [`Butterworth2`] run forward then backward
/// over the trial (filtfilt), so the learned correction is not delayed; its magnitude response
/// is the Butterworth's squared (−6 dB at `cutoff_hz`, 4th-order roll-off above).
///
/// In place on `ff_rad` (the horizon is its length; `r0_rad` at least as long), no
/// allocation. Edges: each pass starts in the filter's steady state for a constant input
/// equal to its first sample ([`Butterworth2::steady_state`]: initial-state matching, as
/// scipy's `lfilter_zi`, but without scipy's padding by odd extension, which would need a
/// buffer), so a learned correction that is flat near an edge passes unchanged and no start-up
/// transient enters the trial. `cutoff_hz = None` leaves `ff_rad` unchanged (the literal law).
/// Choose the cut-off above the trajectory's content and below the frequencies where the
/// literal law diverges (for eq. (88)'s trajectory, 1/π Hz, with a 40 rad/s servo: 1-2 Hz).
pub fn q_filter(
    ff_rad: &mut [f64],
    r0_rad: &[f64],
    cutoff_hz: Option<f64>,
    period_secs: f64,
) -> Result<(), IlcError> {
    let Some(cutoff_hz) = cutoff_hz else {
        return Ok(());
    };
    let filter = Butterworth2::new(cutoff_hz, period_secs)?;
    let n = ff_rad.len();
    need("r0_rad", None, r0_rad.len(), n)?;
    if n == 0 {
        return Ok(());
    }
    for (sample, &v) in ff_rad.iter().enumerate() {
        if !v.is_finite() {
            return Err(IlcError::BadSample {
                buffer: "ff_rad",
                joint: None,
                sample,
                value: v,
                allowed: Allowed::Finite,
            });
        }
    }
    let mut z = filter.steady_state(ff_rad[0] - r0_rad[0]);
    for (f, &r0) in ff_rad.iter_mut().zip(r0_rad) {
        *f = filter.step(&mut z, *f - r0);
    }
    let mut z = filter.steady_state(ff_rad[n - 1]);
    for (f, &r0) in ff_rad.iter_mut().zip(r0_rad).rev() {
        *f = filter.step(&mut z, *f) + r0;
    }
    Ok(())
}

/// One joint's buffers for a trial of [`IlcTrial`].
///
/// The horizon `n` is `feedforward_rad.len()`; `q_rad`, `qd_rad_per_sec`, `preset_rad` and
/// `k_on` must hold at least `n` samples. The records `applied_rad` (`r^k`) and `measured`
/// (`[q, q̇]`) get one entry per tick, at the tick's sample index; a tick beyond them is an
/// error.
#[derive(Debug)]
pub struct IlcJoint<'a> {
    /// `q_d(t_n)` (rad).
    pub q_rad: &'a [f64],
    /// `q̇_d(t_n)` (rad/s).
    pub qd_rad_per_sec: &'a [f64],
    /// The preset `d(t_n)` (rad) commanded with the equilibrium.
    pub preset_rad: &'a [f64],
    /// The feed-forward `ff^k(t_n)` (rad): `r⁰` in the first trial, then [`update`]'s output.
    pub feedforward_rad: &'a [f64],
    /// The on-line TVLQR gain `K_on(t_n) = [K_pon, K_don]` (eq. (79), from `control::lqr`).
    pub k_on: &'a [[f64; 2]],
    /// The device's limits for this joint ([`crate::hal::Actuator::limits`]): commands outside
    /// `equilibrium_rad` or `preset_rad` are refused.
    pub limits: JointLimits,
    /// Record: the whole input `r^k(t_n)` applied (rad).
    pub applied_rad: &'a mut [f64],
    /// Record: the measured `[q, q̇](t_n)`.
    pub measured: &'a mut [[f64; 2]],
}

/// A whole-arm [`Controller`] playing one ILC trial for `N` joints (D3.2.2 Fig. 31).
///
/// At a tick at `t_ns` the sample index is `k = round(t_ns / T)`; past the horizon the last
/// sample holds (`k` clamped to `n − 1` for the trajectory, gains and feed-forward). Joint
/// `i` is commanded
///
/// `JointCommand::EquilibriumPreset { r_i = ff_i[k] + K_on,i[k]·[q_d − q, q̇_d − q̇], d_i[k] }`
///
/// (the on-line part of eq. (70)-(71)) from the measured state, and `r_i` and the measured
/// `[q, q̇]` are recorded at index `k`.
///
/// **Limits**: a command outside the joint's `JointLimits` (equilibrium or preset range, or
/// not finite) is *refused*, not clamped: the step returns [`IlcError::Limit`] naming joint,
/// sample, value and range, nothing is written to the commands, and the tick loop ends the
/// run before anything is sent. A clamp would feed the learner an `r^k` the device never saw,
/// or hide a diverging law.
///
/// [`Controller::reset`] rewinds: it fills the records with NaN, so a trial that ends early
/// leaves NaN where no tick came, and [`update`] refuses it by sample.
#[derive(Debug)]
pub struct IlcTrial<'a, const N: usize> {
    joints: [IlcJoint<'a>; N],
    period_ns: u64,
    horizon: usize,
}

impl<'a, const N: usize> IlcTrial<'a, N> {
    /// A trial over `joints` at control period `period_ns` (> 0). Every joint must have the
    /// same horizon (> 0), and its trajectory, preset and gain buffers at least that long.
    pub fn new(joints: [IlcJoint<'a>; N], period_ns: u64) -> Result<Self, IlcError> {
        if period_ns == 0 {
            return Err(IlcError::Config(ConfigError::new(
                "period_ns",
                0.0,
                Allowed::Positive,
            )));
        }
        let horizon = joints.first().map_or(0, |j| j.feedforward_rad.len());
        for (i, j) in joints.iter().enumerate() {
            let joint = Some(i);
            need(
                "feedforward_rad",
                joint,
                j.feedforward_rad.len(),
                horizon.max(1),
            )?;
            if j.feedforward_rad.len() != horizon {
                return Err(IlcError::BufferLength {
                    buffer: "feedforward_rad",
                    joint,
                    len: j.feedforward_rad.len(),
                    required: horizon,
                });
            }
            need("q_rad", joint, j.q_rad.len(), horizon)?;
            need("qd_rad_per_sec", joint, j.qd_rad_per_sec.len(), horizon)?;
            need("preset_rad", joint, j.preset_rad.len(), horizon)?;
            need("k_on", joint, j.k_on.len(), horizon)?;
        }
        Ok(Self {
            joints,
            period_ns,
            horizon,
        })
    }

    /// Joint `i`'s buffers (to read the records after the trial), or `None` if `i ≥ N`.
    pub fn joint(&self, i: usize) -> Option<&IlcJoint<'a>> {
        self.joints.get(i)
    }

    /// The buffers back.
    pub fn into_joints(self) -> [IlcJoint<'a>; N] {
        self.joints
    }

    /// The horizon `n` (samples).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The sample index of a tick at `t_ns`: `round(t_ns / T)`.
    pub fn sample_of(&self, t_ns: u64) -> usize {
        let k = (t_ns / self.period_ns)
            + u64::from(t_ns % self.period_ns >= self.period_ns.div_ceil(2));
        usize::try_from(k).unwrap_or(usize::MAX)
    }

    /// The command for joint `i` at sample `k` from its measured state (checked, not sent).
    fn command_for(&self, i: usize, k: usize, state: &JointState) -> Result<(f64, f64), IlcError> {
        let j = &self.joints[i];
        let s = k.min(self.horizon - 1);
        let e = Vector2::new(
            j.q_rad[s] - state.shaft_rad,
            j.qd_rad_per_sec[s] - state.shaft_rad_per_sec,
        );
        let r = j.feedforward_rad[s] + j.k_on[s][0] * e[0] + j.k_on[s][1] * e[1];
        let d = j.preset_rad[s];
        for (field, value, range) in [
            ("equilibrium_rad", r, j.limits.equilibrium_rad),
            ("preset_rad", d, j.limits.preset_rad),
        ] {
            if !range.contains(value) {
                return Err(IlcError::Limit {
                    joint: i,
                    sample: k,
                    field,
                    value,
                    min: range.min,
                    max: range.max,
                });
            }
        }
        for (buffer, len) in [
            ("applied_rad", j.applied_rad.len()),
            ("measured", j.measured.len()),
        ] {
            if k >= len {
                return Err(IlcError::TickBeyondBuffers {
                    joint: i,
                    buffer,
                    sample: k,
                    len,
                });
            }
        }
        Ok((r, d))
    }
}

impl<const N: usize> Controller for IlcTrial<'_, N> {
    type Error = IlcError;

    fn joints(&self) -> Option<usize> {
        Some(N)
    }

    fn step(
        &mut self,
        t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), IlcError> {
        need("states", None, states.len(), N)?;
        need("commands", None, commands.len(), N)?;
        let k = self.sample_of(t_ns);
        // Check every joint before recording or commanding any.
        let mut out = [(0.0, 0.0); N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.command_for(i, k, &states[i])?;
        }
        for (i, (r, d)) in out.into_iter().enumerate() {
            let j = &mut self.joints[i];
            j.applied_rad[k] = r;
            j.measured[k] = [states[i].shaft_rad, states[i].shaft_rad_per_sec];
            commands[i] = JointCommand::EquilibriumPreset {
                equilibrium_rad: r,
                preset_rad: d,
            };
        }
        Ok(())
    }

    fn reset(&mut self) {
        for j in &mut self.joints {
            j.applied_rad.fill(f64::NAN);
            j.measured.fill([f64::NAN; 2]);
        }
    }
}
