//! The tick loop: one loop for every device (a simulator, qbmoves on a bus, a firmware's own
//! drivers), generic over `D:` [`Actuator`] `+` [`Clock`], a [`Controller`] and an
//! [`Observer`]. `no_std`, no allocation: the caller owns the state and command buffers.
//!
//! # The contract of [`run`]
//! Before anything moves, the controller's [`Controller::joints`] is checked against the
//! device's [`Actuator::joints`] and the buffers' lengths against the device's: a mismatch ends
//! the run at once with [`RunError::JointCount`] or [`RunError::BufferLength`], nothing enabled,
//! read or commanded. Then the controller is [reset](Controller::reset) and the motors switched
//! on. With period `T` and `n = duration / T` periods ([`RunSpec::periods`]), for `k = 0 … n`:
//!
//! ```text
//! stop flag set? → Interrupted
//! wait until start + k·T          (a simulator advances its plant here)
//! read every joint                (a failed read: tolerated → missed tick, else → Failed)
//! k < n: controller.step(k·T, states, commands); command every joint
//! observer.on_tick(Tick { index: k, t_ns: k·T, started_ns, states, commands, timing })
//! overrun if the clock is now past start + (k + 1)·T
//! ```
//!
//! The schedule is a deadline schedule: tick `k` is due at `start + k·T`, never at "the
//! previous tick's start + T", so a late wake-up does not shift the ticks after it (no drift);
//! a tick that starts late is followed by ticks that run at once until the schedule is caught
//! up, each counted as an overrun if it ends after its successor was due. Each tick's
//! [`TickTiming`] (the period since the previous tick's start, the time spent reading, in the
//! controller and commanding, whether it overran) is measured on the device's clock and given
//! to the observer with the tick.
//!
//! The last tick (`k = n`) only reads and observes, so `n` periods give `n + 1` observed ticks
//! and `n` commands. The motors are switched off after the last tick **whatever happened**: a
//! device or controller failure, the stop flag, an observer error (and after a failed switch-on).
//!
//! # Read errors
//! A read that fails with a kind [`RunSpec::tolerate`] covers ([`Tolerate::Transient`]: a late
//! or corrupted reply on a bus), while no more than [`RunSpec::tolerated_read_errors`] have failed
//! in a row, is a *missed* tick: nothing is commanded (the previous command holds), the observer
//! is told through [`Observer::on_failed_read`], and [`RunOutcome::missed`] counts it. Any other
//! failed read is also reported to [`Observer::on_failed_read`] (with `tolerated: false`) and
//! then ends the run.
//!
//! # What comes back
//! [`run`] returns `Ok(`[`RunOutcome`]`)` whenever the observer did not fail, **also when the
//! run failed**: the outcome says how many ticks were observed and why the run stopped
//! ([`StopReason::Failed`] holds a [`RunError`]: the device's own error with the operation and
//! the time it failed at, the controller's error, or a mismatch found before the start), so a
//! caller still finalizes its log and reports what it saw. An observer error (a full disk) ends
//! the run too and is returned as `Err` after the motors are off; the device's outcome is then
//! of no interest.
//!
//! # Read-only runs
//! [`read_only`] runs the same loop with no controller: nothing is enabled, nothing commanded,
//! every tick (`k = 0 … n`) reads and observes ([`Tick::commands`] is always `None`). `vsa read`
//! monitors a bus this way; [`RunSpec::until_stopped`] runs until the stop flag is set.
//!
//! # Observers compose
//! `()` observes nothing; `&mut O` forwards; a tuple `(a, b)` or `(a, b, c)` calls each in turn
//! (the first error ends the tick and the run; it comes back as an [`Either`]), so meters
//! ([`crate::metrics::ResponseMeters`]) and log sinks are written once and combined.
//!
//! # Time
//! Every time here is `u64` ns since the run's start (the device clock's reading once the motors
//! are on). [`Tick::t_ns`] is when the tick was scheduled, [`Tick::started_ns`] when it actually
//! started (after the wait), so an observer can measure jitter.

mod error;
mod observer;

pub use error::{Buffer, DeviceOp, RunError, RunOutcome, StopReason};
pub use observer::{Either, FailedRead, Observer, Tick, TickTiming};

use core::convert::Infallible;
use core::sync::atomic::{AtomicBool, Ordering};

use crate::control::Controller;
use crate::hal::{Actuator, Clock, Error as _, ErrorKind, JointCommand, JointState};

