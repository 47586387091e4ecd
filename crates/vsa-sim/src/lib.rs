//! `vsa-sim`: simulated VSA plants that implement [`vsa_core::hal::Actuator`] and
//! [`vsa_core::hal::Clock`], so the experiment runner drives them exactly as it drives real cubes.
//!
//! - [`Sim::joint`]: the 1-DoF compliant joint ([`vsa_core::model::joint::JointPlant`]).
//! - [`Sim::arm`]: an N-link planar arm ([`vsa_core::model::arm::ArmPlant`]).
//!
//! Properties:
//! - **Deterministic, stepped clock.** Time starts at 0 and moves only in
//!   [`Clock::wait_until_ns`], which integrates the plant (RK4, steps of at most
//!   [`SimConfig::dt_secs`], split at the impact's start and end) up to the deadline. Nothing reads
//!   the wall clock; the same inputs give the same bits.
//! - **Impact injection**: one [`Impact`] (impulse, torque pulse or release) at a given time.
//! - **Encoder quantization** (optional): positions are reported on a grid of
//!   `counts_per_turn`; the velocity is then the backward difference of quantized shaft positions
//!   between reads, as a real cube (which measures no velocity) would give it.
//! - **Limits**: commands outside [`JointLimits`] are refused with [`ErrorKind::Limit`] and
//!   change nothing. While disabled the actuators hold where they are.

use thiserror::Error;
use vsa_core::ConfigError;
use vsa_core::disturbance::Impact;
use vsa_core::hal::{
    self, Actuator, Clock, ErrorKind, Interval, JointCommand, JointLimits, JointState,
};
use vsa_core::model::arm::ArmPlant;
use vsa_core::model::joint::{CommandError, JointPlant, JointTarget, target_for};
use vsa_core::model::spring::Spring;

pub mod qbmove;

/// The qbmove's motor range: ±15000 wire ticks at resolution 1 (`15000·π/16384 = 2.876` rad).
pub const QBMOVE_MOTOR_LIMIT_RAD: f64 = 15000.0 * core::f64::consts::PI / 16384.0;

/// How the simulator integrates and measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Largest integration step (s); checked against the RK4 stability bound.
    pub dt_secs: f64,
    /// Encoder resolution (counts per turn) for reported positions; `None` for exact values.
    pub counts_per_turn: Option<u32>,
    /// Largest deflection the stability check assumes (rad): a qbmove spring stiffens with
    /// deflection, so the fastest natural frequency depends on it.
    pub max_deflection_rad: f64,
    /// Motor angle range (rad), for both motors and the equilibrium.
    pub motor_range_rad: Interval,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt_secs: 1e-3,
            counts_per_turn: None,
            max_deflection_rad: 0.5,
            motor_range_rad: Interval::new(-QBMOVE_MOTOR_LIMIT_RAD, QBMOVE_MOTOR_LIMIT_RAD),
        }
    }
}

/// Errors of the simulated plant.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A command outside the joint's limits; nothing was applied.
    #[error("joint {joint}: {source}")]
    Limit {
        /// Joint index.
        joint: usize,
        /// Which field, value and range.
        source: ConfigError,
    },
    /// The plant's model cannot take this command.
    #[error("joint {joint}: {command} commands are not supported by this plant's spring model")]
    Unsupported {
        /// Joint index.
        joint: usize,
        /// The command's name.
        command: &'static str,
    },
    /// The slice passed had the wrong length.
    #[error("expected {expected} joints, got {got}")]
    WrongLength {
        /// [`Actuator::joints`].
        expected: usize,
        /// What was passed.
        got: usize,
    },
    /// The state stopped being finite (the step is too large, or the model blew up).
    #[error("the simulated state diverged (non-finite) at t = {t_secs} s")]
    Diverged {
        /// When it was noticed (s).
        t_secs: f64,
    },
    /// A configuration value out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

impl hal::Error for SimError {
    fn kind(&self) -> ErrorKind {
        match self {
            SimError::Limit { .. } | SimError::Config(_) => ErrorKind::Limit,
            SimError::Unsupported { .. } | SimError::WrongLength { .. } => ErrorKind::Unsupported,
            SimError::Diverged { .. } => ErrorKind::Diverged,
        }
    }
}

