//! Braun et al., "Optimal control of compliantly actuated robots under actuation constraints":
//! the actuator characteristics (§IV, eq. (16)-(19)), the minimalistic model (§VI-A,
//! eq. (24)-(25)) and the constraint embedding (§VI-B/C, eq. (27)-(42)), with the corrections
//! listed below.
//!
//! # Sign convention
//! Braun's `τ(q, θ)` is the *driving* torque on the link (eq. (24): `M q̈ + C q̇ + D q̇ + G = τ`)
//! and his stiffness is `K = −∂τ/∂q` (eq. (18)). Ours ([`crate::model::spring`]) is the
//! *restoring* torque `τ_e(q − r, u)`, with `σ = ∂τ_e/∂q`. So `τ = −τ_e` and `K = σ`. For a joint
//! driven by a [`Spring`], Braun's motor vector is `θ = (r, u)` per joint: the equilibrium `r`
//! and the stiffness input `u` (the qbmove's preset `d`; its motors are `m1,2 = r ± d`).
//!
//! # Actuator characteristics (§IV)
//! [`ActuatorModel::characteristics`] evaluates at a state `(q, θ)` the torque `τ` (eq. (16)),
//! the stiffness `K` (eq. (18)), `∂τ/∂θ` and `∂K/∂θ`. [`Characteristics`] then evaluates the
//! torque controllability condition eq. (17), `det(∂τ/∂θ (∂τ/∂θ)⁺) ≠ 0` (equivalently
//! `∂τ/∂θ` has full row rank `n`), and the rank `r` of eq. (19),
//! `rank(∂k/∂θ (I − (∂τ/∂θ)⁺ ∂τ/∂θ))` with `k = vec(K)`: how many stiffness components the
//! motors can change without changing the torque. For the qbmove `r = 0` at `d = 0` (its
//! stiffness `2ak·cosh(ad)cosh(aφ) + m` is flat in `d` there) and `r = 1` for `d > 0`.
//!
//! # The minimalistic model (§VI-A)
//! [`MinimalModel`] is eq. (24)-(25): the link driven by `τ(q, θ)` and every motor coordinate a
//! critically damped servo `θ̈ = κ²(θ_d − θ) − 2κ θ̇` ([`Servo`]). **Correction (eq. (13))**:
//! the paper defines `κ = J_m⁻¹ K_m`, but with the control law (12) the position term of (13) is
//! `J_m⁻¹ K_m θ`, so `κ² = J_m⁻¹ K_m` (and `2β = J_m⁻¹ B_m`); see [`Servo::from_gains`].
//!
//! # Constraint embedding (§VI-B, eq. (27)-(37))
//! A quantity `ψ` limited to `[ψ_m, ψ_M]` is replaced by the canonical state
//! `z = (ψ − ψ_m)/(ψ_M − ψ_m)` (eq. (28)), driven by the critically damped filter eq. (29),
//! `z̈ + 2α ż + α² z = α² v`, of a new input `v ∈ U = [0, 1]` (eq. (27), (35)). Its step
//! response has no overshoot and its impulse response `α² t e^{−αt}` is positive with unit
//! integral, so any `v ∈ U` keeps `z ∈ [0, 1]` and the limit cannot be violated (footnote 14);
//! the optimizer then only sees box constraints on `v`.
//! - Motor range limits (`ψ = θ`): [`RangeEmbedding`] (and [`RangeEmbeddings`], a fixed-size
//!   array of them), the explicit map eq. (39) `θ = θ_m + (θ_M − θ_m) z`, its inverse eq. (28),
//!   eq. (29) with its exact Jacobians w.r.t. `(z, ż, v)` ([`RangeEmbedding::derivative`]) and
//!   its exact step under a held `v` ([`RangeEmbedding::step`]).
//! - Spring-deformation limits in the explicit case `ψ = θ − q` (eq. (42), elastic joints):
//!   [`DeflectionEmbedding`], `θ = q + φ_m + (φ_M − φ_m) z`. In our convention the deflection
//!   is `q − r`, so `ψ = −(q − r)`.
//! - Otherwise: [`solve_inverse`], a bracketed (guarded) Newton solve of eq. (31)
//!   `Ψ(q, θ, z) = ψ(q, θ) − (ψ_M(θ) − ψ_m(θ)) z − ψ_m(θ) = 0` for `θ`, which converges or
//!   reports why not, and gives `∂θ/∂z`, `∂θ/∂q` by the implicit function theorem (eq. (32)-(33)).
//!
//! [`EmbeddedModel`] is the state-space form eq. (36)-(37) for range-embedded `(r, u)`:
//! `x = (q, q̇, z, ż)`, `ẋ = (q̇, M⁻¹(T(q, z) − C q̇ − D q̇ − G), ż, −2α ż − α² z + α² v)`, with
//! `T` and its derivatives ([`EmbeddedModel::actuator_torque`]) and the exact Jacobians of `f`
//! w.r.t. `(x, v)` ([`EmbeddedModel::jacobians`]), for a box-constrained planner over `v`.
//! With range embedding and `κ = α` it *is* the minimalistic model with `θ_d = σ(v)`: the
//! servo's `θ = σ(z)` (§VI-C1, tested).
//! **Correction (eq. (36))**: the third row of `f` is printed `x₃`; it is `x₄` (`d z/dt = ż`).
//! With `x₃` the canonical state would grow like `eᵗ` and leave `[0, 1]`.
//!
//! # The bandwidth bound (eq. (40), corrected)
//! With range embedding, `θ = θ_m + Δ z` (`Δ = θ_M − θ_m`), so `θ̇ = Δ ż`, `θ̈ = Δ z̈`, and `α`
//! sets the motor's bandwidth. The paper prints
//!
//! `α_M = e · min{ θ̇_M/Δ, √(θ̈_M/Δ) }`.                                  (40, printed)
//!
//! The speed term is right, the factor `e` on the acceleration term is not: a full-range step
//! (`z = 0` at rest, `v: 0 → 1`) has `z = 1 − (1 + αt)e^{−αt}`, `ż = α² t e^{−αt}` (largest,
//! `α/e`, at `t = 1/α`) and `z̈ = α²(1 − αt)e^{−αt}` (largest, `α²`, at `t = 0`). With the printed
//! `α = e√(θ̈_M/Δ)` the step's acceleration is `e² θ̈_M ≈ 7.4 θ̈_M`.
//!
//! The worst input in `U` is not always that step either. Over any history of `v ∈ [0, 1]`
//! (every state reachable from rest in `[0, 1]`), `ż(t) = ∫₀^∞ g(s) v(t − s) ds` with
//! `g(s) = α²(1 − αs)e^{−αs}` (`∫g = 0`), so `|ż| ≤ ∫_{g>0} g = α/e`: the step is the worst
//! case for the speed. For the acceleration `z̈(t) = α² v(t) + ∫₀^∞ k(s) v(t − s) ds` with
//! `k(s) = −α³(2 − αs)e^{−αs}` (`∫k = −α²`), so
//! `|z̈| ≤ α²(1 + ∫_{k>0} k/α²) = α²(1 + e^{−2})`, reached by `v = 1` (held), then `v = 0` for
//! exactly `2/α`, then `v = 1` (and its mirror image). Hence the corrected bound
//!
//! `α_M = min{ e·θ̇_M/Δ, √(θ̈_M / ((1 + e^{−2}) Δ)) }`,                      (40, corrected)
//!
//! tight for both limits: any larger `α` lets some input in `U` exceed the binding limit
//! ([`bandwidth_bound`]; the tests simulate steps, the `2/α` pulse, bang-bang and chattering
//! inputs). Without an acceleration limit only the speed term applies. For the qbmove arm's
//! equilibrium (`±2.876` rad, `8` rad/s) that is `α_M = 8e/5.752 = 3.78 s⁻¹`; for its preset
//! (`[0, 0.5752]` rad, `8` rad/s) `α_M = 37.8 s⁻¹`, whose step reaches 95 % in
//! `4.744/α = 0.125` s, close to the qbmove's 0.1 s from minimum to maximum stiffness.
//!
//! Each coordinate's bound limits that coordinate. The qbmove's motors are `m1,2 = r ± d`, so
//! `|ṁ| ≤ |ṙ| + |ḋ|`: to keep the *motors* within 8 rad/s when both coordinates may move at
//! their worst at once, split the budget (`θ̇_M,r + θ̇_M,d ≤ 8` rad/s).
//!
//! The bound holds for every state reachable from rest inside the range under inputs in `U`;
//! an initial `ż` larger than the bound itself is not covered.

