//! The firmware (examples/firmware) under QEMU agrees bit for bit with the host.
//!
//! `scripts/firmware.sh` builds the firmware for a Cortex-M4F and a Cortex-M7, runs it on QEMU's
//! `mps2-an386` and `mps2-an500` with several impulse magnitudes, writes what each printed to
//! `target/firmware/an386.txt` and `target/firmware/an500.txt` (or `$VSA_FIRMWARE_OUT_DIR`), and
//! then runs this test, which recomputes every run with
//! [`vsa::base::closed_loop::damping_reference`] on the host and compares the bit patterns.

use std::collections::BTreeMap;
use std::path::PathBuf;

use vsa::base::closed_loop::{RunSummary, damping_reference};

/// The machines and what runs on them.
const MACHINES: [(&str, &str); 2] = [
    ("an386", "Cortex-M4F, soft-float f64"),
    ("an500", "Cortex-M7, double-precision FPU"),
];

/// The default impulse of the damping experiment, and its settling time (s) under the
/// switching law (about 0.89 s; the paper reports 0.93 s).
const PAPER_IMPULSE: &str = "0.0683";
const PAPER_SETTLING_SECS: (f64, f64) = (0.85, 0.95);

/// One line of the firmware's output.
#[derive(Debug)]
struct FirmwareRun {
    /// The argument as given on the command line.
    impulse_arg: String,
    impulse_nms: f64,
    settling_bits: Option<u64>,
    hash: u64,
    switches: u32,
    steps: u64,
    /// Optional extra fields (newer firmware prints them).
    peak_bits: Option<u64>,
    energy_bits: Option<u64>,
}

fn out_dir() -> PathBuf {
    match std::env::var_os("VSA_FIRMWARE_OUT_DIR") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/firmware"),
    }
}

fn hex(machine: &str, line: &str, key: &str, v: &str) -> u64 {
    u64::from_str_radix(v, 16)
        .unwrap_or_else(|e| panic!("{machine}: `{key}={v}` is not a hex u64 ({e}) in: {line}"))
}

fn parse_line(machine: &str, line: &str) -> FirmwareRun {
    assert!(
        !line.starts_with("error:"),
        "{machine}: the firmware reported an error: {line}"
    );
    let mut fields = BTreeMap::new();
    for word in line.split_ascii_whitespace() {
        let (k, v) = word
            .split_once('=')
            .unwrap_or_else(|| panic!("{machine}: `{word}` is not key=value in: {line}"));
        assert!(
            fields.insert(k, v).is_none(),
            "{machine}: `{k}` given twice in: {line}"
        );
    }
    let get = |k: &str| -> &str {
        fields
            .get(k)
            .copied()
            .unwrap_or_else(|| panic!("{machine}: no `{k}=` field in: {line}"))
    };
    let impulse_arg = get("impulse_nms").to_owned();
    let impulse_nms: f64 = impulse_arg
        .parse()
        .unwrap_or_else(|e| panic!("{machine}: impulse `{impulse_arg}` ({e}) in: {line}"));
    let settling_bits = match get("settling_bits") {
        "none" => None,
        v => Some(hex(machine, line, "settling_bits", v)),
    };
    let int = |k: &str| -> u64 {
        get(k)
            .parse()
            .unwrap_or_else(|e| panic!("{machine}: `{k}` is not an integer ({e}) in: {line}"))
    };
    FirmwareRun {
        impulse_arg,
        impulse_nms,
        settling_bits,
        hash: hex(machine, line, "hash", get("hash")),
        switches: u32::try_from(int("switches"))
            .unwrap_or_else(|e| panic!("{machine}: switches ({e}) in: {line}")),
        steps: int("steps"),
        peak_bits: fields
            .get("peak_bits")
            .map(|v| hex(machine, line, "peak_bits", v)),
        energy_bits: fields
            .get("energy_bits")
            .map(|v| hex(machine, line, "energy_bits", v)),
    }
}

fn read_runs(machine: &str) -> Vec<FirmwareRun> {
    let path = out_dir().join(format!("{machine}.txt"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read {} ({e}): run scripts/firmware.sh (it builds the firmware, runs it \
             under qemu-system-arm and then this test), or set VSA_FIRMWARE_OUT_DIR",
            path.display()
        )
    });
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| parse_line(machine, l))
        .collect()
}