/// What the simulator needs from a plant (implemented for the joint and the arm).
pub trait Plant {
    /// The spring type.
    type Spring: Spring;
    /// Number of joints.
    fn joints(&self) -> usize;
    /// Joint `i`'s spring.
    fn spring(&self, i: usize) -> &Self::Spring;
    /// Simulated time (s).
    fn t_secs(&self) -> f64;
    /// Integrate to `t_end_secs` (see `JointPlant::advance_to`).
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget],
        impact: &Impact,
    );
    /// Measured states (exact).
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]);
    /// The actuators' current values as targets (what "hold" means).
    fn current_targets(&self, out: &mut [JointTarget]);
    /// Whether the state is finite.
    fn is_finite(&self) -> bool;
    /// Time the stiffness actuation needs from minimum to maximum (s).
    fn stiffness_change_time_secs(&self, i: usize) -> f64;
    /// The fastest natural frequency the stability check must assume (rad/s).
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64;
}

impl<S: Spring> Plant for JointPlant<S> {
    type Spring = S;
    fn joints(&self) -> usize {
        1
    }
    fn spring(&self, _i: usize) -> &S {
        &self.params.spring
    }
    fn t_secs(&self) -> f64 {
        self.t_secs
    }
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget],
        impact: &Impact,
    ) {
        JointPlant::advance_to(self, t_end_secs, max_step_secs, &targets[0], impact);
    }
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        out[0] = JointPlant::measure(self, stamp_ns);
    }
    fn current_targets(&self, out: &mut [JointTarget]) {
        out[0] = JointTarget {
            equilibrium_rad: self.equilibrium.value,
            stiffness_input: self.stiffness.value,
        };
    }
    fn is_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite())
    }
    fn stiffness_change_time_secs(&self, _i: usize) -> f64 {
        self.stiffness_actuation
            .transition_secs(self.params.spring.input_range().width())
    }
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64 {
        self.params.max_natural_frequency(max_deflection_rad)
    }
}

impl<const N: usize, S: Spring> Plant for ArmPlant<N, S> {
    type Spring = S;
    fn joints(&self) -> usize {
        N
    }
    fn spring(&self, i: usize) -> &S {
        &self.arm.springs[i]
    }
    fn t_secs(&self) -> f64 {
        self.t_secs
    }
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget],
        impact: &Impact,
    ) {
        let mut t = [JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: 0.0,
        }; N];
        t.copy_from_slice(&targets[..N]);
        ArmPlant::advance_to(self, t_end_secs, max_step_secs, &t, impact);
    }
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        ArmPlant::measure(self, stamp_ns, out);
    }
    fn current_targets(&self, out: &mut [JointTarget]) {
        for (i, o) in out.iter_mut().enumerate().take(N) {
            *o = JointTarget {
                equilibrium_rad: self.equilibrium[i].value,
                stiffness_input: self.stiffness[i].value,
            };
        }
    }
    fn is_finite(&self) -> bool {
        vsa_core::integrate::OdeState::is_finite(&self.x)
    }
    fn stiffness_change_time_secs(&self, i: usize) -> f64 {
        self.stiffness_actuation
            .transition_secs(self.arm.springs[i].input_range().width())
    }
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64 {
        self.arm
            .max_natural_frequency(&self.x.q, max_deflection_rad)
    }
}

/// A simulated plant behind [`Actuator`] + [`Clock`]. See the [crate docs](crate).
#[derive(Clone, Debug)]
pub struct Sim<P> {
    plant: P,
    config: SimConfig,
    impact: Impact,
    now_ns: u64,
    enabled: bool,
    targets: Vec<JointTarget>,
    /// Scratch for the targets of a command being checked (no allocation per tick).
    pending: Vec<JointTarget>,
    /// Each joint's limits, computed once (the plant's model does not change).
    limits: Vec<JointLimits>,
    last_read: Vec<Option<(u64, f64)>>,
    diverged: Option<f64>,
}

impl<S: Spring> Sim<JointPlant<S>> {
    /// A simulated 1-DoF joint.
    pub fn joint(
        plant: JointPlant<S>,
        config: SimConfig,
        impact: Impact,
    ) -> Result<Self, SimError> {
        Self::new(plant, config, impact)
    }
}

impl<const N: usize, S: Spring> Sim<ArmPlant<N, S>> {
    /// A simulated N-link arm.
    pub fn arm(plant: ArmPlant<N, S>, config: SimConfig, impact: Impact) -> Result<Self, SimError> {
        Self::new(plant, config, impact)
    }
}

