//! `vsa damp` on the device factory's three devices, end to end with the real binary: the
//! in-process virtual bus, `--dry-run` for a serial device, a serial port that is not there, the
//! safety envelope, and `--print-config`.

use std::path::Path;

use serde_json::Value;
use vsa_log::{Log, read_summary, read_topic};

mod common;
use common::{bus_json, finalized_summary, json, out_arg, run, stderr, tmp, vsa};

/// The anticipated law, the one made for the qbmove's slow stiffness actuation, on a virtual
/// bus: the impact is the experiment's, applied by the virtual cube 0.2 s after its motors go
/// on, and recorded as applied.
#[test]
fn a_virtual_bus_applies_and_records_the_experiments_impact() {
    let dir = tmp();
    let out = out_arg(dir.path(), "virtual.mcap");
    let v = bus_json(&run(&[
        "damp",
        "--device",
        "virtual",
        "--timeout-ms",
        "20",
        "--law",
        "anticipated",
        // Not this test's concern (a stalled reply can spike the velocity estimate).
        "--max-shaft-speed",
        "500",
        "--rate",
        "500",
        "--duration",
        "2",
        "--json",
        "--out",
        &out,
    ]));
    assert_eq!(v["device"], "virtual");
    let law = &v["laws"]["anticipated"];
    assert_eq!(law["status"], "completed", "{law}");
    assert_eq!(law["disturbance"], "applied", "{law}");
    assert!(
        (law["disturbance_at_secs"].as_f64().expect("at") - 0.2).abs() < 1e-9,
        "{law}"
    );
    assert!(
        law["peak_error_rad"].as_f64().expect("peak") > 0.2,
        "the hit moved it: {law}"
    );
    let impacts = read_topic::<vsa_log::Impact>(&out, "/damp/anticipated/impact").expect("read");
    assert_eq!(impacts.messages.len(), 1);
    assert_eq!(impacts.messages[0].message.impulse_nms, Some(0.0683));
    assert!(
        read_topic::<vsa_log::JointStates>(&out, "/damp/anticipated/qbmove/1/joint_states")
            .expect("states")
            .messages
            .len()
            // 1001 ticks in 2 s at 500 Hz; on real time a loaded machine misses some (the
            // count is the machine's), so the bound asks only for most of them.
            > 500
    );
}

