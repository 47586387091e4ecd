//! Conformance: every message type we write, validated against its JSON Schema with a JSON
//! Schema validator (the `jsonschema` crate, not a hand-written check): the official Foxglove
//! schemas for `foxglove.*`, our own files for `vsa.*`. Also: the schemas and the types cannot
//! drift apart (every schema property is written by a full message, every written key is in the
//! schema), and what the recorder writes into a file validates against the schema in the file.

#![allow(clippy::unwrap_used)]

use std::borrow::Cow;
use std::collections::BTreeSet;

use serde_json::{Value, json};
use vsa_log::{
    DampSummary, EnergyCostSample, EnergyJoint, EnergySample, EnergySummary, IlcIteration,
    IlcSample, Impact, ImpactKind, JointState, JointStates, KickInput, KickPlanSample, KickSummary,
    KickSwitch, Log, LogLevel, Message, Recorder, Stiffness, StiffnessSwitch, ThrowPlanSample,
    ThrowSummary, Timestamp, for_each_message,
};

/// A type's schema, checked against its meta-schema and compiled.
fn validator<T: Message>() -> jsonschema::Validator {
    let schema: Value = serde_json::from_str(T::JSON_SCHEMA).unwrap();
    jsonschema::meta::validate(&schema)
        .unwrap_or_else(|e| panic!("{} is not a valid JSON Schema: {e}", T::SCHEMA_NAME));
    assert_eq!(
        schema["title"],
        T::SCHEMA_NAME,
        "title of {}",
        T::SCHEMA_NAME
    );
    jsonschema::validator_for(&schema).unwrap()
}

fn errors(v: &jsonschema::Validator, instance: &Value) -> Vec<String> {
    v.iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect()
}

#[track_caller]
fn assert_valid<T: Message>(msg: &T) -> Value {
    let v = validator::<T>();
    let value = serde_json::to_value(msg).unwrap();
    let errs = errors(&v, &value);
    assert!(errs.is_empty(), "{} {value}: {errs:?}", T::SCHEMA_NAME);
    // And it reads back as the same value.
    let back: T = serde_json::from_value(value.clone()).unwrap();
    assert_eq!(serde_json::to_value(&back).unwrap(), value);
    value
}

#[track_caller]
fn assert_invalid<T: Message>(instance: Value) {
    let v = validator::<T>();
    assert!(
        !v.is_valid(&instance),
        "{} accepted {instance}",
        T::SCHEMA_NAME
    );
}

/// Every property path the schema declares (`joints[].velocity`, `timestamp.sec`).
fn schema_paths(schema: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, sub) in props {
            let p = format!("{prefix}{k}");
            out.insert(p.clone());
            schema_paths(sub, &format!("{p}."), out);
        }
    }
    if let Some(items) = schema.get("items") {
        schema_paths(items, &format!("{}[].", prefix.trim_end_matches('.')), out);
    }
}

/// Every key path of an instance.
fn value_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, sub) in m {
                let p = format!("{prefix}{k}");
                out.insert(p.clone());
                value_paths(sub, &format!("{p}."), out);
            }
        }
        Value::Array(a) => {
            for sub in a {
                value_paths(sub, &format!("{}[].", prefix.trim_end_matches('.')), out);
            }
        }
        _ => {}
    }
}

/// The type writes exactly the schema's properties: a full message covers all of them (no
/// property the type lacks), and no key is outside the schema (no field the schema lacks).
/// `unwritten` lists schema properties the type deliberately never writes.
#[track_caller]
fn assert_no_drift<T: Message>(full: &T, unwritten: &[&str]) {
    let schema: Value = serde_json::from_str(T::JSON_SCHEMA).unwrap();
    let mut declared = BTreeSet::new();
    schema_paths(&schema, "", &mut declared);
    let mut written = BTreeSet::new();
    value_paths(&serde_json::to_value(full).unwrap(), "", &mut written);
    let extra: Vec<_> = written.difference(&declared).collect();
    assert!(
        extra.is_empty(),
        "{}: written but not in the schema: {extra:?}",
        T::SCHEMA_NAME
    );
    let missing: Vec<_> = declared
        .difference(&written)
        .filter(|p| !unwritten.iter().any(|u| p.starts_with(u)))
        .collect();
    assert!(
        missing.is_empty(),
        "{}: in the schema but not written by a full message: {missing:?}",
        T::SCHEMA_NAME
    );
}

