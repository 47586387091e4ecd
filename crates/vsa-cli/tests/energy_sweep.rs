//! `vsa energy sweep` as a library (`vsa_cli::experiments::energy::sweep` and `::plot`): the
//! saving maps of D3.2.2 Fig. 11 into a CSV and a PNG, read back; the configuration errors;
//! the interruption. Small grids keep it fast; the default sweep runs in
//! `default_sweep_in_release` (ignored; run it with `--release`).

use std::collections::{BTreeSet, HashSet};
use std::sync::atomic::AtomicBool;

use vsa_cli::experiments::energy::map::{CSV_HEADER, saving_maps};
use vsa_cli::experiments::energy::plot::{WIDTH_PX, height_px, plot_png};
use vsa_cli::experiments::energy::sweep::{SweepConfig, SweepError, compute, run};

/// A 5 × 7 grid; `ω` ∈ {1, 2, …, 7} rad/s.
fn small() -> SweepConfig {
    SweepConfig {
        amplitude_samples: 5,
        omega_min_rad_per_sec: 1.0,
        omega_max_rad_per_sec: 7.0,
        omega_samples: 7,
        ..SweepConfig::default()
    }
}

/// One parsed CSV row.
#[derive(Debug)]
struct Row {
    gravity: bool,
    actuation: String,
    index: String,
    amplitude_rad: f64,
    omega_rad_per_sec: f64,
    saving_fraction: f64,
    stiffness_nm_per_rad: f64,
    preload_rad: Option<f64>,
}

fn parse(text: &str) -> (String, Vec<Row>) {
    let mut lines = text.lines();
    let header = lines.next().expect("a header").to_owned();
    let num = |s: &str| s.parse::<f64>().unwrap_or_else(|e| panic!("{s:?}: {e}"));
    let rows = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 8, "{l}");
            Row {
                gravity: f[0].parse().expect("true or false"),
                actuation: f[1].to_owned(),
                index: f[2].to_owned(),
                amplitude_rad: num(f[3]),
                omega_rad_per_sec: num(f[4]),
                saving_fraction: num(f[5]),
                stiffness_nm_per_rad: num(f[6]),
                preload_rad: (!f[7].is_empty()).then(|| num(f[7])),
            }
        })
        .collect();
    (header, rows)
}

