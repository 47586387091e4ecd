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
//! observer.on_tick(Tick { index: k, t_ns: k·T, started_ns, states, commands })
//! overrun if the clock is now past start + (k + 1)·T
//! ```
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

use core::convert::Infallible;
use core::fmt;
use core::sync::atomic::{AtomicBool, Ordering};

use crate::control::Controller;
use crate::hal::{self, Actuator, Clock, Error as _, ErrorKind, JointCommand, JointState};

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

/// One tick as the observer sees it.
#[derive(Clone, Copy, Debug)]
pub struct Tick<'a> {
    /// Tick index `k` (0-based).
    pub index: u64,
    /// Scheduled time `k·T` (ns since the run's start); the controller was given this time.
    pub t_ns: u64,
    /// When the tick actually started, after the wait (ns since the run's start, on the device's
    /// clock): `started_ns − t_ns` is the tick's start jitter.
    pub started_ns: u64,
    /// Every joint's state read this tick.
    pub states: &'a [JointState],
    /// The commands sent this tick; `None` on the final, read-only tick and in [`read_only`]
    /// runs.
    pub commands: Option<&'a [JointCommand]>,
}

/// A read that failed, as the observer is told about it.
#[derive(Clone, Copy, Debug)]
pub struct FailedRead<'a> {
    /// Tick index `k`.
    pub index: u64,
    /// Scheduled time `k·T` (ns since the run's start).
    pub t_ns: u64,
    /// When the tick actually started (ns since the run's start).
    pub started_ns: u64,
    /// The device's error (its [`hal::Error::kind`] and its message).
    pub error: &'a dyn hal::Error,
    /// Reads failed in a row, this one included.
    pub in_a_row: u32,
    /// `true`: the tick is skipped and the run goes on ([`RunOutcome::missed`]); `false`: this
    /// error ends the run.
    pub tolerated: bool,
}

impl FailedRead<'_> {
    /// The error's kind.
    pub fn kind(&self) -> ErrorKind {
        self.error.kind()
    }
}

/// Receives every tick: meters, log sinks, progress bars. See the [module docs](self) for how
/// observers compose.
pub trait Observer {
    /// What can go wrong while observing (I/O); it ends the run.
    type Error;
    /// Called once per tick that read every joint, after the commands were sent.
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error>;
    /// Called for every failed read, tolerated or not (the default ignores it).
    fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), Self::Error> {
        let _ = read;
        Ok(())
    }
}

impl Observer for () {
    type Error = Infallible;
    fn on_tick(&mut self, _tick: &Tick<'_>) -> Result<(), Infallible> {
        Ok(())
    }
}

impl<T: Observer + ?Sized> Observer for &mut T {
    type Error = T::Error;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error> {
        (**self).on_tick(tick)
    }
    fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), Self::Error> {
        (**self).on_failed_read(read)
    }
}

/// The error of a tuple of observers: which one failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Either<A, B> {
    /// The first observer's error.
    First(A),
    /// The second observer's error (for a 3-tuple `(a, b, c)`: `Either<B, C>`).
    Second(B),
}

impl<T> Either<T, T> {
    /// The error, whichever observer raised it.
    pub fn into_inner(self) -> T {
        match self {
            Either::First(e) | Either::Second(e) => e,
        }
    }
}

impl<B> Either<Infallible, B> {
    /// The second observer's error (the first cannot fail).
    pub fn into_second(self) -> B {
        match self {
            Either::First(never) => match never {},
            Either::Second(e) => e,
        }
    }
}

impl<A> Either<A, Infallible> {
    /// The first observer's error (the second cannot fail).
    pub fn into_first(self) -> A {
        match self {
            Either::First(e) => e,
            Either::Second(never) => match never {},
        }
    }
}

impl<A: fmt::Display, B: fmt::Display> fmt::Display for Either<A, B> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Either::First(e) => e.fmt(f),
            Either::Second(e) => e.fmt(f),
        }
    }
}

impl<A: core::error::Error, B: core::error::Error> core::error::Error for Either<A, B> {}

