//! The virtual qbmove over a real pseudo-terminal: a client opens the server's slave path at
//! 2 Mbaud as it would a `/dev/ttyUSB0`, writes frames made by vsa-qbmove's codec and reads the
//! replies with its `Decoder`.
#![cfg(unix)]
#![allow(clippy::unwrap_used)]

use serialport::{SerialPort, TTYPort};
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};
use vsa_qbmove::codec::{DecodeError, Decoder, Frame, MAX_FRAME, Request};
use vsa_sim::qbmove::{Counters, FaultConfig, ServeConfig, SplitMix64, VirtualBusServer, serve};

/// The tests measure real time: run them one at a time (2 cores).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn open(server: &VirtualBusServer) -> TTYPort {
    serialport::new(server.path(), 2_000_000)
        .timeout(Duration::from_millis(10))
        .open_native()
        .expect("open the pty slave")
}

fn frame(r: Request<'_>, id: u8) -> Vec<u8> {
    let mut b = [0u8; MAX_FRAME];
    let n = r.encode(id, &mut b).expect("fits");
    b[..n].to_vec()
}

#[derive(Debug, PartialEq)]
enum Outcome {
    Frame(Frame),
    Error(DecodeError),
    Timeout,
}

/// Write `bytes`, then read until the decoder gives a frame or an error, or `timeout` passes.
fn transact(port: &mut TTYPort, bytes: &[u8], timeout: Duration) -> Outcome {
    if !bytes.is_empty() {
        // Like qbAPI: throw away whatever is waiting before writing.
        port.clear(serialport::ClearBuffer::Input).expect("clear");
        port.write_all(bytes).expect("write");
    }
    let mut dec = Decoder::new();
    let deadline = Instant::now() + timeout;
    let mut buf = [0u8; 256];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Outcome::Timeout;
        }
        port.set_timeout(left).expect("timeout");
        match port.read(&mut buf) {
            Ok(n) => {
                let mut rest = &buf[..n];
                while !rest.is_empty() {
                    let (used, ev) = dec.push_slice(rest);
                    rest = &rest[used..];
                    match ev {
                        Some(Ok(f)) => return Outcome::Frame(f),
                        Some(Err(e)) => return Outcome::Error(e),
                        None => {}
                    }
                }
            }
            Err(e) if e.kind() == ErrorKind::TimedOut => return Outcome::Timeout,
            Err(e) => panic!("read: {e}"),
        }
    }
}

/// Read until the line is quiet for `quiet` (for GET_INFO and GET_PARAM_LIST).
fn read_until_quiet(port: &mut TTYPort, quiet: Duration) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    port.set_timeout(quiet).expect("timeout");
    loop {
        match port.read(&mut buf) {
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::TimedOut => return out,
            Err(e) => panic!("read: {e}"),
        }
    }
}

/// Reads until `done` holds for what arrived or `deadline` passes, then for as long as bytes keep
/// coming within `quiet` (so a reply longer than expected is seen whole). A loaded machine may
/// pause the server for longer than any fixed quiet gap; the deadline bounds the wait instead.
fn read_until(port: &mut TTYPort, done: impl Fn(&[u8]) -> bool) -> Vec<u8> {
    let start = Instant::now();
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    port.set_timeout(Duration::from_millis(10))
        .expect("timeout");
    while !done(&out) && start.elapsed() < Duration::from_secs(2) {
        match port.read(&mut buf) {
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::TimedOut => {}
            Err(e) => panic!("read: {e}"),
        }
    }
    out.extend(read_until_quiet(port, Duration::from_millis(30)));
    out
}

fn quantile(v: &mut [Duration], q: f64) -> Duration {
    v.sort();
    v[((v.len() - 1) as f64 * q) as usize]
}

