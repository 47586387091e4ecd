//! `vsa run EXPERIMENT.toml` (issue 15 items 1 and 7): every example of `examples/experiments/`
//! runs on the simulator, writes its log and `vsa report` plots it; `--check` validates without running or writing; the file's
//! errors name the key and the line; a device an experiment does not support is refused with
//! the matrix's reason, and `docs/experiments.md`'s matrix is the code's; `--print-config` is an
//! experiment file that `vsa run` runs unchanged.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};

use vsa_cli::config::device::DeviceKind;
use vsa_cli::experiments::catalog::ExperimentKind;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn vsa(args: &[&str], dir: &Path) -> (i32, String, String) {
    common::run_in(args, dir)
}

fn examples() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("examples/experiments"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// The flags that shorten an example in the test suite (the file itself runs unchanged):
/// ILC's 150 trials take minutes in a debug build, three show the loop; the throw's planner
/// gets fewer iterations per start.
fn shorter(kind: ExperimentKind) -> &'static [&'static str] {
    match kind {
        ExperimentKind::Ilc => &["--", "--iterations", "3"],
        ExperimentKind::Throw => &[
            "--",
            "--max-iterations",
            "60",
            "--sea-presets",
            "0.431,0.575",
        ],
        _ => &[],
    }
}

use common::inked;

fn kind_of(file: &Path) -> ExperimentKind {
    let text = std::fs::read_to_string(file).unwrap();
    let (kind, _) = vsa_cli::experiments::catalog::strip_experiment_key(
        &text,
        &file.display().to_string(),
        None,
    )
    .unwrap();
    kind.unwrap()
}

#[test]
fn every_example_experiment_checks_and_runs_on_the_simulator() {
    let files = examples();
    let kinds: Vec<ExperimentKind> = files.iter().map(|f| kind_of(f)).collect();
    for k in ExperimentKind::ALL {
        assert!(kinds.contains(&k), "no example for {k}");
    }
    let dir = tempfile::tempdir().unwrap();
    for (file, kind) in files.iter().zip(kinds) {
        let name = file.file_stem().unwrap().to_str().unwrap();
        let path = file.to_str().unwrap();
        // --check: nothing is written.
        let (code, out, err) = vsa(&["run", path, "--check"], dir.path());
        assert_eq!(code, 0, "{name}: {err}");
        assert!(
            out.starts_with(&format!("ok: {kind} on sim")),
            "{name}: {out}"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{name}");
        // The run.
        let log = dir.path().join(format!("{name}.mcap"));
        let mut args = vec!["run", path, "--json", "--out", log.to_str().unwrap()];
        args.extend(shorter(kind));
        let (code, out, err) = vsa(&args, dir.path());
        assert_eq!(code, 0, "{name}: {err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| {
            panic!("{name}: not one JSON object ({e}): {out}");
        });
        assert!(v.is_object(), "{name}");
        let summary = vsa_log::read_summary(&log).unwrap();
        let config = summary.config().expect("a config record");
        assert_eq!(config.get("experiment"), Some(kind.name()), "{name}");
        // The log's TOML is an experiment file of the same experiment.
        let toml = config.get("toml").expect("toml");
        assert!(
            toml.starts_with(&format!("experiment = \"{kind}\"")),
            "{name}: {toml}"
        );
        // Its report: the summary read back from the log, and PNGs that are not blank.
        let report_dir = dir.path().join("report");
        let (code, out, err) = vsa(
            &[
                "report",
                log.to_str().unwrap(),
                "--out",
                report_dir.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert_eq!(code, 0, "{name}: report: {err}");
        assert!(!out.trim().is_empty(), "{name}: an empty report");
        let pngs: Vec<PathBuf> = std::fs::read_dir(&report_dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .collect();
        assert!(!pngs.is_empty(), "{name}: no plots");
        for png in &pngs {
            let inked = inked(png);
            assert!(
                inked > 5_000,
                "{name}: {} has {inked} inked pixels",
                png.display()
            );
        }
        std::fs::remove_dir_all(&report_dir).unwrap();
        for entry in std::fs::read_dir(dir.path()).unwrap() {
            std::fs::remove_file(entry.unwrap().path()).unwrap();
        }
    }
}

#[test]
fn print_config_is_an_experiment_file_that_runs_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    for (kind, flags) in [
        (
            ExperimentKind::Damp,
            vec!["--law", "kmin", "--duration", "1"],
        ),
        (ExperimentKind::Kick, vec!["--model", "sea-position"]),
        (ExperimentKind::Ilc, vec!["--experiment", "2"]),
        (ExperimentKind::Energy, vec!["--actuation", "pea"]),
        (ExperimentKind::Throw, vec!["--steps", "150"]),
    ] {
        let mut args = vec![kind.name(), "--print-config"];
        args.extend(&flags);
        let (code, printed, err) = vsa(&args, dir.path());
        assert_eq!(code, 0, "{kind}: {err}");
        let file = dir.path().join(format!("{kind}.toml"));
        std::fs::write(&file, &printed).unwrap();
        let f = file.to_str().unwrap();
        let (code, again, err) = vsa(&["run", f, "--print-config"], dir.path());
        assert_eq!(code, 0, "{kind}: {err}");
        assert_eq!(again, printed, "{kind}");
        // The subcommand takes the same file.
        let (code, again, err) = vsa(&[kind.name(), "--config", f, "--print-config"], dir.path());
        assert_eq!(code, 0, "{kind}: {err}");
        assert_eq!(again, printed, "{kind}");
    }
}

#[test]
fn bad_files_are_refused_naming_the_key_and_the_line_and_nothing_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str); 7] = [
        (
            "experiment = \"damp\"\nlaw = \"kmin\"\n\n[plant]\ninertia = 0.1\n",
            "plant.inertia: unknown field `inertia`",
        ),
        ("law = \"kmin\"\n", "experiment: missing"),
        ("experiment = \"dampp\"\n", "unknown experiment \"dampp\""),
        ("experiment = \"damp\"\nlaw = \n", "(line 2)"),
        (
            "experiment = \"damp\"\n[plant]\ninertia_kg_m2 = -1.0\n",
            "plant.inertia_kg_m2 = -1 is out of range",
        ),
        (
            "experiment = \"kick\"\n[device]\nkind = \"serial\"\nport = \"/dev/ttyUSB0\"\n",
            "device.kind = \"serial\" is not supported by `kick`: the kick joint",
        ),
        (
            "experiment = \"ilc\"\nexperiment_number = 2\n",
            "unknown field `experiment_number`",
        ),
    ];
    for (k, (text, wanted)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{k}.toml"));
        std::fs::write(&file, text).unwrap();
        for check in [true, false] {
            let mut args = vec!["run", file.to_str().unwrap()];
            if check {
                args.push("--check");
            }
            let (code, _, err) = vsa(&args, dir.path());
            assert_eq!(code, 2, "{text}: {err}");
            assert!(err.contains(wanted), "{text}: wanted {wanted:?} in {err}");
        }
    }
    // The unknown key's line: line 5 of the first case.
    let (_, _, err) = vsa(&["run", "bad0.toml"], dir.path());
    assert!(err.contains("(line 5)"), "{err}");
    // A file of another experiment given to a subcommand; ILC's old number key.
    std::fs::write(dir.path().join("k.toml"), "experiment = \"kick\"\n").unwrap();
    let (code, _, err) = vsa(&["damp", "--config", "k.toml"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("but this is `vsa damp`"), "{err}");
    std::fs::write(dir.path().join("i.toml"), "experiment = 2\n").unwrap();
    let (code, _, err) = vsa(&["ilc", "--config", "i.toml"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("`case = 2`"), "{err}");
    let (code, _, err) = vsa(&["run", "missing.toml"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("missing.toml"), "{err}");
    // Nothing was written by any of them.
    let logs = std::fs::read_dir(dir.path())
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "mcap")
        })
        .count();
    assert_eq!(logs, 0);
}

