//! `vsa report` end to end: every experiment runs on the simulator with a small configuration,
//! its log is reported (tables read back from the log, PNGs that are not blank, the HTML page
//! with the plots embedded), logs cut short by SIGINT and SIGKILL are reported with a warning
//! and read by Python's `mcap` package, bad input is refused naming the file, and the HTML
//! page renders its plots in headless Chromium.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{ctrl_c, stderr, tmp, vsa};
use serde_json::Value;

/// A pixel counts as plotted data when it is clearly coloured: its channels differ by more than
/// this (white background, grey grid and black axes and text all have equal channels).
const SATURATION: u8 = 60;

/// Each plotting area must have at least this many coloured pixels: a 2 px line across a
/// 1000 px wide area has about 2000; a legend's swatches alone have a few hundred at most.
const MIN_COLOURED_PX: usize = 1500;

/// An RGB image.
struct Image {
    width: u32,
    height: u32,
    rgb: Vec<[u8; 3]>,
}

fn decode_png(path: &Path) -> Image {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("open PNG"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).expect("decodes");
    let channels = match frame.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: colour type {other:?}", path.display()),
    };
    assert_eq!(frame.bit_depth, png::BitDepth::Eight);
    Image {
        width: frame.width,
        height: frame.height,
        rgb: buf[..frame.buffer_size()]
            .chunks_exact(channels)
            .map(|p| [p[0], p[1], p[2]])
            .collect(),
    }
}

fn encode_png(path: &Path, img: &Image) {
    let file = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(file), img.width, img.height);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let mut w = e.write_header().unwrap();
    let data: Vec<u8> = img.rgb.iter().flatten().copied().collect();
    w.write_image_data(&data).unwrap();
}

/// A rectangle `[x0, x1) × [y0, y1)` from a JSON object.
fn rect(v: &Value) -> [i64; 4] {
    ["x0", "y0", "x1", "y1"].map(|k| v[k].as_i64().unwrap_or_else(|| panic!("{k} in {v}")))
}

/// Coloured pixels of `img` inside `r`.
fn coloured_px(img: &Image, r: [i64; 4]) -> usize {
    let mut n = 0;
    for y in r[1].max(0)..r[3].min(i64::from(img.height)) {
        for x in r[0].max(0)..r[2].min(i64::from(img.width)) {
            let p = img.rgb[(y as u32 * img.width + x as u32) as usize];
            let (lo, hi) = (p.iter().min().unwrap(), p.iter().max().unwrap());
            if hi - lo > SATURATION {
                n += 1;
            }
        }
    }
    n
}

/// Whether every area of `areas` in `img` has plotted data; the failures otherwise.
fn plotted(img: &Image, areas: &[[i64; 4]]) -> Result<(), String> {
    let bad: Vec<String> = areas
        .iter()
        .map(|&a| (a, coloured_px(img, a)))
        .filter(|(a, n)| *n < MIN_COLOURED_PX || a[2] - a[0] < 200 || a[3] - a[1] < 100)
        .map(|(a, n)| format!("{a:?}: {n} coloured pixels"))
        .collect();
    if areas.is_empty() {
        return Err("no plotting area".into());
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(bad.join("; "))
    }
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    vsa()
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("the vsa binary runs")
}

