//! Tests of the tick loop on a small counting device.

use super::*;
use crate::control::PerJoint;
use crate::control::damping::DampingLaw;
use crate::hal;
use crate::hal::{Interval, JointLimits};
use core::fmt;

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
    /// Clock advance per command (ns).
    command_lag_ns: u64,
    /// Wait number → how late (ns) the clock wakes up after that deadline; the other waits
    /// wake up `jitter_ns · (n mod 7) / 7` late.
    late_wakeups: &'static [(u64, u64)],
    jitter_ns: u64,
    /// The deadlines the loop waited for, in order (the first 256).
    deadlines: [u64; 256],
    waits: usize,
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
            command_lag_ns: 0,
            late_wakeups: &[],
            jitter_ns: 0,
            deadlines: [0; 256],
            waits: 0,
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
        self.now_ns += self.command_lag_ns;
        Ok(())
    }
}

impl Clock for Counter {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }
    fn wait_until_ns(&mut self, deadline_ns: u64) {
        let n = self.waits as u64;
        if let Some(d) = self.deadlines.get_mut(self.waits) {
            *d = deadline_ns;
        }
        self.waits += 1;
        if self.now_ns >= deadline_ns {
            return; // a deadline in the past returns at once
        }
        let late = match self.late_wakeups.iter().find(|(i, _)| *i == n) {
            Some(&(_, late)) => late,
            None => self.jitter_ns * (n % 7) / 7,
        };
        self.now_ns = deadline_ns + late;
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

/// Records every tick's timing (the first 128) and the ticks' start jitter.
struct Timings {
    ticks: usize,
    timing: [TickTiming; 128],
    t_ns: [u64; 128],
    started_ns: [u64; 128],
}
impl Default for Timings {
    fn default() -> Self {
        Self {
            ticks: 0,
            timing: [TickTiming::default(); 128],
            t_ns: [0; 128],
            started_ns: [0; 128],
        }
    }
}
impl Observer for Timings {
    type Error = Infallible;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Infallible> {
        if let (Some(t), Some(due), Some(s)) = (
            self.timing.get_mut(self.ticks),
            self.t_ns.get_mut(self.ticks),
            self.started_ns.get_mut(self.ticks),
        ) {
            (*t, *due, *s) = (tick.timing, tick.t_ns, tick.started_ns);
        }
        self.ticks += 1;
        Ok(())
    }
}

#[test]
fn the_schedule_is_a_deadline_schedule_that_does_not_drift_under_jitter_and_late_wakeups() {
    const T: u64 = 1_000_000;
    let mut dev = Counter::new(1);
    // Each wake-up up to 0.6 periods late; wake-up 40 comes 2.5 periods late.
    dev.jitter_ns = 600_000;
    dev.late_wakeups = &[(40, 2_500_000)];
    dev.lag_ns = 100_000; // a read takes 0.1 ms
    dev.command_lag_ns = 50_000; // a command 0.05 ms
    let spec = RunSpec::new(T, 100 * T);
    let mut obs = Timings::default();
    let (mut st, mut cmd) = ([JointState::default()], cmd0());
    let stop = AtomicBool::new(false);
    let out = run(&mut dev, law(), &spec, &stop, &mut st, &mut cmd, &mut obs).expect("ok");
    assert!(out.completed());
    assert_eq!(out.ticks, 101);
    // Tick k waited for start + k·T, whatever the wake-ups before it did.
    assert_eq!(dev.waits, 101);
    for (k, &d) in dev.deadlines[..101].iter().enumerate() {
        assert_eq!(d, k as u64 * T, "deadline of tick {k}");
    }
    for k in 0..101 {
        assert_eq!(obs.t_ns[k], k as u64 * T);
        let late = obs.started_ns[k] - obs.t_ns[k];
        let expected = match k {
            40 => 2_500_000,
            // Caught up: tick 41 starts when 40 ended (its deadline had passed), 42 likewise.
            41 => 2_500_000 + 150_000 - T,
            42 => 2_500_000 + 2 * 150_000 - 2 * T,
            _ => 600_000 * (k as u64 % 7) / 7,
        };
        assert_eq!(late, expected, "start of tick {k}: late by {late} ns");
        let t = obs.timing[k];
        assert_eq!(t.read_ns, 100_000, "tick {k}");
        if k < 100 {
            assert_eq!((t.control_ns, t.write_ns), (0, 50_000), "tick {k}");
        } else {
            assert_eq!(
                (t.control_ns, t.write_ns),
                (0, 0),
                "the last tick only reads"
            );
        }
        // The period is the difference of the starts; over the run they add up to the span.
        if k == 0 {
            assert_eq!(t.period_ns, 0);
        } else {
            assert_eq!(t.period_ns, obs.started_ns[k] - obs.started_ns[k - 1]);
        }
        assert_eq!(t.overrun, matches!(k, 40 | 41), "overrun flag of tick {k}");
    }
    let span: u64 = obs.timing[1..101].iter().map(|t| t.period_ns).sum();
    assert_eq!(span, obs.started_ns[100] - obs.started_ns[0]);
    // Tick 40 ends 1.65 periods late, tick 41 0.8 periods past its successor's due time; 42
    // ends before 43 is due.
    assert_eq!(out.overruns, 2);
}