/// `$id` ends in `/<name>/v<SCHEMA_VERSION>`: the schema file and the type agree on the version.
#[track_caller]
fn assert_versioned<T: Message>() {
    let schema: Value = serde_json::from_str(T::JSON_SCHEMA).unwrap();
    let id = schema["$id"].as_str().unwrap();
    assert!(
        id.ends_with(&format!("/{}/v{}", T::SCHEMA_NAME, T::SCHEMA_VERSION)),
        "{id} vs version {}",
        T::SCHEMA_VERSION
    );
    assert_eq!(schema["additionalProperties"], false, "{}", T::SCHEMA_NAME);
}

const TS: Timestamp = Timestamp {
    sec: 12,
    nsec: 345_000_000,
};

fn full_joint_states() -> JointStates {
    JointStates {
        timestamp: TS,
        joints: vec![
            JointState::named("shaft")
                .position(0.1)
                .velocity(-0.2)
                .acceleration(3.0)
                .effort(-0.5),
        ],
    }
}

#[test]
fn foxglove_schemas_are_the_official_files() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/schemas/foxglove/");
    let read = |f: &str| std::fs::read_to_string(format!("{dir}{f}")).unwrap();
    assert_eq!(JointStates::JSON_SCHEMA, read("JointStates.json"));
    assert_eq!(Log::JSON_SCHEMA, read("Log.json"));
    let source = read("SOURCE.md");
    assert!(source.contains("02e3016f261169cfda65b67a1e9f525aea531b6e"));
    assert!(read("LICENSE").contains("MIT"));
}

#[test]
fn joint_states_conform_to_the_official_schema() {
    let v = assert_valid(&full_joint_states());
    assert_eq!(v["timestamp"], json!({"sec": 12, "nsec": 345_000_000}));
    assert_no_drift(&full_joint_states(), &[]);
    // What vsa read and vsa damp write: unknown values left out, NaN and inf too.
    let partial = JointStates {
        timestamp: TS,
        joints: vec![
            JointState::named("shaft").position(0.1).velocity(0.0),
            JointState::named("motor_1")
                .position(0.2)
                .velocity(f64::NAN)
                .effort(f64::INFINITY),
            JointState::named(Cow::Owned("motor_2".to_owned())),
        ],
    };
    let v = assert_valid(&partial);
    assert_eq!(v["joints"][1], json!({"name": "motor_1", "position": 0.2}));
    assert_valid(&JointStates::default());
    // The bug of issue 8: `null` where the schema says number is rejected by the real schema.
    assert_invalid::<JointStates>(json!({
        "timestamp": {"sec": 0, "nsec": 0},
        "joints": [{"name": "shaft", "position": 0.0, "velocity": null, "effort": null}]
    }));
    // A ROS-style JointState is not a foxglove.JointStates.
    assert_invalid::<JointStates>(json!({
        "timestamp": {"sec": 0, "nsec": 0}, "joints": [{"position": 0.0}]
    }));
    assert_invalid::<JointStates>(
        json!({"timestamp": {"sec": 0, "nsec": 1_000_000_000}, "joints": []}),
    );
}

#[test]
fn log_conforms_to_the_official_schema() {
    let log = Log {
        timestamp: TS,
        level: LogLevel::Error,
        message: "kmax run failed".into(),
        name: "vsa damp".into(),
        file: "damp.rs".into(),
        line: 42,
    };
    let v = assert_valid(&log);
    assert_eq!(v["level"], 4);
    // message_id and lineage are the schema's newer optional fields, which we never write.
    assert_no_drift(&log, &["message_id", "lineage"]);
    for level in [
        LogLevel::Unknown,
        LogLevel::Debug,
        LogLevel::Info,
        LogLevel::Warning,
        LogLevel::Fatal,
    ] {
        assert_valid(&Log {
            level,
            ..Log::default()
        });
    }
    assert_invalid::<Log>(json!({
        "timestamp": {"sec": 0, "nsec": 0}, "level": 9, "message": "", "name": "", "file": "", "line": 0
    }));
}

fn full_stiffness() -> Stiffness {
    Stiffness {
        timestamp: TS,
        joint: "shaft".into(),
        commanded_stiffness_nm_per_rad: Some(1.0),
        actual_stiffness_nm_per_rad: 0.98,
        commanded_equilibrium_rad: Some(0.0),
        equilibrium_rad: 0.001,
        deflection_rad: -0.3,
        preset_rad: 0.2,
        stiffness_fraction: 0.35,
    }
}

