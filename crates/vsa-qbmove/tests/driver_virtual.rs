//! The host-side driver against the virtual firmware, in virtual time.
//!
//! Every test puts a [`Bus`] (or a [`QbmoveBus`]) on a [`VirtualTransport`]: the driver talks to
//! `vsa_sim`'s emulation of the ADV firmware in this process, with the wire's timing (bytes at
//! 2 Mbaud, the firmware's 100 µs latency) on a virtual clock. Nothing sleeps and nothing runs
//! concurrently: the same test gives the same bytes at the same times on every run, so timing
//! is asserted exactly and the driver's own defaults (qbAPI's 4 ms deadline) are used.
//!
//! Cube states are set over the wire, as a host would: readings with SET_ZEROS (the ADV moves
//! each reading by the offset sent), limits and modes with the parameter list and STORE_PARAMS,
//! positions by moving the motors. What the firmware never does (a foreign device on the line,
//! an ACK_ERROR, a frame longer than 128, a pause inside a reply) comes from the transport's
//! reply hook, which edits the firmware's replies on the wire.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use vsa_core::hal::{Actuator, Clock, Error as _, ErrorKind, JointCommand, JointState};
use vsa_core::model::spring::{QbmoveSpring, Spring};
use vsa_qbmove::actuator::{LimitMode, QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::codec::{ACK_ERROR, Firmware, Frame, Request, cmd, encode_frame};
use vsa_qbmove::device::Device;
use vsa_qbmove::error::{Command, Error, ReplyProblem};
use vsa_qbmove::params::ParamValue;
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, Transport, TransportInstant};
use vsa_sim::qbmove::{
    self as vq, Disconnect, DisconnectCause, DueReply, FaultConfig, ReplyFormat, VirtualInstant,
    VirtualTransport, VirtualTransportError,
};

// ---------------------------------------------------------------------------------------------
// The rig.

/// rad per wire tick at resolution 1.
const K: f64 = std::f64::consts::PI / 16384.0;
/// The readings of the fact sheet's §5 example (motor 1, motor 2, shaft).
const GOLDEN: [i16; 3] = [1000, -1000, 100];
/// One byte on the wire: 10 bits at 2 Mbaud.
const BYTE_NS: u64 = 5_000;
/// The virtual firmware's reply latency.
const LATENCY_NS: u64 = 100_000;
const MS: Duration = Duration::from_millis(1);

/// Cubes at rest at 0 without encoder noise, so that readings are exact.
fn quiet(ids: &[u8]) -> vq::VirtualBusConfig {
    let mut c = vq::VirtualBusConfig::with_ids(ids);
    for cube in &mut c.cubes {
        cube.plant.encoder_noise_counts = 0;
    }
    c
}

/// A logging virtual bus with the cubes `ids`, nothing sent yet.
fn plain(ids: &[u8]) -> VirtualTransport {
    VirtualTransport::new(&quiet(ids)).unwrap().with_log()
}

/// Cubes that read `readings` (wire ticks) at rest: SET_ZEROS over the wire, checked; the log
/// is cleared afterwards.
fn rig_reading(cubes: &[(u8, [i16; 3])]) -> VirtualTransport {
    let ids: Vec<u8> = cubes.iter().map(|c| c.0).collect();
    let mut vt = plain(&ids);
    let mut bus = Bus::new(&mut vt);
    for &(id, w) in cubes {
        Device::new(id).set_zeros_raw(&mut bus, w).unwrap();
    }
    // Offsets apply from the firmware's next cycle; a reading that jumps by more than a
    // quarter turn (16384 internal ticks) is only taken after ten cycles (`encoder_reading`).
    bus.wait(20 * MS);
    for &(id, w) in cubes {
        let m = Device::new(id).get_measurements(&mut bus).unwrap();
        assert_eq!(m.raw_ticks, w, "setting up cube {id}");
    }
    drop(bus);
    vt.clear_log();
    vt
}

/// Cubes `ids`, each reading [`GOLDEN`].
fn rig(ids: &[u8]) -> VirtualTransport {
    let cubes: Vec<(u8, [i16; 3])> = ids.iter().map(|&id| (id, GOLDEN)).collect();
    rig_reading(&cubes)
}

fn frame(id: u8, command: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = [0u8; 256];
    let n = encode_frame(id, command, payload, &mut out).unwrap();
    out[..n].to_vec()
}

