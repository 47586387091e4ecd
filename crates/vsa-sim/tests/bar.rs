//! The bar of Experiment 3 (D3.2.2 §4.7.3): the tip's kinematics, the contact through the core's
//! torque hook, friction that holds, and the coupling's energy balance.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::SVector;
use vsa_core::device::Plant;
use vsa_core::disturbance::Impact;
use vsa_core::model::joint::JointTarget;
use vsa_core::model::torque::StateTorque;
use vsa_sim::bar::{BarConfig, BarContact};
use vsa_sim::qbmove::chain::{ChainConfig, Orientation};

fn contact(position: [f64; 2]) -> BarContact<2> {
    BarContact::new(BarConfig::default(), [0.1, 0.1], 0.3, position).unwrap()
}

#[test]
fn the_tip_and_its_jacobian() {
    let c = contact([1.0, 1.0]);
    let q = SVector::<f64, 2>::new(0.4, -0.7);
    let (p, j) = c.tip(&q);
    let (a, b): (f64, f64) = (0.3 + 0.4, 0.3 + 0.4 - 0.7);
    assert!((p[0] - 0.1 * (a.cos() + f64::cos(b))).abs() < 1e-15);
    assert!((p[1] - 0.1 * (a.sin() + f64::sin(b))).abs() < 1e-15);
    for k in 0..2 {
        let mut e = SVector::<f64, 2>::zeros();
        e[k] = 1e-7;
        let (pp, _) = c.tip(&(q + e));
        let (pm, _) = c.tip(&(q - e));
        for x in 0..2 {
            assert!(((pp[x] - pm[x]) / 2e-7 - j[k][x]).abs() < 1e-8, "{k} {x}");
        }
    }
}

#[test]
fn the_contact_pushes_along_the_normal_and_the_arm_feels_the_reaction() {
    let q = SVector::<f64, 2>::new(0.2, 0.1);
    let probe = contact([0.0, 0.0]);
    let (p, jac) = probe.tip(&q);
    // The bar 0.015 m from the tip along +x: 5 mm of penetration.
    let c = contact([p[0] + 0.015, p[1]]);
    let still = SVector::<f64, 2>::zeros();
    let f = c.force_on_bar_n(&q, &still);
    assert!(
        (f[0] - 2000.0 * 0.005).abs() < 1e-9 && f[1].abs() < 1e-9,
        "{f:?}"
    );
    let mut tau = [0.0; 2];
    c.add_torque(0.0, &q, &still, &mut tau);
    for k in 0..2 {
        assert!((tau[k] + jac[k][0] * f[0]).abs() < 1e-12, "τ = Jᵀ(−F)");
    }
    // Moving into the bar adds damping; moving away first lowers the push, never pulls.
    let into = c.force_on_bar_n(&q, &SVector::<f64, 2>::new(0.0, 0.0));
    let away = c.force_on_bar_n(&q, &SVector::<f64, 2>::new(0.5, 0.0));
    assert!(away[0] >= 0.0 && away[0] < into[0], "{away:?}");
    let far = contact([p[0] + 0.05, p[1]]);
    assert_eq!(far.force_on_bar_n(&q, &still), [0.0; 2]);
    // The hook's Jacobian is its own torque's slope.
    let mut dq = nalgebra::SMatrix::<f64, 2, 2>::zeros();
    let mut dqd = nalgebra::SMatrix::<f64, 2, 2>::zeros();
    c.add_jacobian(0.0, &q, &still, &mut dq, &mut dqd);
    let mut tp = [0.0; 2];
    let mut qp = q;
    qp[1] += 1e-6;
    c.add_torque(0.0, &qp, &still, &mut tp);
    assert!(((tp[0] - tau[0]) / 1e-6 - dq[(0, 1)]).abs() < 1e-2 * dq[(0, 1)].abs().max(1.0));
    assert!(
        BarContact::<2>::new(
            BarConfig {
                mass_kg: 0.0,
                ..BarConfig::default()
            },
            [0.1; 2],
            0.0,
            [0.0; 2]
        )
        .is_err()
    );
}