#[test]
fn replies_over_the_pty_match_the_fact_sheet_and_respect_latency_and_pacing() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let mut port = open(&server);
    let t = Duration::from_millis(20);
    let Outcome::Frame(pong) = transact(&mut port, &frame(Request::Ping, 1), t) else {
        panic!("no pong");
    };
    let mut bytes = [0u8; MAX_FRAME];
    let n = pong.encode(&mut bytes).expect("fits");
    assert_eq!(&bytes[..n], &[0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
    // Set-type commands: nothing comes back.
    assert_eq!(
        transact(&mut port, &frame(Request::Activate(true), 1), t),
        Outcome::Timeout
    );
    // GET_PARAM_LIST: LEN byte 0x7F, 1151-byte body, paced (≈ 5.8 ms of wire time).
    port.write_all(&frame(Request::GetParamList, 1))
        .expect("write");
    let start = Instant::now();
    let list = read_until(&mut port, |b| b.len() >= 4 + 1151);
    assert_eq!(list.len(), 4 + 1151);
    assert_eq!(&list[..4], &[0x3A, 0x3A, 0x01, 0x7F]);
    assert!(
        start.elapsed() >= Duration::from_micros(5_800),
        "{:?}",
        start.elapsed()
    );
    // GET_INFO: raw text with the max stiffness.
    port.write_all(&frame(Request::GetInfo(0), 1))
        .expect("write");
    let info = String::from_utf8(read_until(&mut port, |b| {
        b.windows(21).any(|w| w == b"Max stiffness: 3000\r\n")
    }))
    .expect("ascii");
    assert!(info.contains("Max stiffness: 3000\r\n"), "{info}");

    // Round trips of GET_MEASUREMENTS: never earlier than the model allows (100 µs latency after
    // the request has been read, 12 reply bytes at 5 µs: 160 µs; the pty's own delivery time
    // stands in for the request's 30 µs on the wire).
    let mut rtt = Vec::new();
    for _ in 0..500 {
        let req = frame(Request::GetMeasurements, 1);
        let t0 = Instant::now();
        let out = transact(&mut port, &req, t);
        rtt.push(t0.elapsed());
        assert!(
            matches!(out, Outcome::Frame(ref f) if f.payload().len() == 6),
            "{out:?}"
        );
    }
    let (min, median, p99) = (
        quantile(&mut rtt, 0.0),
        quantile(&mut rtt, 0.5),
        quantile(&mut rtt, 0.99),
    );
    eprintln!(
        "GET_MEASUREMENTS round trip over the pty: min {min:?}, median {median:?}, p99 {p99:?}"
    );
    assert!(min >= Duration::from_micros(160), "too early: {min:?}");
    let c = server.stop().expect("clean stop");
    eprintln!(
        "writes {} late by {} µs on average, {} µs at most",
        c.writes,
        c.mean_write_late_ns() / 1000,
        c.write_late_max_ns / 1000
    );
    assert_eq!(c.requests, 504);
    assert_eq!(c.replies_sent, 503);
    assert_eq!(c.collisions, 0);
}

#[test]
fn three_cubes_read_and_commanded_every_tick_at_1_khz_by_a_busy_polling_server() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig {
        busy_poll: true,
        ..ServeConfig::with_ids(&[1, 2, 3])
    })
    .expect("pty");
    let mut port = open(&server);
    let t = Duration::from_millis(20);
    for id in 1..=3 {
        port.write_all(&frame(Request::Activate(true), id))
            .expect("write");
    }
    std::thread::sleep(Duration::from_millis(5));
    let ticks = 500;
    let mut per_tick = Vec::new();
    let mut missed = 0;
    let start = Instant::now();
    for k in 0..ticks {
        let t0 = Instant::now();
        for id in 1..=3u8 {
            if !matches!(
                transact(&mut port, &frame(Request::GetMeasurements, id), t),
                Outcome::Frame(f) if f.id == id
            ) {
                missed += 1;
            }
        }
        for id in 1..=3u8 {
            let cmd = Request::SetPosStiff {
                position: (k % 100) as i16 * 10,
                stiffness: 16383,
            };
            port.write_all(&frame(cmd, id)).expect("write");
        }
        per_tick.push(t0.elapsed());
        // Hold the 1 kHz schedule when there is time left.
        let next = start + Duration::from_millis(k + 1);
        while Instant::now() < next {
            std::hint::spin_loop();
        }
    }
    let min = quantile(&mut per_tick, 0.0);
    let median = quantile(&mut per_tick, 0.5);
    let p90 = quantile(&mut per_tick, 0.9);
    eprintln!(
        "3 cubes × (GET_MEASUREMENTS + SET_POS_STIFF) per tick: median {median:?}, p90 {p90:?}"
    );
    assert_eq!(missed, 0);
    // Busy polling does not make replies leave before their time (3 × 160 µs).
    assert!(min >= Duration::from_micros(480), "too early: {min:?}");
    let snap = server.snapshot();
    assert!(snap.iter().all(|c| c.motors_on), "{snap:?}");
    let c = server.stop().expect("clean stop");
    assert_eq!(c.collisions, 0, "the client waited for every reply");
}

