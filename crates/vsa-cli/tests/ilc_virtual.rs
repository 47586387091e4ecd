//! Issue 12 item 4: the same learning loop through the qbmove driver on the virtual qbmove, in
//! virtual time (deterministic, no pty): Experiment 2 on one cube and Experiment 1 on a virtual
//! chain of two cubes, each iteration one run of the core's loop, the bus sent home between
//! trials. What learns here learns on cubes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::atomic::AtomicBool;

use vsa_cli::experiments::ilc::learn::{
    JointPlan, LearnSettings, TrialSummary, constant_disturbances, learn,
};
use vsa_cli::experiments::ilc::spec::{Experiment, experiment_1_preset_rad};
use vsa_core::control::ilc::DecentralizedJoint;
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::home::{HomeConfig, HomedBus};
use vsa_qbmove::transport::Bus;
use vsa_sim::qbmove::chain::{ChainConfig, Orientation};
use vsa_sim::qbmove::{VirtualBusConfig, VirtualTransport};

const PERIOD_NS: u64 = 5_000_000;

fn bus(ids: &[u8], chain: &ChainConfig) -> HomedBus<VirtualTransport> {
    let mut cfg = VirtualBusConfig::with_ids(ids);
    cfg.chain = Some(chain.clone());
    let transport = VirtualTransport::new(&cfg).expect("virtual bus");
    let cubes =
        QbmoveBus::connect(Bus::new(transport), ids, QbmoveBusConfig::default()).expect("connect");
    HomedBus {
        cubes,
        home: HomeConfig {
            timeout_secs: 15.0,
            ..HomeConfig::default()
        },
    }
}

fn model_inertia(chain: &ChainConfig, j: usize) -> f64 {
    let mut i = 0.0;
    let mut base = 0.0;
    for l in &chain.links[j..] {
        let r = base + l.com_m;
        i += l.inertia_kg_m2 + l.mass_kg * r * r;
        base += l.length_m;
    }
    i
}

fn learn_on_bus<const N: usize>(
    e: Experiment,
    preset: impl Fn(usize, f64) -> f64,
    iterations: usize,
) -> Vec<TrialSummary> {
    let ids: Vec<u8> = (1..=N as u8).collect();
    let chain = ChainConfig::ilc(N, Orientation::Vertical);
    let mut dev = bus(&ids, &chain);
    let settings = LearnSettings {
        period_ns: PERIOD_NS,
        r_weight: e.input_weight(),
        q_weight: e.state_weight(),
        epsilon: 0.9,
        q_filter_hz: Some(1.0),
    };
    let inertia: [f64; N] = core::array::from_fn(|j| model_inertia(&chain, j));
    let start: [f64; N] = core::array::from_fn(|j| e.desired(j, 0.0).0);
    let presets: [f64; N] = core::array::from_fn(|j| preset(j, 0.0));
    dev.home.equilibrium_rad = start.to_vec();
    dev.home.preset_rad = presets.to_vec();
    let delta = constant_disturbances(
        &mut dev,
        &chain.spring,
        &inertia,
        &start,
        &presets,
        3_000_000_000,
    )
    .expect("static test");
    let samples = (e.final_time_secs() * 1e9 / PERIOD_NS as f64).round() as usize + 1;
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
            samples,
            &settings,
        )
        .unwrap()
    });
    // Each trial starts at home: the nominal feed-forward's first sample.
    dev.home.equilibrium_rad = plans.iter().map(|p| p.r0_rad[0]).collect();
    learn(
        &mut dev,
        &plans,
        &settings,
        iterations,
        &AtomicBool::new(false),
        |_| Ok::<(), ()>(()),
    )
    .expect("learns")
}

fn check(recs: &[TrialSummary], what: &str) {
    let e: Vec<f64> = recs
        .iter()
        .map(|r| r.error_rad.unwrap_or(f64::INFINITY))
        .collect();
    println!("{what}: {e:?}");
    assert!(
        recs.iter().all(TrialSummary::completed),
        "{what}: {:?}",
        recs.last().map(|r| r.stop.to_string())
    );
    assert!(
        e.windows(2).all(|w| w[1] < w[0]),
        "{what}: the error falls every iteration: {e:?}"
    );
    assert!(e[e.len() - 1] < 0.5 * e[0], "{what}: {e:?}");
}

#[test]
fn experiment_2_learns_on_one_virtual_cube() {
    let recs = learn_on_bus::<1>(Experiment::Two, |_, _| 0.0, 5);
    check(&recs, "one cube");
}

#[test]
fn experiment_1_learns_on_a_virtual_chain_of_two_cubes() {
    let recs = learn_on_bus::<2>(Experiment::One, experiment_1_preset_rad, 5);
    check(&recs, "two cubes");
}
