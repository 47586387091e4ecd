//! Cost of writing the log: joint states of 3 cubes at 1 kHz (what `vsa read --ids 1,2,3 --rate
//! 1000 --out` writes), per simulated 1 ms tick.
//!
//! Each tick builds and writes three `foxglove.JointStates` messages (shaft, motor_1, motor_2,
//! as `vsa read` records them) with the recorder's defaults: zstd chunks, a chunk finished,
//! flushed and `fsync`ed every second of log time. Files go to Cargo's target tmp directory (a
//! real disk, so the syncs cost what they cost), restarted every [`SEGMENT_TICKS`] ticks so they
//! stay small; creating and finishing a file is not timed. Criterion's time is per tick, its
//! throughput messages per second. Budget: under 10 % of the 1 ms tick, i.e. < 100 µs.
//!
//! Variants: `zstd` (the default), `zstd_no_sync` (what the syncs cost), `uncompressed`, and
//! `damp_1_joint` (one joint's states and `vsa.Stiffness` per tick, what `vsa damp` writes).

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use vsa::log::{
    Channel, Compression, JointState, JointStates, Recorder, RecorderOptions, Stiffness, Timestamp,
};

/// The control period: 1 kHz.
const TICK_NS: u64 = 1_000_000;
/// Ticks per file before a new one is started (60 s of log time).
const SEGMENT_TICKS: u64 = 60_000;
/// Cubes on the bus.
const CUBES: usize = 3;

fn cube_states(t_ns: u64, cube: usize) -> JointStates {
    let t = t_ns as f64 * 1e-9 + cube as f64;
    JointStates {
        timestamp: Timestamp::from_ns(t_ns),
        joints: vec![
            JointState::named("shaft")
                .position(0.3 * t.sin())
                .velocity(0.3 * t.cos()),
            JointState::named("motor_1")
                .position(0.2 * t.sin() + 0.1)
                .effort(0.05 * t.cos()),
            JointState::named("motor_2")
                .position(0.2 * t.sin() - 0.1)
                .effort(-0.05 * t.cos()),
        ],
    }
}

fn stiffness(t_ns: u64) -> Stiffness {
    let t = t_ns as f64 * 1e-9;
    Stiffness {
        timestamp: Timestamp::from_ns(t_ns),
        joint: "shaft".into(),
        commanded_stiffness_nm_per_rad: Some(1.0),
        actual_stiffness_nm_per_rad: 0.9 + 0.1 * t.sin(),
        commanded_equilibrium_rad: Some(0.0),
        equilibrium_rad: 0.0,
        deflection_rad: 0.1 * t.sin(),
        preset_rad: 0.3,
        stiffness_fraction: 0.5,
    }
}

/// What one tick writes.
#[derive(Clone, Copy)]
enum Load {
    /// 3 cubes' joint states.
    Cubes,
    /// 1 joint's states and stiffness.
    Damp,
}

impl Load {
    fn messages_per_tick(self) -> u64 {
        match self {
            Load::Cubes => CUBES as u64,
            Load::Damp => 2,
        }
    }
}

/// Writes `ticks` ticks of `load` into fresh files under `dir`; returns the time spent writing
/// (file creation and finishing excluded) and the bytes written. With `per_tick`, also each
/// tick's own time (ns).
fn write_ticks(
    dir: &Path,
    options: &RecorderOptions,
    load: Load,
    ticks: u64,
    mut per_tick: Option<&mut Vec<u64>>,
) -> (Duration, u64) {
    let mut spent = Duration::ZERO;
    let mut bytes = 0;
    let mut left = ticks;
    while left > 0 {
        let n = left.min(SEGMENT_TICKS);
        let mut rec =
            Recorder::create_with_options(dir.join("bench.mcap"), options).expect("create");
        let cubes: Vec<Channel<JointStates>> = (1..=CUBES)
            .map(|id| {
                rec.channel(format!("/qbmove/{id}/joint_states").as_str())
                    .expect("channel")
            })
            .collect();
        let st: Channel<Stiffness> = rec.channel("/sim/joint_1/stiffness").expect("channel");
        let start = Instant::now();
        for k in 0..n {
            let tick_start = per_tick.is_some().then(Instant::now);
            let t_ns = black_box(k * TICK_NS);
            match load {
                Load::Cubes => {
                    for (i, &ch) in cubes.iter().enumerate() {
                        rec.write(ch, t_ns, &cube_states(t_ns, i)).expect("write");
                    }
                }
                Load::Damp => {
                    rec.write(cubes[0], t_ns, &cube_states(t_ns, 0))
                        .expect("write");
                    rec.write(st, t_ns, &stiffness(t_ns)).expect("write");
                }
            }
            if let (Some(v), Some(t0)) = (per_tick.as_deref_mut(), tick_start) {
                v.push(t0.elapsed().as_nanos() as u64);
            }
        }
        spent += start.elapsed();
        bytes += rec.finish().expect("finish").file_size_bytes.unwrap_or(0);
        left -= n;
    }
    (spent, bytes)
}

fn variants() -> [(&'static str, RecorderOptions, Load); 4] {
    let zstd = RecorderOptions::default();
    [
        ("zstd", zstd.clone(), Load::Cubes),
        (
            "zstd_no_sync",
            RecorderOptions {
                sync_chunks: false,
                ..zstd.clone()
            },
            Load::Cubes,
        ),
        (
            "uncompressed",
            RecorderOptions {
                compression: Compression::None,
                ..zstd.clone()
            },
            Load::Cubes,
        ),
        ("damp_1_joint", zstd, Load::Damp),
    ]
}

fn write_benches(c: &mut Criterion, dir: &Path) {
    let mut g = c.benchmark_group("log_write_per_1ms_tick");
    for (name, options, load) in variants() {
        g.throughput(Throughput::Elements(load.messages_per_tick()));
        g.bench_function(name, |b| {
            b.iter_custom(|iters| write_ticks(dir, &options, load, iters, None).0)
        });
    }
    g.finish();
}

/// A plain measurement of 60 s of log time per variant, printed against the budget.
fn budget_report(dir: &Path) {
    eprintln!("\nlog write cost per 1 ms tick (60 000 ticks = 60 s of log time each):");
    for (name, options, load) in variants() {
        let ticks = SEGMENT_TICKS;
        let mut each = Vec::with_capacity(ticks as usize);
        let (spent, bytes) = write_ticks(dir, &options, load, ticks, Some(&mut each));
        each.sort_unstable();
        let pct = |p: f64| each[((each.len() - 1) as f64 * p) as usize] as f64 * 1e-3;
        let per_tick_ns = spent.as_nanos() as f64 / ticks as f64;
        let msgs_per_sec = (ticks * load.messages_per_tick()) as f64 / spent.as_secs_f64();
        eprintln!(
            "  {name:<14} {:>6.2} µs per tick = {:>5.2} % of the tick, {:>7.0} messages/s, {:>6.1} kB/s; tick p50 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            per_tick_ns * 1e-3,
            per_tick_ns / TICK_NS as f64 * 100.0,
            msgs_per_sec,
            bytes as f64 / (ticks as f64 * TICK_NS as f64 * 1e-9) * 1e-3,
            pct(0.5),
            pct(0.999),
            pct(1.0),
        );
    }
}

fn main() {
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).expect("temp dir");
    let mut c = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5))
        .sample_size(20)
        .configure_from_args();
    write_benches(&mut c, dir.path());
    c.final_summary();
    budget_report(dir.path());
}
