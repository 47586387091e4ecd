//! The iLQR against independent results: on a linear-quadratic problem the discrete TVLQR
//! recursion of [`crate::control::lqr::discrete_tvlqr`]; the model adapter's Jacobians and the
//! quadratic cost's derivatives against finite differences; on a VSA joint with active
//! command bounds, the first-order optimality conditions by finite differences of the whole
//! rollout and 1000 random feasible perturbations; and the typed reports on bad input.

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

extern crate std;

use std::println;
use std::string::ToString;
use std::vec;
use std::vec::Vec;

use nalgebra::{SMatrix, SVector};

use super::*;
use crate::control::lqr::{DiscreteSweep, Stacked, discrete_tvlqr};
use crate::model::actuation::Actuation;
use crate::model::discrete::{JointModel, JointServoModel};
use crate::model::joint::JointParams;
use crate::model::spring::{LinearSpring, QbmoveSpring};

/// A deterministic xorshift64* sequence in `[−1, 1)`.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        ((r >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Owned buffers for a workspace.
struct Buffers {
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    ff: Vec<f64>,
    xt: Vec<f64>,
    ut: Vec<f64>,
}

impl Buffers {
    fn new(n: usize, nx: usize, nu: usize) -> Self {
        Self {
            x: vec![0.0; (n + 1) * nx],
            u: vec![0.0; n * nu],
            gains: vec![0.0; n * nu * nx],
            ff: vec![0.0; n * nu],
            xt: vec![0.0; (n + 1) * nx],
            ut: vec![0.0; n * nu],
        }
    }
    fn ws(&mut self) -> IlqrWorkspace<'_> {
        IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Linear-quadratic: the TVLQR gains

/// `x⁺ = A x + B u`, time-invariant.
struct Linear<const NX: usize, const NU: usize> {
    a: SMatrix<f64, NX, NX>,
    b: SMatrix<f64, NX, NU>,
}

impl<const NX: usize, const NU: usize> Dynamics<NX, NU> for Linear<NX, NU> {
    type Error = core::convert::Infallible;
    fn step(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, Self::Error> {
        Ok(self.a * x + self.b * u)
    }
    fn jacobians(
        &self,
        _k: usize,
        _x: &SVector<f64, NX>,
        _u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), Self::Error> {
        Ok((self.a, self.b))
    }
}

const DT: f64 = 0.01;
const LQ_STEPS: usize = 80;

/// A fixed random-ish 4 × 2 system (the Euler discretization of a random `A_c`, `B_c`), with
/// continuous weights `Q_c`, `R_c` and a terminal weight, row-major.
fn lq_data() -> (Linear<4, 2>, [f64; 16], [f64; 4], [f64; 16]) {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let ac = SMatrix::<f64, 4, 4>::from_fn(|_, _| 2.0 * rng.next());
    let bc = SMatrix::<f64, 4, 2>::from_fn(|_, _| rng.next());
    let a = SMatrix::<f64, 4, 4>::identity() + ac * DT;
    let b = bc * DT;
    let m = SMatrix::<f64, 4, 4>::from_fn(|_, _| rng.next());
    let q = m * m.transpose() + SMatrix::<f64, 4, 4>::identity();
    let r = [1.0, 0.2, 0.2, 0.5];
    let qf = q * 3.0;
    let row = |x: &SMatrix<f64, 4, 4>| {
        let mut o = [0.0; 16];
        for i in 0..4 {
            for j in 0..4 {
                o[i * 4 + j] = x[(i, j)];
            }
        }
        o
    };
    (Linear { a, b }, row(&q), r, row(&qf))
}

#[test]
fn lq_problem_gives_the_tvlqr_gains_and_converges_in_one_iteration() {
    let (sys, q, r, qf) = lq_data();
    let row_a: Vec<f64> = (0..16).map(|i| sys.a[(i / 4, i % 4)]).collect();
    let row_b: Vec<f64> = (0..8).map(|i| sys.b[(i / 2, i % 2)]).collect();
    let mut s_out = vec![0.0; (LQ_STEPS + 1) * 16];
    let mut k_out = vec![0.0; LQ_STEPS * 8];
    discrete_tvlqr(
        &DiscreteSweep {
            states: 4,
            inputs: 2,
            steps: LQ_STEPS,
            dt_secs: DT,
            a: Stacked::Constant(&row_a),
            b: Stacked::Constant(&row_b),
            q: Stacked::Constant(&q),
            r: Stacked::Constant(&r),
            q_final: Some(&qf),
        },
        &mut s_out,
        &mut k_out,
    )
    .expect("a valid sweep");

    // The same cost: Q_d = Q·dt, R_d = R·dt, Q_N as is (the factor ½ changes no gain).
    let cost = QuadraticCost::new(
        SMatrix::<f64, 4, 4>::from_row_slice(&q) * DT,
        SMatrix::<f64, 2, 2>::from_row_slice(&r) * DT,
        SMatrix::<f64, 4, 4>::from_row_slice(&qf),
    );
    let x0 = SVector::<f64, 4>::new(1.0, -0.5, 0.3, 0.8);
    let lo = [-1e6; 2];
    let hi = [1e6; 2];
    let problem = Problem {
        dynamics: &sys,
        cost: &cost,
        x0,
        u_lo: &lo,
        u_hi: &hi,
        horizon: LQ_STEPS,
    };
    let mut buf = Buffers::new(LQ_STEPS, 4, 2);
    let report = Ilqr::default()
        .solve(&problem, &mut buf.ws())
        .expect("valid problem");
    println!("{report:?}");
    assert_eq!(report.stop, Stop::ConvergedGradient);
    assert_eq!(report.iterations, 1, "one step reaches the LQ optimum");
    assert_eq!(report.backward_passes, 2);
    assert_eq!(report.active, 0);

    // Gains to 1e-9 relative to the largest gain.
    let scale = k_out.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let worst = buf
        .gains
        .iter()
        .zip(&k_out)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    println!("gains: max |K_ilqr − K_tvlqr| = {worst:e} (max |K| = {scale:e})");
    assert!(worst <= 1e-9 * scale, "gain mismatch {worst:e}");

    // The optimum is the TVLQR closed loop u_k = −K_k x_k from x0.
    let mut x = x0;
    let mut worst_u = 0.0_f64;
    let mut u_scale = 0.0_f64;
    for k in 0..LQ_STEPS {
        let kk = SMatrix::<f64, 2, 4>::from_row_slice(&k_out[k * 8..(k + 1) * 8]);
        let u = -(kk * x);
        let got = control_at::<2>(&buf.u, k);
        worst_u = worst_u.max((got - u).amax());
        u_scale = u_scale.max(u.amax());
        let xs = state_at::<4>(&buf.x, k);
        assert!((xs - x).amax() <= 1e-9 * (1.0 + x.amax()));
        x = sys.a * x + sys.b * u;
    }
    println!("controls: max |u_ilqr − u_tvlqr| = {worst_u:e} (max |u| = {u_scale:e})");
    assert!(worst_u <= 1e-9 * u_scale);
    // And its cost is x0ᵀS_0x0 (the TVLQR cost-to-go, with the factor ½).
    let s0 = SMatrix::<f64, 4, 4>::from_row_slice(&s_out[..16]);
    let j_lqr = 0.5 * x0.dot(&(s0 * x0));
    assert!((report.cost - j_lqr).abs() <= 1e-12 * j_lqr);
}

// ---------------------------------------------------------------------------------------------
// Derivatives against finite differences

#[test]
fn model_adapter_jacobians_match_finite_differences_on_a_servo_vsa_joint() {
    let joint = JointParams::new(0.00326, 0.01, QbmoveSpring::PAPER_EQ_87).expect("valid");
    let servo = Actuation::servo_from_transition(0.1).expect("valid");
    let servo_eq = Actuation::servo_from_transition(0.05).expect("valid");
    let model: JointServoModel<QbmoveSpring> =
        DiscreteModel::new(joint, servo_eq, servo).expect("servo fits NX = 6");
    let dynamics = ModelDynamics::new(model, 0.002).expect("valid");
    let mut rng = Rng(7);
    let mut worst = 0.0_f64;
    for _ in 0..20 {
        let x = SVector::<f64, 6>::new(
            0.5 * rng.next(),
            2.0 * rng.next(),
            0.5 * rng.next(),
            rng.next(),
            0.3 + 0.1 * rng.next(),
            rng.next(),
        );
        let u = SVector::<f64, 2>::new(0.5 * rng.next(), 0.3 + 0.1 * rng.next());
        let (ea, eb) = jacobian_mismatch(&dynamics, 0, &x, &u, 1e-5).expect("in range");
        worst = worst.max(ea).max(eb);
        // The wrapper is the same differences.
        let fd = FiniteDifferences {
            dynamics: &dynamics,
            rel_step: 1e-5,
        };
        let (fa, fb) = fd.jacobians(0, &x, &u).expect("in range");
        let (da, db) = finite_difference_jacobians(&dynamics, 0, &x, &u, 1e-5).expect("in range");
        assert_eq!((fa, fb), (da, db));
        assert_eq!(fd.step(0, &x, &u), dynamics.step(0, &x, &u));
    }
    println!("servo joint: worst relative Jacobian mismatch {worst:e}");
    assert!(worst <= 1e-6, "mismatch {worst:e}");
    // A wrong Jacobian is caught: the check can fail.
    struct Wrong<'a, D>(&'a D);
    impl<D: Dynamics<6, 2>> Dynamics<6, 2> for Wrong<'_, D> {
        type Error = D::Error;
        fn step(
            &self,
            k: usize,
            x: &SVector<f64, 6>,
            u: &SVector<f64, 2>,
        ) -> Result<SVector<f64, 6>, D::Error> {
            self.0.step(k, x, u)
        }
        fn jacobians(
            &self,
            k: usize,
            x: &SVector<f64, 6>,
            u: &SVector<f64, 2>,
        ) -> Result<(SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>), D::Error> {
            let (a, mut b) = self.0.jacobians(k, x, u)?;
            b[(1, 1)] += 1e-3 * b.norm();
            Ok((a, b))
        }
    }
    let x = SVector::<f64, 6>::new(0.1, 0.5, 0.0, 0.0, 0.3, 0.0);
    let u = SVector::<f64, 2>::new(0.2, 0.35);
    let (_, eb) = jacobian_mismatch(&Wrong(&dynamics), 0, &x, &u, 1e-5).expect("in range");
    assert!(
        eb > 1e-5,
        "an error of 0.1 % of ‖B‖ in one entry must show: {eb:e}"
    );
}

