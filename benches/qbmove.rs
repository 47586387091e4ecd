//! The qbmove frame codec: encode a request, decode a reply (targets ≤ 50 ns each).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::qbmove::codec::{Decoder, Firmware, MAX_FRAME, Reply, Request};

/// The fact sheet's §5 GET_MEASUREMENTS reply: 1000, −1000, 100 ticks.
const MEASUREMENTS_REPLY: [u8; 12] = [
    0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF,
];

fn codec(c: &mut Criterion) {
    let mut g = c.benchmark_group("codec");
    g.throughput(Throughput::Elements(1));
    let mut buf = [0u8; MAX_FRAME];
    g.bench_function("encode/get_measurements", |b| {
        b.iter(|| Request::GetMeasurements.encode(black_box(1), &mut buf))
    });
    g.bench_function("encode/set_pos_stiff", |b| {
        b.iter(|| {
            Request::SetPosStiff {
                position: black_box(1000),
                stiffness: black_box(16383),
            }
            .encode(black_box(1), &mut buf)
        })
    });
    let mut decoder = Decoder::new();
    g.bench_function("decode/frame", |b| {
        b.iter(|| decoder.push_slice(black_box(&MEASUREMENTS_REPLY)))
    });
    g.bench_function("decode/frame_byte_by_byte", |b| {
        b.iter(|| {
            let mut out = None;
            for &byte in black_box(&MEASUREMENTS_REPLY) {
                out = decoder.push(byte);
            }
            out
        })
    });
    g.bench_function("decode/measurements_reply", |b| {
        b.iter(|| {
            let (_, frame) = decoder.push_slice(black_box(&MEASUREMENTS_REPLY));
            match frame {
                Some(Ok(f)) => {
                    Reply::parse(&Request::GetMeasurements, 1, &f, Firmware::Advanced).ok()
                }
                _ => None,
            }
        })
    });
    g.finish();
}

/// Three cubes on one virtual bus (vsa-sim's pty server): one tick = read every cube
/// (GET_MEASUREMENTS) + command every cube (SET_POS_STIFF), through `hal::Actuator`.
///
/// First a paced 1 kHz run of 5000 ticks against each server mode (sleeping between requests,
/// and busy-polling like the firmware), printing the achieved rate, the tick's own duration and
/// the start jitter (p50, p99, max), failed ticks and overruns, and the bus's exchange times.
/// Then criterion times back-to-back ticks against the busy-polling server.
fn control_loop(c: &mut Criterion) {
    use vsa::base::hal::{Actuator, Clock, JointCommand, JointState};
    use vsa::qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
    use vsa::qbmove::transport::{BaudRate, Bus};
    use vsa::sim::qbmove::{ServeConfig, VirtualBusServer, serve};

    let hold = [JointCommand::EquilibriumPreset {
        equilibrium_rad: 0.0,
        preset_rad: 0.2,
    }; 3];
    let connect = |busy_poll: bool| -> (VirtualBusServer, QbmoveBus) {
        let server = serve(ServeConfig {
            busy_poll,
            ..ServeConfig::with_ids(&[1, 2, 3])
        })
        .expect("virtual bus");
        let bus = Bus::open(server.path(), BaudRate::B2000000).expect("open the pty");
        let mut cubes =
            QbmoveBus::connect(bus, &[1, 2, 3], QbmoveBusConfig::default()).expect("connect");
        // Switched on before the deadlines are fitted to the 1 ms period, and tried again: a
        // scheduler stall of a few ms on this VM must not end the benchmark before it starts.
        let mut on = cubes.set_enabled(true);
        for _ in 0..3 {
            if on.is_ok() {
                break;
            }
            on = cubes.set_enabled(true);
        }
        on.expect("motors on");
        cubes.fit_to_period(Duration::from_millis(1));
        cubes.bus_mut().reset_stats();
        (server, cubes)
    };
    let tick = |cubes: &mut QbmoveBus, states: &mut [JointState; 3]| -> bool {
        let read = cubes.read(states).is_ok();
        cubes.command(&hold).is_ok() && read
    };
    let us = |v: &mut Vec<u64>, p: f64| {
        v.sort_unstable();
        v[((v.len() - 1) as f64 * p) as usize] as f64 * 1e-3
    };

    let mut states = [JointState::default(); 3];
    let mut kept = None;
    for busy_poll in [false, true] {
        let (server, mut cubes) = connect(busy_poll);
        let n = 5000u64;
        let (mut jitter, mut took) = (Vec::new(), Vec::new());
        let (mut errors, mut overruns) = (0u64, 0u64);
        let t0 = cubes.now_ns();
        let wall = std::time::Instant::now();
        for k in 0..n {
            let deadline = t0 + k * 1_000_000;
            cubes.wait_until_ns(deadline);
            let start = cubes.now_ns();
            jitter.push(start.saturating_sub(deadline));
            errors += u64::from(!tick(&mut cubes, &mut states));
            let end = cubes.now_ns();
            took.push(end - start);
            overruns += u64::from(end > deadline + 1_000_000);
        }
        let rate = n as f64 / wall.elapsed().as_secs_f64();
        let long = took.iter().filter(|&&t| t > 1_000_000).count();
        let st = *cubes.bus().stats();
        let mode = if busy_poll {
            "busy-polling"
        } else {
            "sleeping"
        };
        eprintln!(
            "control_loop/3_cubes, {mode} server, paced at 1 kHz for {n} ticks: achieved \
             {rate:.1} Hz; tick p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({long} ticks over 1 ms); \
             start jitter p50 {:.1} \
             µs, p99 {:.1} µs, max {:.1} µs; {errors} failed ticks ({} timeouts, {} bad replies), \
             {overruns} overruns (ticks ending after the next one was due, catching up \
             included); mean exchange {:.1} µs, longest {:.1} µs; server writes late \
             by {:.1} µs on average, {:.1} µs at most; server saw {} client opens, {} hang-ups",
            us(&mut took, 0.5),
            us(&mut took, 0.99),
            us(&mut took, 1.0),
            us(&mut jitter, 0.5),
            us(&mut jitter, 0.99),
            us(&mut jitter, 1.0),
            st.timeouts,
            st.failures - st.timeouts,
            st.total_elapsed.as_secs_f64() * 1e6 / st.requests.max(1) as f64,
            st.max_elapsed.as_secs_f64() * 1e6,
            server.counters().mean_write_late_ns() as f64 * 1e-3,
            server.counters().write_late_max_ns as f64 * 1e-3,
            server.counters().opens,
            server.counters().hangups,
        );
        if busy_poll {
            kept = Some((server, cubes));
        } else {
            cubes.set_enabled(false).expect("motors off");
        }
    }

    let (_server, mut cubes) = kept.expect("the busy-polling bus");
    let mut g = c.benchmark_group("control_loop");
    g.throughput(Throughput::Elements(1));
    g.bench_function("3_cubes_read_and_command", |b| {
        b.iter(|| black_box(tick(&mut cubes, &mut states)))
    });
    g.finish();
    cubes.set_enabled(false).expect("motors off");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .sample_size(40);
    targets = codec, control_loop
}
criterion_main!(benches);
