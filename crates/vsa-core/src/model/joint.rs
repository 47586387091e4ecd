//! The 1-DoF compliant joint of D3.2.2 §2.1 eq. (1) with `n = 1`, link side:
//!
//! `I q̈ = −τ_e(q − r, u) − b q̇ + τ_ext`
//!
//! (eq. (1) writes `f(q − θ, σ) = −τ_e`). With the linear spring of eq. (2) and `r = θ` fixed this
//! is the oscillator of eq. (3) plus viscous friction, the §2.4.1 simulation.
//!
//! [`JointPlant`] is the joint with its actuators ([`crate::model::actuation`]): the state the
//! simulator, the firmware and the closed-loop helpers step.

use crate::disturbance::{DisturbanceKind, Impact};
use crate::error::{Allowed, ConfigError, non_negative, positive};
use crate::hal::{JointCommand, JointState};
use crate::integrate::{Dynamics, Located, check_step, rk4_step, rk4_step_located};
use crate::math::sqrt;
use crate::model::actuation::{Actuation, ActuatorState};
use crate::model::spring::{LinearSpring, Spring};
use nalgebra::Vector2;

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
    /// `I = I_rot + m d² = 0.00326` kg m²; `b = 0.01`; `k ∈ [0.3, 1]` N m/rad.
    pub const PAPER_2_4_1: Self = Self {
        inertia_kg_m2: 0.001 + 0.226 * 0.1 * 0.1,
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

/// What the link dynamics see over a step: equilibrium, stiffness input, external torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointInput {
    /// Equilibrium `r` (rad).
    pub equilibrium_rad: f64,
    /// Stiffness input `u` (the spring's; see [`crate::model::spring`]).
    pub stiffness_input: f64,
    /// External torque on the link (N m).
    pub external_torque_nm: f64,
}

impl<S: Spring> Dynamics for JointParams<S> {
    type State = Vector2<f64>;
    type Input = JointInput;
    /// `[q̇, (−τ_e(q − r, u) − b q̇ + τ_ext)/I]`.
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &Vector2<f64>, u: &JointInput) -> Vector2<f64> {
        let tau = self
            .spring
            .torque(x[0] - u.equilibrium_rad, u.stiffness_input);
        Vector2::new(
            x[1],
            (u.external_torque_nm - tau - self.damping_nm_s_per_rad * x[1]) / self.inertia_kg_m2,
        )
    }
}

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

/// The joint with its two actuated coordinates: the plant that simulators step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointPlant<S> {
    /// The joint's parameters.
    pub params: JointParams<S>,
    /// How the equilibrium follows its command.
    pub equilibrium_actuation: Actuation,
    /// How the stiffness input follows its command.
    pub stiffness_actuation: Actuation,
    /// Simulated time (s).
    pub t_secs: f64,
    /// `[q, q̇]` (rad, rad/s).
    pub x: Vector2<f64>,
    /// The equilibrium actuator.
    pub equilibrium: ActuatorState,
    /// The stiffness actuator.
    pub stiffness: ActuatorState,
    /// The last affine step map (linear spring, held inputs), reused while its key holds.
    affine: Option<AffineStep>,
}

/// The joint's equations with what depends only on the inputs computed once per step: the
/// spring's torque coefficient and `1/I`. This is what [`JointPlant::step`] integrates; it is the
/// same function as `JointParams`' [`Dynamics`] impl, rearranged.
struct Prepared<'a, S> {
    spring: &'a S,
    inv_inertia: f64,
    damping: f64,
}

#[derive(Clone, Copy)]
struct PreparedInput {
    r: f64,
    c: f64,
    tau: f64,
}

impl<S: Spring> Dynamics for Prepared<'_, S> {
    type State = Vector2<f64>;
    type Input = PreparedInput;
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &Vector2<f64>, u: &PreparedInput) -> Vector2<f64> {
        let tau_e = self.spring.torque_with(x[0] - u.r, u.c);
        Vector2::new(
            x[1],
            (u.tau - tau_e - self.damping * x[1]) * self.inv_inertia,
        )
    }
}

/// One RK4 step of a *linear* system `ẋ = Ax + b` is an affine map `x ↦ Φx + γ` (Φ the
/// fourth-order Taylor polynomial of `e^{Ah}`). With a linear spring and held inputs the map is
/// computed once (from three RK4 steps: `γ = RK4(0)`, `Φe_j = RK4(e_j) − γ`) and then applied
/// with four multiplies: the same RK4 step, without re-evaluating its four stages every time.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AffineStep {
    /// `(h, c, r, τ_ext)` the map was built for.
    key: [f64; 4],
    phi: [[f64; 2]; 2],
    gamma: [f64; 2],
}

