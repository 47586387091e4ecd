//! The qbmove commands end to end: the real `vsa` binary over a real pseudo-terminal against the
//! virtual qbmove bus (vsa-sim), for every command, with fault injection.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use vsa_sim::qbmove::{FaultConfig, ServeConfig, VirtualBusServer, serve};

mod common;
use common::{bus_json, ctrl_c, finalized_summary, json, out_arg, run, stderr, tmp, vsa};

fn server(ids: &[u8], faults: &str) -> VirtualBusServer {
    let mut config = ServeConfig::with_ids(ids);
    if !faults.is_empty() {
        config.faults = FaultConfig::parse(faults).expect("valid faults");
    }
    serve(config).expect("pty server")
}

/// A pty under a loaded CI machine misses qbAPI's 4 ms now and then: allow 20 ms.
const TIMEOUT: &[&str] = &["--timeout-ms", "20"];

fn with_port<'a>(port: &'a str, args: &[&'a str]) -> Vec<&'a str> {
    let mut v = args.to_vec();
    v.extend(["--port", port]);
    v.extend(TIMEOUT);
    v
}

#[test]
fn scan_ping_info_find_the_cubes() {
    let s = server(&[1, 2, 3], "");
    let p = s.path().to_owned();
    let v = json(&run(&with_port(&p, &["scan", "--ids", "1-6", "--json"])));
    assert_eq!(v["ids"], serde_json::json!([1, 2, 3]));
    let v = json(&run(&with_port(&p, &["ping", "--id", "2", "--json"])));
    assert_eq!(v["id"], 2);
    assert!(v["round_trip_secs"].as_f64().expect("secs") < 0.02);
    let v = json(&run(&with_port(&p, &["info", "--id", "3", "--json"])));
    assert_eq!(v["max_stiffness_ticks"], 3000);
    assert_eq!(v["resolutions"], serde_json::json!([1, 1, 1]));
    assert_eq!(
        v["position_limits_ticks"],
        serde_json::json!([-15000, 15000, -15000, 15000])
    );
    assert!(v["text"].as_str().expect("text").contains("Max stiffness"));
    // A wrong ID: a timeout naming the ID, and the bus is still usable afterwards.
    let o = run(&with_port(&p, &["ping", "--id", "9"]));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains('9'), "{}", stderr(&o));
    json(&run(&with_port(&p, &["ping", "--id", "1", "--json"])));
}

#[test]
fn read_gives_si_values_per_sample_and_device() {
    let s = server(&[1, 2, 3], "");
    let p = s.path().to_owned();
    let v = json(&run(&with_port(
        &p,
        &[
            "read",
            "--ids",
            "1,2,3",
            "--samples",
            "20",
            "--rate",
            "200",
            "--json",
        ],
    )));
    assert_eq!(v["attempted"], 20);
    assert_eq!(v["ok"], 20);
    let samples = v["samples"].as_array().expect("samples");
    assert_eq!(samples.len(), 20);
    for smp in samples {
        for id in ["1", "2", "3"] {
            let d = &smp["devices"][id];
            for k in ["motor_1_rad", "motor_2_rad", "shaft_rad"] {
                // At rest: within a few encoder counts of zero.
                assert!(d[k].as_f64().expect("number").abs() < 0.01, "{id} {k}: {d}");
            }
            assert_eq!(d["currents_a"].as_array().expect("list").len(), 2);
        }
    }
}