impl<A: Observer, B: Observer> Observer for (A, B) {
    type Error = Either<A::Error, B::Error>;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error> {
        self.0.on_tick(tick).map_err(Either::First)?;
        self.1.on_tick(tick).map_err(Either::Second)
    }
    fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), Self::Error> {
        self.0.on_failed_read(read).map_err(Either::First)?;
        self.1.on_failed_read(read).map_err(Either::Second)
    }
}

impl<A: Observer, B: Observer, C: Observer> Observer for (A, B, C) {
    type Error = Either<A::Error, Either<B::Error, C::Error>>;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error> {
        self.0.on_tick(tick).map_err(Either::First)?;
        self.1
            .on_tick(tick)
            .map_err(|e| Either::Second(Either::First(e)))?;
        self.2
            .on_tick(tick)
            .map_err(|e| Either::Second(Either::Second(e)))
    }
    fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), Self::Error> {
        self.0.on_failed_read(read).map_err(Either::First)?;
        self.1
            .on_failed_read(read)
            .map_err(|e| Either::Second(Either::First(e)))?;
        self.2
            .on_failed_read(read)
            .map_err(|e| Either::Second(Either::Second(e)))
    }
}

/// The device operation that failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceOp {
    /// [`Actuator::set_enabled`]`(true)` before the first tick.
    Enable,
    /// [`Actuator::read`].
    Read,
    /// [`Actuator::command`].
    Command,
    /// [`Actuator::set_enabled`]`(false)` after the last tick.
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
    /// Ticks observed ([`Observer::on_tick`] calls that succeeded).
    pub ticks: u64,
    /// Ticks skipped because a read failed and was tolerated ([`RunSpec::tolerated_read_errors`]).
    pub missed: u64,
    /// Ticks (observed or missed) that ended after the next tick was due, `start + (k + 1)·T`: a
    /// real-time miss. Always 0 on a simulator, whose clock only moves when the loop waits.
    pub overruns: u64,
    /// Why it ended.
    pub stop: StopReason<A, C>,
}

