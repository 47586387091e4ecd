//! The runner on real time, end to end through the `vsa` binary: every tick's loop timing in the
//! log (`vsa.LoopTiming`) and its statistics in the report, `--realtime` (what the OS granted,
//! also when it refuses), the confirmation before real cubes move, the device's limits and the
//! bus's achievable rate checked before anything moves, and exit code 3 for a run that finished
//! with data loss (missed ticks).
//!
//! Wall-clock numbers are never asserted tightly (the CI machine is loaded): the tests check
//! structure, counts and generous bounds.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{bus_json, json, out_arg, run, stderr, tmp};
use serde_json::Value;
use vsa_log::{Log, LoopTiming, read_summary, read_topic};
use vsa_sim::qbmove::{FaultConfig, ServeConfig, serve};

/// A pty under a loaded CI machine misses qbAPI's 4 ms now and then: allow 20 ms.
const TIMEOUT: &str = "20";

fn timings(path: &Path, topic: &str) -> Vec<LoopTiming> {
    read_topic::<LoopTiming>(path, topic)
        .unwrap()
        .messages
        .into_iter()
        .map(|m| m.message)
        .collect()
}

#[test]
fn the_simulator_logs_every_ticks_timing_in_simulated_time() {
    let dir = tmp();
    let out = out_arg(dir.path(), "sim.mcap");
    let v = json(&run(&[
        "damp",
        "--law",
        "switching",
        "--duration",
        "0.5",
        "--json",
        "--out",
        &out,
    ]));
    let law = &v["laws"]["switching"];
    assert_eq!(law["ticks"], 501);
    let t = timings(Path::new(&out), "/damp/switching/loop_timing");
    assert_eq!(t.len(), 501, "one message per observed tick");
    assert_eq!(
        v["messages"]["/damp/switching/loop_timing"], 501,
        "{}",
        v["messages"]
    );
    // Simulated time: every period is the control period exactly, every part takes 0 s.
    assert_eq!(t[0].period_secs, None);
    for (k, m) in t.iter().enumerate() {
        assert_eq!(m.tick, k as u64);
        if k > 0 {
            assert_eq!(m.period_secs, Some(0.001), "tick {k}");
        }
        assert_eq!(
            (m.late_secs, m.read_secs, m.control_secs, m.write_secs),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert!(!m.overrun);
    }
    let s = &law["loop_timing"];
    assert_eq!(s["ticks"], 501);
    assert_eq!(s["period_mean_secs"].as_f64(), Some(0.001));
    assert_eq!(s["period_max_secs"].as_f64(), Some(0.001));
    assert_eq!(s["overruns"], 0);
    assert_eq!(law["overruns"], 0);
}

#[test]
fn a_virtual_bus_logs_wall_clock_timing_with_its_statistics() {
    let dir = tmp();
    let out = out_arg(dir.path(), "virtual.mcap");
    let v = bus_json(&run(&[
        "damp",
        "--device",
        "virtual",
        "--timeout-ms",
        TIMEOUT,
        "--law",
        "kmax",
        // Not this test's concern (a stalled reply can spike the velocity estimate).
        "--max-shaft-speed",
        "500",
        "--rate",
        "200",
        "--duration",
        "1",
        "--json",
        "--out",
        &out,
    ]));
    let law = &v["laws"]["kmax"];
    assert_eq!(law["status"], "completed", "{law}");
    let ticks = law["ticks"].as_u64().unwrap();
    let missed = law["missed_ticks"].as_u64().unwrap();
    assert_eq!(ticks + missed, 201, "every tick observed or missed");
    let t = timings(Path::new(&out), "/damp/kmax/loop_timing");
    assert_eq!(t.len() as u64, ticks);
    let js =
        read_topic::<vsa_log::JointStates>(Path::new(&out), "/damp/kmax/qbmove/1/joint_states")
            .unwrap();
    assert_eq!(js.messages.len(), t.len(), "one timing per sample");
    // Wall-clock time: every read takes a request and a reply on the pty.
    assert!(t.iter().all(|m| m.read_secs > 0.0), "reads take time");
    assert!(
        t[..t.len() - 1].iter().all(|m| m.write_secs > 0.0),
        "every tick but the last commands"
    );
    assert_eq!(t.last().unwrap().write_secs, 0.0);
    // The deadline schedule: over the run, the starts average out to the period (a drifting
    // schedule would add each tick's work to its period). Generous bounds: a loaded machine.
    let s = &law["loop_timing"];
    let mean = s["period_mean_secs"].as_f64().unwrap();
    assert!((0.004..0.007).contains(&mean), "mean period {mean} s");
    let max = s["period_max_secs"].as_f64().unwrap();
    assert!(max >= mean && max < 1.0, "max period {max} s");
    let read_max = s["read_max_secs"].as_f64().unwrap();
    let in_log = t.iter().map(|m| m.read_secs).fold(0.0, f64::max);
    assert!((read_max - in_log).abs() < 1e-9, "{read_max} vs {in_log}");
    let flagged = t.iter().filter(|m| m.overrun).count() as u64;
    assert_eq!(s["overruns"].as_u64(), Some(flagged));
    assert!(law["overruns"].as_u64().unwrap() >= flagged);
    eprintln!(
        "virtual bus at 200 Hz: mean period {mean:.6} s, max {max:.6} s, max read {read_max:.6} s, \
         overruns {}, missed {missed}",
        law["overruns"]
    );
}

/// The `/log` lines of a log.
fn log_lines(path: &Path) -> Vec<String> {
    match read_topic::<Log>(path, "/log") {
        Ok(t) => t.messages.into_iter().map(|m| m.message.message).collect(),
        Err(_) => Vec::new(),
    }
}

fn realtime_line(text: &str) -> &str {
    text.lines()
        .find(|l| l.starts_with("realtime: "))
        .unwrap_or_else(|| panic!("no realtime line in {text}"))
}

#[test]
fn realtime_says_what_the_os_granted_on_stderr_and_in_the_log() {
    let dir = tmp();
    let out = out_arg(dir.path(), "rt.mcap");
    let o = run(&[
        "damp",
        "--law",
        "kmin",
        "--duration",
        "0.1",
        "--realtime",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    let line = realtime_line(&err);
    // Running as root it may be granted, elsewhere not: either way the line says which.
    for part in [
        "SCHED_FIFO priority 80: ",
        "mlockall(MCL_CURRENT|MCL_FUTURE): ",
    ] {
        let after = &line[line.find(part).unwrap_or_else(|| panic!("{line}")) + part.len()..];
        assert!(
            after.starts_with("enabled") || after.starts_with("not permitted ("),
            "{line}"
        );
    }
    assert_eq!(log_lines(Path::new(&out)), [line.to_owned()]);
    // Without the flag nothing is asked and the log has no line.
    let out2 = out_arg(dir.path(), "no-rt.mcap");
    let o = run(&["damp", "--law", "kmin", "--duration", "0.1", "--out", &out2]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("realtime"), "{}", stderr(&o));
    assert!(log_lines(Path::new(&out2)).is_empty());
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn realtime_reports_not_permitted_when_the_limits_and_capabilities_forbid_it() {
    // RLIMIT_RTPRIO and RLIMIT_MEMLOCK at 0 (prlimit) and, for root, CAP_SYS_NICE and
    // CAP_IPC_LOCK out of the bounding set (setpriv): neither part may be granted.
    if !(have("prlimit") && have("setpriv")) {
        eprintln!("skipped: prlimit or setpriv (util-linux) is missing");
        return;
    }
    let dir = tmp();
    let out = out_arg(dir.path(), "rt-denied.mcap");
    let o = Command::new("prlimit")
        .args(["--rtprio=0", "--memlock=0", "setpriv"])
        .args(["--bounding-set=-sys_nice,-ipc_lock", "--"])
        .arg(env!("CARGO_BIN_EXE_vsa"))
        .args(["damp", "--law", "kmin", "--duration", "0.1", "--realtime"])
        .args(["--out", &out])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = stderr(&o);
    if err.contains("setpriv: ") || err.contains("prlimit: ") {
        eprintln!("skipped: this container does not let setpriv/prlimit drop them: {err}");
        return;
    }
    // The run goes on without them.
    assert_eq!(o.status.code(), Some(0), "{err}");
    let line = realtime_line(&err);
    assert!(
        line.contains(
            "SCHED_FIFO priority 80: not permitted (Operation not permitted (os error 1))"
        ),
        "{line}"
    );
    assert!(
        line.contains("mlockall(MCL_CURRENT|MCL_FUTURE): not permitted ("),
        "{line}"
    );
    assert_eq!(log_lines(Path::new(&out)), [line.to_owned()]);
}

#[test]
fn real_cubes_are_not_moved_without_confirmation() {
    let s = serve(ServeConfig::with_ids(&[1])).unwrap();
    let dir = tmp();
    let out = out_arg(dir.path(), "serial.mcap");
    // No terminal and no --yes: refused (usage), before the port is opened.
    let o = run(&[
        "damp",
        "--port",
        s.path(),
        "--law",
        "kmax",
        "--duration",
        "0.2",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("pass --yes"), "{}", stderr(&o));
    assert!(!Path::new(&out).exists(), "nothing ran, no log");
    assert!(!s.snapshot()[0].motors_on);
    let counters = s.stop().unwrap();
    assert_eq!(counters.requests, 0, "not one byte was sent to the cube");
    // A virtual bus (and the simulator) never asks.
    let o = run(&[
        "damp",
        "--device",
        "virtual",
        "--timeout-ms",
        TIMEOUT,
        "--max-shaft-speed",
        "500",
        "--law",
        "kmax",
        "--rate",
        "100",
        "--duration",
        "0.2",
        "--json",
        "--out",
        &out_arg(dir.path(), "virtual.mcap"),
    ]);
    let v = bus_json(&o);
    assert_eq!(v["laws"]["kmax"]["status"], "completed");
}

#[test]
fn a_configuration_beyond_the_cubes_limits_is_refused_before_anything_moves() {
    // The virtual cube's equilibrium range is ±2.30 rad (its motor range ±2.876 rad narrowed by
    // the maximum preset, 0.575 rad): a target of 3 rad is beyond it.
    let dir = tmp();
    let out = out_arg(dir.path(), "limits.mcap");
    let o = run(&[
        "damp",
        "--device",
        "virtual",
        "--timeout-ms",
        TIMEOUT,
        "--target",
        "3",
        "--json",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("target_rad = 3 is beyond cube 1's limits: its equilibrium range is ["),
        "{err}"
    );
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["refused"].as_str().unwrap().starts_with("target_rad = 3"));
    for law in ["kmin", "kmax", "switching", "anticipated", "pid"] {
        let l = &v["laws"][law];
        assert_eq!(l["status"], "not_run", "{law}: {l}");
        assert_eq!(l["ticks"], 0);
    }
    // The log is finalized, says why, and holds no sample and no command.
    let summary = read_summary(Path::new(&out)).unwrap();
    let samples: u64 = summary
        .topics
        .iter()
        .filter(|(t, _)| t.ends_with("joint_states") || t.ends_with("loop_timing"))
        .map(|(_, s)| s.message_count)
        .sum();
    assert_eq!(
        samples,
        0,
        "{:?}",
        summary.topics.keys().collect::<Vec<_>>()
    );
    assert!(log_lines(Path::new(&out))[0].starts_with("refused: target_rad = 3"));

    // On a bus served beside the test the cube is seen: never switched on, not moved.
    let s = serve(ServeConfig::with_ids(&[1])).unwrap();
    let before = s.snapshot()[0].motors_rad;
    let o = run(&[
        "damp",
        "--port",
        s.path(),
        "--yes",
        "--timeout-ms",
        TIMEOUT,
        "--law",
        "kmax",
        "--target",
        "-3",
        "--out",
        &out_arg(dir.path(), "limits-serial.mcap"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("target_rad = -3 is beyond cube 1's limits"));
    let after = &s.snapshot()[0];
    assert!(!after.motors_on && after.activation == 0 && after.watchdog_offs == 0);
    assert_eq!(after.motors_rad, before);
}

#[test]
fn an_unreachable_rate_is_refused_with_the_achievable_one() {
    // Three cubes at 460.8 kbaud: 3 × (28 bytes at 21.7 µs + 100 µs) = 2.12 ms a tick, 471 Hz.
    let o = run(&[
        "damp",
        "--device",
        "virtual",
        "--ids",
        "1,2,3",
        "--baud",
        "460800",
        "--rate",
        "1000",
        "--print-config",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains(
            "rate_hz = 1000 is unreachable on this bus: 3 cube(s) at 460800 baud allow at most 471 Hz"
        ),
        "{err}"
    );
    // At the achievable rate, and on the simulator at any rate, the configuration stands.
    let o = run(&[
        "damp",
        "--device",
        "virtual",
        "--ids",
        "1,2,3",
        "--baud",
        "460800",
        "--rate",
        "450",
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["damp", "--rate", "10000", "--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // One cube at 2 Mbaud: 240 µs a tick, 4166 Hz.
    let o = run(&[
        "damp",
        "--port",
        "/dev/null",
        "--rate",
        "5000",
        "--yes",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 cube(s) at 2000000 baud allow at most 4166 Hz"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn missed_ticks_finish_the_run_with_exit_code_3() {
    // 5 % of the replies dropped, seeded: the request sequence gives the same drops every run
    // (with seed 5 none falls on the connect or the switch-off), three of them on reads.
    let mut config = ServeConfig::with_ids(&[1]);
    config.faults = FaultConfig::parse("drop=0.05,seed=5").unwrap();
    let s = serve(config).unwrap();
    let dir = tmp();
    let out = out_arg(dir.path(), "loss.mcap");
    let o = run(&[
        "damp",
        "--port",
        s.path(),
        "--yes",
        "--timeout-ms",
        TIMEOUT,
        "--law",
        "kmax",
        "--rate",
        "100",
        "--duration",
        "1",
        "--json",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let law = &v["laws"]["kmax"];
    assert_eq!(law["status"], "completed", "{law}");
    let missed = law["missed_ticks"].as_u64().unwrap();
    assert!(missed >= 1, "{law}");
    assert_eq!(law["ticks"].as_u64().unwrap() + missed, 101);
    assert!(
        stderr(&o).contains(&format!("finished with data loss: {missed} missed ticks")),
        "{}",
        stderr(&o)
    );
    // Motors off and the log finalized, with one timing per sample.
    assert!(!s.snapshot()[0].motors_on);
    let t = timings(Path::new(&out), "/damp/kmax/loop_timing");
    assert_eq!(t.len() as u64, law["ticks"].as_u64().unwrap());
}

/// Run `vsa args…` on a terminal (util-linux `script` gives it a pty), answering `answer`.
fn on_a_terminal(args: &[&str], answer: &str) -> Option<std::process::Output> {
    use std::io::Write;
    if !have("script") {
        return None;
    }
    let line = std::iter::once(env!("CARGO_BIN_EXE_vsa"))
        .chain(args.iter().copied())
        .collect::<Vec<_>>()
        .join(" ");
    let mut child = Command::new("script")
        .args(["-qec", &line, "/dev/null"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .ok()?;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(answer.as_bytes())
        .unwrap();
    Some(child.wait_with_output().unwrap())
}

#[test]
fn on_a_terminal_a_real_cube_run_asks_and_moves_only_on_yes() {
    let s = serve(ServeConfig::with_ids(&[1])).unwrap();
    let dir = tmp();
    let out = out_arg(dir.path(), "asked.mcap");
    let args = [
        "damp",
        "--port",
        s.path(),
        "--timeout-ms",
        TIMEOUT,
        "--law",
        "kmax",
        "--rate",
        "100",
        "--duration",
        "0.2",
        "--out",
        &out,
    ];
    let Some(o) = on_a_terminal(&args, "n\n") else {
        eprintln!("skipped: util-linux `script` is missing");
        return;
    };
    // `script` puts the terminal's output (both streams) on its stdout.
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(2), "{text}");
    assert!(
        text.contains("Run kmax on cubes [1] on ")
            && text.contains("the motors will move. Go? [y/N]"),
        "{text}"
    );
    assert!(text.contains("not confirmed: nothing sent"), "{text}");
    assert!(!Path::new(&out).exists());
    assert_eq!(s.counters().requests, 0, "nothing sent on no");
    let o = on_a_terminal(&args, "y\n").unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(matches!(o.status.code(), Some(0 | 3)), "{text}");
    assert!(s.counters().requests > 0);
    let t = timings(Path::new(&out), "/damp/kmax/loop_timing");
    assert!(!t.is_empty(), "it ran on yes");
    assert!(!s.snapshot()[0].motors_on, "and switched the motors off");
}

#[test]
fn vsa_read_logs_every_samples_loop_timing() {
    let s = serve(ServeConfig::with_ids(&[1, 2])).unwrap();
    let dir = tmp();
    let out = out_arg(dir.path(), "read.mcap");
    let v = json(&run(&[
        "read",
        "--port",
        s.path(),
        "--timeout-ms",
        TIMEOUT,
        "--ids",
        "1,2",
        "--rate",
        "100",
        "--samples",
        "20",
        "--out",
        &out,
        "--json",
    ]));
    let ok = v["ok"].as_u64().unwrap();
    let t = timings(Path::new(&out), "/read/loop_timing");
    assert_eq!(t.len() as u64, ok, "one timing per successful sample");
    let js = read_topic::<vsa_log::JointStates>(Path::new(&out), "/qbmove/2/joint_states").unwrap();
    assert_eq!(js.messages.len(), t.len());
    // Two cubes' requests per read; nothing is commanded.
    assert!(t.iter().all(|m| m.read_secs > 0.0 && m.write_secs == 0.0));
    assert!(t.iter().all(|m| m.control_secs == 0.0));
}
