//! The experiment runner's library side: a thin layer over the core's tick loop
//! ([`vsa_core::run`]), generic over [`Actuator`] + [`Clock`].
//!
//! The loop itself, its contract (`k = 0 … n`, the last tick only reads and observes; motors on
//! before the first tick and off after the last, also on failure or when the stop flag is set;
//! tolerated read errors; overruns) and the [`Observer`] trait live in [`vsa_core::run`] and are
//! re-exported here. What this module adds:
//! - [`run`]: one-joint laws (one per joint, [`PerJoint`]) on any device, with the state and
//!   command buffers allocated here;
//! - [`RunOutcome`] / [`StopReason`]: the core's outcome with the device's or controller's error
//!   kept as a typed [`RunFailure`] (its [`ErrorKind`], the operation, the time and the error
//!   itself as the source, downcastable to the device's type), so runs on different devices
//!   report in one type without parsing messages.
//!
//! The stop flag is the caller's: the `vsa` binary sets it from Ctrl-C; a library user sets it
//! from wherever it likes. Nothing here installs a handler or exits the process.
//!
//! As in the core, a device error does not lose what was observed: the run ends with
//! [`StopReason::Failed`] and the caller still finalizes its log. Observer errors (e.g. a full
//! disk) end the run the same way and are returned as `Err` after the motors are off.

use std::error::Error as StdError;
use std::fmt;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use vsa_core::control::{JointController, PerJoint};
use vsa_core::hal::{Actuator, Clock, ErrorKind, JointCommand, JointState};
use vsa_core::run::{DeviceOp, RunError};
pub use vsa_core::run::{FailedRead, Observer, RunSpec, Tick, TickTiming, Tolerate};

/// Why a run failed, typed: when, which kind, in which device operation, and the error itself.
#[derive(Clone, Debug)]
pub struct RunFailure {
    /// When (ns since the run's start).
    pub t_ns: u64,
    /// The error's kind.
    pub kind: ErrorKind,
    /// The device operation that failed (`None` for the controller, or a controller that did
    /// not fit the device).
    pub op: Option<DeviceOp>,
    /// The error: the device's own (e.g. [`vsa_qbmove::error::Error`], an
    /// [`EnvelopeViolation`](crate::safety::EnvelopeViolation)), the controller's, or the core's
    /// [`RunError`] when the controller did not fit.
    pub error: Arc<dyn StdError + Send + Sync + 'static>,
}

impl RunFailure {
    /// The error as `T`, if it is one (it may also be `T` further down its source chain).
    pub fn find<T: StdError + 'static>(&self) -> Option<&T> {
        let mut e: Option<&(dyn StdError + 'static)> = Some(self.error.as_ref());
        while let Some(err) = e {
            if let Some(t) = err.downcast_ref::<T>() {
                return Some(t);
            }
            e = err.source();
        }
        None
    }
}

impl fmt::Display for RunFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.op {
            Some(DeviceOp::Disable) => write!(f, "switching the motors off: {}", self.error),
            Some(DeviceOp::Enable) => write!(f, "switching the motors on: {}", self.error),
            _ => write!(f, "{}", self.error),
        }
    }
}

impl StdError for RunFailure {
    fn source(&self) -> Option<&(dyn StdError + 'static)> {
        Some(self.error.as_ref())
    }
}

/// Why a run ended.
#[derive(Clone, Debug)]
pub enum StopReason {
    /// All periods ran.
    Completed,
    /// The stop flag was set (Ctrl-C).
    Interrupted,
    /// The device (or the controller) failed, or the controller did not fit the device.
    Failed(RunFailure),
}

impl StopReason {
    /// `completed`, `interrupted` or `failed`: stable for JSON and tables.
    pub fn label(&self) -> &'static str {
        match self {
            StopReason::Completed => "completed",
            StopReason::Interrupted => "interrupted",
            StopReason::Failed(_) => "failed",
        }
    }

    /// The failure, if the run failed.
    pub fn failure(&self) -> Option<&RunFailure> {
        match self {
            StopReason::Failed(f) => Some(f),
            _ => None,
        }
    }
}

