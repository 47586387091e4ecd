extern crate std;

use std::println;
use std::vec;
use std::vec::Vec;

use super::*;
use crate::control::ilqr::{control_at, jacobian_mismatch};
use crate::device::{DeviceConfig, PlantDevice};
use crate::disturbance::Impact;
use crate::hal::{Actuator, Clock, JointCommand, JointState};
use crate::model::plant::VsaPlant;

struct Buffers {
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    ff: Vec<f64>,
    xt: Vec<f64>,
    ut: Vec<f64>,
    best_x: Vec<f64>,
    best_u: Vec<f64>,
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
            best_x: vec![0.0; (n + 1) * nx],
            best_u: vec![0.0; n * nu],
        }
    }
    fn vsa(
        &mut self,
        p: &ThrowProblem,
        opts: &Ilqr,
        presets: &[f64],
        warm: Option<&[f64]>,
    ) -> ThrowPlanReport {
        let mut ws = IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        };
        plan_vsa(
            p,
            opts,
            presets,
            warm,
            &mut ws,
            &mut self.best_x,
            &mut self.best_u,
            Some(&mut |e| {
                if let PlanEvent::Start {
                    index,
                    start,
                    report: r,
                    distance_m,
                    ..
                } = e
                {
                    println!(
                        "  start {index} {start:?}: {distance_m:.4} m, {:?}, {} its, pg {:.1e}",
                        r.stop, r.iterations, r.projected_gradient_relative
                    );
                }
            }),
        )
        .unwrap()
    }
    fn rigid(&mut self, p: &ThrowProblem, opts: &Ilqr) -> ThrowPlanReport {
        let mut ws = IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        };
        plan_rigid(
            p,
            opts,
            None,
            &mut ws,
            &mut self.best_x,
            &mut self.best_u,
            None,
        )
        .unwrap()
    }
}

fn problem(bw: Bandwidth, variant: Variant, n: usize) -> ThrowProblem {
    let arm = ThrowArm::default();
    ThrowProblem {
        arm,
        bandwidths: arm.bandwidths(bw).unwrap(),
        variant,
        horizon_secs: 1.0,
        steps: n,
        epsilon: 1e-6,
        effort_weight: 0.0,
        deflection: DeflectionPenalty::NONE,
    }
}

const STEPS: usize = 200;

fn opts() -> Ilqr {
    Ilqr {
        max_iterations: 200,
        ..Ilqr::default()
    }
}

/// `(t, d_1(t))`-style samples of a state component of a `12`-state plan.
fn component(x: &[f64], n: usize, i: usize) -> Vec<f64> {
    (0..=n).map(|k| x[12 * k + i]).collect()
}

/// Every embedded constraint at every planned state: `r`, `d` in their ranges, both motors
/// in range and within their speed (up to rounding).
fn assert_embedded_constraints(arm: &ThrowArm, x: &[f64], n: usize, speed_bound: f64) -> f64 {
    let rmax = arm.equilibrium_limit_rad();
    let dmax = arm.spring.preset_max_rad;
    let mut fastest: f64 = 0.0;
    for k in 0..=n {
        for j in 0..2 {
            let o = 12 * k + 4 + 4 * j;
            let (r, rd, d, dd) = (x[o], x[o + 1], x[o + 2], x[o + 3]);
            assert!(r.abs() <= rmax + 1e-12, "r = {r} at step {k}");
            assert!((-1e-12..=dmax + 1e-12).contains(&d), "d = {d} at step {k}");
            for (m, md) in [(r + d, rd + dd), (r - d, rd - dd)] {
                assert!(m.abs() <= arm.motor_limit_rad + 1e-12, "motor {m} at {k}");
                fastest = fastest.max(md.abs());
            }
        }
    }
    assert!(
        fastest <= speed_bound * (1.0 + 1e-9),
        "motor speed {fastest} above its bound {speed_bound}"
    );
    fastest
}