#[test]
fn quadratic_cost_derivatives_match_finite_differences() {
    let mut rng = Rng(11);
    let m = SMatrix::<f64, 3, 3>::from_fn(|_, _| rng.next());
    let q = m * m.transpose();
    let r = SMatrix::<f64, 2, 2>::new(2.0, 0.3, 0.3, 1.0);
    let cost = QuadraticCost::new(q, r, q * 5.0).with_reference(
        SVector::<f64, 3>::new(0.1, -0.2, 0.3),
        SVector::<f64, 2>::new(0.5, -0.5),
    );
    let x = SVector::<f64, 3>::new(0.7, 0.1, -0.4);
    let u = SVector::<f64, 2>::new(-0.3, 0.9);
    let d = cost.running_derivatives(0, &x, &u);
    let e = 1e-5;
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1.0);
    let mut worst = 0.0_f64;
    for i in 0..3 {
        let (mut p, mut mm) = (x, x);
        p[i] += e;
        mm[i] -= e;
        worst = worst.max(rel(
            (cost.running(0, &p, &u) - cost.running(0, &mm, &u)) / (2.0 * e),
            d.l_x[i],
        ));
        let gx = (cost.running_derivatives(0, &p, &u).l_x
            - cost.running_derivatives(0, &mm, &u).l_x)
            / (2.0 * e);
        let gu = (cost.running_derivatives(0, &p, &u).l_u
            - cost.running_derivatives(0, &mm, &u).l_u)
            / (2.0 * e);
        for j in 0..3 {
            worst = worst.max(rel(gx[j], d.l_xx[(j, i)]));
        }
        for j in 0..2 {
            worst = worst.max(rel(gu[j], d.l_ux[(j, i)]));
        }
        worst = worst.max(rel(
            (cost.terminal(&p) - cost.terminal(&mm)) / (2.0 * e),
            cost.terminal_derivatives(&x).0[i],
        ));
        let hx = (cost.terminal_derivatives(&p).0 - cost.terminal_derivatives(&mm).0) / (2.0 * e);
        for j in 0..3 {
            worst = worst.max(rel(hx[j], cost.terminal_derivatives(&x).1[(j, i)]));
        }
    }
    for i in 0..2 {
        let (mut p, mut mm) = (u, u);
        p[i] += e;
        mm[i] -= e;
        worst = worst.max(rel(
            (cost.running(0, &x, &p) - cost.running(0, &x, &mm)) / (2.0 * e),
            d.l_u[i],
        ));
        let gu = (cost.running_derivatives(0, &x, &p).l_u
            - cost.running_derivatives(0, &x, &mm).l_u)
            / (2.0 * e);
        for j in 0..2 {
            worst = worst.max(rel(gu[j], d.l_uu[(j, i)]));
        }
    }
    println!("quadratic cost: worst relative derivative mismatch {worst:e}");
    assert!(worst <= 1e-6);
}