#[test]
fn faults_hit_at_their_rates_and_no_corrupted_value_is_accepted() {
    let _serial = one_at_a_time();
    let mut config = ServeConfig::with_ids(&[1]);
    config.faults = FaultConfig::parse("drop=0.05,corrupt=0.01,seed=7").expect("valid");
    let server = serve(config).expect("pty");
    let mut port = open(&server);
    // Requests whose replies are known exactly (motors off, references 0).
    let requests = [
        (Request::Ping, vec![0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]),
        (
            Request::GetActivate,
            vec![0x3A, 0x3A, 0x01, 0x03, 0x81, 0x00, 0x81],
        ),
        (
            Request::GetInputs,
            vec![0x3A, 0x3A, 0x01, 0x06, 0x83, 0, 0, 0, 0, 0x83],
        ),
        (
            Request::GetCurrents,
            vec![0x3A, 0x3A, 0x01, 0x06, 0x85, 0, 0, 0, 0, 0x85],
        ),
    ];
    let n = 2000;
    let (mut ok, mut errors, mut timeouts, mut stale) = (0u64, 0u64, 0u64, 0u64);
    for k in 0..n {
        let (req, expected) = &requests[k % requests.len()];
        let mut outcome = transact(&mut port, &frame(*req, 1), Duration::from_millis(15));
        // A reply to an earlier request that came after its timeout (the machine stalled):
        // skip it, as a client checking the echoed command does, and read on.
        while let Outcome::Frame(f) = &outcome
            && f.command != expected[4]
        {
            stale += 1;
            outcome = transact(&mut port, &[], Duration::from_millis(15));
        }
        match outcome {
            Outcome::Frame(f) => {
                let mut b = [0u8; MAX_FRAME];
                let len = f.encode(&mut b).expect("fits");
                assert_eq!(&b[..len], &expected[..], "a wrong reply was accepted");
                ok += 1;
            }
            Outcome::Error(DecodeError::BadChecksum { .. }) => errors += 1,
            Outcome::Error(e) => panic!("corruption not caught by the checksum: {e:?}"),
            Outcome::Timeout => timeouts += 1,
        }
    }
    let c = server.stop().expect("clean stop");
    eprintln!(
        "faults: {c:?}; client: {ok} ok, {errors} bad checksums, {timeouts} timeouts, {stale} late"
    );
    assert_eq!(c.requests, n as u64);
    // Every reply is accounted for: dropped ones time out, corrupted ones fail the checksum.
    // (A stalled machine may turn a few sent replies into timeouts: then only bounds hold.)
    assert!(timeouts >= c.replies_dropped, "{c:?}");
    let late = timeouts - c.replies_dropped;
    assert!(late <= 3, "{late} replies came after 15 ms: {c:?}");
    if late == 0 {
        assert_eq!(c.replies_sent, ok + errors, "{c:?}");
        assert_eq!(c.replies_corrupted, errors, "{c:?}");
    }
    // Binomial, 4 σ: drops 100 ± 39 of 2000; corruptions 19 ± 17 of the ~1900 sent.
    assert!((61..=139).contains(&c.replies_dropped), "{c:?}");
    assert!((2..=36).contains(&c.replies_corrupted), "{c:?}");
}