/// The matrix's rows in `docs/experiments.md`: `| \`exp\` | sim | virtual | chain | serial |`.
#[test]
fn the_docs_matrix_is_the_codes() {
    let doc = std::fs::read_to_string(root().join("docs/experiments.md")).unwrap();
    for kind in ExperimentKind::ALL {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| `{kind}` |")))
            .unwrap_or_else(|| panic!("no matrix row for {kind}"));
        let cells: Vec<&str> = row
            .split(" | ")
            .map(|c| c.trim_matches('|').trim())
            .collect();
        assert_eq!(cells.len(), 5, "{row}");
        for (device, cell) in [
            (DeviceKind::Sim, cells[1]),
            (DeviceKind::Virtual, cells[2]),
            (DeviceKind::Serial, cells[4]),
        ] {
            match kind.support(device) {
                Ok(_) => assert!(
                    cell.starts_with("yes") || (cell == "—" && device == DeviceKind::Virtual),
                    "{kind} on {device:?}: the code supports it, the docs say {cell:?}"
                ),
                Err(why) => assert!(
                    cell.starts_with("no") && (cell.contains(why) || device == DeviceKind::Virtual),
                    "{kind} on {device:?}: the code refuses it with {why:?}, the docs say {cell:?}"
                ),
            }
        }
        // The refusal's reason is in the row once.
        if let Err(why) = kind.support(DeviceKind::Serial) {
            assert!(row.contains(why), "{kind}: {why:?} not in {row}");
        }
    }
}

#[test]
fn completions_version_and_verbosity() {
    let dir = tempfile::tempdir().unwrap();
    for (shell, marker) in [
        ("bash", "_vsa()"),
        ("zsh", "#compdef vsa"),
        ("fish", "complete -c vsa"),
    ] {
        let (code, out, err) = vsa(&["completions", shell], dir.path());
        assert_eq!(code, 0, "{shell}: {err}");
        assert!(out.contains(marker), "{shell}: no {marker:?}");
        // Every experiment and `run` are completed.
        for sub in [
            "run",
            "damp",
            "kick",
            "ilc",
            "energy",
            "throw",
            "completions",
        ] {
            assert!(out.contains(sub), "{shell}: {sub} missing");
        }
    }
    let (code, _, err) = vsa(&["completions", "tcsh"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("possible values"), "{err}");
    let (code, out, _) = vsa(&["--version"], dir.path());
    assert_eq!(code, 0);
    assert_eq!(out.trim(), format!("vsa {}", vsa_cli::VERSION));
    assert!(out.contains('(') && out.trim().ends_with(')'), "{out}");
    // -q: the result on stdout, no notes; -v: the configuration and the log's topics.
    let run = |flag: &str| {
        vsa(
            &[
                flag,
                "damp",
                "--law",
                "kmin",
                "--duration",
                "0.5",
                "--out",
                "q.mcap",
            ],
            dir.path(),
        )
    };
    let (code, out, err) = run("-q");
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("kmin"), "{out}");
    assert_eq!(err, "", "-q said: {err}");
    let (code, _, err) = run("-v");
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("configuration:\nexperiment = \"damp\""),
        "{err}"
    );
    assert!(
        err.contains("/damp/kmin/sim/joint_1/joint_states: 501 messages"),
        "{err}"
    );
    let (code, _, err) = vsa(&["-q", "-v", "damp"], dir.path());
    assert_eq!(code, 2, "{err}");
}
