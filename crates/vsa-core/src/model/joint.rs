//! The 1-DoF compliant joint of D3.2.2 §2.1 eq. (1) with `n = 1`, link side:
//!
//! `I q̈ = −τ_e(q − r, u) − b q̇ + τ_ext`
//!
//! (eq. (1) writes `f(q − θ, σ) = −τ_e`). With the linear spring of eq. (2) and `r = θ` fixed this
//! is the oscillator of eq. (3) plus viscous friction, the §2.4.1 simulation.
//!
//! [`JointParams`] is the joint's body: it implements [`LinkDynamics`] with `N = 1` (a constant
//! inertia, no Coriolis or gravity terms), so [`JointPlant`] is the one plant type
//! ([`VsaPlant`]) with one joint: the state the simulator, the firmware and the closed-loop
//! helpers step.

use crate::error::{Allowed, ConfigError, non_negative, positive};
use crate::hal::JointCommand;
use crate::integrate::{Dynamics, check_step};
use crate::math::sqrt;
use crate::model::actuation::Actuation;
use crate::model::links::{LinkDynamics, LinkInput, LinkState, link_derivative};
use crate::model::plant::VsaPlant;
use crate::model::spring::{LinearSpring, Spring};
use nalgebra::{SMatrix, SVector, Vector1};

/// Parameters of the 1-DoF joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointParams<S> {
    /// Link inertia about the joint axis `I` (kg m²).
    pub inertia_kg_m2: f64,
    /// Viscous friction `b` (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// The elastic transmission.
    pub spring: S,
}

impl JointParams<LinearSpring> {
    /// The §2.4.1 simulation: `m = 0.226` kg at `d = 0.1` m plus `I_rot = 0.001` kg m², so
    /// `I = I_rot + m d² = 0.00326` kg m²; `b = 0.01`; `k ∈ [0.3, 1]` N m/rad. The inertia is
    /// the literal `0.00326` (what a user types, and prints back as such), not the expression
    /// `0.001 + 0.226·0.1²`, which rounds to `0.0032600000000000003` in binary floating point.
    pub const PAPER_2_4_1: Self = Self {
        inertia_kg_m2: 0.00326,
        damping_nm_s_per_rad: 0.01,
        spring: LinearSpring::PAPER_2_4_1,
    };
}

impl<S: Spring> JointParams<S> {
    /// Checked parameters: `I > 0`, `b ≥ 0`.
    pub fn new(
        inertia_kg_m2: f64,
        damping_nm_s_per_rad: f64,
        spring: S,
    ) -> Result<Self, ConfigError> {
        positive("inertia_kg_m2", inertia_kg_m2)?;
        non_negative("damping_nm_s_per_rad", damping_nm_s_per_rad)?;
        Ok(Self {
            inertia_kg_m2,
            damping_nm_s_per_rad,
            spring,
        })
    }

    /// The fastest natural frequency `√(σ/I)` (rad/s) over the input range, evaluated at
    /// deflections up to `max_deflection_rad` (a qbmove spring stiffens with deflection).
    pub fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64 {
        let u = self.spring.input_range().max;
        let s = self
            .spring
            .stiffness(max_deflection_rad, u)
            .max(self.spring.stiffness(0.0, u));
        sqrt(s / self.inertia_kg_m2)
    }

    /// Check `dt_secs` against the RK4 stability bound at the stiffest configuration reachable
    /// with deflections up to `max_deflection_rad` ([`crate::integrate::check_step`]).
    pub fn check_step(&self, dt_secs: f64, max_deflection_rad: f64) -> Result<f64, ConfigError> {
        check_step(
            "dt_secs",
            dt_secs,
            self.max_natural_frequency(max_deflection_rad),
        )
    }
}

