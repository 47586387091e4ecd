//! The plant's step as a discrete model `x⁺ = f(x, u)` with its exact Jacobians, for the
//! planners (LQR/TVLQR of D3.2.2 eq. (76)-(80), ILC of eq. (69)-(75), the box-constrained
//! iLQR of Braun et al. eq. (43)-(45)).
//!
//! # State and input
//! Stable Rust has no `generic_const_exprs`, so a model names its sizes: `NX` states and `NU`
//! inputs for `N` joints, checked at compile time (`NU = 2N`; `NX = 2N` for instant actuation,
//! `NX = 6N` for servo actuation). Use the aliases ([`JointModel`], [`Arm2ServoModel`], …).
//! - `x = [q_1 … q_N, q̇_1 … q̇_N]`, followed with servo actuation by, per joint `i`,
//!   `[r_i, ṙ_i, u_i, u̇_i]`: the equilibrium and the stiffness input actuators' positions and
//!   velocities (Braun et al. eq. (25)). For the qbmove, `(r, d)` are the motors' mean and
//!   half-difference, `m1,2 = r ± d`: acting on them with equal linear servos is acting on the
//!   motors, so `(r, ṙ, d, ḋ)` are the two motors' positions and velocities in another basis.
//! - `u = [r*_1, u*_1, …, r*_N, u*_N]`: per joint the commanded equilibrium (rad) and stiffness
//!   input: the preset `d` (rad) for a qbmove spring (whose `m1, m2` commands are
//!   `r* ± d*`, a constant linear map of these columns), the stiffness `k` (N m/rad) for the
//!   ideal linear VSA.
//!
//! # The step
//! [`DiscreteModel::step`] is the plant's step ([`crate::model::plant::VsaPlant::step`]) with
//! no external torque: the servo in closed form (Braun et al. eq. (25)) sampled at RK4's
//! instants, RK4 over the link with those samples, the torque hook at every stage. It is never
//! RK4 over the augmented ODE (which would change every number the plant computes). It equals
//! the plant's step bit for bit, except on the plant's cached affine path (linear joint, held
//! inputs), where the two agree to rounding. A stiffness input outside the spring's range is
//! an error, not clamped (a clamp has zero gradient and stalls a solver).
//!
//! # Jacobians
//! [`DiscreteModel::jacobians`] differentiates that step exactly: the servo's closed form with
//! respect to its state and command, each RK4 stage's state with respect to `(x, u)` (chain
//! rule through the stages), and at every stage the forward dynamics
//! `∂q̈/∂q = M⁻¹(∂τ/∂q − ∂b/∂q)`, `∂q̈/∂q̇ = M⁻¹(∂τ/∂q̇ − ∂b/∂q̇)` with `b = M q̈ + C q̇ + G`
//! ([`LinkDynamics::inverse_dynamics_partials`]: `∂M/∂q`, `∂(Cq̇)/∂(q, q̇)`, `∂G/∂q`), the
//! springs' `∂τ_e/∂q = σ`, `∂τ_e/∂r = −σ`, `∂τ_e/∂u`, and the hook's own Jacobian.
//! [`DiscreteModel::continuous`] gives the continuous-time linearization `(A_c, B_c)` of the
//! same model (for servo actuation, of the augmented ODE).
//!
//! Rate-limited actuation has no Jacobian (the limit is a clamp of the command's rate): a
//! model refuses it ([`ModelError::Actuation`]).

use nalgebra::{SMatrix, SVector};

use crate::error::{Allowed, ConfigError};
use crate::integrate::{OdeState, rk4_step};
use crate::model::actuation::{Actuation, ActuatorState};
use crate::model::arm::PlanarArm;
use crate::model::joint::{JointParams, JointTarget};
use crate::model::links::{LinkDynamics, LinkState};
use crate::model::plant::{StageInput, Stages, VsaPlant, actuator_stages};
use crate::model::spring::Spring;
use crate::model::torque::StateTorque;

