//! The lock-step damping batch (`vsa::sim::batch`, behind `vsa.simulate_damping_batch`) equals
//! `vsa damp` bit for bit: each member against the CLI's own run of that impulse, in process
//! (`vsa::cli::experiments::damp::run` with its log in a temporary directory), compared on the
//! JSON summary the run returns; and the paper's §2.4.1 numbers (README table).

use std::sync::atomic::AtomicBool;

use serde_json::Value;
use vsa::cli::experiments::damp::{self, DampConfig, LawChoice};
use vsa::sim::batch::{BatchLaw, DampingBatch, DampingMember};

/// The paper's impulse, round ones, and a few drawn at random (fixed here).
const IMPULSES: [f64; 9] = [
    0.0683,
    0.01,
    0.03,
    0.1,
    0.2,
    0.047_318_223_5,
    0.152_902_771,
    0.008_113_64,
    -0.083_3,
];

/// `vsa damp` with `config` (its `out` set into `dir`), the JSON summary of each law.
fn vsa_damp(mut config: DampConfig, dir: &std::path::Path, name: &str) -> Value {
    config.out = Some(dir.join(format!("{name}.mcap")));
    let res = config.resolve(false).expect("valid damp configuration");
    let report = damp::run(&res, &AtomicBool::new(false), &mut ()).expect("damp runs");
    let json = serde_json::to_value(&report).expect("json");
    assert_eq!(json["completed"], Value::Bool(true), "{json}");
    json["laws"].clone()
}

/// A law's summary in the JSON as the batch's member type.
fn member(summary: &Value) -> DampingMember {
    let f = |k: &str| {
        summary[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{k} in {summary}"))
    };
    DampingMember {
        settling_time_secs: summary["settling_time_secs"].as_f64(),
        peak_deflection_rad: f("peak_deflection_rad"),
        residual_energy_j: f("residual_energy_j"),
        stiffness_switches: summary["stiffness_switches"]
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .expect("stiffness_switches"),
    }
}

#[test]
fn every_member_equals_vsa_damp_for_its_impulse_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let laws = [
        ("kmin", BatchLaw::Kmin),
        ("kmax", BatchLaw::Kmax),
        ("switching", BatchLaw::Switching),
        ("anticipated", BatchLaw::Anticipated { horizon_secs: 0.0 }),
    ];
    let batches: Vec<_> = laws
        .iter()
        .map(|&(_, law)| {
            DampingBatch {
                law,
                ..DampingBatch::default()
            }
            .run(&IMPULSES)
            .expect("valid batch")
        })
        .collect();
    for (i, &j) in IMPULSES.iter().enumerate() {
        let mut c = DampConfig {
            law: LawChoice::All,
            ..DampConfig::default()
        };
        c.impact.impulse_nms = j;
        let summaries = vsa_damp(c, dir.path(), &format!("all-{i}"));
        for ((name, _), batch) in laws.iter().zip(&batches) {
            let want = member(&summaries[*name]);
            let got = batch.member(i);
            assert_eq!(got, want, "{name}, J = {j}");
            // Bit for bit, also the settling time (`==` would accept -0.0 for 0.0).
            assert_eq!(
                got.settling_time_secs.map(f64::to_bits),
                want.settling_time_secs.map(f64::to_bits),
                "{name}, J = {j}"
            );
        }
    }
}

#[test]
fn off_default_configurations_equal_vsa_damp_too() {
    // Another step and rate, an impact between ticks (split sub-steps), other plant values,
    // and the anticipated law with a horizon.
    let dir = tempfile::tempdir().expect("tempdir");
    let b = DampingBatch {
        law: BatchLaw::Anticipated { horizon_secs: 0.02 },
        inertia_kg_m2: 0.005,
        k_min_nm_per_rad: 0.2,
        k_max_nm_per_rad: 1.5,
        damping_nm_s_per_rad: 0.004,
        impact_at_secs: 0.1234567,
        duration_secs: 3.0,
        dt_secs: 5e-4,
    };
    let impulses = [0.0683, 0.02, 0.11];
    for (law, choice) in [
        (
            BatchLaw::Anticipated { horizon_secs: 0.02 },
            LawChoice::Anticipated,
        ),
        (BatchLaw::Switching, LawChoice::Switching),
        (BatchLaw::Kmax, LawChoice::Kmax),
    ] {
        let b = DampingBatch { law, ..b };
        let got = b.run(&impulses).expect("valid batch");
        for (i, &j) in impulses.iter().enumerate() {
            let mut c = DampConfig {
                law: choice,
                ..DampConfig::default()
            };
            c.impact.impulse_nms = j;
            c.impact.at_secs = b.impact_at_secs;
            c.duration_secs = b.duration_secs;
            c.rate_hz = 1.0 / b.dt_secs;
            c.dt_secs = Some(b.dt_secs);
            c.plant.inertia_kg_m2 = b.inertia_kg_m2;
            c.plant.k_min_nm_per_rad = Some(b.k_min_nm_per_rad);
            c.plant.k_max_nm_per_rad = Some(b.k_max_nm_per_rad);
            c.plant.damping_nm_s_per_rad = b.damping_nm_s_per_rad;
            c.anticipated.horizon_secs = Some(0.02);
            let summaries = vsa_damp(c, dir.path(), &format!("{}-{i}", law.name()));
            let want = member(&summaries[law.name()]);
            assert_eq!(got.member(i), want, "{law:?}, J = {j}");
        }
    }
}

#[test]
fn the_paper_impulse_gives_the_readme_settling_times() {
    // README: kmin 2.240 s, kmax 2.072 s, switching 0.894 s (paper 2.06 / 2.18 / 0.93 s).
    for (name, want) in [("kmin", 2.240), ("kmax", 2.072), ("switching", 0.894)] {
        let b = DampingBatch {
            law: BatchLaw::from_name(name).expect("a law"),
            ..DampingBatch::default()
        };
        let s = b.run(&[0.0683]).expect("valid").settling_time_secs[0];
        assert!((s - want).abs() < 5e-4, "{name}: {s} s, README {want} s");
    }
}