fn be(values: &[i16]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

fn golden_measurements(id: u8) -> Vec<u8> {
    frame(id, cmd::GET_MEASUREMENTS, &be(&GOLDEN))
}

/// A framed reply for a hook to put on the wire at `due_ns`.
fn reply(cube_id: u8, due_ns: u64, bytes: Vec<u8>) -> DueReply {
    DueReply {
        cube_id,
        due_ns,
        bytes,
        format: ReplyFormat::Frame,
    }
}

fn commands(vt: &VirtualTransport) -> Vec<u8> {
    vt.frames().iter().map(|f| f.command).collect()
}

fn is(request: Option<&Frame>, command: u8) -> bool {
    request.is_some_and(|f| f.command == command)
}

// ---------------------------------------------------------------------------------------------
// Bus and device API.

#[test]
fn ping_writes_the_golden_frame_and_reads_the_golden_reply() {
    let mut vt = rig(&[1]);
    let mut bus = Bus::new(&mut vt);
    let stats = bus.ping(1).unwrap();
    assert_eq!(
        (stats.attempts, stats.retries, stats.skipped_frames),
        (1, 0, 0)
    );
    assert_eq!(stats.bytes_written, 6);
    assert_eq!(stats.bytes_read, 6);
    // The request's 6 bytes, the firmware's latency, the reply's 6 bytes: on the virtual clock.
    assert_eq!(
        stats.elapsed,
        Duration::from_nanos(12 * BYTE_NS + LATENCY_NS)
    );
    let m = Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, GOLDEN);
    drop(bus);
    // §5 golden bytes, both ways.
    let w = vt.writes();
    assert_eq!(w[0].bytes, [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
    assert_eq!(w[1].bytes, [0x3A, 0x3A, 0x01, 0x02, 0x84, 0x84]);
    let r = vt.replies();
    assert_eq!(r[0].bytes, [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
    assert_eq!(
        r[1].bytes,
        [
            0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF
        ]
    );
    assert_eq!(golden_measurements(1), r[1].bytes);
    // The reply left the firmware's latency after the request's last byte.
    assert_eq!(r[1].due_ns, w[1].end_ns + LATENCY_NS);
}

#[test]
fn measurements_currents_and_inputs_come_in_si_and_raw() {
    let mut vt = rig(&[1]);
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    let m = d.get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, [1000, -1000, 100]);
    assert!((m.motor_1_rad - 1000.0 * K).abs() < 1e-12);
    assert!((m.motor_2_rad + 1000.0 * K).abs() < 1e-12);
    assert!((m.shaft_rad - 100.0 * K).abs() < 1e-12);
    assert!((m.motor_1_rad - 0.191_747).abs() < 1e-6);
    // GET_INPUTS: the ADV stores the references negated and sends them as stored; the driver
    // negates them back. A reference shows one to two firmware cycles after it was set.
    d.set_motor_ticks(&mut bus, [500, -500]).unwrap();
    bus.wait(2 * MS);
    let i = d.get_inputs(&mut bus).unwrap();
    assert_eq!(i.raw_ticks, [500, -500]);
    assert!((i.motor_rad[0] - 500.0 * K).abs() < 1e-12);
    // Currents: 0 with the motors off; with them on, stretching the springs, what the
    // firmware measured, in A.
    assert_eq!(d.get_currents(&mut bus).unwrap().raw_ma, [0, 0]);
    d.activate(&mut bus, true).unwrap();
    bus.wait(2 * MS);
    d.set_motor_ticks(&mut bus, [2500, -500]).unwrap();
    bus.wait(Duration::from_secs(3));
    let c = d.get_currents(&mut bus).unwrap();
    let cube = bus.transport().bus().cube(1).unwrap();
    let model = cube.plant().currents_ma(1500.0);
    for k in 0..2 {
        assert!(c.raw_ma[k] != 0, "{c:?}");
        assert!(
            (f64::from(c.raw_ma[k]) - model[k]).abs() <= 1.0,
            "{c:?} {model:?}"
        );
        assert_eq!(c.amps[k], f64::from(c.raw_ma[k]) * 1e-3);
    }
}

#[test]
fn get_info_is_read_until_quiet_and_parsed() {
    let mut vt = rig(&[1]);
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    let info = d.get_info(&mut bus).unwrap();
    let text = bus.transport().bus().cube(1).unwrap().info_text();
    assert_eq!(info.text, text);
    assert!(
        info.text.contains("Firmware version: QBADV"),
        "{}",
        info.text
    );
    assert_eq!(info.max_stiffness_ticks, Some(3000));
    assert_eq!(info.position_limits_ticks, [Some([-15000, 15000]); 2]);
    assert_eq!(info.current_limit_ma, Some(1500));
    assert_eq!(info.firmware(), Some(Firmware::Advanced));
    let s = *bus.last_request().unwrap();
    assert_eq!(s.bytes_read as usize, text.len());
    assert_eq!(s.command, cmd::GET_INFO);
    // The text streams in 32-byte chunks right after the 8-byte request and the latency; the
    // read ends one quiet gap (default 50 ms) after its last byte.
    let wire = Duration::from_nanos((8 + text.len() as u64) * BYTE_NS + LATENCY_NS);
    assert_eq!(s.elapsed, wire + BusConfig::default().quiet_gap);
}

#[test]
fn a_long_reply_ends_at_the_first_gap_longer_than_the_quiet_gap() {
    // The text split in two, the second half `pause` after the first.
    let split = |vt: &mut VirtualTransport, pause: Duration| {
        vt.set_reply_hook(move |req, replies| {
            if is(req, cmd::GET_INFO) {
                let r = replies.remove(0);
                let (a, b) = r.bytes.split_at(r.bytes.len() / 2);
                let later = r.due_ns + pause.as_nanos() as u64;
                replies.push(DueReply {
                    bytes: a.to_vec(),
                    ..r.clone()
                });
                replies.push(DueReply {
                    due_ns: later,
                    bytes: b.to_vec(),
                    ..r
                });
            }
        });
    };
    let mut vt = rig(&[1]);
    let text = vt.bus().cube(1).unwrap().info_text();
    let quiet = BusConfig::default().quiet_gap;
    split(&mut vt, quiet - 5 * MS);
    let info = Device::new(1).get_info(&mut Bus::new(&mut vt)).unwrap();
    assert_eq!(
        info.text, text,
        "a pause shorter than the quiet gap is bridged"
    );
    split(&mut vt, quiet + 10 * MS);
    let info = Device::new(1).get_info(&mut Bus::new(&mut vt)).unwrap();
    assert_eq!(
        info.text,
        text[..text.len() / 2],
        "a longer one ends the reply"
    );
    // The tail arrives after the read ended; by the next request it is stale, and flushed.
    vt.advance(100 * MS);
    // Nothing within the first-byte timeout (500 ms): a timeout naming it.
    vt.set_reply_hook(|req, replies| {
        if is(req, cmd::GET_INFO) {
            replies[0].due_ns += 600_000_000;
        }
    });
    let e = Device::new(1).get_info(&mut Bus::new(&mut vt)).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Timeout {
                id: 1,
                command: Command(cmd::GET_INFO),
                timeout,
                ..
            } if timeout == Duration::from_millis(500)
        ),
        "{e}"
    );
    let s = e.stats().unwrap();
    assert_eq!(s.stale_bytes as usize, text.len() - text.len() / 2);
    assert_eq!(s.elapsed, Duration::from_millis(500));
}

#[test]
fn the_parameter_list_is_read_and_sets_the_limits() {
    let mut vt = rig(&[1]);
    let mut bus = Bus::new(&mut vt);
    let mut d = Device::new(1);
    // New limits in RAM, then to the active memory the list is built from.
    d.set_param(
        &mut bus,
        &ParamValue::PositionLimits([-14000, 15000, -15000, 13000]),
    )
    .unwrap();
    d.store_params(&mut bus).unwrap();
    let mut d = Device::new(1);
    let (params, info) = d.load_limits(&mut bus).unwrap();
    assert_eq!(params.slots.len(), 13);
    assert_eq!(params.id(), Ok(1));
    // The firmware keeps gains as ×65536 fixed point truncated toward zero (memInit's
    // `-0.1 * 65536`) and sends them as floats.
    assert_eq!(
        params.position_pid(),
        Ok([-6553.0 / 65536.0, 0.0, -52428.0 / 65536.0])
    );
    assert_eq!(params.resolutions(), Ok([1, 1, 1]));
    assert_eq!(params.position_limits(), Ok([-14000, 15000, -15000, 13000]));
    assert_eq!(params.current_limit_ma(), Ok(1500));
    assert_eq!(
        params.slot(11).unwrap().label,
        "11 - Pos. limits [inf, sup]:"
    );
    assert_eq!(params.slot(4).unwrap().label, "4 - Startup Activation: NO");
    assert_eq!(info.max_stiffness_ticks, Some(3000));
    assert_eq!(d.limits.motor_ticks, [[-14000, 15000], [-15000, 13000]]);
    assert_eq!(d.limits.max_stiffness_ticks, 3000);
    assert_eq!(d.limits.current_limit_ma, Some(1500));
    assert_eq!(bus.stats().failures, 0);
    // Motor ranges in rad follow slot 11.
    assert!((d.motor_range_rad(1).max - 13000.0 * K).abs() < 1e-12);
    assert!((d.preset_max_rad() - 3000.0 * K).abs() < 1e-12);
    // The read stops once the 1151-byte body is complete, without waiting for a quiet gap.
    d.get_param_list(&mut bus).unwrap();
    let s = *bus.last_request().unwrap();
    assert_eq!(s.bytes_read, 4 + 1151);
    assert_eq!(
        s.elapsed,
        Duration::from_nanos((8 + 4 + 1151) * BYTE_NS + LATENCY_NS)
    );
}

#[test]
fn a_reply_from_another_id_is_skipped_and_counted() {
    let mut vt = rig(&[1]);
    // A foreign device's frame just before the reply (once).
    let mut once = true;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::GET_MEASUREMENTS) && std::mem::take(&mut once) {
            let due = replies[0].due_ns;
            let foreign = frame(2, cmd::GET_MEASUREMENTS, &be(&[7, 7, 7]));
            replies.insert(0, reply(2, due, foreign));
        }
    });
    let mut bus = Bus::new(&mut vt);
    let mut d = Device::new(1);
    let m = d.get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, GOLDEN);
    assert_eq!(bus.last_request().unwrap().skipped_frames, 1);
    // The firmware's own quirk: after setting parameter 1 and before STORE_PARAMS the cube
    // still listens on its old ID but answers with the new one. Only the other ID's reply
    // comes: a typed error naming it.
    d.set_param(&mut bus, &ParamValue::Id(2)).unwrap();
    let e = d.get_measurements(&mut bus).unwrap_err();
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
    assert_eq!(bus.stats().skipped_frames, 2);
    // STORE_PARAMS answers with the old ID; from then on the cube is ID 2. The bus is fine.
    d.store_params(&mut bus).unwrap();
    assert!(matches!(bus.ping(1), Err(Error::Timeout { id: 1, .. })));
    bus.ping(2).unwrap();
}