/// The plan's commands played open-loop on the core's simulator through `hal::Actuator`
/// (held for each control period, the plant integrated at 1 ms): the link angles at each
/// period, the release distance at `T`, and the fastest motor speed seen at 1 ms.
fn execute(p: &ThrowProblem, u: &[f64]) -> (Vec<[f64; 2]>, f64, f64) {
    let arm = &p.arm;
    let x0 = arm.vsa_start(p.variant);
    let plant = VsaPlant::at_rest(
        arm.planar_arm().unwrap(),
        Actuation::new(Some(p.bandwidths.equilibrium_per_sec), None).unwrap(),
        Actuation::new(Some(p.bandwidths.preset_per_sec), None).unwrap(),
        [0.0; 2],
        [x0[6], x0[10]],
    );
    let mut dev = PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).unwrap();
    dev.set_enabled(true).unwrap();
    let h_ns = (p.h_secs() * 1e9).round() as u64;
    let sub = (h_ns / 1_000_000).max(1);
    let mut q = vec![[0.0; 2]];
    let mut s = [JointState::default(); 2];
    let mut fastest: f64 = 0.0;
    for k in 0..p.steps {
        let c = control_at::<4>(u, k);
        dev.command(&[
            JointCommand::EquilibriumPreset {
                equilibrium_rad: c[0],
                preset_rad: c[1],
            },
            JointCommand::EquilibriumPreset {
                equilibrium_rad: c[2],
                preset_rad: c[3],
            },
        ])
        .unwrap();
        for j in 1..=sub {
            dev.wait_until_ns(k as u64 * h_ns + j * h_ns / sub);
            let pl = dev.plant();
            for i in 0..2 {
                let (rd, dd) = (pl.equilibrium[i].rate, pl.stiffness[i].rate);
                fastest = fastest.max((rd + dd).abs()).max((rd - dd).abs());
            }
        }
        dev.read(&mut s).unwrap();
        q.push([s[0].shaft_rad, s[1].shaft_rad]);
    }
    let d = arm.release().unwrap().distance(
        &[s[0].shaft_rad, s[1].shaft_rad],
        &[s[0].shaft_rad_per_sec, s[1].shaft_rad_per_sec],
    );
    (q, d, fastest)
}

fn rms_link_error(x: &[f64], q: &[[f64; 2]]) -> f64 {
    let mut e = 0.0;
    for (k, qk) in q.iter().enumerate() {
        for j in 0..2 {
            e += (x[12 * k + j] - qk[j]).powi(2);
        }
    }
    libm::sqrt(e / (2 * q.len()) as f64)
}