use nalgebra::{SMatrix, SVector};

use crate::error::{Allowed, ConfigError, finite, positive};
use crate::integrate::Dynamics;
use crate::model::links::{LinkDynamics, LinkState};
use crate::model::spring::{LinearSpring, QbmoveSpring, Spring, SpringModel};

// ---------------------------------------------------------------------------------------------
// §IV: actuator characteristics
// ---------------------------------------------------------------------------------------------

/// Second derivatives of a spring's torque, for `∂K/∂θ` in eq. (19).
pub trait SpringCurvature: Spring {
    /// `∂σ/∂φ = ∂²τ_e/∂φ²` (N m/rad²).
    fn d_stiffness_d_deflection(&self, deflection_rad: f64, input: f64) -> f64;
    /// `∂σ/∂u` (N m/rad per unit of input).
    fn d_stiffness_d_input(&self, deflection_rad: f64, input: f64) -> f64;
}

impl SpringCurvature for LinearSpring {
    fn d_stiffness_d_deflection(&self, _deflection_rad: f64, _input: f64) -> f64 {
        0.0
    }
    fn d_stiffness_d_input(&self, _deflection_rad: f64, _input: f64) -> f64 {
        1.0
    }
}

impl SpringCurvature for QbmoveSpring {
    /// `2a²k·cosh(a d)·sinh(a φ)`.
    fn d_stiffness_d_deflection(&self, deflection_rad: f64, input: f64) -> f64 {
        let a = self.a_per_rad;
        2.0 * a * a * self.k_nm * libm::cosh(a * input) * libm::sinh(a * deflection_rad)
    }
    /// `2a²k·sinh(a d)·cosh(a φ)`.
    fn d_stiffness_d_input(&self, deflection_rad: f64, input: f64) -> f64 {
        let a = self.a_per_rad;
        2.0 * a * a * self.k_nm * libm::sinh(a * input) * libm::cosh(a * deflection_rad)
    }
}

impl SpringCurvature for SpringModel {
    fn d_stiffness_d_deflection(&self, deflection_rad: f64, input: f64) -> f64 {
        match self {
            SpringModel::Linear(s) => s.d_stiffness_d_deflection(deflection_rad, input),
            SpringModel::Qbmove(s) => s.d_stiffness_d_deflection(deflection_rad, input),
        }
    }
    fn d_stiffness_d_input(&self, deflection_rad: f64, input: f64) -> f64 {
        match self {
            SpringModel::Linear(s) => s.d_stiffness_d_input(deflection_rad, input),
            SpringModel::Qbmove(s) => s.d_stiffness_d_input(deflection_rad, input),
        }
    }
}

/// The torque and stiffness characteristics of an actuator at one state `(q, θ)` (Braun et al.
/// §IV, eq. (16), (18)), in Braun's convention (`τ` drives the link; see the
/// [module docs](self)). `N` joints, `M` motor coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Characteristics<const N: usize, const M: usize> {
    /// `τ(q, θ)`, eq. (16) (N m): ours is `−τ_e`.
    pub torque_nm: SVector<f64, N>,
    /// `K = −∂τ/∂q`, eq. (18) (N m/rad): ours is `σ`.
    pub stiffness_nm_per_rad: SMatrix<f64, N, N>,
    /// `∂τ/∂θ` (`N × M`).
    pub d_torque_d_theta: SMatrix<f64, N, M>,
    /// `∂K/∂θ_j`, one `N × N` matrix per motor coordinate `j` (the columns of `∂k/∂θ`,
    /// `k = vec(K)`, eq. (19)).
    pub d_stiffness_d_theta: [SMatrix<f64, N, N>; M],
}

impl<const N: usize, const M: usize> Characteristics<N, M> {
    /// `det(∂τ/∂θ (∂τ/∂θ)ᵀ)`: non-zero exactly when eq. (17) holds (`∂τ/∂θ` of full row rank, so
    /// `∂τ/∂θ (∂τ/∂θ)⁺ = I` and `d = 1`; otherwise `d = 0`).
    pub fn torque_gram_determinant(&self) -> f64 {
        psd_determinant(self.d_torque_d_theta * self.d_torque_d_theta.transpose())
    }

    /// Eq. (17): whether the torque is controllable here, i.e. `∂τ/∂θ` has rank `N`, with
    /// singular directions below `rel_tol` times the largest counted as zero.
    pub fn is_torque_controllable(&self, rel_tol: f64) -> bool {
        psd_rank(
            self.d_torque_d_theta * self.d_torque_d_theta.transpose(),
            rel_tol,
        ) == N
    }

    /// Eq. (19): `r = rank(∂k/∂θ (I − (∂τ/∂θ)⁺ ∂τ/∂θ))`, the number of stiffness components the
    /// motors can change without changing the torque (`r ≠ 0`: independent stiffness
    /// modulation). `None` where eq. (17) fails (the pseudo-inverse is then not the
    /// `(∂τ/∂θ)ᵀ(∂τ/∂θ (∂τ/∂θ)ᵀ)⁻¹` used here). Computed as the rank of the `M × M` matrix
    /// `P BᵀB P` (`B = ∂k/∂θ`, `P` the projector), which equals `rank(B P)`.
    pub fn stiffness_modulation_rank(&self, rel_tol: f64) -> Option<usize> {
        if !self.is_torque_controllable(rel_tol) {
            return None;
        }
        let a = self.d_torque_d_theta;
        let gram_inv = (a * a.transpose()).try_inverse()?;
        let p = SMatrix::<f64, M, M>::identity() - a.transpose() * gram_inv * a;
        let mut btb = SMatrix::<f64, M, M>::zeros();
        for j in 0..M {
            for k in 0..M {
                btb[(j, k)] = self.d_stiffness_d_theta[j].dot(&self.d_stiffness_d_theta[k]);
            }
        }
        let scale = (0..M).fold(0.0_f64, |m, j| m.max(btb[(j, j)]));
        if scale == 0.0 {
            return Some(0);
        }
        let g = p * btb * p;
        Some(psd_rank_scaled(g, rel_tol * scale))
    }
}

