//! The virtual qbmove over a real pseudo-terminal: a client opens the server's slave path at
//! 2 Mbaud as it would a `/dev/ttyUSB0`, writes frames made by vsa-qbmove's codec and reads the
//! replies with its `Decoder`.
#![cfg(unix)]
#![allow(clippy::unwrap_used)]

use serialport::{SerialPort, TTYPort};
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};
use vsa_qbmove::codec::{DecodeError, Decoder, Frame, MAX_FRAME, Request};
use vsa_sim::qbmove::{FaultConfig, ServeConfig, VirtualBusServer, serve};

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
    let list = read_until_quiet(&mut port, Duration::from_millis(30));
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
    let info =
        String::from_utf8(read_until_quiet(&mut port, Duration::from_millis(30))).expect("ascii");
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
    let snap = server.snapshot();
    assert!(snap[0].motors_on && snap[0].t_secs > 0.2, "{snap:?}");
    server.stop().expect("clean stop");
}

#[test]
fn delayed_replies_come_late_and_a_client_can_reconnect() {
    let _serial = one_at_a_time();
    let mut config = ServeConfig::with_ids(&[1]);
    config.faults = FaultConfig::parse("delay=0.5:3ms,seed=1").expect("valid");
    let server = serve(config).expect("pty");
    let mut late = 0;
    for _session in 0..2 {
        // serialport clears the pty's exclusive flag when it closes: the path opens again.
        let mut port = open(&server);
        for _ in 0..20 {
            let t0 = Instant::now();
            let out = transact(
                &mut port,
                &frame(Request::Ping, 1),
                Duration::from_millis(20),
            );
            assert!(matches!(out, Outcome::Frame(_)), "{out:?}");
            if t0.elapsed() >= Duration::from_millis(3) {
                late += 1;
            }
        }
    }
    let c = server.stop().expect("clean stop");
    assert_eq!(c.replies_delayed, late);
    assert!((8..=32).contains(&late), "{late} of 40 delayed");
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