impl<A, C> RunOutcome<A, C> {
    fn failed(error: RunError<A, C>) -> Self {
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
    for k in 0..=periods {
        if stop.load(Ordering::Relaxed) {
            outcome.stop = StopReason::Interrupted;
            break;
        }
        // k ≤ periods, so k·T ≤ duration_ns: no overflow.
        let t_ns = k * spec.period_ns;
        let next_due_ns = start_ns.saturating_add(t_ns).saturating_add(spec.period_ns);
        device.wait_until_ns(start_ns.saturating_add(t_ns));
        let started_ns = device.now_ns().saturating_sub(start_ns);
        if let Err(error) = device.read(states) {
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
        if let Some((c, commands)) = &mut control
            && k < periods
        {
            if let Err(error) = c.step(t_ns, states, commands) {
                outcome.stop = StopReason::Failed(RunError::Controller { t_ns, error });
                break;
            }
            if let Err(error) = device.command(commands) {
                outcome.stop = StopReason::Failed(RunError::Device {
                    t_ns,
                    op: DeviceOp::Command,
                    error,
                });
                break;
            }
            sent = Some(&**commands);
        }
        let tick = Tick {
            index: k,
            t_ns,
            started_ns,
            states,
            commands: sent,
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
mod tests {
    use super::*;
    use crate::control::PerJoint;
    use crate::control::damping::DampingLaw;
    use crate::hal::{Interval, JointLimits};

    /// Why the counter device failed.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct StubError(ErrorKind);
    impl fmt::Display for StubError {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "stub failed ({})", self.0.as_str())
        }
    }
    impl core::error::Error for StubError {}
    impl hal::Error for StubError {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    /// A counter device: the shaft angle is the number of commands received; its clock moves
    /// only when waited on (plus `lag_ns` per read, to make overruns).
    struct Counter {
        joints: usize,
        now_ns: u64,
        enabled: bool,
        ever_enabled: bool,
        reads: u64,
        commands: u64,
        /// Read number → the kind it fails with.
        fail_reads: &'static [(u64, ErrorKind)],
        lag_ns: u64,
    }

    impl Counter {
        fn new(joints: usize) -> Self {
            Self {
                joints,
                now_ns: 0,
                enabled: false,
                ever_enabled: false,
                reads: 0,
                commands: 0,
                fail_reads: &[],
                lag_ns: 0,
            }
        }
    }

    impl Actuator for Counter {
        type Error = StubError;
        fn joints(&self) -> usize {
            self.joints
        }
        fn limits(&self, _joint: usize) -> JointLimits {
            JointLimits {
                motor_rad: Interval::new(-1.0, 1.0),
                equilibrium_rad: Interval::new(-1.0, 1.0),
                preset_rad: Interval::new(0.0, 0.0),
                stiffness_nm_per_rad: Interval::new(0.3, 1.0),
                stiffness_change_time_secs: 0.0,
            }
        }
        fn set_enabled(&mut self, on: bool) -> Result<(), StubError> {
            self.enabled = on;
            self.ever_enabled |= on;
            Ok(())
        }
        fn read(&mut self, out: &mut [JointState]) -> Result<(), StubError> {
            let n = self.reads;
            self.reads += 1;
            self.now_ns += self.lag_ns;
            if let Some(&(_, kind)) = self.fail_reads.iter().find(|(i, _)| *i == n) {
                return Err(StubError(kind));
            }
            for s in out.iter_mut() {
                *s = JointState {
                    stamp_ns: self.now_ns,
                    shaft_rad: self.commands as f64,
                    ..JointState::default()
                };
            }
            Ok(())
        }
        fn command(&mut self, cmds: &[JointCommand]) -> Result<(), StubError> {
            assert_eq!(cmds.len(), self.joints);
            self.commands += 1;
            Ok(())
        }
    }

    impl Clock for Counter {
        fn now_ns(&self) -> u64 {
            self.now_ns
        }
        fn wait_until_ns(&mut self, deadline_ns: u64) {
            self.now_ns = self.now_ns.max(deadline_ns);
        }
    }

    /// Counts ticks, ticks with commands and failed reads; fails on tick `fail_at`.
    #[derive(Default)]
    struct Count {
        ticks: u64,
        commanded: u64,
        failed_reads: u64,
        last_kind: Option<ErrorKind>,
        fail_at: Option<u64>,
        indices_sum: u64,
    }
    impl Observer for Count {
        type Error = &'static str;
        fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), &'static str> {
            if self.fail_at == Some(tick.index) {
                return Err("disk full");
            }
            self.ticks += 1;
            self.indices_sum += tick.index;
            if tick.commands.is_some() {
                self.commanded += 1;
            }
            Ok(())
        }
        fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), &'static str> {
            self.failed_reads += 1;
            self.last_kind = Some(read.kind());
            Ok(())
        }
    }

    fn law() -> PerJoint<[DampingLaw; 1]> {
        PerJoint::new([DampingLaw::new(0.3, 1.0, 0.0).expect("valid")])
    }