fn settling_secs(bits: Option<u64>) -> Option<f64> {
    bits.map(f64::from_bits)
}

fn check_against_host(machine: &str, run: &FirmwareRun, host: &RunSummary) {
    let what = format!("{machine}, impulse {}", run.impulse_arg);
    assert_eq!(
        run.settling_bits,
        host.settling_time_secs.map(f64::to_bits),
        "{what}: settling time differs: firmware {:?} s, host {:?} s",
        settling_secs(run.settling_bits),
        host.settling_time_secs
    );
    assert_eq!(
        run.hash, host.state_hash,
        "{what}: state hash differs: firmware {:016x}, host {:016x}",
        run.hash, host.state_hash
    );
    assert_eq!(
        run.switches, host.stiffness_switches,
        "{what}: stiffness switches"
    );
    assert_eq!(run.steps, host.steps, "{what}: steps");
    if let Some(b) = run.peak_bits {
        assert_eq!(b, host.peak_error_rad.to_bits(), "{what}: peak error bits");
    }
    if let Some(b) = run.energy_bits {
        assert_eq!(
            b,
            host.residual_energy_j.to_bits(),
            "{what}: residual energy bits"
        );
    }
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware build; scripts/firmware.sh runs it"]
fn firmware_matches_host_bit_for_bit() {
    let mut magnitudes_per_machine = Vec::new();
    for (machine, cpu) in MACHINES {
        let runs = read_runs(machine);
        assert!(
            runs.len() >= 4,
            "{machine} ({cpu}): only {} magnitudes were run, want at least 4",
            runs.len()
        );
        let mut hashes = BTreeMap::new();
        for run in &runs {
            let host = damping_reference(run.impulse_nms).unwrap_or_else(|e| {
                panic!(
                    "{machine}: host run of impulse {} failed: {e}",
                    run.impulse_arg
                )
            });
            check_against_host(machine, run, &host);

            // Plausibility of the run itself, beyond agreement: 5 s at 1 ms, settled well
            // before the end (the impulse is at 0.2 s).
            assert_eq!(run.steps, 5000, "{machine}: 5 s at 1 ms");
            let t = settling_secs(run.settling_bits).unwrap_or_else(|| {
                panic!(
                    "{machine}: impulse {} never settled into the band",
                    run.impulse_arg
                )
            });
            assert!(
                t > 0.0 && t < 4.5,
                "{machine}: impulse {}: settling time {t} s is implausible",
                run.impulse_arg
            );
            assert!(
                run.switches > 0,
                "{machine}: impulse {}: the law never switched stiffness",
                run.impulse_arg
            );
            if let Some(other) = hashes.insert(run.hash, run.impulse_arg.as_str()) {
                assert_eq!(
                    other.parse::<f64>().ok(),
                    Some(run.impulse_nms),
                    "{machine}: impulses {other} and {} gave the same state hash {:016x}",
                    run.impulse_arg,
                    run.hash
                );
            }
        }

        let paper = runs
            .iter()
            .find(|r| r.impulse_arg == PAPER_IMPULSE)
            .unwrap_or_else(|| panic!("{machine}: the paper's impulse {PAPER_IMPULSE} not run"));
        let t = settling_secs(paper.settling_bits).unwrap_or(f64::NAN);
        assert!(
            (PAPER_SETTLING_SECS.0..=PAPER_SETTLING_SECS.1).contains(&t),
            "{machine}: impulse {PAPER_IMPULSE} settled in {t} s, expected about 0.89 s"
        );

        // A larger impulse (in magnitude) leaves the band later: settling time is monotone in |J|.
        let mut by_size: Vec<(f64, f64, &str)> = runs
            .iter()
            .map(|r| {
                (
                    r.impulse_nms.abs(),
                    settling_secs(r.settling_bits).unwrap_or(f64::NAN),
                    r.impulse_arg.as_str(),
                )
            })
            .collect();
        by_size.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in by_size.windows(2) {
            assert!(
                w[0].1 <= w[1].1,
                "{machine}: impulse {} settled in {} s, later than the larger {} ({} s)",
                w[0].2,
                w[0].1,
                w[1].2,
                w[1].1
            );
        }

        magnitudes_per_machine.push(
            runs.iter()
                .map(|r| r.impulse_arg.clone())
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(
        magnitudes_per_machine[0], magnitudes_per_machine[1],
        "an386 and an500 ran different magnitudes"
    );
}