#[test]
fn a_reply_for_another_command_is_skipped_and_counted() {
    let mut vt = rig(&[1]);
    let mut n = 0;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::GET_MEASUREMENTS) {
            n += 1;
            let due = replies[0].due_ns;
            if n > 1 {
                replies.clear();
            }
            replies.insert(0, reply(1, due, frame(1, cmd::GET_CURRENTS, &be(&[1, 2]))));
        }
    });
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    assert_eq!(d.get_measurements(&mut bus).unwrap().raw_ticks, GOLDEN);
    assert_eq!(bus.last_request().unwrap().skipped_frames, 1);
    let e = d.get_measurements(&mut bus).unwrap_err();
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
    bus.ping(1).unwrap();
}

#[test]
fn a_bad_checksum_is_counted_and_retried_and_the_retry_reported() {
    let mut vt = rig(&[1]);
    let mut n = 0;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::GET_MEASUREMENTS) {
            n += 1;
            if n <= 2 {
                *replies[0].bytes.last_mut().unwrap() ^= 0xFF;
            }
        }
    });
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    // No retries: the corrupted reply is an error that says so.
    bus.set_max_repeats(0);
    let e = d.get_measurements(&mut bus).unwrap_err();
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
    // The bus waited out the deadline for a good frame (qbAPI's 4 ms).
    assert_eq!(e.stats().unwrap().elapsed, Duration::from_millis(4));
    // One retry allowed: the second attempt succeeds, and the retry is visible.
    bus.set_max_repeats(1);
    bus.reset_stats();
    let m = d.get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, GOLDEN);
    let s = *bus.last_request().unwrap();
    assert_eq!((s.attempts, s.retries, s.bad_checksums), (2, 1, 1));
    let total = *bus.stats();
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
fn no_reply_times_out_at_the_deadline_and_the_bus_stays_usable() {
    let mut vt = rig(&[1]);
    let mut swallow = true;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::GET_MEASUREMENTS) && std::mem::take(&mut swallow) {
            replies.clear();
        }
    });
    let mut bus = Bus::new(&mut vt);
    bus.set_reply_timeout(Duration::from_millis(30));
    let d = Device::new(1);
    let t0 = bus.now();
    let e = d.get_measurements(&mut bus).unwrap_err();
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
            // Exactly the deadline, counted from the end of the write (which returns at once).
            assert_eq!(stats.elapsed, Duration::from_millis(30));
        }
        other => panic!("{other}"),
    }
    assert_eq!(bus.now().saturating_since(t0), Duration::from_millis(30));
    assert_eq!(e.kind(), ErrorKind::Timeout);
    let msg = e.to_string();
    assert!(
        msg.contains("ID 1") && msg.contains("GET_MEASUREMENTS") && msg.contains("30ms"),
        "{msg}"
    );
    // The next request works.
    assert_eq!(d.get_measurements(&mut bus).unwrap().raw_ticks, GOLDEN);
    assert_eq!(bus.stats().timeouts, 1);
    // A wrong ID simply times out.
    assert!(matches!(
        Device::new(9).ping(&mut bus),
        Err(Error::Timeout { id: 9, .. })
    ));
}