/// Which kinds of failed read a run may skip (up to [`RunSpec::tolerated_read_errors`] in a row).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Tolerate {
    /// [`ErrorKind::Timeout`] and [`ErrorKind::Protocol`]: a late or corrupted reply on a bus.
    /// Anything else (a refused command, a disconnect, a diverged simulator) ends the run.
    #[default]
    Transient,
    /// Every kind but [`ErrorKind::Disconnected`]: a monitor (`vsa read`) keeps trying while the
    /// port is there.
    AllButDisconnected,
}

impl Tolerate {
    /// Whether a read failing with `kind` may be skipped.
    pub fn covers(self, kind: ErrorKind) -> bool {
        match self {
            Tolerate::Transient => matches!(kind, ErrorKind::Timeout | ErrorKind::Protocol),
            Tolerate::AllButDisconnected => kind != ErrorKind::Disconnected,
        }
    }
}

/// Timing of a run, and how many failed reads it survives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSpec {
    /// Control period `T` (ns).
    pub period_ns: u64,
    /// Run length (ns); the run has `duration_ns / period_ns` periods ([`Self::periods`]).
    /// `u64::MAX`: until the stop flag is set ([`Self::until_stopped`]).
    pub duration_ns: u64,
    /// Reads that may fail in a row with a kind [`Self::tolerate`] covers before the run fails;
    /// such a tick is skipped (no command, the previous one holds) and counted in
    /// [`RunOutcome::missed`]. 0 (the default for simulators): the first failed read ends the
    /// run.
    pub tolerated_read_errors: u32,
    /// Which failed reads count as tolerable.
    pub tolerate: Tolerate,
}

impl RunSpec {
    /// `duration_ns` at `period_ns`, the first failed read ending the run.
    pub const fn new(period_ns: u64, duration_ns: u64) -> Self {
        Self {
            period_ns,
            duration_ns,
            tolerated_read_errors: 0,
            tolerate: Tolerate::Transient,
        }
    }

    /// Ticks at `period_ns` until the stop flag is set.
    pub const fn until_stopped(period_ns: u64) -> Self {
        Self::new(period_ns, u64::MAX)
    }

    /// Number of control periods `n` (the run observes `n + 1` ticks).
    pub fn periods(&self) -> u64 {
        self.duration_ns / self.period_ns.max(1)
    }
}

/// Run `controller` on `device` for `spec`, `observer` seeing every tick. `states` and
/// `commands` must hold one entry per joint of the device. Returns `Err` only for an observer
/// error (after the motors are off); every other failure is inside the outcome. See the
/// [module docs](self) for the contract.
pub fn run<D, C, O>(
    device: &mut D,
    controller: C,
    spec: &RunSpec,
    stop: &AtomicBool,
    states: &mut [JointState],
    commands: &mut [JointCommand],
    observer: O,
) -> Result<RunOutcome<D::Error, C::Error>, O::Error>
where
    D: Actuator + Clock + ?Sized,
    C: Controller,
    O: Observer,
{
    tick_loop(
        device,
        Some((controller, commands)),
        spec,
        stop,
        states,
        observer,
    )
}

/// The loop with no controller: nothing enabled, nothing commanded; every tick `k = 0 … n`
/// reads and observes. For monitoring (`vsa read`). See the [module docs](self).
pub fn read_only<D, O>(
    device: &mut D,
    spec: &RunSpec,
    stop: &AtomicBool,
    states: &mut [JointState],
    observer: O,
) -> Result<RunOutcome<D::Error, Infallible>, O::Error>
where
    D: Actuator + Clock + ?Sized,
    O: Observer,
{
    tick_loop::<D, NoController, O>(device, None, spec, stop, states, observer)
}

/// The controller of a read-only run (never stepped).
struct NoController;

impl Controller for NoController {
    type Error = Infallible;
    fn joints(&self) -> Option<usize> {
        None
    }
    fn step(
        &mut self,
        _t_ns: u64,
        _states: &[JointState],
        _commands: &mut [JointCommand],
    ) -> Result<(), Infallible> {
        Ok(())
    }
}

