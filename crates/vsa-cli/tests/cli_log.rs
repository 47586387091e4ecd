//! The logs of the real binary: every message of a `vsa damp` and a `vsa read` log conforms to
//! its JSON Schema (the official Foxglove files and our own, with the `jsonschema` crate), and a
//! run killed with SIGKILL keeps all but at most its last second, read back with vsa-log's
//! reader and with Python's `mcap` stream reader.

use std::collections::HashMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use vsa_log::{
    Cut, DampSummary, Impact, JointStates, Log, LogSummary, Message, Stiffness, StiffnessSwitch,
    read_topic,
};
use vsa_sim::qbmove::{ServeConfig, serve};

mod common;
use common::{json, out_arg, run, tmp, vsa};

/// The JSON Schema of every message type we write, by schema name.
fn known_schemas() -> HashMap<&'static str, &'static str> {
    HashMap::from([
        (JointStates::SCHEMA_NAME, JointStates::JSON_SCHEMA),
        (Log::SCHEMA_NAME, Log::JSON_SCHEMA),
        (Stiffness::SCHEMA_NAME, Stiffness::JSON_SCHEMA),
        (StiffnessSwitch::SCHEMA_NAME, StiffnessSwitch::JSON_SCHEMA),
        (Impact::SCHEMA_NAME, Impact::JSON_SCHEMA),
        (DampSummary::SCHEMA_NAME, DampSummary::JSON_SCHEMA),
        (
            vsa_log::LoopTiming::SCHEMA_NAME,
            vsa_log::LoopTiming::JSON_SCHEMA,
        ),
    ])
}

fn has_null(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::Array(a) => a.iter().any(has_null),
        Value::Object(m) => m.values().any(has_null),
        _ => false,
    }
}

/// Validates every message of the log at `path` against the schema its channel carries, which
/// must be the type's schema file byte for byte; returns the log's summary.
fn assert_every_message_conforms(path: &Path) -> LogSummary {
    let known = known_schemas();
    let mut validators: HashMap<String, jsonschema::Validator> = HashMap::new();
    let mut checked = 0u64;
    let mut bad = Vec::new();
    let summary = vsa_log::for_each_message(path, |m| {
        let schema = known
            .get(m.schema_name)
            .unwrap_or_else(|| panic!("unknown schema {} on {}", m.schema_name, m.topic));
        assert_eq!(m.schema, schema.as_bytes(), "schema of {}", m.topic);
        assert_eq!(m.message_encoding, "json");
        assert_eq!(m.schema_version, Some(1), "{}", m.topic);
        let v = validators
            .entry(m.schema_name.to_owned())
            .or_insert_with(|| {
                let s: Value = serde_json::from_str(schema).expect("schema JSON");
                jsonschema::validator_for(&s).expect("schema compiles")
            });
        let instance: Value = serde_json::from_slice(m.data).expect("JSON payload");
        checked += 1;
        if has_null(&instance) || !v.is_valid(&instance) {
            let why: Vec<String> = v.iter_errors(&instance).map(|e| e.to_string()).collect();
            bad.push(format!(
                "{} seq {}: {instance} {why:?}",
                m.topic, m.sequence
            ));
        }
    })
    .expect("the log reads");
    assert_eq!(checked, summary.message_count);
    assert!(
        bad.is_empty(),
        "{} of {checked} messages do not conform; first: {}",
        bad.len(),
        bad[0]
    );
    summary
}

