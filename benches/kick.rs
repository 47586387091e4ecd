//! The cost of computing kick plans (the VSA Kick paper, `vsa_core::control::kick`).
//!
//! Targets (issue 11, release build): one kick plan (closed form plus root finding) ≤ 1 µs; a
//! 100 × 100 `(T, ω)` sweep ≤ 20 ms on one core. Every parameter goes through `black_box`.
//! The sweeps are the SEA part (each model's final speed over `T ∈ [0.1, 5]` s and
//! `ω ∈ [0.5, 10]` rad/s, Figs. 2-4's data) and Theorem 1 over `T` and `ω_max`; plans with no
//! switching time in `(0, T)` count as computed (they return their typed error). The
//! `kick_search` group (constrained SEA, the numerical check of Theorem 1) has no target.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::base::control::kick::check::{self, Relaxation};
use vsa::base::control::kick::constrained::{self, ConstrainedSeaParams, MotorLimits};
use vsa::base::control::kick::sea::{SeaKickParams, SeaModel, plan};
use vsa::base::control::kick::vsa as vsa_kick;

/// The Fig. 6 joint (m = 1, θ_max = π, ω_min = 1) with `ω_max` and `T`.
fn vsa_params(w_max: f64, t: f64) -> vsa_kick::VsaKickParams {
    vsa_kick::VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: core::f64::consts::PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: w_max * w_max,
        terminal_time_secs: t,
    }
}

fn params(model: SeaModel, omega: f64, t: f64) -> SeaKickParams {
    match model {
        SeaModel::Position => SeaKickParams::position(omega * omega, 1.0, t, core::f64::consts::PI),
        SeaModel::Speed => SeaKickParams::speed(omega * omega, 1.0, t),
        SeaModel::Acceleration => SeaKickParams::acceleration(omega * omega, 1.0, t),
    }
}

fn one_plan(c: &mut Criterion) {
    let mut g = c.benchmark_group("kick_plan");
    g.throughput(Throughput::Elements(1));
    for (name, model) in [
        ("sea_position", SeaModel::Position),
        ("sea_speed", SeaModel::Speed),
        ("sea_accel", SeaModel::Acceleration),
    ] {
        // ω = 2.5 rad/s (Fig. 6's ω_max), T = 1.9 s.
        let p = params(model, 2.5, 1.9);
        g.bench_function(name, |b| b.iter(|| plan(black_box(&p))));
    }
    // Theorem 1 at ω_max = 2.5 rad/s, T = 2 s: the soft phase from the corrected eq. (12),
    // the fastest root found among the monotone pieces of the residual and refined by Newton.
    let p = vsa_params(2.5, 2.0);
    g.bench_function("vsa_theorem_1", |b| {
        b.iter(|| vsa_kick::plan(black_box(&p)))
    });
    g.finish();
}

fn sweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("kick_sweep");
    g.sample_size(20);
    for (name, model) in [
        ("sea_speed_100x100", SeaModel::Speed),
        ("sea_accel_100x100", SeaModel::Acceleration),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for i in 0..100 {
                    let t = 0.1 + 4.9 * f64::from(i) / 99.0;
                    for j in 0..100 {
                        let w = 0.5 + 9.5 * f64::from(j) / 99.0;
                        if let Ok(p) = plan(black_box(&params(model, w, t))) {
                            sum += p.final_speed_rad_per_sec;
                        }
                    }
                }
                black_box(sum)
            })
        });
    }
    // VSA vs T and ω_max ∈ [1.05, 10] rad/s (ω_min = 1).
    g.bench_function("vsa_100x100", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for i in 0..100 {
                let t = 0.1 + 4.9 * f64::from(i) / 99.0;
                for j in 0..100 {
                    let w = 1.05 + 8.95 * f64::from(j) / 99.0;
                    if let Ok(p) = vsa_kick::plan(black_box(&vsa_params(w, t))) {
                        sum += p.final_speed_rad_per_sec;
                    }
                }
            }
            black_box(sum)
        })
    });
    g.finish();
}

/// No targets (issue 11 item 9): the constrained SEA with one motor reversal at the defaults
/// (ω = 2.5 rad/s, T = 1.9 s, `MotorLimits::default()`), and the numerical check of
/// Theorem 1 (`kick::check::search`, both relaxations) on the Fig. 6 joint at T = 2 s.
fn searches(c: &mut Criterion) {
    let mut g = c.benchmark_group("kick_search");
    g.sample_size(10);
    let p = ConstrainedSeaParams::new(2.5, 1.9, &MotorLimits::default());
    g.bench_function("constrained_sea_one_reversal", |b| {
        b.iter(|| constrained::plan_one_reversal(black_box(&p)))
    });
    let p = vsa_params(2.5, 2.0);
    for (name, relaxation) in [
        ("check_one_reversal", Relaxation::OneReversal),
        ("check_free", Relaxation::Free),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| check::search(black_box(&p), black_box(relaxation)))
        });
    }
    g.finish();
}

criterion_group!(benches, one_plan, sweep, searches);
criterion_main!(benches);