// ---------------------------------------------------------------------------------------------
// A nonlinear problem with active bounds: the VSA joint driven to a target

const VSA_STEPS: usize = 60;
const VSA_H: f64 = 0.01;
/// Box of the commands `(r*, k*)`: the equilibrium to ±0.5 rad (the target, 1 rad, is beyond
/// it), the stiffness inside the spring's `[0.3, 1]` N m/rad.
const VSA_LO: [f64; 2] = [-0.5, 0.35];
const VSA_HI: [f64; 2] = [0.5, 0.95];

fn vsa_problem() -> (
    ModelDynamics<JointModel<LinearSpring>>,
    QuadraticCost<2, 2>,
    SVector<f64, 2>,
) {
    let joint = JointParams::new(0.00326, 0.01, LinearSpring::PAPER_2_4_1).expect("valid");
    let model: JointModel<LinearSpring> =
        DiscreteModel::new(joint, Actuation::INSTANT, Actuation::INSTANT).expect("instant");
    let dynamics = ModelDynamics::new(model, VSA_H).expect("valid");
    let cost = QuadraticCost::new(
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(0.1, 0.0)) * VSA_H,
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(0.05, 0.2)) * VSA_H,
        SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(10.0, 0.05)),
    )
    .with_reference(
        SVector::<f64, 2>::new(1.0, 0.0),
        SVector::<f64, 2>::new(0.0, 0.65),
    );
    (dynamics, cost, SVector::<f64, 2>::new(0.0, 0.0))
}

