//! A plant behind the hardware traits: [`PlantDevice`] implements [`Actuator`], [`Clock`] and
//! [`Reset`] over any [`Plant`] (the one plant type, [`VsaPlant`], implements it), `no_std` and
//! allocation-free, so the firmware, the simulator (vsa-sim wraps it with encoder quantization)
//! and the tests run the same loop ([`crate::run`]) on it as on real cubes.
//!
//! - **Stepped clock.** Time starts at 0 and moves only in [`Clock::wait_until_ns`], which
//!   integrates the plant (RK4, steps of at most [`DeviceConfig::dt_secs`], split at the
//!   impact's start and end) up to the deadline. Nothing reads a wall clock: the same inputs
//!   give the same bits, on a host and on a microcontroller.
//! - **One impact** (impulse, torque pulse or release) at a given time.
//! - **Limits**: commands outside [`JointLimits`] are refused with [`ErrorKind::Limit`] and
//!   change nothing; every command of a call is checked before any is applied. While disabled
//!   the actuators hold where they are.
//! - **Reset** restores the state the device was built with, exactly (trials, ILC).

use core::fmt;

use crate::ConfigError;
use crate::disturbance::Impact;
use crate::error::{Allowed, non_negative};
use crate::hal::{
    self, Actuator, Clock, ErrorKind, Interval, JointCommand, JointLimits, JointState, Reset,
};
use crate::integrate::check_step;
use crate::model::joint::{CommandError, JointTarget, target_for};
use crate::model::links::LinkDynamics;
use crate::model::plant::VsaPlant;
use crate::model::spring::Spring;
use crate::model::torque::StateTorque;

/// The qbmove's motor range: ±15000 wire ticks at resolution 1 (`15000·π/16384 = 2.876` rad).
pub const QBMOVE_MOTOR_LIMIT_RAD: f64 = 15000.0 * core::f64::consts::PI / 16384.0;

/// What a [`PlantDevice`] needs from a plant of `N` joints.
pub trait Plant<const N: usize> {
    /// The spring type.
    type Spring: Spring;
    /// Joint `i`'s spring.
    fn spring(&self, i: usize) -> &Self::Spring;
    /// Simulated time (s).
    fn t_secs(&self) -> f64;
    /// Integrate to `t_end_secs` under held targets, with `impact`
    /// ([`VsaPlant::advance_to`]).
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget; N],
        impact: &Impact,
    );
    /// Measured states (exact) into `out`.
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]);
    /// The actuators' current values as targets (what "hold" means).
    fn current_targets(&self) -> [JointTarget; N];
    /// Whether the state is finite.
    fn is_finite(&self) -> bool;
    /// Time joint `i`'s stiffness actuation needs from minimum to maximum (s).
    fn stiffness_change_time_secs(&self, i: usize) -> f64;
    /// The fastest natural frequency the stability check must assume (rad/s).
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64;
}

impl<L: LinkDynamics<N>, H: StateTorque<N>, const N: usize> Plant<N> for VsaPlant<L, N, H> {
    type Spring = L::Spring;
    fn spring(&self, i: usize) -> &L::Spring {
        self.links.spring(i)
    }
    fn t_secs(&self) -> f64 {
        self.t_secs
    }
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget; N],
        impact: &Impact,
    ) {
        VsaPlant::advance_to(self, t_end_secs, max_step_secs, targets, impact);
    }
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        VsaPlant::measure(self, stamp_ns, out);
    }
    fn current_targets(&self) -> [JointTarget; N] {
        VsaPlant::current_targets(self)
    }
    fn is_finite(&self) -> bool {
        VsaPlant::is_finite(self)
    }
    fn stiffness_change_time_secs(&self, i: usize) -> f64 {
        VsaPlant::stiffness_change_time_secs(self, i)
    }
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64 {
        self.links
            .max_natural_frequency(&self.x.q, max_deflection_rad)
    }
}

/// How a [`PlantDevice`] integrates and what it allows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceConfig {
    /// Largest integration step (s); checked against the RK4 stability bound. Default 1 ms.
    pub dt_secs: f64,
    /// Largest deflection the stability check assumes (rad): a qbmove spring stiffens with
    /// deflection, so the fastest natural frequency depends on it. Default 0.5 rad.
    pub max_deflection_rad: f64,
    /// Motor angle range (rad), for both motors and the equilibrium. Default the qbmove's
    /// ±2.876 rad.
    pub motor_range_rad: Interval,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        Self {
            dt_secs: 1e-3,
            max_deflection_rad: 0.5,
            motor_range_rad: Interval::new(-QBMOVE_MOTOR_LIMIT_RAD, QBMOVE_MOTOR_LIMIT_RAD),
        }
    }
}

