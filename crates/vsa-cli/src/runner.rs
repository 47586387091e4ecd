//! The experiment runner's CLI side: a thin layer over the core's tick loop
//! ([`vsa_core::run`]), generic over [`Actuator`] + [`Clock`].
//!
//! The loop itself, its contract (`k = 0 … n`, the last tick only reads and observes; motors on
//! before the first tick and off after the last, also on failure or Ctrl-C; tolerated read
//! errors; overruns) and the [`Observer`] trait live in [`vsa_core::run`] and are re-exported
//! here. What this module adds is what a CLI wants around it:
//! - [`run`]: one-joint laws (one per joint, [`PerJoint`]) on any device, with the state and
//!   command buffers allocated here;
//! - [`RunOutcome`] / [`StopReason`]: the core's typed outcome with the device's and the
//!   controller's errors turned into a kind and a message, so runs on different devices (the
//!   simulator, a qbmove bus) report in one type, for summaries, logs and JSON.
//!
//! As in the core, a device error does not lose what was observed: the run ends with
//! [`StopReason::Failed`] and the caller still finalizes its log. Observer errors (e.g. a full
//! disk) end the run the same way and are returned as `Err` after the motors are off.

use std::fmt::Display;
use std::sync::atomic::AtomicBool;

use vsa_core::control::{JointController, PerJoint};
use vsa_core::hal::{Actuator, Clock, ErrorKind, JointCommand, JointState};
use vsa_core::run::{DeviceOp, RunError};
pub use vsa_core::run::{FailedRead, Observer, RunSpec, Tick, Tolerate};

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// All periods ran.
    Completed,
    /// The stop flag was set (Ctrl-C).
    Interrupted,
    /// The device (or the controller) failed, or the controller did not fit the device.
    Failed {
        /// When (ns since the run's start).
        t_ns: u64,
        /// The error's kind.
        kind: ErrorKind,
        /// The error's message.
        message: String,
    },
}

/// What a run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// Ticks observed.
    pub ticks: u64,
    /// Why it ended.
    pub stop: StopReason,
    /// Ticks that ended after the next tick was due (a real-time miss; always 0 on a
    /// simulator, whose clock only moves when the loop waits).
    pub overruns: u64,
    /// Ticks skipped because a read failed transiently (see [`RunSpec::tolerated_read_errors`]).
    pub missed: u64,
}

impl RunOutcome {
    /// Whether every period ran.
    pub fn completed(&self) -> bool {
        self.stop == StopReason::Completed
    }
}

/// The message of a failed run: the device's (or controller's) own, with the operation named
/// where it is not the tick's read or command.
fn message<A: Display, C: Display>(e: &RunError<A, C>) -> String {
    match e {
        RunError::Device {
            op: DeviceOp::Disable,
            error,
            ..
        } => format!("switching the motors off: {error}"),
        RunError::Device { error, .. } => error.to_string(),
        RunError::Controller { error, .. } => error.to_string(),
        RunError::JointCount { device, controller } => {
            format!("{controller} controllers for {device} joints")
        }
        RunError::BufferLength { .. } => e.to_string(),
    }
}

impl<A: vsa_core::hal::Error, C: Display> From<vsa_core::run::RunOutcome<A, C>> for RunOutcome {
    fn from(o: vsa_core::run::RunOutcome<A, C>) -> Self {
        let stop = match &o.stop {
            vsa_core::run::StopReason::Completed => StopReason::Completed,
            vsa_core::run::StopReason::Interrupted => StopReason::Interrupted,
            vsa_core::run::StopReason::Failed(e) => StopReason::Failed {
                t_ns: e.t_ns(),
                kind: e.kind(),
                message: message(e),
            },
        };
        Self {
            ticks: o.ticks,
            stop,
            overruns: o.overruns,
            missed: o.missed,
        }
    }
}

/// A placeholder command for the command buffer (overwritten before anything is sent).
pub const HOLD: JointCommand = JointCommand::EquilibriumStiffness {
    equilibrium_rad: 0.0,
    stiffness_nm_per_rad: 0.0,
};

/// Run `controllers` (one per joint) on `device` for `spec` through [`vsa_core::run::run`]. A
/// number of controllers other than the device's joints fails the run before anything is
/// enabled. See the [module docs](self).
pub fn run<D, C, O>(
    device: &mut D,
    controllers: &mut [C],
    spec: &RunSpec,
    stop: &AtomicBool,
    observer: &mut O,
) -> Result<RunOutcome, O::Error>
where
    D: Actuator + Clock,
    C: JointController,
    O: Observer,
{
    let n = device.joints();
    let mut states = vec![JointState::default(); n];
    let mut commands = vec![HOLD; n];
    vsa_core::run::run(
        device,
        PerJoint::new(controllers),
        spec,
        stop,
        &mut states,
        &mut commands,
        observer,
    )
    .map(RunOutcome::from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::control::damping::DampingLaw;
    use vsa_core::disturbance::Impact;
    use vsa_core::model::joint::JointPlant;
    use vsa_sim::{Sim, SimConfig};

    struct Count(u64, u64);
    impl Observer for Count {
        type Error = ();
        fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), ()> {
            self.0 += 1;
            if tick.commands.is_some() {
                self.1 += 1;
            }
            Ok(())
        }
    }

    fn sim() -> Sim<JointPlant<vsa_core::model::spring::LinearSpring>> {
        let plant = JointPlant::paper_2_4_1();
        Sim::joint(plant, SimConfig::default(), Impact::PAPER_IMPULSE).expect("valid")
    }

    /// 1 kHz for `duration_ns`, the first read error ends the run.
    fn spec_1khz(duration_ns: u64) -> RunSpec {
        RunSpec::new(1_000_000, duration_ns)
    }

    #[test]
    fn n_periods_give_n_plus_one_samples_and_leave_the_motors_off() {
        let mut dev = sim();
        let mut law = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid")];
        let spec = spec_1khz(100_000_000);
        let mut obs = Count(0, 0);
        let out = run(&mut dev, &mut law, &spec, &AtomicBool::new(false), &mut obs).expect("ok");
        assert!(out.completed());
        assert_eq!((obs.0, obs.1), (101, 100));
        assert!(!dev.is_enabled());
        assert_eq!(dev.now_ns(), 100_000_000);
    }

    #[test]
    fn a_stop_flag_ends_the_run_as_interrupted() {
        let mut dev = sim();
        let mut law = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid")];
        let spec = spec_1khz(100_000_000);
        let out = run(
            &mut dev,
            &mut law,
            &spec,
            &AtomicBool::new(true),
            &mut Count(0, 0),
        )
        .expect("ok");
        assert_eq!(out.stop, StopReason::Interrupted);
        assert!(!dev.is_enabled());
    }

    #[test]
    fn a_refused_command_fails_the_run_with_its_kind() {
        let mut dev = sim();
        // k_max above the plant's range: the device refuses the first stiff command.
        let mut law = [DampingLaw::new(0.3, 2.0, 0.0).expect("valid")];
        let spec = spec_1khz(1_000_000_000);
        let mut obs = Count(0, 0);
        let out = run(&mut dev, &mut law, &spec, &AtomicBool::new(false), &mut obs).expect("ok");
        match out.stop {
            StopReason::Failed { kind, t_ns, .. } => {
                assert_eq!(kind, ErrorKind::Limit);
                assert!(t_ns > 200_000_000, "fails after the impact, at {t_ns}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(obs.0, out.ticks);
        assert!(!dev.is_enabled());
    }
}
