//! `vsa kick` end to end: every model planned by the core, played back on the simulator
//! through `hal::Actuator`, the simulated `q(T)`, `q̇(T)` against the plan, the log read back,
//! the CLI's JSON, and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;
use std::sync::atomic::AtomicBool;

use serde_json::Value;
use vsa_cli::kick::{self, KickConfig, KickModel, KickPlan, KickReport, Schedule};
use vsa_log::{
    JointStates, KickInput, KickPlanSample, KickSummary, KickSwitch, LoopTiming, read_summary,
    read_topic,
};

const PI: f64 = std::f64::consts::PI;

fn run_model(dir: &Path, config: KickConfig) -> KickReport {
    let name = format!(
        "{}-{}-{}.mcap",
        config.model.name(),
        config.terminal_time_secs,
        config.rate_hz
    );
    let c = KickConfig {
        out: Some(dir.join(name)),
        ..config
    };
    let r = c.resolve().expect("valid configuration");
    kick::run(&r, &AtomicBool::new(false), &mut ()).expect("runs")
}

fn model(m: KickModel) -> KickConfig {
    KickConfig {
        model: m,
        ..KickConfig::default()
    }
}

/// The bound on what sampling the switches costs at the end (see `run.rs`): each switch lands
/// within `P/2` of its instant; a `θ` step of `2θ_max` moved by `δ` moves `q(T)` by at most
/// `2θ_max·ω·δ` and `q̇(T)` by `2θ_max·ω²·δ`; a `k` switch by less (its torque jump is at most
/// `(k_max − k_min)·|q − θ|`, bounded the same way with `|q − θ| ≤ 2θ_max·(1 + ρ)` here).
fn sampling_bound(r: &KickReport, c: &KickConfig) -> (f64, f64) {
    let w = (c.k_max_nm_per_rad / c.inertia_kg_m2).sqrt();
    let rho = w / (c.k_min_nm_per_rad / c.inertia_kg_m2).sqrt();
    let half = 0.5 * r.period_ns as f64 * 1e-9;
    let theta = r.motor_switch_times_secs.len() as f64 * 2.0 * c.theta_max_rad;
    let k = r.stiffness_switch_times_secs.len() as f64 * 2.0 * c.theta_max_rad * (1.0 + rho);
    ((theta + k) * w * half, (theta + k) * w * w * half)
}

#[test]
fn every_model_plays_back_close_to_its_plan() {
    let dir = tempfile::tempdir().unwrap();
    for m in KickModel::ALL {
        let c = model(m);
        let r = run_model(dir.path(), c.clone());
        assert!(r.completed, "{m:?}: {}", r.stop);
        let s = &r.simulated;
        assert!(
            s.peak_motor_rad <= r.motor_range_rad,
            "{m:?} commanded {} beyond ±{}",
            s.peak_motor_rad,
            r.motor_range_rad
        );
        match m {
            KickModel::SeaSpeed | KickModel::SeaAccel | KickModel::SeaConstrained => {
                // θ(t) is continuous: sampling it at the middle of each hold costs O(P²).
                let q = s.final_position_rad.unwrap();
                let v = s.final_speed_rad_per_sec.unwrap();
                assert!(q.abs() <= 1e-5, "{m:?}: q(T) = {q}");
                assert!(
                    (v - r.final_speed_rad_per_sec).abs() <= 1e-5 * r.final_speed_rad_per_sec,
                    "{m:?}: {v} vs {}",
                    r.final_speed_rad_per_sec
                );
                if m != KickModel::SeaConstrained {
                    // Table I (S), (A) bound only the motor's speed / acceleration.
                    assert!(r.motor_range_rad >= PI, "{}", r.motor_range_rad);
                } else {
                    assert_eq!(r.motor_range_rad, PI);
                }
            }
            KickModel::SeaPosition | KickModel::Vsa => {
                let (bq, bv) = sampling_bound(&r, &c);
                let q = s.final_position_rad.unwrap();
                let v = s.final_speed_rad_per_sec.unwrap();
                assert!(q.abs() <= bq, "{m:?}: q(T) = {q} > {bq}");
                assert!(
                    (v - r.final_speed_rad_per_sec).abs() <= bv,
                    "{m:?}: {v} vs {r:?}"
                );
                assert_eq!(r.motor_range_rad, PI, "the kick model's own θ_max");
            }
            KickModel::Hammer => {
                // The closed-form prediction of the ideal shot (34.459 rad/s at 2.7378 s).
                assert!(
                    (r.final_speed_rad_per_sec - 34.459205).abs() < 1e-5,
                    "{r:?}"
                );
                let hit = s.hit_at_secs.unwrap();
                let speed = s.hit_speed_rad_per_sec.unwrap();
                assert!(
                    (hit - r.terminal_time_secs).abs() < 2e-3,
                    "hit at {hit}: {r:?}"
                );
                assert!(
                    (speed - r.final_speed_rad_per_sec).abs() < 1e-3 * r.final_speed_rad_per_sec,
                    "{speed} vs {r:?}"
                );
                assert!(speed > 2.0 * 2f64.sqrt() * 2.5 * PI, "beats constant k_max");
            }
        }
    }
}