#[test]
fn every_message_of_a_damp_log_conforms_to_its_schema() {
    let dir = tmp();
    let out = out_arg(dir.path(), "damp.mcap");
    let v = json(&run(&["damp", "--json", "--out", &out]));
    let summary = assert_every_message_conforms(Path::new(&out));
    assert!(summary.truncated.is_none());
    // 5 laws × (5001 joint states + 5001 stiffness + 1 impact) + switches + 5 summaries.
    assert!(summary.message_count > 50_000, "{}", summary.message_count);
    // The counts per topic are the ones the run reported.
    let reported: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(v["messages"].clone()).expect("counts");
    assert_eq!(summary.message_counts(), reported);
    // The config record is complete, never silently empty.
    let config = summary.config().expect("config record");
    for key in ["toml", "json", "experiment", "vsa_version"] {
        assert!(!config.get(key).unwrap_or_default().is_empty(), "{key}");
    }
    assert_eq!(config.get("experiment"), Some("damp"));
    assert_eq!(
        config.json("json").expect("json key").expect("valid JSON"),
        v["config"]
    );
    // No chunk holds a second of log time or more.
    for c in &summary.chunks {
        assert!(c.log_time_range_ns.1 - c.log_time_range_ns.0 < 1_000_000_000);
    }
    // Typed read of one topic: the preset fraction is on the stiffness topic, in [0, 1].
    let st = read_topic::<Stiffness>(&out, "/damp/switching/sim/joint_1/stiffness").expect("read");
    assert_eq!(st.messages.len(), 5001);
    assert!(
        st.messages
            .iter()
            .all(|m| (0.0..=1.0).contains(&m.message.stiffness_fraction))
    );
    // The final, read-only tick has no command: left out, not null.
    assert!(
        st.messages[5000]
            .message
            .commanded_stiffness_nm_per_rad
            .is_none()
    );
}

#[test]
fn every_message_of_a_read_log_conforms_to_its_schema() {
    let s = serve(ServeConfig::with_ids(&[1, 2])).expect("pty server");
    let dir = tmp();
    let out = out_arg(dir.path(), "read.mcap");
    let v = json(&run(&[
        "read",
        "--port",
        s.path(),
        "--timeout-ms",
        "20",
        "--ids",
        "1,2",
        "--samples",
        "200",
        "--rate",
        "200",
        "--json",
        "--out",
        &out,
    ]));
    let ok = v["ok"].as_u64().expect("ok");
    let summary = assert_every_message_conforms(Path::new(&out));
    for id in [1, 2] {
        assert_eq!(
            summary.topics[&format!("/qbmove/{id}/joint_states")].message_count,
            ok
        );
    }
    let config = summary.config().expect("config record");
    for key in ["port", "ids", "rate_hz", "vsa_version"] {
        assert!(!config.get(key).unwrap_or_default().is_empty(), "{key}");
    }
    let js = read_topic::<JointStates>(&out, "/qbmove/2/joint_states").expect("read");
    let m = &js.messages[0].message;
    assert_eq!(m.joints[0].name, "shaft");
    assert!(
        m.joints[0].effort.is_none(),
        "the shaft's effort is not measured"
    );
    assert!(
        m.joints[1].effort.is_some(),
        "motor currents are read by default"
    );
    assert!(m.joints[1].velocity.is_none());
    // Without currents, the motors have no effort at all (not a 0 A that was never measured).
    let out2 = out_arg(dir.path(), "read2.mcap");
    json(&run(&[
        "read",
        "--port",
        s.path(),
        "--timeout-ms",
        "20",
        "--samples",
        "10",
        "--no-currents",
        "--json",
        "--out",
        &out2,
    ]));
    assert_every_message_conforms(Path::new(&out2));
    let js = read_topic::<JointStates>(&out2, "/qbmove/1/joint_states").expect("read");
    assert!(
        js.messages
            .iter()
            .all(|m| m.message.joints[1].effort.is_none())
    );
}

/// What a SIGKILL left, as read back.
struct Killed {
    /// Messages recovered on the topic.
    recovered: usize,
    /// Log time of the last recovered message (ns).
    last_ns: u64,
    /// Log time the run had reached when it was killed, estimated from the wall clock (ns):
    /// the log time of the first chunk seen in the file plus the wall time from then to the
    /// kill. A lower bound of the true value for runs paced by the wall clock.
    killed_at_ns: u64,
    summary: LogSummary,
}

