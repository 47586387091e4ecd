//! The host-side driver against a scripted qbmove on a pseudo-terminal.
//!
//! `serialport::TTYPort::pair()` gives a master/slave pair; the driver opens the slave (as it
//! would a `/dev/ttyUSB0`), a responder thread owns the master, decodes every request with the
//! codec, logs it, and answers as the ADV firmware does (fact sheet §4-§5 golden replies), or
//! as a test's hook says (corrupted, late, from another ID, for another command, too long, or
//! not at all).
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use vsa_core::hal::{Actuator, Error as _, ErrorKind, JointCommand, JointState};
use vsa_core::model::spring::Spring;
use vsa_qbmove::actuator::{LimitMode, QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::codec::{Decoder, Firmware, Frame, Request, checksum, cmd, encode_frame};
use vsa_qbmove::device::Device;
use vsa_qbmove::error::{Command, Error, OpenErrorKind, ReplyProblem};
use vsa_qbmove::params::ParamValue;
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, SerialTransport};

// ---------------------------------------------------------------------------------------------
// The scripted cube.

/// The GET_INFO text of an ADV cube (`infoPrepare`), with a calibrated max stiffness of 2800.
const INFO_TEXT: &str = "\r\nFirmware version: QBADV v6.1.2.\r\n\r\nDEVICE INFO\r\nID: 1\r\n\
Number of sensors: 3\r\nPWM Limit: 100\r\n\r\nMOTOR INFO\r\nMotor references - Position: 0 0 \r\n\
Motor enabled: NO\r\n\r\nMEASUREMENTS INFO\r\nSensor value:\r\n1 -> 1000\r\n2 -> -1000\r\n3 -> 100\r\n\
Voltage (mV): 24000\r\nCurrent 1 (mA): 150\r\nCurrent 2 (mA): -25\r\n\r\nDEVICE PARAMETERS\r\n\
PID Controller:\r\nP -> -0.100000\r\nI -> 0.000000\r\nD -> -0.800000\r\n\r\n\
Position limit active: 1\r\n\
Position limit motor 1: inf -> -15000  sup -> 15000\r\n\
Position limit motor 2: inf -> -15000  sup -> 15000\r\n\
Max stiffness: 2800\r\nCurrent limit: 1500\r\nMax pwm rate: 0\r\n";

/// A 13-slot GET_PARAM_LIST body (1151 bytes) as the ADV firmware builds it (§4.4).
fn param_body(id: u8, limits: [i32; 4], control_mode: u8) -> Vec<u8> {
    let mut b = vec![0u8; 1151];
    b[0] = cmd::GET_PARAM_LIST;
    b[1] = 13;
    let mut put = |k: usize, ty: u8, count: u8, vals: &[u8], label: &str| {
        let o = 2 + 50 * (k - 1);
        b[o] = ty;
        b[o + 1] = count;
        b[o + 2..o + 2 + vals.len()].copy_from_slice(vals);
        let l = o + 2 + vals.len();
        b[l..l + label.len()].copy_from_slice(label.as_bytes());
    };
    let f32s = |v: [f32; 3]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
    put(1, 2, 1, &[id], "1 - Device ID:");
    put(
        2,
        7,
        3,
        &f32s([-0.1, 0.0, -0.8]),
        "2 - Position PID [P, I, D]:",
    );
    put(
        3,
        7,
        3,
        &f32s([3.0, 0.0, 0.0]),
        "3 - Current PID [P, I, D]:",
    );
    put(4, 0, 1, &[0], "4 - Startup Activation: NO");
    put(5, 0, 1, &[0], "5 - Input mode: Usb");
    put(6, 0, 1, &[control_mode], "6 - Control mode:");
    put(7, 2, 3, &[1, 1, 1], "7 - Resolutions:");
    let off: Vec<u8> = [0i16; 3].iter().flat_map(|x| x.to_be_bytes()).collect();
    put(8, 3, 3, &off, "8 - Measurement Offsets:");
    put(9, 7, 3, &f32s([1.0; 3]), "9 - Multipliers:");
    put(10, 0, 1, &[1], "10 - Pos. limit active: YES");
    let lim: Vec<u8> = limits.iter().flat_map(|x| x.to_be_bytes()).collect();
    put(11, 5, 4, &lim, "11 - Pos. limits [inf, sup]:");
    let steps: Vec<u8> = [0i32, 0].iter().flat_map(|x| x.to_be_bytes()).collect();
    put(12, 5, 2, &steps, "12 - Max steps [neg, pos]:");
    put(13, 3, 1, &1500i16.to_be_bytes(), "13 - Current limit:");
    let n = b.len();
    b[n - 1] = checksum(b[0], &b[1..n - 1]);
    b
}

#[derive(Clone, Debug)]
struct FakeCube {
    measurements: [i16; 3],
    currents: [i16; 2],
    activation: u8,
    /// The firmware refuses activation (encoder beyond ±26000).
    refuse_activation: bool,
    /// Stored as the ADV does: negated.
    inputs_stored: [i16; 2],
    watchdog: u8,
    limits: [i32; 4],
    control_mode: u8,
    store_ack: u8,
}

impl Default for FakeCube {
    fn default() -> Self {
        Self {
            measurements: [1000, -1000, 100],
            currents: [150, -25],
            activation: 0,
            refuse_activation: false,
            inputs_stored: [0, 0],
            watchdog: 0,
            limits: [-15000, 15000, -15000, 15000],
            control_mode: 0,
            store_ack: 1,
        }
    }
}