/// The determinant of a symmetric positive semi-definite matrix: the product of its pivoted
/// Cholesky pivots (0 once a pivot is not positive).
fn psd_determinant<const D: usize>(mut g: SMatrix<f64, D, D>) -> f64 {
    let mut used = [false; D];
    let mut det = 1.0;
    for _ in 0..D {
        let mut best = None;
        let mut best_val = 0.0;
        for (j, &u) in used.iter().enumerate() {
            if !u && g[(j, j)] > best_val {
                best_val = g[(j, j)];
                best = Some(j);
            }
        }
        let Some(p) = best else { return 0.0 };
        used[p] = true;
        det *= best_val;
        let col = g.column(p).into_owned();
        for a in 0..D {
            for b in 0..D {
                g[(a, b)] -= col[a] * col[b] / best_val;
            }
        }
    }
    det
}

/// The rank of a symmetric positive semi-definite matrix by pivoted Cholesky, pivots below
/// `rel_tol` times the largest diagonal counted as zero.
fn psd_rank<const D: usize>(g: SMatrix<f64, D, D>, rel_tol: f64) -> usize {
    let scale = (0..D).fold(0.0_f64, |m, j| m.max(g[(j, j)]));
    if scale <= 0.0 || !scale.is_finite() {
        return 0;
    }
    psd_rank_scaled(g, rel_tol * scale)
}

fn psd_rank_scaled<const D: usize>(mut g: SMatrix<f64, D, D>, tol: f64) -> usize {
    let mut used = [false; D];
    let mut rank = 0;
    for _ in 0..D {
        let mut best = None;
        let mut best_val = tol;
        for (j, &u) in used.iter().enumerate() {
            if !u && g[(j, j)] > best_val {
                best_val = g[(j, j)];
                best = Some(j);
            }
        }
        let Some(p) = best else { break };
        used[p] = true;
        rank += 1;
        let pivot = g[(p, p)];
        let col = g.column(p).into_owned();
        for a in 0..D {
            for b in 0..D {
                g[(a, b)] -= col[a] * col[b] / pivot;
            }
        }
    }
    rank
}

/// An actuator model `τ(q, θ)` whose characteristics (eq. (16)-(19)) can be evaluated.
pub trait ActuatorModel<const N: usize, const M: usize> {
    /// `τ`, `K`, `∂τ/∂θ`, `∂K/∂θ` at `(q, θ)`.
    fn characteristics(
        &self,
        q: &SVector<f64, N>,
        theta: &SVector<f64, M>,
    ) -> Characteristics<N, M>;
}

/// `N` joints each driven by its own [`Spring`]: `θ = [r_1, u_1, …, r_N, u_N]` (the order of
/// [`crate::model::discrete`]'s inputs), `M = 2N`, and Braun's `τ_i = −τ_e(q_i − r_i, u_i)`.
///
/// Then `K = diag(σ_i)`, `∂τ_i/∂r_i = σ_i`, `∂τ_i/∂u_i = −∂τ_e/∂u`, `∂K_ii/∂r_i = −∂σ/∂φ`,
/// `∂K_ii/∂u_i = ∂σ/∂u`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringActuators<S, const N: usize> {
    /// Joint `i`'s spring.
    pub springs: [S; N],
}

impl<S: SpringCurvature, const N: usize, const M: usize> ActuatorModel<N, M>
    for SpringActuators<S, N>
{
    fn characteristics(
        &self,
        q: &SVector<f64, N>,
        theta: &SVector<f64, M>,
    ) -> Characteristics<N, M> {
        const { assert!(M == 2 * N, "M must be 2N: (r, u) per joint") }
        let mut c = Characteristics {
            torque_nm: SVector::zeros(),
            stiffness_nm_per_rad: SMatrix::zeros(),
            d_torque_d_theta: SMatrix::zeros(),
            d_stiffness_d_theta: [SMatrix::zeros(); M],
        };
        for (i, s) in self.springs.iter().enumerate() {
            let (r, u) = (theta[2 * i], theta[2 * i + 1]);
            let phi = q[i] - r;
            let (tau_e, sigma) = s.torque_and_stiffness(phi, u);
            c.torque_nm[i] = -tau_e;
            c.stiffness_nm_per_rad[(i, i)] = sigma;
            c.d_torque_d_theta[(i, 2 * i)] = sigma;
            c.d_torque_d_theta[(i, 2 * i + 1)] = -s.d_torque_d_input(phi, u);
            c.d_stiffness_d_theta[2 * i][(i, i)] = -s.d_stiffness_d_deflection(phi, u);
            c.d_stiffness_d_theta[2 * i + 1][(i, i)] = s.d_stiffness_d_input(phi, u);
        }
        c
    }
}

// ---------------------------------------------------------------------------------------------
// §VI-A: the minimalistic model
// ---------------------------------------------------------------------------------------------

/// The critically damped servo of Braun et al. eq. (25): `θ̈ = κ²(θ_d − θ) − 2κ θ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    kappa_per_sec: f64,
}

impl Servo {
    /// A servo of bandwidth `κ > 0` (1/s).
    pub fn new(kappa_per_sec: f64) -> Result<Self, ConfigError> {
        Ok(Self {
            kappa_per_sec: positive("kappa_per_sec", kappa_per_sec)?,
        })
    }

    /// From eq. (12)'s gains, per unit of motor inertia: the position gain `J_m⁻¹K_m` (1/s²)
    /// is `κ²`, not `κ` as eq. (13) prints it, so `κ = √(J_m⁻¹K_m)`. (Critical damping then
    /// needs `J_m⁻¹B_m = 2κ`.)
    pub fn from_gains(position_gain_per_sec2: f64) -> Result<Self, ConfigError> {
        let g = positive("position_gain_per_sec2", position_gain_per_sec2)?;
        Self::new(libm::sqrt(g))
    }

    /// `κ` (1/s).
    pub fn kappa_per_sec(&self) -> f64 {
        self.kappa_per_sec
    }

    /// `θ̈` (eq. (25)).
    #[inline]
    pub fn acceleration(&self, theta: f64, theta_rate: f64, theta_desired: f64) -> f64 {
        let k = self.kappa_per_sec;
        k * k * (theta_desired - theta) - 2.0 * k * theta_rate
    }