#[test]
fn vsa_stiffness_conforms() {
    assert_versioned::<Stiffness>();
    assert_valid(&full_stiffness());
    assert_no_drift(&full_stiffness(), &[]);
    // The final, read-only tick: no command.
    let last = Stiffness {
        commanded_stiffness_nm_per_rad: None,
        commanded_equilibrium_rad: Some(f64::NAN),
        ..full_stiffness()
    };
    let v = assert_valid(&last);
    assert!(v.get("commanded_stiffness_nm_per_rad").is_none());
    assert!(v.get("commanded_equilibrium_rad").is_none());
    let mut bad = serde_json::to_value(full_stiffness()).unwrap();
    bad["commanded_stiffness_nm_per_rad"] = Value::Null;
    assert_invalid::<Stiffness>(bad);
    let mut bad = serde_json::to_value(full_stiffness()).unwrap();
    bad["stiffness_fraction"] = json!(1.5);
    assert_invalid::<Stiffness>(bad);
    let mut bad = serde_json::to_value(full_stiffness()).unwrap();
    bad["stiffness_preset"] = json!(0.5);
    assert_invalid::<Stiffness>(bad);
    let mut bad = serde_json::to_value(full_stiffness()).unwrap();
    bad.as_object_mut().unwrap().remove("deflection_rad");
    assert_invalid::<Stiffness>(bad);
}

#[test]
fn vsa_switch_conforms() {
    assert_versioned::<StiffnessSwitch>();
    let s = StiffnessSwitch {
        timestamp: TS,
        joint: "shaft".into(),
        from_nm_per_rad: 0.3,
        to_nm_per_rad: 1.0,
        deflection_rad: 0.01,
        velocity_rad_per_sec: -2.0,
    };
    assert_valid(&s);
    assert_no_drift(&s, &[]);
    let mut bad = serde_json::to_value(&s).unwrap();
    bad["from_nm_per_rad"] = Value::Null;
    assert_invalid::<StiffnessSwitch>(bad);
}

#[test]
fn vsa_impact_conforms() {
    assert_versioned::<Impact>();
    let full = Impact {
        timestamp: TS,
        joint: "shaft".into(),
        kind: ImpactKind::Pulse,
        impulse_nms: Some(0.0683),
        torque_nm: Some(1.0),
        duration_secs: Some(0.0683),
        deflection_rad: Some(1.59),
    };
    assert_valid(&full);
    assert_no_drift(&full, &[]);
    for (kind, name) in [
        (ImpactKind::Impulse, "impulse"),
        (ImpactKind::Pulse, "pulse"),
        (ImpactKind::Release, "release"),
        (ImpactKind::None, "none"),
    ] {
        let v = assert_valid(&Impact {
            timestamp: TS,
            joint: "shaft".into(),
            kind,
            ..Impact::default()
        });
        assert_eq!(v["kind"], name);
        assert!(v.get("impulse_nms").is_none());
    }
    let mut bad = serde_json::to_value(&full).unwrap();
    bad["kind"] = json!("kick");
    assert_invalid::<Impact>(bad);
}

fn full_summary() -> DampSummary {
    DampSummary {
        timestamp: TS,
        law: "switching".into(),
        settling_time_secs: Some(0.894),
        settled: true,
        paper_settling_time_secs: Some(0.93),
        peak_error_rad: 1.05,
        peak_deflection_rad: 1.05,
        residual_energy_j: Some(1e-16),
        stiffness_switches: 37,
        ticks: 5001,
        missed_ticks: 0,
        completed: true,
        stop: "completed".into(),
    }
}

#[test]
fn vsa_damp_summary_conforms() {
    assert_versioned::<DampSummary>();
    assert_valid(&full_summary());
    assert_no_drift(&full_summary(), &[]);
    let failed = DampSummary {
        settling_time_secs: None,
        settled: false,
        paper_settling_time_secs: None,
        residual_energy_j: Some(f64::NAN),
        completed: false,
        stop: "failed at 0.300 s: diverged".into(),
        ..full_summary()
    };
    let v = assert_valid(&failed);
    assert!(v.get("settling_time_secs").is_none() && v.get("residual_energy_j").is_none());
    let mut bad = serde_json::to_value(full_summary()).unwrap();
    bad["settling_time_secs"] = Value::Null;
    assert_invalid::<DampSummary>(bad);
    let mut bad = serde_json::to_value(full_summary()).unwrap();
    bad["law"] = json!("fastest");
    assert_invalid::<DampSummary>(bad);
}