#[test]
fn a_disconnect_is_seen_by_the_client_as_an_error() {
    let _serial = one_at_a_time();
    let mut config = ServeConfig::with_ids(&[1]);
    config.faults = FaultConfig::parse("disconnect=after:10").expect("valid");
    let server = serve(config).expect("pty");
    let mut port = open(&server);
    for _ in 0..9 {
        assert!(matches!(
            transact(
                &mut port,
                &frame(Request::Ping, 1),
                Duration::from_millis(20)
            ),
            Outcome::Frame(_)
        ));
    }
    port.write_all(&frame(Request::Ping, 1)).expect("write");
    let deadline = Instant::now() + Duration::from_secs(1);
    let mut buf = [0u8; 64];
    let seen = loop {
        assert!(Instant::now() < deadline, "no hang-up seen");
        port.set_timeout(Duration::from_millis(20))
            .expect("timeout");
        match port.read(&mut buf) {
            Ok(0) => break "end of file".to_owned(),
            Ok(n) => panic!("the 10th request was answered: {:02X?}", &buf[..n]),
            Err(e) if e.kind() == ErrorKind::TimedOut => continue,
            Err(e) => break e.to_string(),
        }
    };
    eprintln!("client saw: {seen}");
    let c = server.counters();
    assert!(c.disconnected);
    assert_eq!((c.requests, c.replies_sent), (10, 9));
    let t0 = Instant::now();
    while server.is_running() {
        assert!(
            t0.elapsed() < Duration::from_secs(1),
            "thread still running"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    server.stop().expect("clean stop");
}

#[test]
fn the_plant_moves_over_the_wire() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let mut port = open(&server);
    let t = Duration::from_millis(20);
    port.write_all(&frame(Request::Activate(true), 1))
        .expect("write");
    std::thread::sleep(Duration::from_millis(3));
    port.write_all(&frame(
        Request::SetPosStiff {
            position: 1000,
            stiffness: 32767,
        },
        1,
    ))
    .expect("write");
    std::thread::sleep(Duration::from_millis(200));
    let Outcome::Frame(f) = transact(&mut port, &frame(Request::GetMeasurements, 1), t) else {
        panic!("no measurements");
    };
    let p = f.payload();
    let m = [
        i16::from_be_bytes([p[0], p[1]]),
        i16::from_be_bytes([p[2], p[3]]),
        i16::from_be_bytes([p[4], p[5]]),
    ];
    // pos 2000, s = 5999 internal: m1 = 3999.5, m2 = −1999.5 wire ticks, reached after 0.2 s
    // (> 2 servo times), quantized to 8 ticks, ±8 noise.
    assert!((i32::from(m[0]) - 4000).abs() <= 24, "{m:?}");
    assert!((i32::from(m[1]) + 2000).abs() <= 24, "{m:?}");
    // The shaft follows the equilibrium (1000), still ringing.
    assert!(m[2] > 300, "{m:?}");
    // The server's plant runs on its own thread in wall-clock time: under load it may be a
    // tick or two behind the client's sleep, so wait (bounded) for it to pass 0.2 s.
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    let mut snap = server.snapshot();
    while snap[0].t_secs <= 0.2 && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
        snap = server.snapshot();
    }
    assert!(snap[0].motors_on && snap[0].t_secs > 0.2, "{snap:?}");
    server.stop().expect("clean stop");
}

#[test]
fn delayed_replies_come_late_and_a_client_can_reconnect() {
    let _serial = one_at_a_time();
    let mut config = ServeConfig::with_ids(&[1]);
    config.faults = FaultConfig::parse("delay=0.5:3ms,seed=1").expect("valid");
    let server = serve(config).expect("pty");
    let (mut delayed, mut stalled) = (0, 0);
    for _session in 0..2 {
        // serialport clears the pty's exclusive flag when it closes (the server would too).
        let mut port = open(&server);
        for _ in 0..20 {
            let before = server.counters().replies_delayed;
            let t0 = Instant::now();
            let out = transact(
                &mut port,
                &frame(Request::Ping, 1),
                Duration::from_millis(20),
            );
            let took = t0.elapsed();
            assert!(matches!(out, Outcome::Frame(_)), "{out:?}");
            // The server counts a delay when it queues the reply, before the client reads it.
            if server.counters().replies_delayed > before {
                delayed += 1;
                assert!(
                    took >= Duration::from_millis(3),
                    "a delayed reply in {took:?}"
                );
            } else if took >= Duration::from_millis(3) {
                // Not delayed, yet late: the machine stalled (a 4 ms scheduler tick under load).
                stalled += 1;
            }
        }
    }
    let c = server.stop().expect("clean stop");
    assert_eq!(c.replies_delayed, delayed);
    assert!(
        stalled <= 4,
        "{stalled} of 40 undelayed replies came after 3 ms"
    );
    assert!((8..=32).contains(&delayed), "{delayed} of 40 delayed");
}