impl<S: Spring> JointPlant<S> {
    /// At rest at `q = r = equilibrium_rad`, stiffness input `stiffness_input`, time 0.
    pub fn at_rest(
        params: JointParams<S>,
        equilibrium_actuation: Actuation,
        stiffness_actuation: Actuation,
        equilibrium_rad: f64,
        stiffness_input: f64,
    ) -> Self {
        let u = params.spring.input_range().clamp(stiffness_input);
        Self {
            params,
            equilibrium_actuation,
            stiffness_actuation,
            t_secs: 0.0,
            x: Vector2::new(equilibrium_rad, 0.0),
            equilibrium: ActuatorState::at_rest(equilibrium_rad),
            stiffness: ActuatorState::at_rest(u),
            affine: None,
        }
    }

    /// Link angle `q` (rad).
    pub fn q_rad(&self) -> f64 {
        self.x[0]
    }
    /// Link velocity `q̇` (rad/s).
    pub fn qd_rad_per_sec(&self) -> f64 {
        self.x[1]
    }
    /// Deflection `q − r` (rad).
    pub fn deflection_rad(&self) -> f64 {
        self.x[0] - self.equilibrium.value
    }
    /// Current stiffness `∂τ_e/∂q` at the current deflection (N m/rad).
    pub fn stiffness_nm_per_rad(&self) -> f64 {
        self.params
            .spring
            .stiffness(self.deflection_rad(), self.stiffness.value)
    }
    /// Mechanical energy `½ I q̇² + U(q − r, u)` (J).
    pub fn energy_j(&self) -> f64 {
        0.5 * self.params.inertia_kg_m2 * self.x[1] * self.x[1]
            + self
                .params
                .spring
                .energy(self.deflection_rad(), self.stiffness.value)
    }

    /// The measured state at `stamp_ns`: shaft, motors (`m1,2 = r ± d`, with `d = 0` for a
    /// spring set by stiffness), no currents, the stiffness at the current deflection.
    pub fn measure(&self, stamp_ns: u64) -> JointState {
        let r = self.equilibrium.value;
        let d = self.params.spring.preset_rad(self.stiffness.value);
        JointState {
            stamp_ns,
            shaft_rad: self.x[0],
            shaft_rad_per_sec: self.x[1],
            motor_1_rad: r + d,
            motor_2_rad: r - d,
            currents_a: [0.0; 2],
            stiffness_nm_per_rad: self.stiffness_nm_per_rad(),
        }
    }

    /// Apply the instantaneous part of `impact` (an impulse: `q̇ += J/I`; a release:
    /// `q = r + q0`, `q̇ = 0`).
    pub fn apply_jump(&mut self, impact: &Impact) {
        match impact.kind {
            DisturbanceKind::Impulse { impulse_nms } => {
                self.x[1] += impulse_nms / self.params.inertia_kg_m2;
            }
            DisturbanceKind::Release { deflection_rad } => {
                self.x[0] = self.equilibrium.value + deflection_rad;
                self.x[1] = 0.0;
            }
            DisturbanceKind::None | DisturbanceKind::Pulse { .. } => {}
        }
    }

