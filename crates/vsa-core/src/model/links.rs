//! The link side of a compliant robot, D3.2.2 §2.1 eq. (1) (Braun et al. eq. (4) with the
//! elastic torque on the right):
//!
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ`, with `τ = −τ_e(q − r, u) − B q̇ + τ_hook(t, q, q̇) + τ_ext`
//!
//! [`LinkDynamics`] is what a body of `N` joints gives the one plant type
//! ([`crate::model::plant::VsaPlant`]) and the planning model
//! ([`crate::model::discrete::DiscreteModel`]): its springs and viscous friction, the forward
//! dynamics `q̈(q, q̇, τ)`, and the partial derivatives of the inverse dynamics that exact
//! Jacobians need. Two bodies implement it: the 1-DoF joint ([`crate::model::joint::JointParams`],
//! `N = 1`, constant inertia) and the planar serial arm ([`crate::model::arm::PlanarArm`]).

use nalgebra::{SMatrix, SVector};

use crate::integrate::OdeState;
use crate::model::spring::Spring;

/// Joint-space state of an `N`-joint body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkState<const N: usize> {
    /// Joint angles `q` (rad).
    pub q: SVector<f64, N>,
    /// Joint velocities `q̇` (rad/s).
    pub qd: SVector<f64, N>,
}

impl<const N: usize> LinkState<N> {
    /// `q = q0`, `q̇ = 0`.
    pub fn at_rest(q0: [f64; N]) -> Self {
        Self {
            q: SVector::from(q0),
            qd: SVector::zeros(),
        }
    }
    /// From angles and velocities.
    pub fn new(q: [f64; N], qd: [f64; N]) -> Self {
        Self {
            q: SVector::from(q),
            qd: SVector::from(qd),
        }
    }
}

impl<const N: usize> OdeState for LinkState<N> {
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        Self {
            q: self.q.add_scaled(h, &d.q),
            qd: self.qd.add_scaled(h, &d.qd),
        }
    }
    fn is_finite(&self) -> bool {
        OdeState::is_finite(&self.q) && OdeState::is_finite(&self.qd)
    }
}

/// What the link equations see, per joint: the equilibrium, the spring's stiffness input and an
/// external torque (the input of the bodies' public [`crate::integrate::Dynamics`] impls).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkInput<const N: usize> {
    /// Equilibria `r` (rad).
    pub equilibrium_rad: [f64; N],
    /// Stiffness inputs `u` (see [`crate::model::spring`]).
    pub stiffness_input: [f64; N],
    /// External joint torques (N m).
    pub external_torque_nm: [f64; N],
}

/// The link dynamics of an `N`-joint body. See the [module docs](self).
pub trait LinkDynamics<const N: usize> {
    /// The spring type of every joint.
    type Spring: Spring;

    /// Joint `i`'s spring.
    fn spring(&self, i: usize) -> &Self::Spring;

    /// Joint `i`'s viscous friction `b_i` (N m s/rad).
    fn damping_nm_s_per_rad(&self, i: usize) -> f64;

    /// What the forward dynamics need that depends on the parameters only (the joint's `1/I`),
    /// computed once per step by [`prepare`](Self::prepare) instead of at every RK4 stage.
    type Prepared: Copy;

    /// The parameter-only terms of [`acceleration_prepared`](Self::acceleration_prepared).
    fn prepare(&self) -> Self::Prepared;

    /// Forward dynamics: `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q))` for the net joint torque `τ`
    /// (springs, friction, hooks and external torques already summed).
    fn acceleration(&self, x: &LinkState<N>, tau: &[f64; N]) -> SVector<f64, N> {
        self.acceleration_prepared(&self.prepare(), x, tau)
    }

    /// [`acceleration`](Self::acceleration) with the parameter-only terms given.
    fn acceleration_prepared(
        &self,
        prepared: &Self::Prepared,
        x: &LinkState<N>,
        tau: &[f64; N],
    ) -> SVector<f64, N>;

    /// The inertia matrix `M(q)`.
    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N>;

    /// Partials of the inverse-dynamics bias `b(q, q̇, a) = M(q) a + C(q, q̇) q̇ + G(q)` at fixed
    /// `a = q̈`: `(∂b/∂q, ∂b/∂q̇)`. Forward-dynamics Jacobians follow as
    /// `∂q̈/∂q = M⁻¹(∂τ/∂q − ∂b/∂q)`, `∂q̈/∂q̇ = M⁻¹(∂τ/∂q̇ − ∂b/∂q̇)`.
    fn inverse_dynamics_partials(
        &self,
        x: &LinkState<N>,
        qdd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>);

    /// The velocity change `Δq̇ = M(q)⁻¹ e_j J` of an ideal impulse `J` (N m s) on joint `j`.
    fn velocity_jump(&self, q: &SVector<f64, N>, joint: usize, impulse_nms: f64)
    -> SVector<f64, N>;

    /// Kinetic energy `½ q̇ᵀ M(q) q̇` (J).
    fn kinetic_energy(&self, x: &LinkState<N>) -> f64;

    /// Gravitational potential energy (J); 0 without gravity.
    fn potential_energy(&self, q: &SVector<f64, N>) -> f64;

    /// An upper bound on the fastest natural frequency (rad/s) at configuration `q`, with the
    /// stiffest spring at its largest input and deflections up to `max_deflection_rad`, for the
    /// RK4 stability check ([`crate::integrate::check_step`]).
    fn max_natural_frequency(&self, q: &SVector<f64, N>, max_deflection_rad: f64) -> f64;

    /// Whether `M` is constant and `C = 0`, `G = 0` (so, with linear springs and held inputs, a
    /// step is an affine map of the state and the plant may cache it).
    fn is_linear(&self) -> bool {
        false
    }
}

/// The stiffest spring's stiffness (N m/rad) at its largest input, at deflections `0` and
/// `max_deflection_rad` (a qbmove spring stiffens with deflection).
pub fn max_stiffness<'a, S: Spring + 'a>(
    springs: impl IntoIterator<Item = &'a S>,
    max_deflection_rad: f64,
) -> f64 {
    let mut sigma: f64 = 0.0;
    for s in springs {
        let u = s.input_range().max;
        sigma = sigma
            .max(s.stiffness(max_deflection_rad, u))
            .max(s.stiffness(0.0, u));
    }
    sigma
}

/// The link equations under `u`, with each spring's torque coefficient computed from the input
/// at every call (the textbook form; the plant computes input-only terms once per step):
/// `[q̇, M⁻¹(τ_ext − τ_e − B q̇ − C q̇ − G)]`.
#[inline]
pub fn link_derivative<L: LinkDynamics<N>, const N: usize>(
    links: &L,
    x: &LinkState<N>,
    u: &LinkInput<N>,
) -> LinkState<N> {
    let mut tau = [0.0; N];
    for (i, t) in tau.iter_mut().enumerate() {
        let s = links.spring(i);
        let c = s.torque_coefficient(u.stiffness_input[i]);
        *t = u.external_torque_nm[i]
            - s.torque_with(x.q[i] - u.equilibrium_rad[i], c)
            - links.damping_nm_s_per_rad(i) * x.qd[i];
    }
    LinkState {
        q: x.qd,
        qd: links.acceleration(x, &tau),
    }
}