/// A sentence for logs and JSON: `completed`, `interrupted`, `failed at 0.301 s: …`.
impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Failed(e) => write!(f, "failed at {:.3} s: {e}", e.t_ns as f64 * 1e-9),
            other => f.write_str(other.label()),
        }
    }
}

/// What a run did.
#[derive(Clone, Debug)]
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
        matches!(self.stop, StopReason::Completed)
    }
}

impl<A, C> From<RunError<A, C>> for RunFailure
where
    A: vsa_core::hal::Error + Send + Sync + 'static,
    C: StdError + Send + Sync + 'static,
{
    fn from(e: RunError<A, C>) -> Self {
        let (t_ns, kind) = (e.t_ns(), e.kind());
        match e {
            RunError::Device { op, error, .. } => RunFailure {
                t_ns,
                kind,
                op: Some(op),
                error: Arc::new(error),
            },
            RunError::Controller { error, .. } => RunFailure {
                t_ns,
                kind,
                op: None,
                error: Arc::new(error),
            },
            other => RunFailure {
                t_ns,
                kind,
                op: None,
                error: Arc::new(other),
            },
        }
    }
}

impl<A, C> From<vsa_core::run::RunOutcome<A, C>> for RunOutcome
where
    A: vsa_core::hal::Error + Send + Sync + 'static,
    C: StdError + Send + Sync + 'static,
{
    fn from(o: vsa_core::run::RunOutcome<A, C>) -> Self {
        let stop = match o.stop {
            vsa_core::run::StopReason::Completed => StopReason::Completed,
            vsa_core::run::StopReason::Interrupted => StopReason::Interrupted,
            vsa_core::run::StopReason::Failed(e) => StopReason::Failed(e.into()),
        };
        Self {
            ticks: o.ticks,
            stop,
            overruns: o.overruns,
            missed: o.missed,
        }
    }
}

/// The `foxglove.JointStates` message of a measured joint state at `t_ns`: `shaft` (position,
/// velocity) and `motor_1`, `motor_2` (positions). What is not measured (efforts, the motors'
/// velocities) is left out; a caller that knows the shaft's torque sets `joints[0].effort`.
pub fn measured_joint_states(t_ns: u64, s: &JointState) -> vsa_log::JointStates {
    vsa_log::JointStates {
        timestamp: vsa_log::Timestamp::from_ns(t_ns),
        joints: vec![
            vsa_log::JointState::named("shaft")
                .position(s.shaft_rad)
                .velocity(s.shaft_rad_per_sec),
            vsa_log::JointState::named("motor_1").position(s.motor_1_rad),
            vsa_log::JointState::named("motor_2").position(s.motor_2_rad),
        ],
    }
}

/// The `vsa.LoopTiming` message of `tick` (its [`Tick::timing`] in seconds, its lateness
/// against its deadline), for the experiments' `…/loop_timing` topics.
pub fn loop_timing(tick: &Tick<'_>) -> vsa_log::LoopTiming {
    let t = tick.timing;
    let secs = |ns: u64| ns as f64 * 1e-9;
    vsa_log::LoopTiming {
        timestamp: vsa_log::Timestamp::from_ns(tick.t_ns),
        tick: tick.index,
        period_secs: (tick.index > 0).then(|| secs(t.period_ns)),
        late_secs: secs(tick.started_ns.saturating_sub(tick.t_ns)),
        read_secs: secs(t.read_ns),
        control_secs: secs(t.control_ns),
        write_secs: secs(t.write_ns),
        overrun: t.overrun,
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
    D::Error: Send + Sync + 'static,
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
        assert!(matches!(out.stop, StopReason::Interrupted));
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
        match &out.stop {
            StopReason::Failed(f) => {
                assert_eq!(f.kind, ErrorKind::Limit);
                assert!(
                    f.t_ns > 200_000_000,
                    "fails after the impact, at {}",
                    f.t_ns
                );
                assert_eq!(f.op, Some(DeviceOp::Command));
                // The device's own error, typed, not a message.
                assert!(f.find::<vsa_sim::SimError>().is_some(), "{f:?}");
                assert!(
                    out.stop.to_string().starts_with("failed at 0."),
                    "{}",
                    out.stop
                );
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(obs.0, out.ticks);
        assert!(!dev.is_enabled());
    }
}