/// One joint with instant actuation: `x = [q, q̇]`, `u = [r*, u*]`.
pub type JointModel<S> = DiscreteModel<JointParams<S>, 1, 2, 2>;
/// One joint with servo actuation: `x = [q, q̇, r, ṙ, u, u̇]`.
pub type JointServoModel<S> = DiscreteModel<JointParams<S>, 1, 6, 2>;
/// A one-link arm with instant actuation.
pub type Arm1Model<S> = DiscreteModel<PlanarArm<1, S>, 1, 2, 2>;
/// A one-link arm with servo actuation.
pub type Arm1ServoModel<S> = DiscreteModel<PlanarArm<1, S>, 1, 6, 2>;
/// A two-link arm with instant actuation.
pub type Arm2Model<S> = DiscreteModel<PlanarArm<2, S>, 2, 4, 4>;
/// A two-link arm with servo actuation.
pub type Arm2ServoModel<S> = DiscreteModel<PlanarArm<2, S>, 2, 12, 4>;
/// A three-link arm with instant actuation.
pub type Arm3Model<S> = DiscreteModel<PlanarArm<3, S>, 3, 6, 6>;
/// A three-link arm with servo actuation.
pub type Arm3ServoModel<S> = DiscreteModel<PlanarArm<3, S>, 3, 18, 6>;

/// Why a model cannot be built or evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelError {
    /// The actuation does not fit the model's state size (`NX = 2N` needs instant actuation of
    /// both coordinates, `NX = 6N` a servo without rate limit on both), or has no Jacobian
    /// (a rate limit).
    Actuation {
        /// Which coordinate (`"equilibrium_actuation"` or `"stiffness_actuation"`).
        field: &'static str,
        /// What the model needs.
        expected: &'static str,
    },
    /// An input outside its range (names the field, the value and the range).
    Input {
        /// The joint (0-based).
        joint: usize,
        /// Field, value and allowed range.
        source: ConfigError,
    },
    /// A state or input component is not finite.
    NonFinite {
        /// `"state"` or `"input"`.
        field: &'static str,
        /// The component's index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The inertia matrix is not positive definite at this state.
    Singular,
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::Actuation { field, expected } => {
                write!(f, "{field}: this model needs {expected}")
            }
            ModelError::Input { joint, source } => write!(f, "joint {joint}: {source}"),
            ModelError::NonFinite {
                field,
                index,
                value,
            } => write!(f, "{field}[{index}] = {value} is not finite"),
            ModelError::Singular => write!(f, "the inertia matrix is not positive definite"),
        }
    }
}

impl core::error::Error for ModelError {}

/// The discrete model of a plant. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteModel<L, const N: usize, const NX: usize, const NU: usize, H = ()> {
    /// The body.
    pub links: L,
    /// The state-dependent torques (evaluated with the step's start at `t = 0`).
    pub torques: H,
    equilibrium_actuation: Actuation,
    stiffness_actuation: Actuation,
}

/// The partial derivatives of one RK4 stage's state or slope with respect to `C` variables.
#[derive(Clone, Copy)]
struct Partials<const N: usize, const C: usize> {
    q: SMatrix<f64, N, C>,
    qd: SMatrix<f64, N, C>,
}

impl<const N: usize, const C: usize> Partials<N, C> {
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        Self {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
        }
    }
}

/// The forward dynamics' derivatives at one stage: `∂q̈/∂q`, `∂q̈/∂q̇`, and per joint
/// `∂q̈/∂r_i`, `∂q̈/∂u_i` (columns).
struct StageJacobian<const N: usize> {
    dq: SMatrix<f64, N, N>,
    dqd: SMatrix<f64, N, N>,
    dr: SMatrix<f64, N, N>,
    du: SMatrix<f64, N, N>,
}

