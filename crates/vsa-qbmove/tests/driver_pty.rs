//! A smoke layer: the driver over a real pseudo-terminal, in real time, against the virtual
//! firmware's pty server (`vsa_sim::qbmove::serve`).
//!
//! The driver's behaviour is tested in `driver_virtual.rs` (virtual time, deterministic); these
//! few tests check what only a real port has: opening by path, exclusive access, typed open
//! errors, the serial transport's past-deadline read, wall-clock round trips, and a whole
//! session of the `hal::Actuator` over the wire.
#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use vsa_core::hal::{Actuator, Clock, Error as _, ErrorKind, JointCommand, JointState};
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::device::Device;
use vsa_qbmove::error::{Error, OpenErrorKind};
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, SerialTransport, Transport};
use vsa_sim::qbmove::{ServeConfig, VirtualBusServer, serve};

/// The tests measure real time: run them one at a time (2 cores).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn test_config() -> BusConfig {
    BusConfig {
        // A pseudo-terminal on a loaded 2-core machine needs more than qbAPI's 4 ms.
        reply_timeout: Duration::from_millis(100),
        quiet_gap: Duration::from_millis(20),
        long_first_byte_timeout: Duration::from_millis(300),
        scan_timeout: Duration::from_millis(30),
        ..BusConfig::default()
    }
}

fn server(ids: &[u8]) -> VirtualBusServer {
    serve(ServeConfig::with_ids(ids)).unwrap()
}

#[test]
fn open_errors_are_typed_and_a_pty_opens_by_path() {
    let _serial = one_at_a_time();
    let e = Bus::open("/dev/no-such-qbmove-port", BaudRate::B2000000).unwrap_err();
    match &e {
        Error::Open { path, kind, .. } => {
            assert_eq!(path, "/dev/no-such-qbmove-port");
            assert_eq!(*kind, OpenErrorKind::NotFound);
        }
        other => panic!("{other}"),
    }
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(e.to_string().contains("/dev/no-such-qbmove-port"));

    let server = server(&[1]);
    let path = server.path().to_owned();
    let mut bus = Bus::open_with(&path, BaudRate::B2000000, test_config()).unwrap();
    assert_eq!(bus.port_name(), Some(path.as_str()));
    assert_eq!(bus.latency_timer_ms(), None); // a pty has no latency timer
    bus.ping(1).unwrap();
    // §5 golden request and reply bytes over the wire.
    assert_eq!(bus.last_request().unwrap().bytes_written, 6);
    assert_eq!(bus.last_request().unwrap().bytes_read, 6);
    // Exclusive: a second open of the same port fails as busy.
    let e = Bus::open(&path, BaudRate::B460800).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Open {
                kind: OpenErrorKind::Busy,
                ..
            }
        ),
        "{e}"
    );
    drop(bus);
    assert_eq!(server.stop().unwrap().requests, 1);
}

/// The real pty transport under a thread that is descheduled through every wait: each read
/// starts only after its deadline has passed.
struct Descheduled(SerialTransport);

impl Transport for Descheduled {
    type Error = std::io::Error;
    type Instant = Instant;
    fn now(&self) -> Instant {
        self.0.now()
    }
    fn wait_until(&mut self, deadline: Instant) {
        self.0.wait_until(deadline)
    }
    fn is_timeout_error(e: &std::io::Error) -> bool {
        SerialTransport::is_timeout_error(e)
    }
    fn discard_input(&mut self) -> std::io::Result<usize> {
        self.0.discard_input()
    }
    fn write_frame(&mut self, frame: &[u8]) -> std::io::Result<()> {
        self.0.write_frame(frame)
    }
    fn read_until(&mut self, buf: &mut [u8], deadline: Instant) -> std::io::Result<usize> {
        std::thread::sleep(
            deadline.saturating_duration_since(Instant::now()) + Duration::from_millis(20),
        );
        self.0.read_until(buf, deadline)
    }
    fn set_baud_rate(&mut self, baud: u32) -> std::io::Result<()> {
        self.0.set_baud_rate(baud)
    }
}