fn full_plan_sample() -> KickPlanSample {
    KickPlanSample {
        timestamp: TS,
        motor_rad: -1.5,
        motor_rad_per_sec: Some(-3.0),
        motor_rad_per_sec2: Some(30.0),
        stiffness_nm_per_rad: 6.25,
        position_rad: Some(-0.2),
        velocity_rad_per_sec: Some(1.5),
    }
}

#[test]
fn vsa_kick_plan_sample_conforms() {
    assert_versioned::<KickPlanSample>();
    assert_valid(&full_plan_sample());
    assert_no_drift(&full_plan_sample(), &[]);
    let bare = KickPlanSample {
        motor_rad_per_sec: None,
        motor_rad_per_sec2: None,
        position_rad: None,
        velocity_rad_per_sec: Some(f64::NAN),
        ..full_plan_sample()
    };
    let v = assert_valid(&KickPlanSample {
        velocity_rad_per_sec: None,
        ..bare.clone()
    });
    assert!(v.get("position_rad").is_none() && v.get("motor_rad_per_sec").is_none());
    // A NaN in an optional field is left out, never null.
    assert!(
        serde_json::to_value(&bare)
            .unwrap()
            .get("velocity_rad_per_sec")
            .is_none()
    );
    let mut bad = serde_json::to_value(full_plan_sample()).unwrap();
    bad["stiffness_nm_per_rad"] = json!(0.0);
    assert_invalid::<KickPlanSample>(bad);
    let mut bad = serde_json::to_value(full_plan_sample()).unwrap();
    bad["motor_rad"] = Value::Null;
    assert_invalid::<KickPlanSample>(bad);
}

fn full_kick_switch() -> KickSwitch {
    KickSwitch {
        timestamp: TS,
        input: KickInput::Stiffness,
        planned_at_secs: Some(0.6283),
        from_rad: Some(-3.0),
        to_rad: Some(3.0),
        from_rad_per_sec: Some(-3.0),
        to_rad_per_sec: Some(3.0),
        from_rad_per_sec2: Some(-30.0),
        to_rad_per_sec2: Some(30.0),
        from_nm_per_rad: Some(6.25),
        to_nm_per_rad: Some(1.0),
        position_rad: -3.0,
        velocity_rad_per_sec: -7.85,
    }
}

#[test]
fn vsa_kick_switch_conforms() {
    assert_versioned::<KickSwitch>();
    assert_valid(&full_kick_switch());
    assert_no_drift(&full_kick_switch(), &[]);
    for (input, name) in [
        (KickInput::MotorPosition, "motor_position"),
        (KickInput::MotorSpeed, "motor_speed"),
        (KickInput::MotorAcceleration, "motor_acceleration"),
        (KickInput::Stiffness, "stiffness"),
    ] {
        let v = assert_valid(&KickSwitch {
            input,
            ..KickSwitch::default()
        });
        assert_eq!(v["input"], name);
        assert!(v.get("planned_at_secs").is_none() && v.get("from_rad").is_none());
    }
    let mut bad = serde_json::to_value(full_kick_switch()).unwrap();
    bad["input"] = json!("equilibrium");
    assert_invalid::<KickSwitch>(bad);
    let mut bad = serde_json::to_value(full_kick_switch()).unwrap();
    bad["planned_at_secs"] = json!(-1.0);
    assert_invalid::<KickSwitch>(bad);
}

fn full_kick_summary() -> KickSummary {
    KickSummary {
        timestamp: TS,
        model: "vsa".into(),
        structure: "Theorem 1, {S2; S1,2}".into(),
        terminal_time_secs: 2.0,
        planned_final_speed_rad_per_sec: 28.9166,
        planned_final_position_rad: 0.0,
        simulated_final_position_rad: Some(1e-4),
        simulated_final_speed_rad_per_sec: Some(28.91),
        simulated_hit_at_secs: Some(2.0),
        switch_times_secs: vec![0.6283, 1.4023],
        motor_switch_times_secs: vec![1.4023],
        stiffness_switch_times_secs: vec![0.6283, 1.4023],
        playback: "sampled".into(),
        rate_hz: 1000.0,
        ticks: 2001,
        completed: true,
        stop: "completed".into(),
    }
}

