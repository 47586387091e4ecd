//! The one plant type against independent computations: the joint against a one-link arm of
//! the same inertia, the cached affine step against plain RK4, a Coulomb-friction hook against
//! the classical Coulomb-damped oscillator, hooks that add nothing against no hook, and energy
//! conservation of an undamped arm.

extern crate std;

use std::println;

use nalgebra::{SVector, Vector1};

use super::affine::Key;
use super::*;
use crate::disturbance::{DisturbanceKind, Impact};
use crate::integrate::rk4_step;
use crate::model::arm::{ArmPlant, Link, PlanarArm};
use crate::model::joint::{JointParams, JointPlant, JointTarget};
use crate::model::links::{LinkInput, LinkState};
use crate::model::spring::{LinearSpring, QbmoveSpring};
use crate::model::torque::{CoulombFriction, ParallelSpring};

fn servo() -> Actuation {
    Actuation::servo_from_transition(0.1).expect("valid")
}

fn target(equilibrium_rad: f64, stiffness_input: f64) -> JointTarget {
    JointTarget {
        equilibrium_rad,
        stiffness_input,
    }
}

/// The largest difference of two plants' link states, relative to their size.
fn link_gap<const N: usize>(a: &LinkState<N>, b: &LinkState<N>) -> f64 {
    let scale = a.q.amax().max(a.qd.amax()).max(1.0);
    (a.q - b.q).amax().max((a.qd - b.qd).amax()) / scale
}

// ---------------------------------------------------------------------------------------------
// The joint is a one-link arm

#[test]
fn a_joint_and_a_one_link_arm_of_the_same_inertia_move_alike() {
    // A massless link with only rotational inertia: the arm's M is that inertia at every q.
    let inertia = 0.00326;
    let link = Link::new(0.0, 0.0, inertia, 0.1).expect("valid link");
    let arm = PlanarArm::new([link], [0.01], [QbmoveSpring::PAPER_EQ_87], 0.0)
        .expect("a link with inertia only is a valid arm");
    for q in [-2.0, 0.0, 0.9] {
        assert_eq!(arm.mass_matrix(&Vector1::new(q))[(0, 0)], inertia);
    }
    let body = JointParams::new(inertia, 0.01, QbmoveSpring::PAPER_EQ_87).expect("valid");
    let mut joint = JointPlant::at_rest(body, servo(), servo(), [0.0], [0.2]);
    let mut one = ArmPlant::at_rest(arm, servo(), servo(), [0.0], [0.2]);
    let impact = Impact {
        at_secs: 0.255,
        joint: 0,
        kind: DisturbanceKind::Impulse { impulse_nms: 0.01 },
    };
    let mut worst = 0.0_f64;
    let mut fastest = 0.0_f64;
    for k in 0..150 {
        let t_end = (k + 1) as f64 * 0.01;
        let t = [target(
            [0.0, 0.3, -0.2][(k / 20) % 3],
            [0.05, 0.5][(k / 15) % 2],
        )];
        joint.advance_to(t_end, 1e-3, &t, &impact);
        one.advance_to(t_end, 1e-3, &t, &impact);
        if k == 60 {
            // An impulse, applied directly: Δq̇ = J/I on both.
            let kick = Impact {
                at_secs: t_end,
                joint: 0,
                kind: DisturbanceKind::Impulse {
                    impulse_nms: -0.004,
                },
            };
            let before = (joint.x.qd[0], one.x.qd[0]);
            joint.apply_jump(&kick);
            one.apply_jump(&kick);
            for dv in [joint.x.qd[0] - before.0, one.x.qd[0] - before.1] {
                assert!((dv - -0.004 / inertia).abs() < 1e-12, "Δq̇ = {dv}");
            }
        }
        if k == 90 {
            // A release, applied directly.
            let release = Impact {
                at_secs: t_end,
                joint: 0,
                kind: DisturbanceKind::Release {
                    deflection_rad: 0.15,
                },
            };
            joint.apply_jump(&release);
            one.apply_jump(&release);
            assert_eq!(joint.x, one.x);
            assert_eq!(joint.x.q[0], joint.equilibrium[0].value + 0.15);
        }
        assert_eq!(joint.t_secs, one.t_secs);
        // The actuators are the same code on the same commands: identical.
        assert_eq!(joint.equilibrium, one.equilibrium);
        assert_eq!(joint.stiffness, one.stiffness);
        let gap = link_gap(&joint.x, &one.x);
        worst = worst.max(gap);
        assert!(
            gap < 1e-12,
            "t = {t_end}: joint {:?} vs arm {:?}",
            joint.x,
            one.x
        );
        let (ej, ea) = (joint.energy_j(), one.energy_j());
        assert!((ej - ea).abs() <= 1e-12 * ej.max(1e-3), "{ej} vs {ea}");
        let (sj, sa) = (joint.joint_state(0, 7), one.joint_state(0, 7));
        assert!((sj.stiffness_nm_per_rad - sa.stiffness_nm_per_rad).abs() < 1e-10);
        fastest = fastest.max(joint.x.qd[0].abs());
    }
    // The impulse (Δq̇ = J/I ≈ 3 rad/s) happened, on both.
    assert!(fastest > 2.5, "{fastest}");
    println!("joint vs one-link arm (qbmove, servo, impulse): worst relative gap {worst:e}");

    // The §2.4.1 joint (cached affine path) and the §2.4.1 link (generic path), released.
    let arm = PlanarArm::new(
        [Link::PAPER_2_4_1],
        [0.01],
        [LinearSpring::PAPER_2_4_1],
        0.0,
    )
    .expect("valid");
    let mut joint = JointPlant::paper_2_4_1();
    let mut one = ArmPlant::at_rest(arm, Actuation::INSTANT, Actuation::INSTANT, [0.0], [0.3]);
    let mut worst = 0.0_f64;
    for k in 0..200 {
        let t_end = (k + 1) as f64 * 0.01;
        let t = [target(0.0, [0.3, 1.0][(k / 25) % 2])];
        joint.advance_to(t_end, 1e-3, &t, &Impact::PAPER_RELEASE);
        one.advance_to(t_end, 1e-3, &t, &Impact::PAPER_RELEASE);
        let gap = link_gap(&joint.x, &one.x);
        worst = worst.max(gap);
        assert!(
            gap < 1e-12,
            "t = {t_end}: joint {:?} vs arm {:?}",
            joint.x,
            one.x
        );
    }
    assert!(joint.affine.is_some() && one.affine.is_none());
    println!("§2.4.1 joint vs §2.4.1 one-link arm (linear, release): worst relative gap {worst:e}");
}