fn frame(id: u8, command: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = [0u8; 256];
    let n = encode_frame(id, command, payload, &mut out).unwrap();
    out[..n].to_vec()
}

fn be(values: &[i16]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

/// What the responder writes back.
enum Out {
    Bytes(Vec<u8>),
    Pause(Duration),
}

/// The ADV firmware's answer to `f` (fact sheet §4.1).
fn answer(f: &Frame, cube: &mut FakeCube) -> Vec<Out> {
    let id = f.id;
    let p = f.payload();
    let i16_at = |i: usize| i16::from_be_bytes([p[2 * i], p[2 * i + 1]]);
    match f.command {
        cmd::PING => vec![Out::Bytes(frame(id, cmd::PING, &[]))],
        cmd::GET_MEASUREMENTS => vec![Out::Bytes(frame(
            id,
            cmd::GET_MEASUREMENTS,
            &be(&cube.measurements),
        ))],
        cmd::GET_CURRENTS => vec![Out::Bytes(frame(
            id,
            cmd::GET_CURRENTS,
            &be(&cube.currents),
        ))],
        cmd::GET_ACTIVATE => vec![Out::Bytes(frame(id, cmd::GET_ACTIVATE, &[cube.activation]))],
        cmd::ACTIVATE => {
            cube.activation = if cube.refuse_activation { 0 } else { p[0] };
            vec![]
        }
        cmd::SET_INPUTS => {
            cube.inputs_stored = [i16_at(0).wrapping_neg(), i16_at(1).wrapping_neg()];
            vec![]
        }
        cmd::GET_INPUTS => vec![Out::Bytes(frame(
            id,
            cmd::GET_INPUTS,
            &be(&cube.inputs_stored),
        ))],
        cmd::SET_WATCHDOG => {
            cube.watchdog = p[0];
            vec![]
        }
        cmd::SET_ZEROS => vec![Out::Bytes(frame(id, 1, &[]))],
        cmd::STORE_PARAMS => vec![Out::Bytes(frame(id, cube.store_ack, &[]))],
        cmd::GET_INFO => {
            // The text in three pieces with pauses shorter than the quiet gap.
            let t = INFO_TEXT.as_bytes();
            let (a, b) = (t.len() / 3, 2 * t.len() / 3);
            vec![
                Out::Pause(Duration::from_millis(5)),
                Out::Bytes(t[..a].to_vec()),
                Out::Pause(Duration::from_millis(4)),
                Out::Bytes(t[a..b].to_vec()),
                Out::Pause(Duration::from_millis(4)),
                Out::Bytes(t[b..].to_vec()),
            ]
        }
        cmd::GET_PARAM_LIST if p == [0, 0] => {
            let body = param_body(id, cube.limits, cube.control_mode);
            // LEN is written as a uint8: 1151 mod 256.
            let mut out = vec![0x3A, 0x3A, id, (body.len() % 256) as u8];
            out.extend_from_slice(&body);
            let (a, b) = out.split_at(600);
            vec![
                Out::Bytes(a.to_vec()),
                Out::Pause(Duration::from_millis(2)),
                Out::Bytes(b.to_vec()),
            ]
        }
        _ => vec![],
    }
}

type Hook = Box<dyn FnMut(&Frame) -> Option<Vec<Out>> + Send>;

/// The responder thread on the master side.
struct Responder {
    stop: Arc<AtomicBool>,
    frames: Arc<Mutex<Vec<Frame>>>,
    bytes: Arc<AtomicUsize>,
    cubes: Arc<Mutex<BTreeMap<u8, FakeCube>>>,
    handle: Option<JoinHandle<()>>,
}

impl Responder {
    fn spawn(mut master: TTYPort, cubes: BTreeMap<u8, FakeCube>, mut hook: Hook) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(Mutex::new(Vec::new()));
        let bytes = Arc::new(AtomicUsize::new(0));
        let cubes = Arc::new(Mutex::new(cubes));
        let (s, fr, by, cu) = (stop.clone(), frames.clone(), bytes.clone(), cubes.clone());
        let handle = std::thread::spawn(move || {
            master.set_timeout(Duration::from_millis(5)).unwrap();
            let mut dec = Decoder::new();
            let mut buf = [0u8; 512];
            while !s.load(Ordering::SeqCst) {
                let n = match master.read(&mut buf) {
                    Ok(n) => n,
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                    Err(_) => {
                        std::thread::sleep(Duration::from_millis(1));
                        continue;
                    }
                };
                by.fetch_add(n, Ordering::SeqCst);
                for &b in &buf[..n] {
                    let Some(Ok(f)) = dec.push(b) else { continue };
                    let outs = match hook(&f) {
                        Some(outs) => outs,
                        None => match cu.lock().unwrap().get_mut(&f.id) {
                            Some(cube) => answer(&f, cube),
                            None => vec![],
                        },
                    };
                    // Logged once the fake cube's state reflects it.
                    fr.lock().unwrap().push(f);
                    for o in outs {
                        match o {
                            Out::Bytes(b) => {
                                let _ = master.write_all(&b);
                            }
                            Out::Pause(d) => std::thread::sleep(d),
                        }
                    }
                }
            }
        });
        Self {
            stop,
            frames,
            bytes,
            cubes,
            handle: Some(handle),
        }
    }

    fn frames(&self) -> Vec<Frame> {
        self.frames.lock().unwrap().clone()
    }
    fn commands(&self) -> Vec<u8> {
        self.frames().iter().map(|f| f.command).collect()
    }
    fn bytes(&self) -> usize {
        self.bytes.load(Ordering::SeqCst)
    }
    fn clear(&self) {
        self.frames.lock().unwrap().clear();
    }
    fn cube(&self, id: u8) -> FakeCube {
        self.cubes.lock().unwrap()[&id].clone()
    }
    /// Wait until a frame matching `pred` was logged (the responder runs concurrently).
    fn wait_for(&self, pred: impl Fn(&Frame) -> bool) -> bool {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(2) {
            if self.frames().iter().any(&pred) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }
}

impl Drop for Responder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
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

/// A bus on the slave side, a responder on the master side, and a second slave handle that
/// keeps the pty open after the bus is dropped.
struct Rig {
    bus: Option<Bus<SerialTransport>>,
    responder: Responder,
    _keep: TTYPort,
}

fn rig_with(cubes: &[(u8, FakeCube)], hook: Hook) -> Rig {
    let (master, slave) = TTYPort::pair().unwrap();
    let keep = slave.try_clone_native().unwrap();
    let bus = Bus::with_config(SerialTransport::new(Box::new(slave)), test_config());
    let responder = Responder::spawn(master, cubes.iter().cloned().collect(), hook);
    Rig {
        bus: Some(bus),
        responder,
        _keep: keep,
    }
}

fn rig(ids: &[u8]) -> Rig {
    let cubes: Vec<(u8, FakeCube)> = ids.iter().map(|&id| (id, FakeCube::default())).collect();
    rig_with(&cubes, Box::new(|_| None))
}

impl Rig {
    fn bus(&mut self) -> &mut Bus<SerialTransport> {
        self.bus.as_mut().unwrap()
    }
    fn take_bus(&mut self) -> Bus<SerialTransport> {
        self.bus.take().unwrap()
    }
}

fn golden_measurements(id: u8) -> Vec<u8> {
    frame(id, cmd::GET_MEASUREMENTS, &be(&[1000, -1000, 100]))
}

const K: f64 = std::f64::consts::PI / 16384.0; // rad per tick at resolution 1

// ---------------------------------------------------------------------------------------------
// Bus and device API.

#[test]
fn ping_writes_the_golden_frame_and_reads_the_golden_reply() {
    let mut r = rig(&[1]);
    let stats = r.bus().ping(1).unwrap();
    assert_eq!(
        (stats.attempts, stats.retries, stats.skipped_frames),
        (1, 0, 0)
    );
    assert_eq!(stats.bytes_written, 6);
    assert_eq!(stats.bytes_read, 6);
    let f = r.responder.frames();
    let mut bytes = [0u8; 16];
    let n = f[0].encode(&mut bytes).unwrap();
    assert_eq!(&bytes[..n], [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
    // The §5 golden reply bytes are what the fake cube writes.
    assert_eq!(
        golden_measurements(1),
        [
            0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF
        ]
    );
}

#[test]
fn measurements_and_currents_come_in_si_and_raw() {
    let mut r = rig(&[1]);
    let d = Device::new(1);
    let m = d.get_measurements(r.bus()).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    assert!((m.motor_1_rad - 1000.0 * K).abs() < 1e-12);
    assert!((m.motor_2_rad + 1000.0 * K).abs() < 1e-12);
    assert!((m.shaft_rad - 100.0 * K).abs() < 1e-12);
    assert!((m.motor_1_rad - 0.191_747).abs() < 1e-6);
    let c = d.get_currents(r.bus()).unwrap();
    assert_eq!(c.raw_ma, [150, -25]);
    assert_eq!(c.amps, [0.150, -0.025]);
    // GET_INPUTS: the ADV stores the references negated; the driver negates them back.
    d.set_motor_ticks(r.bus(), [500, -500]).unwrap();
    let i = d.get_inputs(r.bus()).unwrap();
    assert_eq!(i.raw_ticks, [500, -500]);
    assert!((i.motor_rad[0] - 500.0 * K).abs() < 1e-12);
}

#[test]
fn get_info_is_read_until_quiet_and_parsed() {
    let mut r = rig(&[1]);
    let d = Device::new(1);
    let t = Instant::now();
    let info = d.get_info(r.bus()).unwrap();
    let took = t.elapsed();
    assert_eq!(info.text, INFO_TEXT);
    assert_eq!(info.max_stiffness_ticks, Some(2800));
    assert_eq!(info.position_limits_ticks, [Some([-15000, 15000]); 2]);
    assert_eq!(info.current_limit_ma, Some(1500));
    assert_eq!(info.firmware(), Some(Firmware::Advanced));
    // Three pieces 4 ms apart, then one quiet gap of 20 ms.
    assert!(took >= Duration::from_millis(20), "{took:?}");
    assert!(took < Duration::from_millis(250), "{took:?}");
    let s = *r.bus().last_request().unwrap();
    assert_eq!(s.bytes_read as usize, INFO_TEXT.len());
    assert_eq!(s.command, cmd::GET_INFO);
}

#[test]
fn the_parameter_list_is_read_and_sets_the_limits() {
    let cube = FakeCube {
        limits: [-14000, 15000, -15000, 13000],
        ..FakeCube::default()
    };
    let mut r = rig_with(&[(1, cube)], Box::new(|_| None));
    let mut d = Device::new(1);
    let (params, info) = d.load_limits(r.bus()).unwrap();
    assert_eq!(params.slots.len(), 13);
    assert_eq!(params.id(), Ok(1));
    assert_eq!(params.position_pid(), Ok([-0.1, 0.0, -0.8]));
    assert_eq!(params.resolutions(), Ok([1, 1, 1]));
    assert_eq!(params.position_limits(), Ok([-14000, 15000, -15000, 13000]));
    assert_eq!(params.current_limit_ma(), Ok(1500));
    assert_eq!(
        params.slot(11).unwrap().label,
        "11 - Pos. limits [inf, sup]:"
    );
    assert_eq!(params.slot(4).unwrap().label, "4 - Startup Activation: NO");
    assert_eq!(info.max_stiffness_ticks, Some(2800));
    assert_eq!(d.limits.motor_ticks, [[-14000, 15000], [-15000, 13000]]);
    assert_eq!(d.limits.max_stiffness_ticks, 2800);
    assert_eq!(d.limits.current_limit_ma, Some(1500));
    // The read stops once the 1151-byte body is complete, without waiting for a quiet gap.
    let s = r.bus().stats();
    assert_eq!(s.failures, 0);
    // Motor ranges in rad follow slot 11.
    assert!((d.motor_range_rad(1).max - 13000.0 * K).abs() < 1e-12);
    assert!((d.preset_max_rad() - 2800.0 * K).abs() < 1e-12);
}

#[test]
fn a_reply_from_another_id_is_skipped_and_counted() {
    let mut once = true;
    let hook: Hook = Box::new(move |f| {
        (f.command == cmd::GET_MEASUREMENTS).then(|| {
            let mut v = vec![Out::Bytes(frame(2, cmd::GET_MEASUREMENTS, &be(&[7, 7, 7])))];
            if std::mem::take(&mut once) {
                v.push(Out::Bytes(golden_measurements(1)));
            }
            v
        })
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    let d = Device::new(1);
    let m = d.get_measurements(r.bus()).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    assert_eq!(r.bus().last_request().unwrap().skipped_frames, 1);
    // Only the other ID's reply: a typed error naming what came.
    let e = d.get_measurements(r.bus()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BadReply {
                id: 1,
                problem: ReplyProblem::WrongId { got: 2 },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.kind(), ErrorKind::Protocol);
    assert_eq!(r.bus().stats().skipped_frames, 2);
    // The bus is still usable.
    r.bus().ping(1).unwrap();
}

#[test]
fn a_reply_for_another_command_is_skipped_and_counted() {
    let mut n = 0;
    let hook: Hook = Box::new(move |f| {
        (f.command == cmd::GET_MEASUREMENTS).then(|| {
            n += 1;
            let mut v = vec![Out::Bytes(frame(1, cmd::GET_CURRENTS, &be(&[1, 2])))];
            if n == 1 {
                v.push(Out::Bytes(golden_measurements(1)));
            }
            v
        })
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    let d = Device::new(1);
    assert_eq!(
        d.get_measurements(r.bus()).unwrap().raw_ticks,
        [1000, -1000, 100]
    );
    assert_eq!(r.bus().last_request().unwrap().skipped_frames, 1);
    let e = d.get_measurements(r.bus()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BadReply {
                id: 1,
                command: Command(cmd::GET_MEASUREMENTS),
                problem: ReplyProblem::WrongCommand {
                    got: cmd::GET_CURRENTS
                },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("GET_CURRENTS (133)"), "{e}");
    r.bus().ping(1).unwrap();
}

#[test]
fn a_bad_checksum_is_counted_and_retried_and_the_retry_reported() {
    let mut n = 0;
    let hook: Hook = Box::new(move |f| {
        (f.command == cmd::GET_MEASUREMENTS).then(|| {
            n += 1;
            let mut b = golden_measurements(1);
            if n <= 2 {
                *b.last_mut().unwrap() ^= 0xFF;
            }
            vec![Out::Bytes(b)]
        })
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    let d = Device::new(1);
    // No retries: the corrupted reply is an error that says so.
    r.bus().set_max_repeats(0);
    let e = d.get_measurements(r.bus()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BadReply {
                problem: ReplyProblem::BadChecksum {
                    received: 0x10,
                    computed: 0xEF
                },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.stats().unwrap().bad_checksums, 1);
    // One retry allowed: the second attempt succeeds, and the retry is visible.
    r.bus().set_max_repeats(1);
    r.bus().reset_stats();
    let m = d.get_measurements(r.bus()).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    let s = *r.bus().last_request().unwrap();
    assert_eq!((s.attempts, s.retries, s.bad_checksums), (2, 1, 1));
    let total = *r.bus().stats();
    assert_eq!(
        (
            total.requests,
            total.retries,
            total.failures,
            total.bad_checksums
        ),
        (1, 1, 0, 1)
    );
}

#[test]
fn no_reply_times_out_within_the_deadline_and_the_bus_stays_usable() {
    let mut swallow = true;
    let hook: Hook = Box::new(move |f| {
        (f.command == cmd::GET_MEASUREMENTS && std::mem::take(&mut swallow)).then(Vec::new)
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    r.bus().set_reply_timeout(Duration::from_millis(30));
    let d = Device::new(1);
    let t = Instant::now();
    let e = d.get_measurements(r.bus()).unwrap_err();
    let took = t.elapsed();
    match &e {
        Error::Timeout {
            id,
            command,
            timeout,
            stats,
        } => {
            assert_eq!(
                (*id, *command, *timeout),
                (1, Command(cmd::GET_MEASUREMENTS), Duration::from_millis(30))
            );
            assert_eq!((stats.attempts, stats.retries), (1, 0));
        }
        other => panic!("{other}"),
    }
    assert_eq!(e.kind(), ErrorKind::Timeout);
    let msg = e.to_string();
    assert!(
        msg.contains("ID 1") && msg.contains("GET_MEASUREMENTS") && msg.contains("30ms"),
        "{msg}"
    );
    assert!(
        took >= Duration::from_millis(30) && took < Duration::from_millis(200),
        "{took:?}"
    );
    // The next request works.
    assert_eq!(
        d.get_measurements(r.bus()).unwrap().raw_ticks,
        [1000, -1000, 100]
    );
    assert_eq!(r.bus().stats().timeouts, 1);
    // A wrong ID simply times out.
    assert!(matches!(
        Device::new(9).ping(r.bus()),
        Err(Error::Timeout { id: 9, .. })
    ));
}

#[test]
fn a_frame_longer_than_128_is_dropped_with_a_typed_error() {
    let mut once = true;
    let hook: Hook = Box::new(move |f| {
        (f.command == cmd::GET_MEASUREMENTS && std::mem::take(&mut once)).then(|| {
            let mut b = vec![0x3A, 0x3A, 0x01, 0x81, cmd::GET_MEASUREMENTS];
            b.extend(std::iter::repeat_n(0x00, 128));
            vec![Out::Bytes(b)]
        })
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    r.bus().set_reply_timeout(Duration::from_millis(40));
    let d = Device::new(1);
    let e = d.get_measurements(r.bus()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BadReply {
                problem: ReplyProblem::BadLength { len: 0x81 },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(r.bus().last_request().unwrap().bad_lengths, 1);
    assert_eq!(
        d.get_measurements(r.bus()).unwrap().raw_ticks,
        [1000, -1000, 100]
    );
}

#[test]
fn stale_input_is_flushed_before_a_request() {
    // After a ping reply, the cube sends a late, wrong measurement frame: it must not be taken
    // for the answer to the next request.
    let hook: Hook = Box::new(|f| {
        (f.command == cmd::PING).then(|| {
            vec![
                Out::Bytes(frame(1, cmd::PING, &[])),
                Out::Pause(Duration::from_millis(5)),
                Out::Bytes(frame(1, cmd::GET_MEASUREMENTS, &be(&[9, 9, 9]))),
            ]
        })
    });
    let mut r = rig_with(&[(1, FakeCube::default())], hook);
    r.bus().ping(1).unwrap();
    std::thread::sleep(Duration::from_millis(40));
    let m = Device::new(1).get_measurements(r.bus()).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    assert_eq!(r.bus().last_request().unwrap().stale_bytes, 12);
}

#[test]
fn ack_commands_and_ack_error() {
    let cube = FakeCube {
        store_ack: 0,
        ..FakeCube::default()
    };
    let mut r = rig_with(&[(1, cube)], Box::new(|_| None));
    let d = Device::new(1);
    // ACK_ERROR (`:: 01 02 00 00`, byte for byte a ping reply) to STORE_PARAMS.
    let e = d.store_params(r.bus()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Nack {
                id: 1,
                command: Command(cmd::STORE_PARAMS)
            }
        ),
        "{e}"
    );
    // SET_ZEROS at the present position (ADV): zero offsets, read, then the negated reading.
    let offsets = d.set_zeros(r.bus()).unwrap();
    assert_eq!(offsets, [-1000, 1000, -100]);
    let zeros: Vec<Vec<u8>> = r
        .responder
        .frames()
        .iter()
        .filter(|f| f.command == cmd::SET_ZEROS)
        .map(|f| f.payload().to_vec())
        .collect();
    assert_eq!(zeros, [be(&[0, 0, 0]), be(&[-1000, 1000, -100])]);
}

#[test]
fn sign_dependent_commands_are_refused_when_the_firmware_is_unknown() {
    let mut r = rig(&[1]);
    let d = Device::new(1).with_firmware(Firmware::Unknown);
    let before = r.responder.bytes();
    for e in [
        d.get_inputs(r.bus()).map(drop).unwrap_err(),
        d.set_zeros(r.bus()).map(drop).unwrap_err(),
        d.set_zeros_raw(r.bus(), [0; 3]).unwrap_err(),
    ] {
        assert!(matches!(e, Error::FirmwareUnknown { id: 1, .. }), "{e}");
        assert_eq!(e.kind(), ErrorKind::Unsupported);
    }
    let mut d = d;
    assert!(matches!(
        d.set_param(r.bus(), &ParamValue::Offsets([0; 3])),
        Err(Error::FirmwareUnknown { .. })
    ));
    std::thread::sleep(Duration::from_millis(30));
    assert_eq!(r.responder.bytes(), before);
}

#[test]
fn parameters_and_watchdog_frames() {
    let mut r = rig(&[1]);
    let mut d = Device::new(1);
    d.set_param(r.bus(), &ParamValue::Id(2)).unwrap();
    d.set_param(
        r.bus(),
        &ParamValue::PositionLimits([-10000, 10000, -12000, 12000]),
    )
    .unwrap();
    assert_eq!(d.limits.motor_ticks, [[-10000, 10000], [-12000, 12000]]);
    assert!(matches!(
        d.set_param(r.bus(), &ParamValue::Id(0)),
        Err(Error::Limit { field: "id", .. })
    ));
    d.set_watchdog(r.bus(), Some(Duration::from_secs(5)))
        .unwrap();
    d.set_baud_rate(r.bus(), BaudRate::B460800).unwrap();
    assert!(r.responder.wait_for(|f| f.command == cmd::SET_BAUDRATE));
    let f = r.responder.frames();
    let set: Vec<&Frame> = f
        .iter()
        .filter(|f| f.command == cmd::GET_PARAM_LIST)
        .collect();
    assert_eq!(set[0].payload(), [0x00, 0x01, 0x02]);
    assert_eq!(set.len(), 2);
    assert_eq!(r.responder.cube(1).watchdog, 0xFA);
    assert_eq!(f.last().unwrap().payload(), [0x0D]);
    // Set-param is refused while the motors are on.
    d.activate(r.bus(), true).unwrap();
    assert!(matches!(
        d.set_param(r.bus(), &ParamValue::CurrentLimit(1000)),
        Err(Error::MotorsOn { id: 1, .. })
    ));
}

#[test]
fn scan_finds_the_cubes_that_answer() {
    let mut r = rig(&[1, 3]);
    let found = r.bus().scan(0..=5).unwrap();
    assert_eq!(found, [1, 3]);
    // Broadcast requests with a reply are refused before anything is written.
    assert!(matches!(
        r.bus().request(0, &Request::Ping, Firmware::Advanced),
        Err(Error::BadId { id: 0, .. })
    ));
}

#[test]
fn open_errors_are_typed_and_a_pty_opens_by_path() {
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

    let (master, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    let responder = Responder::spawn(
        master,
        [(1, FakeCube::default())].into(),
        Box::new(|_| None),
    );
    let mut bus = Bus::open_with(&path, BaudRate::B2000000, test_config()).unwrap();
    assert_eq!(bus.port_name(), Some(path.as_str()));
    assert_eq!(bus.latency_timer_ms(), None); // a pty has no latency timer
    bus.ping(1).unwrap();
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
    drop(responder);
    drop(slave);
}

/// The real pty transport under a thread that is descheduled through every wait: each read
/// starts only after its deadline has passed.
struct Descheduled(SerialTransport);

impl vsa_qbmove::transport::Transport for Descheduled {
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
}

#[test]
fn a_reply_that_arrived_while_the_caller_was_descheduled_is_not_a_timeout() {
    let (master, slave) = TTYPort::pair().unwrap();
    let responder = Responder::spawn(
        master,
        [(1, FakeCube::default())].into(),
        Box::new(|_| None),
    );
    let transport = Descheduled(SerialTransport::new(Box::new(slave)));
    let mut bus = Bus::with_config(transport, test_config());
    bus.set_reply_timeout(Duration::from_millis(1));
    // The reply is in the buffer 20 ms before the (late) read: it is taken.
    let m = Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    assert_eq!(bus.stats().timeouts, 0);
    // A cube that did not answer still times out (the late read does not wait).
    assert!(matches!(
        Device::new(9).ping(&mut bus),
        Err(Error::Timeout { id: 9, .. })
    ));
    assert_eq!(bus.stats().timeouts, 1);
    drop(responder);
}

#[test]
fn round_trip_times_over_a_pty() {
    let mut r = rig(&[1]);
    let d = Device::new(1);
    let n = 2000;
    let mut t: Vec<Duration> = (0..n)
        .map(|_| {
            d.get_measurements(r.bus()).unwrap();
            r.bus().last_request().unwrap().elapsed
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
    assert_eq!(r.bus().stats().failures, 0);
}

// ---------------------------------------------------------------------------------------------
// hal::Actuator for a bus of cubes.

fn connect(r: &mut Rig, ids: &[u8], config: QbmoveBusConfig) -> QbmoveBus {
    QbmoveBus::connect(r.take_bus(), ids, config).unwrap()
}

#[test]
fn nothing_moves_on_connect_and_enable_holds_the_measured_position() {
    let mut r = rig(&[1]);
    let mut cubes = connect(&mut r, &[1], QbmoveBusConfig::default());
    // Connect only pinged and read.
    assert_eq!(
        r.responder.commands(),
        [cmd::PING, cmd::GET_PARAM_LIST, cmd::GET_INFO]
    );
    let l = cubes.limits(0);
    assert!((l.preset_rad.max - 2800.0 * K).abs() < 1e-12);
    assert!((l.motor_rad.max - 15000.0 * K).abs() < 1e-12);
    assert!((l.equilibrium_rad.max - 12200.0 * K).abs() < 1e-12);
    r.responder.clear();
    cubes.set_enabled(true).unwrap();
    let f = r.responder.frames();
    let order: Vec<u8> = f.iter().map(|f| f.command).collect();
    assert_eq!(
        order,
        [
            cmd::GET_MEASUREMENTS,
            cmd::SET_INPUTS,
            cmd::SET_WATCHDOG,
            cmd::ACTIVATE,
            cmd::GET_ACTIVATE
        ]
    );
    // The references sent before activation are the measured motor positions.
    assert_eq!(f[1].payload(), be(&[1000, -1000]));
    assert_eq!(f[2].payload(), [25]); // 500 ms
    assert_eq!(f[3].payload(), [0x03]);
    assert!(cubes.is_enabled());
    // Off: ACTIVATE(0), watchdog off, checked.
    r.responder.clear();
    cubes.set_enabled(false).unwrap();
    assert_eq!(
        r.responder.commands(),
        [cmd::ACTIVATE, cmd::SET_WATCHDOG, cmd::GET_ACTIVATE]
    );
    assert_eq!(r.responder.cube(1).activation, 0);
}

#[test]
fn enable_is_refused_when_a_motor_stands_outside_its_limits_or_activation_fails() {
    let outside = FakeCube {
        measurements: [16000, 0, 0],
        ..FakeCube::default()
    };
    let mut r = rig_with(&[(1, outside)], Box::new(|_| None));
    let mut cubes = connect(&mut r, &[1], QbmoveBusConfig::default());
    r.responder.clear();
    let e = cubes.set_enabled(true).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Limit {
                id: 1,
                field: "motor_1_rad (measured before enabling)",
                ..
            }
        ),
        "{e}"
    );
    assert!(!r.responder.commands().contains(&cmd::SET_INPUTS));
    assert!(!cubes.is_enabled());

    let refusing = FakeCube {
        refuse_activation: true,
        ..FakeCube::default()
    };
    let mut r = rig_with(&[(1, refusing)], Box::new(|_| None));
    let mut cubes = connect(&mut r, &[1], QbmoveBusConfig::default());
    let e = cubes.set_enabled(true).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Activation {
                id: 1,
                wanted: 3,
                state: 0
            }
        ),
        "{e}"
    );
}

#[test]
fn three_cubes_are_read_and_commanded_in_one_call() {
    let mut r = rig_with(
        &[
            (1, FakeCube::default()),
            (
                2,
                FakeCube {
                    measurements: [2000, 0, -300],
                    ..FakeCube::default()
                },
            ),
            (
                3,
                FakeCube {
                    measurements: [-500, -700, 40],
                    ..FakeCube::default()
                },
            ),
        ],
        Box::new(|_| None),
    );
    let config = QbmoveBusConfig {
        read_currents: true,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut r, &[1, 2, 3], config);
    assert_eq!(cubes.joints(), 3);
    let mut s = [JointState::default(); 3];
    cubes.read(&mut s).unwrap();
    assert!((s[1].motor_1_rad - 2000.0 * K).abs() < 1e-12);
    assert!((s[1].shaft_rad + 300.0 * K).abs() < 1e-12);
    assert!((s[2].motor_2_rad + 700.0 * K).abs() < 1e-12);
    assert_eq!(s[0].currents_a, [0.150, -0.025]);
    assert!(s[0].stamp_ns < s[1].stamp_ns && s[1].stamp_ns < s[2].stamp_ns);
    assert_eq!(s[0].shaft_rad_per_sec, 0.0);
    // Stiffness from the eq. (87) model at the measured preset and deflection.
    let spring = vsa_core::model::spring::QbmoveSpring::PAPER_EQ_87;
    let want = spring.stiffness(s[0].deflection_rad(), s[0].preset_rad());
    assert!((s[0].stiffness_nm_per_rad - want).abs() < 1e-12);
    // A second read gives a velocity by backward difference.
    r.responder
        .cubes
        .lock()
        .unwrap()
        .get_mut(&1)
        .unwrap()
        .measurements[2] = 164;
    std::thread::sleep(Duration::from_millis(10));
    let mut s2 = [JointState::default(); 3];
    cubes.read(&mut s2).unwrap();
    let dt = (s2[0].stamp_ns - s[0].stamp_ns) as f64 * 1e-9;
    assert!((s2[0].shaft_rad_per_sec - 64.0 * K / dt).abs() < 1e-9);

    cubes.set_enabled(true).unwrap();
    r.responder.clear();
    let d_max = 2800.0 * K;
    let sigma = 3.0;
    let cmds = [
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.1,
            preset_rad: 0.5 * d_max,
        },
        JointCommand::Motors {
            motor_1_rad: 0.2,
            motor_2_rad: -0.2,
        },
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: -0.1,
            stiffness_nm_per_rad: sigma,
        },
    ];
    cubes.command(&cmds).unwrap();
    assert!(r.responder.wait_for(|f| f.id == 3));
    let f = r.responder.frames();
    assert_eq!(f.len(), 3);
    assert_eq!((f[0].id, f[0].command), (1, cmd::SET_POS_STIFF));
    assert_eq!(f[0].payload(), be(&[522, 16384])); // 0.1 rad = 521.5 ticks; half preset
    assert_eq!((f[1].id, f[1].command), (2, cmd::SET_INPUTS));
    assert_eq!(f[1].payload(), be(&[1043, -1043]));
    assert_eq!((f[2].id, f[2].command), (3, cmd::SET_POS_STIFF));
    let mut model = spring;
    model.preset_max_rad = d_max;
    let d = model.input_for_stiffness(sigma).unwrap();
    let word = (d / d_max * 32767.0 + 0.5) as i16;
    assert_eq!(f[2].payload(), be(&[-522, word]));
    // One entry per cube.
    assert!(matches!(
        cubes.command(&cmds[..2]),
        Err(Error::WrongCount {
            expected: 3,
            got: 2,
            ..
        })
    ));
}

#[test]
fn out_of_range_commands_are_refused_and_nothing_is_written() {
    let mut r = rig(&[1, 2]);
    let mut cubes = connect(&mut r, &[1, 2], QbmoveBusConfig::default());
    cubes.set_enabled(true).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    let before = r.responder.bytes();
    let ok = JointCommand::Motors {
        motor_1_rad: 0.0,
        motor_2_rad: 0.0,
    };
    for bad in [
        JointCommand::Motors {
            motor_1_rad: 3.0,
            motor_2_rad: 0.0,
        },
        JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: f64::NAN,
        },
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.0,
            preset_rad: 0.6,
        },
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 2.5,
            preset_rad: 0.1,
        },
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 100.0,
        },
    ] {
        // The first cube's command is fine, the second's is not: neither is sent.
        let e = cubes.command(&[ok, bad]).unwrap_err();
        assert!(matches!(e, Error::Limit { id: 2, .. }), "{e}");
        assert_eq!(e.kind(), ErrorKind::Limit);
    }
    let e = cubes
        .command(&[
            ok,
            JointCommand::Motors {
                motor_1_rad: 3.0,
                motor_2_rad: 0.0,
            },
        ])
        .unwrap_err();
    match e {
        Error::Limit {
            field,
            value,
            min,
            max,
            ..
        } => {
            assert_eq!((field, value), ("motor_1_rad", 3.0));
            assert!((max - 15000.0 * K).abs() < 1e-12 && (min + 15000.0 * K).abs() < 1e-12);
        }
        other => panic!("{other}"),
    }
    std::thread::sleep(Duration::from_millis(30));
    assert_eq!(r.responder.bytes(), before, "the responder saw bytes");
    // The bus is still usable.
    cubes.command(&[ok, ok]).unwrap();
}

#[test]
fn clamping_mode_clamps_to_the_limits_and_counts() {
    let mut r = rig(&[1]);
    let config = QbmoveBusConfig {
        limit_mode: LimitMode::Clamp,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut r, &[1], config);
    cubes.set_enabled(true).unwrap();
    r.responder.clear();
    cubes
        .command(&[JointCommand::Motors {
            motor_1_rad: 3.0,
            motor_2_rad: -0.1,
        }])
        .unwrap();
    assert!(r.responder.wait_for(|f| f.command == cmd::SET_INPUTS));
    assert_eq!(r.responder.frames()[0].payload(), be(&[15000, -522]));
    assert_eq!(cubes.clamped_commands(), 1);
    assert!(
        cubes
            .command(&[JointCommand::Motors {
                motor_1_rad: f64::NAN,
                motor_2_rad: 0.0
            }])
            .is_err()
    );
}

#[test]
fn motors_go_off_on_drop() {
    let mut r = rig(&[1, 2]);
    let mut cubes = connect(&mut r, &[1, 2], QbmoveBusConfig::default());
    cubes.set_enabled(true).unwrap();
    assert_eq!(r.responder.cube(2).activation, 3);
    r.responder.clear();
    drop(cubes);
    assert!(
        r.responder
            .wait_for(|f| f.id == 2 && f.command == cmd::SET_WATCHDOG)
    );
    for id in [1, 2] {
        assert_eq!(r.responder.cube(id).activation, 0);
        assert_eq!(r.responder.cube(id).watchdog, 0);
    }
}

#[test]
fn a_bus_that_never_enabled_the_motors_leaves_them_alone_on_drop() {
    // A read-only session (vsa read) must not switch off motors someone else switched on.
    let mut r = rig(&[1]);
    let cubes = connect(&mut r, &[1], QbmoveBusConfig::default());
    r.responder.clear();
    drop(cubes);
    std::thread::sleep(Duration::from_millis(50));
    assert!(
        !r.responder
            .frames()
            .iter()
            .any(|f| f.command == cmd::ACTIVATE || f.command == cmd::SET_WATCHDOG)
    );
}

#[test]
fn connect_refuses_silent_duplicate_and_misconfigured_cubes() {
    let mut r = rig(&[1]);
    r.bus().set_reply_timeout(Duration::from_millis(20));
    let e = QbmoveBus::connect(r.take_bus(), &[1, 4], QbmoveBusConfig::default()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Timeout {
                id: 4,
                command: Command(cmd::PING),
                ..
            }
        ),
        "{e}"
    );
    let mut r = rig(&[1]);
    let e = QbmoveBus::connect(r.take_bus(), &[1, 1], QbmoveBusConfig::default()).unwrap_err();
    assert!(matches!(e, Error::BadId { id: 1, .. }), "{e}");
    // A cube in current control would read SET_INPUTS as mA: refused on connect.
    let current = FakeCube {
        control_mode: 2,
        ..FakeCube::default()
    };
    let mut r = rig_with(&[(1, current)], Box::new(|_| None));
    let e = QbmoveBus::connect(r.take_bus(), &[1], QbmoveBusConfig::default()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Mode {
                id: 1,
                field: "control_mode",
                value: 2,
                expected: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn firmware_can_be_told_from_get_info_and_the_period_sets_the_deadline() {
    let mut r = rig(&[1]);
    let config = QbmoveBusConfig {
        firmware: None,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut r, &[1], config);
    assert_eq!(cubes.devices().next().unwrap().firmware, Firmware::Advanced);
    let t = cubes.fit_to_period(Duration::from_millis(10));
    assert_eq!(t, Duration::from_millis(8));
    // Per request, not shared among the cubes of a read (a late reply overruns, it is not lost).
    let mut r3 = rig(&[1, 2, 3]);
    let mut three = connect(&mut r3, &[1, 2, 3], QbmoveBusConfig::default());
    assert_eq!(
        three.fit_to_period(Duration::from_millis(1)),
        Duration::from_micros(800)
    );
    three.bus_mut().set_max_repeats(1);
    assert_eq!(
        three.fit_to_period(Duration::from_millis(1)),
        Duration::from_micros(500)
    );
    assert_eq!(cubes.bus().config().reply_timeout, Duration::from_millis(8));
}