    /// The fraction of a step reached after `t` from rest: `1 − (1 + κt)e^{−κt}`.
    pub fn step_response(&self, t_secs: f64) -> f64 {
        let x = self.kappa_per_sec * t_secs;
        1.0 - (1.0 + x) * libm::exp(-x)
    }
}

/// Braun et al.'s minimalistic model eq. (24)-(25) for `N` joints driven by springs:
/// `M(q) q̈ + C q̇ + D q̇ + G = τ(q, θ)` with `τ_i = −τ_e(q_i − r_i, u_i)` and each of `r_i`,
/// `u_i` a [`Servo`].
///
/// State (`NX = 6N`, the layout of [`crate::model::discrete`]'s servo models):
/// `x = [q_1 … q_N, q̇_1 … q̇_N, r_1, ṙ_1, u_1, u̇_1, …]`; input (`NU = 2N`):
/// `[r*_1, u*_1, …]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinimalModel<L> {
    /// The body (its springs and viscous friction `D`).
    pub links: L,
    /// The equilibrium servo.
    pub equilibrium_servo: Servo,
    /// The stiffness-input servo.
    pub stiffness_servo: Servo,
}

fn link_state<const N: usize, const NX: usize>(x: &SVector<f64, NX>) -> LinkState<N> {
    let mut s = LinkState::<N>::at_rest([0.0; N]);
    for i in 0..N {
        s.q[i] = x[i];
        s.qd[i] = x[N + i];
    }
    s
}

impl<L> MinimalModel<L> {
    /// `ẋ` of eq. (24)-(25).
    pub fn derivative_of<const N: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> SVector<f64, NX>
    where
        L: LinkDynamics<N>,
    {
        const {
            assert!(NX == 6 * N && NU == 2 * N, "NX = 6N, NU = 2N");
        }
        let ls = link_state::<N, NX>(x);
        let mut tau = [0.0; N];
        let mut out = SVector::<f64, NX>::zeros();
        for i in 0..N {
            let b = 2 * N + 4 * i;
            let (r, rd, s, sd) = (x[b], x[b + 1], x[b + 2], x[b + 3]);
            tau[i] = -self.links.spring(i).torque(x[i] - r, s)
                - self.links.damping_nm_s_per_rad(i) * x[N + i];
            out[b] = rd;
            out[b + 1] = self.equilibrium_servo.acceleration(r, rd, u[2 * i]);
            out[b + 2] = sd;
            out[b + 3] = self.stiffness_servo.acceleration(s, sd, u[2 * i + 1]);
        }
        let qdd = self.links.acceleration(&ls, &tau);
        for i in 0..N {
            out[i] = x[N + i];
            out[N + i] = qdd[i];
        }
        out
    }
}

/// `MinimalModel` as a [`Dynamics`] for [`crate::integrate::rk4_step`] (held input).
#[derive(Clone, Copy, Debug)]
pub struct MinimalSystem<'a, L, const N: usize, const NX: usize, const NU: usize>(
    /// The model.
    pub &'a MinimalModel<L>,
);

impl<L: LinkDynamics<N>, const N: usize, const NX: usize, const NU: usize> Dynamics
    for MinimalSystem<'_, L, N, NX, NU>
{
    type State = SVector<f64, NX>;
    type Input = SVector<f64, NU>;
    fn derivative(&self, _t_secs: f64, x: &Self::State, u: &Self::Input) -> Self::State {
        self.0.derivative_of(x, u)
    }
}

// ---------------------------------------------------------------------------------------------
// §VI-B/C: constraint embedding
// ---------------------------------------------------------------------------------------------

/// `1 + e^{−2}`: the worst acceleration of eq. (29) over inputs in `[0, 1]` is `(1 + e^{−2}) α²`
/// (see the [module docs](self)).
pub const WORST_ACCELERATION_FACTOR: f64 = 1.0 + 0.135_335_283_236_612_7;

/// Which limit sets [`BandwidthBound::alpha_per_sec`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BandwidthLimit {
    /// The speed limit: `α = e θ̇_M/Δ`.
    Speed,
    /// The acceleration limit: `α = √(θ̈_M/((1 + e^{−2})Δ))`.
    Acceleration,
}

/// The corrected bound eq. (40) of one range-embedded coordinate (see the
/// [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandwidthBound {
    /// `α_M` (1/s): the largest `α` that keeps both limits for every input in `U`.
    pub alpha_per_sec: f64,
    /// Which limit binds.
    pub binding: BandwidthLimit,
    /// The speed term `e θ̇_M/Δ` (1/s).
    pub speed_alpha_per_sec: f64,
    /// The acceleration term `√(θ̈_M/((1 + e^{−2})Δ))` (1/s), if there is an acceleration limit.
    pub acceleration_alpha_per_sec: Option<f64>,
    /// Eq. (40) as printed, `e·min{θ̇_M/Δ, √(θ̈_M/Δ)}` (1/s), for comparison only: it lets a
    /// full-range step exceed the acceleration limit `e²` times when the acceleration binds.
    pub printed_eq_40_per_sec: f64,
}

fn check_range(
    min_field: &'static str,
    max_field: &'static str,
    min: f64,
    max: f64,
) -> Result<f64, ConfigError> {
    finite(min_field, min)?;
    finite(max_field, max)?;
    if max <= min {
        return Err(ConfigError::new(
            max_field,
            max,
            Allowed::AtLeast {
                min,
                reason: "the upper limit must exceed the lower limit",
            },
        ));
    }
    Ok(max - min)
}

/// The corrected eq. (40): for a coordinate range `[θ_min, θ_max]`, a speed limit `θ̇_M > 0` and
/// optionally an acceleration limit `θ̈_M > 0`,
/// `α_M = min{ e θ̇_M/Δ, √(θ̈_M/((1 + e^{−2})Δ)) }`, `Δ = θ_max − θ_min`.
pub fn bandwidth_bound(
    theta_min: f64,
    theta_max: f64,
    speed_max: f64,
    acceleration_max: Option<f64>,
) -> Result<BandwidthBound, ConfigError> {
    let width = check_range("theta_min", "theta_max", theta_min, theta_max)?;
    let speed = positive("speed_max", speed_max)?;
    let e = core::f64::consts::E;
    let speed_alpha = e * speed / width;
    let (alpha, binding, accel_alpha, printed) = match acceleration_max {
        None => (speed_alpha, BandwidthLimit::Speed, None, speed_alpha),
        Some(a) => {
            let a = positive("acceleration_max", a)?;
            let accel_alpha = libm::sqrt(a / (WORST_ACCELERATION_FACTOR * width));
            let printed = e * (speed / width).min(libm::sqrt(a / width));
            if accel_alpha < speed_alpha {
                (
                    accel_alpha,
                    BandwidthLimit::Acceleration,
                    Some(accel_alpha),
                    printed,
                )
            } else {
                (
                    speed_alpha,
                    BandwidthLimit::Speed,
                    Some(accel_alpha),
                    printed,
                )
            }
        }
    };
    Ok(BandwidthBound {
        alpha_per_sec: alpha,
        binding,
        speed_alpha_per_sec: speed_alpha,
        acceleration_alpha_per_sec: accel_alpha,
        printed_eq_40_per_sec: printed,
    })
}

