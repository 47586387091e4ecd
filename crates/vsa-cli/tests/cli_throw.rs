//! `vsa throw` end to end (issue 14 item 4): a small run (two SEA presets, 60 iterations per
//! start) with its JSON, its executed-vs-planned agreement and motor speeds, the log read back
//! and the PNG; bad input refused with exit 2 and nothing written; `--print-config` a fixed
//! point.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use serde_json::Value;
use vsa_log::{
    JointStates, Log, LoopTiming, ThrowPlanSample, ThrowSummary, read_summary, read_topic,
};

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vsa"))
        .arg("throw")
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The small settings: T = 1 s in 200 steps (the planner's RK4 needs at least 124), the SEA at
/// two presets, 60 iterations per start.
const SMALL: [&str; 8] = [
    "--steps",
    "200",
    "--sea-presets",
    "0.431,0.575",
    "--max-iterations",
    "60",
    "--out",
    "t.mcap",
];

fn pixels(path: &Path) -> Vec<[u8; 3]> {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("open"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).expect("decodes");
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    buf[..frame.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

#[test]
fn a_small_throw_plans_executes_logs_and_plots() {
    let dir = common::tmp();
    let d = dir.path();
    let mut args = SMALL.to_vec();
    args.extend(["--json", "--iterations"]);
    let (code, out, err) = vsa(&args, d);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let (vsa_, sea, rigid) = (&v["vsa"], &v["sea"], &v["rigid"]);
    let (dv, ds, dr) = (
        f(&vsa_["distance_m"]),
        f(&sea["distance_m"]),
        f(&rigid["distance_m"]),
    );
    // At these settings (measured): VSA ≈ 8.9 m, the best SEA ≈ 6.2 m, rigid ≈ 1.2 m.
    assert!(dv >= ds, "vsa {dv} < sea {ds}");
    assert!(ds > dr && dv > dr, "rigid {dr} vs {dv}, {ds}");
    assert!(f(&vsa_["planned_distance_m"]) >= f(&sea["planned_distance_m"]));
    // The rigid arm is kinematic: its distance is the planned one.
    assert_eq!(rigid["execution"], "kinematic");
    assert_eq!(dr, f(&rigid["planned_distance_m"]));
    assert!(rigid.get("rms_link_error_rad").is_none());
    let bound = f(&v["motor_speed_bound_rad_per_sec"]);
    assert!(bound <= 8.0 + 1e-9, "{bound}");
    // Executed vs planned: the planner's one RK4 step per 5 ms period against the simulator's
    // 1 ms steps. Measured here: VSA 0.8 %, SEA 1.3 % (at the defaults: 0.9 %, 0.5 %).
    for (name, a, tol) in [("vsa", vsa_, 0.02), ("sea", sea, 0.05)] {
        assert_eq!(a["execution"], "simulator", "{name}");
        assert_eq!(a["execution_stop"], "completed", "{name}");
        let (exec, plan) = (f(&a["distance_m"]), f(&a["planned_distance_m"]));
        assert!(
            (exec - plan).abs() <= tol * plan.abs(),
            "{name}: executed {exec} vs planned {plan}"
        );
        let rms = f(&a["rms_link_error_rad"]);
        assert!(rms <= 0.02, "{name}: RMS link error {rms}");
        let speed = f(&a["max_motor_speed_rad_per_sec"]);
        assert!(speed > 0.0 && speed <= 8.0 + 1e-6, "{name}: {speed} rad/s");
        assert!(a["iterations"].as_u64().unwrap() >= 1);
        // The plan stays where the planner's one RK4 step per period is stable.
        assert_eq!(
            a["within_stability_bound"], true,
            "{name}: {}",
            a["max_omega_h"]
        );
        assert!(f(&a["max_omega_h"]) <= 2.8);
    }
    // The VSA leaves the minimum preset; the SEA reports every preset, the best is its own.
    assert!(f(&vsa_["max_preset_rad"]) > 0.1);
    assert!(f(&vsa_["max_preset_command_rad"]) >= f(&vsa_["max_preset_rad"]) - 1e-9);
    let presets = sea["presets"].as_array().unwrap();
    assert_eq!(presets.len(), 2);
    let best = presets
        .iter()
        .max_by(|a, b| f(&a["distance_m"]).total_cmp(&f(&b["distance_m"])))
        .unwrap();
    assert_eq!(sea["preset_rad"], best["preset_rad"]);
    assert_eq!(f(&sea["planned_distance_m"]), f(&best["distance_m"]));
    assert_eq!(v["bandwidths"]["kind"], "bound");
    // Progress per start: 3 per SEA preset, 2·3 + the warm start for the VSA, 3 for rigid.
    let progress = v["progress"].as_array().unwrap();
    assert_eq!(progress.len(), 6 + 7 + 3);
    // Progress per iteration (`--iterations`): a line for every iteration of every start (the
    // accepted ones and those whose line search raised the regularization), then the start's.
    let iteration_lines = err.lines().filter(|l| l.contains(" iteration ")).count();
    let accepted: u64 = progress
        .iter()
        .map(|p| p["iterations"].as_u64().unwrap())
        .sum();
    assert!(
        iteration_lines as u64 >= accepted && accepted > 0,
        "{iteration_lines} vs {accepted}"
    );
    assert_eq!(
        err.lines()
            .filter(|l| l.contains(" iterations, cost "))
            .count(),
        progress.len()
    );

    // The log: plans, executed states, summaries, /log, the config.
    let log = d.join("t.mcap");
    let summary = read_summary(&log).unwrap();
    let config = summary.config().expect("config record");
    assert!(
        config
            .get("toml")
            .is_some_and(|t| t.contains("steps = 200"))
    );
    let sums = read_topic::<ThrowSummary>(&log, "/throw/summary").unwrap();
    let variants: Vec<_> = sums
        .messages
        .iter()
        .map(|m| m.message.variant.to_string())
        .collect();
    assert_eq!(variants, ["vsa", "sea", "rigid"]);
    let s_vsa = &sums.messages[0].message;
    assert_eq!(s_vsa.executed_distance_m, Some(dv));
    assert_eq!(s_vsa.execution, "simulator");
    assert_eq!(sums.messages[2].message.execution, "kinematic");
    for variant in ["vsa", "sea", "rigid"] {
        let plan = read_topic::<ThrowPlanSample>(&log, &format!("/throw/{variant}/plan")).unwrap();
        assert_eq!(plan.messages.len(), 2 * 201, "{variant}");
    }
    for variant in ["vsa", "sea"] {
        for j in 1..=2 {
            let js = read_topic::<JointStates>(
                &log,
                &format!("/throw/{variant}/sim/joint_{j}/joint_states"),
            )
            .unwrap();
            assert_eq!(js.messages.len(), 201, "{variant} joint {j}");
        }
    }
    // Every tick's timing on the simulator's clock: the period is h = T/steps = 5 ms, on time,
    // every part 0 s.
    let h_secs = f(&v["horizon_secs"]) / 200.0;
    assert_eq!(
        summary.topics["/throw/vsa/loop_timing"].schema_name,
        "vsa.LoopTiming"
    );
    assert!(!summary.topics.contains_key("/throw/rigid/loop_timing"));
    for variant in ["vsa", "sea"] {
        let t = read_topic::<LoopTiming>(&log, &format!("/throw/{variant}/loop_timing")).unwrap();
        assert_eq!(t.messages.len(), 201, "{variant}: one message per tick");
        for (k, m) in t.messages.iter().enumerate() {
            assert_eq!(m.log_time_ns, k as u64 * 5_000_000, "{variant} tick {k}");
            let m = &m.message;
            assert_eq!(m.tick, k as u64);
            match m.period_secs {
                None => assert_eq!(k, 0, "{variant}"),
                Some(p) => assert!(k > 0 && (p - h_secs).abs() < 1e-12, "{variant} {k}: {p}"),
            }
            assert_eq!(
                (m.late_secs, m.read_secs, m.control_secs, m.write_secs),
                (0.0, 0.0, 0.0, 0.0),
                "{variant} tick {k}"
            );
            assert!(!m.overrun);
        }
    }
    let lines = read_topic::<Log>(&log, "/log").unwrap();
    assert!(lines.messages.len() >= 16);

    // The PNG: drawn, not blank, with the VSA's colour.
    let px = pixels(&d.join("t.png"));
    let ink = px.iter().filter(|p| **p != [255, 255, 255]).count();
    assert!(
        ink * 20 > px.len(),
        "only {ink} of {} pixels drawn",
        px.len()
    );
    assert!(px.iter().filter(|p| **p == [31, 119, 180]).count() > 500);
}

#[test]
fn bad_input_is_a_usage_error_naming_the_key_and_writes_nothing() {
    let dir = common::tmp();
    let d = dir.path();
    std::fs::write(d.join("bad.toml"), "stepz = 3\n").unwrap();
    for (args, key) in [
        (vec!["--config", "bad.toml"], "stepz"),
        (vec!["--upper-length", "-0.1"], "upper_length_m"),
        (vec!["--preset-speed-share", "1.5"], "preset_speed_share"),
        (vec!["--steps", "50"], "steps"),
        (vec!["--sea-presets", "0.1,0.9"], "sea_presets"),
    ] {
        let mut a = args.clone();
        a.extend(["--out", "x.mcap"]);
        let (code, _, err) = vsa(&a, d);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(key), "{args:?}: {err}");
        assert!(
            !d.join("x.mcap").exists() && !d.join("x.png").exists(),
            "{args:?}"
        );
    }
    let (code, _, err) = vsa(&["--preset-speed-share", "1.5"], d);
    assert_eq!(code, 2);
    assert!(
        err.contains("1.5") && err.contains("0") && err.contains("1"),
        "{err}"
    );
    // Nothing but the bad file in the folder.
    assert_eq!(std::fs::read_dir(d).unwrap().count(), 1);
}

#[test]
fn print_config_round_trips() {
    let dir = common::tmp();
    let d = dir.path();
    let (code, printed, err) = vsa(
        &["--print-config", "--bandwidth", "paper", "--steps", "300"],
        d,
    );
    assert_eq!(code, 0, "{err}");
    let t: toml::Table = printed.parse().unwrap();
    assert_eq!(t["bandwidth"].as_str(), Some("paper"));
    assert_eq!(t["steps"].as_integer(), Some(300));
    assert_eq!(t["sea_presets"].as_array().map(Vec::len), Some(5));
    assert_eq!(t["variants"].as_array().map(Vec::len), Some(3));
    assert_eq!(t["plot"].as_str(), Some("throw.png"));
    std::fs::write(d.join("p.toml"), &printed).unwrap();
    let (code, again, err) = vsa(&["--config", "p.toml", "--print-config"], d);
    assert_eq!(code, 0, "{err}");
    assert_eq!(again, printed);
    let (code, defaults, _) = vsa(&["--print-config"], d);
    assert_eq!(code, 0);
    assert_ne!(defaults, printed);
    assert_eq!(
        std::fs::read_dir(d).unwrap().count(),
        1,
        "print-config writes nothing"
    );
}
