//! The cost of the LQRs of D3.2.2 §4.5 (`vsa_core::control::lqr`).
//!
//! Targets (issue 12, release build): a 20 000-step backward sweep of eq. (80) for one joint
//! (2 × 2, RK4) ≤ 0.5 ms; a steady-state 2 × 2 LQR ≤ 2 µs. Also measured without a target:
//! the steady-state LQR at 4 × 2 and 8 × 4, and the discrete recursion over 20 000 steps.
//! Peers on this machine (TOOLCHAIN-NOTES): `control.lqr` 2 × 2 about 460 µs; the 20 000-step
//! sweep in pure-Python scalars about 92 ms. Every input goes through `black_box`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::base::control::lqr::{
    DiscreteSweep, JointSweep, PerSample, Stacked, discrete_tvlqr, lqr, tvlqr_joint,
};

const STEPS: usize = 20_000;

/// A deterministic pseudo-random sequence in `[−1, 1)`.
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
}

/// A system `(A, B, Q, R)` of `n × m`, row-major: random `A` and `B`, `Q = I`, `R = I`.
fn system(n: usize, m: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut seed = 42;
    let a = (0..n * n).map(|_| lcg(&mut seed)).collect();
    let b = (0..n * m).map(|_| lcg(&mut seed)).collect();
    let eye = |k: usize| {
        (0..k * k)
            .map(|i| if i % (k + 1) == 0 { 1.0 } else { 0.0 })
            .collect()
    };
    (a, b, eye(n), eye(m))
}

fn steady_state(c: &mut Criterion) {
    let mut g = c.benchmark_group("lqr_steady_state");
    g.throughput(Throughput::Elements(1));
    // The paper's joint: σ/I = 250 s⁻², β/I = 2 s⁻¹, B = [0, 250], Q = diag(1, 0), R = 3.
    let joint = (
        vec![0.0, 1.0, -250.0, -2.0],
        vec![0.0, 250.0],
        vec![1.0, 0.0, 0.0, 0.0],
        vec![3.0],
    );
    let cases = [
        ("2x1_joint", 2, 1, joint),
        ("2x2", 2, 2, system(2, 2)),
        ("4x2", 4, 2, system(4, 2)),
        ("8x4", 8, 4, system(8, 4)),
    ];
    for (name, n, m, (a, b, q, r)) in &cases {
        g.bench_function(*name, |bench| {
            bench.iter(|| {
                lqr(
                    black_box(*n),
                    black_box(*m),
                    black_box(a),
                    black_box(b),
                    black_box(q),
                    black_box(r),
                )
            })
        });
    }
    g.finish();
}

fn sweeps(c: &mut Criterion) {
    let mut g = c.benchmark_group("lqr_sweep_20000");
    g.throughput(Throughput::Elements(STEPS as u64));
    let dt = 1e-3;
    // A(t), B(t) per sample: a joint whose stiffness varies along the trajectory.
    let a: Vec<[[f64; 2]; 2]> = (0..STEPS)
        .map(|k| {
            let w2 = 250.0 + 100.0 * (k as f64 * dt * 3.0).sin();
            [[0.0, 1.0], [-w2, -2.0]]
        })
        .collect();
    let b: Vec<[f64; 2]> = a.iter().map(|a| [0.0, -a[1][0]]).collect();
    let mut s = vec![[0.0; 3]; STEPS];
    let mut k = vec![[0.0; 2]; STEPS];
    let tv = JointSweep {
        dt_secs: dt,
        a: PerSample::Samples(&a),
        b: PerSample::Samples(&b),
        q: PerSample::Constant([[1.0, 0.0], [0.0, 0.0]]),
        r: PerSample::Constant(3.0),
    };
    g.bench_function("continuous_rk4_time_varying", |bench| {
        bench.iter(|| tvlqr_joint(black_box(&tv), &mut s, &mut k))
    });
    let constant = JointSweep {
        a: PerSample::Constant(a[0]),
        b: PerSample::Constant(b[0]),
        ..tv
    };
    g.bench_function("continuous_rk4_constant", |bench| {
        bench.iter(|| tvlqr_joint(black_box(&constant), &mut s, &mut k))
    });
    // The discrete recursion over the same horizon (A_d ≈ I + A dt, B_d ≈ B dt per step).
    let ad: Vec<f64> = a
        .iter()
        .flat_map(|a| {
            [
                1.0 + a[0][0] * dt,
                a[0][1] * dt,
                a[1][0] * dt,
                1.0 + a[1][1] * dt,
            ]
        })
        .collect();
    let bd: Vec<f64> = b.iter().flat_map(|b| [b[0] * dt, b[1] * dt]).collect();
    let mut sd = vec![0.0; (STEPS + 1) * 4];
    let mut kd = vec![0.0; STEPS * 2];
    let q = [1.0, 0.0, 0.0, 0.0];
    let disc = DiscreteSweep {
        states: 2,
        inputs: 1,
        steps: STEPS,
        dt_secs: dt,
        a: Stacked::PerStep(&ad),
        b: Stacked::PerStep(&bd),
        q: Stacked::Constant(&q),
        r: Stacked::Constant(&[3.0]),
        q_final: None,
    };
    g.bench_function("discrete_time_varying", |bench| {
        bench.iter(|| discrete_tvlqr(black_box(&disc), &mut sd, &mut kd))
    });
    g.finish();
}

criterion_group!(benches, steady_state, sweeps);
criterion_main!(benches);
