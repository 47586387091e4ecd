//! The cost of the box-constrained iLQR (`vsa_core::control::ilqr`, issue 14 item 1).
//!
//! Measured without a target: a whole solve of the VSA joint driven to a target beyond its
//! equilibrium bound (`JointModel<LinearSpring>`, 60 steps of 10 ms, the equilibrium and
//! stiffness commands boxed; the problem of the module's constrained-optimum test), and one
//! solve of a 4 × 2 linear-quadratic problem over 80 steps (one accepted iteration plus the
//! converging backward pass). Every input goes through `black_box`.
//!
//! The kick (`vsa_core::control::kick::ilqr`, issue 14 item 5, target ≤ 2 ms from a neutral
//! start): the VSA kick of the Fig. 6 joint at `T = 2 s` over 200 steps, to convergence
//! (`|q(T)| ≤ 1e-7` rad, the last inner solve converged), from the neutral start
//! (`θ = 0`, `k` mid-range, with the ε continuation) and warm-started from Theorem 1's plan
//! sampled on the grid (its own default options). The iterations are printed once.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vsa::base::control::ilqr::{
    Dynamics, Ilqr, IlqrWorkspace, ModelDynamics, Problem, QuadraticCost,
};
use vsa::base::control::kick::ilqr::{KickIlqrOptions, KickStart, plan_ilqr};
use vsa::base::control::kick::vsa::VsaKickParams;
use vsa::base::control::throw::arm::{Bandwidth, ThrowArm, Variant};
use vsa::base::model::actuation::Actuation;
use vsa::base::model::discrete::{DiscreteModel, JointModel};
use vsa::base::model::joint::JointParams;
use vsa::base::model::spring::LinearSpring;

/// Owned buffers for `n` steps.
fn buffers(n: usize, nx: usize, nu: usize) -> [Vec<f64>; 6] {
    [
        vec![0.0; (n + 1) * nx],
        vec![0.0; n * nu],
        vec![0.0; n * nu * nx],
        vec![0.0; n * nu],
        vec![0.0; (n + 1) * nx],
        vec![0.0; n * nu],
    ]
}

fn workspace(b: &mut [Vec<f64>; 6]) -> IlqrWorkspace<'_> {
    let [x, u, gains, feedforward, x_trial, u_trial] = b;
    IlqrWorkspace {
        x,
        u,
        gains,
        feedforward,
        x_trial,
        u_trial,
    }
}

fn vsa_joint(c: &mut Criterion) {
    const STEPS: usize = 60;
    const H: f64 = 0.01;
    let joint = JointParams::new(0.00326, 0.01, LinearSpring::PAPER_2_4_1).expect("valid");
    let model: JointModel<LinearSpring> =
        DiscreteModel::new(joint, Actuation::INSTANT, Actuation::INSTANT).expect("instant");
    let dynamics = ModelDynamics::new(model, H).expect("valid");
    let cost = QuadraticCost::new(
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(0.1, 0.0)) * H,
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(0.05, 0.2)) * H,
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(10.0, 0.05)),
    )
    .with_reference(
        SVector::<f64, 2>::new(1.0, 0.0),
        SVector::<f64, 2>::new(0.0, 0.65),
    );
    let lo = [-0.5, 0.35];
    let hi = [0.5, 0.95];
    let problem = Problem {
        dynamics: &dynamics,
        cost: &cost,
        x0: SVector::<f64, 2>::zeros(),
        u_lo: &lo,
        u_hi: &hi,
        horizon: STEPS,
    };
    let mut b = buffers(STEPS, 2, 2);
    let solver = Ilqr::default();
    c.bench_function("ilqr_vsa_joint_60_steps_boxed", |bench| {
        bench.iter(|| {
            b[1].iter_mut()
                .enumerate()
                .for_each(|(i, u)| *u = if i % 2 == 1 { 0.65 } else { 0.0 });
            b[3].iter_mut().for_each(|v| *v = 0.0);
            let r = solver
                .solve(black_box(&problem), &mut workspace(&mut b))
                .expect("valid");
            assert!(r.stop.converged());
            r
        })
    });
}

/// `x⁺ = A x + B u`.
struct Linear {
    a: SMatrix<f64, 4, 4>,
    b: SMatrix<f64, 4, 2>,
}

impl Dynamics<4, 2> for Linear {
    type Error = core::convert::Infallible;
    fn step(
        &self,
        _k: usize,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 4>, Self::Error> {
        Ok(self.a * x + self.b * u)
    }
    fn jacobians(
        &self,
        _k: usize,
        _x: &SVector<f64, 4>,
        _u: &SVector<f64, 2>,
    ) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), Self::Error> {
        Ok((self.a, self.b))
    }
}