#[test]
fn an_impact_hits_after_the_client_activates_not_after_the_server_starts() {
    let _serial = one_at_a_time();
    let mut config = ServeConfig::with_ids(&[1]);
    let (id, impact) = ServeConfig::parse_impact("id=1,at=0.05s,impulse=0.0683").expect("valid");
    config.set_impact(id, impact).expect("served");
    let server = serve(config).expect("pty");
    // Long past `at` from the start of the server: nothing, since nothing activated the cube.
    std::thread::sleep(Duration::from_millis(300));
    assert!(server.applied_impacts().is_empty());
    let before = server.snapshot()[0];
    assert!(
        before.t_secs > 0.1 && before.shaft_rad_per_sec == 0.0,
        "{before:?}"
    );
    let mut port = open(&server);
    port.write_all(&frame(Request::Activate(true), 1))
        .expect("write");
    let deadline = Instant::now() + Duration::from_secs(10);
    let applied = loop {
        let applied = server.applied_impacts();
        if !applied.is_empty() || Instant::now() > deadline {
            break applied;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(applied.len(), 1, "{applied:?}");
    let hit = applied[0];
    assert_eq!((hit.id, hit.activation), (1, 1));
    assert_eq!(hit.since_activation_secs, 0.05);
    // The activation came after `before` was taken, so the hit is at least `at` after it.
    assert!(hit.at_secs >= before.t_secs + 0.05, "{hit:?} vs {before:?}");
    assert!(server.snapshot()[0].motors_on);
    server.stop().expect("clean stop");
}

// ---- Clients that come and go ----

/// Open `path` as a client without privileges does (root ignores the exclusive flag): as the
/// user nobody (65534) when the tests run as root, else as the tests' user. `Err` holds the
/// shell's message.
fn open_unprivileged(path: &str) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    let mut sh = std::process::Command::new("sh");
    sh.arg("-c").arg("exec 3<>\"$0\"").arg(path);
    if rustix::process::geteuid().is_root() {
        // The slave is the server's (mode 0620): let nobody at it.
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o666)).expect("chmod");
        sh.uid(65534).gid(65534);
    }
    let out = sh.output().expect("run sh");
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).trim().to_owned())
    }
}