#[test]
fn a_frame_longer_than_128_is_dropped_with_a_typed_error() {
    let mut vt = rig(&[1]);
    let mut once = true;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::GET_MEASUREMENTS) && std::mem::take(&mut once) {
            let mut b = vec![0x3A, 0x3A, 0x01, 0x81, cmd::GET_MEASUREMENTS];
            b.extend(std::iter::repeat_n(0x00, 128));
            replies[0].bytes = b;
        }
    });
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    let e = d.get_measurements(&mut bus).unwrap_err();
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
    assert_eq!(bus.last_request().unwrap().bad_lengths, 1);
    assert_eq!(d.get_measurements(&mut bus).unwrap().raw_ticks, GOLDEN);
}

#[test]
fn stale_input_is_flushed_before_a_request() {
    // After a ping reply, a late, wrong measurement frame: it must not be taken for the
    // answer to the next request.
    let mut vt = rig(&[1]);
    vt.set_reply_hook(|req, replies| {
        if is(req, cmd::PING) {
            let late = replies[0].due_ns + 5_000_000;
            let stale = frame(1, cmd::GET_MEASUREMENTS, &be(&[9, 9, 9]));
            replies.push(reply(1, late, stale));
        }
    });
    let mut bus = Bus::new(&mut vt);
    bus.ping(1).unwrap();
    bus.wait(40 * MS);
    let m = Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, GOLDEN);
    assert_eq!(bus.last_request().unwrap().stale_bytes, 12);
}

#[test]
fn a_late_reply_to_an_earlier_request_is_skipped_not_taken() {
    // Every reply 6 ms late (fault injection): the ping times out at qbAPI's 4 ms; its reply
    // comes while the next request waits, and is skipped as the answer to another command.
    let faults = FaultConfig {
        delay_rate: 1.0,
        delay: 6 * MS,
        ..FaultConfig::default()
    };
    let mut vt = VirtualTransport::new(&quiet(&[1]))
        .unwrap()
        .with_faults(faults);
    let mut bus = Bus::new(&mut vt);
    assert!(matches!(bus.ping(1), Err(Error::Timeout { id: 1, .. })));
    bus.set_reply_timeout(10 * MS);
    let m = Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, [0, 0, 0]);
    let s = *bus.last_request().unwrap();
    assert_eq!((s.skipped_frames, s.stale_bytes), (1, 0));
    assert_eq!(bus.transport().counters().replies_delayed, 2);
}

#[test]
fn ack_commands_ack_error_and_zeroing_at_the_present_position() {
    let mut vt = plain(&[1]);
    // The firmware never answers ACK_ERROR: the hook turns the ACK of the first STORE_PARAMS
    // into one (`:: 01 02 00 00`, byte for byte a ping reply).
    let mut once = true;
    vt.set_reply_hook(move |req, replies| {
        if is(req, cmd::STORE_PARAMS) && std::mem::take(&mut once) {
            replies[0].bytes = frame(1, ACK_ERROR, &[]);
        }
    });
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1);
    let e = d.store_params(&mut bus).unwrap_err();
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
    assert_eq!(e.kind(), ErrorKind::Protocol);
    d.store_params(&mut bus).unwrap();

    // Move the motors away from zero, switch them off and let the link settle.
    d.activate(&mut bus, true).unwrap();
    bus.wait(2 * MS);
    d.set_motor_ticks(&mut bus, [1200, 800]).unwrap();
    bus.wait(Duration::from_secs(1));
    d.activate(&mut bus, false).unwrap();
    bus.wait(Duration::from_secs(8));
    let w = d.get_measurements(&mut bus).unwrap().raw_ticks;
    assert!((w[0] - 1200).abs() <= 8 && (w[1] - 800).abs() <= 8, "{w:?}");
    assert!((w[2] - 1000).abs() <= 16, "{w:?}");
    assert_eq!(
        d.get_measurements(&mut bus).unwrap().raw_ticks,
        w,
        "settled"
    );
    // SET_ZEROS at the present position (ADV): zero offsets, read, then the negated reading;
    // afterwards all three sensors read zero there.
    let before = bus.transport().writes().len();
    let offsets = d.set_zeros(&mut bus).unwrap();
    assert_eq!(offsets, w.map(i16::wrapping_neg));
    bus.wait(5 * MS);
    assert_eq!(d.get_measurements(&mut bus).unwrap().raw_ticks, [0, 0, 0]);
    drop(bus);
    let zeros: Vec<Vec<u8>> = vt.frames()[before..]
        .iter()
        .filter(|f| f.command == cmd::SET_ZEROS)
        .map(|f| f.payload().to_vec())
        .collect();
    assert_eq!(zeros, [be(&[0, 0, 0]), be(&offsets)]);
}