/// Issue 14 item 3: under the same motor limits (the default bandwidths keep both motors
/// within 8 rad/s), the VSA arm throws farther than the SEA at every preset of a grid and
/// than the rigid arm, and uses more than half of the preset range; the plan keeps every
/// embedded constraint, and the plan played open-loop on the simulator through
/// `hal::Actuator` reproduces the link motion and the distance.
#[test]
fn the_vsa_arm_throws_farther_than_every_fixed_preset_and_the_rigid_arm() {
    let arm = ThrowArm::default();
    let dmax = arm.spring.preset_max_rad;
    let mut b = Buffers::new(STEPS, 12, 4);
    let mut best_sea = (f64::NEG_INFINITY, 0.0, vec![]);
    for i in 0..=4 {
        let preset = dmax * i as f64 / 4.0;
        let r = b.vsa(
            &problem(
                Bandwidth::DEFAULT,
                Variant::Sea { preset_rad: preset },
                STEPS,
            ),
            &opts(),
            &[],
            None,
        );
        println!("SEA d = {preset:.3} rad: {:.3} m", r.distance_m);
        // The frozen preset stays frozen.
        for k in 0..STEPS {
            assert_eq!(b.best_u[4 * k + 1], preset);
            assert_eq!(b.best_u[4 * k + 3], preset);
        }
        if r.distance_m > best_sea.0 {
            best_sea = (r.distance_m, preset, b.best_u.clone());
        }
    }
    let p = problem(Bandwidth::DEFAULT, Variant::Vsa, STEPS);
    let vsa = b.vsa(&p, &opts(), &[0.5 * dmax, dmax], Some(&best_sea.2));
    let (x, u) = (b.best_x.clone(), b.best_u.clone());
    let mut rb = Buffers::new(STEPS, 4, 2);
    let rigid = rb.rigid(&p, &opts());
    let used = [6, 10]
        .map(|i| {
            let d = component(&x, STEPS, i);
            d.iter().cloned().fold(f64::MIN, f64::max) - d.iter().cloned().fold(f64::MAX, f64::min)
        })
        .into_iter()
        .fold(0.0, f64::max);
    println!(
        "VSA {:.3} m ({:?}, {} iterations over {} starts, {:?}, pg {:.1e}), preset range used {:.3} of {dmax:.3} rad; best SEA {:.3} m at d = {:.3}; rigid {:.3} m",
        vsa.distance_m,
        vsa.start,
        vsa.total_iterations,
        vsa.starts,
        vsa.report.stop,
        vsa.report.projected_gradient_relative,
        used,
        best_sea.0,
        best_sea.1,
        rigid.distance_m
    );
    assert!(
        vsa.distance_m > best_sea.0,
        "VSA {} vs SEA {}",
        vsa.distance_m,
        best_sea.0
    );
    assert!(vsa.distance_m > rigid.distance_m);
    assert!(
        used > 0.5 * dmax,
        "the plan uses {used} of the preset range"
    );
    // The rigid arm's plan keeps its joint speed bound.
    for k in 0..=STEPS {
        for j in 0..2 {
            assert!(
                rb.best_x[4 * k + 2 + j].abs() <= arm.motor_speed_max_rad_per_sec * (1.0 + 1e-9)
            );
        }
    }

    let (mut phi_max, mut tau_max): (f64, f64) = (0.0, 0.0);
    for k in 0..=STEPS {
        for j in 0..2 {
            let phi = x[12 * k + j] - x[12 * k + 4 + 4 * j];
            let d = x[12 * k + 6 + 4 * j];
            phi_max = phi_max.max(phi.abs());
            tau_max = tau_max.max(arm.spring.torque_and_stiffness(phi, d).0.abs());
        }
    }
    println!("largest deflection {phi_max:.3} rad, largest spring torque {tau_max:.2} N m");
    // Every embedded constraint holds on the plan, exactly.
    let bound = arm.motor_speed_bound(&p.bandwidths);
    assert!((bound - 8.0).abs() < 1e-12);
    let planned_fastest = assert_embedded_constraints(&arm, &x, STEPS, bound);
    // Open loop on the simulator.
    let (q, d, fastest) = execute(&p, &u);
    let rms = rms_link_error(&x, &q);
    println!(
        "executed: {d:.3} m (planned {:.3}), link RMS {rms:.2e} rad, fastest motor {fastest:.3} rad/s (planned {planned_fastest:.3})",
        vsa.distance_m
    );
    assert!(rms <= 0.02, "link RMS {rms}");
    assert!((d - vsa.distance_m).abs() <= 0.02 * vsa.distance_m.abs());
    assert!(
        fastest <= 8.0 * (1.0 + 1e-9),
        "executed motor speed {fastest}"
    );
}