/// Wait (up to 5 s) until the server's counters satisfy `done`.
fn wait_for(server: &VirtualBusServer, what: &str, done: impl Fn(&Counters) -> bool) -> Counters {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let c = server.counters();
        if done(&c) {
            return c;
        }
        assert!(Instant::now() < deadline, "{what}: {c:?}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A client that opens the port as qbAPI does on Linux (`open`, then `ioctl(TIOCEXCL)`, and
/// never `TIOCNXCL`).
fn open_and_lock(path: &str) -> rustix::fd::OwnedFd {
    use rustix::fs::{Mode, OFlags};
    let fd = rustix::fs::open(
        path,
        OFlags::RDWR | OFlags::NOCTTY | OFlags::NONBLOCK,
        Mode::empty(),
    )
    .expect("open the pty slave");
    rustix::termios::ioctl_tiocexcl(&fd).expect("TIOCEXCL");
    fd
}

const LOCK_AND_EXIT: &str = "VSA_TEST_LOCK_AND_EXIT";

/// Run by `an_exclusive_lock_goes_with_its_client_when_it_closes_or_exits` as a process of its
/// own: lock the port, check that it is locked, exit holding it.
#[test]
#[ignore = "a helper, run as a child process by another test"]
fn helper_a_client_that_locks_the_port_and_exits() {
    let Ok(path) = std::env::var(LOCK_AND_EXIT) else {
        return;
    };
    let fd = open_and_lock(&path);
    let refused = open_unprivileged(&path).expect_err("locked");
    assert!(refused.contains("busy"), "{refused}");
    std::mem::forget(fd);
    // The kernel closes the port; nothing clears the flag.
    std::process::exit(0);
}

#[test]
fn an_exclusive_lock_goes_with_its_client_when_it_closes_or_exits() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    assert!(server.tracks_clients());
    let path = server.path().to_owned();
    open_unprivileged(&path).expect("nobody holds the port: it opens");
    let c = wait_for(&server, "the probe's close", |c| c.hangups == 1);
    assert_eq!(c.opens, 1);

    // A client locks the port: others are refused while it holds it ...
    let client = open_and_lock(&path);
    let refused = open_unprivileged(&path).expect_err("locked");
    assert!(refused.contains("busy"), "{refused}");
    // ... and closes it without unlocking: the next one opens.
    drop(client);
    wait_for(&server, "the client's close", |c| c.hangups == 2);
    open_unprivileged(&path).expect("the lock went with its client");
    wait_for(&server, "the probe's close", |c| c.hangups == 3);

    // A client process that locks the port and exits.
    let status = std::process::Command::new(std::env::current_exe().expect("the test binary"))
        .args([
            "--exact",
            "helper_a_client_that_locks_the_port_and_exits",
            "--ignored",
            "--quiet",
        ])
        .env(LOCK_AND_EXIT, &path)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("run the client");
    assert!(status.success(), "the client failed: {status}");
    // Its own check opened the port once more while locked: refused, so not seen.
    wait_for(&server, "the client's exit", |c| c.hangups == 4);
    open_unprivileged(&path).expect("the lock went with the process");
    // And a serial port opens it as usual.
    let mut port = open(&server);
    assert!(matches!(
        transact(
            &mut port,
            &frame(Request::Ping, 1),
            Duration::from_millis(20)
        ),
        Outcome::Frame(_)
    ));
    drop(port);
    let c = wait_for(&server, "the port's close", |c| c.hangups == 6);
    // (`opens` is a hint: an open right after the server's check may merge with its own.)
    assert_eq!(c.bytes_discarded, 0, "{c:?}");
}

#[test]
fn replies_queued_for_a_client_that_closed_are_discarded() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let pong = [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00];
    {
        // Two requests (replies due 130 µs and 290 µs after the last byte), then close.
        let mut port = open(&server);
        let mut two = frame(Request::Ping, 1);
        two.extend(frame(Request::GetMeasurements, 1));
        port.write_all(&two).expect("write");
    }
    // Both replies discarded, never written or read out of the slave unread: 6 + 12 bytes.
    let c = wait_for(&server, "the close, both requests, their replies", |c| {
        c.hangups == 1 && c.requests == 2 && c.bytes_discarded == 18
    });
    eprintln!("after the close: {c:?}");
    let mut port = open(&server);
    assert_eq!(read_until_quiet(&mut port, Duration::from_millis(30)), []);
    port.write_all(&frame(Request::Ping, 1)).expect("write");
    assert_eq!(read_until(&mut port, |b| b.len() >= pong.len()), pong);
    drop(port);
    let c = wait_for(&server, "the second close", |c| c.hangups == 2);
    assert_eq!(c.requests, 3, "{c:?}");

    // The same two requests, and the client closes after the replies were written, unread.
    let (discarded, written) = (c.bytes_discarded, c.bytes_out);
    {
        let mut port = open(&server);
        let mut two = frame(Request::Ping, 1);
        two.extend(frame(Request::GetMeasurements, 1));
        port.write_all(&two).expect("write");
        wait_for(&server, "both replies written", |c| {
            c.bytes_out == written + 18
        });
        std::thread::sleep(Duration::from_millis(5));
    }
    wait_for(&server, "the third close, the replies read out", |c| {
        c.hangups == 3 && c.bytes_discarded == discarded + 18
    });
    let mut port = open(&server);
    assert_eq!(read_until_quiet(&mut port, Duration::from_millis(30)), []);
    port.write_all(&frame(Request::Ping, 1)).expect("write");
    assert_eq!(read_until(&mut port, |b| b.len() >= pong.len()), pong);
}