#[test]
fn vsa_kick_summary_conforms() {
    assert_versioned::<KickSummary>();
    assert_valid(&full_kick_summary());
    assert_no_drift(&full_kick_summary(), &[]);
    let failed = KickSummary {
        simulated_final_position_rad: None,
        simulated_final_speed_rad_per_sec: None,
        simulated_hit_at_secs: None,
        completed: false,
        stop: "interrupted".into(),
        ..full_kick_summary()
    };
    let v = assert_valid(&failed);
    assert!(v.get("simulated_final_speed_rad_per_sec").is_none());
    for model in [
        "sea-position",
        "sea-speed",
        "sea-accel",
        "sea-constrained",
        "vsa",
        "hammer",
    ] {
        assert_valid(&KickSummary {
            model: model.into(),
            ..full_kick_summary()
        });
    }
    let mut bad = serde_json::to_value(full_kick_summary()).unwrap();
    bad["model"] = json!("catapult");
    assert_invalid::<KickSummary>(bad);
    let mut bad = serde_json::to_value(full_kick_summary()).unwrap();
    bad["switch_times_secs"] = json!([0.5, null]);
    assert_invalid::<KickSummary>(bad);
}

fn full_ilc_sample() -> IlcSample {
    IlcSample {
        timestamp: TS,
        iteration: 3,
        joint: "joint_1".into(),
        desired_rad: -0.26,
        desired_rad_per_sec: 0.1,
        position_rad: -0.25,
        velocity_rad_per_sec: 0.12,
        error_rad: -0.01,
        input_rad: -0.2,
        feedforward_rad: -0.21,
        feedback_rad: 0.01,
        nominal_rad: -0.22,
        preset_rad: 0.22,
    }
}

fn full_ilc_iteration() -> IlcIteration {
    IlcIteration {
        timestamp: TS,
        iteration: 7,
        error_rad: Some(0.004),
        error_reduction: Some(0.9),
        feedforward_ratio: Some(12.0),
        completed: true,
        stop: "completed".into(),
    }
}

#[test]
fn vsa_ilc_messages_conform() {
    assert_versioned::<IlcSample>();
    assert_valid(&full_ilc_sample());
    assert_no_drift(&full_ilc_sample(), &[]);
    let mut bad = serde_json::to_value(full_ilc_sample()).unwrap();
    bad["error_rad"] = Value::Null;
    assert_invalid::<IlcSample>(bad);
    assert_versioned::<IlcIteration>();
    assert_valid(&full_ilc_iteration());
    assert_no_drift(&full_ilc_iteration(), &[]);
    let failed = IlcIteration {
        error_rad: None,
        error_reduction: Some(f64::NAN),
        feedforward_ratio: None,
        completed: false,
        stop: "failed at 0.3 s: refused".into(),
        ..full_ilc_iteration()
    };
    let v = assert_valid(&failed);
    assert!(v.get("error_rad").is_none() && v.get("error_reduction").is_none());
    let mut bad = serde_json::to_value(full_ilc_iteration()).unwrap();
    bad["iteration"] = json!(-1);
    assert_invalid::<IlcIteration>(bad);
}

fn full_energy_sample() -> EnergySample {
    EnergySample {
        timestamp: TS,
        joint: "joint_2".into(),
        desired_rad: 1.2,
        position_rad: 1.2001,
        velocity_rad_per_sec: -3.1,
        motor_position_rad: 1.25,
        motor_velocity_rad_per_sec: -3.4,
        motor_torque_nm: 0.02,
        motor_power_w: -0.068,
        motor_current_a: 1.09,
    }
}

fn full_energy_summary() -> EnergySummary {
    EnergySummary {
        timestamp: TS,
        actuation: "pea".into(),
        index: "j1".into(),
        spring: "linear".into(),
        period_secs: 1.396,
        saving_vs_rigid: 0.58,
        max_relative_deviation: 0.004,
        max_tracking_error_rad: 1e-6,
        joints: vec![EnergyJoint {
            joint: "joint_1".into(),
            stiffness_nm_per_rad: 0.67,
            preload_rad: Some(1.5),
            preset_rad: Some(0.2),
            computed_j1: 1e-4,
            computed_j2: 2e-3,
            measured_j1: 1.001e-4,
            measured_j2: 2.002e-3,
            rms_current_a: 0.9,
        }],
    }
}