fn linear_quadratic(c: &mut Criterion) {
    const STEPS: usize = 80;
    let dt = 0.01;
    let mut seed = 42u64;
    let mut lcg = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    };
    let sys = Linear {
        a: SMatrix::<f64, 4, 4>::identity() + SMatrix::<f64, 4, 4>::from_fn(|_, _| lcg()) * dt,
        b: SMatrix::<f64, 4, 2>::from_fn(|_, _| lcg()) * dt,
    };
    let cost = QuadraticCost::new(
        SMatrix::<f64, 4, 4>::identity() * dt,
        SMatrix::<f64, 2, 2>::identity() * dt,
        SMatrix::<f64, 4, 4>::identity(),
    );
    let lo = [-1e6; 2];
    let hi = [1e6; 2];
    let problem = Problem {
        dynamics: &sys,
        cost: &cost,
        x0: SVector::<f64, 4>::new(1.0, -0.5, 0.3, 0.8),
        u_lo: &lo,
        u_hi: &hi,
        horizon: STEPS,
    };
    let mut b = buffers(STEPS, 4, 2);
    let solver = Ilqr::default();
    c.bench_function("ilqr_lq_4x2_80_steps", |bench| {
        bench.iter(|| {
            b[1].iter_mut().for_each(|u| *u = 0.0);
            b[3].iter_mut().for_each(|v| *v = 0.0);
            solver
                .solve(black_box(&problem), &mut workspace(&mut b))
                .expect("valid")
        })
    });
}

fn kick(c: &mut Criterion) {
    const STEPS: usize = 200;
    let params = VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: std::f64::consts::PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: 6.25,
        terminal_time_secs: 2.0,
    };
    let mut b = buffers(STEPS, 2, 2);
    for (name, start, options) in [
        (
            "ilqr_kick_200_steps_neutral_start",
            KickStart::Neutral,
            KickIlqrOptions::continuation(),
        ),
        (
            "ilqr_kick_200_steps_warm_start_theorem_1",
            KickStart::Theorem1,
            KickIlqrOptions::default(),
        ),
    ] {
        let r = plan_ilqr(&params, STEPS, &start, &options, &mut workspace(&mut b)).expect("valid");
        println!(
            "{name}: q̇(T) = {:.6} rad/s, q(T) = {:.1e} rad, {} iterations, {} backward passes, \
             {} inner solves, converged {}",
            r.final_speed_rad_per_sec,
            r.final_position_rad,
            r.iterations,
            r.backward_passes,
            r.outer_iterations,
            r.converged
        );
        c.bench_function(name, |bench| {
            bench.iter(|| {
                let r = plan_ilqr(
                    black_box(&params),
                    STEPS,
                    black_box(&start),
                    &options,
                    &mut workspace(&mut b),
                )
                .expect("valid");
                assert!(r.converged);
                r
            })
        });
    }
}

/// The two-link qbmove throw (`control::throw::arm`, issue 14 item 5): one iLQR solve over
/// 1000 steps of 1 ms (T = 1 s, the default bandwidths) from the back-then-forward swing at the
/// stiffest preset command, up to 200 iterations. Reported, no target.
fn throw_1000(c: &mut Criterion) {
    let arm = ThrowArm::default();
    let bw = arm.bandwidths(Bandwidth::DEFAULT).expect("bandwidths");
    let n = 1000;
    let h = 1.0 / n as f64;
    let dynamics = arm.vsa_dynamics(&bw, h).expect("model");
    let cost = arm.vsa_cost(1e-6, 0.0, h).expect("cost");
    let (lo, hi) = arm.vsa_bounds(Variant::Vsa).expect("bounds");
    let r = arm.equilibrium_limit_rad();
    let d = arm.spring.preset_max_rad;
    let opts = Ilqr {
        max_iterations: 200,
        ..Ilqr::default()
    };
    let mut b = buffers(n, 12, 4);
    let problem = Problem {
        dynamics: &dynamics,
        cost: &cost,
        x0: arm.vsa_start(Variant::Vsa),
        u_lo: &lo,
        u_hi: &hi,
        horizon: n,
    };
    let solve = |b: &mut [Vec<f64>; 6]| {
        for k in 0..n {
            let rr = if 2 * k < n { -r } else { r };
            b[1][4 * k..4 * k + 4].copy_from_slice(&[rr, d, rr, d]);
        }
        b[3].fill(0.0);
        opts.solve(black_box(&problem), &mut workspace(b))
            .expect("solve")
    };
    let report = solve(&mut b);
    println!(
        "throw_two_link_1000_steps: d = {:.3} m, {} iterations, {} backward passes, {:?}, \
         projected gradient {:.1e} relative",
        -report.cost,
        report.iterations,
        report.backward_passes,
        report.stop,
        report.projected_gradient_relative
    );
    let mut group = c.benchmark_group("ilqr");
    group.sample_size(10);
    group.bench_function("throw_two_link_1000_steps", |bench| {
        bench.iter(|| black_box(solve(&mut b)))
    });
    group.finish();
}

criterion_group!(benches, vsa_joint, linear_quadratic, kick, throw_1000);
criterion_main!(benches);
