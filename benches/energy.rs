//! The cost of the energy-optimal stiffness coefficients (D3.2.2 §3,
//! `vsa_core::control::energy`; issue 13 item 8).
//!
//! Target (release build): the whole optimal-stiffness computation from a 10 000-sample cycle
//! of a torque signal ≤ 100 µs. Measured here: the coefficients part, i.e. the spectral
//! derivatives `f, ḟ, f̈` of the torque (one forward and two inverse 10 000-point FFTs,
//! low-passed) plus the accumulation of the SEA and PEA coefficients, with the desired
//! trajectory either given as buffers or evaluated per sample; and the same integrals summed on
//! a 128-sample grid where the rectangle rule is still exact for the low-passed signals
//! (`model_free_coefficients_resampled`: one 10 000-sample transform, the rest on 128). The
//! optimizer (eq. (46), (48),
//! Table 1) is not in this bench. Also measured, no target: a two-link arm's cycle of 10 000
//! samples including its inverse dynamics (`f`, analytic `ḟ`), the spectral `f̈` and both
//! joints' coefficients.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Complex;
use vsa::base::control::energy::coefficients::{
    cycle_coefficients, model_free_coefficients, model_free_coefficients_resampled,
};
use vsa::base::control::energy::dynamics::{SingleJoint, arm_cycle_fdd, sample_arm_cycle};
use vsa::base::control::energy::spectral::SpectralDifferentiator;
use vsa::base::control::energy::trajectory::{FourierSeries, PeriodicTrajectory};
use vsa::base::model::arm::{Link, PlanarArm};
use vsa::base::model::spring::LinearSpring;

const N: usize = 10_000;
const JM: f64 = 1e-5;

fn task() -> FourierSeries {
    FourierSeries::new(1.4, 0.3, &[0.5, -0.1, 0.05], &[0.2, 0.15, 0.0]).expect("valid")
}

fn from_torque(c: &mut Criterion) {
    let tr = task();
    let joint = SingleJoint::new(0.00135, 0.13, 0.002).expect("valid");
    let t = tr.period_secs();
    let dt = t / N as f64;
    let (mut q, mut qd, mut qdd, mut torque) =
        (vec![0.0; N], vec![0.0; N], vec![0.0; N], vec![0.0; N]);
    for i in 0..N {
        let d = tr.at(i as f64 * dt);
        (q[i], qd[i], qdd[i]) = (d.q, d.qd, d.qdd);
        // A "measured" torque: the model's plus a small ripple at the 40th harmonic.
        torque[i] = joint.inverse_dynamics(&d).f
            + 1e-3 * (40.0 * core::f64::consts::TAU * i as f64 / N as f64).sin();
    }
    let mut tw = vec![Complex::new(0.0, 0.0); N];
    let mut ws = vec![Complex::new(0.0, 0.0); 3 * N];
    let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws).expect("10 000 = 2^4 5^4");
    let (mut f, mut fd, mut fdd) = (vec![0.0; N], vec![0.0; N], vec![0.0; N]);

    let mut g = c.benchmark_group("energy_coefficients_10k");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("spectral_derivatives", |b| {
        b.iter(|| {
            sd.derivatives(t, Some(20), black_box(&torque), &mut f, &mut fd, &mut fdd)
                .expect("ok")
        })
    });
    g.bench_function("accumulate", |b| {
        b.iter(|| {
            cycle_coefficients(
                0,
                JM,
                Some(10.0),
                t,
                black_box(&q),
                &qd,
                &qdd,
                &f,
                &fd,
                &fdd,
            )
            .expect("ok")
        })
    });
    g.bench_function("derivatives_and_accumulate", |b| {
        b.iter(|| {
            sd.derivatives(t, Some(20), black_box(&torque), &mut f, &mut fd, &mut fdd)
                .expect("ok");
            cycle_coefficients(0, JM, Some(10.0), t, &q, &qd, &qdd, &f, &fd, &fdd).expect("ok")
        })
    });
    g.bench_function("model_free_with_trajectory", |b| {
        b.iter(|| {
            model_free_coefficients(
                &mut sd,
                black_box(&tr),
                20,
                black_box(&torque),
                JM,
                Some(10.0),
                &mut f,
                &mut fd,
                &mut fdd,
            )
            .expect("ok")
        })
    });
    // The same integrals on a 128-sample grid (exact: 128 > 4 max(H = 20, Q = 3)).
    let mut tw_c = vec![Complex::new(0.0, 0.0); 128];
    let mut ws_c = vec![Complex::new(0.0, 0.0); 3 * 128];
    let mut coarse = SpectralDifferentiator::new(&mut tw_c, &mut ws_c).expect("ok");
    let (mut fc, mut fdc, mut fddc) = (vec![0.0; 128], vec![0.0; 128], vec![0.0; 128]);
    g.bench_function("model_free_resampled_128", |b| {
        b.iter(|| {
            model_free_coefficients_resampled(
                &mut sd,
                &mut coarse,
                black_box(&tr),
                20,
                black_box(&torque),
                JM,
                Some(10.0),
                &mut fc,
                &mut fdc,
                &mut fddc,
            )
            .expect("ok")
        })
    });
    g.finish();
}

fn two_link(c: &mut Criterion) {
    let arm = PlanarArm::new(
        [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
        [0.01, 0.02],
        [LinearSpring::PAPER_2_4_1; 2],
        9.81,
    )
    .expect("valid");
    let tr = [
        FourierSeries::new(1.2, 0.4, &[0.6, 0.1], &[0.3, -0.05]).expect("ok"),
        FourierSeries::new(1.2, -0.8, &[-0.2, 0.0, 0.05], &[0.5, 0.1, 0.0]).expect("ok"),
    ];
    let mut b6: [Vec<f64>; 6] = core::array::from_fn(|_| vec![0.0; 2 * N]);
    let mut tw = vec![Complex::new(0.0, 0.0); N];
    let mut ws = vec![Complex::new(0.0, 0.0); 3 * N];
    let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
    let mut g = c.benchmark_group("energy_two_link_10k");
    g.sample_size(30);
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("inverse_dynamics_and_coefficients", |b| {
        b.iter(|| {
            let [q, qd, qdd, f, fd, fdd] = &mut b6;
            let t = sample_arm_cycle(&arm, black_box(&tr), N, q, qd, qdd, f, fd).expect("ok");
            arm_cycle_fdd(&mut sd, t, 2, fd, fdd).expect("ok");
            let r = |j: usize| j * N..(j + 1) * N;
            [0, 1].map(|j| {
                cycle_coefficients(
                    j,
                    JM,
                    None,
                    t,
                    &q[r(j)],
                    &qd[r(j)],
                    &qdd[r(j)],
                    &f[r(j)],
                    &fd[r(j)],
                    &fdd[r(j)],
                )
                .expect("ok")
            })
        })
    });
    g.bench_function("inverse_dynamics_only", |b| {
        b.iter(|| {
            let [q, qd, qdd, f, fd, _] = &mut b6;
            sample_arm_cycle(&arm, black_box(&tr), N, q, qd, qdd, f, fd).expect("ok")
        })
    });
    g.finish();
}

criterion_group!(benches, from_torque, two_link);
criterion_main!(benches);