#[test]
fn activate_set_and_deactivate_move_the_virtual_cube() {
    let s = server(&[1], "");
    let p = s.path().to_owned();
    let v = json(&run(&with_port(&p, &["activate", "--id", "1", "--json"])));
    assert_eq!(v["motors_on"], true);
    let v = json(&run(&with_port(
        &p,
        &[
            "set",
            "--id",
            "1",
            "--position",
            "0.2",
            "--stiffness",
            "0.5",
            "--yes",
            "--json",
        ],
    )));
    assert_eq!(v["sent"], true);
    std::thread::sleep(Duration::from_millis(600));
    let v = json(&run(&with_port(
        &p,
        &["read", "--ids", "1", "--samples", "1", "--json"],
    )));
    let d = &v["samples"][0]["devices"]["1"];
    let (m1, m2) = (
        d["motor_1_rad"].as_f64().expect("m1"),
        d["motor_2_rad"].as_f64().expect("m2"),
    );
    assert!(
        (0.5 * (m1 + m2) - 0.2).abs() < 0.01,
        "equilibrium {m1} {m2}"
    );
    let d_max = 3000.0 * std::f64::consts::PI / 16384.0;
    assert!(
        (0.5 * (m1 - m2) - 0.5 * d_max).abs() < 0.01,
        "preset {m1} {m2}"
    );
    // SET_INPUTS through --motors.
    json(&run(&with_port(
        &p,
        &[
            "set", "--id", "1", "--motors", "0.1,-0.1", "--yes", "--json",
        ],
    )));
    std::thread::sleep(Duration::from_millis(600));
    let v = json(&run(&with_port(
        &p,
        &["read", "--ids", "1", "--samples", "1", "--json"],
    )));
    let d = &v["samples"][0]["devices"]["1"];
    assert!(
        (d["motor_1_rad"].as_f64().expect("m1") - 0.1).abs() < 0.01,
        "{d}"
    );
    assert!(
        (d["motor_2_rad"].as_f64().expect("m2") + 0.1).abs() < 0.01,
        "{d}"
    );
    let v = json(&run(&with_port(&p, &["deactivate", "--id", "1", "--json"])));
    assert_eq!(v["motors_on"], false);
}

#[test]
fn set_refuses_out_of_range_and_unconfirmed_moves() {
    let s = server(&[1], "");
    let p = s.path().to_owned();
    let requests_before = s.counters().requests;
    // No --yes and no terminal: refused before the port is even opened.
    let o = run(&with_port(
        &p,
        &[
            "set",
            "--id",
            "1",
            "--position",
            "0.1",
            "--stiffness",
            "0.5",
        ],
    ));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--yes"));
    assert_eq!(s.counters().requests, requests_before);
    // Beyond the limits: refused with the field, value and range; nothing is sent to move.
    let o = run(&with_port(
        &p,
        &[
            "set",
            "--id",
            "1",
            "--position",
            "5",
            "--stiffness",
            "0.5",
            "--yes",
        ],
    ));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains('5') && e.contains("range"), "{e}");
    let o = run(&with_port(
        &p,
        &[
            "set",
            "--id",
            "1",
            "--position",
            "0",
            "--stiffness",
            "1.5",
            "--yes",
        ],
    ));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("1.5"), "{}", stderr(&o));
}

#[test]
fn read_under_dropped_and_corrupted_replies_attempts_every_sample_and_records_no_bad_value() {
    // The case: 5 % dropped and 1 % corrupted replies, 5000 samples at 500 Hz.
    let s = server(&[1], "drop=0.05,corrupt=0.01,seed=11");
    let p = s.path().to_owned();
    let dir = tmp();
    let out_s = out_arg(dir.path(), "read.mcap");
    let out = Path::new(&out_s);
    let v = json(&run(&with_port(
        &p,
        &[
            "read",
            "--ids",
            "1",
            "--samples",
            "5000",
            "--rate",
            "500",
            "--retries",
            "1",
            "--max-consecutive-errors",
            "1000",
            "--json",
            "--out",
            &out_s,
        ],
    )));
    assert_eq!(v["attempted"], 5000);
    let ok = v["ok"].as_u64().expect("ok");
    let errors = v["errors"].as_u64().expect("errors");
    assert_eq!(ok + errors, 5000);
    assert!(
        v["retries"].as_u64().expect("retries") > 100,
        "retries are reported: {v}"
    );
    assert!(
        v["bad_checksums"].as_u64().expect("n") > 10,
        "corruption is seen: {v}"
    );
    assert!(v["overruns"].is_u64() && v["jitter_p99_secs"].is_f64());
    for smp in v["samples"].as_array().expect("samples") {
        if let Some(d) = smp["devices"].get("1") {
            for k in ["motor_1_rad", "motor_2_rad", "shaft_rad"] {
                assert!(
                    d[k].as_f64().expect("n").abs() < 0.01,
                    "a corrupted value got through: {d}"
                );
            }
        }
    }
    let summary = finalized_summary(out);
    let stats = summary.stats.expect("stats");
    let js = summary
        .channels
        .values()
        .find(|c| c.topic == "/qbmove/1/joint_states")
        .expect("topic");
    assert_eq!(stats.channel_message_counts[&js.id], ok);
}