#[test]
fn sign_dependent_commands_are_refused_when_the_firmware_is_unknown() {
    let mut vt = rig(&[1]);
    let before = vt.counters().bytes_written;
    let mut bus = Bus::new(&mut vt);
    let d = Device::new(1).with_firmware(Firmware::Unknown);
    for e in [
        d.get_inputs(&mut bus).map(drop).unwrap_err(),
        d.set_zeros(&mut bus).map(drop).unwrap_err(),
        d.set_zeros_raw(&mut bus, [0; 3]).unwrap_err(),
    ] {
        assert!(matches!(e, Error::FirmwareUnknown { id: 1, .. }), "{e}");
        assert_eq!(e.kind(), ErrorKind::Unsupported);
    }
    let mut d = d;
    assert!(matches!(
        d.set_param(&mut bus, &ParamValue::Offsets([0; 3])),
        Err(Error::FirmwareUnknown { .. })
    ));
    drop(bus);
    assert_eq!(vt.counters().bytes_written, before);
}

#[test]
fn parameters_watchdog_and_baud_rate_frames_reach_the_firmware() {
    let mut vt = rig(&[1]);
    let mut bus = Bus::new(&mut vt);
    let mut d = Device::new(1);
    d.set_param(
        &mut bus,
        &ParamValue::PositionLimits([-10000, 10000, -12000, 12000]),
    )
    .unwrap();
    assert_eq!(d.limits.motor_ticks, [[-10000, 10000], [-12000, 12000]]);
    assert!(matches!(
        d.set_param(&mut bus, &ParamValue::Id(0)),
        Err(Error::Limit { field: "id", .. })
    ));
    d.set_watchdog(&mut bus, Some(Duration::from_secs(5)))
        .unwrap();
    d.set_baud_rate(&mut bus, BaudRate::B460800).unwrap();
    {
        let vt = bus.transport();
        let f = vt.frames();
        let set: Vec<&Frame> = f
            .iter()
            .filter(|f| f.command == cmd::GET_PARAM_LIST)
            .collect();
        assert_eq!(set.len(), 1);
        assert_eq!(&set[0].payload()[..2], [0x00, 0x0B]);
        assert_eq!(f.last().unwrap().payload(), [0x0D]);
        // The firmware took them: limits (internal ticks, ×2 at resolution 1), watchdog byte
        // (250 = 5 s), the UART divider.
        let cube = vt.bus().cube(1).unwrap();
        assert_eq!(cube.memory().pos_lim_inf, [-20000, -24000]);
        assert_eq!(cube.memory().pos_lim_sup, [20000, 24000]);
        assert_eq!(cube.memory().watchdog_period, 0xFA);
        assert_eq!(cube.active_memory().baud_rate, 0x0D);
    }
    // Set-param is refused while the motors are on (GET_ACTIVATE shows them a cycle later).
    d.activate(&mut bus, true).unwrap();
    bus.wait(2 * MS);
    assert!(matches!(
        d.set_param(&mut bus, &ParamValue::CurrentLimit(1000)),
        Err(Error::MotorsOn { id: 1, .. })
    ));
    d.activate(&mut bus, false).unwrap();
    bus.wait(2 * MS);
    d.set_param(&mut bus, &ParamValue::Id(2)).unwrap();
    drop(bus);
    assert_eq!(vt.frames().last().unwrap().payload(), [0x00, 0x01, 0x02]);
    assert_eq!(vt.bus().cube(1).unwrap().reply_id(), 2);
}

#[test]
fn scan_finds_the_cubes_that_answer() {
    let mut vt = rig(&[1, 3]);
    let mut bus = Bus::new(&mut vt);
    let t0 = bus.now();
    let found = bus.scan(0..=5).unwrap();
    assert_eq!(found, [1, 3]);
    // IDs 2, 4 and 5 each cost two pings of 5 ms (V7's scan); 1 and 3 answer at once.
    let took = bus.now().saturating_since(t0);
    assert!(took >= 30 * MS && took < 31 * MS, "{took:?}");
    // Broadcast requests with a reply are refused before anything is written.
    let before = bus.transport().counters().bytes_written;
    assert!(matches!(
        bus.request(0, &Request::Ping, Firmware::Advanced),
        Err(Error::BadId { id: 0, .. })
    ));
    assert_eq!(bus.transport().counters().bytes_written, before);
}

/// The virtual transport under a caller that is descheduled through every wait: each read
/// starts only 20 ms after its deadline.
struct Descheduled(VirtualTransport);

impl Transport for Descheduled {
    type Error = VirtualTransportError;
    type Instant = VirtualInstant;
    fn now(&self) -> VirtualInstant {
        self.0.now()
    }
    fn wait_until(&mut self, deadline: VirtualInstant) {
        self.0.wait_until(deadline)
    }
    fn is_timeout_error(e: &VirtualTransportError) -> bool {
        VirtualTransport::is_timeout_error(e)
    }
    fn discard_input(&mut self) -> Result<usize, VirtualTransportError> {
        self.0.discard_input()
    }
    fn write_frame(&mut self, frame: &[u8]) -> Result<(), VirtualTransportError> {
        self.0.write_frame(frame)
    }
    fn read_until(
        &mut self,
        buf: &mut [u8],
        deadline: VirtualInstant,
    ) -> Result<usize, VirtualTransportError> {
        self.0.wait_until(deadline.after(20 * MS));
        self.0.read_until(buf, deadline)
    }
    fn set_baud_rate(&mut self, baud: u32) -> Result<(), VirtualTransportError> {
        self.0.set_baud_rate(baud)
    }
}

#[test]
fn a_reply_that_arrived_while_the_caller_was_descheduled_is_not_a_timeout() {
    let mut bus = Bus::new(Descheduled(rig(&[1])));
    bus.set_reply_timeout(Duration::from_millis(1));
    // The reply is in the buffer 20 ms before the (late) read: it is taken.
    let m = Device::new(1).get_measurements(&mut bus).unwrap();
    assert_eq!(m.raw_ticks, GOLDEN);
    assert_eq!(bus.stats().timeouts, 0);
    assert_eq!(bus.last_request().unwrap().elapsed, 21 * MS);
    // A cube that did not answer still times out (the late read does not wait).
    assert!(matches!(
        Device::new(9).ping(&mut bus),
        Err(Error::Timeout { id: 9, .. })
    ));
    assert_eq!(bus.stats().timeouts, 1);
}