/// `vsa report LOG --html --json --out DIR`: its JSON (exit 0 asserted).
fn report(dir: &Path, log: &str) -> Value {
    let o = run_in(
        dir,
        &["report", log, "--html", "--json", "--out", "report_out"],
    );
    assert_eq!(o.status.code(), Some(0), "vsa report {log}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// Every PNG of a report has data in each of its plotting areas, and the HTML page embeds
/// them all.
fn assert_plots(dir: &Path, v: &Value, figures: &[&str]) {
    let files = v["files"].as_array().expect("files");
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            Path::new(f["path"].as_str().unwrap())
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let want: Vec<String> = figures.iter().map(|f| format!("{f}.png")).collect();
    assert_eq!(names, want);
    for f in files {
        let path = dir.join(f["path"].as_str().unwrap());
        let img = decode_png(&path);
        assert_eq!(u64::from(img.width), f["width_px"].as_u64().unwrap());
        assert_eq!(u64::from(img.height), f["height_px"].as_u64().unwrap());
        let areas: Vec<[i64; 4]> = f["plot_areas_px"]
            .as_array()
            .unwrap()
            .iter()
            .map(rect)
            .collect();
        plotted(&img, &areas).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
    let html = std::fs::read_to_string(dir.join(v["html"].as_str().expect("html path"))).unwrap();
    assert_eq!(
        html.matches("src=\"data:image/png;base64,").count(),
        files.len()
    );
    assert!(!html.contains("src=\"report_out"), "no links to files");
    for t in v["tables"].as_array().unwrap() {
        assert!(html.contains(&escape(t["title"].as_str().unwrap())));
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// A table's rows keyed by their first cell.
fn rows(v: &Value, table: usize) -> BTreeMap<String, BTreeMap<String, String>> {
    let t = &v["tables"][table];
    let cols: Vec<&str> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    t["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let cells: Vec<String> = r
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_str().unwrap().to_owned())
                .collect();
            (
                cells[0].clone(),
                cols.iter()
                    .map(|c| (*c).to_owned())
                    .zip(cells.iter().cloned())
                    .collect(),
            )
        })
        .collect()
}

fn experiment_json(dir: &Path, args: &[&str]) -> Value {
    let o = run_in(dir, args);
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("the experiment's JSON")
}

#[test]
fn the_blank_check_fails_on_blank_and_axes_only_images() {
    let dir = tmp();
    let (w, h) = (1200u32, 300u32);
    let mut img = Image {
        width: w,
        height: h,
        rgb: vec![[255, 255, 255]; (w * h) as usize],
    };
    let area = [60, 20, 1180, 260];
    let path = dir.path().join("blank.png");
    encode_png(&path, &img);
    assert!(plotted(&decode_png(&path), &[area]).is_err(), "all white");
    // Axes, grid and text in black and grey, no data.
    for y in 20..260 {
        for x in 60..1180 {
            if x == 60 || y == 259 || x % 50 == 0 || y % 40 == 0 {
                img.rgb[(y * w + x) as usize] = if x == 60 || y == 259 {
                    [0, 0, 0]
                } else {
                    [220, 220, 220]
                };
            }
        }
    }
    encode_png(&path, &img);
    assert!(plotted(&decode_png(&path), &[area]).is_err(), "axes only");
    assert!(plotted(&decode_png(&path), &[]).is_err(), "no area");
    // One blue 2 px line across: data.
    for x in 61..1179 {
        for y in [140u32, 141] {
            img.rgb[(y * w + x) as usize] = [31, 119, 180];
        }
    }
    encode_png(&path, &img);
    plotted(&decode_png(&path), &[area]).expect("a line is data");
}

#[test]
fn damp_is_reported_from_its_log_with_the_papers_value() {
    let dir = tmp();
    let d = dir.path();
    let run = experiment_json(
        d,
        &[
            "damp",
            "--law",
            "switching",
            "--duration",
            "2",
            "--json",
            "--out",
            "d.mcap",
        ],
    );
    let v = report(d, "d.mcap");
    assert_eq!(v["experiment"], "damp");
    assert_eq!(v["truncated"], false);
    assert_eq!(
        v["warnings"].as_array().unwrap().len(),
        0,
        "{}",
        v["warnings"]
    );
    // The summary message as logged is what the run printed.
    let s = &v["summaries"][0];
    let printed = &run["laws"]["switching"];
    for k in [
        "settling_time_secs",
        "paper_settling_time_secs",
        "peak_error_rad",
        "stiffness_switches",
        "ticks",
    ] {
        assert_eq!(s[k], printed[k], "{k}");
    }
    let r = rows(&v, 0);
    assert_eq!(
        r["switching"]["settling (s)"],
        format!("{:.3}", printed["settling_time_secs"].as_f64().unwrap())
    );
    assert_eq!(r["switching"]["paper (s)"], "0.93");
    // The paper's value is marked on the deflection panel.
    let markers = v["figures"][0]["panels"][0]["markers"].as_array().unwrap();
    assert!(
        markers
            .iter()
            .any(|m| m["label"].as_str().unwrap().contains("paper 0.93 s") && m["dashed"] == true),
        "{markers:?}"
    );
    assert_eq!(v["figures"][0]["panels"][0]["band"]["hi"], 0.05);
    assert_plots(d, &v, &["damp_response"]);
    // The text table: read back from the log.
    let o = run_in(d, &["report", "d.mcap"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("switching") && text.contains("0.93"),
        "{text}"
    );
    assert!(
        d.join("d_report/damp_response.png").exists(),
        "the default --out"
    );
    chromium_shows_the_plots(d, &v);
}

/// With every law: the anticipated law (no actuator lag to anticipate here) runs exactly as the
/// switching law, and is drawn dashed over it instead of hidden under it; the loop timing table
/// has one row per law.
#[test]
fn a_law_equal_to_another_is_drawn_over_it_and_every_loop_is_timed() {
    let dir = tmp();
    let d = dir.path();
    experiment_json(
        d,
        &[
            "damp",
            "--law",
            "all",
            "--duration",
            "2",
            "--json",
            "--out",
            "all.mcap",
        ],
    );
    let v = report(d, "all.mcap");
    let series = v["figures"][0]["panels"][0]["series"].as_array().unwrap();
    let find = |prefix: &str| {
        series
            .iter()
            .find(|s| s["label"].as_str().unwrap().starts_with(prefix))
            .unwrap_or_else(|| panic!("{prefix}: {series:?}"))
    };
    assert_eq!(find("switching")["stroke"], "solid");
    let anticipated = find("anticipated");
    assert_eq!(
        anticipated["label"], "anticipated (the same as switching)",
        "{series:?}"
    );
    assert_eq!(anticipated["stroke"], "dashed");
    for law in ["kmin", "kmax", "pid"] {
        assert_eq!(find(law)["label"], law, "{series:?}");
    }
    let tables = v["tables"].as_array().unwrap();
    let timing = tables.last().unwrap();
    assert!(
        timing["title"].as_str().unwrap().starts_with("Loop timing"),
        "{timing}"
    );
    let topics: Vec<&str> = timing["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[0].as_str().unwrap())
        .collect();
    assert_eq!(topics.len(), 5, "{topics:?}");
    assert!(
        topics.iter().all(|t| t.ends_with("/loop_timing")),
        "{topics:?}"
    );
    // On the simulator's stepped clock every tick is on time: never late, no overrun.
    for r in timing["rows"].as_array().unwrap() {
        assert_eq!(r[4], "0.000", "max late: {r}");
        assert_eq!(r[8], "0", "overruns: {r}");
    }
    assert_plots(d, &v, &["damp_response"]);
}

#[test]
fn kick_is_reported_with_its_switching_times() {
    let dir = tmp();
    let d = dir.path();
    experiment_json(d, &["kick", "--one-switch", "--json", "--out", "k.mcap"]);
    let v = report(d, "k.mcap");
    assert_eq!(v["experiment"], "kick");
    let s = &v["summaries"][0];
    let switches: Vec<f64> = s["switch_times_secs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(switches.len(), 2, "{s}");
    let markers = v["figures"][0]["panels"][0]["markers"].as_array().unwrap();
    for t in &switches {
        assert!(
            markers.iter().any(|m| m["x"].as_f64() == Some(*t)),
            "switch at {t} marked"
        );
    }
    assert_plots(d, &v, &["kick"]);
}

#[test]
fn the_hammers_kick_is_reported_with_every_switch_and_a_legend_of_what_is_drawn() {
    let dir = tmp();
    let d = dir.path();
    experiment_json(
        d,
        &["kick", "--model", "hammer", "--json", "--out", "h.mcap"],
    );
    let v = report(d, "h.mcap");
    let s = &v["summaries"][0];
    let hit = s["simulated_hit_at_secs"].as_f64().unwrap();
    let panels = v["figures"][0]["panels"].as_array().unwrap();
    let legends = v["files"][0]["legends"].as_array().unwrap();
    assert_eq!(legends.len(), panels.len());
    for (p, legend) in panels.iter().zip(legends) {
        let legend: Vec<&str> = legend
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_str().unwrap())
            .collect();
        // The hammer has no plan: no planned series, drawn or listed.
        let series: Vec<&str> = p["series"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["label"].as_str().unwrap())
            .collect();
        assert!(
            !series.iter().any(|l| l.starts_with("planned")),
            "{series:?}"
        );
        // The legend: the series, then each distinct marker label, nothing else.
        let mut want: Vec<&str> = series.clone();
        for m in p["markers"].as_array().unwrap() {
            let l = m["label"].as_str().unwrap();
            if !want[series.len()..].contains(&l) {
                want.push(l);
            }
        }
        assert_eq!(legend, want, "{}", p["title"]);
        // Each switch marker says what switches: at the throw θ and k both, else k.
        for m in p["markers"].as_array().unwrap() {
            let (Some(x), l) = (m["x"].as_f64(), m["label"].as_str().unwrap()) else {
                continue;
            };
            if !l.contains("switch") {
                continue;
            }
            let theta_switch = s["motor_switch_times_secs"]
                .as_array()
                .unwrap()
                .iter()
                .any(|t| (t.as_f64().unwrap() - x).abs() < 2e-3);
            assert_eq!(l.contains("motor θ"), theta_switch, "{l} at {x}");
            assert!(l.contains("stiffness k"), "{l} at {x}");
        }
        // The closed loop softens again after the hit: that switch is marked too.
        assert!(
            p["markers"]
                .as_array()
                .unwrap()
                .iter()
                .any(|m| m["x"].as_f64().is_some_and(|x| x > hit)
                    && m["label"] == "stiffness k switch"),
            "{}: no stiffness switch after the hit at {hit} s",
            p["title"]
        );
    }
    assert_plots(d, &v, &["kick"]);
}

#[test]
fn ilc_is_reported_with_the_error_per_iteration() {
    let dir = tmp();
    let d = dir.path();
    let run = experiment_json(
        d,
        &[
            "ilc",
            "--experiment",
            "2",
            "--iterations",
            "2",
            "--json",
            "--out",
            "i.mcap",
        ],
    );
    let v = report(d, "i.mcap");
    assert_eq!(v["experiment"], "ilc");
    let r = rows(&v, 0);
    let e = run["error_per_iteration"].as_array().unwrap();
    assert_eq!(r["learning"]["iterations"], "2");
    assert_eq!(
        r["learning"]["last error (rad)"],
        format!("{:.3e}", e[1].as_f64().unwrap())
    );
    assert_plots(d, &v, &["ilc_error", "ilc_tracking"]);
}

#[test]
fn energy_is_reported_with_its_cost_against_stiffness() {
    let dir = tmp();
    let d = dir.path();
    let run = experiment_json(
        d,
        &[
            "energy",
            "--cycles",
            "2",
            "--steps-per-cycle",
            "4000",
            "--json",
            "--out",
            "e.mcap",
        ],
    );
    let v = report(d, "e.mcap");
    assert_eq!(v["experiment"], "energy");
    let r = rows(&v, 1);
    let k = run["joints"]["joint_1"]["optimal_stiffness_nm_per_rad"]
        .as_f64()
        .unwrap();
    assert_eq!(r["joint_1"]["stiffness (N m/rad)"], format!("{k:.4}"));
    // The optimum is marked on the cost curve, at the minimum of the curve's points.
    let panel = &v["figures"][0]["panels"][0];
    assert_eq!(panel["log_x"], true);
    assert!(
        panel["markers"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m["x"].as_f64() == Some(k))
    );
    let curve =
        vsa_log::read_topic::<vsa_log::EnergyCostSample>(d.join("e.mcap"), "/energy/cost/joint_1")
            .unwrap();
    assert_eq!(curve.messages.len(), 201);
    let min = curve
        .messages
        .iter()
        .min_by(|a, b| a.message.computed_j1.total_cmp(&b.message.computed_j1))
        .unwrap();
    let j1 = run["joints"]["joint_1"]["cost_at_optimum"]
        .as_f64()
        .unwrap();
    assert!(
        j1 <= min.message.computed_j1 * (1.0 + 1e-9),
        "the optimum {j1} is below every point of the curve (min {} at {})",
        min.message.computed_j1,
        min.message.stiffness_nm_per_rad
    );
    assert!((min.message.stiffness_nm_per_rad / k - 1.0).abs() < 0.1);
    assert_plots(d, &v, &["energy_cost", "energy_cycle"]);
}

#[test]
fn throw_is_reported_with_stiffness_and_link_speeds() {
    let dir = tmp();
    let d = dir.path();
    let run = experiment_json(
        d,
        &[
            "throw",
            "--steps",
            "200",
            "--sea-presets",
            "0.575",
            "--max-iterations",
            "10",
            "--quiet",
            "--json",
            "--out",
            "t.mcap",
        ],
    );
    let v = report(d, "t.mcap");
    assert_eq!(v["experiment"], "throw");
    let r = rows(&v, 0);
    assert_eq!(
        r["vsa"]["planned (m)"],
        format!("{:.4}", run["vsa"]["planned_distance_m"].as_f64().unwrap())
    );
    assert_eq!(r["rigid"]["execution"], "kinematic");
    assert_plots(d, &v, &["throw"]);
}

#[test]
fn a_playback_is_reported_with_its_links_and_motors() {
    let dir = tmp();
    let d = dir.path();
    // Joint 1 swings to 0.5 rad and back; joint 2 holds 0 at preset 0.3 (motors at ±0.3).
    std::fs::write(
        d.join("p.csv"),
        "time_secs,joint_1.equilibrium_rad,joint_1.preset_rad,joint_2.equilibrium_rad,joint_2.preset_rad\n\
         0,0,0,0,0\n0.5,0.5,0.1,0,0.3\n1,0,0.1,0,0.3\n",
    )
    .unwrap();
    let run = experiment_json(d, &["play", "p.csv", "--json", "--out", "p.mcap"]);
    let v = report(d, "p.mcap");
    assert_eq!(v["experiment"], "play");
    let r = rows(&v, 0);
    let row = &r["p.csv"];
    assert_eq!(row["mode"], "equilibrium_preset");
    assert_eq!(row["joints"], "2");
    assert_eq!(
        row["ticks"],
        run["summary"]["ticks"].as_u64().unwrap().to_string()
    );
    assert_eq!(
        row["max |q-r| (rad)"],
        format!(
            "{:.4}",
            run["summary"]["max_deflection_rad"].as_f64().unwrap()
        )
    );
    // One link series and one commanded equilibrium per joint, both motors measured and
    // commanded per joint.
    let panels = v["figures"][0]["panels"].as_array().unwrap();
    let labels = |p: usize| -> Vec<String> {
        panels[p]["series"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["label"].as_str().unwrap().to_owned())
            .collect()
    };
    assert_eq!(
        labels(0),
        [
            "sim/joint_1: q",
            "sim/joint_1: r",
            "sim/joint_2: q",
            "sim/joint_2: r"
        ]
    );
    assert_eq!(labels(1).len(), 8, "{:?}", labels(1));
    assert_plots(d, &v, &["play"]);
}

/// Waits until the log at `path` holds a finished chunk with messages (the recorder finishes
/// one per second of log time).
fn wait_for_a_chunk(child: &mut Child, path: &Path) {
    let t0 = Instant::now();
    loop {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no finished chunk in {}",
            path.display()
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        if let Ok(s) = vsa_log::read_summary(path)
            && s.message_count > 0
        {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Where the interrupted and killed logs are kept for `tests/python/check_cut_logs.py`
/// (`scripts/test.sh` runs it on them after the Rust tests).
fn kept_logs_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/ci/report");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn damp_on_the_virtual_bus(path: &Path) -> Child {
    vsa()
        .args([
            "damp",
            "--device",
            "virtual",
            // In virtual time: the run goes through the driver and the emulated cube as in real
            // time, but a loaded machine cannot make it lose ticks (in real time, replies late
            // under load ended runs before the signal came). An hour of virtual time, so the
            // signal always comes mid-run.
            "--clock",
            "virtual",
            "--law",
            "kmin",
            "--duration",
            "3600",
            "--rate",
            "200",
            "--out",
        ])
        .arg(path)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn vsa damp")
}

#[test]
fn interrupted_and_killed_runs_are_reported_with_a_warning() {
    let keep = kept_logs_dir();
    let interrupted = keep.join("interrupted.mcap");
    let killed = keep.join("killed.mcap");
    let _ = std::fs::remove_file(&interrupted);
    let _ = std::fs::remove_file(&killed);

    // SIGINT mid-run: exit 3, a finalized log whose summary says `interrupted`.
    let mut a = damp_on_the_virtual_bus(&interrupted);
    // SIGKILL mid-run: no summary section, no footer, the last chunk lost.
    let mut b = damp_on_the_virtual_bus(&killed);
    wait_for_a_chunk(&mut a, &interrupted);
    wait_for_a_chunk(&mut b, &killed);
    std::thread::sleep(Duration::from_millis(300));
    ctrl_c(&a);
    b.kill().expect("SIGKILL");
    let a = a.wait_with_output().unwrap();
    assert_eq!(a.status.code(), Some(3), "{}", stderr(&a));
    let b = b.wait().unwrap();
    assert_eq!(b.signal(), Some(9));

    let dir = tmp();
    let d = dir.path();
    let v = report(d, interrupted.to_str().unwrap());
    assert_eq!(v["truncated"], false);
    assert_eq!(v["summaries"][0]["stop"], "interrupted");
    let warnings = v["warnings"].to_string();
    assert!(
        warnings.contains("law kmin: the run did not complete (interrupted)"),
        "{warnings}"
    );
    assert_plots(d, &v, &["damp_response"]);

    let v = report(d, killed.to_str().unwrap());
    assert_eq!(v["truncated"], true);
    assert_eq!(v["summaries"].as_array().unwrap().len(), 0);
    let warnings = v["warnings"].to_string();
    assert!(warnings.contains("log cut short"), "{warnings}");
    assert!(warnings.contains(&*killed.to_string_lossy()), "{warnings}");
    assert!(warnings.contains("no summary message"), "{warnings}");
    assert!(
        v["message_count"].as_u64().unwrap() >= 200,
        "a second at 200 Hz"
    );
    assert_plots(d, &v, &["damp_response"]);
    // The warnings go to stderr in the text form too.
    let o = run_in(d, &["report", killed.to_str().unwrap(), "--out", "k"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(
        stderr(&o).contains("warning: log cut short"),
        "{}",
        stderr(&o)
    );

    let recovered = vsa_log::read_summary(&killed).unwrap().message_count;
    assert_eq!(v["message_count"].as_u64(), Some(recovered));
    python_reads_the_cut_logs(&interrupted, &killed, recovered);
}

/// `tests/python/check_cut_logs.py` with the workspace's venv (`scripts/test.sh` makes it and
/// runs the script again on the kept logs).
fn python_reads_the_cut_logs(interrupted: &Path, killed: &Path, killed_messages: u64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but there is no .venv/bin/python (scripts/test.sh creates it)"
        );
        eprintln!(
            "\n!!! SKIPPED: Python's mcap reader on the cut logs: no {} (scripts/test.sh creates it and runs tests/python/check_cut_logs.py)\n",
            python.display()
        );
        return;
    }
    let o = Command::new(python)
        .arg(root.join("tests/python/check_cut_logs.py"))
        .arg("--interrupted")
        .arg(interrupted)
        .arg("--killed")
        .arg(killed)
        .arg("--killed-messages")
        .arg(killed_messages.to_string())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&o.stdout));
}

/// The HTML page in headless Chromium: a screenshot shows data in every plotting area.
fn chromium_shows_the_plots(dir: &Path, v: &Value) {
    let required =
        std::env::var_os("CI").is_some() || std::env::var_os("VSA_REQUIRE_CHROMIUM").is_some();
    let Some(chromium) = ["chromium", "chromium-browser"].into_iter().find(|c| {
        Command::new(c)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }) else {
        assert!(
            !required,
            "CI or VSA_REQUIRE_CHROMIUM is set but there is no chromium (scripts/test.sh installs Debian's)"
        );
        eprintln!(
            "\n!!! SKIPPED: the HTML report in headless Chromium: no chromium on PATH (apt-get install --no-install-recommends chromium; scripts/test.sh does)\n"
        );
        return;
    };
    let layout = &v["html_layout"];
    let width = layout["width_px"].as_u64().unwrap();
    let height = layout["plots_end_px"].as_u64().unwrap() + 40;
    let html = dir
        .join(v["html"].as_str().unwrap())
        .canonicalize()
        .unwrap();
    let shot = dir.join("screenshot.png");
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
        ])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("--window-size={width},{height}"))
        .arg(format!("file://{}", html.display()))
        .stdin(Stdio::null())
        .output()
        .expect("chromium runs");
    assert!(o.status.success(), "chromium: {}", stderr(&o));
    let img = decode_png(&shot);
    assert_eq!(
        (u64::from(img.width), u64::from(img.height)),
        (width, height)
    );
    let areas: Vec<[i64; 4]> = layout["plot_areas_px"]
        .as_array()
        .unwrap()
        .iter()
        .map(rect)
        .collect();
    assert_eq!(areas.len(), 2);
    plotted(&img, &areas).unwrap_or_else(|e| panic!("screenshot {}: {e}", shot.display()));
    // And the header above the plots is not mistaken for one: it has no plotted colour.
    let header_px = layout["header_height_px"].as_i64().unwrap();
    let header = [0, 0, width as i64, header_px];
    assert!(coloured_px(&img, header) < MIN_COLOURED_PX);
    // The first plot starts right under the header's lines: no tall blank band between the
    // header's text and the first plotting area.
    let first = rect(&layout["plot_areas_px"][0]);
    let band = tallest_blank_band(&img, 0, first[1]);
    assert!(
        band < MAX_BLANK_BAND_PX,
        "screenshot {}: {band} blank rows above the first plot (header {header_px} px, plot at {})",
        shot.display(),
        first[1]
    );
}

/// The tallest band of blank rows (every pixel near white) between no ink in the screenshot
/// above the first plotting area: the header's text, its border, the figure's title and the
/// panel's caption are each a short gap apart.
const MAX_BLANK_BAND_PX: i64 = 50;

/// The most consecutive rows in `[y0, y1)` of `img` whose every pixel is near white.
fn tallest_blank_band(img: &Image, y0: i64, y1: i64) -> i64 {
    let (mut run, mut best) = (0, 0);
    for y in y0.max(0)..y1.min(i64::from(img.height)) {
        let row = &img.rgb[(y as u32 * img.width) as usize..((y as u32 + 1) * img.width) as usize];
        if row.iter().all(|p| p.iter().all(|c| *c >= 245)) {
            run += 1;
            best = best.max(run);
        } else {
            run = 0;
        }
    }
    best
}

fn write_log(path: &Path, config: &[(&str, &str)]) {
    let mut rec = vsa_log::Recorder::create(path).unwrap();
    let mut c = vsa_log::ConfigRecord::new();
    for (k, val) in config {
        c = c.with(*k, *val);
    }
    rec.config(&c).unwrap();
    let ch = rec.channel::<vsa_log::Log>("/log").unwrap();
    rec.write(ch, 0, &vsa_log::Log::default()).unwrap();
    rec.finish().unwrap();
}

/// Exit code and stderr of `vsa report path`.
fn refused(dir: &Path, path: &Path) -> (Option<i32>, String) {
    let o = run_in(dir, &["report", path.to_str().unwrap()]);
    assert!(o.stdout.is_empty());
    (o.status.code(), stderr(&o))
}

#[test]
fn bad_input_is_refused_naming_the_file_and_what_was_found() {
    let dir = tmp();
    let d = dir.path();
    // A `vsa read` log: a config without `experiment`.
    let read = d.join("read.mcap");
    write_log(
        &read,
        &[("port", "/dev/ttyUSB0"), ("ids", "1"), ("rate_hz", "100")],
    );
    let (code, err) = refused(d, &read);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&*read.to_string_lossy()), "{err}");
    assert!(
        err.contains("no `experiment`") && err.contains("port"),
        "{err}"
    );
    // Another experiment.
    let other = d.join("other.mcap");
    write_log(&other, &[("experiment", "juggle")]);
    let (code, err) = refused(d, &other);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("experiment = \"juggle\"") && err.contains("damp, kick"),
        "{err}"
    );
    // No config record at all.
    let bare = d.join("bare.mcap");
    let rec = vsa_log::Recorder::create(&bare).unwrap();
    rec.finish().unwrap();
    let (code, err) = refused(d, &bare);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no `config` metadata record"), "{err}");
    // Not MCAP, and no such file.
    let text = d.join("notes.mcap");
    std::fs::write(&text, "not a log").unwrap();
    let (code, err) = refused(d, &text);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is not an MCAP file"), "{err}");
    let (code, err) = refused(d, &d.join("missing.mcap"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("missing.mcap"), "{err}");
    // A channel written with a newer schema version (mcap's own writer).
    let newer = d.join("newer.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&newer).unwrap(),
        ))
        .unwrap();
        w.write_metadata(&mcap::records::Metadata {
            name: "config".into(),
            metadata: BTreeMap::from([("experiment".to_owned(), "damp".to_owned())]),
        })
        .unwrap();
        let schema = w
            .add_schema("vsa.DampSummary", "jsonschema", b"{}")
            .unwrap();
        w.add_channel(
            schema,
            "/damp/summary",
            "json",
            &BTreeMap::from([("schema_version".to_owned(), "2".to_owned())]),
        )
        .unwrap();
        w.finish().unwrap();
    }
    let (code, err) = refused(d, &newer);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&*newer.to_string_lossy())
            && err.contains("/damp/summary")
            && err.contains("vsa.DampSummary schema version 2")
            && err.contains("up to 1"),
        "{err}"
    );
    // A usage error of the flags themselves.
    let o = run_in(d, &["report"]);
    assert_eq!(o.status.code(), Some(2));
}