// ---------------------------------------------------------------------------------------------
// The cached affine step is RK4

#[test]
fn the_cached_affine_step_is_plain_rk4_across_switches() {
    let body = JointParams::PAPER_2_4_1;
    let mut fast = JointPlant::paper_2_4_1();
    fast.x.qd[0] = 4.0;
    // The same plant stepped by `step_located` with a mode that never changes: plain RK4 over
    // the same stages, never the affine map.
    let mut plain = fast;
    // And the joint's own `Dynamics` (the textbook right-hand side) under plain RK4.
    let mut x = fast.x;
    let mut worst = [0.0_f64; 2];
    let mut builds = 0;
    let mut last_key = None;
    for k in 0..3000 {
        let h = [1e-3, 5e-4][(k / 400) % 2];
        let r = [0.0, 0.2, -0.1][(k / 170) % 3];
        let s = [0.3, 1.0, 0.55][(k / 60) % 3];
        let tau = [0.0, 0.02][(k / 250) % 2];
        let t = [target(r, s)];
        fast.step(h, &t, [tau]);
        let (taken, event) = plain.step_located(h, &t, [tau], |_| ());
        assert!(taken == h && !event);
        let i = LinkInput {
            equilibrium_rad: [r],
            stiffness_input: [s],
            external_torque_nm: [tau],
        };
        x = rk4_step(&body, 0.0, &x, h, &[i, i, i]);
        // The map in use is the one for these inputs: rebuilt at each switch.
        let key = Key::new(
            h,
            &StageInput {
                r: [r],
                c: [s],
                tau: [tau],
            },
        );
        let map = fast.affine.expect("the affine path");
        assert_eq!(map.key, key, "step {k}");
        if last_key != Some(key) {
            builds += 1;
            last_key = Some(key);
        }
        let (g_plain, g_rk4) = (link_gap(&fast.x, &plain.x), link_gap(&fast.x, &x));
        worst = [worst[0].max(g_plain), worst[1].max(g_rk4)];
        assert!(
            g_plain < 1e-12 && g_rk4 < 1e-12,
            "step {k}: affine {:?}, plain {:?}, textbook RK4 {x:?}",
            fast.x,
            plain.x
        );
    }
    assert!(plain.affine.is_none());
    assert!(builds > 50, "{builds}");
    println!(
        "affine vs plain RK4 over {builds} maps: worst relative gap {:e} (same stages), {:e} \
         (textbook right-hand side)",
        worst[0], worst[1]
    );
}