/// Errors of a simulated plant.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A command outside the joint's limits; nothing was applied.
    Limit {
        /// Joint index.
        joint: usize,
        /// Which field, value and range.
        source: ConfigError,
    },
    /// The plant's model cannot take this command.
    Unsupported {
        /// Joint index.
        joint: usize,
        /// The command's name.
        command: &'static str,
    },
    /// The slice passed had the wrong length.
    WrongLength {
        /// [`Actuator::joints`].
        expected: usize,
        /// What was passed.
        got: usize,
    },
    /// The state stopped being finite (the step is too large, or the model blew up).
    Diverged {
        /// When it was noticed (s).
        t_secs: f64,
    },
    /// A configuration value out of range.
    Config(ConfigError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Limit { joint, source } => write!(f, "joint {joint}: {source}"),
            SimError::Unsupported { joint, command } => write!(
                f,
                "joint {joint}: {command} commands are not supported by this plant's spring model"
            ),
            SimError::WrongLength { expected, got } => {
                write!(f, "expected {expected} joints, got {got}")
            }
            SimError::Diverged { t_secs } => write!(
                f,
                "the simulated state diverged (non-finite) at t = {t_secs} s"
            ),
            SimError::Config(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for SimError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            SimError::Limit { source, .. } | SimError::Config(source) => Some(source),
            _ => None,
        }
    }
}

impl From<ConfigError> for SimError {
    fn from(e: ConfigError) -> Self {
        SimError::Config(e)
    }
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

/// A plant behind [`Actuator`] + [`Clock`] + [`Reset`]. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct PlantDevice<P, const N: usize> {
    plant: P,
    initial: P,
    config: DeviceConfig,
    impact: Impact,
    now_ns: u64,
    enabled: bool,
    targets: [JointTarget; N],
    limits: [JointLimits; N],
    diverged: Option<f64>,
}

impl<P: Plant<N> + Clone, const N: usize> PlantDevice<P, N> {
    /// A device over `plant`; checks the step against the RK4 stability bound and the impact's
    /// fields. The plant as given is what [`Reset::reset`] restores.
    pub fn new(plant: P, config: DeviceConfig, impact: Impact) -> Result<Self, SimError> {
        check_step(
            "dt_secs",
            config.dt_secs,
            plant.max_natural_frequency(config.max_deflection_rad),
        )?;
        non_negative("max_deflection_rad", config.max_deflection_rad)?;
        impact.validate(N)?;
        let targets = plant.current_targets();
        let mut limits = [JointLimits {
            motor_rad: config.motor_range_rad,
            equilibrium_rad: config.motor_range_rad,
            preset_rad: Interval::new(0.0, 0.0),
            stiffness_nm_per_rad: Interval::new(0.0, 0.0),
            stiffness_change_time_secs: 0.0,
        }; N];
        for (j, l) in limits.iter_mut().enumerate() {
            *l = joint_limits(&plant, &config, j);
        }
        Ok(Self {
            initial: plant.clone(),
            plant,
            config,
            impact,
            now_ns: 0,
            enabled: false,
            targets,
            limits,
            diverged: None,
        })
    }
}

impl<P: Plant<N>, const N: usize> PlantDevice<P, N> {
    /// The plant (for inspection: energy, exact state).
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The configured impact.
    pub fn impact(&self) -> &Impact {
        &self.impact
    }

    /// The configuration.
    pub fn config(&self) -> &DeviceConfig {
        &self.config
    }

    /// Whether the motors are on.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    fn check_len(got: usize) -> Result<(), SimError> {
        if got == N {
            Ok(())
        } else {
            Err(SimError::WrongLength { expected: N, got })
        }
    }
}

impl<P: Plant<N>, const N: usize> Actuator for PlantDevice<P, N> {
    type Error = SimError;

    fn joints(&self) -> usize {
        N
    }

    fn limits(&self, joint: usize) -> JointLimits {
        self.limits[joint]
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), SimError> {
        if !on {
            // Motors off: the actuators hold where they are.
            self.targets = self.plant.current_targets();
        }
        self.enabled = on;
        Ok(())
    }

    fn read(&mut self, out: &mut [JointState]) -> Result<(), SimError> {
        Self::check_len(out.len())?;
        if let Some(t_secs) = self.diverged {
            return Err(SimError::Diverged { t_secs });
        }
        self.plant.measure(self.now_ns, out);
        Ok(())
    }

    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), SimError> {
        Self::check_len(cmds.len())?;
        // Check every command before applying any.
        let mut pending = self.targets;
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
            pending[joint] = target_for(self.plant.spring(joint), cmd).map_err(|e| match e {
                CommandError::Unsupported { command } => SimError::Unsupported { joint, command },
                CommandError::OutOfRange(source) => SimError::Limit { joint, source },
            })?;
        }
        if self.enabled {
            self.targets = pending;
        }
        Ok(())
    }
}