/// §VII-B, Fig. 4: with a slow stiffness actuator (`α_d = 1.5 s⁻¹`, Fig. 6b's) the VSA's gain
/// over the best fixed preset shrinks and its stiffness profile changes.
#[test]
fn a_slow_stiffness_actuator_shrinks_the_benefit_and_changes_the_profile() {
    let arm = ThrowArm::default();
    let dmax = arm.spring.preset_max_rad;
    let high = arm.bandwidths(Bandwidth::DEFAULT).unwrap();
    let low_bw = Bandwidth::Fixed {
        equilibrium_per_sec: high.equilibrium_per_sec,
        preset_per_sec: 1.5,
    };
    let mut b = Buffers::new(STEPS, 12, 4);
    // The best fixed preset (the SEA does not depend on the preset's bandwidth).
    let sea = b.vsa(
        &problem(Bandwidth::DEFAULT, Variant::Sea { preset_rad: dmax }, STEPS),
        &opts(),
        &[],
        None,
    );
    let warm = b.best_u.clone();
    let mut out = vec![];
    for bw in [Bandwidth::DEFAULT, low_bw] {
        let r = b.vsa(
            &problem(bw, Variant::Vsa, STEPS),
            &opts(),
            &[0.5 * dmax, dmax],
            Some(&warm),
        );
        out.push((r.distance_m, component(&b.best_x, STEPS, 10)));
    }
    let (gain_high, gain_low) = (out[0].0 - sea.distance_m, out[1].0 - sea.distance_m);
    let profile_gap = out[0]
        .1
        .iter()
        .zip(&out[1].1)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "stiff SEA {:.3} m; VSA fast (α_d {:.2}) {:.3} m, slow (1.5) {:.3} m; gains {gain_high:.3} / {gain_low:.3} m; elbow preset profiles differ by up to {profile_gap:.3} rad",
        sea.distance_m, high.preset_per_sec, out[0].0, out[1].0
    );
    for (name, (_, d)) in ["fast", "slow"].iter().zip(&out) {
        let samples: Vec<_> = (0..=10).map(|i| d[i * STEPS / 10]).collect();
        println!("  {name} elbow preset at t = 0, 0.1, …, 1 s: {samples:.3?}");
    }
    assert!(gain_low < gain_high);
    // The fast actuator holds the minimum preset and stiffens just before the release (§VII-C-3);
    // the slow one must start early and ramps up.
    let onset = |d: &[f64]| d.iter().position(|v| *v > 0.05).unwrap() as f64 / STEPS as f64;
    let (fast, slow) = (onset(&out[0].1), onset(&out[1].1));
    println!("  the elbow preset passes 0.05 rad at {fast:.3} s (fast) and {slow:.3} s (slow)");
    assert!(slow < fast - 0.2, "onsets {slow} vs {fast}");
    assert!(profile_gap > 0.1 * dmax);
}

/// The paper's bandwidths (α = 25 s⁻¹ equilibrium, 15 s⁻¹ stiffness) lie far above the bound:
/// a plan may drive the motors at up to 45 rad/s against 8. Without a deflection limit they
/// also drive the qbmove springs to deflections whose exponential stiffness the control period
/// cannot integrate: every plan fails the refinement check (at 5 ms here), and the planner says
/// so instead of returning a throw the plant would not make. With a soft limit of 0.4 rad on
/// the deflections and a 2 ms period the plan is accurate; played on the simulator its motors
/// run faster than 8 rad/s (by how much is printed).
#[test]
fn the_papers_bandwidths_exceed_the_motor_speed() {
    let arm = ThrowArm::default();
    let dmax = arm.spring.preset_max_rad;
    let bw = arm.bandwidths(Bandwidth::PAPER).unwrap();
    let bound = arm.motor_speed_bound(&bw);
    println!("paper α: motor speed bound {bound:.1} rad/s against 8");
    assert!(bound > 5.0 * 8.0);
    let p = problem(Bandwidth::PAPER, Variant::Vsa, STEPS);
    let mut b = Buffers::new(STEPS, 12, 4);
    let mut ws = IlqrWorkspace {
        x: &mut b.x,
        u: &mut b.u,
        gains: &mut b.gains,
        feedforward: &mut b.ff,
        x_trial: &mut b.xt,
        u_trial: &mut b.ut,
    };
    let e = plan_vsa(
        &p,
        &opts(),
        &[dmax],
        None,
        &mut ws,
        &mut b.best_x,
        &mut b.best_u,
        None,
    );
    println!("paper α, no deflection limit, {STEPS} steps: {e:?}");
    assert!(matches!(e, Err(ThrowError::NoAccuratePlan { .. })), "{e:?}");

    let n = 500;
    let mut p = problem(Bandwidth::PAPER, Variant::Vsa, n);
    p.deflection = DeflectionPenalty::new(0.4, DeflectionPenalty::DEFAULT_WEIGHT).unwrap();
    let mut b = Buffers::new(n, 12, 4);
    let r = b.vsa(&p, &opts(), &[0.5 * dmax, dmax], None);
    let planned = assert_embedded_constraints(&arm, &b.best_x, n, bound);
    let phi_max = (0..=n)
        .flat_map(|k| (0..2).map(move |j| (k, j)))
        .map(|(k, j)| (b.best_x[12 * k + j] - b.best_x[12 * k + 4 + 4 * j]).abs())
        .fold(0.0, f64::max);
    let (q, d, fastest) = execute(&p, &b.best_u);
    let rms = rms_link_error(&b.best_x, &q);
    println!(
        "paper α, 0.4 rad deflection limit, {n} steps: planned {:.3} m (refined {:.3}), executed {d:.3} m, link RMS {rms:.1e} rad, largest deflection {phi_max:.3} rad, fastest motor {fastest:.2} rad/s (planned {planned:.2}) against 8",
        r.distance_m, r.refined_distance_m
    );
    assert!(phi_max < 0.41);
    assert!(fastest > 8.0);
    assert!(
        (d - r.distance_m).abs() <= 0.02 * r.distance_m.abs(),
        "{d} vs {}",
        r.distance_m
    );
}