#[test]
fn a_servo_joint_is_plain_rk4_on_the_servos_samples() {
    // Servo actuation: the inputs move within a step (the generic path) until the servo has
    // converged to the last bit (then the affine path); both against plain RK4 on the joint's
    // `Dynamics` with the servo's closed-form samples at RK4's instants.
    let body = JointParams::PAPER_2_4_1;
    let mut plant = JointPlant::at_rest(body, servo(), servo(), [0.0], [0.3]);
    let (mut eq, mut st) = (plant.equilibrium[0], plant.stiffness[0]);
    let mut x = plant.x;
    let mut affine_steps = 0;
    let mut worst = 0.0_f64;
    let h = 1e-3;
    for k in 0..4000 {
        let (r, s) = ([0.0, 0.4][(k / 1500) % 2], [0.3, 1.0][(k / 1100) % 2]);
        plant.step(h, &[target(r, s)], [0.0]);
        let re = eq.advance(&servo(), r, h);
        let se = st.advance(&servo(), s, h);
        let i = |j: usize| LinkInput {
            equilibrium_rad: [re[j]],
            stiffness_input: [se[j]],
            external_torque_nm: [0.0],
        };
        x = rk4_step(&body, 0.0, &x, h, &[i(0), i(1), i(2)]);
        if re[0] == re[2] && se[0] == se[2] {
            affine_steps += 1;
        }
        let gap = link_gap(&plant.x, &x);
        worst = worst.max(gap);
        assert!(gap < 1e-12, "step {k}: {:?} vs {x:?}", plant.x);
    }
    assert!(affine_steps > 500 && affine_steps < 3500, "{affine_steps}");
    println!("servo joint vs plain RK4: worst relative gap {worst:e} ({affine_steps} held steps)");
}

// ---------------------------------------------------------------------------------------------
// Torque hooks inside the step

#[test]
fn coulomb_friction_damps_the_amplitude_by_4f_over_k_per_period_and_sticks_in_the_dead_band() {
    // I q̈ = −k q − F sign(q̇): each half period is a free oscillation about ±F/k, so the
    // amplitude falls by 2F/k per half period (4F/k per period) at the undamped period
    // 2π√(I/k), until a turning point lies within |q| ≤ F/k, where the spring cannot overcome
    // the friction.
    let (inertia, k, f) = (0.00326, 1.0, 0.02);
    let body = JointParams::new(inertia, 0.0, LinearSpring::PAPER_2_4_1).expect("valid");
    let friction = CoulombFriction::new([f], 1e-3).expect("valid");
    let mut plant = JointPlant::at_rest(body, Actuation::INSTANT, Actuation::INSTANT, [0.0], [k])
        .with_torques(friction);
    plant.x.q[0] = 0.51;
    let h = 1e-4;
    let t = [target(0.0, k)];
    let mut turns: std::vec::Vec<(f64, f64)> = std::vec::Vec::new();
    let mut energy = plant.energy_j();
    for _ in 0..40_000 {
        let (q0, v0) = (plant.x.q[0], plant.x.qd[0]);
        plant.step(h, &t, [0.0]);
        let v1 = plant.x.qd[0];
        // Friction only dissipates.
        let e = plant.energy_j();
        assert!(e <= energy + 1e-15, "{e} > {energy}");
        energy = e;
        // A turning point: q̇ changes sign (the final creep keeps its sign).
        if v0 != 0.0 && v0.signum() != v1.signum() {
            // Interpolate the turning point in time and take q there (q is flat at it).
            let frac = v0 / (v0 - v1);
            turns.push((plant.t_secs - h + frac * h, q0 + frac * (plant.x.q[0] - q0)));
        }
    }
    let decrement = 2.0 * f / k;
    let period = 2.0 * core::f64::consts::PI * libm::sqrt(inertia / k);
    // 0.51 → −0.47 → 0.43 … → 0.03: twelve half periods, then a last one about F/k to 0.01.
    assert_eq!(turns.len(), 12, "{turns:?}");
    for w in turns.windows(3) {
        let ((t0, a0), (_, a1), (t2, a2)) = (w[0], w[1], w[2]);
        if a2.abs() <= f / k {
            break;
        }
        assert!(a0.signum() == -a1.signum() && a0.signum() == a2.signum());
        let per_period = a0.abs() - a2.abs();
        assert!(
            (per_period - 2.0 * decrement).abs() < 5e-3 * 2.0 * decrement,
            "amplitude {a0} → {a2}: {per_period} per period, 4F/k = {}",
            2.0 * decrement
        );
        assert!(
            ((t2 - t0) - period).abs() < 1e-3 * period,
            "period {} vs {period}",
            t2 - t0
        );
    }
    for w in turns.windows(2) {
        let (a0, a1) = (w[0].1.abs(), w[1].1.abs());
        if a1 > f / k {
            assert!(
                (a0 - a1 - decrement).abs() < 5e-3 * decrement,
                "{a0} → {a1}"
            );
        }
    }
    // 0.51 − 12·2F/k = 0.03: the last turning point; from there a last swing about +F/k
    // ends at 2F/k − 0.03 = 0.01, inside the dead band, where it sticks (creeping towards 0 at
    // v_s·atanh(k|q|/F) ≤ 5.5e-4 rad/s).
    let (_, last) = turns[turns.len() - 1];
    assert!((last - 0.03).abs() < 1e-3, "last turning point {last}");
    let q_end = plant.x.q[0];
    assert!(q_end > 0.0 && q_end <= 0.0101, "q = {q_end}");
    assert!(plant.x.qd[0].abs() < 6e-4, "q̇ = {}", plant.x.qd[0]);
    println!(
        "Coulomb-damped joint: {} turning points {:?}, q_end = {q_end:e}",
        turns.len(),
        turns.iter().map(|t| t.1).collect::<std::vec::Vec<_>>()
    );
}