#[test]
fn the_playback_converges_to_the_plan_as_the_rate_rises() {
    let dir = tempfile::tempdir().unwrap();
    for (m, one) in [(KickModel::SeaPosition, false), (KickModel::Vsa, true)] {
        let mut errors = Vec::new();
        for rate in [1000.0, 4000.0, 16000.0] {
            let c = KickConfig {
                rate_hz: rate,
                one_switch: one,
                ..model(m)
            };
            let r = run_model(dir.path(), c.clone());
            let (bq, bv) = sampling_bound(&r, &c);
            let q = r.simulated.final_position_rad.unwrap();
            let v = r.simulated.final_speed_rad_per_sec.unwrap();
            assert!(q.abs() <= bq, "{m:?} at {rate} Hz: q(T) = {q} > {bq}");
            assert!(
                (v - r.final_speed_rad_per_sec).abs() <= bv,
                "{m:?} at {rate} Hz"
            );
            errors.push(q.abs());
        }
        // Sixteen times the rate: the bound is sixteen times smaller, and so is the error
        // (at least four times, whatever the switches' phase on the grid).
        assert!(errors[2] < errors[0] / 4.0, "{m:?}: {errors:?}");
    }
}

#[test]
fn the_log_holds_plan_states_switches_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let c = KickConfig {
        one_switch: true,
        out: Some(dir.path().join("kick.mcap")),
        ..KickConfig::default()
    };
    let res = c.resolve().unwrap();
    let plan = KickPlan::new(&res).unwrap();
    let r = kick::run_plan(&res, &plan, &AtomicBool::new(false), &mut ()).unwrap();
    let path = &r.out;
    let summary = read_summary(path).unwrap();
    let count = |t: &str| summary.topics[t].message_count;
    assert_eq!(count("/kick/plan"), 2001);
    assert_eq!(count("/kick/sim/joint_1/joint_states"), 2001);
    assert_eq!(count("/kick/sim/joint_1/stiffness"), 2001);
    assert_eq!(count("/kick/switches"), 3);
    assert_eq!(count("/kick/summary"), 1);
    assert_eq!(
        summary.topics["/kick/plan"].schema_name,
        "vsa.KickPlanSample"
    );
    assert_eq!(
        summary.topics["/kick/switches"].schema_name,
        "vsa.KickSwitch"
    );
    assert_eq!(
        summary.topics["/kick/summary"].schema_name,
        "vsa.KickSummary"
    );
    assert_eq!(r.messages["/kick/plan"], 2001);
    // The summary message is the report.
    let s = read_topic::<KickSummary>(path, "/kick/summary").unwrap();
    let s = &s.messages[0].message;
    assert_eq!(s, &r.message(2_000_000_000));
    assert_eq!(s.model, "vsa");
    assert!((s.planned_final_speed_rad_per_sec - 28.91663).abs() < 1e-4);
    // The plan topic is the plan, its predicted state ends at q(T) = 0.
    let samples = read_topic::<KickPlanSample>(path, "/kick/plan").unwrap();
    for m in samples.messages.iter().step_by(97) {
        let t = m.log_time_ns as f64 * 1e-9;
        let p = plan.at(t).unwrap();
        assert_eq!(m.message.motor_rad, p.motor_rad);
        assert_eq!(m.message.stiffness_nm_per_rad, p.stiffness_nm_per_rad);
        assert_eq!(m.message.position_rad, p.link.map(|l| l.0));
    }
    let last = &samples.messages[2000].message;
    assert!(last.position_rad.unwrap().abs() < 1e-9);
    // Each switch is on the tick nearest its planned instant.
    let sw = read_topic::<KickSwitch>(path, "/kick/switches").unwrap();
    let inputs: Vec<KickInput> = sw.messages.iter().map(|m| m.message.input).collect();
    assert_eq!(
        inputs,
        [
            KickInput::Stiffness,
            KickInput::Stiffness,
            KickInput::MotorPosition
        ]
    );
    for m in &sw.messages {
        let planned = m.message.planned_at_secs.unwrap();
        let applied = m.log_time_ns as f64 * 1e-9;
        assert!((applied - planned).abs() <= 0.5e-3 + 1e-12, "{m:?}");
    }
    assert_eq!(sw.messages[0].message.from_nm_per_rad, Some(6.25));
    assert_eq!(sw.messages[0].message.to_nm_per_rad, Some(1.0));
    assert_eq!(sw.messages[2].message.to_rad, Some(PI));
    // The executed states end where the report says.
    let js = read_topic::<JointStates>(path, "/kick/sim/joint_1/joint_states").unwrap();
    let end = &js.messages[2000];
    assert_eq!(end.log_time_ns, 2_000_000_000);
    assert_eq!(
        end.message.joints[0].position,
        r.simulated.final_position_rad
    );
}