#[test]
fn the_csv_holds_every_cell_of_both_gravity_settings_and_the_known_savings() {
    let cfg = small();
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, png) = (dir.path().join("e.csv"), dir.path().join("e.png"));
    let report = run(&cfg, Some(&csv), Some(&png), &AtomicBool::new(false)).expect("run");
    assert_eq!(report.csv_path.as_deref(), Some(csv.as_path()));
    assert_eq!(report.png_path.as_deref(), Some(png.as_path()));

    let (header, rows) = parse(&std::fs::read_to_string(&csv).expect("read"));
    assert_eq!(header, CSV_HEADER);
    assert_eq!(
        header,
        "gravity,actuation,index,amplitude_rad,omega_rad_per_sec,saving_fraction,stiffness_nm_per_rad,preload_rad"
    );
    assert_eq!(rows.len(), 2 * 4 * 5 * 7);
    assert_eq!(rows.len(), cfg.csv_rows());
    assert_eq!(report.csv_rows, rows.len());
    let maps: BTreeSet<(bool, &str, &str)> = rows
        .iter()
        .map(|r| (r.gravity, r.actuation.as_str(), r.index.as_str()))
        .collect();
    assert_eq!(maps.len(), 8, "{maps:?}");
    for r in &rows {
        assert!(
            (0.0..=1.0).contains(&r.saving_fraction),
            "a saving outside [0, 1]: {r:?}"
        );
        assert!(
            r.stiffness_nm_per_rad >= cfg.k_min_nm_per_rad
                && r.stiffness_nm_per_rad <= cfg.k_max_nm_per_rad,
            "{r:?}"
        );
        assert_eq!(r.preload_rad.is_some(), r.actuation == "pea", "{r:?}");
    }

    // The rows are the library's maps, cell by cell, in order.
    let mut expected = Vec::new();
    for gravity in [true, false] {
        expected.extend(saving_maps(&cfg.map_config(gravity)).expect("maps"));
    }
    let cells = expected
        .iter()
        .flat_map(|m| m.cells.iter().map(move |c| (m, c)));
    for ((m, c), r) in cells.zip(&rows) {
        assert_eq!(
            (m.gravity, m.actuation, m.index),
            (r.gravity, r.actuation.as_str(), r.index.as_str())
        );
        assert_eq!(c.amplitude_rad, r.amplitude_rad);
        assert_eq!(c.omega_rad_per_sec, r.omega_rad_per_sec);
        assert_eq!(c.saving_fraction, r.saving_fraction);
        assert_eq!(c.stiffness_nm_per_rad, r.stiffness_nm_per_rad);
        assert_eq!(c.preload_rad, r.preload_rad);
    }

    // Horizontal, B = 0: the PEA at resonance K̂ = ω²M cancels the inertial torque for any
    // amplitude (§3.4.1), so it saves ~100 % in J₁ and J₂ at every cell of the grid (ω²M is
    // between 0.00135 and 0.066 N m/rad, inside [K_min, K_max]).
    let inertia = cfg.mass_kg * cfg.length_m * cfg.length_m;
    let resonant: Vec<&Row> = rows
        .iter()
        .filter(|r| !r.gravity && r.actuation == "pea")
        .collect();
    assert_eq!(resonant.len(), 2 * 5 * 7);
    for r in resonant {
        let k = r.omega_rad_per_sec.powi(2) * inertia;
        assert!(r.saving_fraction > 0.999, "{r:?}");
        assert!(
            (r.stiffness_nm_per_rad - k).abs() < 1e-6 * k,
            "K̂ = {} vs ω²M = {k}: {r:?}",
            r.stiffness_nm_per_rad
        );
    }
    // With gravity the spring cannot cancel mgL cos q as well: strictly less than ~100 %
    // somewhere on the PEA maps.
    let worst_pea_gravity = rows
        .iter()
        .filter(|r| r.gravity && r.actuation == "pea")
        .map(|r| r.saving_fraction)
        .fold(1.0, f64::min);
    assert!(worst_pea_gravity < 0.99, "{worst_pea_gravity}");

    // The report agrees with the rows.
    assert_eq!(report.maps.len(), 8);
    for s in &report.maps {
        let of: Vec<&Row> = rows
            .iter()
            .filter(|r| r.gravity == s.gravity && r.actuation == s.actuation && r.index == s.index)
            .collect();
        assert_eq!(of.len(), 35);
        let max = of
            .iter()
            .map(|r| r.saving_fraction)
            .fold(f64::MIN, f64::max);
        let min = of
            .iter()
            .map(|r| r.saving_fraction)
            .fold(f64::MAX, f64::min);
        let mean = of.iter().map(|r| r.saving_fraction).sum::<f64>() / 35.0;
        assert_eq!(s.max_saving_fraction, max);
        assert_eq!(s.min_saving_fraction, min);
        assert!((s.mean_saving_fraction - mean).abs() < 1e-12);
        assert_eq!(s.best.saving_fraction, max);
        assert!(of.iter().any(|r| r.amplitude_rad == s.best.amplitude_rad
            && r.omega_rad_per_sec == s.best.omega_rad_per_sec
            && r.stiffness_nm_per_rad == s.best.stiffness_nm_per_rad));
    }
    let json = serde_json::to_value(&report).expect("json");
    assert!(json["maps"][0]["best"]["stiffness_nm_per_rad"].is_number());
    assert!(report.compute_secs > 0.0);
}

#[test]
fn no_gravity_keeps_only_the_horizontal_maps() {
    let cfg = SweepConfig {
        no_gravity: true,
        ..small()
    };
    let data = compute(&cfg, &AtomicBool::new(false)).expect("compute");
    assert_eq!(data.maps.len(), 4);
    assert!(data.maps.iter().all(|m| !m.gravity));
    assert_eq!(cfg.csv_rows(), 4 * 35);
    let dir = tempfile::tempdir().expect("tmp");
    let png = dir.path().join("flat.png");
    plot_png(&data, &png).expect("png");
    let decoder = png::Decoder::new(std::fs::File::open(&png).expect("open"));
    let reader = decoder.read_info().expect("a PNG");
    assert_eq!(
        (reader.info().width, reader.info().height),
        (WIDTH_PX, height_px(1))
    );
}