/// The canonical state of one embedded coordinate: `z` (eq. (28)) and `ż`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanonicalState {
    /// `z ∈ [0, 1]`.
    pub z: f64,
    /// `ż` (1/s).
    pub z_rate: f64,
}

/// Eq. (29) of one coordinate at a state and input: `d/dt (z, ż) = (ż, α²(v − z) − 2α ż)`, with
/// its exact (constant) Jacobians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanonicalDerivative {
    /// `(ż, z̈)`.
    pub value: [f64; 2],
    /// `∂(ż, z̈)/∂(z, ż)`: `[[0, 1], [−α², −2α]]` (row-major).
    pub d_state: [[f64; 2]; 2],
    /// `∂(ż, z̈)/∂v`: `[0, α²]`.
    pub d_input: [f64; 2],
}

/// One exact step of eq. (29) under a held `v`, with its exact Jacobians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanonicalStep {
    /// The state after the step.
    pub next: CanonicalState,
    /// `∂(z⁺, ż⁺)/∂(z, ż)` (row-major).
    pub d_state: [[f64; 2]; 2],
    /// `∂(z⁺, ż⁺)/∂v`.
    pub d_input: [f64; 2],
}

/// The canonical filter eq. (29) of bandwidth `α`, shared by every embedding.
fn canonical_derivative(alpha: f64, s: &CanonicalState, v: f64) -> CanonicalDerivative {
    let a2 = alpha * alpha;
    CanonicalDerivative {
        value: [s.z_rate, a2 * (v - s.z) - 2.0 * alpha * s.z_rate],
        d_state: [[0.0, 1.0], [-a2, -2.0 * alpha]],
        d_input: [0.0, a2],
    }
}

/// Closed form: with `e = z − v`, `e(t) = (A + Bt)e^{−αt}`, `A = e₀`, `B = ż₀ + αe₀`.
fn canonical_step(alpha: f64, s: &CanonicalState, v: f64, h: f64) -> CanonicalStep {
    let ex = libm::exp(-alpha * h);
    let a = s.z - v;
    let b = s.z_rate + alpha * a;
    let z = v + (a + b * h) * ex;
    let zd = (b - alpha * (a + b * h)) * ex;
    // ∂z/∂a = (1 + αh)e, ∂z/∂ż₀ = h e; ∂ż/∂a = −α²h e, ∂ż/∂ż₀ = (1 − αh) e; a = z₀ − v.
    let dz_da = (1.0 + alpha * h) * ex;
    let dz_dzd = h * ex;
    let dzd_da = -alpha * alpha * h * ex;
    let dzd_dzd = (1.0 - alpha * h) * ex;
    CanonicalStep {
        next: CanonicalState { z, z_rate: zd },
        d_state: [[dz_da, dz_dzd], [dzd_da, dzd_dzd]],
        d_input: [1.0 - dz_da, -dzd_da],
    }
}

/// A motor range limit `θ ∈ [θ_min, θ_max]` embedded by eq. (28)-(29) with the explicit map
/// eq. (39), `θ = θ_min + (θ_max − θ_min) z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeEmbedding {
    theta_min: f64,
    theta_max: f64,
    alpha_per_sec: f64,
}

impl RangeEmbedding {
    /// A checked embedding: finite `θ_min < θ_max`, `α > 0`.
    pub fn new(theta_min: f64, theta_max: f64, alpha_per_sec: f64) -> Result<Self, ConfigError> {
        check_range("theta_min", "theta_max", theta_min, theta_max)?;
        Ok(Self {
            theta_min,
            theta_max,
            alpha_per_sec: positive("alpha_per_sec", alpha_per_sec)?,
        })
    }

    /// The embedding with `α` at the corrected bound eq. (40) ([`bandwidth_bound`]).
    pub fn at_bandwidth_bound(
        theta_min: f64,
        theta_max: f64,
        speed_max: f64,
        acceleration_max: Option<f64>,
    ) -> Result<Self, ConfigError> {
        let b = bandwidth_bound(theta_min, theta_max, speed_max, acceleration_max)?;
        Self::new(theta_min, theta_max, b.alpha_per_sec)
    }

    /// `θ_min`.
    pub fn theta_min(&self) -> f64 {
        self.theta_min
    }
    /// `θ_max`.
    pub fn theta_max(&self) -> f64 {
        self.theta_max
    }
    /// `Δ = θ_max − θ_min`.
    pub fn width(&self) -> f64 {
        self.theta_max - self.theta_min
    }
    /// `α` (1/s).
    pub fn alpha_per_sec(&self) -> f64 {
        self.alpha_per_sec
    }

    /// Eq. (39): `θ = θ_min + Δ z`.
    #[inline]
    pub fn theta(&self, z: f64) -> f64 {
        self.theta_min + self.width() * z
    }
    /// `∂θ/∂z = Δ` (so `θ̇ = Δ ż`, `θ̈ = Δ z̈`).
    #[inline]
    pub fn d_theta_d_z(&self) -> f64 {
        self.width()
    }

    /// Eq. (28): the canonical state of `(θ, θ̇)`; `θ` must be in the range (field `theta`).
    pub fn canonical(&self, theta: f64, theta_rate: f64) -> Result<CanonicalState, ConfigError> {
        crate::error::in_range("theta", theta, self.theta_min, self.theta_max)?;
        finite("theta_rate", theta_rate)?;
        let w = self.width();
        Ok(CanonicalState {
            z: (theta - self.theta_min) / w,
            z_rate: theta_rate / w,
        })
    }

    /// Eq. (29) with its Jacobians. Keeps `z ∈ [0, 1]` only for `v ∈ [0, 1]` (not checked here:
    /// the optimizer's box keeps it).
    #[inline]
    pub fn derivative(&self, s: &CanonicalState, v: f64) -> CanonicalDerivative {
        canonical_derivative(self.alpha_per_sec, s, v)
    }

    /// One exact step of eq. (29) over `h_secs` with `v` held, with exact Jacobians.
    pub fn step(&self, s: &CanonicalState, v: f64, h_secs: f64) -> CanonicalStep {
        canonical_step(self.alpha_per_sec, s, v, h_secs)
    }

    /// The largest `|θ̇|` any input in `U` can cause: `Δ α/e`.
    pub fn worst_speed(&self) -> f64 {
        self.width() * self.alpha_per_sec / core::f64::consts::E
    }
    /// The largest `|θ̈|` any input in `U` can cause: `(1 + e^{−2}) Δ α²`.
    pub fn worst_acceleration(&self) -> f64 {
        WORST_ACCELERATION_FACTOR * self.width() * self.alpha_per_sec * self.alpha_per_sec
    }
}