    fn cmd0() -> [JointCommand; 1] {
        [JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: 0.0,
        }]
    }

    const SPEC: RunSpec = RunSpec::new(1_000_000, 100_000_000);

    #[test]
    fn n_periods_give_n_plus_one_samples_and_leave_the_motors_off() {
        let mut dev = Counter::new(1);
        let mut obs = Count::default();
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(false);
        let out = run(&mut dev, law(), &SPEC, &stop, &mut st, &mut cmd, &mut obs).expect("ok");
        assert!(out.completed());
        assert_eq!((out.ticks, out.missed, out.overruns), (101, 0, 0));
        assert_eq!((obs.ticks, obs.commanded), (101, 100));
        assert_eq!(obs.indices_sum, (0..=100).sum::<u64>());
        assert_eq!(dev.commands, 100);
        assert!(dev.ever_enabled && !dev.enabled);
        assert_eq!(dev.now_ns, 100_000_000);
    }

    #[test]
    fn a_stop_flag_ends_the_run_as_interrupted_motors_off() {
        let mut dev = Counter::new(1);
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(true);
        let out = run(&mut dev, law(), &SPEC, &stop, &mut st, &mut cmd, ()).expect("ok");
        assert!(out.interrupted());
        assert_eq!(out.ticks, 0);
        assert!(dev.ever_enabled && !dev.enabled);
    }

    #[test]
    fn a_device_error_mid_run_is_in_the_outcome_with_its_kind_and_time() {
        let mut dev = Counter::new(1);
        dev.fail_reads = &[(30, ErrorKind::Disconnected)];
        let mut obs = Count::default();
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(false);
        let out = run(&mut dev, law(), &SPEC, &stop, &mut st, &mut cmd, &mut obs).expect("ok");
        let e = out.error().expect("failed");
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert_eq!(e.t_ns(), 30_000_000);
        assert!(matches!(
            e,
            RunError::Device {
                op: DeviceOp::Read,
                ..
            }
        ));
        assert_eq!((out.ticks, obs.ticks, obs.failed_reads), (30, 30, 1));
        assert!(!dev.enabled);
    }

    #[test]
    fn an_observer_error_is_returned_after_the_motors_are_off() {
        let mut dev = Counter::new(1);
        let mut obs = Count {
            fail_at: Some(5),
            ..Count::default()
        };
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(false);
        let err = run(&mut dev, law(), &SPEC, &stop, &mut st, &mut cmd, &mut obs).expect_err("obs");
        assert_eq!(err, "disk full");
        assert_eq!(obs.ticks, 5);
        assert!(dev.ever_enabled && !dev.enabled);
    }

    #[test]
    fn a_controller_for_another_joint_count_is_refused_before_anything_is_enabled() {
        let mut dev = Counter::new(2);
        let (mut st, mut cmd) = ([JointState::default(); 2], [cmd0()[0]; 2]);
        let stop = AtomicBool::new(false);
        let mut obs = Count::default();
        let out = run(&mut dev, law(), &SPEC, &stop, &mut st, &mut cmd, &mut obs).expect("ok");
        assert_eq!(
            out.error(),
            Some(&RunError::JointCount {
                device: 2,
                controller: 1
            })
        );
        assert!(out.error().is_some_and(RunError::before_start));
        assert!(!dev.ever_enabled);
        assert_eq!((dev.reads, dev.commands, obs.ticks), (0, 0, 0));
        // Buffers of the wrong length: the same, typed.
        let mut dev = Counter::new(1);
        let mut st3 = [JointState::default(); 3];
        let out = run(&mut dev, law(), &SPEC, &stop, &mut st3, &mut cmd0(), ()).expect("ok");
        assert_eq!(
            out.error(),
            Some(&RunError::BufferLength {
                buffer: Buffer::States,
                len: 3,
                joints: 1
            })
        );
        assert!(!dev.ever_enabled);
    }

    #[test]
    fn tolerated_transient_reads_are_counted_as_missed() {
        let mut dev = Counter::new(1);
        dev.fail_reads = &[
            (10, ErrorKind::Timeout),
            (11, ErrorKind::Protocol),
            (50, ErrorKind::Timeout),
        ];
        let spec = RunSpec {
            tolerated_read_errors: 2,
            ..SPEC
        };
        let mut obs = Count::default();
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(false);
        let out = run(&mut dev, law(), &spec, &stop, &mut st, &mut cmd, &mut obs).expect("ok");
        assert!(out.completed());
        assert_eq!((out.ticks, out.missed), (98, 3));
        assert_eq!((obs.ticks, obs.failed_reads), (98, 3));
        assert_eq!(obs.last_kind, Some(ErrorKind::Timeout));
        assert_eq!(dev.commands, 97);
        // Three in a row with two tolerated: the third ends the run.
        let mut dev = Counter::new(1);
        dev.fail_reads = &[
            (10, ErrorKind::Timeout),
            (11, ErrorKind::Timeout),
            (12, ErrorKind::Timeout),
        ];
        let out = run(&mut dev, law(), &spec, &stop, &mut st, &mut cmd, ()).expect("ok");
        assert_eq!(out.missed, 2);
        assert_eq!(out.error().map(RunError::t_ns), Some(12_000_000));
        // A kind that is not transient is never tolerated.
        let mut dev = Counter::new(1);
        dev.fail_reads = &[(10, ErrorKind::Limit)];
        let out = run(&mut dev, law(), &spec, &stop, &mut st, &mut cmd, ()).expect("ok");
        assert_eq!((out.missed, out.ticks), (0, 10));
        assert_eq!(out.error().map(RunError::kind), Some(ErrorKind::Limit));
    }

    #[test]
    fn tuple_observers_both_see_every_tick() {
        let mut dev = Counter::new(1);
        dev.fail_reads = &[(3, ErrorKind::Timeout)];
        let spec = RunSpec {
            tolerated_read_errors: 1,
            ..SPEC
        };
        let (mut a, mut b, mut c) = (Count::default(), Count::default(), Count::default());
        let (mut st, mut cmd) = ([JointState::default()], cmd0());
        let stop = AtomicBool::new(false);
        let out = run(
            &mut dev,
            law(),
            &spec,
            &stop,
            &mut st,
            &mut cmd,
            (&mut a, &mut b),
        )
        .expect("ok");
        assert_eq!(out.ticks, 100);
        for o in [&a, &b] {
            assert_eq!((o.ticks, o.commanded, o.failed_reads), (100, 99, 1));
        }
        // A 3-tuple; the second fails: its error comes back as Second(First(_)).
        b.fail_at = Some(7);
        let mut dev = Counter::new(1);
        let err = run(
            &mut dev,
            law(),
            &SPEC,
            &stop,
            &mut st,
            &mut cmd,
            (&mut a, &mut b, &mut c),
        )
        .expect_err("b fails");
        assert_eq!(err, Either::Second(Either::First("disk full")));
        assert_eq!(c.ticks, 7);
        assert!(!dev.enabled);
    }

    #[test]
    fn read_only_enables_and_commands_nothing_and_counts_overruns() {
        let mut dev = Counter::new(2);
        dev.lag_ns = 1_500_000; // every read takes 1.5 periods
        dev.fail_reads = &[(2, ErrorKind::Other)];
        let spec = RunSpec {
            tolerated_read_errors: 3,
            tolerate: Tolerate::AllButDisconnected,
            ..RunSpec::new(1_000_000, 9_000_000)
        };
        let mut obs = Count::default();
        let mut st = [JointState::default(); 2];
        let stop = AtomicBool::new(false);
        let out = read_only(&mut dev, &spec, &stop, &mut st, &mut obs).expect("ok");
        assert!(out.completed());
        assert_eq!((out.ticks, out.missed, out.overruns), (9, 1, 10));
        assert_eq!((obs.ticks, obs.commanded, obs.failed_reads), (9, 0, 1));
        assert!(!dev.ever_enabled);
        assert_eq!(dev.commands, 0);
    }

    #[test]
    fn run_error_messages_name_what_failed() {
        use core::fmt::Write as _;
        struct Buf([u8; 128], usize);
        impl fmt::Write for Buf {
            fn write_str(&mut self, s: &str) -> fmt::Result {
                let end = self.1 + s.len();
                self.0
                    .get_mut(self.1..end)
                    .ok_or(fmt::Error)?
                    .copy_from_slice(s.as_bytes());
                self.1 = end;
                Ok(())
            }
        }
        let e: RunError<StubError, Infallible> = RunError::Device {
            t_ns: 5,
            op: DeviceOp::Command,
            error: StubError(ErrorKind::Limit),
        };
        let mut b = Buf([0; 128], 0);
        write!(b, "{e}").expect("fits");
        assert_eq!(
            core::str::from_utf8(&b.0[..b.1]).expect("utf8"),
            "commanding the joints at t = 5 ns: stub failed (limit)"
        );
    }
}
