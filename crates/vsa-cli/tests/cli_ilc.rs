//! `vsa ilc` end to end: the table, `--json` (`error_per_iteration`, `error_reduction`), the
//! log (first and last iteration tracked, one summary per iteration) read back, and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use vsa_log::{IlcIteration, IlcSample, LoopTiming, read_summary, read_topic};

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vsa"))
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

#[test]
fn vsa_ilc_learns_prints_and_logs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, out, err) = vsa(
        &[
            "ilc",
            "--experiment",
            "2",
            "--iterations",
            "6",
            "--json",
            "--out",
            "e2.mcap",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let e: Vec<f64> = v["error_per_iteration"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(e.len(), 6);
    let reduction = v["error_reduction"].as_f64().unwrap();
    assert!((reduction - (1.0 - e[5] / e[0])).abs() < 1e-12);
    assert!(reduction > 0.95, "{e:?}");
    assert_eq!(v["config"]["chain"], 1);
    assert_eq!(
        v["joints"][0]["convergence_factor"]
            .as_f64()
            .map(|x| (x - 0.9).abs() < 1e-9),
        Some(true)
    );
    // The log: one summary per iteration, the first and last trials tracked every tick.
    let path = d.join("e2.mcap");
    let s = read_summary(&path).unwrap();
    assert_eq!(s.topics["/ilc/iterations"].message_count, 6);
    assert_eq!(s.topics["/ilc/first/joint_1"].message_count, 6001);
    assert_eq!(s.topics["/ilc/last/joint_1"].message_count, 6001);
    let it = read_topic::<IlcIteration>(&path, "/ilc/iterations").unwrap();
    for (k, m) in it.messages.iter().enumerate() {
        assert_eq!(m.message.iteration as usize, k);
        assert_eq!(m.log_time_ns, k as u64 * 1_000_000_000);
        assert!((m.message.error_rad.unwrap() - e[k]).abs() < 1e-12);
    }
    let first = read_topic::<IlcSample>(&path, "/ilc/first/joint_1").unwrap();
    let last = read_topic::<IlcSample>(&path, "/ilc/last/joint_1").unwrap();
    assert_eq!(first.messages[0].message.iteration, 0);
    assert_eq!(last.messages[0].message.iteration, 5);
    let mean_abs = |x: &[vsa_log::Stamped<IlcSample>]| {
        x.iter().map(|m| m.message.error_rad.abs()).sum::<f64>() / x.len() as f64
    };
    assert!(mean_abs(&last.messages) < 0.1 * mean_abs(&first.messages));
    let m = &last.messages[1234].message;
    assert!((m.input_rad - m.feedforward_rad - m.feedback_rad).abs() < 1e-12);
    assert!((m.error_rad - (m.desired_rad - m.position_rad)).abs() < 1e-12);
    // The first and the last trial's timing: every tick (6000 periods, 6001 ticks) on the
    // simulator's clock, from the trial's start, 5 ms apart (200 Hz), on time, every part 0 s.
    for which in ["first", "last"] {
        let topic = format!("/ilc/{which}/loop_timing");
        assert_eq!(s.topics[&topic].schema_name, "vsa.LoopTiming");
        let t = read_topic::<LoopTiming>(&path, &topic).unwrap();
        assert_eq!(t.messages.len(), 6002, "{which}: one message per tick");
        for (k, m) in t.messages.iter().enumerate() {
            assert_eq!(m.log_time_ns, k as u64 * 5_000_000, "{which} tick {k}");
            let m = &m.message;
            assert_eq!(m.tick, k as u64);
            match m.period_secs {
                None => assert_eq!(k, 0),
                Some(p) => assert!(k > 0 && (p - 0.005).abs() < 1e-12, "{which} {k}: {p}"),
            }
            assert_eq!(
                (m.late_secs, m.read_secs, m.control_secs, m.write_secs),
                (0.0, 0.0, 0.0, 0.0),
                "{which} tick {k}"
            );
            assert!(!m.overrun);
        }
    }
    // The table.
    let (code, out, _) = vsa(
        &[
            "ilc",
            "--experiment",
            "2",
            "--iterations",
            "3",
            "--out",
            "t.mcap",
        ],
        d,
    );
    assert_eq!(code, 0);
    assert!(
        out.contains("error reduction:") && out.contains("ff/fb"),
        "{out}"
    );
}

#[test]
fn the_literal_law_is_reported_as_a_failed_learning() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = vsa(
        &[
            "ilc",
            "--experiment",
            "2",
            "--iterations",
            "8",
            "--q-filter",
            "0",
            "--json",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{out} {err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["completed"], false);
    assert!(v["stop"].as_str().unwrap().contains("refused"), "{v}");
    let e = v["error_per_iteration"].as_array().unwrap();
    assert!(
        e.last().unwrap().is_null(),
        "the refused trial has no error: {v}"
    );
    assert!(err.contains("learning stopped"), "{err}");
}

#[test]
fn bad_combinations_are_usage_errors_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (args, key) in [
        (vec!["--experiment", "2", "--chain", "2"], "chain"),
        (vec!["--chain", "4"], "chain"),
        (vec!["--experiment", "5"], "experiment"),
        (vec!["--epsilon", "1"], "epsilon"),
        (vec!["--r", "0"], "r_weight"),
        (vec!["--iterations", "0"], "iterations"),
        (vec!["--preset", "0.9"], "preset_rad"),
        (
            vec!["--out", "/nonexistent/dir/i.mcap"],
            "cannot create the log",
        ),
    ] {
        let mut a = vec!["ilc"];
        a.extend(args.iter().copied());
        let (code, _, err) = vsa(&a, dir.path());
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(key), "{args:?}: {err}");
    }
    let (code, out, _) = vsa(&["ilc", "--chain", "3", "--print-config"], dir.path());
    assert_eq!(code, 0);
    assert!(
        out.contains("chain = 3\n") && out.contains("r_weight = 3.0\n"),
        "{out}"
    );
}

#[test]
fn experiment_3_meets_the_bar_at_both_stiffnesses() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = vsa(
        &[
            "ilc",
            "--experiment",
            "3",
            "--iterations",
            "4",
            "--json",
            "--out",
            "e3.mcap",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let impacts = v["impacts"].as_array().unwrap();
    assert_eq!(impacts.len(), 2);
    assert_eq!(impacts[0]["preset_rad"], 0.0);
    assert_eq!(impacts[1]["preset_rad"], 0.44);
    let travel = |i: usize| impacts[i]["bar_travel_m"].as_f64().unwrap();
    assert!(travel(1) > 3.0 * travel(0), "{v}");
    assert_eq!(v["error_per_iteration"].as_array().unwrap().len(), 4);
    let s = read_summary(dir.path().join("e3.mcap")).unwrap();
    for d in ["0.00", "0.44"] {
        assert_eq!(s.topics[&format!("/ilc/d_{d}/iterations")].message_count, 4);
        assert_eq!(
            s.topics[&format!("/ilc/d_{d}/impact/joint_2")].message_count,
            4001
        );
        // The trial into the bar: one timing message per tick (its 4000 periods' ticks).
        assert_eq!(
            s.topics[&format!("/ilc/d_{d}/impact/loop_timing")].message_count,
            4002
        );
    }
}

/// The same experiment through the qbmove driver on the emulated firmware (virtual time).
#[test]
fn vsa_ilc_learns_through_the_driver_on_the_virtual_bus() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = vsa(
        &[
            "ilc",
            "--experiment",
            "2",
            "--iterations",
            "4",
            "--device",
            "virtual",
            "--json",
            "--out",
            "v.mcap",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let e: Vec<f64> = v["error_per_iteration"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(e.windows(2).all(|w| w[1] < w[0]), "{e:?}");
    assert!(e[3] < 0.1 * e[0], "{e:?}");
    let s = read_summary(dir.path().join("v.mcap")).unwrap();
    let config = s.config().unwrap();
    assert_eq!(config.get("device"), Some("virtual"), "{config:?}");
    let (code, _, err) = vsa(
        &["ilc", "--experiment", "3", "--device", "virtual"],
        dir.path(),
    );
    assert_eq!(code, 2);
    assert!(err.contains("device"), "{err}");
}