/// `∂J/∂u` of the whole rollout by finite differences: central inside the box, the one-sided
/// second-order stencil pointing inward at a bound (a stiffness outside the spring's range is
/// not in the model's domain).
fn fd_gradient(
    dynamics: &ModelDynamics<JointModel<LinearSpring>>,
    cost: &QuadraticCost<2, 2>,
    x0: &SVector<f64, 2>,
    u: &[f64],
) -> Vec<f64> {
    let j = |u: &[f64]| total_cost(dynamics, cost, x0, u, VSA_STEPS).expect("inside the box");
    let mut g = vec![0.0; u.len()];
    let mut v = u.to_vec();
    for c in 0..u.len() {
        let (lo, hi) = (VSA_LO[c % 2], VSA_HI[c % 2]);
        let e = 1e-6 * (hi - lo);
        let mut at = |d: f64| {
            v[c] = u[c] + d;
            let r = j(&v);
            v[c] = u[c];
            r
        };
        g[c] = if u[c] - e < lo {
            (-3.0 * at(0.0) + 4.0 * at(e) - at(2.0 * e)) / (2.0 * e)
        } else if u[c] + e > hi {
            (3.0 * at(0.0) - 4.0 * at(-e) + at(-2.0 * e)) / (2.0 * e)
        } else {
            (at(e) - at(-e)) / (2.0 * e)
        };
    }
    g
}