#[test]
fn hooks_that_add_nothing_leave_the_trajectory_alone() {
    let zero_spring = ParallelSpring::new([0.0], [0.3]).expect("valid");
    let zero_friction = CoulombFriction::new([0.0], 0.01).expect("valid");
    let t = |k: usize| {
        [target(
            [0.1, -0.2][(k / 300) % 2],
            [0.05, 0.5][(k / 170) % 2],
        )]
    };
    // A qbmove joint (plain RK4 path with or without hook): bit for bit.
    let body = JointParams::new(0.00326, 0.01, QbmoveSpring::PAPER_EQ_87).expect("valid");
    let mut bare = JointPlant::at_rest(body, servo(), servo(), [0.0], [0.2]);
    bare.x.qd[0] = 2.0;
    let mut with_zero = bare.with_torques((zero_spring, zero_friction));
    for k in 0..2000 {
        bare.step(1e-3, &t(k), [0.0]);
        with_zero.step(1e-3, &t(k), [0.0]);
        assert_eq!(bare.x, with_zero.x, "step {k}");
    }
    // The 2-link servo arm: bit for bit.
    let arm = PlanarArm::new(
        [Link::QBMOVE_CUBE, Link::rod(0.3, 0.2)],
        [0.01, 0.01],
        [QbmoveSpring::PAPER_EQ_87; 2],
        9.81,
    )
    .expect("valid");
    let mut bare = ArmPlant::at_rest(arm, servo(), servo(), [0.2, -0.3], [0.1, 0.4]);
    let mut with_zero =
        bare.with_torques(ParallelSpring::new([0.0; 2], [1.0, -1.0]).expect("valid"));
    let t2 = |k: usize| {
        let u = [0.05, 0.5][(k / 170) % 2];
        [target(0.3, u), target(-0.2, 0.55 - u)]
    };
    for k in 0..2000 {
        bare.step(1e-3, &t2(k), [0.0, 0.01]);
        with_zero.step(1e-3, &t2(k), [0.0, 0.01]);
        assert_eq!(bare.x, with_zero.x, "step {k}");
    }
    // The linear joint: the bare plant takes the affine path, the hooked one plain RK4 (a hook
    // is never affine-cached): equal to rounding.
    let mut bare = JointPlant::paper_2_4_1();
    bare.x.q[0] = 0.5;
    let mut with_zero = bare.with_torques(zero_spring);
    for k in 0..2000 {
        let t = [target(0.0, [0.3, 1.0][(k / 170) % 2])];
        bare.step(1e-3, &t, [0.0]);
        with_zero.step(1e-3, &t, [0.0]);
        assert!(link_gap(&bare.x, &with_zero.x) < 1e-12, "step {k}");
    }
    assert!(bare.affine.is_some() && with_zero.affine.is_none());
}

