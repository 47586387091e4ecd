//! `vsa sweep` (issue 15 item 5): a grid of simulated experiments on all cores gives the same
//! CSV as the serial run and as `vsa run` of each point; the PNG of a 1-D and of a 2-D grid is
//! drawn; bad sweeps are refused before anything runs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    common::run_in(args, dir)
}

use common::inked;

fn column(csv: &str, name: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().to_owned())
        .collect()
}

const DAMP: &str = "experiment = \"damp\"\nlaw = \"switching\"\nduration_secs = 2.0\n";

#[test]
fn a_parallel_sweep_equals_the_serial_one_and_each_point_its_own_run() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.toml"), DAMP).unwrap();
    let grid = ["--param", "plant.inertia_kg_m2=0.002:0.006:5"];
    let mut par = vec!["sweep", "d.toml", "--out", "par.csv", "--jobs", "2"];
    par.extend(grid);
    let (code, out, err) = vsa(&par, dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("damp: 5 points, 5 completed"), "{out}");
    let mut ser = vec!["sweep", "d.toml", "--out", "ser.csv", "--jobs", "1"];
    ser.extend(grid);
    let (code, _, err) = vsa(&ser, dir.path());
    assert_eq!(code, 0, "{err}");
    let (p, s) = (
        std::fs::read_to_string(dir.path().join("par.csv")).unwrap(),
        std::fs::read_to_string(dir.path().join("ser.csv")).unwrap(),
    );
    assert_eq!(p, s);
    assert_eq!(p.lines().count(), 6);
    let inertia = column(&p, "plant.inertia_kg_m2");
    assert_eq!(inertia, ["0.002", "0.003", "0.004", "0.005", "0.006"]);
    let settling = column(&p, "laws.switching.settling_time_secs");
    // The switching law settles, more slowly for a heavier link.
    let t: Vec<f64> = settling.iter().map(|s| s.parse().unwrap()).collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    // The middle point, run on its own.
    let (code, out, err) = vsa(
        &[
            "run",
            "d.toml",
            "--json",
            "--out",
            "one.mcap",
            "--",
            "--inertia",
            "0.004",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let own = v["laws"]["switching"]["settling_time_secs"]
        .as_f64()
        .unwrap();
    assert_eq!(settling[2].parse::<f64>().unwrap(), own);
    assert_eq!(column(&p, "completed"), ["1"; 5]);
    // The 1-D plot: a line over the grid.
    let png = dir.path().join("par.png");
    assert!(inked(&png) > 3000, "{} inked pixels", inked(&png));
}

#[test]
fn a_two_dimensional_grid_is_a_heat_map_and_logs_are_kept_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("k.toml"),
        "experiment = \"kick\"\nmodel = \"sea-position\"\n",
    )
    .unwrap();
    let (code, _, err) = vsa(
        &[
            "sweep",
            "k.toml",
            "--param",
            "terminal_time_secs=1.5:2.5:3",
            "--param",
            "stiffness_nm_per_rad=4,6.25",
            "--out",
            "k.csv",
            "--logs",
            "runs",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(dir.path().join("k.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    assert_eq!(
        column(&csv, "stiffness_nm_per_rad"),
        ["4", "6.25", "4", "6.25", "4", "6.25"]
    );
    for k in 0..6 {
        let log = dir.path().join(format!("runs/point_{k}.mcap"));
        let s = vsa_log::read_summary(&log).unwrap();
        assert_eq!(s.config().unwrap().get("experiment"), Some("kick"));
    }
    let png = dir.path().join("k.png");
    assert!(inked(&png) > 20_000, "{} inked pixels", inked(&png));
}

#[test]
fn bad_sweeps_are_refused_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.toml"), DAMP).unwrap();
    std::fs::write(
        dir.path().join("v.toml"),
        format!("{DAMP}[device]\nkind = \"virtual\"\n"),
    )
    .unwrap();
    for (file, param, wanted) in [
        ("d.toml", "plant.inertia=1:2:2", "unknown field `inertia`"),
        (
            "d.toml",
            "plant.inertia_kg_m2=-0.1:0.1:2",
            "is out of range",
        ),
        ("d.toml", "rate_hz=1:2", "three fields"),
        (
            "v.toml",
            "rate_hz=500,1000",
            "a sweep runs simulated experiments only",
        ),
        ("missing.toml", "rate_hz=500,1000", "missing.toml"),
    ] {
        let (code, _, err) = vsa(
            &["sweep", file, "--param", param, "--out", "x.csv"],
            dir.path(),
        );
        assert_eq!(code, 2, "{param}: {err}");
        assert!(err.contains(wanted), "{param}: wanted {wanted:?} in {err}");
        assert!(!dir.path().join("x.csv").exists());
    }
    let (code, _, err) = vsa(
        &[
            "sweep",
            "d.toml",
            "--param",
            "rate_hz=500,1000",
            "--metric",
            "nope",
            "--out",
            "x.csv",
        ],
        dir.path(),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no column `nope`"), "{err}");
}