impl<P: Plant> Sim<P> {
    /// A simulator over any [`Plant`]; checks the step against the RK4 stability bound and the
    /// impact's fields.
    pub fn new(plant: P, config: SimConfig, impact: Impact) -> Result<Self, SimError> {
        vsa_core::integrate::check_step(
            "dt_secs",
            config.dt_secs,
            plant.max_natural_frequency(config.max_deflection_rad),
        )?;
        vsa_core::error::non_negative("max_deflection_rad", config.max_deflection_rad)?;
        if let Some(c) = config.counts_per_turn {
            vsa_core::error::positive("counts_per_turn", f64::from(c))?;
        }
        impact.validate(plant.joints())?;
        let n = plant.joints();
        let mut targets = vec![
            JointTarget {
                equilibrium_rad: 0.0,
                stiffness_input: 0.0
            };
            n
        ];
        plant.current_targets(&mut targets);
        let limits = (0..n).map(|j| joint_limits(&plant, &config, j)).collect();
        Ok(Self {
            plant,
            config,
            impact,
            now_ns: 0,
            enabled: false,
            pending: targets.clone(),
            targets,
            limits,
            last_read: vec![None; n],
            diverged: None,
        })
    }

    /// The plant (for inspection: energy, exact state).
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The configured impact.
    pub fn impact(&self) -> &Impact {
        &self.impact
    }

    /// Whether the motors are on.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    fn quantize(&self, x: f64) -> f64 {
        match self.config.counts_per_turn {
            None => x,
            Some(c) => {
                let res = core::f64::consts::TAU / f64::from(c);
                libm::round(x / res) * res
            }
        }
    }

    fn check_len(&self, got: usize) -> Result<(), SimError> {
        let expected = self.plant.joints();
        if got == expected {
            Ok(())
        } else {
            Err(SimError::WrongLength { expected, got })
        }
    }
}

impl<P: Plant> Actuator for Sim<P> {
    type Error = SimError;

    fn joints(&self) -> usize {
        self.plant.joints()
    }

    fn limits(&self, joint: usize) -> JointLimits {
        self.limits[joint]
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), SimError> {
        if !on {
            // Motors off: the actuators hold where they are.
            self.plant.current_targets(&mut self.targets);
        }
        self.enabled = on;
        Ok(())
    }

    fn read(&mut self, out: &mut [JointState]) -> Result<(), SimError> {
        self.check_len(out.len())?;
        if let Some(t_secs) = self.diverged {
            return Err(SimError::Diverged { t_secs });
        }
        self.plant.measure(self.now_ns, out);
        if self.config.counts_per_turn.is_some() {
            for (i, s) in out.iter_mut().enumerate() {
                s.shaft_rad = self.quantize(s.shaft_rad);
                s.motor_1_rad = self.quantize(s.motor_1_rad);
                s.motor_2_rad = self.quantize(s.motor_2_rad);
                s.shaft_rad_per_sec = match self.last_read[i] {
                    Some((t0, q0)) if self.now_ns > t0 => {
                        (s.shaft_rad - q0) / ((self.now_ns - t0) as f64 * 1e-9)
                    }
                    Some((_, _)) | None => 0.0,
                };
                self.last_read[i] = Some((self.now_ns, s.shaft_rad));
            }
        }
        Ok(())
    }

    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), SimError> {
        self.check_len(cmds.len())?;
        // Check every command before applying any.
        for (joint, cmd) in cmds.iter().enumerate() {
            let limits = &self.limits[joint];
            if let JointCommand::Motors {
                motor_1_rad,
                motor_2_rad,
            } = *cmd
            {
                check_in(joint, "motor_1_rad", motor_1_rad, limits.motor_rad)?;
                check_in(joint, "motor_2_rad", motor_2_rad, limits.motor_rad)?;
            }
            check_in(
                joint,
                "equilibrium_rad",
                cmd.equilibrium_rad(),
                limits.equilibrium_rad,
            )?;
            self.pending[joint] =
                target_for(self.plant.spring(joint), cmd).map_err(|e| match e {
                    CommandError::Unsupported { command } => {
                        SimError::Unsupported { joint, command }
                    }
                    CommandError::OutOfRange(source) => SimError::Limit { joint, source },
                })?;
        }
        if self.enabled {
            std::mem::swap(&mut self.targets, &mut self.pending);
        }
        Ok(())
    }
}

/// The limits of joint `joint` of `plant` under `config`.
fn joint_limits<P: Plant>(plant: &P, config: &SimConfig, joint: usize) -> JointLimits {
    let s = plant.spring(joint);
    let m = config.motor_range_rad;
    let preset_max = s.preset_rad(s.input_range().max);
    JointLimits {
        motor_rad: m,
        equilibrium_rad: Interval::new(m.min + preset_max, m.max - preset_max),
        preset_rad: Interval::new(s.preset_rad(s.input_range().min), preset_max),
        stiffness_nm_per_rad: s.stiffness_range(),
        stiffness_change_time_secs: plant.stiffness_change_time_secs(joint),
    }
}