#[test]
fn a_cube_that_stops_answering_ends_the_run_with_a_timeout_and_a_finalized_log() {
    let s = server(&[1], "drop=1.0,seed=3");
    let p = s.path().to_owned();
    let dir = tmp();
    let out_s = out_arg(dir.path(), "dead.mcap");
    let out = Path::new(&out_s);
    let t0 = Instant::now();
    let o = run(&with_port(
        &p,
        &[
            "read",
            "--samples",
            "1000",
            "--rate",
            "100",
            "--max-consecutive-errors",
            "5",
            "--out",
            &out_s,
        ],
    ));
    // Connecting reads the parameter list first: that times out with a typed error.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).to_lowercase().contains("timeout") || stderr(&o).contains("no reply"),
        "{}",
        stderr(&o)
    );
    assert!(t0.elapsed() < Duration::from_secs(10));
    // The log was created before connecting, and finalized.
    finalized_summary(out);
}

#[test]
fn a_disconnect_midway_ends_the_run_and_finalizes_the_log() {
    let s = server(&[1], "disconnect=after:300");
    let p = s.path().to_owned();
    let dir = tmp();
    let out_s = out_arg(dir.path(), "disc.mcap");
    let out = Path::new(&out_s);
    let o = run(&with_port(
        &p,
        &[
            "read",
            "--samples",
            "2000",
            "--rate",
            "500",
            "--json",
            "--out",
            &out_s,
        ],
    ));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("JSON report even on failure");
    assert!(v["stopped_early"].as_str().is_some(), "{v}");
    let ok = v["ok"].as_u64().expect("ok");
    assert!(ok > 50 && ok < 2000, "{ok}");
    let summary = finalized_summary(out);
    assert!(summary.stats.expect("stats").message_count >= ok);
}

#[test]
fn the_damping_experiment_runs_through_the_wire() {
    // `--port` runs `vsa damp` on the cube at that port (a serial device) instead of the
    // simulator; the impact comes from the virtual cube's plant, 1 s after its motors go on
    // (the run's start), whatever the time between `serve` and `damp`.
    let mut config = ServeConfig::with_ids(&[1]);
    let (id, impact) = ServeConfig::parse_impact("id=1,at=1s,impulse=0.02").expect("impact");
    config.set_impact(id, impact).expect("cube 1");
    let s = serve(config).expect("pty server");
    let dir = tmp();
    let out_s = out_arg(dir.path(), "bus.mcap");
    let out = Path::new(&out_s);
    let v = bus_json(&run(&[
        "damp",
        "--port",
        s.path(),
        "--yes",
        "--law",
        "switching",
        "--duration",
        "2.5",
        "--rate",
        "500",
        "--json",
        "--out",
        &out_s,
    ]));
    let law = &v["laws"]["switching"];
    assert_eq!(law["completed"], true, "{law}");
    let ticks = law["ticks"].as_u64().expect("ticks");
    let missed = law["missed_ticks"].as_u64().expect("missed");
    assert_eq!(ticks + missed, 1251, "every tick observed or missed: {law}");
    // How many ticks a loaded machine misses is the machine's, not the run's (CI missed 113 of
    // 1251 on 2 busy cores): the bound asks only that the law ran through the hit and after it.
    assert!(ticks > 625, "{law}");
    assert!(
        law["peak_error_rad"].as_f64().expect("peak") > 0.05,
        "the impact moved the link: {law}"
    );
    assert!(
        law["stiffness_switches"].as_u64().expect("n") > 2,
        "the law switched: {law}"
    );
    assert_eq!(s.snapshot()[0].activation, 0, "motors off after the run");
    // A serial device cannot tell its impacts: none is recorded, and the settling time counts
    // from the first sample outside the band, which is the hit 1 s after the switch-on.
    assert_eq!(v["device"], "serial");
    assert_eq!(law["disturbance"], "detected", "{law}");
    let at = law["disturbance_at_secs"].as_f64().expect("detected");
    assert!((0.95..1.1).contains(&at), "hit at {at} s: {law}");
    assert!(
        v["messages"]
            .get("/damp/switching/impact")
            .is_none_or(|n| n == 0),
        "{}",
        v["messages"]
    );
    finalized_summary(out);
}

#[test]
fn set_names_its_flags_in_range_errors() {
    let s = server(&[1], "");
    let o = run(&with_port(
        s.path(),
        &["set", "--position", "10", "--stiffness", "0.5", "--yes"],
    ));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--position = 10 is out of range"), "{e}");
    assert!(!e.contains("equilibrium_rad"), "{e}");
}

