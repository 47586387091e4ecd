//! The lock-step damping batch (`vsa::sim::batch`, behind `vsa.simulate_damping_batch`, issue
//! 16) against the same runs one after another on the scalar path `vsa damp` takes.
//!
//! Both time a batch of [`MEMBERS`] damping runs of D3.2.2 §2.4.1 (the switching law, eq. (23),
//! 5 s at 1 ms: 5000 control periods each, impulses spread over 0.001 … 0.2 N m s). Throughput
//! is counted in member-steps (`MEMBERS × 5000`), so criterion's `elem/s` is member-steps per
//! second; the ns per member-step is also printed once per benchmark.
//! - `lockstep/all_threads`: [`DampingBatch::run`] on rayon's global pool (every core);
//! - `lockstep/one_thread`: the same inside a one-thread pool (the vectorized loop alone);
//! - `scalar/one_after_another`: [`DampingBatch::run_reference`] per member, one thread: a
//!   `Sim` of the `JointPlant` driven by `vsa_core::run::run` with `ResponseMeters`, i.e.
//!   `vsa damp` without its log.
//!
//! Target (release build, 2 cores): the batch of 1000 ≤ 17 ms, ≤ 3.5 ns per member-step (10×
//! faster than numpy's ≈ 35 ns per member-step).
//!
//! Measured 2026-12-17 on the 2-core CI machine **shared with other jobs (load average ≈ 5)**,
//! so the numbers are upper bounds and the two-thread run gained nothing over one: lock-step
//! 36–56 ms per batch (7–11 ns per member-step), one after another 580–940 ms (115–190 ns per
//! member-step), i.e. the lock-step batch 15–17× faster than the scalar path. The member loop
//! compiles to branch-free SSE2 code (2 members per instruction; the x86-64 baseline, no AVX
//! without `unsafe`), about 30 instructions per member-step; the target is not yet shown on
//! that machine.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::sim::batch::DampingBatch;

/// Members of the batch.
const MEMBERS: usize = 1000;
/// Control periods per member (5 s at 1 ms).
const STEPS: u64 = 5000;

fn impulses() -> Vec<f64> {
    (0..MEMBERS)
        .map(|i| 0.001 + 0.199 * i as f64 / (MEMBERS - 1) as f64)
        .collect()
}

/// Print the ns per member-step of one run of `f` (a batch of `members`).
fn report(name: &str, members: usize, f: impl Fn()) {
    f();
    let start = Instant::now();
    let reps = 3;
    for _ in 0..reps {
        f();
    }
    let secs = start.elapsed().as_secs_f64() / f64::from(reps);
    eprintln!(
        "{name}: {:.2} ms per batch of {members}, {:.2} ns per member-step",
        secs * 1e3,
        secs * 1e9 / (members as f64 * STEPS as f64)
    );
}

fn batch(c: &mut Criterion) {
    let b = DampingBatch::default();
    let imp = impulses();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let run = |imp: &[f64]| black_box(b.run(black_box(imp)).expect("valid"));
    report("lockstep/all_threads", MEMBERS, || {
        run(&imp);
    });
    report("lockstep/one_thread", MEMBERS, || {
        one.install(|| run(&imp));
    });
    let scalar = |imp: &[f64]| {
        for &j in imp {
            black_box(b.run_reference(black_box(j)).expect("valid"));
        }
    };
    report("scalar/one_after_another", MEMBERS, || scalar(&imp));

    let mut g = c.benchmark_group("damping_batch");
    g.throughput(Throughput::Elements(MEMBERS as u64 * STEPS));
    g.sample_size(20);
    g.bench_function("lockstep/all_threads", |bn| bn.iter(|| run(&imp)));
    g.bench_function("lockstep/one_thread", |bn| {
        bn.iter(|| one.install(|| run(&imp)))
    });
    g.sample_size(10);
    g.bench_function("scalar/one_after_another", |bn| bn.iter(|| scalar(&imp)));
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3));
    targets = batch
}
criterion_main!(benches);