/// A fixed-size array of [`RangeEmbedding`]s, one per motor coordinate (eq. (39) for
/// `θ ∈ ℝ^M`). The coordinates are decoupled, so every Jacobian is block diagonal and is given
/// per coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeEmbeddings<const M: usize> {
    /// Coordinate `j`'s embedding.
    pub coordinates: [RangeEmbedding; M],
}

impl<const M: usize> RangeEmbeddings<M> {
    /// Each coordinate at its corrected bound eq. (40): ranges `[min_j, max_j]`, speed limits
    /// and optional acceleration limits (errors name the field of the first bad coordinate).
    pub fn at_bandwidth_bounds(
        ranges: [(f64, f64); M],
        speed_max: [f64; M],
        acceleration_max: [Option<f64>; M],
    ) -> Result<Self, ConfigError> {
        let mut coordinates = [RangeEmbedding {
            theta_min: 0.0,
            theta_max: 1.0,
            alpha_per_sec: 1.0,
        }; M];
        for (j, c) in coordinates.iter_mut().enumerate() {
            *c = RangeEmbedding::at_bandwidth_bound(
                ranges[j].0,
                ranges[j].1,
                speed_max[j],
                acceleration_max[j],
            )?;
        }
        Ok(Self { coordinates })
    }

    /// Eq. (39) per coordinate.
    pub fn theta(&self, z: &[f64; M]) -> [f64; M] {
        core::array::from_fn(|j| self.coordinates[j].theta(z[j]))
    }

    /// Eq. (28) per coordinate (errors name `theta` and the value out of range).
    pub fn canonical(
        &self,
        theta: &[f64; M],
        theta_rate: &[f64; M],
    ) -> Result<[CanonicalState; M], ConfigError> {
        let mut out = [CanonicalState {
            z: 0.0,
            z_rate: 0.0,
        }; M];
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.coordinates[j].canonical(theta[j], theta_rate[j])?;
        }
        Ok(out)
    }

    /// Eq. (29) per coordinate, with its Jacobians.
    pub fn derivative(&self, s: &[CanonicalState; M], v: &[f64; M]) -> [CanonicalDerivative; M] {
        core::array::from_fn(|j| self.coordinates[j].derivative(&s[j], v[j]))
    }

    /// One exact step of eq. (29) per coordinate, with its Jacobians.
    pub fn step(&self, s: &[CanonicalState; M], v: &[f64; M], h_secs: f64) -> [CanonicalStep; M] {
        core::array::from_fn(|j| self.coordinates[j].step(&s[j], v[j], h_secs))
    }
}

/// An explicit spring-deformation embedding, eq. (42) for `ψ = θ − q` (elastic joints):
/// `θ = q + φ_min + (φ_max − φ_min) z`, bounds independent of `θ`. Our deflection is
/// `q − r = −ψ`: a limit `|q − r| ≤ φ` is `[φ_min, φ_max] = [−φ, φ]`.
///
/// Here `α` bounds the normalized spring motion, not the motor's speed or acceleration (§VI-C2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeflectionEmbedding {
    phi_min: f64,
    phi_max: f64,
    alpha_per_sec: f64,
}

impl DeflectionEmbedding {
    /// A checked embedding: finite `φ_min < φ_max`, `α > 0`.
    pub fn new(phi_min: f64, phi_max: f64, alpha_per_sec: f64) -> Result<Self, ConfigError> {
        check_range("phi_min", "phi_max", phi_min, phi_max)?;
        Ok(Self {
            phi_min,
            phi_max,
            alpha_per_sec: positive("alpha_per_sec", alpha_per_sec)?,
        })
    }
    /// Eq. (42) solved for `θ`: `q + φ_min + Δφ z`.
    #[inline]
    pub fn theta(&self, q: f64, z: f64) -> f64 {
        q + self.phi_min + (self.phi_max - self.phi_min) * z
    }
    /// `(∂θ/∂q, ∂θ/∂z) = (1, Δφ)`.
    pub fn d_theta(&self) -> (f64, f64) {
        (1.0, self.phi_max - self.phi_min)
    }
    /// Eq. (28) with `ψ = θ − q`; `θ − q` must be in `[φ_min, φ_max]` (field `deformation`).
    pub fn z_of(&self, q: f64, theta: f64) -> Result<f64, ConfigError> {
        let psi = crate::error::in_range("deformation", theta - q, self.phi_min, self.phi_max)?;
        Ok((psi - self.phi_min) / (self.phi_max - self.phi_min))
    }
    /// Eq. (29) with its Jacobians.
    pub fn derivative(&self, s: &CanonicalState, v: f64) -> CanonicalDerivative {
        canonical_derivative(self.alpha_per_sec, s, v)
    }
}

/// `ψ(q, θ)`, its bounds `ψ_m(θ)`, `ψ_M(θ)` and their derivatives at one `θ` (fixed `q`), for
/// [`solve_inverse`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintValue {
    /// `ψ`.
    pub psi: f64,
    /// `∂ψ/∂θ`.
    pub d_psi_d_theta: f64,
    /// `∂ψ/∂q`.
    pub d_psi_d_q: f64,
    /// `ψ_m(θ)`.
    pub lower: f64,
    /// `∂ψ_m/∂θ`.
    pub d_lower_d_theta: f64,
    /// `ψ_M(θ)`.
    pub upper: f64,
    /// `∂ψ_M/∂θ`.
    pub d_upper_d_theta: f64,
}

/// When [`solve_inverse`] stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonTolerance {
    /// Accepted `|Ψ|` (units of `ψ`), `> 0`.
    pub residual: f64,
    /// Accepted uncertainty of `θ` (rad), `> 0`: the search stops when the bracket is this
    /// narrow, or when `|Ψ| ≤ residual` and the Newton step `|Ψ/(∂Ψ/∂θ)|` is this small.
    pub theta: f64,
    /// Iterations before [`InverseError::NoConvergence`].
    pub max_iterations: u32,
}

impl NewtonTolerance {
    /// `|Ψ| ≤ 1e-12`, `θ` to `1e-14`, 100 iterations.
    pub const DEFAULT: Self = Self {
        residual: 1e-12,
        theta: 1e-14,
        max_iterations: 100,
    };
}

/// A solution of eq. (31) and the derivatives of the inverse map eq. (32).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inverse {
    /// `θ = Ψ_θ⁻¹(q, z)`.
    pub theta: f64,
    /// `∂θ/∂z = (ψ_M − ψ_m)/(∂Ψ/∂θ)`.
    pub d_theta_d_z: f64,
    /// `∂θ/∂q = −(∂ψ/∂q)/(∂Ψ/∂θ)`.
    pub d_theta_d_q: f64,
    /// `Ψ` at `θ`.
    pub residual: f64,
    /// Evaluations after the two bracket ends.
    pub iterations: u32,
}