#[test]
fn vsa_energy_messages_conform() {
    assert_versioned::<EnergySample>();
    assert_valid(&full_energy_sample());
    assert_no_drift(&full_energy_sample(), &[]);
    let mut bad = serde_json::to_value(full_energy_sample()).unwrap();
    bad["joint"] = json!("shoulder");
    assert_invalid::<EnergySample>(bad);
    assert_versioned::<EnergySummary>();
    assert_valid(&full_energy_summary());
    assert_no_drift(&full_energy_summary(), &[]);
    let sea = EnergySummary {
        actuation: "sea".into(),
        joints: vec![EnergyJoint {
            preload_rad: None,
            preset_rad: None,
            ..full_energy_summary().joints[0].clone()
        }],
        ..full_energy_summary()
    };
    let v = assert_valid(&sea);
    assert!(v["joints"][0].get("preload_rad").is_none());
    let mut bad = serde_json::to_value(full_energy_summary()).unwrap();
    bad["joints"] = json!([]);
    assert_invalid::<EnergySummary>(bad);
    let mut bad = serde_json::to_value(full_energy_summary()).unwrap();
    bad["joints"][0]["measured_j1"] = json!(-1.0);
    assert_invalid::<EnergySummary>(bad);
    let mut bad = serde_json::to_value(full_energy_summary()).unwrap();
    bad["actuation"] = json!("rigid");
    assert_invalid::<EnergySummary>(bad);
}

fn full_energy_cost_sample() -> EnergyCostSample {
    EnergyCostSample {
        timestamp: TS,
        joint: "joint_1".into(),
        stiffness_nm_per_rad: 0.8,
        preset_rad: Some(0.3),
        preload_rad: Some(1.5),
        computed_j1: 1.2e-4,
        computed_j2: 2.5e-3,
    }
}

#[test]
fn vsa_energy_cost_sample_conforms() {
    assert_versioned::<EnergyCostSample>();
    assert_valid(&full_energy_cost_sample());
    assert_no_drift(&full_energy_cost_sample(), &[]);
    let linear_sea = EnergyCostSample {
        preset_rad: None,
        preload_rad: None,
        ..full_energy_cost_sample()
    };
    let v = assert_valid(&linear_sea);
    assert!(v.get("preset_rad").is_none() && v.get("preload_rad").is_none());
    let mut bad = serde_json::to_value(full_energy_cost_sample()).unwrap();
    bad["stiffness_nm_per_rad"] = json!(0.0);
    assert_invalid::<EnergyCostSample>(bad);
    let mut bad = serde_json::to_value(full_energy_cost_sample()).unwrap();
    bad["computed_j2"] = json!(-1.0);
    assert_invalid::<EnergyCostSample>(bad);
    let mut bad = serde_json::to_value(full_energy_cost_sample()).unwrap();
    bad["joint"] = json!("elbow");
    assert_invalid::<EnergyCostSample>(bad);
}

fn full_throw_plan_sample() -> ThrowPlanSample {
    ThrowPlanSample {
        timestamp: TS,
        variant: "vsa".into(),
        joint: "joint_2".into(),
        position_rad: 1.2,
        velocity_rad_per_sec: 14.0,
        equilibrium_rad: Some(2.1),
        preset_rad: Some(0.5),
        equilibrium_command_rad: Some(2.301),
        preset_command_rad: Some(0.575),
    }
}

fn full_throw_summary() -> ThrowSummary {
    ThrowSummary {
        timestamp: TS,
        variant: "sea".into(),
        execution: "simulator".into(),
        planned_distance_m: 8.33,
        executed_distance_m: Some(8.31),
        rms_link_error_rad: Some(0.002),
        max_motor_speed_rad_per_sec: Some(7.9),
        max_omega_h: 1.5,
        within_stability_bound: true,
        motor_speed_limit_rad_per_sec: 8.0,
        preset_rad: Some(0.575),
        max_preset_rad: Some(0.575),
        iterations: 120,
        total_iterations: 400,
        starts: 3,
        start: "forward, preset 0.575 rad".into(),
        stop: "converged (cost)".into(),
    }
}

