//! D3.2.2 §2.4.1 reproduced: settling times of the k_min, k_max and switching-law runs.
//!
//! The paper reports 2.06 s (k_min), 2.18 s (k_max), 0.93 s (switching), from the impact, band
//! 0.05 rad, for "an impulsive external torque of 1 N m" that it does not further specify.
//! Two disturbance models are checked (see `vsa::base::disturbance`): an ideal impulse
//! J = 0.0683 N m s and a release from rest at q0 = 1.59 rad. Each settling time must be within
//! 10 % of the paper's; the switching law must settle in less than half the time of the better
//! constant stiffness; and, as a check the models were not fitted to, at doubled inertia the
//! switching law must still beat both constant stiffnesses (the robustness claim, Fig. 6).

use vsa::base::closed_loop::{RunConfig, RunSummary, run_joint};
use vsa::base::control::damping::{AnticipatedDamping, ConstantStiffness, DampingLaw};
use vsa::base::control::{JointController, PerJoint};
use vsa::base::disturbance::Impact;
use vsa::base::model::actuation::Actuation;
use vsa::base::model::joint::{JointParams, JointPlant};

const PAPER: [(&str, f64); 3] = [("kmin", 2.06), ("kmax", 2.18), ("switching", 0.93)];

fn run(
    law: &str,
    impact: Impact,
    inertia_scale: f64,
    stiffness_actuation: Actuation,
    horizon_secs: f64,
) -> RunSummary {
    let mut params = JointParams::PAPER_2_4_1;
    params.inertia_kg_m2 *= inertia_scale;
    let mut plant = JointPlant::at_rest(
        params,
        Actuation::INSTANT,
        stiffness_actuation,
        [0.0],
        [0.3],
    );
    let cfg = RunConfig {
        impact,
        duration_secs: 8.0,
        ..RunConfig::PAPER_2_4_1
    };
    let switching = DampingLaw::new(0.3, 1.0, 0.0).expect("valid law");
    let constant = |k| ConstantStiffness {
        stiffness_nm_per_rad: k,
        equilibrium_rad: 0.0,
    };
    let mut c: Box<dyn JointController> = match law {
        "kmin" => Box::new(constant(0.3)),
        "kmax" => Box::new(constant(1.0)),
        "switching" => Box::new(switching),
        "anticipated" => Box::new(AnticipatedDamping::new(switching, horizon_secs).expect("valid")),
        other => panic!("unknown law {other}"),
    };
    run_joint(&mut plant, PerJoint([c.as_mut()]), &cfg, ()).expect("run")
}

fn settling(law: &str, impact: Impact, inertia_scale: f64) -> f64 {
    run(law, impact, inertia_scale, Actuation::INSTANT, 0.0)
        .settling_time_secs
        .unwrap_or_else(|| panic!("{law} did not settle"))
}

fn check_model(name: &str, impact: Impact, expected: [f64; 3]) {
    let mut got = [0.0; 3];
    for (i, (law, paper)) in PAPER.iter().enumerate() {
        got[i] = settling(law, impact, 1.0);
        let rel = (got[i] - paper).abs() / paper;
        eprintln!(
            "{name} {law}: {:.3} s (paper {paper} s, {:+.1} %)",
            got[i],
            100.0 * (got[i] - paper) / paper
        );
        assert!(
            rel <= 0.10,
            "{name} {law}: {:.4} s is {:.1} % from the paper's {paper} s",
            got[i],
            100.0 * rel
        );
        // And the values the issue derived for this model, to the millisecond band.
        assert!(
            (got[i] - expected[i]).abs() < 0.01,
            "{name} {law}: {:.4} vs {}",
            got[i],
            expected[i]
        );
    }
    let better_constant = got[0].min(got[1]);
    assert!(
        got[2] < 0.5 * better_constant,
        "{name}: switching {:.3} s is not under half of the better constant stiffness {better_constant:.3} s",
        got[2]
    );
}

#[test]
fn impulse_model_reproduces_section_2_4_1() {
    check_model("impulse", Impact::PAPER_IMPULSE, [2.24, 2.07, 0.90]);
}

#[test]
fn release_model_reproduces_section_2_4_1_and_its_order() {
    check_model("release", Impact::PAPER_RELEASE, [2.08, 2.19, 0.90]);
    // Only this model gives the paper's order: k_min settles before k_max.
    assert!(
        settling("kmin", Impact::PAPER_RELEASE, 1.0) < settling("kmax", Impact::PAPER_RELEASE, 1.0)
    );
    // With an impulse k_max settles first (impulse response amplitude ∝ 1/ω).
    assert!(
        settling("kmax", Impact::PAPER_IMPULSE, 1.0) < settling("kmin", Impact::PAPER_IMPULSE, 1.0)
    );
}

#[test]
fn switching_is_robust_to_doubled_inertia() {
    for impact in [Impact::PAPER_IMPULSE, Impact::PAPER_RELEASE] {
        let sw = settling("switching", impact, 2.0);
        let kmin = settling("kmin", impact, 2.0);
        let kmax = settling("kmax", impact, 2.0);
        eprintln!(
            "doubled inertia {:?}: switching {sw:.3}, kmin {kmin:.3}, kmax {kmax:.3}",
            impact.kind
        );
        assert!(
            sw < kmin && sw < kmax,
            "switching {sw} vs kmin {kmin}, kmax {kmax}"
        );
    }
}

#[test]
fn anticipation_recovers_damping_with_slow_stiffness_actuation() {
    // §2.4.2: the qbmove needs ~0.1 s from min to max stiffness. With that actuator, eq. (23)
    // loses much of its advantage; evaluating it τ_a = 0.05 s ahead (the default, half the
    // min-to-max time) wins most of it back.
    let actuators = [
        (
            "servo",
            Actuation::servo_from_transition(0.1).expect("valid"),
        ),
        (
            "rate",
            Actuation::rate_from_transition(0.1, 0.7).expect("valid"),
        ),
    ];
    for (name, act) in actuators {
        for impact in [Impact::PAPER_IMPULSE, Impact::PAPER_RELEASE] {
            let instant = settling("switching", impact, 1.0);
            let plain = run("switching", impact, 1.0, act, 0.0)
                .settling_time_secs
                .expect("settles");
            let ahead = run("anticipated", impact, 1.0, act, 0.05)
                .settling_time_secs
                .expect("settles");
            let kmax = run("kmax", impact, 1.0, act, 0.0)
                .settling_time_secs
                .expect("settles");
            eprintln!(
                "{name} {:?}: instant {instant:.3}, slow {plain:.3}, anticipated {ahead:.3}, kmax {kmax:.3}",
                impact.kind
            );
            assert!(
                plain > instant * 1.2,
                "slow actuation should hurt the plain law"
            );
            assert!(
                ahead < 0.85 * plain,
                "anticipation should help: {ahead} vs {plain}"
            );
            assert!(
                ahead < 0.6 * kmax,
                "and still beat the stiff case: {ahead} vs {kmax}"
            );
        }
    }
}
