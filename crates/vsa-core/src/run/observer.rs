//! What a run shows its observers: every tick, every failed read; observers compose.

use core::convert::Infallible;
use core::fmt;

use crate::hal::{self, ErrorKind, JointCommand, JointState};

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
    /// The commands sent this tick; `None` on the final, read-only tick and in [`read_only`](super::read_only)
    /// runs.
    pub commands: Option<&'a [JointCommand]>,
    /// How long the tick's parts took, on the device's clock.
    pub timing: TickTiming,
}

/// How long one tick took, measured with the device's [`Clock`](crate::hal::Clock) (ns). On a
/// simulator, whose clock only moves when the loop waits, the period is the control period and
/// every part takes 0 ns (unless the device models a delay); on a bus it is wall-clock time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TickTiming {
    /// Time from the previous tick's start (observed or missed) to this one's (ns); 0 on the
    /// first tick. The schedule is fixed (`start + k·T`), so a late tick is followed by a short
    /// period, never by a shifted schedule.
    pub period_ns: u64,
    /// Reading every joint (ns).
    pub read_ns: u64,
    /// The controller's step (ns); 0 when nothing was commanded (the last tick, read-only
    /// runs).
    pub control_ns: u64,
    /// Commanding every joint (ns); 0 when nothing was commanded.
    pub write_ns: u64,
    /// Whether read, control and write ended after the next tick was due, `start + (k + 1)·T`.
    /// [`RunOutcome::overruns`](super::RunOutcome::overruns) also counts ticks that the
    /// observers made late.
    pub overrun: bool,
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
    /// `true`: the tick is skipped and the run goes on ([`RunOutcome::missed`](super::RunOutcome::missed)); `false`: this
    /// error ends the run.
    pub tolerated: bool,
}

impl FailedRead<'_> {
    /// The error's kind.
    pub fn kind(&self) -> ErrorKind {
        self.error.kind()
    }
}

/// Receives every tick: meters, log sinks, progress bars. See the [module docs](crate::run) for how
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
    #[inline]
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
    #[inline]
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
    #[inline]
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