#[test]
fn faults_cost_retries_and_no_corrupted_value_is_accepted() {
    let faults = FaultConfig {
        drop_rate: 0.1,
        corrupt_rate: 0.1,
        seed: 7,
        ..FaultConfig::default()
    };
    let run = || {
        let mut vt = rig(&[1]).with_faults(faults);
        let setup = vt.counters().writes;
        let mut bus = Bus::new(&mut vt);
        bus.set_max_repeats(2);
        let d = Device::new(1);
        let mut failed = 0;
        for _ in 0..300 {
            match d.get_measurements(&mut bus) {
                Ok(m) => assert_eq!(m.raw_ticks, GOLDEN),
                Err(Error::Timeout { .. } | Error::BadReply { .. }) => failed += 1,
                Err(e) => panic!("{e}"),
            }
        }
        let stats = *bus.stats();
        drop(bus);
        let c = vt.counters();
        // Every corrupted reply was caught by its checksum, every lost one cost its deadline.
        assert_eq!(stats.bad_checksums, c.replies_corrupted);
        assert!(c.replies_dropped > 10 && c.replies_corrupted > 10, "{c:?}");
        assert_eq!(stats.retries + 300, c.writes - setup);
        assert_eq!(stats.failures, failed);
        (stats, c, vt.now_ns())
    };
    // Seeded, in virtual time: the same faults at the same times on every run.
    assert_eq!(run(), run());
}

#[test]
fn a_disconnect_is_an_io_error_of_kind_disconnected_with_its_source() {
    let faults = FaultConfig {
        disconnect: Some(Disconnect::AfterRequests(3)),
        ..FaultConfig::default()
    };
    let mut vt = VirtualTransport::new(&quiet(&[1]))
        .unwrap()
        .with_faults(faults);
    let mut bus = Bus::new(&mut vt);
    bus.ping(1).unwrap();
    bus.ping(1).unwrap();
    // The third request is the last: it gets no reply, and the line is gone.
    let e = bus.ping(1).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(
        e.to_string().starts_with(
            "serial port failed while reading a reply: the virtual qbmove bus was disconnected"
        ),
        "{e}"
    );
    let source = std::error::Error::source(&e).unwrap();
    assert_eq!(
        source.downcast_ref::<VirtualTransportError>(),
        Some(&VirtualTransportError::Disconnected {
            cause: DisconnectCause::Fault
        })
    );
    let e = bus.ping(1).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Io {
                op: "discarding stale input",
                ..
            }
        ),
        "{e}"
    );
    // The host cannot switch the virtual bus's rate.
    let mut vt = VirtualTransport::new(&quiet(&[1])).unwrap();
    let mut bus = Bus::new(&mut vt);
    bus.set_host_baud_rate(BaudRate::B2000000).unwrap();
    let e = bus.set_host_baud_rate(BaudRate::B460800).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(e.to_string().contains("460800"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// hal::Actuator for a bus of cubes.

fn connect<'a>(
    vt: &'a mut VirtualTransport,
    ids: &[u8],
    config: QbmoveBusConfig,
) -> QbmoveBus<&'a mut VirtualTransport> {
    QbmoveBus::connect(Bus::new(vt), ids, config).unwrap()
}

#[test]
fn nothing_moves_on_connect_and_enable_holds_the_measured_position() {
    let mut vt = rig(&[1]);
    let mut cubes = connect(&mut vt, &[1], QbmoveBusConfig::default());
    // Connect only pinged and read.
    let vt = cubes.bus().transport();
    assert_eq!(
        commands(vt),
        [cmd::PING, cmd::GET_PARAM_LIST, cmd::GET_INFO]
    );
    let l = cubes.limits(0);
    assert!((l.preset_rad.max - 3000.0 * K).abs() < 1e-12);
    assert!((l.motor_rad.max - 15000.0 * K).abs() < 1e-12);
    assert!((l.equilibrium_rad.max - 12000.0 * K).abs() < 1e-12);
    cubes.bus_mut().transport_mut().clear_log();
    cubes.set_enabled(true).unwrap();
    let vt = cubes.bus().transport();
    let f = vt.frames();
    let order: Vec<u8> = f.iter().map(|f| f.command).collect();
    assert_eq!(
        order[..5],
        [
            cmd::GET_MEASUREMENTS,
            cmd::SET_INPUTS,
            cmd::SET_WATCHDOG,
            cmd::ACTIVATE,
            cmd::GET_ACTIVATE
        ]
    );
    // The firmware shows the activation from its next cycle: the driver polls until it does.
    assert!(
        order[5..].iter().all(|&c| c == cmd::GET_ACTIVATE),
        "{order:?}"
    );
    assert!(order.len() <= 10, "{order:?}");
    // The references sent before activation are the measured motor positions (§5 bytes).
    assert_eq!(
        vt.writes()[1].bytes,
        [0x3A, 0x3A, 0x01, 0x06, 0x82, 0x03, 0xE8, 0xFC, 0x18, 0x8D]
    );
    assert_eq!(f[2].payload(), [25]); // 500 ms
    assert_eq!(f[3].payload(), [0x03]);
    assert!(cubes.is_enabled());
    assert!(vt.bus().cube(1).unwrap().motors_on());
    // And nothing moved: the motors hold where they stood (within far less than one encoder
    // count, 1.5e-3 rad).
    cubes.wait_until_ns(cubes.now_ns() + 200_000_000);
    let motors = cubes
        .bus()
        .transport()
        .bus()
        .cube(1)
        .unwrap()
        .plant()
        .motors_rad();
    assert!(motors.iter().all(|m| m.abs() < 1e-4), "{motors:?}");
    // Off: ACTIVATE(0), watchdog off, checked.
    cubes.bus_mut().transport_mut().clear_log();
    cubes.set_enabled(false).unwrap();
    let vt = cubes.bus().transport();
    let order = commands(vt);
    assert_eq!(
        order[..3],
        [cmd::ACTIVATE, cmd::SET_WATCHDOG, cmd::GET_ACTIVATE]
    );
    assert!(
        order[3..].iter().all(|&c| c == cmd::GET_ACTIVATE),
        "{order:?}"
    );
    assert_eq!(vt.bus().cube(1).unwrap().activation(), 0);
    assert!(!vt.bus().cube(1).unwrap().motors_on());
}

