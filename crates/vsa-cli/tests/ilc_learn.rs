//! The learning loop of D3.2.2 §4 on the simulated chains (issue 12 items 3-4): the chain has
//! what the controller does not model (servo motors of 40 rad/s, Coulomb friction, encoder
//! quantization at 4096 counts per turn, gravity the controller's model leaves out).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::atomic::AtomicBool;

use vsa_cli::experiments::ilc::learn::{
    JointPlan, LearnSettings, TrialSummary, constant_disturbances, learn,
};
use vsa_cli::experiments::ilc::spec::{Experiment, experiment_1_preset_rad};
use vsa_core::control::ilc::DecentralizedJoint;
use vsa_core::disturbance::Impact;
use vsa_core::hal::Interval;
use vsa_sim::qbmove::chain::{
    ChainConfig, ChainSimPlant, ILC_COUNTS_PER_TURN, Orientation, settle,
};
use vsa_sim::{Sim, SimConfig};

const PERIOD_NS: u64 = 5_000_000;

/// The chain at rest under its own weight, holding its equilibria at `hold` (5 s to settle).
fn sim<const N: usize>(
    chain: &ChainConfig,
    preset: f64,
    hold: [f64; N],
) -> Sim<ChainSimPlant<N>, N> {
    let config = SimConfig {
        dt_secs: 1e-3,
        counts_per_turn: Some(ILC_COUNTS_PER_TURN),
        max_deflection_rad: 1.0,
        motor_range_rad: Interval::new(-2.8, 2.8),
    };
    let mut plant = chain.plant_at::<N>(preset, hold).unwrap();
    settle(&mut plant, hold, 5.0, 1e-3);
    Sim::new(plant, config, Impact::NONE).unwrap()
}

/// The inertia joint `j` sees with the links beyond it straight (the controller's model; the
/// plant's is configuration-dependent), scaled by `scale`.
fn model_inertia(chain: &ChainConfig, j: usize, scale: f64) -> f64 {
    let mut i = 0.0;
    let mut base = 0.0;
    for l in &chain.links[j..] {
        let r = base + l.com_m;
        i += l.inertia_kg_m2 + l.mass_kg * r * r;
        base += l.length_m;
    }
    i * scale
}

fn settings(e: Experiment, filter: Option<f64>) -> LearnSettings {
    LearnSettings {
        period_ns: PERIOD_NS,
        r_weight: e.input_weight(),
        q_weight: e.state_weight(),
        epsilon: 0.9,
        q_filter_hz: filter,
    }
}

fn samples(e: Experiment) -> usize {
    (e.final_time_secs() * 1e9 / PERIOD_NS as f64).round() as usize + 1
}

fn run<const N: usize>(
    chain: &ChainConfig,
    e: Experiment,
    preset: impl Fn(usize, f64) -> f64,
    filter: Option<f64>,
    inertia_scale: f64,
    iterations: usize,
) -> Vec<TrialSummary> {
    let s = settings(e, filter);
    let start: [f64; N] = core::array::from_fn(|j| e.desired(j, 0.0).0);
    let mut device = sim::<N>(chain, preset(0, 0.0), start);
    let inertia: [f64; N] = core::array::from_fn(|j| model_inertia(chain, j, inertia_scale));
    let presets: [f64; N] = core::array::from_fn(|j| preset(j, 0.0));
    let delta = constant_disturbances(
        &mut device,
        &chain.spring,
        &inertia,
        &start,
        &presets,
        5_000_000_000,
    )
    .unwrap();
    let plans: [JointPlan; N] = core::array::from_fn(|j| {
        let model = DecentralizedJoint::new(
            inertia[j],
            chain.damping_nm_s_per_rad,
            chain.spring,
            delta[j],
        )
        .unwrap();
        JointPlan::new(
            j,
            model,
            |t| e.desired(j, t),
            |t| preset(j, t),
            samples(e),
            &s,
        )
        .unwrap()
    });
    // The trials start at rest holding the nominal feed-forward's first sample.
    let r0: [f64; N] = core::array::from_fn(|j| plans[j].r0_rad[0]);
    let mut device = sim::<N>(chain, preset(0, 0.0), r0);
    learn(
        &mut device,
        &plans,
        &s,
        iterations,
        &AtomicBool::new(false),
        |_| Ok::<(), ()>(()),
    )
    .unwrap()
}

fn errors(recs: &[TrialSummary]) -> Vec<f64> {
    recs.iter()
        .map(|r| r.error_rad.unwrap_or(f64::INFINITY))
        .collect()
}

/// Never above twice the best so far.
fn never_diverges(e: &[f64]) -> bool {
    let mut best = f64::INFINITY;
    e.iter().all(|&x| {
        best = best.min(x);
        x <= 2.0 * best
    })
}

#[test]
fn experiment_2_learns_past_the_papers_95_percent_with_the_q_filter() {
    let chain = ChainConfig::ilc(1, Orientation::Vertical);
    let recs = run::<1>(&chain, Experiment::Two, |_, _| 0.0, Some(1.0), 1.0, 15);
    let e = errors(&recs);
    assert!(recs.iter().all(TrialSummary::completed));
    let reduction = 1.0 - e[e.len() - 1] / e[0];
    assert!(reduction > 0.95, "{e:?}");
    assert!(never_diverges(&e), "{e:?}");
    // The feed-forward takes over from the feedback (Fig. 34b).
    let ratio = |i: usize| recs[i].feedforward_ratio.unwrap_or(0.0);
    assert!(
        ratio(14) > 2.0 * ratio(1).max(0.1),
        "{:?}",
        (ratio(1), ratio(14))
    );
}