/// `Ok` if `value` is in `range`, else a limit error naming the joint, field, value and range.
fn check_in(
    joint: usize,
    field: &'static str,
    value: f64,
    range: Interval,
) -> Result<(), SimError> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(SimError::Limit {
            joint,
            source: ConfigError::new(
                field,
                value,
                vsa_core::error::Allowed::Range {
                    min: range.min,
                    max: range.max,
                },
            ),
        })
    }
}

impl<P: Plant> Clock for Sim<P> {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        if deadline_ns <= self.now_ns || self.diverged.is_some() {
            return;
        }
        self.plant.advance_to(
            deadline_ns as f64 * 1e-9,
            self.config.dt_secs,
            &self.targets,
            &self.impact,
        );
        self.now_ns = deadline_ns;
        if !self.plant.is_finite() {
            self.diverged = Some(self.plant.t_secs());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::closed_loop::{RunConfig, run_joint};
    use vsa_core::control::JointController;
    use vsa_core::control::damping::DampingLaw;
    use vsa_core::hal::Error as _;
    use vsa_core::model::actuation::Actuation;
    use vsa_core::model::joint::JointParams;
    use vsa_core::model::spring::{LinearSpring, QbmoveSpring};

    fn paper_sim() -> Sim<JointPlant<LinearSpring>> {
        let plant = JointPlant::paper_2_4_1();
        Sim::joint(plant, SimConfig::default(), Impact::PAPER_IMPULSE).expect("valid")
    }

    #[test]
    fn driving_the_sim_through_the_traits_equals_the_core_closed_loop() {
        // The same law on the same plant, once through Actuator + Clock, once in core.
        let mut sim = paper_sim();
        let mut law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        sim.set_enabled(true).expect("on");
        let mut st = [JointState::default()];
        for k in 0..5000u64 {
            sim.wait_until_ns(k * 1_000_000);
            sim.read(&mut st).expect("read");
            let cmd = law.step(k * 1_000_000, &st[0]);
            sim.command(&[cmd]).expect("command");
        }
        sim.wait_until_ns(5_000_000_000);
        let mut plant = JointPlant::paper_2_4_1();
        let mut law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        run_joint(&mut plant, &mut law, &RunConfig::PAPER_2_4_1, |_, _| {}).expect("run");
        assert_eq!(sim.plant().x, plant.x);
    }

    #[test]
    fn out_of_range_commands_are_refused_and_change_nothing() {
        let mut sim = paper_sim();
        sim.set_enabled(true).expect("on");
        let bad = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 5.0,
        };
        let e = sim.command(&[bad]).expect_err("k above range");
        assert_eq!(e.kind(), ErrorKind::Limit);
        assert!(e.to_string().contains("stiffness_nm_per_rad = 5"), "{e}");
        let far = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 4.0,
            stiffness_nm_per_rad: 0.5,
        };
        assert_eq!(sim.command(&[far]).expect_err("r").kind(), ErrorKind::Limit);
        let motors = JointCommand::Motors {
            motor_1_rad: 0.1,
            motor_2_rad: 0.0,
        };
        assert_eq!(
            sim.command(&[motors]).expect_err("linear").kind(),
            ErrorKind::Unsupported
        );
        assert!(sim.command(&[bad, bad]).is_err());
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert_eq!(st[0].stiffness_nm_per_rad, 0.3);
    }

    #[test]
    fn qbmove_plant_takes_presets_and_reports_motors() {
        let spring = QbmoveSpring::PAPER_EQ_87;
        let params = JointParams::new(0.00326, 0.01, spring).expect("valid");
        let plant = JointPlant::at_rest(params, Actuation::INSTANT, Actuation::INSTANT, 0.0, 0.0);
        let mut sim = Sim::joint(plant, SimConfig::default(), Impact::NONE).expect("valid");
        sim.set_enabled(true).expect("on");
        sim.command(&[JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.2,
            preset_rad: 0.3,
        }])
        .expect("in range");
        sim.wait_until_ns(3_000_000_000);
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert!((st[0].motor_1_rad - 0.5).abs() < 1e-12 && (st[0].motor_2_rad + 0.1).abs() < 1e-12);
        assert!(
            (st[0].shaft_rad - 0.2).abs() < 1e-3,
            "settles at the equilibrium"
        );
        let too_much = JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.0,
            preset_rad: 0.9,
        };
        assert_eq!(
            sim.command(&[too_much]).expect_err("preset").kind(),
            ErrorKind::Limit
        );
    }

    #[test]
    fn quantized_encoder_reports_grid_positions_and_differenced_velocity() {
        let plant = JointPlant::paper_2_4_1();
        let cfg = SimConfig {
            counts_per_turn: Some(4096),
            ..SimConfig::default()
        };
        let mut sim = Sim::joint(plant, cfg, Impact::PAPER_IMPULSE).expect("valid");
        let res = core::f64::consts::TAU / 4096.0;
        let mut st = [JointState::default()];
        let mut prev = 0.0;
        for k in 0..400u64 {
            sim.wait_until_ns(k * 1_000_000);
            sim.read(&mut st).expect("read");
            let counts = st[0].shaft_rad / res;
            assert!((counts - libm::round(counts)).abs() < 1e-9);
            if k > 0 {
                assert!((st[0].shaft_rad_per_sec - (st[0].shaft_rad - prev) / 1e-3).abs() < 1e-6);
            }
            prev = st[0].shaft_rad;
        }
    }

    #[test]
    fn a_too_coarse_step_is_refused_and_divergence_is_reported() {
        let plant = JointPlant::paper_2_4_1();
        let cfg = SimConfig {
            dt_secs: 0.2,
            ..SimConfig::default()
        };
        let e = Sim::joint(plant, cfg, Impact::NONE).expect_err("unstable");
        assert!(e.to_string().contains("dt_secs = 0.2"), "{e}");
        // A qbmove spring released far beyond the checked deflection stiffens past the bound.
        let params = JointParams::new(0.00326, 0.0, QbmoveSpring::PAPER_EQ_87).expect("valid");
        let plant = JointPlant::at_rest(params, Actuation::INSTANT, Actuation::INSTANT, 0.0, 0.575);
        let release = Impact {
            at_secs: 0.0,
            joint: 0,
            kind: vsa_core::disturbance::DisturbanceKind::Release {
                deflection_rad: 2.0,
            },
        };
        let mut sim = Sim::joint(plant, SimConfig::default(), release).expect("valid");
        sim.wait_until_ns(1_000_000_000);
        let mut st = [JointState::default()];
        let e = sim.read(&mut st).expect_err("diverged");
        assert_eq!(e.kind(), ErrorKind::Diverged);
    }

    #[test]
    fn a_two_link_arm_through_the_traits_is_damped_by_the_per_joint_law() {
        use vsa_core::model::arm::{Link, PlanarArm};
        let arm = PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
            [0.01; 2],
            [LinearSpring::PAPER_2_4_1; 2],
            0.0,
        )
        .expect("valid");
        let plant = ArmPlant::at_rest(
            arm,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0; 2],
            [0.3; 2],
        );
        let impact = Impact {
            at_secs: 0.1,
            joint: 1,
            kind: vsa_core::disturbance::DisturbanceKind::Impulse { impulse_nms: 0.05 },
        };
        let run = |switching: bool| {
            let mut sim = Sim::arm(plant, SimConfig::default(), impact).expect("valid");
            assert_eq!(sim.joints(), 2);
            let mut laws = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid"); 2];
            sim.set_enabled(true).expect("on");
            let mut st = [JointState::default(); 2];
            let mut last_out = 0.0;
            let mut peak: f64 = 0.0;
            for k in 0..6000u64 {
                sim.wait_until_ns(k * 1_000_000);
                sim.read(&mut st).expect("read");
                let e = st[0].shaft_rad.abs().max(st[1].shaft_rad.abs());
                peak = peak.max(e);
                if e > 0.05 {
                    last_out = k as f64 * 1e-3;
                }
                let mut cmds = [JointCommand::EquilibriumStiffness {
                    equilibrium_rad: 0.0,
                    stiffness_nm_per_rad: 1.0,
                }; 2];
                if switching {
                    for i in 0..2 {
                        cmds[i] = laws[i].step(k * 1_000_000, &st[i]);
                    }
                }
                sim.command(&cmds).expect("command");
            }
            (last_out, peak)
        };
        let (sw, peak) = run(true);
        let (stiff, _) = run(false);
        assert!(peak > 0.2, "the impact moved the arm: {peak}");
        assert!(
            sw < stiff,
            "switching settles at {sw} s, stiff at {stiff} s"
        );
        assert!(sw < 3.0, "{sw}");
    }

    #[test]
    fn disabled_motors_hold_their_position() {
        let mut sim = paper_sim();
        let cmd = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.5,
            stiffness_nm_per_rad: 1.0,
        };
        sim.command(&[cmd]).expect("accepted");
        sim.wait_until_ns(100_000_000);
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert_eq!(st[0].equilibrium_rad(), 0.0);
        assert_eq!(st[0].stiffness_nm_per_rad, 0.3);
    }
}
