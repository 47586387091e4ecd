//! `vsa damp` end to end: the real binary, its JSON, its exit codes and the MCAP it writes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{ctrl_c, finalized_summary, json, out_arg, run, stderr, tmp, vsa};

/// What a log holds: topic → (schema name, message count) from the summary, every message
/// decoded, and the metadata record names.
struct Log {
    topics: BTreeMap<String, (String, u64)>,
    messages: Vec<(String, Value)>,
    metadata: Vec<String>,
}

fn read_mcap(path: &Path) -> Log {
    let bytes = std::fs::read(path).expect("log exists");
    let summary = finalized_summary(path);
    let stats = summary.stats.as_ref().expect("statistics");
    let mut topics = BTreeMap::new();
    for (id, ch) in &summary.channels {
        let schema = ch
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        topics.insert(ch.topic.clone(), (schema, n));
    }
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        let v: Value = serde_json::from_slice(&m.data).expect("JSON payload");
        messages.push((m.channel.topic.clone(), v));
    }
    let metadata = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.clone())
        .collect();
    Log {
        topics,
        messages,
        metadata,
    }
}

#[test]
fn default_run_reproduces_the_paper_and_writes_a_complete_log() {
    let dir = tmp();
    let out = out_arg(dir.path(), "damp.mcap");
    let o = run(&["damp", "--json", "--out", &out]);
    let v = json(&o);
    assert_eq!(v["experiment"], "damp");
    let laws = v["laws"].as_object().expect("laws object");
    let names: Vec<&str> = laws.keys().map(String::as_str).collect();
    assert_eq!(names, ["anticipated", "kmax", "kmin", "pid", "switching"]);
    for (law, paper) in [("kmin", 2.06), ("kmax", 2.18), ("switching", 0.93)] {
        let t = laws[law]["settling_time_secs"].as_f64().expect("settled");
        assert!(
            (t - paper).abs() / paper <= 0.10,
            "{law}: {t} vs paper {paper}"
        );
        assert_eq!(laws[law]["paper_settling_time_secs"].as_f64(), Some(paper));
    }
    // Default actuation is instant, so the anticipated law's default horizon is 0: eq. (23).
    assert_eq!(
        laws["anticipated"]["settling_time_secs"],
        laws["switching"]["settling_time_secs"]
    );
    assert!(laws["pid"]["settled"].as_bool().expect("bool"));
    assert_eq!(laws["kmin"]["stiffness_switches"], 0);
    assert!(laws["switching"]["stiffness_switches"].as_u64().expect("n") > 10);

    let Log {
        topics,
        messages,
        metadata,
    } = read_mcap(Path::new(&out));
    assert_eq!(metadata, ["config"]);
    for law in ["kmin", "kmax", "switching", "anticipated", "pid"] {
        let js = &topics[&format!("/damp/{law}/sim/joint_1/joint_states")];
        assert_eq!(js, &("foxglove.JointStates".to_owned(), 5001));
        assert_eq!(
            topics[&format!("/damp/{law}/sim/joint_1/stiffness")].1,
            5001
        );
        assert_eq!(topics[&format!("/damp/{law}/impact")].1, 1);
        let switches = topics[&format!("/damp/{law}/switches")].1;
        assert_eq!(
            switches,
            laws[law]["stiffness_switches"].as_u64().expect("n")
        );
    }
    assert_eq!(topics["/damp/summary"], ("vsa.DampSummary".to_owned(), 5));
    assert_eq!(topics["/log"].1, 0);
    // The summary messages carry the same numbers as the JSON.
    let sw = messages
        .iter()
        .find(|(t, m)| t == "/damp/summary" && m["law"] == "switching")
        .expect("switching summary");
    assert_eq!(
        sw.1["settling_time_secs"],
        laws["switching"]["settling_time_secs"]
    );
    // Joint states are foxglove.JointStates with qbrobotics' joint names; the stiffness preset
    // fraction is not a joint (it is `stiffness_fraction` on the stiffness topic).
    let (_, js) = messages
        .iter()
        .find(|(t, _)| t == "/damp/switching/sim/joint_1/joint_states")
        .expect("joint states");
    let joints: Vec<&str> = js["joints"]
        .as_array()
        .expect("joints")
        .iter()
        .map(|j| j["name"].as_str().expect("name"))
        .collect();
    assert_eq!(joints, ["shaft", "motor_1", "motor_2"]);
    assert!(js["timestamp"]["sec"].is_u64() && js["timestamp"]["nsec"].is_u64());
}