#[test]
fn a_client_that_goes_mid_reply_leaves_nothing_for_the_next() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let read = {
        // GET_PARAM_LIST: 1155 bytes, 5.8 ms on the wire; close after the first chunks.
        let mut port = open(&server);
        port.write_all(&frame(Request::GetParamList, 1))
            .expect("write");
        let mut got = 0;
        let mut buf = [0u8; 64];
        port.set_timeout(Duration::from_millis(50))
            .expect("timeout");
        while got < 64 {
            got += port.read(&mut buf).expect("the reply starts");
        }
        got
    };
    // The rest of the reply, queued or written and unread.
    let c = wait_for(&server, "the close, the rest discarded", |c| {
        c.hangups == 1 && c.bytes_discarded == (1155 - read) as u64
    });
    eprintln!("read {read} bytes, then: {c:?}");
    let mut port = open(&server);
    assert_eq!(read_until_quiet(&mut port, Duration::from_millis(30)), []);
    port.write_all(&frame(Request::GetParamList, 1))
        .expect("write");
    let list = read_until(&mut port, |b| b.len() >= 4 + 1151);
    assert_eq!(list.len(), 4 + 1151);
    assert_eq!(&list[..4], &[0x3A, 0x3A, 0x01, 0x7F]);
    assert!(server.is_running());
}

#[test]
fn a_client_that_sends_garbage_and_goes_leaves_a_working_bus() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    {
        let mut port = open(&server);
        let mut rng = SplitMix64::new(11);
        let mut garbage: Vec<u8> = (0..4096).map(|_| rng.next_u64() as u8).collect();
        // Ending in the start of a frame for cube 1 that promises 127 more bytes: the firmware
        // has no inter-byte timeout, so it swallows the next client's first 127 bytes.
        garbage.extend([0x3A, 0x3A, 0x01, 0x7F, 0x00]);
        port.write_all(&garbage).expect("write");
    }
    wait_for(&server, "the garbage and the close", |c| {
        c.hangups == 1 && c.bytes_in == 4096 + 5
    });
    let mut port = open(&server);
    assert_eq!(read_until_quiet(&mut port, Duration::from_millis(30)), []);
    // As a client retrying its PING: answered once the truncated frame has been filled
    // (126 bytes: 21 PINGs), then resynchronized on the next start.
    let mut tries = 0;
    loop {
        tries += 1;
        assert!(
            tries <= 30,
            "no pong after {tries} PINGs: {:?}",
            server.counters()
        );
        let out = transact(
            &mut port,
            &frame(Request::Ping, 1),
            Duration::from_millis(20),
        );
        if let Outcome::Frame(f) = out {
            assert_eq!(f.command, 0x00, "{f:?}");
            break;
        }
    }
    eprintln!("pong after {tries} PINGs");
    assert!(
        tries >= 20,
        "the truncated frame swallowed {tries} PINGs only"
    );
    assert!(matches!(
        transact(&mut port, &frame(Request::GetMeasurements, 1), Duration::from_millis(20)),
        Outcome::Frame(f) if f.payload().len() == 6
    ));
    assert!(server.is_running());
}

#[test]
fn a_client_that_floods_requests_and_goes_leaves_nothing_for_the_next() {
    let _serial = one_at_a_time();
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let n = 2000;
    {
        // 2000 GET_MEASUREMENTS back to back without reading: 120 ms of replies.
        let mut port = open(&server);
        port.set_timeout(Duration::from_secs(2)).expect("timeout");
        let flood: Vec<u8> = (0..n)
            .flat_map(|_| frame(Request::GetMeasurements, 1))
            .collect();
        port.write_all(&flood).expect("write");
        std::thread::sleep(Duration::from_millis(5));
    }
    // It read nothing: every reply byte was discarded, or lost to a full pty.
    let c = wait_for(
        &server,
        "the flood, the close, the replies discarded",
        |c| c.hangups == 1 && c.requests == n && c.bytes_discarded + c.bytes_lost == n * 12,
    );
    eprintln!("after the flood: {c:?}");
    let mut port = open(&server);
    assert_eq!(read_until_quiet(&mut port, Duration::from_millis(30)), []);
    // The cube is still sending the flood's replies (2000 × 60 µs, into the void): the first
    // reply comes after them, as on the half-duplex bus.
    let t0 = Instant::now();
    assert!(matches!(
        transact(&mut port, &frame(Request::GetMeasurements, 1), Duration::from_secs(1)),
        Outcome::Frame(f) if f.payload().len() == 6
    ));
    eprintln!("first reply after the flood in {:?}", t0.elapsed());
    for _ in 0..10 {
        assert!(matches!(
            transact(&mut port, &frame(Request::GetMeasurements, 1), Duration::from_millis(20)),
            Outcome::Frame(f) if f.payload().len() == 6
        ));
    }
    assert!(server.is_running());
}