#[test]
fn the_literal_law_diverges_with_a_servo_motor() {
    let chain = ChainConfig::ilc(1, Orientation::Vertical);
    let recs = run::<1>(&chain, Experiment::Two, |_, _| 0.0, None, 1.0, 6);
    // Refused (an equilibrium beyond the device's range) or growing: never converging.
    let diverged =
        recs.iter().any(|r| !r.completed()) || errors(&recs).windows(2).any(|w| w[1] > 2.0 * w[0]);
    assert!(diverged, "{:?}", errors(&recs));
    let last = recs.last().unwrap();
    assert!(
        last.stop.to_string().contains("out of range"),
        "{}",
        last.stop
    );
}

#[test]
fn experiment_1_learns_on_every_chain_and_hands_over_to_the_feedforward() {
    for cubes in [1usize, 2, 3] {
        let chain = ChainConfig::ilc(cubes, Orientation::Vertical);
        let recs = match cubes {
            1 => run::<1>(
                &chain,
                Experiment::One,
                experiment_1_preset_rad,
                Some(1.0),
                1.0,
                15,
            ),
            2 => run::<2>(
                &chain,
                Experiment::One,
                experiment_1_preset_rad,
                Some(1.0),
                1.0,
                15,
            ),
            _ => run::<3>(
                &chain,
                Experiment::One,
                experiment_1_preset_rad,
                Some(1.0),
                1.0,
                15,
            ),
        };
        let e = errors(&recs);
        assert!(
            recs.iter().all(TrialSummary::completed),
            "{cubes} cubes: {e:?}"
        );
        // The paper: more than 60 %; here far more.
        let reduction = 1.0 - e[e.len() - 1] / e[0];
        assert!(reduction > 0.85, "{cubes} cubes: {e:?}");
        assert!(never_diverges(&e), "{cubes} cubes: {e:?}");
        let ratio = |i: usize| recs[i].feedforward_ratio.unwrap_or(0.0);
        assert!(
            ratio(14) > 2.0 * ratio(1),
            "{cubes} cubes: {} → {}",
            ratio(1),
            ratio(14)
        );
    }
}

#[test]
fn with_the_q_filter_150_iterations_never_diverge_under_a_wrong_inertia() {
    let chain = ChainConfig::ilc(1, Orientation::Vertical);
    for scale in [0.8, 1.2] {
        let recs = run::<1>(&chain, Experiment::Two, |_, _| 0.0, Some(1.0), scale, 150);
        let e = errors(&recs);
        assert!(recs.iter().all(TrialSummary::completed), "×{scale}: {e:?}");
        assert!(never_diverges(&e), "×{scale}: {e:?}");
        assert!(e[149] < 0.05 * e[0], "×{scale}: {} → {}", e[0], e[149]);
    }
}

#[test]
#[ignore = "the paper's medium and high stiffness cases; run with --ignored --nocapture"]
fn experiment_2_at_medium_and_high_stiffness() {
    let chain = ChainConfig::ilc(1, Orientation::Vertical);
    for d in [0.0, 0.17, 0.44] {
        let recs = run::<1>(&chain, Experiment::Two, |_, _| d, Some(1.0), 1.0, 150);
        let e = errors(&recs);
        let best = e.iter().cloned().fold(f64::INFINITY, f64::min);
        println!(
            "d = {d}: first {:.5}, it 10 {:.5}, it 50 {:.5}, last {:.5}, best {best:.5}, reduction {:.1} %, stop {}",
            e[0],
            e.get(10).copied().unwrap_or(f64::NAN),
            e.get(50).copied().unwrap_or(f64::NAN),
            e[e.len() - 1],
            100.0 * (1.0 - e[e.len() - 1] / e[0]),
            recs.last().unwrap().stop
        );
    }
}

#[test]
#[ignore = "the numbers of docs/ilc.md's Experiment 1 table; run with --release --ignored --nocapture"]
fn explore_experiment_1() {
    for cubes in [1usize, 2, 3] {
        let chain = ChainConfig::ilc(cubes, Orientation::Vertical);
        let p = experiment_1_preset_rad;
        let recs = match cubes {
            1 => run::<1>(&chain, Experiment::One, p, Some(1.0), 1.0, 20),
            2 => run::<2>(&chain, Experiment::One, p, Some(1.0), 1.0, 20),
            _ => run::<3>(&chain, Experiment::One, p, Some(1.0), 1.0, 20),
        };
        let e = errors(&recs);
        let q: Vec<f64> = recs
            .iter()
            .map(|r| r.feedforward_ratio.unwrap_or(0.0))
            .collect();
        println!(
            "{cubes} cubes: first {:.4}, last {:.5}, reduction {:.1} %, ratio {:.1} → {:.1}",
            e[0],
            e[19],
            100.0 * (1.0 - e[19] / e[0]),
            q[1],
            q[19]
        );
    }
}