#[test]
fn enable_is_refused_when_a_motor_stands_outside_its_limits_or_activation_fails() {
    let mut vt = rig_reading(&[(1, [16000, 0, 0])]);
    let mut cubes = connect(&mut vt, &[1], QbmoveBusConfig::default());
    cubes.bus_mut().transport_mut().clear_log();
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
    assert!(!commands(cubes.bus().transport()).contains(&cmd::SET_INPUTS));
    assert!(!cubes.is_enabled());
    drop(cubes);

    // The firmware refuses to switch on while an encoder reads beyond ±26000 internal ticks
    // (the shaft here: 14000 wire ticks at resolution 1), within the driver's motor limits.
    let mut vt = rig_reading(&[(1, [1000, -1000, 14000])]);
    let mut cubes = connect(&mut vt, &[1], QbmoveBusConfig::default());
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
    assert!(!cubes.is_enabled());
    // The driver polled GET_ACTIVATE six times, 2 ms apart, before giving up.
    let polls = commands(cubes.bus().transport())
        .iter()
        .filter(|&&c| c == cmd::GET_ACTIVATE)
        .count();
    assert!(polls >= 6, "{polls}");
}

#[test]
fn three_cubes_are_read_and_commanded_in_one_call() {
    let mut vt = rig_reading(&[(1, GOLDEN), (2, [2000, 0, -300]), (3, [-500, -700, 40])]);
    let config = QbmoveBusConfig {
        read_currents: true,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut vt, &[1, 2, 3], config);
    assert_eq!(cubes.joints(), 3);
    assert_eq!(cubes.requests_per_read(), 6);
    let mut s = [JointState::default(); 3];
    cubes.read(&mut s).unwrap();
    assert!((s[1].motor_1_rad - 2000.0 * K).abs() < 1e-12);
    assert!((s[1].shaft_rad + 300.0 * K).abs() < 1e-12);
    assert!((s[2].motor_2_rad + 700.0 * K).abs() < 1e-12);
    assert_eq!(s[0].currents_a, [0.0, 0.0]); // motors off
    assert!(s[0].stamp_ns < s[1].stamp_ns && s[1].stamp_ns < s[2].stamp_ns);
    assert_eq!(s[0].shaft_rad_per_sec, 0.0);
    // Stiffness from the eq. (87) model at the measured preset and deflection.
    let spring = QbmoveSpring::PAPER_EQ_87;
    let want = spring.stiffness(s[0].deflection_rad(), s[0].preset_rad());
    assert!((s[0].stiffness_nm_per_rad - want).abs() < 1e-12);
    // A second read gives a velocity by backward difference: the shaft reading moves by 64.
    Device::new(1)
        .set_zeros_raw(cubes.bus_mut(), [1000, -1000, 164])
        .unwrap();
    cubes.wait_until_ns(cubes.now_ns() + 10_000_000);
    let mut s2 = [JointState::default(); 3];
    cubes.read(&mut s2).unwrap();
    let dt = (s2[0].stamp_ns - s[0].stamp_ns) as f64 * 1e-9;
    assert!((s2[0].shaft_rad_per_sec - 64.0 * K / dt).abs() < 1e-9);
    assert_eq!(s2[1].shaft_rad_per_sec, 0.0);

    cubes.set_enabled(true).unwrap();
    cubes.bus_mut().transport_mut().clear_log();
    let d_max = 3000.0 * K;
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
    let f = cubes.bus().transport().frames();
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
    // The cubes move; cube 1 stretches its springs and draws current.
    cubes.wait_until_ns(cubes.now_ns() + 500_000_000);
    let mut s3 = [JointState::default(); 3];
    cubes.read(&mut s3).unwrap();
    assert!((s3[0].equilibrium_rad() - 0.1).abs() < 2e-3, "{:?}", s3[0]);
    assert!(
        (s3[0].preset_rad() - 0.5 * d_max).abs() < 2e-3,
        "{:?}",
        s3[0]
    );
    assert!((s3[1].motor_1_rad - 0.2).abs() < 2e-3, "{:?}", s3[1]);
    assert!(s3[0].currents_a.iter().all(|&a| a != 0.0), "{:?}", s3[0]);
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
    let mut vt = rig(&[1, 2]);
    let mut cubes = connect(&mut vt, &[1, 2], QbmoveBusConfig::default());
    cubes.set_enabled(true).unwrap();
    let before = cubes.bus().transport().counters().bytes_written;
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
    assert_eq!(
        cubes.bus().transport().counters().bytes_written,
        before,
        "the cubes saw bytes"
    );
    // The bus is still usable.
    cubes.command(&[ok, ok]).unwrap();
    assert!(cubes.bus().transport().counters().bytes_written > before);
}