/// Why [`solve_inverse`] found no `θ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InverseError {
    /// A bad argument (bracket, `z`, tolerance).
    Config(ConfigError),
    /// `Ψ` has the same sign at both ends of the bracket.
    NoBracket {
        /// `Ψ(θ_lo)`.
        residual_lo: f64,
        /// `Ψ(θ_hi)`.
        residual_hi: f64,
    },
    /// `ψ` or a derivative is not finite at `θ`.
    NotFinite {
        /// Where.
        theta: f64,
    },
    /// `∂Ψ/∂θ = 0` at the solution: eq. (33) fails, the inverse map has no derivative. Taken
    /// numerically: `|∂θ/∂z| = |ψ_M − ψ_m|/|∂Ψ/∂θ|` at least the bracket width over `√ε`
    /// (`6.7·10⁷` brackets per unit of `z`).
    Singular {
        /// Where.
        theta: f64,
    },
    /// The tolerance was not met in time.
    NoConvergence {
        /// The best `θ`.
        theta: f64,
        /// `Ψ` there.
        residual: f64,
    },
}

impl core::fmt::Display for InverseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            InverseError::Config(e) => write!(f, "{e}"),
            InverseError::NoBracket {
                residual_lo,
                residual_hi,
            } => write!(
                f,
                "eq. (31) has no root in the bracket: Ψ = {residual_lo} and {residual_hi} at its ends"
            ),
            InverseError::NotFinite { theta } => write!(f, "ψ is not finite at θ = {theta}"),
            InverseError::Singular { theta } => {
                write!(f, "∂Ψ/∂θ = 0 at θ = {theta} (eq. (33) fails)")
            }
            InverseError::NoConvergence { theta, residual } => {
                write!(f, "no convergence: Ψ({theta}) = {residual}")
            }
        }
    }
}

impl core::error::Error for InverseError {}

/// `√ε` for `f64`.
const SQRT_EPSILON: f64 = 1.490_116_119_384_765_6e-8;

/// `Ψ` and `∂Ψ/∂θ` of eq. (31) at fixed `z`.
fn residual(c: &ConstraintValue, z: f64) -> (f64, f64) {
    (
        c.psi - (c.upper - c.lower) * z - c.lower,
        c.d_psi_d_theta - (c.d_upper_d_theta - c.d_lower_d_theta) * z - c.d_lower_d_theta,
    )
}

fn finite_value(c: &ConstraintValue, theta: f64) -> Result<ConstraintValue, InverseError> {
    let all = [
        c.psi,
        c.d_psi_d_theta,
        c.d_psi_d_q,
        c.lower,
        c.d_lower_d_theta,
        c.upper,
        c.d_upper_d_theta,
    ];
    if all.iter().all(|x| x.is_finite()) {
        Ok(*c)
    } else {
        Err(InverseError::NotFinite { theta })
    }
}

/// Solves eq. (31) for `θ ∈ [θ_lo, θ_hi]` at a given `z ∈ [0, 1]` (and the `q` that `psi`
/// closes over) by Newton's method guarded by bisection: the bracket always holds a sign change
/// of `Ψ`, and a Newton step that would leave it (or a zero derivative, or a bracket that did
/// not halve in four iterations) is replaced by a bisection, so the bracket halves at least
/// every five iterations whatever `Ψ` does. Start from `guess` (e.g. the previous time step's `θ`, footnote 13).
///
/// Returns `θ` with `∂θ/∂z`, `∂θ/∂q` (implicit function theorem), or why it could not.
pub fn solve_inverse<F: FnMut(f64) -> ConstraintValue>(
    mut psi: F,
    z: f64,
    theta_lo: f64,
    theta_hi: f64,
    guess: f64,
    tol: NewtonTolerance,
) -> Result<Inverse, InverseError> {
    check_range("theta_lo", "theta_hi", theta_lo, theta_hi).map_err(InverseError::Config)?;
    crate::error::in_range("z", z, 0.0, 1.0).map_err(InverseError::Config)?;
    positive("residual", tol.residual).map_err(InverseError::Config)?;
    positive("theta", tol.theta).map_err(InverseError::Config)?;
    let (mut a, mut b) = (theta_lo, theta_hi);
    let ca = finite_value(&psi(a), a)?;
    let cb = finite_value(&psi(b), b)?;
    let (ra, _) = residual(&ca, z);
    let (rb, _) = residual(&cb, z);
    if (ra > 0.0) == (rb > 0.0) && ra != 0.0 && rb != 0.0 {
        return Err(InverseError::NoBracket {
            residual_lo: ra,
            residual_hi: rb,
        });
    }
    let a_negative = ra < 0.0;
    // An exact root at an end is returned by the first iteration.
    let mut x = if ra == 0.0 {
        a
    } else if rb == 0.0 {
        b
    } else if guess.is_finite() && guess >= a && guess <= b {
        guess
    } else {
        0.5 * (a + b)
    };
    let mut iterations = 0;
    let mut width_before = b - a;
    loop {
        iterations += 1;
        let c = finite_value(&psi(x), x)?;
        let (r, dr) = residual(&c, z);
        if b - a <= tol.theta || (r.abs() <= tol.residual && r.abs() <= tol.theta * dr.abs()) {
            // Eq. (33) numerically: |∂θ/∂z| = |ψ_M − ψ_m|/|∂Ψ/∂θ| must stay below the bracket
            // width over √ε.
            let span = (c.upper - c.lower).abs() + f64::MIN_POSITIVE;
            if dr.abs() * (theta_hi - theta_lo) <= SQRT_EPSILON * span || !dr.is_finite() {
                return Err(InverseError::Singular { theta: x });
            }
            return Ok(Inverse {
                theta: x,
                d_theta_d_z: (c.upper - c.lower) / dr,
                d_theta_d_q: -c.d_psi_d_q / dr,
                residual: r,
                iterations,
            });
        }
        if iterations >= tol.max_iterations {
            return Err(InverseError::NoConvergence {
                theta: x,
                residual: r,
            });
        }
        // Keep the sign change in [a, b].
        if (r < 0.0) == a_negative {
            a = x;
        } else {
            b = x;
        }
        // Bisect when Newton would leave the bracket, or when the bracket has not halved over
        // the last four iterations (Newton creeping from one side, e.g. near a multiple root).
        let mut creeping = false;
        if iterations.is_multiple_of(4) {
            creeping = b - a > 0.5 * width_before;
            width_before = b - a;
        }
        let newton = x - r / dr;
        x = if !creeping && dr != 0.0 && newton.is_finite() && newton > a && newton < b {
            newton
        } else {
            0.5 * (a + b)
        };
    }
}

/// One joint's actuator torque of eq. (37) and its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmbeddedTorque {
    /// `T_i` (N m), Braun's driving torque (ours: `−τ_e`).
    pub torque_nm: f64,
    /// `∂T_i/∂q_i = −K = −σ` (N m/rad).
    pub d_torque_d_q: f64,
    /// `(∂T_i/∂z_ri, ∂T_i/∂z_ui)` (N m).
    pub d_torque_d_z: [f64; 2],
}

