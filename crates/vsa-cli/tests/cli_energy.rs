//! `vsa energy` end to end (issue 13 item 7): the optimum and the saving in `--json`, the
//! simulated cycle's measured J₁/J₂ against the computed ones, the log read back, a CSV
//! trajectory, the qbmove preset, and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use serde_json::Value;
use vsa_log::{EnergySample, EnergySummary, LoopTiming, read_summary, read_topic};

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vsa"))
        .arg("energy")
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn json_run(args: &[&str], dir: &Path) -> Value {
    let mut a = args.to_vec();
    a.push("--json");
    let (code, out, err) = vsa(&a, dir);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Every joint's measured J₁ and J₂ within 5 % of the computed ones.
fn assert_agreement(v: &Value) {
    let sim = &v["simulation"];
    assert_eq!(sim["within_5_percent"], true, "{v}");
    assert!(f(&sim["max_relative_deviation"]) <= 0.05);
    for (name, j) in v["joints"].as_object().unwrap() {
        let s = &j["simulated"];
        for (m, c) in [
            ("measured_j1", "computed_j1"),
            ("measured_j2", "computed_j2"),
        ] {
            let (m, c) = (f(&s[m]), f(&s[c]));
            assert!((m - c).abs() <= 0.05 * c, "{name}: {m} vs {c}");
        }
        assert!(f(&s["rms_current_a"]) > 0.0);
    }
}

#[test]
fn the_default_is_table_2_with_j1_and_the_simulation_measures_what_was_computed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let v = json_run(&["--out", "two_link.mcap"], d);
    let k1 = f(&v["joints"]["joint_1"]["optimal_stiffness_nm_per_rad"]);
    let k2 = f(&v["joints"]["joint_2"]["optimal_stiffness_nm_per_rad"]);
    // The derivation for point masses, horizontal: about (0.67, 0.035), 58 %.
    assert!((k1 - 0.67).abs() < 0.01, "{k1}");
    assert!((k2 - 0.0352).abs() < 0.001, "{k2}");
    let saving = f(&v["saving_vs_rigid"]);
    assert!((saving - 0.584).abs() < 0.005, "{saving}");
    // The saving is the costs' (a fraction), recomputable from the report.
    let (mut best, mut rigid) = (0.0, 0.0);
    for j in v["joints"].as_object().unwrap().values() {
        best += f(&j["cost_at_optimum"]);
        rigid += f(&j["cost_rigid"]);
        assert!(j["cost_at_optimum"].as_f64() <= j["cost_at_k_min"].as_f64());
        assert!(j["cost_at_optimum"].as_f64() <= j["cost_at_k_max"].as_f64());
        assert!(j.get("optimal_preload_rad").is_none());
    }
    assert!((saving - (1.0 - best / rigid)).abs() < 1e-12);
    assert_eq!(v["index"], "j1");
    assert_eq!(v["actuation"], "sea");
    assert_agreement(&v);
    // The log: the measured cycle per joint, the summary, the log lines, the config.
    let path = d.join("two_link.mcap");
    let s = read_summary(&path).unwrap();
    assert_eq!(s.topics["/energy/joint_1"].message_count, 2000);
    assert_eq!(s.topics["/energy/joint_2"].message_count, 2000);
    assert_eq!(s.topics["/energy/summary"].message_count, 1);
    assert!(s.topics["/log"].message_count >= 3);
    let sum = read_topic::<EnergySummary>(&path, "/energy/summary").unwrap();
    let m = &sum.messages[0].message;
    assert_eq!(m.joints.len(), 2);
    assert!((m.joints[0].stiffness_nm_per_rad - k1).abs() < 1e-12);
    assert!(
        (m.joints[1].measured_j1 - f(&v["joints"]["joint_2"]["simulated"]["measured_j1"])).abs()
            < 1e-15
    );
    // J₂ and the RMS current of eq. (64) recomputed from the logged samples.
    let samples = read_topic::<EnergySample>(&path, "/energy/joint_1").unwrap();
    let dt = f(&v["period_secs"]) / 2000.0;
    let j2: f64 = samples
        .messages
        .iter()
        .map(|m| m.message.motor_torque_nm.powi(2) * dt)
        .sum();
    assert!((j2 - m.joints[0].measured_j2).abs() < 1e-3 * m.joints[0].measured_j2);
    let i_rms = (samples
        .messages
        .iter()
        .map(|m| m.message.motor_current_a.powi(2) * dt)
        .sum::<f64>()
        / f(&v["period_secs"]))
    .sqrt();
    assert!((i_rms - m.joints[0].rms_current_a).abs() < 1e-3 * i_rms);
    let x = &samples.messages[100].message;
    assert!((x.motor_current_a - x.motor_torque_nm / 18.4e-3).abs() < 1e-12);
    assert!((x.motor_power_w - x.motor_torque_nm * x.motor_velocity_rad_per_sec).abs() < 1e-15);
    // Every control step of the measured cycle (the default's 8000 RK4 steps per cycle, the
    // last of its cycles) on the simulated clock: one RK4 step apart, on time, every part 0 s.
    assert_eq!(
        s.topics["/energy/loop_timing"].schema_name,
        "vsa.LoopTiming"
    );
    let steps = 8000_u64;
    let cycles = v["simulation"]["cycles"].as_u64().unwrap();
    let h = f(&v["period_secs"]) / steps as f64;
    let t = read_topic::<LoopTiming>(&path, "/energy/loop_timing").unwrap();
    assert_eq!(
        t.messages.len() as u64,
        steps,
        "one message per step of the cycle"
    );
    for (i, m) in t.messages.iter().enumerate() {
        let k = (cycles - 1) * steps + i as u64;
        assert_eq!(m.message.tick, k);
        assert_eq!(
            m.log_time_ns,
            (i as f64 * h * 1e9).round() as u64,
            "step {i}"
        );
        assert_eq!(m.message.timestamp.to_ns(), m.log_time_ns);
        assert_eq!(m.message.period_secs, (k > 0).then_some(h), "step {i}");
        let m = &m.message;
        assert_eq!(
            (m.late_secs, m.read_secs, m.control_secs, m.write_secs),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert!(!m.overrun);
    }
    // The table.
    let (code, out, _) = vsa(&["--out", "t.mcap"], d);
    assert_eq!(code, 0);
    assert!(
        out.contains("saving against the rigid actuator: 58.4 %"),
        "{out}"
    );
    assert!(out.contains("within 5 %"), "{out}");
}

#[test]
fn pea_and_j2_and_the_single_joint_agree_with_their_simulations() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for args in [
        vec!["--actuation", "pea", "--index", "j2"],
        vec!["--actuation", "pea", "--index", "j1"],
        vec!["--index", "j2"],
        vec!["--model", "single-joint"],
        vec![
            "--model",
            "single-joint",
            "--actuation",
            "pea",
            "--amplitude",
            "0.3",
        ],
    ] {
        let mut a = args.clone();
        a.extend(["--out", "x.mcap"]);
        let v = json_run(&a, d);
        assert_agreement(&v);
        let s = f(&v["saving_vs_rigid"]);
        assert!((0.0..=1.0).contains(&s), "{args:?}: {s}");
        if args.contains(&"pea") {
            assert!(v["joints"]["joint_1"]["optimal_preload_rad"].is_number());
        }
    }
    // The PEA on the horizontal single joint at small amplitude: K̂ → ω²M (§3.4.1), and the
    // spring carries almost all the torque.
    let v = json_run(
        &[
            "--model",
            "single-joint",
            "--actuation",
            "pea",
            "--gravity",
            "0",
            "--amplitude",
            "0.05",
            "--out",
            "p.mcap",
        ],
        d,
    );
    let k = f(&v["joints"]["joint_1"]["optimal_stiffness_nm_per_rad"]);
    let expected = 25.0 * 0.135 * 0.01;
    assert!((k - expected).abs() < 1e-3 * expected, "{k} vs {expected}");
    assert!(f(&v["saving_vs_rigid"]) > 0.999);
}