#[test]
fn the_table_is_the_default_output() {
    let dir = tmp();
    let out = out_arg(dir.path(), "t.mcap");
    let o = run(&["damp", "--law", "switching", "--out", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.starts_with("law"), "{text}");
    assert!(
        text.contains("switching") && text.contains("0.894") && text.contains("0.93"),
        "{text}"
    );
    assert!(!text.contains("kmin"));
}

#[test]
fn a_toml_config_is_read_and_flags_override_it() {
    let dir = tmp();
    let cfg = dir.path().join("damp.toml");
    std::fs::write(
        &cfg,
        "law = \"kmax\"\nduration_secs = 1.0\n[impact]\nkind = \"release\"\ndeflection_rad = 0.5\n[plant]\ninertia_kg_m2 = 0.004\n",
    )
    .expect("write config");
    let out = out_arg(dir.path(), "c.mcap");
    let o = run(&[
        "damp",
        "--config",
        cfg.to_str().expect("utf8"),
        "--duration",
        "2",
        "--json",
        "--out",
        &out,
    ]);
    let v = json(&o);
    assert_eq!(v["laws"].as_object().expect("laws").len(), 1);
    assert_eq!(v["laws"]["kmax"]["ticks"], 2001);
    assert_eq!(v["config"]["config"]["duration_secs"], 2.0);
    assert_eq!(v["config"]["config"]["plant"]["inertia_kg_m2"], 0.004);
    assert_eq!(v["config"]["config"]["impact"]["kind"], "release");
    // Not the paper's case any more: no paper column.
    assert!(v["laws"]["kmax"]["paper_settling_time_secs"].is_null());
    // The resolved configuration is in the log.
    let bytes = std::fs::read(&out).expect("log");
    let summary = finalized_summary(Path::new(&out));
    let idx = &summary.metadata_indexes[0];
    let meta = mcap::read::metadata(&bytes, idx).expect("metadata");
    assert!(
        meta.metadata["toml"].contains("duration_secs = 2.0"),
        "{}",
        meta.metadata["toml"]
    );
}

fn assert_usage_error(args: &[&str], must_contain: &[&str]) {
    let dir = tmp();
    let out = dir.path().join("never.mcap");
    let mut full: Vec<&str> = args.to_vec();
    let o_str = out.to_string_lossy().into_owned();
    full.extend(["--out", &o_str]);
    let o = run(&full);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for s in must_contain {
        assert!(err.contains(s), "{args:?}: {s:?} not in {err:?}");
    }
    assert!(!out.exists(), "{args:?}: nothing runs, no log is written");
}

#[test]
fn bad_input_names_the_field_the_value_and_the_range() {
    assert_usage_error(
        &["damp", "--law", "fastest"],
        &["fastest", "kmin", "switching", "all"],
    );
    assert_usage_error(
        &["damp", "--k-min", "2", "--k-max", "1"],
        &["k_min_nm_per_rad = 2", "≤ 1"],
    );
    assert_usage_error(
        &["damp", "--inertia", "-0.1"],
        &["plant.inertia_kg_m2 = -0.1", "> 0"],
    );
    assert_usage_error(&["damp", "--duration", "nan"], &["duration_secs = NaN"]);
    assert_usage_error(&["damp", "--rate", "inf"], &["rate_hz = inf"]);
    assert_usage_error(
        &["damp", "--rate", "5"],
        &["dt_secs = 0.2", "≤ 0.15987", "stability", "--dt"],
    );
    assert_usage_error(
        &["damp", "--dt", "0.01", "--inertia", "1e-5"],
        &["dt_secs = 0.01", "stability"],
    );
    assert_usage_error(&["damp", "--impulse", "inf"], &["impulse_nms = inf"]);
    assert_usage_error(
        &["damp", "--impact", "pulse", "--pulse-duration", "0"],
        &["duration_secs = 0"],
    );
    assert_usage_error(
        &["damp", "--spring", "qbmove", "--k-min", "0.3"],
        &["plant.k_min_nm_per_rad = 0.3", "[0.79"],
    );
    assert_usage_error(&["damp", "--band", "0"], &["band_rad = 0"]);
}

#[test]
fn bad_config_files_name_the_key() {
    let dir = tmp();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "law = \"switching\"\n[plant]\ninertia = 0.1\n").expect("write");
    assert_usage_error(
        &["damp", "--config", cfg.to_str().expect("utf8")],
        &["bad.toml", "unknown field `inertia`"],
    );
    std::fs::write(&cfg, "law = \"quickest\"\n").expect("write");
    assert_usage_error(
        &["damp", "--config", cfg.to_str().expect("utf8")],
        &["quickest", "kmin"],
    );
    assert_usage_error(
        &["damp", "--config", "/no/such/file.toml"],
        &["/no/such/file.toml"],
    );
}

