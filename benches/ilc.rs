//! The cost of one ILC learning step (D3.2.2 eq. (69)-(71), `vsa_core::control::ilc`).
//!
//! Target (issue 12, release build): one update over 20 000 samples ≤ 50 µs. Also measured:
//! the same update followed by the zero-phase Q-filter (two Butterworth passes), and the
//! off-line gains of eq. (83), (85), (86) over the same horizon; those have no target.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::base::control::ilc::{self, Mat2};

const N: usize = 20_000;
const PERIOD_SECS: f64 = 0.005;

struct Data {
    applied: Vec<f64>,
    measured: Vec<[f64; 2]>,
    q: Vec<f64>,
    qd: Vec<f64>,
    r0: Vec<f64>,
    k_off: Vec<[f64; 2]>,
    s: Vec<Mat2>,
    b: Vec<f64>,
}

fn data() -> Data {
    let t = |k: usize| k as f64 * PERIOD_SECS;
    let amp = core::f64::consts::PI / 12.0;
    let q: Vec<f64> = (0..N).map(|k| -amp * (2.0 * t(k)).cos()).collect();
    let qd: Vec<f64> = (0..N).map(|k| 2.0 * amp * (2.0 * t(k)).sin()).collect();
    Data {
        applied: q.iter().map(|q| q + 0.01).collect(),
        measured: (0..N)
            .map(|k| [q[k] + 1e-3 * (7.0 * t(k)).sin(), qd[k] - 1e-2])
            .collect(),
        r0: q.iter().map(|q| q - 0.005).collect(),
        k_off: (0..N)
            .map(|k| [0.2 + 1e-3 * (k % 7) as f64, 0.04])
            .collect(),
        s: vec![[[0.5, 0.003], [0.003, 6e-4]]; N],
        b: (0..N).map(|k| 160.0 + (k % 11) as f64).collect(),
        q,
        qd,
    }
}

fn update(c: &mut Criterion) {
    let d = data();
    let mut out = vec![0.0; N];
    let mut g = c.benchmark_group("ilc");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("update_20000", |b| {
        b.iter(|| {
            ilc::update(
                black_box(&d.applied),
                black_box(&d.measured),
                black_box(&d.q),
                black_box(&d.qd),
                black_box(&d.k_off),
                black_box(&mut out),
            )
        })
    });
    g.bench_function("update_q_filter_20000", |b| {
        b.iter(|| {
            ilc::update(
                black_box(&d.applied),
                black_box(&d.measured),
                black_box(&d.q),
                black_box(&d.qd),
                black_box(&d.k_off),
                black_box(&mut out),
            )
            .and_then(|()| ilc::q_filter(&mut out, black_box(&d.r0), Some(1.5), PERIOD_SECS))
        })
    });
    let mut k_off = vec![[0.0; 2]; N];
    g.bench_function("offline_gains_20000", |b| {
        b.iter(|| {
            ilc::offline_gains(
                black_box(&d.s),
                black_box(&d.b),
                3.0,
                ilc::DEFAULT_EPSILON,
                black_box(&mut k_off),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