fn write_cycle_csv(path: &Path, n: usize, extra_closing_row: bool, ramp: bool) {
    let w = 4.5_f64;
    let t_period = std::f64::consts::TAU / w;
    let mut s = String::from("time_secs,q_joint_1,q_joint_2\n");
    let rows = if extra_closing_row { n + 1 } else { n };
    for i in 0..rows {
        let t = i as f64 * t_period / n as f64;
        let (q1, q2) = if ramp {
            (1.5 + 0.45 * t, 0.1 + t)
        } else {
            (0.45 * (w * t).cos() + 1.5, 1.5 * (w * t).cos() + 0.1)
        };
        writeln!(s, "{t},{q1},{q2}").unwrap();
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_csv_cycle_gives_the_sinusoids_answer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sin = json_run(&["--out", "s.mcap"], d);
    for closing in [false, true] {
        write_cycle_csv(&d.join("cycle.csv"), 333, closing, false);
        let v = json_run(&["--trajectory-csv", "cycle.csv", "--out", "c.mcap"], d);
        assert_eq!(v["trajectory"]["source"], "csv");
        assert_eq!(v["trajectory"]["samples"], 333);
        for r in v["trajectory"]["fit_residual_rad"].as_array().unwrap() {
            assert!(f(r) < 1e-12, "{r}");
        }
        assert!((f(&v["period_secs"]) - f(&sin["period_secs"])).abs() < 1e-12);
        for j in ["joint_1", "joint_2"] {
            let a = f(&v["joints"][j]["optimal_stiffness_nm_per_rad"]);
            let b = f(&sin["joints"][j]["optimal_stiffness_nm_per_rad"]);
            assert!((a - b).abs() < 1e-9 * b, "{j}: {a} vs {b}");
        }
        assert_agreement(&v);
    }
    // Not periodic: a ramp does not close.
    write_cycle_csv(&d.join("ramp.csv"), 200, false, true);
    let (code, _, err) = vsa(&["--trajectory-csv", "ramp.csv"], d);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("trajectory_csv") && err.contains("not a smooth periodic cycle"),
        "{err}"
    );
    assert!(
        !d.join("energy.mcap").exists(),
        "nothing is written on bad input"
    );
    // Too short, a wrong header, uneven times, a sinusoid given with the CSV.
    write_cycle_csv(&d.join("short.csv"), 10, false, false);
    std::fs::write(d.join("header.csv"), "t,q1,q2\n0,1,2\n").unwrap();
    std::fs::write(
        d.join("uneven.csv"),
        (0..40)
            .map(|i| {
                let t = if i == 7 { 0.071 } else { 0.01 * i as f64 };
                format!("{t},{},{}\n", (t * 5.0).sin(), (t * 5.0).cos())
            })
            .fold("time_secs,a,b\n".to_owned(), |s, l| s + &l),
    )
    .unwrap();
    for (args, needle) in [
        (vec!["--trajectory-csv", "short.csv"], "at least 16"),
        (vec!["--trajectory-csv", "header.csv"], "time_secs"),
        (
            vec!["--trajectory-csv", "uneven.csv"],
            "not uniformly sampled",
        ),
        (vec!["--trajectory-csv", "missing.csv"], "cannot be read"),
        (
            vec!["--trajectory-csv", "short.csv", "--omega", "3"],
            "omega_rad_per_sec",
        ),
    ] {
        let (code, _, err) = vsa(&args, d);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn the_qbmove_preset_is_an_answer_for_qbmove_users() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A horizontal single joint of 0.09 kg m² swinging 0.3 rad at 8 rad/s: the best constant
    // preset lies inside the qbmove's range.
    let v = json_run(
        &[
            "--model",
            "single-joint",
            "--spring",
            "qbmove",
            "--mass",
            "1.0",
            "--length",
            "0.3",
            "--amplitude",
            "0.3",
            "--omega",
            "8",
            "--gravity",
            "0",
            "--out",
            "q.mcap",
        ],
        d,
    );
    let j = &v["joints"]["joint_1"];
    let preset = f(&j["optimal_preset_rad"]);
    assert!(
        preset > 0.05 && preset < 0.55,
        "an interior preset: {preset}"
    );
    let k = f(&j["optimal_stiffness_nm_per_rad"]);
    assert!(
        k > 0.8 && k < 7.7,
        "between the softest and the stiffest qbmove: {k}"
    );
    // The optimum is no worse than the stiffest preset, and the report's saving says by how
    // much.
    let (opt, stiff) = (f(&j["cost_at_optimum"]), f(&j["cost_at_k_max"]));
    assert!(opt <= stiff);
    assert!((f(&j["saving_vs_stiffest_preset"]) - (1.0 - opt / stiff)).abs() < 1e-12);
    assert!(f(&v["saving_vs_stiffest_preset"]) > 0.3, "{v}");
    // The qbmove at d̂ runs on the simulator and measures what the nonlinear cost says.
    assert_agreement(&v);
    let s = read_summary(d.join("q.mcap")).unwrap();
    assert_eq!(s.topics["/energy/joint_1"].message_count, 2000);
    let sum = read_topic::<EnergySummary>(d.join("q.mcap"), "/energy/summary").unwrap();
    assert_eq!(sum.messages[0].message.spring, "qbmove");
    assert_eq!(sum.messages[0].message.joints[0].preset_rad, Some(preset));
    // In parallel: the same joint agrees too; on Table 2's arm the qbmove's stiffening spring
    // would need hundreds of N m, which the torque limit refuses before anything runs.
    let v = json_run(
        &[
            "--model",
            "single-joint",
            "--spring",
            "qbmove",
            "--actuation",
            "pea",
            "--mass",
            "1.0",
            "--length",
            "0.3",
            "--amplitude",
            "0.3",
            "--omega",
            "8",
            "--gravity",
            "0",
            "--out",
            "qp.mcap",
        ],
        d,
    );
    assert_agreement(&v);
    assert!(v["joints"]["joint_1"]["optimal_preload_rad"].is_number());
    let (code, _, err) = vsa(
        &[
            "--spring",
            "qbmove",
            "--actuation",
            "pea",
            "--out",
            "no.mcap",
        ],
        d,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("torque_limit_nm") && err.contains("with the optimal spring"),
        "{err}"
    );
    assert!(!d.join("no.mcap").exists());
}

#[test]
fn bad_input_is_a_usage_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, key) in [
        (vec!["--k-min", "0"], "k_min_nm_per_rad"),
        (vec!["--k-min", "-1"], "k_min_nm_per_rad"),
        (vec!["--k-min", "2", "--k-max", "1"], "k_max_nm_per_rad"),
        (vec!["--mass", "0.3"], "mass_kg"),
        (vec!["--mass", "0.3,-1"], "mass_kg"),
        (vec!["--omega", "0"], "omega_rad_per_sec"),
        (vec!["--amplitude", "0,0"], "amplitude_rad"),
        (vec!["--cycles", "0"], "cycles"),
        (vec!["--steps-per-cycle", "10"], "steps_per_cycle"),
        (
            vec!["--csv-harmonics", "0", "--trajectory-csv", "x.csv"],
            "csv_harmonics",
        ),
        (vec!["--torque-limit", "0.01"], "torque_limit_nm"),
        (vec!["--omega", "60"], "torque_limit_nm"),
        (vec!["--steps-per-cycle", "2000"], "steps_per_cycle"),
    ] {
        let (code, out, err) = vsa(&args, d);
        assert_eq!(code, 2, "{args:?}: {out} {err}");
        assert!(err.contains(key), "{args:?}: {err}");
    }
    assert!(
        !d.join("energy.mcap").exists(),
        "nothing is written on bad input"
    );
}