impl<const N: usize> StageJacobian<N> {
    /// `d(q̇, q̈)` from the stage state's and samples' derivatives.
    fn slope<const C: usize>(
        &self,
        x: &Partials<N, C>,
        r: &SMatrix<f64, N, C>,
        u: &SMatrix<f64, N, C>,
    ) -> Partials<N, C> {
        Partials {
            q: x.qd,
            qd: self.dq * x.q + self.dqd * x.qd + self.dr * r + self.du * u,
        }
    }
}

/// One actuated coordinate's samples at RK4's three instants and their derivatives with
/// respect to the coordinate's servo state `(value, rate)` and its command.
#[derive(Clone, Copy)]
struct Samples {
    /// `∂sample_k/∂(value, rate, command)`.
    d: [[f64; 3]; 3],
    /// `∂(value⁺, rate⁺)/∂(value, rate, command)` (servo only).
    next: [[f64; 3]; 2],
}

/// The closed-form servo (no rate limit) of [`ActuatorState::advance`] differentiated: with
/// `a = y₀ − y*`, `b = ẏ₀ + κa`, `y(t) = y* + (a + bt)e^{−κt}`, `ẏ(t) = (b − κ(a + bt))e^{−κt}`.
fn servo_samples(kappa: f64, h_secs: f64) -> Samples {
    let at = |t: f64| {
        let e = libm::exp(-kappa * t);
        let y = [(1.0 + kappa * t) * e, t * e, 1.0 - (1.0 + kappa * t) * e];
        let yd = [
            -kappa * kappa * t * e,
            (1.0 - kappa * t) * e,
            kappa * kappa * t * e,
        ];
        (y, yd)
    };
    let (mid, _) = at(0.5 * h_secs);
    let (end, end_rate) = at(h_secs);
    Samples {
        d: [[1.0, 0.0, 0.0], mid, end],
        next: [end, end_rate],
    }
}

/// An instant coordinate: every sample is the command.
const INSTANT_SAMPLES: Samples = Samples {
    d: [[0.0, 0.0, 1.0]; 3],
    next: [[0.0; 3]; 2],
};

impl<L, const N: usize, const NX: usize, const NU: usize> DiscreteModel<L, N, NX, NU, ()>
where
    L: LinkDynamics<N>,
{
    /// A model of `links` under the given actuation, with no torque hook. Sizes are checked at
    /// compile time; the actuation must fit them ([`ModelError::Actuation`]).
    pub fn new(
        links: L,
        equilibrium_actuation: Actuation,
        stiffness_actuation: Actuation,
    ) -> Result<Self, ModelError> {
        Self::with_torques(links, (), equilibrium_actuation, stiffness_actuation)
    }
}