    /// Integrate from the current time to `t_end_secs` in steps of at most `max_step_secs`,
    /// splitting steps where `impact` starts or ends and applying its jumps there. Commands hold
    /// (zero-order) over the whole interval.
    pub fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        target: &JointTarget,
        impact: &Impact,
    ) {
        impact.for_each_substep(self.t_secs, t_end_secs, max_step_secs, |t0, t1, jump| {
            if jump {
                self.apply_jump(impact);
            }
            self.step(t1 - t0, target, impact.torque_nm(0, t0));
            self.t_secs = t1;
        });
    }

    /// Advance by `h_secs` with RK4, the actuators following `target`, under a constant external
    /// torque.
    #[inline]
    pub fn step(&mut self, h_secs: f64, target: &JointTarget, external_torque_nm: f64) {
        let spring = &self.params.spring;
        let range = spring.input_range();
        let r =
            self.equilibrium
                .advance(&self.equilibrium_actuation, target.equilibrium_rad, h_secs);
        let u = self.stiffness.advance(
            &self.stiffness_actuation,
            range.clamp(target.stiffness_input),
            h_secs,
        );
        // The torque coefficient once per distinct input sample (a held input: once).
        let c0 = spring.torque_coefficient(range.clamp(u[0]));
        let c1 = if u[1] == u[0] {
            c0
        } else {
            spring.torque_coefficient(range.clamp(u[1]))
        };
        let c2 = if u[2] == u[1] {
            c1
        } else {
            spring.torque_coefficient(range.clamp(u[2]))
        };
        let sys = Prepared {
            spring,
            inv_inertia: 1.0 / self.params.inertia_kg_m2,
            damping: self.params.damping_nm_s_per_rad,
        };
        let input = |r: f64, c: f64| PreparedInput {
            r,
            c,
            tau: external_torque_nm,
        };
        let inputs = [input(r[0], c0), input(r[1], c1), input(r[2], c2)];
        let held = r[0] == r[1] && r[1] == r[2] && c0 == c1 && c1 == c2;
        self.x = if held && spring.is_linear() {
            let key = [h_secs, c0, r[0], external_torque_nm];
            let map = match self.affine {
                Some(a) if a.key == key => a,
                _ => {
                    let t = self.t_secs;
                    let g = rk4_step(&sys, t, &Vector2::zeros(), h_secs, &inputs);
                    let p0 = rk4_step(&sys, t, &Vector2::new(1.0, 0.0), h_secs, &inputs) - g;
                    let p1 = rk4_step(&sys, t, &Vector2::new(0.0, 1.0), h_secs, &inputs) - g;
                    let a = AffineStep {
                        key,
                        phi: [[p0[0], p1[0]], [p0[1], p1[1]]],
                        gamma: [g[0], g[1]],
                    };
                    self.affine = Some(a);
                    a
                }
            };
            let (x0, x1) = (self.x[0], self.x[1]);
            Vector2::new(
                map.phi[0][0] * x0 + map.phi[0][1] * x1 + map.gamma[0],
                map.phi[1][0] * x0 + map.phi[1][1] * x1 + map.gamma[1],
            )
        } else {
            rk4_step(&sys, self.t_secs, &self.x, h_secs, &inputs)
        };
        self.t_secs += h_secs;
    }

    /// Like [`step`](Self::step) with instantaneous actuation (the actuator states are set to the
    /// target, whatever the configured actuation), but stopping just past
    /// the first instant `mode(q, q̇)` changes ([`crate::integrate::rk4_step_located`]). Returns
    /// the time taken (s) and whether a mode change ended it.
    pub fn step_located<M: PartialEq>(
        &mut self,
        h_secs: f64,
        target: &JointTarget,
        external_torque_nm: f64,
        mode: impl Fn(&Vector2<f64>) -> M,
    ) -> (f64, bool) {
        let range = self.params.spring.input_range();
        let u = range.clamp(target.stiffness_input);
        self.equilibrium = ActuatorState::at_rest(target.equilibrium_rad);
        self.stiffness = ActuatorState::at_rest(u);
        let input = JointInput {
            equilibrium_rad: target.equilibrium_rad,
            stiffness_input: u,
            external_torque_nm,
        };
        let Located {
            state,
            taken_secs,
            event,
        } = rk4_step_located(&self.params, self.t_secs, &self.x, h_secs, &input, mode);
        self.x = state;
        self.t_secs += taken_secs;
        (taken_secs, event)
    }
}

impl JointPlant<LinearSpring> {
    /// The start of D3.2.2 §2.4.1's damping experiment: [`JointParams::PAPER_2_4_1`] at rest
    /// at `q = r = 0` with `k = k_min`, both actuators instant.
    pub fn paper_2_4_1() -> Self {
        let params = JointParams::PAPER_2_4_1;
        let k_min = params.spring.k_min_nm_per_rad;
        Self::at_rest(params, Actuation::INSTANT, Actuation::INSTANT, 0.0, k_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_inertia_is_0_00326() {
        assert!((JointParams::PAPER_2_4_1.inertia_kg_m2 - 0.00326).abs() < 1e-15);
    }

    #[test]
    fn free_response_matches_the_damped_oscillator_closed_form() {
        // q(t) = q0 e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t) for a release from rest.
        let p = JointParams::PAPER_2_4_1;
        let k = 0.3;
        let mut plant = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, 0.0, k);
        plant.x[0] = 0.5;
        let target = JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: k,
        };
        for _ in 0..2000 {
            plant.step(1e-3, &target, 0.0);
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
        let mut plant = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, 0.0, 1.0);
        plant.x[1] = 3.0;
        let target = JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: 1.0,
        };
        let e0 = plant.energy_j();
        let mut dissipated = 0.0;
        let h = 1e-4;
        for _ in 0..10_000 {
            let v0 = plant.qd_rad_per_sec();
            plant.step(h, &target, 0.0);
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
            let mut plant =
                JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, 0.1, inputs[0]);
            plant.x[1] = 5.0;
            let mut x = plant.x;
            for k in 0..1000 {
                let u = inputs[(k / 50) % 2];
                let target = JointTarget {
                    equilibrium_rad: 0.1,
                    stiffness_input: u,
                };
                plant.step(1e-3, &target, 0.02);
                let i = JointInput {
                    equilibrium_rad: 0.1,
                    stiffness_input: u,
                    external_torque_nm: 0.02,
                };
                x = rk4_step(&p, 0.0, &x, 1e-3, &[i, i, i]);
                assert!(
                    (plant.x - x).amax() < 1e-10 * x.amax().max(1.0),
                    "{spring:?} step {k}: {} vs {}",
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