#[test]
fn the_rigid_arms_jacobians_are_exact_and_its_step_is_the_servo() {
    let rigid = ThrowArm::default().rigid(0.005).unwrap();
    assert!((rigid.alpha_per_sec() - 3.7808).abs() < 1e-3);
    let x = SVector::<f64, 4>::new(0.3, -0.2, 1.5, -2.0);
    let u = SVector::<f64, 2>::new(1.0, -2.5);
    let (ma, mb) = jacobian_mismatch(&rigid, 0, &x, &u, 1e-6).unwrap();
    assert!(ma < 1e-8 && mb < 1e-8, "{ma} {mb}");
    // A full-range step reaches, and does not exceed, the motor speed.
    let mut x = SVector::<f64, 4>::new(-rigid.limit_rad(), 0.0, 0.0, 0.0);
    let mut top: f64 = 0.0;
    for _ in 0..2000 {
        x = rigid
            .step(0, &x, &SVector::<f64, 2>::new(rigid.limit_rad(), 0.0))
            .unwrap();
        top = top.max(x[2]);
    }
    assert!((top - 8.0).abs() < 1e-3 && top <= 8.0 + 1e-9, "{top}");
}

#[test]
fn the_effort_terms_gradient_is_exact() {
    let arm = ThrowArm::default();
    let c = arm.vsa_cost(1e-6, 0.3, 0.005).unwrap();
    let mut x = SVector::<f64, 12>::zeros();
    for (i, v) in [0.4, -0.3, 2.0, 1.0, 0.1, 0.5, 0.2, 0.0, -0.2, 0.0, 0.4, 0.0]
        .iter()
        .enumerate()
    {
        x[i] = *v;
    }
    let u = SVector::<f64, 4>::new(0.1, 0.2, 0.3, 0.4);
    let d = c.running_derivatives(0, &x, &u);
    for i in 0..12 {
        let e = 1e-6;
        let mut xp = x;
        let mut xm = x;
        xp[i] += e;
        xm[i] -= e;
        let fd = (c.running(0, &xp, &u) - c.running(0, &xm, &u)) / (2.0 * e);
        assert!(
            (fd - d.l_x[i]).abs() <= 1e-7 * (1.0 + fd.abs()),
            "{i}: {fd} vs {}",
            d.l_x[i]
        );
    }
    // The soft deflection limit: exact gradient and Hessian where it is active.
    let cd = c.with_deflection_limit(DeflectionPenalty::new(0.05, 1e3).unwrap());
    let dd = cd.running_derivatives(0, &x, &u);
    for i in 0..12 {
        let e = 1e-6;
        let mut xp = x;
        let mut xm = x;
        xp[i] += e;
        xm[i] -= e;
        let fd = (cd.running(0, &xp, &u) - cd.running(0, &xm, &u)) / (2.0 * e);
        assert!(
            (fd - dd.l_x[i]).abs() <= 1e-7 * (1.0 + fd.abs()),
            "{i}: {fd} vs {}",
            dd.l_x[i]
        );
        let gp = cd.running_derivatives(0, &xp, &u).l_x;
        let gm = cd.running_derivatives(0, &xm, &u).l_x;
        for j in [0, 1, 4, 8] {
            let fdh = (gp[j] - gm[j]) / (2.0 * e);
            let h = dd.l_xx[(j, i)] - d.l_xx[(j, i)];
            // Only the penalty's part: the effort's is Gauss-Newton.
            let fde = (c.running_derivatives(0, &xp, &u).l_x[j]
                - c.running_derivatives(0, &xm, &u).l_x[j])
                / (2.0 * e);
            assert!(
                ((fdh - fde) - h).abs() <= 1e-5 * (1.0 + h.abs()),
                "{j},{i}: {} vs {h}",
                fdh - fde
            );
        }
    }
    assert!(DeflectionPenalty::new(0.0, 1.0).is_err());
    assert_eq!(
        DeflectionPenalty::new(-1.0, 1.0).unwrap_err().field,
        "deflection_limit_rad"
    );
    // w = 0 is the plain throwing cost.
    let c0 = arm.vsa_cost(1e-6, 0.0, 0.005).unwrap();
    assert_eq!(
        c0.running(0, &x, &u),
        Cost::<12, 4>::running(&c0.throw, 0, &x, &u)
    );
}