impl<S: Spring> LinkDynamics<1> for JointParams<S> {
    type Spring = S;
    #[inline]
    fn spring(&self, _i: usize) -> &S {
        &self.spring
    }
    #[inline]
    fn damping_nm_s_per_rad(&self, _i: usize) -> f64 {
        self.damping_nm_s_per_rad
    }
    /// `1/I`.
    type Prepared = f64;
    #[inline]
    fn prepare(&self) -> f64 {
        1.0 / self.inertia_kg_m2
    }
    /// `q̈ = τ · (1/I)`.
    #[inline]
    fn acceleration_prepared(
        &self,
        inv_inertia: &f64,
        _x: &LinkState<1>,
        tau: &[f64; 1],
    ) -> SVector<f64, 1> {
        Vector1::new(tau[0] * inv_inertia)
    }
    fn mass_matrix(&self, _q: &SVector<f64, 1>) -> SMatrix<f64, 1, 1> {
        SMatrix::<f64, 1, 1>::new(self.inertia_kg_m2)
    }
    /// `b = I a` does not depend on `q` or `q̇`: both partials are zero.
    fn inverse_dynamics_partials(
        &self,
        _x: &LinkState<1>,
        _qdd: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>) {
        (SMatrix::zeros(), SMatrix::zeros())
    }
    /// `Δq̇ = J / I`.
    fn velocity_jump(
        &self,
        _q: &SVector<f64, 1>,
        _joint: usize,
        impulse_nms: f64,
    ) -> SVector<f64, 1> {
        Vector1::new(impulse_nms / self.inertia_kg_m2)
    }
    fn kinetic_energy(&self, x: &LinkState<1>) -> f64 {
        0.5 * self.inertia_kg_m2 * x.qd[0] * x.qd[0]
    }
    fn potential_energy(&self, _q: &SVector<f64, 1>) -> f64 {
        0.0
    }
    fn max_natural_frequency(&self, _q: &SVector<f64, 1>, max_deflection_rad: f64) -> f64 {
        JointParams::max_natural_frequency(self, max_deflection_rad)
    }
    fn is_linear(&self) -> bool {
        true
    }
}

impl<S: Spring> Dynamics for JointParams<S> {
    type State = LinkState<1>;
    type Input = LinkInput<1>;
    /// `[q̇, (−τ_e(q − r, u) − b q̇ + τ_ext)/I]`.
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &LinkState<1>, u: &LinkInput<1>) -> LinkState<1> {
        link_derivative(self, x, u)
    }
}

/// The joint with its two actuated coordinates: the one plant type with `N = 1`.
pub type JointPlant<S> = VsaPlant<JointParams<S>, 1>;

/// What the plant is told to do over a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointTarget {
    /// Commanded equilibrium `r` (rad).
    pub equilibrium_rad: f64,
    /// Commanded stiffness input `u` (clamped into the spring's input range).
    pub stiffness_input: f64,
}

/// Why a [`JointCommand`] cannot be applied to a joint model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CommandError {
    /// The spring is not set that way (e.g. motor angles or a preset for an ideal linear VSA,
    /// whose stiffness is set directly).
    Unsupported {
        /// The command's name.
        command: &'static str,
    },
    /// A value outside the joint's range.
    OutOfRange(ConfigError),
}

impl core::fmt::Display for CommandError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CommandError::Unsupported { command } => {
                write!(
                    f,
                    "{command} commands are not supported by this spring model"
                )
            }
            CommandError::OutOfRange(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for CommandError {}

/// Turn a device-level command into the joint's equilibrium and stiffness input, checking it
/// against the spring's range (never clamping silently beyond rounding).
pub fn target_for<S: Spring>(spring: &S, cmd: &JointCommand) -> Result<JointTarget, CommandError> {
    let preset = |name: &'static str, r: f64, d: f64| {
        let u = spring
            .input_for_preset(d)
            .ok_or(CommandError::Unsupported { command: name })?;
        let range = spring.input_range();
        if !range.contains(u) {
            return Err(CommandError::OutOfRange(ConfigError::new(
                "preset_rad",
                d,
                Allowed::Range {
                    min: range.min,
                    max: range.max,
                },
            )));
        }
        Ok(JointTarget {
            equilibrium_rad: r,
            stiffness_input: u,
        })
    };
    match *cmd {
        JointCommand::Motors {
            motor_1_rad,
            motor_2_rad,
        } => preset(
            "motors",
            0.5 * (motor_1_rad + motor_2_rad),
            0.5 * (motor_1_rad - motor_2_rad),
        ),
        JointCommand::EquilibriumPreset {
            equilibrium_rad,
            preset_rad,
        } => preset("equilibrium_preset", equilibrium_rad, preset_rad),
        JointCommand::EquilibriumStiffness {
            equilibrium_rad,
            stiffness_nm_per_rad,
        } => Ok(JointTarget {
            equilibrium_rad,
            stiffness_input: spring
                .input_for_stiffness(stiffness_nm_per_rad)
                .map_err(CommandError::OutOfRange)?,
        }),
    }
}