#[test]
fn the_log_holds_every_ticks_timing_in_simulated_time() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_model(
        dir.path(),
        KickConfig {
            one_switch: true,
            rate_hz: 500.0,
            ..KickConfig::default()
        },
    );
    assert!(r.completed);
    assert_eq!(r.ticks, 1001);
    assert_eq!(r.messages["/kick/loop_timing"], r.ticks);
    let summary = read_summary(&r.out).unwrap();
    assert_eq!(
        summary.topics["/kick/loop_timing"].schema_name,
        "vsa.LoopTiming"
    );
    let t = read_topic::<LoopTiming>(&r.out, "/kick/loop_timing").unwrap();
    assert_eq!(t.messages.len() as u64, r.ticks, "one message per tick");
    // Simulated time: every period is the control period (2 ms) exactly, every part 0 s.
    for (k, m) in t.messages.iter().enumerate() {
        assert_eq!(m.log_time_ns, k as u64 * 2_000_000);
        let m = &m.message;
        assert_eq!(m.tick, k as u64);
        assert_eq!(m.period_secs, (k > 0).then_some(0.002), "tick {k}");
        assert_eq!(
            (m.late_secs, m.read_secs, m.control_secs, m.write_secs),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert!(!m.overrun);
    }
}

#[test]
fn the_hammer_logs_the_laws_own_switches() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_model(dir.path(), model(KickModel::Hammer));
    let sw = read_topic::<KickSwitch>(&r.out, "/kick/switches").unwrap();
    let hit = r.simulated.hit_at_secs.unwrap();
    let got: Vec<(KickInput, f64)> = sw
        .messages
        .iter()
        .map(|m| (m.message.input, m.log_time_ns as f64 * 1e-9))
        .filter(|&(_, t)| t < hit)
        .collect();
    // k_max → k_min where q̈ changes sign (t_S₂ = π/5), then throw and stiffen together when
    // the backswing stops (π/5 + π/2), each on a tick, none planned (after the hit the law
    // goes on: it softens as the link slows down).
    assert_eq!(got.len(), 3, "{got:?}");
    assert_eq!(got[0].0, KickInput::Stiffness);
    assert!((got[0].1 - PI / 5.0).abs() <= 1.5e-3, "{got:?}");
    for g in &got[1..] {
        assert!((g.1 - (PI / 5.0 + PI / 2.0)).abs() <= 1.5e-3, "{got:?}");
    }
    assert!(
        sw.messages
            .iter()
            .all(|m| m.message.planned_at_secs.is_none())
    );
}

#[test]
fn a_stop_flag_ends_the_playback_and_the_log_is_finalized() {
    let dir = tempfile::tempdir().unwrap();
    let c = KickConfig {
        out: Some(dir.path().join("stopped.mcap")),
        one_switch: true,
        ..KickConfig::default()
    };
    let r = kick::run(&c.resolve().unwrap(), &AtomicBool::new(true), &mut ()).unwrap();
    assert!(r.interrupted && !r.completed, "{r:?}");
    assert_eq!(r.simulated.final_speed_rad_per_sec, None);
    let s = read_topic::<KickSummary>(&r.out, "/kick/summary").unwrap();
    assert!(s.truncated.is_none());
    assert_eq!(s.messages[0].message.stop, "interrupted");
    assert!(
        s.messages[0]
            .message
            .simulated_final_speed_rad_per_sec
            .is_none()
    );
}