#[test]
fn vsa_joint_with_active_bounds_reaches_a_constrained_optimum() {
    let (dynamics, cost, x0) = vsa_problem();
    let problem = Problem {
        dynamics: &dynamics,
        cost: &cost,
        x0,
        u_lo: &VSA_LO,
        u_hi: &VSA_HI,
        horizon: VSA_STEPS,
    };
    let mut buf = Buffers::new(VSA_STEPS, 2, 2);
    for k in 0..VSA_STEPS {
        buf.u[2 * k + 1] = 0.65;
    }
    let report = Ilqr::default()
        .solve(&problem, &mut buf.ws())
        .expect("valid problem");
    println!("{report:?}");
    assert!(report.stop.converged(), "{:?}", report.stop);
    assert!(report.cost < report.initial_cost);
    assert!(report.active > 0, "the bounds must be active");
    assert!(report.projected_gradient_relative <= 1e-6);
    let j_star = report.cost;
    assert_eq!(
        total_cost(&dynamics, &cost, &x0, &buf.u, VSA_STEPS),
        Ok(j_star)
    );

    // The projected gradient of J by finite differences of the whole rollout.
    let g = fd_gradient(&dynamics, &cost, &x0, &buf.u);
    let mut pg_rel = 0.0_f64;
    let mut at_bound = 0;
    for c in 0..g.len() {
        let (lo, hi) = (VSA_LO[c % 2], VSA_HI[c % 2]);
        let (pg, w, b) = projected(g[c], buf.u[c], lo, hi);
        at_bound += usize::from(b);
        pg_rel = pg_rel.max(pg.abs() * w / j_star.abs());
    }
    println!(
        "VSA joint: J* = {j_star}, {} iterations, {at_bound} of {} controls at a bound, \
         projected gradient (relative): adjoint {:e}, finite differences {pg_rel:e}",
        report.iterations,
        g.len(),
        report.projected_gradient_relative
    );
    assert_eq!(at_bound, report.active);
    assert!(pg_rel <= 1e-6, "projected gradient {pg_rel:e}");

    // 1000 random feasible perturbations of size 1e-3 of the box.
    let mut rng = Rng(0x5eed);
    let mut best = f64::INFINITY;
    let mut v = buf.u.clone();
    for _ in 0..1000 {
        for c in 0..v.len() {
            let (lo, hi) = (VSA_LO[c % 2], VSA_HI[c % 2]);
            v[c] = (buf.u[c] + 1e-3 * (hi - lo) * rng.next()).clamp(lo, hi);
        }
        let j = total_cost(&dynamics, &cost, &x0, &v, VSA_STEPS).expect("feasible");
        best = best.min((j - j_star) / j_star.abs());
    }
    println!("VSA joint: smallest relative change over 1000 perturbations {best:e}");
    assert!(
        best >= -1e-9,
        "a perturbation improved the cost by {:e}",
        -best
    );
    // The same on the free controls only (the controls at a bound held): there the change is
    // second order, so this checks the free part of the optimum without the active bounds'
    // first-order increase masking it.
    let mut best_free = f64::INFINITY;
    for _ in 0..1000 {
        for c in 0..v.len() {
            let (lo, hi) = (VSA_LO[c % 2], VSA_HI[c % 2]);
            let free = buf.u[c] > lo && buf.u[c] < hi;
            let d = if free {
                1e-3 * (hi - lo) * rng.next()
            } else {
                0.0
            };
            v[c] = (buf.u[c] + d).clamp(lo, hi);
        }
        let j = total_cost(&dynamics, &cost, &x0, &v, VSA_STEPS).expect("feasible");
        best_free = best_free.min((j - j_star) / j_star.abs());
    }
    println!("VSA joint: smallest relative change over 1000 free-only perturbations {best_free:e}");
    assert!(
        best_free >= -1e-9,
        "a perturbation of the free controls improved the cost by {:e}",
        -best_free
    );
}

// ---------------------------------------------------------------------------------------------
// Bad input

fn lq_problem_parts() -> (Linear<4, 2>, QuadraticCost<4, 2>) {
    let (sys, q, r, qf) = lq_data();
    let cost = QuadraticCost::new(
        SMatrix::<f64, 4, 4>::from_row_slice(&q) * DT,
        SMatrix::<f64, 2, 2>::from_row_slice(&r) * DT,
        SMatrix::<f64, 4, 4>::from_row_slice(&qf),
    );
    (sys, cost)
}