/// The PNG's pixels as RGB triples.
fn pixels(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("open"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).expect("decodes");
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    assert_eq!(frame.bit_depth, png::BitDepth::Eight);
    let px = buf[..frame.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (frame.width, frame.height, px)
}

#[test]
fn the_png_has_both_rows_and_the_saving_colours() {
    let cfg = small();
    let data = compute(&cfg, &AtomicBool::new(false)).expect("compute");
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("maps.png");
    plot_png(&data, &path).expect("png");
    // Twice in one process: the font is registered once.
    plot_png(&data, &path).expect("png again");
    let (w, h, px) = pixels(&path);
    assert_eq!((w, h), (WIDTH_PX, height_px(2)));
    let distinct: HashSet<[u8; 3]> = px.iter().copied().collect();
    assert!(distinct.len() > 200, "{} colours", distinct.len());
    // Viridis' top (≈ 100 %: the horizontal PEA) and the colour bar's bottom (0 %) are drawn.
    let yellow = |p: &[u8; 3]| p[0] > 230 && p[1] > 210 && p[2] < 70;
    let purple = |p: &[u8; 3]| p[0] < 80 && p[1] < 20 && p[2] > 70 && p[2] < 100;
    assert!(px.iter().filter(|p| yellow(p)).count() > 10_000);
    assert!(px.iter().any(purple));
    // The lower half (horizontal) holds the ~100 % PEA maps: more yellow than the top half.
    let half = (h / 2 * w) as usize;
    let top = px[..half].iter().filter(|p| yellow(p)).count();
    let bottom = px[half..].iter().filter(|p| yellow(p)).count();
    assert!(bottom > top, "yellow: top {top}, bottom {bottom}");

    let bad = dir.path().join("no-such-dir").join("x.png");
    match plot_png(&data, &bad) {
        Err(SweepError::Plot { path, .. }) => assert_eq!(path, bad),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_configurations_name_the_field_value_and_range() {
    let cases: Vec<(SweepConfig, &str, &str)> = vec![
        (
            SweepConfig {
                k_min_nm_per_rad: 0.0,
                ..small()
            },
            "sweep.k_min_nm_per_rad = 0",
            "> 0",
        ),
        (
            SweepConfig {
                k_min_nm_per_rad: 2e3,
                ..small()
            },
            "sweep.k_min_nm_per_rad = 2000",
            "must be ≤ 1000 (k_min must be below k_max)",
        ),
        (
            SweepConfig {
                amplitude_min_rad: 1.5,
                amplitude_max_rad: 0.5,
                ..small()
            },
            "sweep.amplitude_min_rad = 1.5",
            "must be ≤ 0.5 (amplitude_min must be below amplitude_max)",
        ),
        (
            SweepConfig {
                amplitude_max_rad: 4.0,
                ..small()
            },
            "sweep.amplitude_max_rad = 4",
            "≤ 3.14159",
        ),
        (
            SweepConfig {
                omega_min_rad_per_sec: -1.0,
                ..small()
            },
            "sweep.omega_min_rad_per_sec = -1",
            "> 0",
        ),
        (
            SweepConfig {
                omega_samples: 0,
                ..small()
            },
            "sweep.omega_samples = 0",
            "[2, 1000]",
        ),
        (
            SweepConfig {
                amplitude_samples: 1,
                ..small()
            },
            "sweep.amplitude_samples = 1",
            "[2, 1000]",
        ),
        (
            SweepConfig {
                samples_per_cycle: 4,
                ..small()
            },
            "sweep.samples_per_cycle = 4",
            "[8, 100000]",
        ),
        (
            SweepConfig {
                mass_kg: f64::NAN,
                ..small()
            },
            "sweep.mass_kg = NaN",
            "> 0",
        ),
        (
            SweepConfig {
                motor_inertia_kg_m2: -1e-5,
                ..small()
            },
            "sweep.motor_inertia_kg_m2 = -0.00001",
            "≥ 0",
        ),
        (
            SweepConfig {
                offset_rad: 4.0,
                ..small()
            },
            "sweep.offset_rad = 4",
            "[-3.14159",
        ),
    ];
    let dir = tempfile::tempdir().expect("tmp");
    let csv = dir.path().join("bad.csv");
    for (cfg, head, allowed) in cases {
        let e = cfg.validate().expect_err(head);
        let text = e.to_string();
        assert!(
            text.starts_with(head),
            "{text:?} should start with {head:?}"
        );
        assert!(
            text.contains(allowed),
            "{text:?} should contain {allowed:?}"
        );
        match run(&cfg, Some(&csv), None, &AtomicBool::new(false)) {
            Err(SweepError::Config(e2)) => assert_eq!(e2.to_string(), text),
            other => panic!("{head}: {other:?}"),
        }
        assert!(!csv.exists(), "{head}: nothing is written");
    }
    SweepConfig::default()
        .validate()
        .expect("the defaults are valid");
}

#[test]
fn the_stop_flag_interrupts_and_nothing_is_written() {
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, png) = (dir.path().join("i.csv"), dir.path().join("i.png"));
    let stop = AtomicBool::new(true);
    match run(&small(), Some(&csv), Some(&png), &stop) {
        Err(SweepError::Interrupted) => {}
        other => panic!("{other:?}"),
    }
    assert!(!csv.exists() && !png.exists());
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 0);
}

#[test]
fn the_config_reads_from_toml_and_rejects_unknown_keys() {
    let cfg: SweepConfig = toml::from_str("omega_samples = 9\nno_gravity = true").expect("toml");
    assert_eq!(cfg.omega_samples, 9);
    assert!(cfg.no_gravity);
    assert_eq!(
        cfg.amplitude_samples,
        SweepConfig::default().amplitude_samples
    );
    let e = toml::from_str::<SweepConfig>("omega_sample = 9").expect_err("unknown key");
    assert!(e.to_string().contains("omega_sample"), "{e}");
}

/// The default sweep, timed (run with `cargo test --release -p vsa-cli --test energy_sweep --
/// --ignored --nocapture`; `VSA_KEEP_ENERGY_SWEEP=path/stem` keeps the CSV and PNG).
#[test]
#[ignore = "the default sweep: run it in release"]
fn default_sweep_in_release() {
    let cfg = SweepConfig::default();
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, png) = (dir.path().join("energy.csv"), dir.path().join("energy.png"));
    let started = std::time::Instant::now();
    let report = run(&cfg, Some(&csv), Some(&png), &AtomicBool::new(false)).expect("run");
    let total = started.elapsed().as_secs_f64();
    println!("{}", serde_json::to_string_pretty(&report).expect("json"));
    println!(
        "total {total:.3} s, CSV {} bytes",
        std::fs::metadata(&csv).expect("csv").len()
    );
    for m in &report.maps {
        println!(
            "{:>5} {} {}: min {:5.1} %, mean {:5.1} %, max {:5.1} % at A = {:.3} rad, ω = {:.3} rad/s, K = {:.5} N m/rad, q_e = {:?}",
            if m.gravity { "grav" } else { "horiz" },
            m.actuation,
            m.index,
            100.0 * m.min_saving_fraction,
            100.0 * m.mean_saving_fraction,
            100.0 * m.max_saving_fraction,
            m.best.amplitude_rad,
            m.best.omega_rad_per_sec,
            m.best.stiffness_nm_per_rad,
            m.best.preload_rad
        );
    }
    if let Ok(keep) = std::env::var("VSA_KEEP_ENERGY_SWEEP") {
        std::fs::copy(&csv, format!("{keep}.csv")).expect("keep csv");
        std::fs::copy(&png, format!("{keep}.png")).expect("keep png");
    }
    assert_eq!(report.csv_rows, 8 * 60 * 80);
}