impl JointPlant<LinearSpring> {
    /// The start of D3.2.2 §2.4.1's damping experiment: [`JointParams::PAPER_2_4_1`] at rest
    /// at `q = r = 0` with `k = k_min`, both actuators instant.
    pub fn paper_2_4_1() -> Self {
        let params = JointParams::PAPER_2_4_1;
        let k_min = params.spring.k_min_nm_per_rad;
        Self::at_rest(
            params,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0],
            [k_min],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::rk4_step;
    use crate::model::joint::JointTarget as Target;

    #[test]
    fn paper_inertia_is_0_00326() {
        let i = JointParams::PAPER_2_4_1.inertia_kg_m2;
        // I_rot + m d², and exactly what a user types (so it prints as 0.00326).
        assert!((i - (0.001 + 0.226 * 0.1 * 0.1)).abs() < 1e-15);
        assert_eq!(i, 0.00326);
    }

    #[test]
    fn free_response_matches_the_damped_oscillator_closed_form() {
        // q(t) = q0 e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t) for a release from rest.
        let p = JointParams::PAPER_2_4_1;
        let k = 0.3;
        let mut plant = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, [0.0], [k]);
        plant.x.q[0] = 0.5;
        let target = Target {
            equilibrium_rad: 0.0,
            stiffness_input: k,
        };
        for _ in 0..2000 {
            plant.step(1e-3, &[target], [0.0]);
        }
        let w = libm::sqrt(k / p.inertia_kg_m2);
        let zw = p.damping_nm_s_per_rad / (2.0 * p.inertia_kg_m2);
        let wd = libm::sqrt(w * w - zw * zw);
        let t = plant.t_secs;
        let q = 0.5 * libm::exp(-zw * t) * (libm::cos(wd * t) + zw / wd * libm::sin(wd * t));
        assert!((plant.q_rad() - q).abs() < 1e-9, "{} vs {q}", plant.q_rad());
    }

    #[test]
    fn energy_decays_at_the_viscous_rate() {
        // dE/dt = −b q̇² with the equilibrium and stiffness held.
        let p = JointParams::PAPER_2_4_1;
        let mut plant =
            JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, [0.0], [1.0]);
        plant.x.qd[0] = 3.0;
        let target = Target {
            equilibrium_rad: 0.0,
            stiffness_input: 1.0,
        };
        let e0 = plant.energy_j();
        let mut dissipated = 0.0;
        let h = 1e-4;
        for _ in 0..10_000 {
            let v0 = plant.qd_rad_per_sec();
            plant.step(h, &[target], [0.0]);
            let v1 = plant.qd_rad_per_sec();
            dissipated += p.damping_nm_s_per_rad * 0.5 * (v0 * v0 + v1 * v1) * h;
        }
        let rel = (e0 - plant.energy_j() - dissipated).abs() / e0;
        assert!(rel < 1e-4, "{rel}");
    }

    #[test]
    fn plant_steps_equal_plain_rk4_on_the_joint_equations() {
        // The prepared and affine fast paths of JointPlant::step are rearrangements of RK4 on
        // JointParams' Dynamics: same trajectory to rounding.
        use crate::model::spring::{QbmoveSpring, SpringModel};
        let springs = [
            (SpringModel::Linear(LinearSpring::PAPER_2_4_1), [0.3, 1.0]),
            (SpringModel::Qbmove(QbmoveSpring::PAPER_EQ_87), [0.0, 0.5]),
        ];
        for (spring, inputs) in springs {
            let p = JointParams::new(0.00326, 0.01, spring).expect("valid");
            let mut plant = JointPlant::at_rest(
                p,
                Actuation::INSTANT,
                Actuation::INSTANT,
                [0.1],
                [inputs[0]],
            );
            plant.x.qd[0] = 5.0;
            let mut x = plant.x;
            for k in 0..1000 {
                let u = inputs[(k / 50) % 2];
                let target = Target {
                    equilibrium_rad: 0.1,
                    stiffness_input: u,
                };
                plant.step(1e-3, &[target], [0.02]);
                let i = LinkInput {
                    equilibrium_rad: [0.1],
                    stiffness_input: [u],
                    external_torque_nm: [0.02],
                };
                x = rk4_step(&p, 0.0, &x, 1e-3, &[i, i, i]);
                let scale = x.q.amax().max(x.qd.amax()).max(1.0);
                assert!(
                    (plant.x.q - x.q).amax().max((plant.x.qd - x.qd).amax()) < 1e-10 * scale,
                    "{spring:?} step {k}: {:?} vs {:?}",
                    plant.x,
                    x
                );
            }
        }
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let e = JointParams::new(0.0, 0.01, LinearSpring::PAPER_2_4_1).expect_err("I = 0");
        assert_eq!(e.field, "inertia_kg_m2");
        let e = JointParams::new(1.0, -0.01, LinearSpring::PAPER_2_4_1).expect_err("b < 0");
        assert_eq!(e.field, "damping_nm_s_per_rad");
        let e = JointParams::PAPER_2_4_1
            .check_step(0.2, 0.0)
            .expect_err("too coarse");
        assert_eq!(e.field, "dt_secs");
    }
}