#[test]
fn an_unwritable_output_path_fails_before_anything_runs() {
    let t0 = Instant::now();
    let o = run(&[
        "damp",
        "--out",
        "/no/such/dir/damp.mcap",
        "--duration",
        "1000",
    ]);
    // A usage error like every other bad input (exit 2; it was 1 before issue 9).
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/no/such/dir/damp.mcap"),
        "{}",
        stderr(&o)
    );
    assert!(
        t0.elapsed() < Duration::from_secs(20),
        "failed before running 1000 s per law"
    );
}

#[test]
fn a_run_that_fails_midway_leaves_a_finalized_log() {
    // A qbmove spring hit hard deflects far beyond the step-size check's assumption, stiffens
    // (cosh) and diverges: the simulator reports it at the next read.
    let dir = tmp();
    let out = out_arg(dir.path(), "fail.mcap");
    let o = run(&[
        "damp",
        "--spring",
        "qbmove",
        "--law",
        "kmax",
        "--impulse",
        "2",
        "--json",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("diverged"), "{}", stderr(&o));
    let Log {
        topics, messages, ..
    } = read_mcap(Path::new(&out));
    let n = topics["/damp/kmax/sim/joint_1/joint_states"].1;
    assert!(n > 200 && n < 5001, "recorded up to the failure: {n}");
    assert_eq!(topics["/log"].1, 1);
    let summary = messages
        .iter()
        .find(|(t, _)| t == "/damp/summary")
        .expect("summary");
    assert_eq!(summary.1["completed"], false);
    assert!(summary.1["settling_time_secs"].is_null());
}

#[test]
fn ctrl_c_stops_the_run_and_finalizes_the_log() {
    let dir = tmp();
    let out: PathBuf = dir.path().join("int.mcap");
    let child = vsa()
        .args([
            "damp",
            "--law",
            "switching",
            "--duration",
            "100000",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    std::thread::sleep(Duration::from_millis(1500));
    ctrl_c(&child);
    let t0 = Instant::now();
    let o = child.wait_with_output().expect("wait");
    assert!(t0.elapsed() < Duration::from_secs(30));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("JSON even when interrupted");
    assert_eq!(v["interrupted"], true);
    assert_eq!(v["laws"]["switching"]["stop"], "interrupted");
    let Log { topics, .. } = read_mcap(&out);
    let n = topics["/damp/switching/sim/joint_1/joint_states"].1;
    assert!(n > 100, "{n} samples recorded before the interrupt");
    assert_eq!(topics["/damp/summary"].1, 1);
}

#[test]
fn version_has_the_git_revision_and_help_has_examples() {
    let o = run(&["--version"]);
    let v = String::from_utf8_lossy(&o.stdout);
    assert!(v.starts_with("vsa 0.1.0 ("), "{v}");
    let o = run(&["damp", "--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    assert!(
        h.contains("--duration <SECS>") && h.contains("--out <PATH>") && h.contains("Examples"),
        "{h}"
    );
}
