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