/// Braun et al.'s state-space form eq. (36)-(37) with range-embedded motors: each joint's
/// equilibrium `r` and stiffness input `u` are [`RangeEmbedding`]s, `θ = σ(z)` by eq. (39), and
/// `T(q, z) = τ(q, σ(z))`.
///
/// State (`NX = 6N`): `x = [q_1 … q_N, q̇_1 … q̇_N, z_r1, ż_r1, z_u1, ż_u1, …]`; input
/// (`NU = 2N`, each in `[0, 1]`): `[v_r1, v_u1, …]`. The third row of `f` is `x₄ = ż` (the paper
/// prints `x₃`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmbeddedModel<L, const N: usize> {
    /// The body.
    pub links: L,
    /// Joint `i`'s equilibrium embedding.
    pub equilibrium: [RangeEmbedding; N],
    /// Joint `i`'s stiffness-input embedding.
    pub stiffness: [RangeEmbedding; N],
}

impl<L: LinkDynamics<N>, const N: usize> EmbeddedModel<L, N> {
    /// The motor coordinates `(r_i, u_i)` of a state, eq. (39).
    pub fn motors<const NX: usize>(&self, x: &SVector<f64, NX>) -> [(f64, f64); N] {
        core::array::from_fn(|i| {
            let b = 2 * N + 4 * i;
            (
                self.equilibrium[i].theta(x[b]),
                self.stiffness[i].theta(x[b + 2]),
            )
        })
    }

    /// Eq. (37) per joint: `T_i(q, z) = −τ_e(q_i − r_i, u_i)` with its exact derivatives.
    pub fn actuator_torque<const NX: usize>(&self, x: &SVector<f64, NX>) -> [EmbeddedTorque; N] {
        let m = self.motors(x);
        core::array::from_fn(|i| {
            let (r, u) = m[i];
            let s = self.links.spring(i);
            let phi = x[i] - r;
            let (tau_e, sigma) = s.torque_and_stiffness(phi, u);
            EmbeddedTorque {
                torque_nm: -tau_e,
                d_torque_d_q: -sigma,
                d_torque_d_z: [
                    sigma * self.equilibrium[i].d_theta_d_z(),
                    -s.d_torque_d_input(phi, u) * self.stiffness[i].d_theta_d_z(),
                ],
            }
        })
    }

    /// The exact Jacobians `(∂f/∂x, ∂f/∂v)` of eq. (36) at `(x, v)`, for an optimizer:
    /// `∂q̈/∂q = M⁻¹(∂T/∂q − ∂b/∂q)`, `∂q̈/∂q̇ = M⁻¹(−D − ∂b/∂q̇)` (with `b = M q̈ + C q̇ + G`
    /// at the current `q̈`, [`LinkDynamics::inverse_dynamics_partials`]),
    /// `∂q̈/∂z = M⁻¹ ∂T/∂z` ([`EmbeddedModel::actuator_torque`]), and per coordinate the
    /// constant rows of eq. (29) ([`RangeEmbedding::derivative`]). `None` if `M(q)` is singular.
    pub fn jacobians<const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        v: &SVector<f64, NU>,
    ) -> Option<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
        let f = self.derivative_of(x, v);
        let ls = link_state::<N, NX>(x);
        let mut qdd = SVector::<f64, N>::zeros();
        for i in 0..N {
            qdd[i] = f[N + i];
        }
        let m_inv = self.links.mass_matrix(&ls.q).try_inverse()?;
        let (db_dq, db_dqd) = self.links.inverse_dynamics_partials(&ls, &qdd);
        let t = self.actuator_torque(x);
        let mut dtau_dq = -db_dq;
        let mut dtau_dqd = -db_dqd;
        for i in 0..N {
            dtau_dq[(i, i)] += t[i].d_torque_d_q;
            dtau_dqd[(i, i)] -= self.links.damping_nm_s_per_rad(i);
        }
        let dqdd_dq = m_inv * dtau_dq;
        let dqdd_dqd = m_inv * dtau_dqd;
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        for i in 0..N {
            a[(i, N + i)] = 1.0;
            for j in 0..N {
                a[(N + i, j)] = dqdd_dq[(i, j)];
                a[(N + i, N + j)] = dqdd_dqd[(i, j)];
            }
        }
        for j in 0..N {
            let base = 2 * N + 4 * j;
            for (k, e) in [(0, &self.equilibrium[j]), (1, &self.stiffness[j])] {
                let row = base + 2 * k;
                let d = e.derivative(
                    &CanonicalState {
                        z: x[row],
                        z_rate: x[row + 1],
                    },
                    v[2 * j + k],
                );
                a[(row, row)] = d.d_state[0][0];
                a[(row, row + 1)] = d.d_state[0][1];
                a[(row + 1, row)] = d.d_state[1][0];
                a[(row + 1, row + 1)] = d.d_state[1][1];
                b[(row, 2 * j + k)] = d.d_input[0];
                b[(row + 1, 2 * j + k)] = d.d_input[1];
                // Joint j's torque depends on its own z only.
                for i in 0..N {
                    a[(N + i, row)] = m_inv[(i, j)] * t[j].d_torque_d_z[k];
                }
            }
        }
        Some((a, b))
    }

    /// `f(x, v)` of eq. (36).
    pub fn derivative_of<const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        v: &SVector<f64, NU>,
    ) -> SVector<f64, NX> {
        const {
            assert!(NX == 6 * N && NU == 2 * N, "NX = 6N, NU = 2N");
        }
        let t = self.actuator_torque(x);
        let mut tau = [0.0; N];
        let mut out = SVector::<f64, NX>::zeros();
        for i in 0..N {
            tau[i] = t[i].torque_nm - self.links.damping_nm_s_per_rad(i) * x[N + i];
            let b = 2 * N + 4 * i;
            for (k, e) in [(0, &self.equilibrium[i]), (2, &self.stiffness[i])] {
                let s = CanonicalState {
                    z: x[b + k],
                    z_rate: x[b + k + 1],
                };
                let d = e.derivative(&s, v[2 * i + k / 2]);
                out[b + k] = d.value[0]; // x₄, not x₃ as printed
                out[b + k + 1] = d.value[1];
            }
        }
        let qdd = self.links.acceleration(&link_state::<N, NX>(x), &tau);
        for i in 0..N {
            out[i] = x[N + i];
            out[N + i] = qdd[i];
        }
        out
    }
}

/// [`EmbeddedModel`] as a [`Dynamics`] for [`crate::integrate::rk4_step`] (held input).
#[derive(Clone, Copy, Debug)]
pub struct EmbeddedSystem<'a, L, const N: usize, const NX: usize, const NU: usize>(
    /// The model.
    pub &'a EmbeddedModel<L, N>,
);

impl<L: LinkDynamics<N>, const N: usize, const NX: usize, const NU: usize> Dynamics
    for EmbeddedSystem<'_, L, N, NX, NU>
{
    type State = SVector<f64, NX>;
    type Input = SVector<f64, NU>;
    fn derivative(&self, _t_secs: f64, x: &Self::State, v: &Self::Input) -> Self::State {
        self.0.derivative_of(x, v)
    }
}

#[cfg(test)]
mod tests;