fn tick_loop<D, C, O>(
    device: &mut D,
    mut control: Option<(C, &mut [JointCommand])>,
    spec: &RunSpec,
    stop: &AtomicBool,
    states: &mut [JointState],
    mut observer: O,
) -> Result<RunOutcome<D::Error, C::Error>, O::Error>
where
    D: Actuator + Clock + ?Sized,
    C: Controller,
    O: Observer,
{
    let joints = device.joints();
    if let Some((c, commands)) = &control {
        if let Some(controller) = c.joints()
            && controller != joints
        {
            return Ok(RunOutcome::failed(RunError::JointCount {
                device: joints,
                controller,
            }));
        }
        if commands.len() != joints {
            return Ok(RunOutcome::failed(RunError::BufferLength {
                buffer: Buffer::Commands,
                len: commands.len(),
                joints,
            }));
        }
    }
    if states.len() != joints {
        return Ok(RunOutcome::failed(RunError::BufferLength {
            buffer: Buffer::States,
            len: states.len(),
            joints,
        }));
    }
    let controlling = control.is_some();
    if let Some((c, _)) = &mut control {
        c.reset();
        if let Err(error) = device.set_enabled(true) {
            // Off is safe at any time: a bus may have switched some cubes on.
            let _ = device.set_enabled(false);
            return Ok(RunOutcome::failed(RunError::Device {
                t_ns: 0,
                op: DeviceOp::Enable,
                error,
            }));
        }
    }
    let start_ns = device.now_ns();
    let periods = spec.periods();
    let mut outcome = RunOutcome {
        ticks: 0,
        missed: 0,
        overruns: 0,
        stop: StopReason::Completed,
    };
    let mut failed_in_a_row = 0u32;
    let mut result = Ok(());
    // The previous tick's start (ns since the run's start), for the period.
    let mut previous_start_ns: Option<u64> = None;
    for k in 0..=periods {
        if stop.load(Ordering::Relaxed) {
            outcome.stop = StopReason::Interrupted;
            break;
        }
        // k ≤ periods, so k·T ≤ duration_ns: no overflow.
        let t_ns = k * spec.period_ns;
        let next_due_ns = start_ns.saturating_add(t_ns).saturating_add(spec.period_ns);
        device.wait_until_ns(start_ns.saturating_add(t_ns));
        let started_abs_ns = device.now_ns();
        let started_ns = started_abs_ns.saturating_sub(start_ns);
        let period_ns = previous_start_ns.map_or(0, |p| started_ns.saturating_sub(p));
        previous_start_ns = Some(started_ns);
        let read_result = device.read(states);
        let read_end_ns = device.now_ns();
        if let Err(error) = read_result {
            let in_a_row = failed_in_a_row.saturating_add(1);
            let tolerated =
                spec.tolerate.covers(error.kind()) && failed_in_a_row < spec.tolerated_read_errors;
            let failed = FailedRead {
                index: k,
                t_ns,
                started_ns,
                error: &error,
                in_a_row,
                tolerated,
            };
            if let Err(e) = observer.on_failed_read(&failed) {
                result = Err(e);
                break;
            }
            if tolerated {
                failed_in_a_row = in_a_row;
                outcome.missed += 1;
                if device.now_ns() > next_due_ns {
                    outcome.overruns += 1;
                }
                continue;
            }
            outcome.stop = StopReason::Failed(RunError::Device {
                t_ns,
                op: DeviceOp::Read,
                error,
            });
            break;
        }
        failed_in_a_row = 0;
        let mut sent = None;
        let mut timing = TickTiming {
            period_ns,
            read_ns: read_end_ns.saturating_sub(started_abs_ns),
            control_ns: 0,
            write_ns: 0,
            overrun: false,
        };
        if let Some((c, commands)) = &mut control
            && k < periods
        {
            if let Err(error) = c.step(t_ns, states, commands) {
                outcome.stop = StopReason::Failed(RunError::Controller { t_ns, error });
                break;
            }
            let control_end_ns = device.now_ns();
            timing.control_ns = control_end_ns.saturating_sub(read_end_ns);
            if let Err(error) = device.command(commands) {
                outcome.stop = StopReason::Failed(RunError::Device {
                    t_ns,
                    op: DeviceOp::Command,
                    error,
                });
                break;
            }
            timing.write_ns = device.now_ns().saturating_sub(control_end_ns);
            sent = Some(&**commands);
        }
        timing.overrun = device.now_ns() > next_due_ns;
        let tick = Tick {
            index: k,
            t_ns,
            started_ns,
            states,
            commands: sent,
            timing,
        };
        if let Err(e) = observer.on_tick(&tick) {
            result = Err(e);
            break;
        }
        outcome.ticks += 1;
        if device.now_ns() > next_due_ns {
            outcome.overruns += 1;
        }
    }
    // Motors off whatever happened; a failure to switch off is reported if nothing else was.
    if controlling
        && let Err(error) = device.set_enabled(false)
        && outcome.completed()
    {
        outcome.stop = StopReason::Failed(RunError::Device {
            t_ns: device.now_ns().saturating_sub(start_ns),
            op: DeviceOp::Disable,
            error,
        });
    }
    result.map(|()| outcome)
}

#[cfg(test)]
mod tests;