impl<L, const N: usize, const NX: usize, const NU: usize, H> DiscreteModel<L, N, NX, NU, H>
where
    L: LinkDynamics<N>,
    H: StateTorque<N>,
{
    /// Whether the actuators' states are part of `x` (`NX = 6N`).
    pub const SERVO: bool = NX == 6 * N;

    /// A model with a torque hook. See [`new`](DiscreteModel::new).
    pub fn with_torques(
        links: L,
        torques: H,
        equilibrium_actuation: Actuation,
        stiffness_actuation: Actuation,
    ) -> Result<Self, ModelError> {
        const {
            assert!(N > 0, "a model needs at least one joint");
            assert!(
                NU == 2 * N,
                "NU must be 2N: (equilibrium, stiffness input) per joint"
            );
            assert!(
                NX == 2 * N || NX == 6 * N,
                "NX must be 2N (instant actuation) or 6N (servo actuation)"
            );
        }
        for (field, act) in [
            ("equilibrium_actuation", equilibrium_actuation),
            ("stiffness_actuation", stiffness_actuation),
        ] {
            let ok = if Self::SERVO {
                act.kappa_per_sec.is_some() && act.rate_per_sec.is_none()
            } else {
                act.is_instant()
            };
            if !ok {
                return Err(ModelError::Actuation {
                    field,
                    expected: if Self::SERVO {
                        "a servo without rate limit (rate-limited actuation has no Jacobian)"
                    } else {
                        "instant actuation (use NX = 6N for a servo)"
                    },
                });
            }
        }
        Ok(Self {
            links,
            torques,
            equilibrium_actuation,
            stiffness_actuation,
        })
    }

    /// The model of `plant` (its body, hook and actuation).
    pub fn of_plant(plant: &VsaPlant<L, N, H>) -> Result<Self, ModelError>
    where
        L: Clone,
        H: Clone,
    {
        Self::with_torques(
            plant.links.clone(),
            plant.torques.clone(),
            plant.equilibrium_actuation,
            plant.stiffness_actuation,
        )
    }

    /// The plant's state as a model state (the actuators' values and rates with servo
    /// actuation).
    pub fn state_of(&self, plant: &VsaPlant<L, N, H>) -> SVector<f64, NX> {
        let mut x = SVector::<f64, NX>::zeros();
        for i in 0..N {
            x[i] = plant.x.q[i];
            x[N + i] = plant.x.qd[i];
            if Self::SERVO {
                let o = 2 * N + 4 * i;
                x[o] = plant.equilibrium[i].value;
                x[o + 1] = plant.equilibrium[i].rate;
                x[o + 2] = plant.stiffness[i].value;
                x[o + 3] = plant.stiffness[i].rate;
            }
        }
        x
    }

    /// Set `plant`'s state to the model state `x`.
    pub fn set_state(&self, plant: &mut VsaPlant<L, N, H>, x: &SVector<f64, NX>) {
        let (links, eq, st) = self.unpack(x, None);
        plant.x = links;
        if Self::SERVO {
            plant.equilibrium = eq;
            plant.stiffness = st;
        }
    }

    /// `u` as the plant's targets.
    pub fn targets(u: &SVector<f64, NU>) -> [JointTarget; N] {
        let mut t = [JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: 0.0,
        }; N];
        for (i, o) in t.iter_mut().enumerate() {
            *o = JointTarget {
                equilibrium_rad: u[2 * i],
                stiffness_input: u[2 * i + 1],
            };
        }
        t
    }

    /// Check `x` and `u`: finite, stiffness inputs inside each spring's range.
    pub fn check(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Result<(), ModelError> {
        for (field, v) in [("state", x.as_slice()), ("input", u.as_slice())] {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ModelError::NonFinite {
                    field,
                    index,
                    value,
                });
            }
        }
        for joint in 0..N {
            let range = self.links.spring(joint).input_range();
            let value = u[2 * joint + 1];
            if !range.contains(value) {
                return Err(ModelError::Input {
                    joint,
                    source: ConfigError::new(
                        "stiffness_input",
                        value,
                        Allowed::Range {
                            min: range.min,
                            max: range.max,
                        },
                    ),
                });
            }
        }
        Ok(())
    }

    fn unpack(
        &self,
        x: &SVector<f64, NX>,
        u: Option<&SVector<f64, NU>>,
    ) -> (LinkState<N>, [ActuatorState; N], [ActuatorState; N]) {
        let mut links = LinkState {
            q: SVector::zeros(),
            qd: SVector::zeros(),
        };
        let mut eq = [ActuatorState::at_rest(0.0); N];
        let mut st = [ActuatorState::at_rest(0.0); N];
        for i in 0..N {
            links.q[i] = x[i];
            links.qd[i] = x[N + i];
            if Self::SERVO {
                let o = 2 * N + 4 * i;
                eq[i] = ActuatorState {
                    reference: x[o],
                    value: x[o],
                    rate: x[o + 1],
                };
                st[i] = ActuatorState {
                    reference: x[o + 2],
                    value: x[o + 2],
                    rate: x[o + 3],
                };
            } else if let Some(u) = u {
                eq[i] = ActuatorState::at_rest(u[2 * i]);
                st[i] = ActuatorState::at_rest(u[2 * i + 1]);
            }
        }
        (links, eq, st)
    }

    fn stages(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        h_secs: f64,
    ) -> (
        LinkState<N>,
        [ActuatorState; N],
        [ActuatorState; N],
        [StageInput<N>; 3],
    ) {
        let (links, mut eq, mut st) = self.unpack(x, Some(u));
        let stages = actuator_stages(
            &self.links,
            &self.equilibrium_actuation,
            &self.stiffness_actuation,
            &mut eq,
            &mut st,
            h_secs,
            &Self::targets(u),
            [0.0; N],
        );
        (links, eq, st, stages)
    }

    /// `x⁺ = f(x, u)` over `h_secs`. See the [module docs](self).
    pub fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        h_secs: f64,
    ) -> Result<SVector<f64, NX>, ModelError> {
        self.check(x, u)?;
        let (links, eq, st, stages) = self.stages(x, u, h_secs);
        let sys = Stages::new(&self.links, &self.torques);
        let next = rk4_step(&sys, 0.0, &links, h_secs, &stages);
        let mut out = SVector::<f64, NX>::zeros();
        for i in 0..N {
            out[i] = next.q[i];
            out[N + i] = next.qd[i];
            if Self::SERVO {
                let o = 2 * N + 4 * i;
                out[o] = eq[i].value;
                out[o + 1] = eq[i].rate;
                out[o + 2] = st[i].value;
                out[o + 3] = st[i].rate;
            }
        }
        Ok(out)
    }

    /// The samples' derivatives of both coordinates over a step of `h_secs`.
    fn samples(&self, h_secs: f64) -> [Samples; 2] {
        [self.equilibrium_actuation, self.stiffness_actuation].map(|a| match a.kappa_per_sec {
            Some(k) if Self::SERVO => servo_samples(k, h_secs),
            _ => INSTANT_SAMPLES,
        })
    }

    /// The forward dynamics' derivatives at a stage state under stage inputs.
    fn stage_jacobian(
        &self,
        t_secs: f64,
        x: &LinkState<N>,
        stage: &StageInput<N>,
        samples_u: &[f64; N],
    ) -> Result<StageJacobian<N>, ModelError> {
        let sys = Stages::new(&self.links, &self.torques);
        let tau = sys.net_torque(t_secs, x, stage);
        let qdd = self.links.acceleration(x, &tau);
        let (bq, bqd) = self.links.inverse_dynamics_partials(x, &qdd);
        let mut tq = SMatrix::<f64, N, N>::zeros();
        let mut tqd = SMatrix::<f64, N, N>::zeros();
        let mut tr = SMatrix::<f64, N, N>::zeros();
        let mut tu = SMatrix::<f64, N, N>::zeros();
        if !H::NONE {
            self.torques
                .add_jacobian(t_secs, &x.q, &x.qd, &mut tq, &mut tqd);
        }
        for i in 0..N {
            let s = self.links.spring(i);
            let phi = x.q[i] - stage.r[i];
            let range = s.input_range();
            let ui = samples_u[i];
            let uc = range.clamp(ui);
            let sigma = s.stiffness(phi, uc);
            tq[(i, i)] -= sigma;
            tqd[(i, i)] -= self.links.damping_nm_s_per_rad(i);
            tr[(i, i)] = sigma;
            // A sample outside the range was clamped: it has no effect at the margin.
            tu[(i, i)] = if range.contains(ui) {
                -s.d_torque_d_input(phi, uc)
            } else {
                0.0
            };
        }
        let m = self.links.mass_matrix(&x.q);
        let ch = m.cholesky().ok_or(ModelError::Singular)?;
        Ok(StageJacobian {
            dq: ch.solve(&(tq - bq)),
            dqd: ch.solve(&(tqd - bqd)),
            dr: ch.solve(&tr),
            du: ch.solve(&tu),
        })
    }

    /// The exact derivatives `(A, B) = (∂x⁺/∂x, ∂x⁺/∂u)` of [`step`](Self::step). See the
    /// [module docs](self).
    pub fn jacobians(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        h_secs: f64,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), ModelError> {
        self.check(x, u)?;
        let (x0, _, _, stages) = self.stages(x, u, h_secs);
        // The stiffness-input samples themselves (the stages hold their coefficients).
        let (_, _, mut st) = self.unpack(x, Some(u));
        let mut u_samples = [[0.0; N]; 3];
        for i in 0..N {
            let range = self.links.spring(i).input_range();
            let s = st[i].advance(&self.stiffness_actuation, range.clamp(u[2 * i + 1]), h_secs);
            for k in 0..3 {
                u_samples[k][i] = s[k];
            }
        }
        let [eq_s, st_s] = self.samples(h_secs);
        // ∂(r, u samples at instant k)/∂x and ∂/∂u.
        let mut rx = [SMatrix::<f64, N, NX>::zeros(); 3];
        let mut ux = [SMatrix::<f64, N, NX>::zeros(); 3];
        let mut ru = [SMatrix::<f64, N, NU>::zeros(); 3];
        let mut uu = [SMatrix::<f64, N, NU>::zeros(); 3];
        for i in 0..N {
            for k in 0..3 {
                if Self::SERVO {
                    let o = 2 * N + 4 * i;
                    rx[k][(i, o)] = eq_s.d[k][0];
                    rx[k][(i, o + 1)] = eq_s.d[k][1];
                    ux[k][(i, o + 2)] = st_s.d[k][0];
                    ux[k][(i, o + 3)] = st_s.d[k][1];
                }
                ru[k][(i, 2 * i)] = eq_s.d[k][2];
                uu[k][(i, 2 * i + 1)] = st_s.d[k][2];
            }
        }
        let half = 0.5 * h_secs;
        let mut px = Partials::<N, NX> {
            q: SMatrix::zeros(),
            qd: SMatrix::zeros(),
        };
        for i in 0..N {
            px.q[(i, i)] = 1.0;
            px.qd[(i, N + i)] = 1.0;
        }
        let pu = Partials::<N, NU> {
            q: SMatrix::zeros(),
            qd: SMatrix::zeros(),
        };
        let sys = Stages::new(&self.links, &self.torques);
        // RK4 stages: (time offset, state scale, sample index).
        let k1 = sys_derivative(&sys, 0.0, &x0, &stages[0]);
        let j1 = self.stage_jacobian(0.0, &x0, &stages[0], &u_samples[0])?;
        let d1x = j1.slope(&px, &rx[0], &ux[0]);
        let d1u = j1.slope(&pu, &ru[0], &uu[0]);
        let x2 = x0.add_scaled(half, &k1);
        let k2 = sys_derivative(&sys, half, &x2, &stages[1]);
        let j2 = self.stage_jacobian(half, &x2, &stages[1], &u_samples[1])?;
        let d2x = j2.slope(&px.add_scaled(half, &d1x), &rx[1], &ux[1]);
        let d2u = j2.slope(&pu.add_scaled(half, &d1u), &ru[1], &uu[1]);
        let x3 = x0.add_scaled(half, &k2);
        let k3 = sys_derivative(&sys, half, &x3, &stages[1]);
        let j3 = self.stage_jacobian(half, &x3, &stages[1], &u_samples[1])?;
        let d3x = j3.slope(&px.add_scaled(half, &d2x), &rx[1], &ux[1]);
        let d3u = j3.slope(&pu.add_scaled(half, &d2u), &ru[1], &uu[1]);
        let x4 = x0.add_scaled(h_secs, &k3);
        let j4 = self.stage_jacobian(h_secs, &x4, &stages[2], &u_samples[2])?;
        let d4x = j4.slope(&px.add_scaled(h_secs, &d3x), &rx[2], &ux[2]);
        let d4u = j4.slope(&pu.add_scaled(h_secs, &d3u), &ru[2], &uu[2]);
        let sixth = h_secs / 6.0;
        let third = h_secs / 3.0;
        let fx = px
            .add_scaled(sixth, &d1x)
            .add_scaled(third, &d2x)
            .add_scaled(third, &d3x)
            .add_scaled(sixth, &d4x);
        let fu = pu
            .add_scaled(sixth, &d1u)
            .add_scaled(third, &d2u)
            .add_scaled(third, &d3u)
            .add_scaled(sixth, &d4u);
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        for i in 0..N {
            for c in 0..NX {
                a[(i, c)] = fx.q[(i, c)];
                a[(N + i, c)] = fx.qd[(i, c)];
            }
            for c in 0..NU {
                b[(i, c)] = fu.q[(i, c)];
                b[(N + i, c)] = fu.qd[(i, c)];
            }
            if Self::SERVO {
                let o = 2 * N + 4 * i;
                for (row, s, col_state, col_cmd) in
                    [(o, &eq_s, o, 2 * i), (o + 2, &st_s, o + 2, 2 * i + 1)]
                {
                    for r in 0..2 {
                        a[(row + r, col_state)] = s.next[r][0];
                        a[(row + r, col_state + 1)] = s.next[r][1];
                        b[(row + r, col_cmd)] = s.next[r][2];
                    }
                }
            }
        }
        Ok((a, b))
    }

    /// The continuous-time linearization `(A_c, B_c)` at `(x, u)`: of `ẋ = [q̇, q̈(q, q̇, r*, u*)]`
    /// with instant actuation; with servo actuation of the augmented ODE, where the link sees the
    /// actuators' positions and each actuator obeys `ÿ + 2κẏ + κ²y = κ²y*` (Braun et al.
    /// eq. (25)).
    pub fn continuous(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), ModelError> {
        self.check(x, u)?;
        let (links, eq, st) = self.unpack(x, Some(u));
        let mut stage = StageInput {
            r: [0.0; N],
            c: [0.0; N],
            tau: [0.0; N],
        };
        let mut samples = [0.0; N];
        for i in 0..N {
            let s = self.links.spring(i);
            stage.r[i] = eq[i].value;
            samples[i] = st[i].value;
            stage.c[i] = s.torque_coefficient(s.input_range().clamp(st[i].value));
        }
        let j = self.stage_jacobian(0.0, &links, &stage, &samples)?;
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        for i in 0..N {
            a[(i, N + i)] = 1.0;
            for k in 0..N {
                a[(N + i, k)] = j.dq[(i, k)];
                a[(N + i, N + k)] = j.dqd[(i, k)];
                if Self::SERVO {
                    let o = 2 * N + 4 * k;
                    a[(N + i, o)] = j.dr[(i, k)];
                    a[(N + i, o + 2)] = j.du[(i, k)];
                } else {
                    b[(N + i, 2 * k)] = j.dr[(i, k)];
                    b[(N + i, 2 * k + 1)] = j.du[(i, k)];
                }
            }
            if Self::SERVO {
                let o = 2 * N + 4 * i;
                for (row, act, cmd) in [
                    (o, &self.equilibrium_actuation, 2 * i),
                    (o + 2, &self.stiffness_actuation, 2 * i + 1),
                ] {
                    let kappa = act.kappa_per_sec.unwrap_or(0.0);
                    a[(row, row + 1)] = 1.0;
                    a[(row + 1, row)] = -kappa * kappa;
                    a[(row + 1, row + 1)] = -2.0 * kappa;
                    b[(row + 1, cmd)] = kappa * kappa;
                }
            }
        }
        Ok((a, b))
    }
}

#[inline]
fn sys_derivative<L: LinkDynamics<N>, H: StateTorque<N>, const N: usize>(
    sys: &Stages<'_, L, H, N>,
    t_secs: f64,
    x: &LinkState<N>,
    u: &StageInput<N>,
) -> LinkState<N> {
    crate::integrate::Dynamics::derivative(sys, t_secs, x, u)
}

#[cfg(test)]
mod tests;