#[test]
fn clamping_mode_clamps_to_the_limits_and_counts() {
    let mut vt = rig(&[1]);
    let config = QbmoveBusConfig {
        limit_mode: LimitMode::Clamp,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut vt, &[1], config);
    cubes.set_enabled(true).unwrap();
    cubes.bus_mut().transport_mut().clear_log();
    cubes
        .command(&[JointCommand::Motors {
            motor_1_rad: 3.0,
            motor_2_rad: -0.1,
        }])
        .unwrap();
    let f = cubes.bus().transport().frames();
    assert_eq!(f[0].command, cmd::SET_INPUTS);
    assert_eq!(f[0].payload(), be(&[15000, -522]));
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
    let mut vt = rig(&[1, 2]);
    let mut cubes = connect(&mut vt, &[1, 2], QbmoveBusConfig::default());
    cubes.set_enabled(true).unwrap();
    assert_eq!(
        cubes.bus().transport().bus().cube(2).unwrap().activation(),
        3
    );
    cubes.bus_mut().transport_mut().clear_log();
    drop(cubes);
    let f = vt.frames();
    for id in [1, 2] {
        let sent: Vec<(u8, Vec<u8>)> = f
            .iter()
            .filter(|f| f.id == id)
            .map(|f| (f.command, f.payload().to_vec()))
            .collect();
        assert_eq!(
            sent,
            [(cmd::ACTIVATE, vec![0]), (cmd::SET_WATCHDOG, vec![0])]
        );
    }
    // The firmware applies them on its next cycle.
    vt.advance(2 * MS);
    for id in [1, 2] {
        let cube = vt.bus().cube(id).unwrap();
        assert_eq!(cube.activation(), 0);
        assert!(!cube.motors_on());
        assert_eq!(cube.memory().watchdog_period, 0);
    }
}

#[test]
fn a_bus_that_never_enabled_the_motors_leaves_them_alone_on_drop() {
    // A read-only session (vsa read) must not switch off motors someone else switched on.
    let mut vt = rig(&[1]);
    let cubes = connect(&mut vt, &[1], QbmoveBusConfig::default());
    let before = cubes.bus().transport().counters().writes;
    drop(cubes);
    assert_eq!(vt.counters().writes, before);
}

#[test]
fn connect_refuses_silent_duplicate_and_misconfigured_cubes() {
    let mut vt = rig(&[1]);
    let e = QbmoveBus::connect(Bus::new(&mut vt), &[1, 4], QbmoveBusConfig::default()).unwrap_err();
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
    let e = QbmoveBus::connect(Bus::new(&mut vt), &[1, 1], QbmoveBusConfig::default()).unwrap_err();
    assert!(matches!(e, Error::BadId { id: 1, .. }), "{e}");
    // A cube in current control would read SET_INPUTS as mA: refused on connect.
    let mut bus = Bus::new(&mut vt);
    let mut d = Device::new(1);
    d.set_param(&mut bus, &ParamValue::ControlMode(2)).unwrap();
    d.store_params(&mut bus).unwrap();
    let e = QbmoveBus::connect(bus, &[1], QbmoveBusConfig::default()).unwrap_err();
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
    let mut vt = rig(&[1]);
    let config = QbmoveBusConfig {
        firmware: None,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = connect(&mut vt, &[1], config);
    assert_eq!(cubes.devices().next().unwrap().firmware, Firmware::Advanced);
    let t = cubes.fit_to_period(Duration::from_millis(10));
    assert_eq!(t, Duration::from_millis(8));
    // Per request, not shared among the cubes of a read (a late reply overruns, it is not lost).
    let mut vt3 = rig(&[1, 2, 3]);
    let mut three = connect(&mut vt3, &[1, 2, 3], QbmoveBusConfig::default());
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

/// A 1 kHz loop over three cubes for one virtual second: the equilibrium follows a step.
fn tick_loop() -> (Vec<JointState>, u64, vsa_qbmove::transport::BusStats) {
    let mut vt = VirtualTransport::new(&vq::VirtualBusConfig::with_ids(&[1, 2, 3])).unwrap();
    let mut cubes = connect(&mut vt, &[1, 2, 3], QbmoveBusConfig::default());
    cubes.fit_to_period(MS);
    cubes.set_enabled(true).unwrap();
    let start = cubes.now_ns();
    let mut states = [JointState::default(); 3];
    let mut overruns = 0;
    let mut trace = Vec::new();
    for k in 1..=1000u64 {
        cubes.read(&mut states).unwrap();
        trace.push(states[0]);
        let target = if k > 100 { 0.3 } else { 0.0 };
        let hold = [JointCommand::EquilibriumPreset {
            equilibrium_rad: target,
            preset_rad: 0.2,
        }; 3];
        cubes.command(&hold).unwrap();
        let deadline = start + k * 1_000_000;
        overruns += u64::from(cubes.now_ns() > deadline);
        cubes.wait_until_ns(deadline);
    }
    assert_eq!(
        overruns, 0,
        "three reads and three commands fit 1 ms at 2 Mbaud"
    );
    assert_eq!(cubes.now_ns(), start + 1_000_000_000);
    cubes.shutdown().unwrap();
    let stats = *cubes.bus().stats();
    (trace, cubes.now_ns(), stats)
}

#[test]
fn a_control_loop_runs_deterministically_and_faster_than_real_time() {
    let wall = std::time::Instant::now();
    let (trace, end_ns, stats) = tick_loop();
    let took = wall.elapsed();
    assert!(
        took < Duration::from_secs(1),
        "one virtual second took {took:?}"
    );
    assert_eq!(stats.failures, 0);
    // The equilibrium reached the step (encoder noise is on: within a few counts).
    let last = trace.last().unwrap();
    assert!((last.equilibrium_rad() - 0.3).abs() < 0.01, "{last:?}");
    assert!(trace[50].equilibrium_rad().abs() < 0.01, "{:?}", trace[50]);
    // Stamps one period apart: the loop's schedule is the transport's clock.
    let dt = trace[500].stamp_ns - trace[499].stamp_ns;
    assert_eq!(dt, 1_000_000);
    // Bit for bit the same on a second run.
    let (again, end_again, stats_again) = tick_loop();
    assert_eq!((end_ns, stats), (end_again, stats_again));
    assert!(trace.iter().zip(&again).all(|(a, b)| a == b));
}
