//! `vsa play` (issue 15 item 1): a motor program played on the simulated chain and on the
//! virtual bus, logged and read back; a program beyond the limits refused before anything
//! moves; bad programs named by line and column.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use vsa_log::{JointStates, PlaySummary, read_summary, read_topic};

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    common::run_in(args, dir)
}

const TWO: &str = "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad,joint_2.equilibrium_rad,joint_2.preset_rad\n";

#[test]
fn a_program_plays_on_the_simulator_and_the_virtual_bus_and_is_logged() {
    let dir = tempfile::tempdir().unwrap();
    // Mixed modes are refused: one mode per file.
    std::fs::write(dir.path().join("mixed.csv"), format!("{TWO}0,0,0,0,0\n")).unwrap();
    let (code, _, err) = vsa(&["play", "mixed.csv"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("are not joint 2's columns"), "{err}");
    let program = "# two cubes: a swing of the first, the second stiffens\n\
        time_secs,joint_1.equilibrium_rad,joint_1.preset_rad,joint_2.equilibrium_rad,joint_2.preset_rad\n\
        0,0,0,0,0\n0.5,0.5,0.1,0,0.3\n1,0,0.1,0,0.3\n";
    std::fs::write(dir.path().join("p.csv"), program).unwrap();
    for (device, extra, path1, path) in [
        ("sim", vec![], "/play/sim/joint_1", "/play/sim/joint_2"),
        (
            "virtual",
            vec!["--ids", "1,2"],
            "/play/qbmove/1",
            "/play/qbmove/2",
        ),
    ] {
        let out = format!("{device}.mcap");
        let mut args = vec!["play", "p.csv", "--device", device, "--json", "--out", &out];
        args.extend(extra);
        let (code, stdout, err) = vsa(&args, dir.path());
        assert!(code == 0 || code == 3, "{device}: {err}");
        let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(v["completed"], true, "{device}: {v}");
        let s = &v["summary"];
        assert_eq!(
            (s["joints"].as_u64(), s["rows"].as_u64()),
            (Some(2), Some(3))
        );
        // 1 s at 200 Hz: 201 ticks, observed or missed (a late reply on a loaded machine's
        // virtual bus is a missed tick, not observed).
        let missed = s["missed_ticks"].as_u64().unwrap() as usize;
        assert_eq!(
            s["ticks"].as_u64().unwrap() as usize + missed,
            201,
            "{device}"
        );
        let log = dir.path().join(&out);
        let states = read_topic::<JointStates>(&log, &format!("{path}/joint_states")).unwrap();
        assert_eq!(states.messages.len() + missed, 201, "{device}");
        let cmds = read_topic::<JointStates>(&log, &format!("{path}/command")).unwrap();
        // The command at 0.5 s: r = 0, d = 0.3 on joint 2: motors at ±0.3.
        let at_half = cmds
            .messages
            .iter()
            .find(|m| m.log_time_ns == 500_000_000)
            .expect("a command at 0.5 s");
        let m1 = at_half.message.joints[0].position.unwrap();
        assert!((m1 - 0.3).abs() < 1e-12, "{m1}");
        // The first cube followed its swing: the link moved towards 0.5 rad.
        let j1 = read_topic::<JointStates>(&log, &format!("{path1}/joint_states")).unwrap();
        let peak = j1
            .messages
            .iter()
            .map(|m| m.message.joints[0].position.unwrap())
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(peak > 0.3, "{device}: the link reached {peak} rad");
        let summary = read_topic::<PlaySummary>(&log, "/play/summary").unwrap();
        assert_eq!(summary.messages.len(), 1);
        assert_eq!(summary.messages[0].message.device, device);
        let meta = read_summary(&log).unwrap();
        let config = meta.config().unwrap();
        assert_eq!(config.get("experiment"), Some("play"));
        assert!(config.get("vsa_version").unwrap().contains('('));
        assert!(meta.message_counts()["/play/loop_timing"] >= 190);
    }
}

#[test]
fn a_program_beyond_the_limits_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("far.csv"),
        "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n1,3.5,0\n",
    )
    .unwrap();
    for device in ["sim", "virtual"] {
        let (code, _, err) = vsa(
            &[
                "play",
                "far.csv",
                "--device",
                device,
                "--timeout-ms",
                "20",
                "--out",
                "far.mcap",
            ],
            dir.path(),
        );
        assert_eq!(code, 2, "{device}: {err}");
        assert!(
            err.contains("row 2 (t = 1 s) joint_1.motor_1_rad = 3.5 is beyond the device's limits"),
            "{err}"
        );
        // Nothing was played: no state was logged, the refusal was.
        let counts = read_summary(dir.path().join("far.mcap"))
            .unwrap()
            .message_counts();
        let states: u64 = counts
            .iter()
            .filter(|(t, _)| t.ends_with("/joint_states"))
            .map(|(_, n)| n)
            .sum();
        assert_eq!(states, 0, "{counts:?}");
        assert_eq!(counts["/log"], 1);
    }
    for (text, wanted) in [
        (
            "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,x\n",
            "line 2 column joint_1.motor_2_rad = x",
        ),
        (
            "time,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n",
            "is not `time_secs`",
        ),
    ] {
        std::fs::write(dir.path().join("bad.csv"), text).unwrap();
        let (code, _, err) = vsa(&["play", "bad.csv"], dir.path());
        assert_eq!(code, 2);
        assert!(err.contains(wanted), "{err}");
    }
    let (code, _, err) = vsa(&["play", "none.csv"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("none.csv"), "{err}");
    std::fs::write(
        dir.path().join("four.csv"),
        "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n",
    )
    .unwrap();
    let (code, _, err) = vsa(&["play", "four.csv", "--rate", "0"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("rate_hz = 0 is out of range"), "{err}");
    let (code, _, err) = vsa(
        &["play", "four.csv", "--device", "virtual", "--ids", "1,2"],
        dir.path(),
    );
    assert_eq!(code, 2);
    assert!(err.contains("does not fit the program's 1 joints"), "{err}");
}
