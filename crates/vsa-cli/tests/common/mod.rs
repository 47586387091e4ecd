//! Helpers shared by the CLI's end-to-end tests: the real `vsa` binary, its output, its logs.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

use serde_json::Value;

/// The `vsa` binary Cargo built for these tests.
pub fn vsa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vsa"))
}

/// Run `vsa args…` to the end (stdin closed: nothing waits for an answer).
pub fn run(args: &[&str]) -> Output {
    vsa()
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the vsa binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The one JSON object a successful run printed.
pub fn json(o: &Output) -> Value {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        stderr(o)
    );
    serde_json::from_slice(&o.stdout).expect("stdout is one JSON object")
}

/// The one JSON object of a `vsa damp` run on a bus: exit 0, or 3 ("finished with data loss")
/// exactly when a law missed ticks (failed reads, which a loaded machine causes now and then).
pub fn bus_json(o: &Output) -> Value {
    let code = o.status.code();
    assert!(matches!(code, Some(0 | 3)), "exit {code:?}: {}", stderr(o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("stdout is one JSON object");
    let missed: u64 = v["laws"]
        .as_object()
        .expect("laws")
        .values()
        .map(|l| l["missed_ticks"].as_u64().expect("missed_ticks"))
        .sum();
    assert_eq!(
        code,
        Some(if missed > 0 { 3 } else { 0 }),
        "{missed} missed ticks: {}",
        stderr(o)
    );
    if missed > 0 {
        assert!(
            stderr(o).contains("finished with data loss"),
            "{}",
            stderr(o)
        );
    }
    v
}

pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// `dir/name` as an argument.
pub fn out_arg(dir: &Path, name: &str) -> String {
    dir.join(name).to_string_lossy().into_owned()
}

/// The summary of the MCAP file at `path`, which must have been finalized.
pub fn finalized_summary(path: &Path) -> mcap::Summary {
    let bytes = std::fs::read(path).expect("log exists");
    mcap::Summary::read(&bytes)
        .expect("readable summary")
        .expect("the log was finalized (it has a summary)")
}

/// Send SIGINT (what Ctrl-C sends) to a child process.
pub fn ctrl_c(child: &Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
}

/// Run `vsa args…` in `dir` (stdin closed): the exit code, stdout and stderr.
pub fn run_in(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = vsa()
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("the vsa binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).expect("utf-8 stdout"),
        String::from_utf8(out.stderr).expect("utf-8 stderr"),
    )
}

/// Pixels of a PNG that are clearly not white (any channel below 200).
pub fn inked(path: &Path) -> usize {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("open the PNG"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).expect("decodes");
    let bytes = frame.color_type.samples();
    buf[..frame.buffer_size()]
        .chunks_exact(bytes)
        .filter(|p| p[..3].iter().any(|&c| c < 200))
        .count()
}