#[test]
fn vsa_throw_messages_conform() {
    assert_versioned::<ThrowPlanSample>();
    assert_valid(&full_throw_plan_sample());
    assert_no_drift(&full_throw_plan_sample(), &[]);
    // The rigid arm's last step: no servo states, no commands.
    let rigid = ThrowPlanSample {
        variant: "rigid".into(),
        equilibrium_rad: None,
        preset_rad: None,
        equilibrium_command_rad: None,
        preset_command_rad: None,
        ..full_throw_plan_sample()
    };
    let v = assert_valid(&rigid);
    assert!(v.get("preset_rad").is_none() && v.get("equilibrium_command_rad").is_none());
    let mut bad = serde_json::to_value(full_throw_plan_sample()).unwrap();
    bad["variant"] = json!("pea");
    assert_invalid::<ThrowPlanSample>(bad);
    let mut bad = serde_json::to_value(full_throw_plan_sample()).unwrap();
    bad["preset_command_rad"] = json!(-0.1);
    assert_invalid::<ThrowPlanSample>(bad);
    assert_versioned::<ThrowSummary>();
    assert_valid(&full_throw_summary());
    assert_no_drift(&full_throw_summary(), &[]);
    let kinematic = ThrowSummary {
        variant: "rigid".into(),
        execution: "kinematic".into(),
        executed_distance_m: None,
        rms_link_error_rad: None,
        max_motor_speed_rad_per_sec: None,
        preset_rad: None,
        max_preset_rad: None,
        ..full_throw_summary()
    };
    let v = assert_valid(&kinematic);
    assert!(v.get("executed_distance_m").is_none());
    let mut bad = serde_json::to_value(full_throw_summary()).unwrap();
    bad["execution"] = json!("hardware");
    assert_invalid::<ThrowSummary>(bad);
    let mut bad = serde_json::to_value(full_throw_summary()).unwrap();
    bad["starts"] = json!(0);
    assert_invalid::<ThrowSummary>(bad);
}

/// Writes one message of every type, then validates every message in the file against the
/// schema the file carries for its channel, which must be the type's `JSON_SCHEMA` byte for byte.
#[test]
fn what_the_recorder_writes_validates_against_the_schemas_in_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("all.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    macro_rules! put {
        ($topic:expr, $msg:expr) => {{
            let ch = rec.channel($topic).unwrap();
            rec.write(ch, 1, &$msg).unwrap();
        }};
    }
    put!("/j", full_joint_states());
    put!("/l", Log::default());
    put!("/s", full_stiffness());
    put!("/w", StiffnessSwitch::default());
    put!("/i", Impact::default());
    put!("/d", full_summary());
    put!("/kp", full_plan_sample());
    put!("/ks", full_kick_switch());
    put!("/ky", full_kick_summary());
    put!("/is", full_ilc_sample());
    put!("/ii", full_ilc_iteration());
    put!("/es", full_energy_sample());
    put!("/ey", full_energy_summary());
    put!("/ec", full_energy_cost_sample());
    put!("/tp", full_throw_plan_sample());
    put!("/ty", full_throw_summary());
    rec.finish().unwrap();
    let mut n = 0;
    let known = [
        (JointStates::SCHEMA_NAME, JointStates::JSON_SCHEMA),
        (Log::SCHEMA_NAME, Log::JSON_SCHEMA),
        (Stiffness::SCHEMA_NAME, Stiffness::JSON_SCHEMA),
        (StiffnessSwitch::SCHEMA_NAME, StiffnessSwitch::JSON_SCHEMA),
        (Impact::SCHEMA_NAME, Impact::JSON_SCHEMA),
        (DampSummary::SCHEMA_NAME, DampSummary::JSON_SCHEMA),
        (KickPlanSample::SCHEMA_NAME, KickPlanSample::JSON_SCHEMA),
        (KickSwitch::SCHEMA_NAME, KickSwitch::JSON_SCHEMA),
        (KickSummary::SCHEMA_NAME, KickSummary::JSON_SCHEMA),
        (IlcSample::SCHEMA_NAME, IlcSample::JSON_SCHEMA),
        (IlcIteration::SCHEMA_NAME, IlcIteration::JSON_SCHEMA),
        (EnergySample::SCHEMA_NAME, EnergySample::JSON_SCHEMA),
        (EnergySummary::SCHEMA_NAME, EnergySummary::JSON_SCHEMA),
        (EnergyCostSample::SCHEMA_NAME, EnergyCostSample::JSON_SCHEMA),
        (ThrowPlanSample::SCHEMA_NAME, ThrowPlanSample::JSON_SCHEMA),
        (ThrowSummary::SCHEMA_NAME, ThrowSummary::JSON_SCHEMA),
    ];
    let summary = for_each_message(&path, |m| {
        let (_, schema) = known.iter().find(|(s, _)| *s == m.schema_name).unwrap();
        assert_eq!(m.schema, schema.as_bytes(), "{}", m.schema_name);
        let schema: Value = serde_json::from_slice(m.schema).unwrap();
        let instance: Value = serde_json::from_slice(m.data).unwrap();
        let v = jsonschema::validator_for(&schema).unwrap();
        let errs = errors(&v, &instance);
        assert!(
            errs.is_empty(),
            "{} on {}: {errs:?}",
            m.schema_name,
            m.topic
        );
        assert_eq!(m.schema_version, Some(1));
        n += 1;
    })
    .unwrap();
    assert_eq!(n, 16);
    assert_eq!(summary.topics.len(), 16);
    assert_eq!(vsa_log::messages::KNOWN_SCHEMAS.len(), 18);
}