impl<P: Plant<N>, const N: usize> Clock for PlantDevice<P, N> {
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

impl<P: Plant<N> + Clone, const N: usize> Reset for PlantDevice<P, N> {
    /// Restore the plant the device was built with (time 0, motors off, targets holding its
    /// actuators): the next run repeats the first bit for bit.
    fn reset(&mut self) -> Result<(), SimError> {
        self.plant = self.initial.clone();
        self.now_ns = 0;
        self.enabled = false;
        self.targets = self.plant.current_targets();
        self.diverged = None;
        Ok(())
    }
}

/// The limits of joint `joint` of `plant` under `config`.
fn joint_limits<P: Plant<N>, const N: usize>(
    plant: &P,
    config: &DeviceConfig,
    joint: usize,
) -> JointLimits {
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
                Allowed::Range {
                    min: range.min,
                    max: range.max,
                },
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::PerJoint;
    use crate::control::damping::DampingLaw;
    use crate::hal::Error as _;
    use crate::metrics::ResponseMeters;
    use crate::model::actuation::Actuation;
    use crate::model::arm::{ArmPlant, PlanarArm};
    use crate::model::joint::JointPlant;
    use crate::model::torque::CoulombFriction;
    use crate::run::{RunSpec, run};
    use core::sync::atomic::AtomicBool;

    fn damping_run<P: Plant<1> + Clone>(dev: &mut PlantDevice<P, 1>) -> (Option<f64>, JointState) {
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let mut meters = ResponseMeters::new(0, 0.0, 0.05, 0.2);
        let mut states = [JointState::default()];
        let mut cmds = [JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 0.3,
        }];
        let out = run(
            dev,
            PerJoint([law]),
            &RunSpec::new(1_000_000, 2_000_000_000),
            &AtomicBool::new(false),
            &mut states,
            &mut cmds,
            &mut meters,
        )
        .expect("meters never fail");
        assert!(out.completed(), "{out:?}");
        (meters.settling_time_secs(), states[0])
    }

    #[test]
    fn reset_restores_the_initial_state_exactly() {
        let mut dev = PlantDevice::new(
            JointPlant::paper_2_4_1(),
            DeviceConfig::default(),
            Impact::PAPER_IMPULSE,
        )
        .expect("valid");
        let first = damping_run(&mut dev);
        assert!(dev.now_ns() > 0 && dev.plant().x.qd[0] != 0.0);
        dev.reset().expect("reset");
        assert_eq!(dev.now_ns(), 0);
        assert!(!dev.is_enabled());
        assert_eq!(dev.plant(), &JointPlant::paper_2_4_1());
        let second = damping_run(&mut dev);
        assert_eq!(first.0, second.0);
        assert_eq!(first.1, second.1);
        assert!(
            first.0.is_some_and(|t| (t - 0.894).abs() < 1e-3),
            "{first:?}"
        );
    }

    #[test]
    fn commands_are_checked_before_any_is_applied() {
        let arm = PlanarArm::paper_two_link(0.0).expect("valid");
        let plant = ArmPlant::at_rest(
            arm,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0; 2],
            [0.3; 2],
        );
        let mut dev = PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).expect("ok");
        dev.set_enabled(true).expect("on");
        let good = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.5,
            stiffness_nm_per_rad: 1.0,
        };
        let bad = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 2.0,
        };
        let e = dev.command(&[good, bad]).expect_err("joint 1 refused");
        assert_eq!(e.kind(), ErrorKind::Limit);
        assert!(matches!(e, SimError::Limit { joint: 1, .. }), "{e:?}");
        dev.wait_until_ns(100_000_000);
        // Joint 0's good command was not applied either.
        assert_eq!(dev.plant().equilibrium[0].value, 0.0);
        let e = dev
            .command(&[good])
            .expect_err("one command for two joints");
        assert_eq!(
            e,
            SimError::WrongLength {
                expected: 2,
                got: 1
            }
        );
    }

    #[test]
    fn a_torque_hook_acts_through_the_device() {
        // Coulomb friction stops the link inside its dead band; without it the link still
        // rings after the same time.
        let free = JointPlant::paper_2_4_1();
        // F = 0.05 N m, regularized at 0.01 rad/s: its damping slope F/v_s over I gives
        // λ·dt ≈ −1.5 at 1 ms, inside RK4's stability region.
        let friction = CoulombFriction::new([0.05], 0.01).expect("valid");
        let rough = free.with_torques(friction);
        let mut a =
            PlantDevice::new(free, DeviceConfig::default(), Impact::PAPER_RELEASE).expect("valid");
        let mut b =
            PlantDevice::new(rough, DeviceConfig::default(), Impact::PAPER_RELEASE).expect("valid");
        a.wait_until_ns(3_000_000_000);
        b.wait_until_ns(3_000_000_000);
        let (mut sa, mut sb) = ([JointState::default()], [JointState::default()]);
        a.read(&mut sa).expect("read");
        b.read(&mut sb).expect("read");
        // Released at 1.59 rad, the amplitude falls by 4F/k = 0.67 rad per period (0.65 s) and
        // the link stops inside the dead band |q| ≤ F/k = 0.167 rad, creeping at the
        // regularization's speed scale.
        assert!(sb[0].shaft_rad.abs() <= 0.05 / 0.3, "{sb:?}");
        assert!(sb[0].shaft_rad_per_sec.abs() < 1e-2, "{sb:?}");
        assert!(sa[0].shaft_rad_per_sec.abs() > 0.05, "{sa:?}");
    }
}
