//! The iLQR on the kick against class (b) of [`crate::control::kick::check`] (the best optimum
//! the kick issue finds, θ and k free) at T = 1.5, 2 and 2.5 s, the local optimum at the
//! paper's structure, the regularization's effect, the Jacobians and bad input.

extern crate std;

use std::println;
use std::vec;
use std::vec::Vec;

use super::*;
use crate::control::ilqr::jacobian_mismatch;
use crate::control::kick::check::{self, Relaxation};

/// The docs' default joint (Fig. 6) at `T = t`.
fn params(t: f64) -> VsaKickParams {
    VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: core::f64::consts::PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: 6.25,
        terminal_time_secs: t,
    }
}

/// The steps of the tests and of the bench.
const STEPS: usize = 200;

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
    fn new(n: usize) -> Self {
        Self {
            x: vec![0.0; (n + 1) * 2],
            u: vec![0.0; n * 2],
            gains: vec![0.0; n * 4],
            ff: vec![0.0; n * 2],
            xt: vec![0.0; (n + 1) * 2],
            ut: vec![0.0; n * 2],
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

/// The θ sign changes of a plan (`u` as the workspace's), counting an intermediate value at
/// a switch once, and the sign of the first θ.
fn theta_structure(u: &[f64]) -> (usize, f64) {
    let mut last = 0.0f64;
    let mut first = 0.0f64;
    let mut changes = 0;
    for pair in u.chunks_exact(2) {
        let s = if pair[0] > 0.0 {
            1.0
        } else if pair[0] < 0.0 {
            -1.0
        } else {
            0.0
        };
        if s != 0.0 {
            if first == 0.0 {
                first = s;
            } else if s != last {
                changes += 1;
            }
            last = s;
        }
    }
    (changes, first)
}

/// Every control inside its box.
fn assert_in_box(p: &VsaKickParams, u: &[f64]) {
    for pair in u.chunks_exact(2) {
        assert!(pair[0].abs() <= p.theta_max_rad, "θ = {}", pair[0]);
        assert!(
            pair[1] >= p.k_min_nm_per_rad && pair[1] <= p.k_max_nm_per_rad,
            "k = {}",
            pair[1]
        );
    }
}

#[test]
fn step_is_the_exact_oscillator_and_jacobians_match_finite_differences() {
    let d = KickDynamics::new(1.3, 0.01).unwrap();
    let x = SVector::<f64, 2>::new(0.4, -1.2);
    let u = SVector::<f64, 2>::new(-2.0, 3.0);
    // The exact step against 10 000 RK4 substeps.
    let mut y = x;
    let f = |y: SVector<f64, 2>| SVector::<f64, 2>::new(y[1], u[1] / 1.3 * (u[0] - y[0]));
    let hs = 0.01 / 10_000.0;
    for _ in 0..10_000 {
        let k1 = f(y);
        let k2 = f(y + k1 * (hs / 2.0));
        let k3 = f(y + k2 * (hs / 2.0));
        let k4 = f(y + k3 * hs);
        y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (hs / 6.0);
    }
    let s = d.step(0, &x, &u).unwrap();
    assert!((s - y).norm() < 1e-12, "{s} vs {y}");
    for (x, u) in [
        (x, u),
        (
            SVector::<f64, 2>::new(0.0, 0.0),
            SVector::<f64, 2>::new(3.0, 1.0),
        ),
        (
            SVector::<f64, 2>::new(-3.0, 20.0),
            SVector::<f64, 2>::new(3.1, 6.25),
        ),
    ] {
        let (ea, eb) = jacobian_mismatch(&d, 0, &x, &u, 1e-5).unwrap();
        println!("jacobian mismatch at x = {x:?}, u = {u:?}: A {ea:.1e}, B {eb:.1e}");
        assert!(ea < 1e-8 && eb < 1e-8, "{ea} {eb}");
    }
    assert_eq!(
        d.step(0, &x, &SVector::<f64, 2>::new(0.0, 0.0)),
        Err(NonPositiveStiffness { k_nm_per_rad: 0.0 })
    );
}

/// The iLQR from the neutral start (with the ε continuation) and warm-started from class (b)'s
/// policy, against class (b)'s speed at T = 1.5, 2, 2.5 s with 200 steps.
#[test]
fn ilqr_reaches_class_b_at_1_5_2_and_2_5_seconds() {
    for t in [1.5, 2.0, 2.5] {
        let p = params(t);
        let b = check::search(&p, Relaxation::Free).unwrap();
        let vb = b.final_speed_rad_per_sec;
        for (name, start, options) in [
            (
                "neutral",
                KickStart::Neutral,
                KickIlqrOptions::continuation(),
            ),
            (
                "class (b) warm",
                KickStart::Policy(b),
                KickIlqrOptions::default(),
            ),
        ] {
            let mut buf = Buffers::new(STEPS);
            let r = plan_ilqr(&p, STEPS, &start, &options, &mut buf.ws()).unwrap();
            let rel = (r.final_speed_rad_per_sec - vb) / vb;
            let (switches, first) = theta_structure(&buf.u);
            println!(
                "T = {t} s, {name}: iLQR {:.6} rad/s, class (b) {vb:.6}, rel {rel:.2e}, \
                 q(T) = {:.1e} rad, {} iterations ({} backward passes, {} multiplier/ε stages), \
                 θ starts {first:+}, {switches} θ switches, stop {:?}",
                r.final_speed_rad_per_sec,
                r.final_position_rad,
                r.iterations,
                r.backward_passes,
                r.outer_iterations,
                r.report.stop
            );
            assert!(r.converged, "{r:?}");
            assert!(rel.abs() <= 1e-3, "T = {t}, {name}: rel {rel}");
            assert!(r.final_position_rad.abs() <= 1e-6, "{r:?}");
            assert_in_box(&p, &buf.u);
            // The structure of class (b): one θ switch up to 2.43 s, the wind-up (θ = +θ_max
            // first, two switches) at 2.5 s.
            assert_eq!(switches, b.theta_switch_count, "T = {t}, {name}");
            assert_eq!(first, b.theta_start_rad.signum(), "T = {t}, {name}");
        }
    }
}

/// At T = 2.5 s the start from Theorem 1's plan stops at the paper's structure `{S₂; S₁,₂}`
/// (θ = −θ_max, one switch): a local optimum 3.8 % below class (b). At 1.5 and 2 s that
/// structure is class (b)'s and the same start reaches it.
#[test]
fn theorem_1_start_stops_at_the_papers_structure_at_2_5_seconds() {
    for t in [1.5, 2.0, 2.5] {
        let p = params(t);
        let theorem = vsa::plan(&p).unwrap().final_speed_rad_per_sec;
        let vb = check::search(&p, Relaxation::Free)
            .unwrap()
            .final_speed_rad_per_sec;
        let mut buf = Buffers::new(STEPS);
        let r = plan_ilqr(
            &p,
            STEPS,
            &KickStart::Theorem1,
            &KickIlqrOptions::default(),
            &mut buf.ws(),
        )
        .unwrap();
        let (switches, first) = theta_structure(&buf.u);
        let v = r.final_speed_rad_per_sec;
        println!(
            "T = {t} s, Theorem 1 start: iLQR {v:.6} rad/s ({} iterations, q(T) = {:.1e}), \
             Theorem 1 {theorem:.6}, class (b) {vb:.6}; θ starts {first:+}, {switches} θ switches",
            r.iterations, r.final_position_rad
        );
        assert!(r.converged, "{r:?}");
        assert!(r.final_position_rad.abs() <= 1e-6);
        assert_in_box(&p, &buf.u);
        assert_eq!((switches, first), (1, -1.0), "the paper's structure");
        assert!(((v - theorem) / theorem).abs() <= 1e-3);
        if t < 2.4 {
            assert!(((v - vb) / vb).abs() <= 1e-3);
        } else {
            assert!((vb - v) / vb > 0.03, "a worse local optimum: {v} vs {vb}");
        }
    }
}

/// `ε = 1e-6` against `ε = 0` from the same warm start: the speed moves by less than 1e-4
/// relative.
#[test]
fn regularization_changes_the_speed_by_less_than_1e_4() {
    for t in [1.5, 2.0, 2.5] {
        let p = params(t);
        let b = check::search(&p, Relaxation::Free).unwrap();
        let mut speeds = [0.0; 2];
        for (i, eps) in [1e-6, 0.0].into_iter().enumerate() {
            let options = KickIlqrOptions {
                epsilon: eps,
                epsilon_start: eps,
                ..KickIlqrOptions::default()
            };
            let mut buf = Buffers::new(STEPS);
            let r = plan_ilqr(&p, STEPS, &KickStart::Policy(b), &options, &mut buf.ws()).unwrap();
            assert!(r.final_position_rad.abs() <= 1e-6, "ε = {eps}: {r:?}");
            speeds[i] = r.final_speed_rad_per_sec;
        }
        let rel = (speeds[0] - speeds[1]) / speeds[1];
        println!(
            "T = {t} s: ε = 1e-6 gives {:.9}, ε = 0 {:.9} (rel {rel:.1e})",
            speeds[0], speeds[1]
        );
        assert!(rel.abs() < 1e-4);
    }
}

#[test]
fn bad_input_is_an_error() {
    let p = params(2.0);
    let mut buf = Buffers::new(10);
    let o = KickIlqrOptions::default();
    assert!(matches!(
        plan_ilqr(&p, 0, &KickStart::Neutral, &o, &mut buf.ws()),
        Err(KickIlqrError::Config(_))
    ));
    assert!(matches!(
        plan_ilqr(&p, 11, &KickStart::Neutral, &o, &mut buf.ws()),
        Err(KickIlqrError::Ilqr(IlqrError::BufferTooShort { .. }))
    ));
    let bad = VsaKickParams {
        k_min_nm_per_rad: 7.0,
        ..p
    };
    assert!(matches!(
        plan_ilqr(&bad, 10, &KickStart::Neutral, &o, &mut buf.ws()),
        Err(KickIlqrError::Config(_))
    ));
    let bad_o = KickIlqrOptions {
        epsilon_factor: 1.0,
        ..o
    };
    assert!(matches!(
        plan_ilqr(&p, 10, &KickStart::Neutral, &bad_o, &mut buf.ws()),
        Err(KickIlqrError::Config(_))
    ));
    // A NaN in a given start is the iLQR's typed error.
    buf.u[3] = f64::NAN;
    assert!(matches!(
        plan_ilqr(&p, 10, &KickStart::Given, &o, &mut buf.ws()),
        Err(KickIlqrError::Ilqr(IlqrError::NonFiniteGuess { .. }))
    ));
}
