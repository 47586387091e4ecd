//! The ILC experiments' chain (issue 12 item 2): its defaults, the in-process plant with what
//! the controller does not model, and the same chain on the virtual bus.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::FRAC_PI_4;

use nalgebra::{SVector, Vector1};
use vsa_core::disturbance::Impact;
use vsa_core::hal::{Actuator, Clock, Interval, JointCommand, JointState};
use vsa_core::model::torque::StateTorque;
use vsa_sim::qbmove::chain::{
    ChainConfig, ILC_COULOMB_NM, ILC_PARALLEL_SPRING_NM_PER_RAD, ILC_SERVO_KAPPA_PER_SEC,
    JointSpring, Orientation,
};
use vsa_sim::{Sim, SimConfig};

#[test]
fn the_ilc_chain_has_the_issues_defaults() {
    for cubes in 1..=3 {
        let c = ChainConfig::ilc(cubes, Orientation::Vertical);
        assert_eq!(c.links.len(), cubes);
        assert_eq!(c.coulomb_nm, ILC_COULOMB_NM);
        assert_eq!(c.damping_nm_s_per_rad, 0.01);
        assert_eq!(c.base_angle_rad, FRAC_PI_4, "upright at q1 = π/4");
        let kappa = vsa_core::model::actuation::SERVO_95_PERCENT_KAPPA_T / c.servo_transition_secs;
        assert!((kappa - ILC_SERVO_KAPPA_PER_SEC).abs() < 1e-9);
        assert_eq!(c.parallel_springs.len(), if cubes == 3 { 3 } else { 0 });
        // 0.6 kg cubes 0.1 m apart, the 0.1 kg bar at the end.
        let total: f64 = c.links.iter().map(|l| l.mass_kg).sum();
        assert!((total - (0.6 * cubes as f64 + 0.1)).abs() < 1e-12);
    }
    let c3 = ChainConfig::ilc(3, Orientation::Vertical);
    assert_eq!(
        c3.parallel_springs[0],
        JointSpring {
            stiffness_nm_per_rad: ILC_PARALLEL_SPRING_NM_PER_RAD,
            rest_rad: FRAC_PI_4
        }
    );
    let h = ChainConfig::ilc(2, Orientation::Horizontal);
    assert_eq!((h.gravity_m_per_s2, h.base_angle_rad), (0.0, 0.0));
    // The virtual bus's chain keeps its own defaults.
    let q = ChainConfig::qbmove_chain(2, Orientation::Vertical);
    assert_eq!((q.coulomb_nm, q.base_angle_rad), (0.0, 0.0));
}

#[test]
fn gravity_changes_sign_across_the_upright_at_a_quarter_turn() {
    let c = ChainConfig::ilc(1, Orientation::Vertical);
    let p = c.plant::<1>(0.0).unwrap();
    let g = |q: f64| p.links.gravity(&Vector1::new(q))[0];
    assert!(g(FRAC_PI_4).abs() < 1e-12);
    // Experiment 2's trajectory q1 ∈ [0, π/2]: gravity pulls down on both sides.
    assert!(g(0.0) > 0.0 && g(2.0 * FRAC_PI_4) < 0.0);
    // m g l of the cube and the bar: 9.81 (0.6·0.05 + 0.1·0.1) cos(π/4).
    assert!((g(0.0) - 9.81 * (0.6 * 0.05 + 0.1 * 0.1) * FRAC_PI_4.cos()).abs() < 1e-12);
}

#[test]
fn the_three_cube_chain_has_its_parallel_spring_and_coulomb_friction() {
    let c = ChainConfig::ilc(3, Orientation::Vertical);
    let p = c.plant::<3>(0.1).unwrap();
    let q = SVector::<f64, 3>::new(0.0, 0.2, -0.2);
    let still = SVector::<f64, 3>::zeros();
    let mut tau = [0.0; 3];
    p.torques.1.add_torque(0.0, &q, &still, &mut tau);
    assert!((tau[0] - 1.5 * FRAC_PI_4).abs() < 1e-12, "{tau:?}");
    assert_eq!((tau[1], tau[2]), (0.0, 0.0));
    // Coulomb friction opposes motion at 0.01 N m once sliding.
    let mut tau = [0.0; 3];
    let moving = SVector::<f64, 3>::new(1.0, -1.0, 1.0);
    p.torques.0.add_torque(0.0, &q, &moving, &mut tau);
    assert!(
        (tau[0] + 0.01).abs() < 1e-4 && (tau[1] - 0.01).abs() < 1e-4,
        "{tau:?}"
    );
    assert!(
        c.plant::<2>(0.0).is_err(),
        "three links are not a 2-joint plant"
    );
    assert!(c.plant::<3>(10.0).is_err(), "preset beyond its range");
    let mut bad = c.clone();
    bad.parallel_springs.pop();
    assert_eq!(bad.validate().unwrap_err().field, "chain.parallel_springs");
}

#[test]
fn the_in_process_chain_holds_near_its_equilibrium_with_quantized_encoders() {
    let c = ChainConfig::ilc(2, Orientation::Vertical);
    let plant = c.plant::<2>(0.2).unwrap();
    let config = SimConfig {
        dt_secs: 1e-3,
        counts_per_turn: Some(vsa_sim::qbmove::chain::ILC_COUNTS_PER_TURN),
        max_deflection_rad: 0.5,
        motor_range_rad: Interval::new(-2.8, 2.8),
    };
    let mut sim: Sim<_, 2> = Sim::new(plant, config, Impact::NONE).unwrap();
    sim.set_enabled(true).unwrap();
    let cmd = [
        JointCommand::EquilibriumPreset {
            equilibrium_rad: FRAC_PI_4,
            preset_rad: 0.2,
        },
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.0,
            preset_rad: 0.2,
        },
    ];
    sim.command(&cmd).unwrap();
    sim.wait_until_ns(40_000_000_000);
    let mut s = [JointState::default(); 2];
    sim.read(&mut s).unwrap();
    let count = std::f64::consts::TAU / 4096.0;
    for st in &s {
        // Quantized to the encoder's grid.
        let k = st.shaft_rad / count;
        assert!((k - k.round()).abs() < 1e-6, "{st:?}");
    }
    // At rest (40 s: the chain is lightly damped) the springs balance gravity, to the Coulomb
    // friction, which can hold a little.
    let arm = c.plant::<2>(0.2).unwrap().links;
    let q = SVector::<f64, 2>::new(s[0].shaft_rad, s[1].shaft_rad);
    let g = arm.gravity(&q);
    use vsa_core::model::spring::Spring as _;
    for i in 0..2 {
        let tau_e = arm.springs[i].torque(
            s[i].deflection_rad(),
            arm.springs[i].input_for_preset(0.2).unwrap(),
        );
        assert!(
            (g[i] + tau_e).abs() < 2.0 * ILC_COULOMB_NM + 2e-3,
            "{i}: G {} vs τ_e {tau_e}",
            g[i]
        );
    }
    // It sags below the commanded equilibrium under its weight.
    assert!(s[0].shaft_rad < FRAC_PI_4 && s[0].shaft_rad > 0.0, "{s:?}");
}