#[test]
fn bad_setups_name_the_field() {
    let arm = ThrowArm::default();
    let e = ThrowArm {
        forearm_length_m: -0.1,
        ..arm
    }
    .validate()
    .unwrap_err();
    assert_eq!(e.field, "forearm_length_m");
    let e = arm
        .bandwidths(Bandwidth::Bound {
            preset_speed_share: 1.5,
        })
        .unwrap_err();
    assert_eq!(e.field, "preset_speed_share");
    let e = ThrowArm {
        motor_limit_rad: 0.5,
        ..arm
    }
    .validate()
    .unwrap_err();
    assert_eq!(e.field, "motor_limit_rad");
    assert_eq!(
        arm.vsa_bounds(Variant::Sea { preset_rad: 0.7 })
            .unwrap_err()
            .field,
        "preset_rad"
    );
    let mut p = problem(Bandwidth::DEFAULT, Variant::Vsa, 0);
    let mut b = Buffers::new(10, 12, 4);
    let mut ws = IlqrWorkspace {
        x: &mut b.x,
        u: &mut b.u,
        gains: &mut b.gains,
        feedforward: &mut b.ff,
        x_trial: &mut b.xt,
        u_trial: &mut b.ut,
    };
    let e = plan_vsa(
        &p,
        &opts(),
        &[0.3],
        None,
        &mut ws,
        &mut b.best_x,
        &mut b.best_u,
        None,
    )
    .unwrap_err();
    assert!(matches!(e, ThrowError::Setup(ThrowSetupError::Config(c)) if c.field == "steps"));
    // A horizon longer than the buffers is the solver's typed error, not a panic.
    p.steps = 50;
    let e = plan_vsa(
        &p,
        &opts(),
        &[0.3],
        None,
        &mut ws,
        &mut b.best_x,
        &mut b.best_u,
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, ThrowError::Solver(IlqrError::BufferTooShort { .. })),
        "{e:?}"
    );
}

#[test]
fn the_planners_report_every_iteration() {
    let n = 50;
    let p = problem(Bandwidth::DEFAULT, Variant::Vsa, n);
    let mut b = Buffers::new(n, 4, 2);
    let mut ws = IlqrWorkspace {
        x: &mut b.x,
        u: &mut b.u,
        gains: &mut b.gains,
        feedforward: &mut b.ff,
        x_trial: &mut b.xt,
        u_trial: &mut b.ut,
    };
    let mut iterations = [0usize; 3];
    let mut accepted = [0usize; 3];
    let mut last_cost = [f64::NAN; 3];
    let mut ends = vec![];
    let r = plan_rigid(
        &p,
        &opts(),
        None,
        &mut ws,
        &mut b.best_x,
        &mut b.best_u,
        Some(&mut |e| match e {
            PlanEvent::Iteration {
                start_index,
                progress,
            } => {
                iterations[start_index] += 1;
                accepted[start_index] += usize::from(progress.step > 0.0);
                assert_eq!(progress.iteration, iterations[start_index]);
                last_cost[start_index] = progress.cost;
            }
            PlanEvent::Start { index, report, .. } => ends.push((index, *report)),
        }),
    )
    .unwrap();
    assert_eq!(ends.len(), 3);
    for (i, report) in &ends {
        assert_eq!(accepted[*i], report.iterations);
        assert!(iterations[*i] >= report.iterations);
        if report.iterations > 0 {
            assert_eq!(last_cost[*i], report.cost);
        }
    }
    assert_eq!(
        r.total_iterations,
        ends.iter().map(|(_, r)| r.iterations).sum::<usize>()
    );
}