#[test]
fn a_reply_that_arrived_while_the_caller_was_descheduled_is_not_a_timeout() {
    let _serial = one_at_a_time();
    let server = server(&[1]);
    let port = serialport::new(server.path(), 2_000_000)
        .timeout(Duration::from_millis(10))
        .open_native()
        .unwrap();
    let transport = Descheduled(SerialTransport::new(Box::new(port)));
    let mut bus = Bus::with_config(transport, test_config());
    bus.set_reply_timeout(Duration::from_millis(1));
    // The reply is in the buffer 20 ms before the (late) read: it is taken.
    Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(bus.stats().timeouts, 0);
    // A cube that did not answer still times out (the late read does not wait).
    assert!(matches!(
        Device::new(9).ping(&mut bus),
        Err(Error::Timeout { id: 9, .. })
    ));
    assert_eq!(bus.stats().timeouts, 1);
}

#[test]
fn round_trip_times_over_a_pty() {
    let _serial = one_at_a_time();
    let server = server(&[1]);
    let mut bus = Bus::open_with(server.path(), BaudRate::B2000000, test_config()).unwrap();
    let d = Device::new(1);
    let n = 1000;
    let mut t: Vec<Duration> = (0..n)
        .map(|_| {
            d.get_measurements(&mut bus).unwrap();
            bus.last_request().unwrap().elapsed
        })
        .collect();
    t.sort();
    let q = |p: f64| t[((n as f64 - 1.0) * p) as usize];
    eprintln!(
        "GET_MEASUREMENTS round trip over a pty, {n} requests: median {:?}, p90 {:?}, p99 {:?}, max {:?}",
        q(0.5),
        q(0.9),
        q(0.99),
        t[n - 1]
    );
    assert_eq!(bus.stats().failures, 0);
    // Never faster than the firmware's 100 µs latency and the 12-byte reply at 2 Mbaud (the
    // server takes the request as arrived when it reads it).
    assert!(t[0] >= Duration::from_micros(160), "{:?}", t[0]);
}

/// Whether `cond` holds within a second (polled every millisecond).
fn eventually(cond: impl Fn() -> bool) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(1) {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    cond()
}

#[test]
fn a_session_over_a_pty_connects_enables_reads_commands_and_switches_off() {
    let _serial = one_at_a_time();
    let server = server(&[1, 2]);
    let bus = Bus::open_with(server.path(), BaudRate::B2000000, test_config()).unwrap();
    let mut cubes = QbmoveBus::connect(bus, &[1, 2], QbmoveBusConfig::default()).unwrap();
    cubes.set_enabled(true).unwrap();
    // The server's snapshot follows the firmware's cycles: on a loaded machine it lags the
    // reply by a few milliseconds.
    assert!(
        eventually(|| server.snapshot().iter().all(|c| c.motors_on)),
        "{:?}",
        server.snapshot()
    );
    let mut states = [JointState::default(); 2];
    let hold = [JointCommand::EquilibriumPreset {
        equilibrium_rad: 0.2,
        preset_rad: 0.1,
    }; 2];
    let start = cubes.now_ns();
    for k in 1..=100 {
        cubes.read(&mut states).unwrap();
        cubes.command(&hold).unwrap();
        cubes.wait_until_ns(start + k * 5_000_000);
    }
    // Half a second of wall-clock time on the transport's clock.
    assert!(cubes.now_ns() - start >= 500_000_000);
    assert!(
        (states[1].equilibrium_rad() - 0.2).abs() < 0.02,
        "{states:?}"
    );
    cubes.shutdown().unwrap();
    // Give the server a cycle and a snapshot.
    std::thread::sleep(Duration::from_millis(5));
    assert!(eventually(|| server
        .snapshot()
        .iter()
        .all(|c| !c.motors_on)));
    assert_eq!(cubes.bus().stats().failures, 0);
}
