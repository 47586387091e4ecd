//! Issue 13 item 4: the two-link pick and place of D3.2.2 §3.4.2 (Table 2), point masses in a
//! horizontal plane: the optimal SEA springs for J₁, the saving against the rigid actuator,
//! and the optimum checked against the effort measured on the simulated SEA.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use vsa_cli::experiments::energy::{ActuationKind, TwoLinkCase, analyze, simulate};
use vsa_core::control::energy::optimal::Cost;

#[test]
fn the_two_link_optimum_saves_what_the_issue_expects_and_the_simulation_agrees() {
    let case = TwoLinkCase::default();
    let a = analyze(&case, ActuationKind::Sea, Cost::SquaredPower).unwrap();
    let k = [
        a.joints[0].optimal_stiffness_nm_per_rad,
        a.joints[1].optimal_stiffness_nm_per_rad,
    ];
    println!(
        "K̂ = {k:?}, saving {:.1} %, {a:?}",
        100.0 * a.saving_vs_rigid
    );
    // The issue's own derivation for this model: about K̂ = (0.67, 0.035) N m/rad, 58 %.
    assert!((k[0] - 0.67).abs() < 0.05 * 0.67, "{k:?}");
    assert!((k[1] - 0.035).abs() < 0.1 * 0.035, "{k:?}");
    assert!(
        (a.saving_vs_rigid - 0.58).abs() < 0.03,
        "{}",
        a.saving_vs_rigid
    );
    // The simulated SEA with K̂ measures the computed J₁ (within 5 %), and scaling either
    // spring by ±30 % costs more (the brute-force check of the optimum).
    let at = simulate(&case, ActuationKind::Sea, k, [0.0; 2]).unwrap();
    for j in 0..2 {
        let computed = a.joints[j].cost_at_optimum;
        assert!(
            (at.j1[j] - computed).abs() <= 0.05 * computed,
            "joint {j}: measured {} vs computed {computed}",
            at.j1[j]
        );
    }
    for j in 0..2 {
        for s in [0.7, 1.3] {
            let mut kk = k;
            kk[j] *= s;
            let e = simulate(&case, ActuationKind::Sea, kk, [0.0; 2]).unwrap();
            assert!(
                e.j1[j] > at.j1[j],
                "joint {j} ×{s}: {} ≤ {}",
                e.j1[j],
                at.j1[j]
            );
        }
    }
    // The RMS current of eq. (64) with 18.4 mN m/A.
    assert!(at.rms_current_a.iter().all(|i| i.is_finite() && *i > 0.0));
}

/// The public pieces of `vsa energy` (`run::Cycle`, `run::linear_optimum`, `run::point_mass_arm`,
/// `run::cost_of`; the Python binding `vsa.energy_optimum` and `vsa.energy_cost_map` use them)
/// give exactly what `analyze` gives, and the coefficients give the optimum's cost.
#[test]
fn the_public_cycle_and_linear_optimum_are_analyze() {
    use vsa_cli::experiments::energy::IndexKind;
    use vsa_cli::experiments::energy::run::{Cycle, cost_of, linear_optimum, point_mass_arm};
    let case = TwoLinkCase::default();
    let arm = point_mass_arm(case.mass_kg, case.length_m, [0.0; 2], case.gravity_m_per_s2).unwrap();
    let c = Cycle::sample(&arm, &case.trajectories().unwrap()).unwrap();
    assert!((c.period_secs - std::f64::consts::TAU / 4.5).abs() < 1e-12);
    for actuation in [ActuationKind::Sea, ActuationKind::Pea] {
        for index in [IndexKind::J1, IndexKind::J2] {
            let cost = cost_of(index);
            let a = analyze(&case, actuation, cost).unwrap();
            for j in 0..2 {
                let (answer, (sea, pea)) = linear_optimum(
                    &c,
                    j,
                    case.motor_inertia_kg_m2[j],
                    actuation,
                    cost,
                    case.stiffness_range_nm_per_rad,
                )
                .unwrap();
                assert_eq!(answer, a.joints[j]);
                let k = answer.optimal_stiffness_nm_per_rad;
                let at = match (actuation, cost) {
                    (ActuationKind::Sea, Cost::SquaredPower) => sea.j1(k),
                    (ActuationKind::Sea, Cost::SquaredTorque) => sea.j2(k),
                    (ActuationKind::Pea, Cost::SquaredPower) => {
                        pea.j1(k, answer.optimal_preload_rad.unwrap())
                    }
                    (ActuationKind::Pea, Cost::SquaredTorque) => {
                        pea.j2(k, answer.optimal_preload_rad.unwrap())
                    }
                };
                assert_eq!(at, answer.cost_at_optimum);
                let b = c.preload_bounds(j).unwrap();
                let q = c.joint(j).q_rad;
                let lo = q.iter().cloned().fold(f64::INFINITY, f64::min);
                assert_eq!(b.q_e_min_rad, lo - 3.0);
            }
        }
    }
}