#[test]
fn read_warns_when_the_bus_cannot_keep_the_rate() {
    let s = server(&[1], "");
    // 5 kHz is a 200 µs period: one reply alone takes 100 µs of latency plus its bytes, and
    // the currents are a second request.
    let o = run(&with_port(
        s.path(),
        &["read", "--rate", "5000", "--samples", "50"],
    ));
    let e = stderr(&o);
    assert!(
        e.contains("warning: ") && e.contains("overran their period"),
        "{e}"
    );
    assert!(e.contains("of the 5000 Hz asked"), "{e}");
}

#[test]
fn vsa_serve_prints_its_port_serves_and_stops_on_ctrl_c() {
    use std::io::{BufRead, BufReader};
    let mut child = vsa()
        .args(["serve", "--ids", "4,5", "--busy-poll", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn vsa serve");
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("the port line");
    let v: Value = serde_json::from_str(&line).expect("JSON");
    let port = v["port"].as_str().expect("port").to_owned();
    let scan = json(&run(&with_port(&port, &["scan", "--ids", "1-8", "--json"])));
    assert_eq!(scan["ids"], serde_json::json!([4, 5]));
    ctrl_c(&child);
    let out = child.wait_with_output().expect("exit");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // On exit, one readable summary line (not a Debug dump).
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("Counters"), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("served: "))
        .unwrap_or_else(|| panic!("a summary line: {err}"));
    for what in ["requests", "replies", "dropped", "bytes in", "collisions"] {
        assert!(line.contains(what), "{line}");
    }
    // Bad flags name the field.
    let o = run(&["serve", "--faults", "drop=1.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("drop=1.5"), "{}", stderr(&o));
    let o = run(&["serve", "--ids", "0"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `vsa serve --arm vertical`: the cubes are one arm under gravity. With the motors off the
/// soft springs let it sag, and a plain client reads each joint through the protocol: the base
/// joint, which carries the whole arm, sags the most.
#[test]
fn vsa_serve_runs_a_chain_of_cubes_as_one_arm() {
    use std::io::{BufRead, BufReader};
    /// Kills the server if the test fails before it stops it (no stray `vsa serve` left).
    struct Reaper(Option<std::process::Child>);
    impl Drop for Reaper {
        fn drop(&mut self) {
            if let Some(c) = self.0.as_mut() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
    let mut child = vsa()
        .args(["serve", "--ids", "1,2,3", "--arm", "vertical", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn vsa serve");
    let stdout = child.stdout.take().expect("stdout");
    let mut reaper = Reaper(Some(child));
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("the port line");
    let v: Value = serde_json::from_str(&line).expect("JSON");
    let port = v["port"].as_str().expect("port").to_owned();
    // Let it sag for a while (the chain settles within a few seconds).
    std::thread::sleep(Duration::from_secs(3));
    let r = json(&run(&with_port(
        &port,
        &["read", "--ids", "1,2,3", "--samples", "2", "--json"],
    )));
    let q = |id: &str| {
        r["samples"][1]["devices"][id]["shaft_rad"]
            .as_f64()
            .expect("q")
    };
    let (q1, q2, q3) = (q("1"), q("2"), q("3"));
    // (Lightly damped, the outer joints may still swing; the base carries the most.)
    assert!(
        q1 < -0.1 && q1.abs() > q2.abs() && q1.abs() > q3.abs(),
        "sags: {q1} {q2} {q3}"
    );
    let child = reaper.0.take().expect("running");
    ctrl_c(&child);
    let out = child.wait_with_output().expect("exit");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("as one arm (3 links, gravity 9.81"), "{err}");
    // A chain file whose links are not the bus's cubes is a usage error naming the key.
    let dir = tmp();
    let f = dir.path().join("chain.toml");
    std::fs::write(
        &f,
        "[[links]]\nmass_kg = 0.6\ncom_m = 0.05\ninertia_kg_m2 = 0.001\nlength_m = 0.1\n",
    )
    .expect("write");
    let o = run(&[
        "serve",
        "--ids",
        "1,2",
        "--arm-config",
        f.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("links = 1 tables do not match the bus"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn ports_lists_serial_ports_as_json() {
    let v = json(&run(&["ports", "--json"]));
    assert!(v["ports"].is_array(), "{v}");
    // Without --json: a table (or a sentence), not JSON.
    let o = run(&["ports"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(serde_json::from_str::<Value>(&out).is_err(), "{out}");
    assert!(
        out.starts_with("PATH") || out.starts_with("no serial ports found"),
        "{out}"
    );
    // An unknown port is a typed error naming it.
    let o = run(&["ping", "--port", "/dev/no-such-port"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/dev/no-such-port"), "{}", stderr(&o));
}

/// The effective user ID, from `/proc/self/status` (`Uid: real effective saved fs`).
fn euid() -> u32 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|u| u.parse().ok())
        .expect("a Uid line")
}

#[test]
fn a_port_the_user_may_not_open_is_a_typed_permission_error() {
    // A virtual bus's pty belongs to the user who started it and is not readable by others
    // (`crw--w----` or `crw-------`). As root (who may open anything), run `vsa` as `nobody`
    // with setpriv(1); as anyone else, take our own read/write permission away.
    let bus = server(&[1], "");
    let port = bus.path().to_owned();
    let o = if euid() == 0 {
        Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
            .arg(env!("CARGO_BIN_EXE_vsa"))
            .args(["ping", "--port", &port, "--id", "1"])
            .output()
            .expect("setpriv (util-linux) runs vsa as nobody")
    } else {
        let status = Command::new("chmod")
            .args(["000", &port])
            .status()
            .expect("chmod");
        assert!(status.success());
        run(&["ping", "--port", &port, "--id", "1"])
    };
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&port) && err.contains("permission denied") && err.contains("dialout"),
        "{err}"
    );
    // The bus itself is fine: a user who may open it gets an answer.
    if euid() == 0 {
        let v = json(&run(&["ping", "--port", &port, "--id", "1", "--json"]));
        assert!(v.is_object(), "{v}");
    }
}

#[test]
fn ctrl_c_on_a_bus_run_switches_the_motors_off_and_finalizes_the_log() {
    let s = server(&[1], "");
    let dir = tmp();
    let out = dir.path().join("int.mcap");
    let child = vsa()
        .args(["damp", "--port", s.path(), "--yes", "--law", "switching"])
        .args(["--duration", "100", "--rate", "500", "--json", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn vsa damp");
    let t0 = Instant::now();
    while !s.snapshot()[0].motors_on {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    ctrl_c(&child);
    let o = child.wait_with_output().expect("exit");
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("JSON even when interrupted");
    assert_eq!(v["interrupted"], true, "{v}");
    // Motors off, by the run's own shutdown (not by the cube's watchdog).
    std::thread::sleep(Duration::from_millis(20));
    let cube = s.snapshot()[0];
    assert!(!cube.motors_on && cube.activation == 0, "{cube:?}");
    assert_eq!(cube.watchdog_offs, 0, "{cube:?}");
    let summary = finalized_summary(&out);
    assert!(summary.stats.expect("stats").message_count > 10);
}

#[test]
fn read_refuses_zero_samples() {
    // Refused before the port is opened: no bus needed.
    let o = run(&["read", "--port", "/dev/no-such-port", "--samples", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--samples") && e.contains('0') && e.contains("≥ 1"),
        "{e}"
    );
}

#[test]
fn read_reports_the_rate_over_intervals() {
    // 10 samples at 100 Hz are 9 intervals of 10 ms: about 100 Hz, not 10 / 90 ms = 111 Hz.
    let s = server(&[1], "");
    let p = s.path().to_owned();
    let v = json(&run(&with_port(
        &p,
        &[
            "read",
            "--ids",
            "1",
            "--rate",
            "100",
            "--samples",
            "10",
            "--json",
        ],
    )));
    assert_eq!(v["attempted"], 10);
    let r = v["achieved_rate_hz"].as_f64().expect("rate");
    // The count of intervals is what is checked: 111 Hz would be samples over time. The schedule
    // is wall-clock, so a loaded machine may stretch an interval; the bounds allow a 10 ms stall
    // in the 90 ms and still tell 100 from 111.
    assert!(r > 80.0 && r < 106.0, "achieved_rate_hz {r}");
}

#[test]
fn plain_read_output_says_nothing_of_stopping_early_when_it_did_not() {
    let s = server(&[1], "");
    let p = s.path().to_owned();
    let o = run(&with_port(&p, &["read", "--ids", "1", "--samples", "3"]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("attempted: 3"), "{out}");
    assert!(!out.contains("stopped_early"), "{out}");
    assert!(!out.contains("null"), "{out}");
    // A run that stopped early says why.
    let s = server(&[1], "disconnect=after:50");
    let p = s.path().to_owned();
    let o = run(&with_port(
        &p,
        &["read", "--ids", "1", "--samples", "500", "--rate", "500"],
    ));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let reason = out
        .lines()
        .find_map(|l| l.strip_prefix("stopped_early: "))
        .unwrap_or_else(|| panic!("the reason: {out}"));
    assert!(reason != "null" && !reason.is_empty(), "{out}");
}