#[test]
fn infeasible_limits_bad_lengths_and_options_are_errors_naming_the_field() {
    let (sys, cost) = lq_problem_parts();
    let n = 5;
    let lo = vec![-1.0; n * 2];
    let hi = vec![1.0; n * 2];
    let mut lo_bad = lo.clone();
    lo_bad[3] = 2.0;
    let mut buf = Buffers::new(n, 4, 2);
    let mut p = Problem {
        dynamics: &sys,
        cost: &cost,
        x0: SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
        u_lo: &lo_bad,
        u_hi: &hi,
        horizon: n,
    };
    let e = Ilqr::default().solve(&p, &mut buf.ws()).err();
    assert_eq!(
        e,
        Some(IlqrError::InfeasibleBox {
            index: 3,
            lo: 2.0,
            hi: 1.0
        })
    );
    assert_eq!(
        e.map(|e| e.to_string()),
        Some("u_lo[3] = 2 > u_hi[3] = 1: the box is empty".to_string())
    );
    let mut lo_nan = lo.clone();
    lo_nan[3] = f64::NAN;
    p.u_lo = &lo_nan;
    assert!(matches!(
        Ilqr::default().solve(&p, &mut buf.ws()),
        Err(IlqrError::InfeasibleBox { index: 3, .. })
    ));
    let hi_short = &hi[..9];
    p.u_lo = &lo;
    p.u_hi = hi_short;
    assert_eq!(
        Ilqr::default().solve(&p, &mut buf.ws()).err(),
        Some(IlqrError::BoundLength {
            field: "u_hi",
            per_step: 2,
            whole: 10,
            actual: 9
        })
    );
    p.u_hi = &hi;
    // A horizon longer than the buffers.
    let mut short = Buffers::new(n - 1, 4, 2);
    let e = Ilqr::default().solve(&p, &mut short.ws()).err();
    assert_eq!(
        e,
        Some(IlqrError::BufferTooShort {
            field: "x",
            required: 24,
            available: 20
        })
    );
    assert_eq!(
        e.map(|e| e.to_string()),
        Some("x has 20 entries, the horizon needs 24".to_string())
    );
    short.x = vec![0.0; 24];
    assert!(matches!(
        Ilqr::default().solve(&p, &mut short.ws()),
        Err(IlqrError::BufferTooShort { field: "u", .. })
    ));
    p.horizon = 0;
    assert_eq!(
        Ilqr::default().solve(&p, &mut buf.ws()).err(),
        Some(IlqrError::EmptyHorizon)
    );
    p.horizon = n;
    // Non-finite data.
    buf.u[4] = f64::INFINITY;
    assert!(matches!(
        Ilqr::default().solve(&p, &mut buf.ws()),
        Err(IlqrError::NonFiniteGuess { index: 4, .. })
    ));
    buf.u[4] = 0.0;
    p.x0[2] = f64::NAN;
    assert!(matches!(
        Ilqr::default().solve(&p, &mut buf.ws()),
        Err(IlqrError::NonFiniteInitialState { index: 2, .. })
    ));
    p.x0[2] = 0.0;
    // Options.
    for (opts, field) in [
        (
            Ilqr {
                max_iterations: 0,
                ..Ilqr::default()
            },
            "max_iterations",
        ),
        (
            Ilqr {
                mu_factor: 1.0,
                ..Ilqr::default()
            },
            "mu_factor",
        ),
        (
            Ilqr {
                line_search_factor: 1.5,
                ..Ilqr::default()
            },
            "line_search_factor",
        ),
        (
            Ilqr {
                mu_max: 1e-9,
                ..Ilqr::default()
            },
            "mu_max",
        ),
        (
            Ilqr {
                tol_gradient: f64::NAN,
                ..Ilqr::default()
            },
            "tol_gradient",
        ),
    ] {
        match opts.solve(&p, &mut buf.ws()) {
            Err(IlqrError::Config(c)) => assert_eq!(c.field, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    // And the valid problem solves.
    let r = Ilqr::default().solve(&p, &mut buf.ws()).expect("valid");
    assert!(r.stop.converged());
}

/// The LQ cost, but NaN after a given number of evaluations of `running` or of its
/// derivatives.
struct Poisoned<'a> {
    inner: &'a QuadraticCost<4, 2>,
    nan_value: bool,
    nan_derivatives: bool,
}

impl Cost<4, 2> for Poisoned<'_> {
    fn running(&self, k: usize, x: &SVector<f64, 4>, u: &SVector<f64, 2>) -> f64 {
        if self.nan_value && k == 3 {
            f64::NAN
        } else {
            self.inner.running(k, x, u)
        }
    }
    fn running_derivatives(
        &self,
        k: usize,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> RunningDerivatives<4, 2> {
        let mut d = self.inner.running_derivatives(k, x, u);
        if self.nan_derivatives && k == 2 {
            d.l_uu[(1, 1)] = f64::NAN;
        }
        d
    }
    fn terminal(&self, x: &SVector<f64, 4>) -> f64 {
        self.inner.terminal(x)
    }
    fn terminal_derivatives(&self, x: &SVector<f64, 4>) -> (SVector<f64, 4>, SMatrix<f64, 4, 4>) {
        self.inner.terminal_derivatives(x)
    }
}

#[test]
fn non_finite_costs_are_reported_with_iteration_and_step() {
    let (sys, cost) = lq_problem_parts();
    let n = 10;
    let lo = [-1.0; 2];
    let hi = [1.0; 2];
    let mut buf = Buffers::new(n, 4, 2);
    for (nan_value, nan_derivatives, expected) in [
        (
            true,
            false,
            Stop::NonFinite {
                iteration: 0,
                step: 3,
                quantity: Quantity::Cost,
            },
        ),
        (
            false,
            true,
            Stop::NonFinite {
                iteration: 1,
                step: 2,
                quantity: Quantity::CostDerivatives,
            },
        ),
    ] {
        let c = Poisoned {
            inner: &cost,
            nan_value,
            nan_derivatives,
        };
        let p = Problem {
            dynamics: &sys,
            cost: &c,
            x0: SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
            u_lo: &lo,
            u_hi: &hi,
            horizon: n,
        };
        let r = Ilqr::default()
            .solve(&p, &mut buf.ws())
            .expect("valid input");
        assert_eq!(r.stop, expected);
        assert!(!r.stop.converged());
    }
}

/// A cost unbounded below: `l = −½|u|²` with no bounds.
struct Unbounded;

impl Cost<4, 2> for Unbounded {
    fn running(&self, _k: usize, _x: &SVector<f64, 4>, u: &SVector<f64, 2>) -> f64 {
        -0.5 * u.norm_squared()
    }
    fn running_derivatives(
        &self,
        _k: usize,
        _x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> RunningDerivatives<4, 2> {
        RunningDerivatives {
            l_x: SVector::zeros(),
            l_u: -u,
            l_xx: SMatrix::zeros(),
            l_uu: -SMatrix::<f64, 2, 2>::identity(),
            l_ux: SMatrix::zeros(),
        }
    }
    fn terminal(&self, _x: &SVector<f64, 4>) -> f64 {
        0.0
    }
    fn terminal_derivatives(&self, _x: &SVector<f64, 4>) -> (SVector<f64, 4>, SMatrix<f64, 4, 4>) {
        (SVector::zeros(), SMatrix::zeros())
    }
}

/// Dynamics whose linearization fails at a given step.
struct FailingJacobians(Linear<4, 2>);

impl Dynamics<4, 2> for FailingJacobians {
    type Error = &'static str;
    fn step(
        &self,
        k: usize,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 4>, &'static str> {
        self.0.step(k, x, u).map_err(|e| match e {})
    }
    fn jacobians(
        &self,
        k: usize,
        _x: &SVector<f64, 4>,
        _u: &SVector<f64, 2>,
    ) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), &'static str> {
        if k == 6 {
            Err("no linearization at step 6")
        } else {
            Ok((self.0.a, self.0.b))
        }
    }
}

#[test]
fn divergence_and_model_errors_stop_with_a_report_never_a_panic() {
    let (sys, cost) = lq_problem_parts();
    let inf = [f64::INFINITY; 2];
    let minf = [f64::NEG_INFINITY; 2];
    // An exploding open loop overflows on the initial rollout.
    let unstable = Linear {
        a: SMatrix::<f64, 4, 4>::identity() * 10.0,
        b: sys.b,
    };
    let n = 400;
    let mut buf = Buffers::new(n, 4, 2);
    let p = Problem {
        dynamics: &unstable,
        cost: &cost,
        x0: SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
        u_lo: &minf,
        u_hi: &inf,
        horizon: n,
    };
    let r = Ilqr::default()
        .solve(&p, &mut buf.ws())
        .expect("valid input");
    assert!(
        matches!(
            r.stop,
            Stop::NonFinite {
                iteration: 0,
                quantity: Quantity::Cost | Quantity::State,
                ..
            }
        ),
        "{:?}",
        r.stop
    );
    // A cost unbounded below diverges.
    let n = 10;
    let mut buf = Buffers::new(n, 4, 2);
    buf.u.iter_mut().for_each(|u| *u = 1.0);
    let p = Problem {
        dynamics: &sys,
        cost: &Unbounded,
        x0: SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
        u_lo: &minf,
        u_hi: &inf,
        horizon: n,
    };
    let opts = Ilqr {
        divergence_limit: 1e6,
        max_iterations: 1000,
        ..Ilqr::default()
    };
    let r = opts.solve(&p, &mut buf.ws()).expect("valid input");
    println!("unbounded: {r:?}");
    assert!(
        matches!(
            r.stop,
            Stop::Diverged { iteration, cost } if iteration >= 1 && cost < -1e6
        ),
        "{:?}",
        r.stop
    );
    // Bounded, the same cost has its optimum at the box's corners.
    let lo = [-2.0; 2];
    let hi = [3.0; 2];
    let p = Problem {
        u_lo: &lo,
        u_hi: &hi,
        ..p
    };
    buf.u.iter_mut().for_each(|u| *u = 0.1);
    let r = opts.solve(&p, &mut buf.ws()).expect("valid input");
    assert!(r.stop.converged(), "{:?}", r.stop);
    assert!(buf.u.iter().all(|&u| u == 3.0), "{:?}", buf.u);
    assert_eq!(r.active, 2 * n);
    // A linearization failure names the iteration and the step.
    let failing = FailingJacobians(lq_problem_parts().0);
    let p = Problem {
        dynamics: &failing,
        cost: &cost,
        x0: SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
        u_lo: &lo,
        u_hi: &hi,
        horizon: n,
    };
    let r = Ilqr::default()
        .solve(&p, &mut buf.ws())
        .expect("valid input");
    assert_eq!(
        r.stop,
        Stop::Model {
            iteration: 1,
            step: 6,
            error: "no linearization at step 6"
        }
    );
    // A model error on the initial rollout: a stiffness command outside the spring's range
    // (the box is wider than the spring).
    let (dynamics, vcost, x0) = vsa_problem();
    let lo = [-0.5, 0.0];
    let hi = [0.5, 2.0];
    let mut buf = Buffers::new(VSA_STEPS, 2, 2);
    buf.u.iter_mut().for_each(|u| *u = 1.5);
    let p = Problem {
        dynamics: &dynamics,
        cost: &vcost,
        x0,
        u_lo: &lo,
        u_hi: &hi,
        horizon: VSA_STEPS,
    };
    let r = Ilqr::default()
        .solve(&p, &mut buf.ws())
        .expect("valid input");
    assert!(
        matches!(
            r.stop,
            Stop::Model {
                iteration: 0,
                step: 0,
                error: ModelError::Input { joint: 0, .. }
            }
        ),
        "{:?}",
        r.stop
    );
}

#[test]
fn a_stalled_line_search_and_a_regularization_limit_are_reported() {
    // Jacobians that point the wrong way: no trial ever reduces the cost.
    struct Lying(Linear<4, 2>);
    impl Dynamics<4, 2> for Lying {
        type Error = core::convert::Infallible;
        fn step(
            &self,
            k: usize,
            x: &SVector<f64, 4>,
            u: &SVector<f64, 2>,
        ) -> Result<SVector<f64, 4>, Self::Error> {
            self.0.step(k, x, u)
        }
        fn jacobians(
            &self,
            _k: usize,
            _x: &SVector<f64, 4>,
            _u: &SVector<f64, 2>,
        ) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), Self::Error> {
            Ok((self.0.a, -self.0.b))
        }
    }
    let (sys, cost) = lq_problem_parts();
    let n = 20;
    let lo = [-10.0; 2];
    let hi = [10.0; 2];
    let lying = Lying(sys);
    let mut buf = Buffers::new(n, 4, 2);
    let p = Problem {
        dynamics: &lying,
        cost: &cost,
        x0: SVector::<f64, 4>::new(1.0, -1.0, 0.5, 0.0),
        u_lo: &lo,
        u_hi: &hi,
        horizon: n,
    };
    let opts = Ilqr {
        mu_max: 1e3,
        ..Ilqr::default()
    };
    let r = opts.solve(&p, &mut buf.ws()).expect("valid input");
    println!("lying Jacobians: {r:?}");
    assert!(
        matches!(r.stop, Stop::LineSearchFailed { iteration } if iteration >= 1),
        "{:?}",
        r.stop
    );
    assert_eq!(r.cost, r.initial_cost, "nothing was accepted");
    // A strongly concave cost with a wide box: Q_uu stays indefinite up to mu_max.
    let (sys, _) = lq_problem_parts();
    let mut buf = Buffers::new(n, 4, 2);
    let wide = [1e9; 2];
    let mwide = [-1e9; 2];
    let p = Problem {
        dynamics: &sys,
        cost: &Unbounded,
        x0: SVector::<f64, 4>::new(1.0, -1.0, 0.5, 0.0),
        u_lo: &mwide,
        u_hi: &wide,
        horizon: n,
    };
    let opts = Ilqr {
        mu_max: 0.5,
        mu_min: 1e-3,
        ..Ilqr::default()
    };
    buf.u.iter_mut().for_each(|u| *u = 0.5);
    let r = opts.solve(&p, &mut buf.ws()).expect("valid input");
    assert!(
        matches!(r.stop, Stop::RegularizationLimit { iteration: 1, .. }),
        "{:?}",
        r.stop
    );
}