#[test]
fn constrained_and_model_s_switches_are_of_their_own_input() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_model(dir.path(), model(KickModel::SeaConstrained));
    assert!(
        r.switches
            .iter()
            .all(|s| s.input == KickInput::MotorAcceleration)
    );
    assert!(r.stiffness_switch_times_secs.is_empty());
    let r = run_model(dir.path(), model(KickModel::SeaSpeed));
    assert_eq!(r.switches.len(), 1);
    assert_eq!(r.switches[0].input, KickInput::MotorSpeed);
    assert_eq!((r.switches[0].from, r.switches[0].to), (-3.0, 3.0));
    let plan = KickPlan::new(&model(KickModel::SeaSpeed).resolve().unwrap()).unwrap();
    assert!(matches!(plan.schedule, Schedule::Sea(_)));
    let p = plan.at(0.1).unwrap();
    assert_eq!(p.motor_rad_per_sec, Some(-3.0));
    assert!((p.motor_rad + 0.3).abs() < 1e-12);
}

// --- the binary -------------------------------------------------------------------------------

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

fn json_run(args: &[&str], dir: &Path) -> Value {
    let mut a = vec!["kick", "--json"];
    a.extend_from_slice(args);
    let (code, out, err) = vsa(&a, dir);
    assert_eq!(code, 0, "{args:?}: {err}");
    assert!(
        !out.contains("NaN") && !out.contains("null,\"final"),
        "{out}"
    );
    serde_json::from_str(&out).unwrap()
}

fn times(v: &Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} in {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn near(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// Issue 11 item 4: `--model vsa` is the best policy found with θ and k free (relaxation (b)),
/// `--one-switch` Theorem 1's class; both pinned at several T (the numbers of
/// `vsa_core::control::kick::check`'s findings table).
#[test]
fn vsa_kick_pins_the_best_policy_and_theorem_1_at_several_terminal_times() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // (T, Theorem 1, (b), (b)'s θ switches, (b)'s k switches)
    type Case<'a> = (&'a str, f64, f64, &'a [f64], &'a [f64]);
    let cases: [Case; 3] = [
        ("0.5", 4.3797, 4.3797, &[0.1588], &[]),
        ("2", 28.9166, 28.9166, &[1.4023], &[0.6283, 1.4023]),
        (
            "3",
            33.6918,
            51.7694,
            &[0.7711, 2.3194],
            &[0.6283, 0.7711, 1.5586, 2.3194],
        ),
    ];
    for (t, theorem, free, th, ks) in cases {
        let one = json_run(
            &["--terminal-time", t, "--one-switch", "--out", "one.mcap"],
            d,
        );
        let v = one["final_speed_rad_per_sec"].as_f64().unwrap();
        assert!((v - theorem).abs() < 1e-4, "T = {t}: Theorem 1 {v}");
        assert_eq!(one["theorem_1_speed_rad_per_sec"].as_f64(), Some(v));
        assert_eq!(times(&one, "motor_switch_times_secs").len(), 1, "{one}");
        let best = json_run(&["--terminal-time", t, "--out", "best.mcap"], d);
        let v = best["final_speed_rad_per_sec"].as_f64().unwrap();
        assert!((v - free).abs() < 1e-4, "T = {t}: (b) {v}");
        assert!(
            near(&times(&best, "motor_switch_times_secs"), th, 1e-4),
            "{best}"
        );
        assert!(
            near(&times(&best, "stiffness_switch_times_secs"), ks, 1e-4),
            "{best}"
        );
        let all = times(&best, "switch_times_secs");
        assert!(all.windows(2).all(|w| w[0] < w[1]), "{all:?}");
        let structure = best["structure"].as_str().unwrap();
        assert!(structure.contains("θ(t) and k(t) free"), "{structure}");
        if t == "3" {
            assert!(structure.contains("faster than Theorem 1"), "{structure}");
            assert!(structure.contains("θ starts at +3.1416"), "{structure}");
        } else {
            assert!(
                structure.contains("Theorem 1's structure is optimal"),
                "{structure}"
            );
        }
    }
}