#[test]
fn friction_holds_a_bar_pushed_below_its_coulomb_force() {
    let mut chain = ChainConfig::ilc(2, Orientation::Horizontal);
    chain.coulomb_nm = 0.0;
    // The tip at (0.2, 0) with q = 0, base angle 0; the bar 0.0198 m away: 0.2 mm of
    // penetration, a push of 0.4 N against 1 N of friction.
    let mut p = chain
        .plant_with_bar::<2>(0.1, BarConfig::default(), [0.2198, 0.0])
        .unwrap();
    let u = p.plant.stiffness[0].value;
    let hold = [JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: u,
    }; 2];
    p.advance_to(1.0, 0.5e-3, &hold, &Impact::NONE);
    let b = p.bar();
    assert_eq!(b.velocity_m_per_s, [0.0; 2], "{b:?}");
    assert!((b.position_m[0] - 0.2198).abs() < 1e-12, "{b:?}");
}

#[test]
fn the_contact_neither_makes_nor_destroys_energy() {
    // Elastic contact, no friction anywhere, the motors holding still: the arm, sent
    // swinging, hits the bar; afterwards the arm's energy plus the bar's kinetic energy is
    // what the arm had.
    let bar = BarConfig {
        coulomb_n: 0.0,
        contact_damping_n_s_per_m: 0.0,
        ..BarConfig::default()
    };
    let mut chain = ChainConfig::ilc(2, Orientation::Horizontal);
    chain.coulomb_nm = 0.0;
    chain.damping_nm_s_per_rad = 0.0;
    // The bar on the tip's circle (radius 0.2 m with q2 = 0) at 0.3 rad.
    let mut p = chain
        .plant_with_bar::<2>(0.44, bar, [0.2 * 0.3f64.cos(), 0.2 * 0.3f64.sin()])
        .unwrap();
    p.plant.x.qd[0] = 3.0;
    let e0 = p.plant.energy_j();
    let u = p.plant.stiffness[0].value;
    let hold = [JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: u,
    }; 2];
    let mut touched = false;
    for k in 1..=400 {
        p.advance_to(k as f64 * 1e-3, 0.5e-3, &hold, &Impact::NONE);
        touched |= p.force_on_bar_n() != [0.0; 2];
    }
    assert!(touched, "the tip reached the bar");
    assert_eq!(p.force_on_bar_n(), [0.0; 2], "contact over by 0.4 s");
    let b = p.bar();
    let speed = (b.velocity_m_per_s[0].powi(2) + b.velocity_m_per_s[1].powi(2)).sqrt();
    assert!(speed > 0.1, "the bar was hit: {b:?}");
    let e_bar = 0.5 * bar.mass_kg * speed * speed;
    let e_arm = p.plant.energy_j();
    assert!(
        ((e_arm + e_bar) - e0).abs() < 0.02 * e_bar,
        "arm {e_arm} + bar {e_bar} vs {e0}"
    );
    // With the contact's damping, energy is lost (never gained).
    let mut lossy = chain
        .plant_with_bar::<2>(
            0.44,
            BarConfig {
                coulomb_n: 0.0,
                ..BarConfig::default()
            },
            [0.2 * 0.3f64.cos(), 0.2 * 0.3f64.sin()],
        )
        .unwrap();
    lossy.plant.x.qd[0] = 3.0;
    lossy.advance_to(0.4, 0.5e-3, &hold, &Impact::NONE);
    let b = lossy.bar();
    let e_bar = 0.5 * bar.mass_kg * (b.velocity_m_per_s[0].powi(2) + b.velocity_m_per_s[1].powi(2));
    assert!(lossy.plant.energy_j() + e_bar < e0, "damping dissipates");
}