#[test]
fn a_parallel_spring_acts_at_every_rk4_stage() {
    // −k₁q − k_p q ≡ −(k₁ + k_p) q with r = q₀ = 0: the hooked plant (plain RK4, the hook at
    // each stage) equals the plant with the stiffer spring (affine path) to rounding. A hook
    // held over the step would be off by O(h) globally.
    let body = JointParams::PAPER_2_4_1;
    let mut stiffer = JointPlant::paper_2_4_1();
    stiffer.x.q[0] = 0.5;
    let mut hooked = stiffer.with_torques(ParallelSpring::new([0.3], [0.0]).expect("valid"));
    assert_eq!(body.spring.k_min_nm_per_rad, 0.3);
    let mut worst = 0.0_f64;
    for k in 0..3000 {
        let k1 = [0.4, 0.7][(k / 250) % 2];
        hooked.step(1e-3, &[target(0.0, k1)], [0.0]);
        stiffer.step(1e-3, &[target(0.0, k1 + 0.3)], [0.0]);
        let gap = link_gap(&hooked.x, &stiffer.x);
        worst = worst.max(gap);
        assert!(gap < 1e-12, "step {k}: {:?} vs {:?}", hooked.x, stiffer.x);
    }
    println!("parallel spring vs stiffer spring: worst relative gap {worst:e}");
}

// ---------------------------------------------------------------------------------------------
// Energy

#[test]
fn an_undamped_arm_conserves_energy() {
    // Hook-free, undamped, held inputs: the generic path conserves T + U_g + U_spring (RK4's
    // drift at ω h ≲ 0.01 is far below the bound).
    let arm = PlanarArm::new(
        [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
        [0.0; 2],
        [QbmoveSpring::PAPER_EQ_87; 2],
        9.81,
    )
    .expect("valid");
    let mut plant = ArmPlant::at_rest(arm, servo(), servo(), [0.1, -0.2], [0.1, 0.3]);
    plant.x.q = SVector::<f64, 2>::new(0.5, -0.8);
    plant.x.qd = SVector::<f64, 2>::new(0.0, 2.0);
    let targets = plant.current_targets();
    let e0 = plant.energy_j();
    let mut worst = 0.0_f64;
    for _ in 0..50_000 {
        plant.step(1e-4, &targets, [0.0; 2]);
        worst = worst.max((plant.energy_j() - e0).abs());
    }
    assert!((plant.t_secs - 5.0).abs() < 1e-9);
    // The servos held still (at rest at their commands): no work done on the springs.
    assert_eq!(plant.current_targets(), targets);
    assert!(worst < 1e-8 * e0.abs().max(1.0), "drift {worst:e} of {e0}");
    // It moved: kinetic and potential energy traded.
    assert!(plant.links.kinetic_energy(&plant.x) > 1e-3 * e0.abs());
    println!("undamped 2-link qbmove arm: energy {e0} J, worst drift {worst:e} J over 5 s");

    let arm = PlanarArm::new(
        [
            Link::QBMOVE_CUBE,
            Link::rod(0.3, 0.2),
            Link::point_mass(0.1, 0.15),
        ],
        [0.0; 3],
        [LinearSpring::PAPER_2_4_1; 3],
        9.81,
    )
    .expect("valid");
    let mut plant = ArmPlant::at_rest(
        arm,
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.0; 3],
        [1.0, 0.6, 0.3],
    );
    plant.x.q = SVector::<f64, 3>::new(0.5, -0.8, 1.0);
    plant.x.qd = SVector::<f64, 3>::new(1.0, -2.0, 3.0);
    let targets = plant.current_targets();
    let e0 = plant.energy_j();
    let mut worst = 0.0_f64;
    for _ in 0..50_000 {
        plant.step(1e-4, &targets, [0.0; 3]);
        worst = worst.max((plant.energy_j() - e0).abs());
    }
    assert!(worst < 1e-8 * e0.abs().max(1.0), "drift {worst:e} of {e0}");
    println!("undamped 3-link linear arm: energy {e0} J, worst drift {worst:e} J over 5 s");
}