/// An impact no envelope allows stops the run at once: exit 1, the joint, the quantity and the
/// value named, the remaining laws not run, the log finalized with the reason in `/log`.
#[test]
fn leaving_the_safety_envelope_stops_the_experiment() {
    let dir = tmp();
    let out = out_arg(dir.path(), "envelope.mcap");
    let o = run(&[
        "damp",
        "--device",
        "virtual",
        // Virtual time: the envelope, not a loaded machine's late reply, is what stops it.
        "--clock",
        "virtual",
        "--law",
        "all",
        "--rate",
        "500",
        "--duration",
        "2",
        "--impulse",
        "0.3",
        "--json",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("JSON even when a law fails");
    assert_eq!(v["left_envelope"], true);
    let first = &v["laws"]["kmin"];
    assert_eq!(first["status"], "failed", "{first}");
    assert_eq!(first["error_kind"], "limit", "{first}");
    let stop = first["stop"].as_str().expect("text");
    assert!(
        stop.contains("joint 1 (cube 1) left the safety envelope: shaft speed = "),
        "{stop}"
    );
    assert!(
        stop.contains("safety.max_shaft_speed_rad_per_sec"),
        "{stop}"
    );
    // Stopped right after the hit at 0.2 s (0.3 N m s gives 92 rad/s at once).
    assert!(first["ticks"].as_u64().expect("ticks") < 110, "{first}");
    for law in ["kmax", "switching", "anticipated", "pid"] {
        assert_eq!(
            v["laws"][law]["status"], "not_run",
            "{law}: {}",
            v["laws"][law]
        );
    }
    assert!(
        stderr(&o).contains("left the safety envelope"),
        "{}",
        stderr(&o)
    );
    finalized_summary(Path::new(&out));
    let logs = read_topic::<Log>(&out, "/log").expect("log lines");
    assert!(
        logs.messages
            .iter()
            .any(|m| m.message.message.contains("left the safety envelope")),
        "{:?}",
        logs.messages
    );
}

/// Motors off after a run that left the envelope, seen on the virtual cube itself (through the
/// library, which keeps the in-process bus to look at).
#[test]
fn the_motors_are_off_after_the_envelope_stopped_a_run() {
    use std::sync::atomic::AtomicBool;
    use vsa_cli::config::from_toml;
    use vsa_cli::damp::{DampConfig, Law};
    use vsa_core::control::PerJoint;
    use vsa_core::hal::JointState;

    let config: DampConfig = from_toml(
        "rate_hz = 500.0\nduration_secs = 1.0\n[impact]\nimpulse_nms = 0.3\n\
         [device]\nkind = \"virtual\"\nclock = \"virtual\"\n[safety]\nmax_shaft_speed_rad_per_sec = [20.0]\n",
        "test",
    )
    .expect("valid");
    let res = config.resolve(false).expect("resolves");
    let mut dev = vsa_cli::device::open(&res.target, || res.simulator(), &res.setup).expect("open");
    let limits = vsa_core::hal::Actuator::limits(&dev, 0);
    let controller = PerJoint::new([res.controller(Law::Kmax, &limits).expect("law")]);
    let spec = res.spec;
    let out: vsa_cli::runner::RunOutcome = vsa_core::run::run(
        &mut dev,
        controller,
        &spec,
        &AtomicBool::new(false),
        &mut [JointState::default()],
        &mut [vsa_cli::runner::HOLD],
        &mut (),
    )
    .expect("no observer error")
    .into();
    let failure = out.stop.failure().expect("left the envelope");
    let err = failure
        .find::<vsa_cli::device::DeviceError<vsa_sim::SimError>>()
        .expect("the device's own error, typed");
    match err {
        vsa_cli::device::DeviceError::Envelope(v) => {
            assert_eq!(v.joint, 0);
            assert_eq!(v.quantity, vsa_cli::safety::Quantity::ShaftSpeed);
            assert!(v.value.abs() > 20.0);
        }
        other => panic!("{other:?}"),
    }
    // The switch-off was sent and verified by the driver: the virtual cube has its motors off.
    // (Virtual time: deterministic, so the envelope and not a late reply on a loaded machine
    // is what stops the run; the real-time pty path is `cli_qbmove`'s.)
    let bus = dev.virtual_time_bus().expect("virtual time");
    let cube = &bus.bus().transport().bus().cubes()[0];
    assert!(
        !cube.motors_on(),
        "motors off: activation {}",
        cube.activation()
    );
}

/// `--dry-run` runs a serial device's experiment on a virtual bus with its IDs: the port (which
/// does not exist here) is never opened.
#[test]
fn a_dry_run_never_touches_the_serial_port() {
    let dir = tmp();
    let v = bus_json(
        &vsa()
            .current_dir(dir.path())
            .args([
                "damp",
                "--port",
                "/dev/no-such-cube",
                "--ids",
                "3",
                "--law",
                "kmax",
                "--rate",
                "500",
                "--duration",
                "1",
                "--dry-run",
                "--timeout-ms",
                "20",
                // Not this test's concern (a stalled reply can spike the velocity estimate).
                "--max-shaft-speed",
                "500",
                "--json",
            ])
            .output()
            .expect("runs"),
    );
    assert_eq!(v["device"], "virtual");
    assert_eq!(v["dry_run"], true);
    assert_eq!(v["laws"]["kmax"]["status"], "completed", "{}", v["laws"]);
    let out = dir.path().join("damp-dry-run.mcap");
    assert_eq!(v["out"], "damp-dry-run.mcap");
    let s = read_summary(&out).expect("log");
    assert!(
        s.topics.contains_key("/damp/kmax/qbmove/3/joint_states"),
        "{:?}",
        s.topics.keys()
    );
}

/// A port that is not there: every law's outcome in the JSON (exit 1), and a log (named for a
/// serial run, never `damp.mcap`) that says why nothing was recorded.
#[test]
fn a_failed_connect_reports_every_law_and_logs_why() {
    let dir = tmp();
    let o = vsa()
        .current_dir(dir.path())
        .args([
            "damp",
            "--port",
            "/dev/no-such-cube",
            "--yes",
            "--law",
            "all",
            "--json",
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["order"].as_array().expect("order").len(), 5);
    for law in ["kmin", "kmax", "switching", "anticipated", "pid"] {
        let l = &v["laws"][law];
        assert_eq!(l["status"], "failed", "{law}: {l}");
        assert!(
            l["stop"]
                .as_str()
                .expect("text")
                .contains("/dev/no-such-cube"),
            "{l}"
        );
    }
    assert!(!dir.path().join("damp.mcap").exists());
    let out = v["out"].as_str().expect("out");
    assert!(
        out.starts_with("damp-serial-") && out.ends_with("Z.mcap"),
        "{out}"
    );
    let logs = read_topic::<Log>(dir.path().join(out), "/log").expect("a log that says why");
    // What real cubes cannot do (apply the impact), then one error per law.
    assert_eq!(logs.messages.len(), 6, "one line per law");
    assert!(logs.messages[0].message.message.contains("not applied"));
    assert!(
        logs.messages[1]
            .message
            .message
            .contains("opening the serial device")
    );
}

/// `--print-config` prints the TOML a run would use; it loads back (`--config`) to the same.
#[test]
fn print_config_is_the_configuration_a_run_uses() {
    let dir = tmp();
    let o = run(&[
        "damp",
        "--spring",
        "qbmove",
        "--rate",
        "2000",
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).expect("utf8");
    let t: toml::Table = text.parse().expect("TOML");
    assert_eq!(t["rate_hz"].as_float(), Some(2000.0));
    assert_eq!(t["dt_secs"].as_float(), Some(0.0005));
    assert_eq!(t["plant"]["spring"].as_str(), Some("qbmove"));
    let file = dir.path().join("printed.toml");
    std::fs::write(&file, &text).expect("write");
    let o2 = run(&[
        "damp",
        "--config",
        file.to_str().expect("utf8"),
        "--print-config",
    ]);
    assert_eq!(String::from_utf8(o2.stdout).expect("utf8"), text);
}

/// Typing the documented default inertia keeps the paper's column, and prints as typed.
#[test]
fn the_typed_default_inertia_is_the_paper_case() {
    let dir = tmp();
    let out = out_arg(dir.path(), "i.mcap");
    let v = json(&run(&[
        "damp",
        "--inertia",
        "0.00326",
        "--law",
        "switching",
        "--json",
        "--out",
        &out,
    ]));
    assert_eq!(v["laws"]["switching"]["paper_settling_time_secs"], 0.93);
    let text = v["config"]["config"]["plant"]["inertia_kg_m2"].to_string();
    assert_eq!(text, "0.00326");
}

/// Bad device tables are usage errors naming the key, before anything is touched.
#[test]
fn bad_device_tables_name_the_key() {
    let dir = tmp();
    let cfg = dir.path().join("d.toml");
    for (text, key) in [
        ("[device]\nids = [1]\n", "device.kind"),
        ("[device]\nkind = \"serial\"\n", "device.port"),
        (
            "[device]\nkind = \"virtual\"\nbaud = 9600\n",
            "device.baud = 9600",
        ),
        (
            "[device]\nkind = \"usb\"\n",
            "device.kind: unknown variant `usb`",
        ),
        (
            "[safety]\nmax_deflection_rad = [-1.0]\n[device]\nkind = \"virtual\"\n",
            "safety.max_deflection_rad = -1",
        ),
        (
            "[device]\nkind = \"sim\"\nclock = \"virtual\"\n",
            "device.clock = virtual is only for virtual devices",
        ),
        (
            "[plant]\nencoder_noise_counts = 1\n",
            "plant.encoder_noise_counts = 1 needs a quantized encoder",
        ),
        (
            "[plant]\ncounts_per_turn = 4096\nencoder_noise_counts = 9\n",
            "plant.encoder_noise_counts = 9 is out of range: must be in [0, 8]",
        ),
        (
            "[anticipated]\naccel_filter_secs = -0.1\n",
            "anticipated.accel_filter_secs = -0.1 is out of range",
        ),
    ] {
        std::fs::write(&cfg, text).expect("write");
        let o = run(&["damp", "--config", cfg.to_str().expect("utf8")]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{text}: {}", stderr(&o));
    }
}

/// The `--law` help reads as a list of laws with what each does.
#[test]
fn the_law_help_describes_each_law() {
    let o = run(&["damp", "--help"]);
    let help = String::from_utf8(o.stdout).expect("utf8");
    for line in [
        "kmin:        Constant minimum stiffness",
        "switching:   The bang-bang switching law, D3.2.2 eq. (23)",
        "all:         Every law, one after the other, with a comparison table",
    ] {
        assert!(help.contains(line), "{line}\n{help}");
    }
    assert!(!help.contains("`kmin`"), "{help}");
    assert!(help.contains("[default: 0.00326]"), "{help}");
}

/// Trials: a device from the factory resets like the device inside it (the simulator to its
/// initial state; a virtual bus's cubes driven home and settled).
#[test]
fn a_device_from_the_factory_resets_for_the_next_trial() {
    use vsa_core::hal::{Actuator, Clock, JointCommand, JointState, Reset};
    let res = vsa_cli::damp::DampConfig::default()
        .resolve(false)
        .expect("defaults");
    let mut dev = vsa_cli::device::open(
        &vsa_cli::config::device::Target::Sim,
        || res.simulator(),
        &res.setup,
    )
    .expect("opens");
    let mut start = [JointState::default()];
    dev.read(&mut start).expect("reads");
    dev.set_enabled(true).expect("on");
    dev.command(&[JointCommand::EquilibriumStiffness {
        equilibrium_rad: 0.5,
        stiffness_nm_per_rad: 1.0,
    }])
    .expect("in range");
    dev.wait_until_ns(1_000_000_000);
    let mut moved = [JointState::default()];
    dev.read(&mut moved).expect("reads");
    assert!(
        (moved[0].shaft_rad - start[0].shaft_rad).abs() > 0.1,
        "{moved:?}"
    );
    dev.reset().expect("resets");
    assert_eq!(dev.now_ns(), 0, "the clock starts again");
    let mut again = [JointState::default()];
    dev.read(&mut again).expect("reads");
    assert_eq!(again[0].shaft_rad, start[0].shaft_rad);
    assert_eq!(again[0].motor_1_rad, start[0].motor_1_rad);
}

/// Issue 15: the same damping experiment (`examples/experiments/damp-qbmove.toml`: the
/// anticipated law on the qbmove spring and servo, 1 kHz) on the virtual bus settles within
/// 10 % of the simulator run of the same plant with the same sensor: the cube's 4096-count
/// encoder with its ±1 count of noise on the simulator, the impact injected by the virtual
/// cube. The law chatters on that noise, so one run's settling time depends on where the noise
/// falls; the comparison is of the means over five impact instants (0.2 s + 0-2 ms), each run
/// deterministic: the virtual bus in virtual time (the same firmware emulation, driver and wire
/// timing as the pseudo-terminal, without the host's scheduling, which on a loaded machine loses
/// ticks and then measures the load).
#[test]
fn the_virtual_bus_settles_as_the_simulator_of_the_same_plant() {
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/experiments/damp-qbmove.toml");
    let file = file.to_str().expect("utf-8 path");
    let dir = tmp();
    let settling = |device: &[&str], at: &str| -> f64 {
        let out = out_arg(dir.path(), "cmp.mcap");
        let mut args = vec![
            "run",
            file,
            "--json",
            "--out",
            &out,
            "--",
            "--duration",
            "2",
            "--impact-at",
            at,
        ];
        args.extend_from_slice(device);
        let v = json(&run(&args));
        let law = &v["laws"]["anticipated"];
        assert_eq!(law["status"], "completed", "{law}");
        assert_eq!(law["disturbance"], "applied", "{law}");
        assert_eq!(law["missed_ticks"], 0, "{law}");
        assert!(
            law["stiffness_switches"].as_u64().expect("switches") > 100,
            "it chatters on the noise: {law}"
        );
        law["settling_time_secs"].as_f64().expect("settled")
    };
    let ats = ["0.2", "0.2005", "0.201", "0.2015", "0.202"];
    let mean =
        |device: &[&str]| ats.iter().map(|at| settling(device, at)).sum::<f64>() / ats.len() as f64;
    let sim = mean(&["--counts-per-turn", "4096", "--encoder-noise", "1"]);
    let bus = mean(&["--device", "virtual", "--clock", "virtual"]);
    assert!(
        (bus - sim).abs() <= 0.1 * sim,
        "virtual bus {bus:.3} s against simulator {sim:.3} s"
    );
}