fn full_loop_timing() -> vsa_log::LoopTiming {
    vsa_log::LoopTiming {
        timestamp: TS,
        tick: 12_345,
        period_secs: Some(0.001_02),
        late_secs: 4.5e-5,
        read_secs: 2.1e-4,
        control_secs: 3e-6,
        write_secs: 1.1e-4,
        overrun: false,
    }
}

#[test]
fn vsa_loop_timing_conforms() {
    use vsa_log::LoopTiming;
    assert_versioned::<LoopTiming>();
    assert_valid(&full_loop_timing());
    assert_no_drift(&full_loop_timing(), &[]);
    // The first tick has no period: absent, not null.
    let first = LoopTiming {
        tick: 0,
        period_secs: None,
        overrun: true,
        ..full_loop_timing()
    };
    let v = assert_valid(&first);
    assert!(v.get("period_secs").is_none(), "{v}");
    let mut bad = serde_json::to_value(full_loop_timing()).unwrap();
    bad["period_secs"] = Value::Null;
    assert_invalid::<LoopTiming>(bad);
    let mut bad = serde_json::to_value(full_loop_timing()).unwrap();
    bad["read_secs"] = json!(-1e-6);
    assert_invalid::<LoopTiming>(bad);
    let mut bad = serde_json::to_value(full_loop_timing()).unwrap();
    bad["overrun"] = json!(1);
    assert_invalid::<LoopTiming>(bad);
    // It is known to readers, and a recorded one validates against the schema in the file.
    assert!(
        vsa_log::messages::KNOWN_SCHEMAS
            .contains(&(LoopTiming::SCHEMA_NAME, LoopTiming::SCHEMA_VERSION))
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("timing.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let ch = rec
        .channel::<LoopTiming>("/damp/switching/loop_timing")
        .unwrap();
    rec.write(ch, 12_345_000_000, &full_loop_timing()).unwrap();
    rec.finish().unwrap();
    let back = vsa_log::read_topic::<LoopTiming>(&path, "/damp/switching/loop_timing").unwrap();
    assert_eq!(back.messages.len(), 1);
    assert_eq!(back.messages[0].message, full_loop_timing());
}

fn full_play_summary() -> vsa_log::PlaySummary {
    vsa_log::PlaySummary {
        timestamp: TS,
        program: "motors.csv".into(),
        mode: "motors".into(),
        joints: 2,
        rows: 101,
        duration_secs: 1.0,
        rate_hz: 200.0,
        device: "virtual".into(),
        ticks: 201,
        missed_ticks: 1,
        overruns: 3,
        max_deflection_rad: Some(0.12),
        completed: true,
        stop: "completed".into(),
    }
}

#[test]
fn vsa_play_summary_conforms() {
    use vsa_log::PlaySummary;
    assert_versioned::<PlaySummary>();
    assert_valid(&full_play_summary());
    assert_no_drift(&full_play_summary(), &[]);
    let none = PlaySummary {
        max_deflection_rad: None,
        ..full_play_summary()
    };
    let v = assert_valid(&none);
    assert!(v.get("max_deflection_rad").is_none(), "{v}");
    let mut bad = serde_json::to_value(full_play_summary()).unwrap();
    bad["mode"] = json!("torque");
    assert_invalid::<PlaySummary>(bad);
    let mut bad = serde_json::to_value(full_play_summary()).unwrap();
    bad["rate_hz"] = json!(0.0);
    assert_invalid::<PlaySummary>(bad);
    assert!(
        vsa_log::messages::KNOWN_SCHEMAS
            .contains(&(PlaySummary::SCHEMA_NAME, PlaySummary::SCHEMA_VERSION))
    );
}