/// Starts `cmd` (which writes `path`), waits until the file holds a finished chunk of `topic`,
/// lets it run `run_for` more, kills it with SIGKILL, and reads back what is left.
fn kill_mid_run(mut cmd: Command, path: &Path, topic: &str, run_for: Duration) -> Killed {
    let mut child: Child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let t0 = Instant::now();
    // The first finished chunk (the recorder finishes one every second of log time).
    let (seen_at, seen_ns) = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no finished chunk in {}",
            path.display()
        );
        // The file is being written: a read may see a cut, or nothing yet.
        if let Ok(m) = read_topic::<JointStates>(path, topic)
            && let Some(last) = m.messages.last()
        {
            break (Instant::now(), last.log_time_ns);
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    std::thread::sleep(run_for);
    let killed_at_ns = seen_ns + seen_at.elapsed().as_nanos() as u64;
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert_eq!(status.signal(), Some(9), "{status:?}: killed by SIGKILL");

    let got = read_topic::<JointStates>(path, topic).expect("a killed log reads");
    let cut = got
        .truncated
        .as_ref()
        .expect("the reader says the file was cut short");
    assert!(
        matches!(cut.cut, Cut::UnfinishedChunk | Cut::NoFooter),
        "{cut}"
    );
    assert!(cut.to_string().contains(&*path.to_string_lossy()));
    // What was recovered is whole: every sequence number from 0, times going up.
    for (k, m) in got.messages.iter().enumerate() {
        assert_eq!(m.sequence as usize, k, "{topic}");
    }
    assert!(
        got.messages
            .windows(2)
            .all(|w| w[0].log_time_ns < w[1].log_time_ns)
    );
    let last_ns = got.messages.last().map_or(0, |m| m.log_time_ns);
    assert!(last_ns >= seen_ns, "chunks seen before the kill are kept");
    let summary = vsa_log::read_summary(path).expect("summary of a killed log");
    assert!(summary.truncated.is_some());
    assert!(summary.config().is_some(), "the config record survives");
    for c in &summary.chunks {
        assert!(
            c.log_time_range_ns.1 - c.log_time_range_ns.0 < 1_000_000_000,
            "{c:?}"
        );
    }
    python_stream_reader_agrees(path, &summary);
    Killed {
        recovered: got.messages.len(),
        last_ns,
        killed_at_ns,
        summary,
    }
}

/// The workspace's Python venv (created by `scripts/test.sh`, with the `mcap` package).
fn venv_python() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    p.exists().then_some(p)
}

const PY_STREAM: &str = r#"
import sys
from mcap.stream_reader import StreamReader
from mcap.records import Message
n, last, err = 0, -1, "none"
try:
    with open(sys.argv[1], "rb") as f:
        for r in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records:
            if isinstance(r, Message):
                n += 1
                last = max(last, r.log_time)
except Exception as e:
    err = type(e).__name__
print(n, last, err)
"#;