#[test]
fn print_config_round_trips_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, toml, _) = vsa(
        &[
            "--actuation",
            "pea",
            "--model",
            "single-joint",
            "--print-config",
        ],
        d,
    );
    assert_eq!(code, 0);
    assert!(toml.contains("actuation = \"pea\""), "{toml}");
    assert!(toml.contains("mass_kg = [0.135]"), "{toml}");
    std::fs::write(d.join("e.toml"), &toml).unwrap();
    let a = json_run(&["--config", "e.toml"], d);
    let b = json_run(&["--actuation", "pea", "--model", "single-joint"], d);
    assert_eq!(a["joints"], b["joints"]);
    std::fs::write(d.join("bad.toml"), "stiffness = 3\n").unwrap();
    let (code, _, err) = vsa(&["--config", "bad.toml"], d);
    assert_eq!(code, 2);
    assert!(err.contains("stiffness"), "{err}");
}

#[test]
fn vsa_energy_sweep_writes_the_maps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, out, err) = vsa(
        &[
            "sweep",
            "--amplitude-samples",
            "4",
            "--omega-samples",
            "5",
            "--csv",
            "m.csv",
            "--png",
            "m.png",
            "--json",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let maps = v["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 8, "SEA/PEA × J1/J2 × gravity/horizontal");
    assert_eq!(v["csv_rows"], 8 * 4 * 5);
    let csv = std::fs::read_to_string(d.join("m.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 4 * 5);
    assert!(std::fs::metadata(d.join("m.png")).unwrap().len() > 10_000);
    let (code, _, err) = vsa(&["sweep", "--k-min", "0"], d);
    assert_eq!(code, 2);
    assert!(err.contains("k_min_nm_per_rad"), "{err}");
}

#[test]
fn an_interrupted_run_still_finalizes_its_log() {
    use std::sync::atomic::AtomicBool;
    use vsa_cli::experiments::energy::{EnergyConfig, run};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped.mcap");
    let cfg = EnergyConfig {
        out: Some(out.clone()),
        ..EnergyConfig::default()
    };
    let res = cfg.resolve().unwrap();
    let r = run(&res, &AtomicBool::new(true), &mut ()).unwrap();
    assert!(r.interrupted && !r.completed, "{r:?}");
    assert!(r.simulation.is_none());
    // The optimum is in the report all the same, and the log is a finished file with the
    // configuration and the optimum's lines.
    assert!(r.joints["joint_1"].answer.optimal_stiffness_nm_per_rad > 0.0);
    let s = read_summary(&out).unwrap();
    assert!(s.topics["/log"].message_count >= 2);
    assert!(
        !s.topics.contains_key("/energy/summary") || s.topics["/energy/summary"].message_count == 0
    );
}