#[test]
fn vsa_kick_prints_a_table_and_writes_the_default_log() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = vsa(&["kick", "--model", "sea-accel"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("Table I (A)") && out.contains("simulated"),
        "{out}"
    );
    assert!(out.contains("θ̈ -30.0000 → 30.0000 rad/s²"), "{out}");
    assert!(err.contains("log: kick.mcap"), "{err}");
    assert!(dir.path().join("kick.mcap").exists());
    let (code, out, _) = vsa(&["kick", "--model", "hammer", "--print-config"], dir.path());
    assert_eq!(code, 0);
    assert!(out.contains("model = \"hammer\"\n"), "{out}");
}

#[test]
fn bad_input_is_a_usage_error_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        (vec!["--terminal-time", "0"], "terminal_time_secs"),
        (vec!["--terminal-time", "-1"], "terminal_time_secs"),
        (vec!["--k-min", "6.25"], "k_min_nm_per_rad"),
        (vec!["--k-min", "8"], "k_min_nm_per_rad"),
        (vec!["--inertia", "0"], "inertia_kg_m2"),
        (vec!["--inertia", "-1"], "inertia_kg_m2"),
        (
            vec!["--model", "sea-speed", "--stiffness", "7"],
            "stiffness_nm_per_rad",
        ),
        (vec!["--model", "hammer", "--one-switch"], "one_switch"),
        (
            vec!["--out", "/nonexistent/dir/kick.mcap"],
            "cannot create the log",
        ),
        // ω·T = 2π: model P has no switching time strictly inside (0, T).
        (
            vec![
                "--model",
                "sea-position",
                "--terminal-time",
                "2.5132741228718345",
            ],
            "no switching time in (0, T)",
        ),
    ] {
        let mut a = vec!["kick"];
        a.extend(args.iter().copied());
        let (code, out, err) = vsa(&a, d);
        assert_eq!(code, 2, "{args:?}: {out} {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.contains("NaN"), "{out}");
    }
    // The reason is said once, with the path.
    let (_, _, err) = vsa(&["kick", "--out", "/nonexistent/dir/kick.mcap"], d);
    assert_eq!(
        err.matches("/nonexistent/dir/kick.mcap").count(),
        1,
        "{err}"
    );
    assert!(err.contains("No such file or directory"), "{err}");
    let (code, _, err) = vsa(&["kick", "--config", "missing.toml"], d);
    assert_eq!(code, 2, "{err}");
    std::fs::write(d.join("bad.toml"), "model = \"vsa\"\nterminal_time = 2.0\n").unwrap();
    let (code, _, err) = vsa(&["kick", "--config", "bad.toml"], d);
    assert_eq!(code, 2);
    assert!(
        err.contains("terminal_time") && err.contains("line 2"),
        "{err}"
    );
}

#[test]
fn vsa_kick_sweep_writes_the_csv_and_the_png() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, out, err) = vsa(
        &[
            "kick",
            "sweep",
            "--t-samples",
            "12",
            "--omega-samples",
            "10",
            "--constrained-omega-samples",
            "6",
            "--iso-times",
            "1.9",
            "--free-t-samples",
            "2",
            "--csv",
            "s.csv",
            "--png",
            "s.png",
            "--json",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let rows = v["csv_rows"].as_u64().unwrap() as usize;
    let csv = std::fs::read_to_string(d.join("s.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows + 1);
    assert!(csv.starts_with(
        "figure,model,terminal_time_secs,omega_rad_per_sec,final_speed_rad_per_sec\n"
    ));
    assert!(!csv.contains("NaN") && !csv.contains("nan"));
    let png = std::fs::read(d.join("s.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let figures: Vec<&str> = v["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["figure"].as_str().unwrap())
        .collect();
    for f in ["fig2", "fig3", "fig4", "fig5", "fig6"] {
        assert!(figures.contains(&f), "{figures:?}");
    }
    // The sweep's own configuration prints as TOML with its [sweep] table; kick's flags do not
    // mix with the subcommand; a bad value is a usage error naming the key.
    let (code, out, _) = vsa(&["kick", "sweep", "--t-samples", "7", "--print-config"], d);
    assert_eq!(code, 0);
    assert!(
        out.contains("[sweep]") && out.contains("t_samples = 7\n"),
        "{out}"
    );
    let (code, _, err) = vsa(&["kick", "--model", "vsa", "sweep"], d);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = vsa(&["kick", "sweep", "--t-min", "-1"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("t_min_secs"), "{err}");
}