/// Python's `mcap` stream reader recovers the same messages from the killed file.
fn python_stream_reader_agrees(path: &Path, summary: &LogSummary) {
    let Some(python) = venv_python() else {
        eprintln!(
            "note: no .venv/bin/python (scripts/test.sh creates it): skipped Python's mcap stream reader on {}",
            path.display()
        );
        return;
    };
    let o = Command::new(python)
        .args(["-c", PY_STREAM])
        .arg(path)
        .output()
        .expect("python runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let mut it = text.split_whitespace();
    let n: u64 = it.next().and_then(|s| s.parse().ok()).expect("count");
    let last: i64 = it.next().and_then(|s| s.parse().ok()).expect("last");
    let err = it.next().unwrap_or_default().to_owned();
    eprintln!("python mcap stream reader: {n} messages, last log time {last} ns, ended with {err}");
    assert_eq!(
        n, summary.message_count,
        "python and vsa-log recover the same"
    );
    let ours_last = summary.log_time_range_ns.map_or(-1, |(_, hi)| hi as i64);
    assert_eq!(last, ours_last);
}

fn report(what: &str, k: &Killed, rate_hz: f64) {
    let lost_secs = (k.killed_at_ns as f64 - k.last_ns as f64) * 1e-9;
    eprintln!(
        "{what}: killed at ≈ {:.3} s of log time; recovered {} messages on the topic ({} in all, {} chunks), the last at {:.3} s: lost ≈ {lost_secs:.3} s ({:.0} samples at {rate_hz} Hz)",
        k.killed_at_ns as f64 * 1e-9,
        k.recovered,
        k.summary.message_count,
        k.summary.chunks.len(),
        k.last_ns as f64 * 1e-9,
        lost_secs * rate_hz,
    );
}

/// Log time paced by the wall clock: all but at most the last second (+ 0.2 s for the test's
/// own polling and scheduling) is recovered.
/// `min_fraction` of the periods up to the last recovered message must have a message: on a
/// pty bus a loaded machine misses ticks (tolerated read errors, not recorded), so a bus run
/// asks less; that nothing *recorded* was lost is the sequence-number check of
/// [`kill_mid_run`].
fn assert_lost_at_most_a_second(k: &Killed, period_ns: u64, min_fraction: f64) {
    assert!(
        k.last_ns + 1_200_000_000 >= k.killed_at_ns,
        "lost more than a second: last recovered {} ns, killed at ≈ {} ns",
        k.last_ns,
        k.killed_at_ns
    );
    // And nothing before was dropped: about one message per period up to the last.
    let expected = k.last_ns / period_ns + 1;
    assert!(
        k.recovered as f64 >= expected as f64 * min_fraction,
        "{} recovered, {expected} ticks up to the last",
        k.recovered
    );
}

#[test]
fn read_killed_with_sigkill_keeps_all_but_the_last_second() {
    let s = serve(ServeConfig::with_ids(&[1])).expect("pty server");
    let dir = tmp();
    let path = dir.path().join("read-killed.mcap");
    let mut cmd = vsa();
    cmd.args(["read", "--port", s.path(), "--timeout-ms", "20"])
        .args(["--rate", "200", "--out"])
        .arg(&path);
    let k = kill_mid_run(
        cmd,
        &path,
        "/qbmove/1/joint_states",
        // Half a second into the fourth second: the kill lands mid-chunk.
        Duration::from_millis(2500),
    );
    report("vsa read --rate 200", &k, 200.0);
    assert_lost_at_most_a_second(&k, 5_000_000, 0.9);
    assert!(k.recovered >= 400, "{}", k.recovered);
}

#[test]
fn damp_on_a_bus_killed_with_sigkill_keeps_all_but_the_last_second() {
    let s = serve(ServeConfig::with_ids(&[1])).expect("pty server");
    let dir = tmp();
    let path = dir.path().join("damp-bus-killed.mcap");
    let mut cmd = vsa();
    // 100 Hz: a 10 ms period gives each request an 8 ms deadline, so the run survives the other
    // tests of this file running at full speed beside it (at 500 Hz, 1.6 ms deadlines, ten
    // missed replies in a row ended it before its first second of log).
    cmd.args(["damp", "--port", s.path(), "--yes", "--law", "switching"])
        .args(["--duration", "100", "--rate", "100", "--out"])
        .arg(&path);
    let k = kill_mid_run(
        cmd,
        &path,
        "/damp/switching/qbmove/1/joint_states",
        Duration::from_millis(2500),
    );
    report("vsa damp --port (virtual bus) --rate 100", &k, 100.0);
    // Up to 10 missed ticks in a row are tolerated on a bus; under load (CI with other builds)
    // 11 % of them were seen missed at 500 Hz.
    assert_lost_at_most_a_second(&k, 10_000_000, 0.75);
    let st = read_topic::<Stiffness>(&path, "/damp/switching/qbmove/1/stiffness").expect("read");
    assert_eq!(
        st.messages.len(),
        k.recovered,
        "both topics up to the same tick"
    );
}

#[test]
fn damp_on_the_simulator_killed_with_sigkill_keeps_every_finished_second() {
    // The simulator runs many times faster than the wall clock, so the kill time in log time is
    // not known from outside; what is checked is that everything but the one unfinished chunk
    // (under a second of log time, like every chunk) is recovered, whole.
    let dir = tmp();
    let path = dir.path().join("damp-sim-killed.mcap");
    let mut cmd = vsa();
    cmd.args([
        "damp",
        "--law",
        "switching",
        "--duration",
        "100000",
        "--out",
    ])
    .arg(&path);
    let topic = "/damp/switching/sim/joint_1/joint_states";
    let k = kill_mid_run(cmd, &path, topic, Duration::from_millis(1500));
    eprintln!(
        "vsa damp (simulator): recovered {} joint states up to {:.3} s of log time, {} chunks",
        k.recovered,
        k.last_ns as f64 * 1e-9,
        k.summary.chunks.len()
    );
    // The chunks end at whole seconds of log time (1 kHz: the last tick of each second).
    assert_eq!((k.last_ns + 1_000_000) % 1_000_000_000, 0, "{}", k.last_ns);
    assert_eq!(k.recovered as u64, k.last_ns / 1_000_000 + 1);
    assert!(k.last_ns >= 1_000_000_000, "ran past its first second");
    let st = read_topic::<Stiffness>(&path, "/damp/switching/sim/joint_1/stiffness").expect("read");
    assert_eq!(
        st.messages.len(),
        k.recovered,
        "both topics up to the same tick"
    );
}
