//! How a run ends: the outcome, and the typed error of a failed run.

use core::fmt;

use crate::hal::{self, ErrorKind};

/// The device operation that failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceOp {
    /// [`Actuator::set_enabled`](crate::hal::Actuator::set_enabled)`(true)` before the first tick.
    Enable,
    /// [`Actuator::read`](crate::hal::Actuator::read).
    Read,
    /// [`Actuator::command`](crate::hal::Actuator::command).
    Command,
    /// [`Actuator::set_enabled`](crate::hal::Actuator::set_enabled)`(false)` after the last tick.
    Disable,
}

impl DeviceOp {
    /// What was being done, for messages (`"reading the joints"`).
    pub const fn doing(self) -> &'static str {
        match self {
            DeviceOp::Enable => "switching the motors on",
            DeviceOp::Read => "reading the joints",
            DeviceOp::Command => "commanding the joints",
            DeviceOp::Disable => "switching the motors off",
        }
    }
}

/// Which caller-owned buffer has the wrong length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Buffer {
    /// The `states` buffer.
    States,
    /// The `commands` buffer.
    Commands,
}

/// Why a run failed. `A` is the device's error, `C` the controller's.
#[derive(Clone, Debug, PartialEq)]
pub enum RunError<A, C> {
    /// The device failed; the run ended there (a failed switch-off is reported only if the run
    /// had otherwise completed).
    Device {
        /// When (ns since the run's start): the tick's scheduled time, 0 for the switch-on, the
        /// clock's reading for the switch-off.
        t_ns: u64,
        /// What the loop was doing.
        op: DeviceOp,
        /// The device's own error ([`hal::Error::kind`] tells its kind).
        error: A,
    },
    /// The controller's step failed at the tick scheduled at `t_ns`; nothing was commanded that
    /// tick.
    Controller {
        /// When (ns since the run's start).
        t_ns: u64,
        /// The controller's error.
        error: C,
    },
    /// The controller was built for another number of joints than the device has; found before
    /// the start, nothing was enabled.
    JointCount {
        /// The device's joints.
        device: usize,
        /// The controller's.
        controller: usize,
    },
    /// A caller-owned buffer does not hold one entry per joint; found before the start,
    /// nothing was enabled.
    BufferLength {
        /// Which buffer.
        buffer: Buffer,
        /// Its length.
        len: usize,
        /// The device's joints.
        joints: usize,
    },
}

impl<A, C> RunError<A, C> {
    /// When it happened (ns since the run's start; 0 for what is found before the start).
    pub fn t_ns(&self) -> u64 {
        match self {
            RunError::Device { t_ns, .. } | RunError::Controller { t_ns, .. } => *t_ns,
            RunError::JointCount { .. } | RunError::BufferLength { .. } => 0,
        }
    }

    /// Whether it was found before anything was enabled.
    pub fn before_start(&self) -> bool {
        matches!(
            self,
            RunError::JointCount { .. } | RunError::BufferLength { .. }
        )
    }

    /// The generic kind: the device error's own; [`ErrorKind::Other`] for a controller error;
    /// [`ErrorKind::Unsupported`] for a mismatch found before the start.
    pub fn kind(&self) -> ErrorKind
    where
        A: hal::Error,
    {
        match self {
            RunError::Device { error, .. } => error.kind(),
            RunError::Controller { .. } => ErrorKind::Other,
            RunError::JointCount { .. } | RunError::BufferLength { .. } => ErrorKind::Unsupported,
        }
    }
}

impl<A: fmt::Display, C: fmt::Display> fmt::Display for RunError<A, C> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Device { t_ns, op, error } => {
                write!(f, "{} at t = {t_ns} ns: {error}", op.doing())
            }
            RunError::Controller { t_ns, error } => {
                write!(f, "the controller failed at t = {t_ns} ns: {error}")
            }
            RunError::JointCount { device, controller } => write!(
                f,
                "the controller was built for {controller} joints, the device has {device}"
            ),
            RunError::BufferLength {
                buffer,
                len,
                joints,
            } => {
                let name = match buffer {
                    Buffer::States => "states",
                    Buffer::Commands => "commands",
                };
                write!(
                    f,
                    "the {name} buffer holds {len} entries, the device has {joints} joints"
                )
            }
        }
    }
}

impl<A, C> core::error::Error for RunError<A, C>
where
    A: core::error::Error + 'static,
    C: core::error::Error + 'static,
{
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            RunError::Device { error, .. } => Some(error),
            RunError::Controller { error, .. } => Some(error),
            RunError::JointCount { .. } | RunError::BufferLength { .. } => None,
        }
    }
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason<A, C> {
    /// All periods ran.
    Completed,
    /// The stop flag was set.
    Interrupted,
    /// It failed; see [`RunError`].
    Failed(RunError<A, C>),
}

/// What a run did. `A` is the device's error type, `C` the controller's.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome<A, C> {
    /// Ticks observed ([`Observer::on_tick`](super::Observer::on_tick) calls that succeeded).
    pub ticks: u64,
    /// Ticks skipped because a read failed and was tolerated ([`RunSpec::tolerated_read_errors`](super::RunSpec::tolerated_read_errors)).
    pub missed: u64,
    /// Ticks (observed or missed) that ended after the next tick was due, `start + (k + 1)·T`: a
    /// real-time miss. Always 0 on a simulator, whose clock only moves when the loop waits.
    pub overruns: u64,
    /// Why it ended.
    pub stop: StopReason<A, C>,
}

impl<A, C> RunOutcome<A, C> {
    pub(super) fn failed(error: RunError<A, C>) -> Self {
        Self {
            ticks: 0,
            missed: 0,
            overruns: 0,
            stop: StopReason::Failed(error),
        }
    }

    /// Whether every period ran.
    pub fn completed(&self) -> bool {
        matches!(self.stop, StopReason::Completed)
    }

    /// Whether the stop flag ended it.
    pub fn interrupted(&self) -> bool {
        matches!(self.stop, StopReason::Interrupted)
    }

    /// The error that ended it, if one did.
    pub fn error(&self) -> Option<&RunError<A, C>> {
        match &self.stop {
            StopReason::Failed(e) => Some(e),
            StopReason::Completed | StopReason::Interrupted => None,
        }
    }
}
