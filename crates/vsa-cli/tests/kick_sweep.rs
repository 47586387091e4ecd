//! `vsa kick sweep` as a library (`vsa_cli::experiments::kick::sweep` and `::plot`): the data
//! of the VSA Kick paper's Figs. 2-6 against direct planner calls, the CSV and the PNG, the
//! configuration errors, and the paper's claims on Figs. 5 and 6. Small grids keep it fast;
//! the default sweep runs in `default_sweep_in_release` (ignored; run it with `--release`).

use std::collections::BTreeSet;
use std::sync::atomic::AtomicBool;

use vsa_cli::experiments::kick::plot::{HEIGHT_PX, WIDTH_PX, plot_png};
use vsa_cli::experiments::kick::sweep::{
    CSV_HEADER, SEA_MODELS, SweepConfig, SweepData, SweepError, compute, csv_text, run, write_csv,
};
use vsa_core::control::kick::KickError;
use vsa_core::control::kick::sea::{self, SeaKickParams, SeaModel};
use vsa_core::control::kick::vsa;

/// A small sweep: a 9 × 7 grid, one iso-T curve of 5 points, 2 free searches.
fn small() -> SweepConfig {
    SweepConfig {
        t_samples: 9,
        omega_samples: 7,
        iso_times_secs: vec![1.9],
        constrained_omega_samples: 5,
        free_t_samples: 2,
        ..SweepConfig::default()
    }
}

fn go(cfg: &SweepConfig) -> SweepData {
    compute(cfg, &AtomicBool::new(false)).expect("sweep")
}

#[test]
fn grid_cells_are_the_planners_values_and_none_exactly_without_a_switching_time() {
    // T ∈ {1, 1.5, 2}, ω ∈ {π, 1.5π, 2π}: ωT = 2π at two cells and 4π at one, where model P
    // has no switching time in (0, T); at ωT = 4π model S's switch phase is s = 2π, with zero
    // speed, which the core also reports as no switching time.
    let cfg = SweepConfig {
        t_min_secs: 1.0,
        t_max_secs: 2.0,
        t_samples: 3,
        omega_min_rad_per_sec: core::f64::consts::PI,
        omega_max_rad_per_sec: core::f64::consts::TAU,
        omega_samples: 3,
        inertia_kg_m2: 0.5,
        free_t_samples: 0,
        ..small()
    };
    let data = go(&cfg);
    let n_w = data.omegas_rad_per_sec.len();
    let mut nones = 0;
    for model in SEA_MODELS {
        let grid = data.sea_grid(model);
        assert_eq!(grid.model, model);
        assert_eq!(grid.u_max, cfg.u_max(model));
        for (i_t, &t) in data.terminal_times_secs.iter().enumerate() {
            for (i_w, &w) in data.omegas_rad_per_sec.iter().enumerate() {
                let direct = sea::plan(&SeaKickParams {
                    model,
                    stiffness_nm_per_rad: 0.5 * w * w,
                    inertia_kg_m2: 0.5,
                    final_time_secs: t,
                    u_max: cfg.u_max(model),
                });
                match (grid.at(i_t, i_w, n_w), direct) {
                    (Some(v), Ok(p)) => assert_eq!(v, p.final_speed_rad_per_sec),
                    (None, Err(KickError::NoSwitchingTime { .. })) => nones += 1,
                    (got, direct) => panic!("{model:?} T = {t}, ω = {w}: {got:?} vs {direct:?}"),
                }
            }
        }
    }
    assert_eq!(nones, 4, "model P at ωT = 2π, 2π, 4π; model S at 4π");
    let p = data.sea_grid(SeaModel::Position);
    assert!(p.at(2, 0, n_w).is_none() && p.at(0, 2, n_w).is_none() && p.at(2, 2, n_w).is_none());
    assert!(data.sea_grid(SeaModel::Speed).at(2, 2, n_w).is_none());
    assert!(
        data.sea_grid(SeaModel::Acceleration)
            .at(2, 2, n_w)
            .is_some()
    );
}

#[test]
fn upper_bound_contour_is_the_free_time_optimum_and_absent_for_model_p() {
    let data = go(&SweepConfig {
        free_t_samples: 0,
        ..small()
    });
    let p = data.sea_grid(SeaModel::Position);
    assert!(p.upper_bound.iter().all(Option::is_none));
    let s = data.sea_grid(SeaModel::Speed);
    for (pt, &w) in s.upper_bound.iter().zip(&data.omegas_rad_per_sec) {
        let pt = pt.expect("model S has a free-time optimum");
        // Model S: ω T* = 2π, q̇* = 4 u_max (kick::optimal).
        assert!((pt.terminal_time_secs * w - core::f64::consts::TAU).abs() < 1e-6);
        assert!((pt.final_speed_rad_per_sec - 12.0).abs() < 1e-9);
    }
    let a = data.sea_grid(SeaModel::Acceleration);
    assert!(a.upper_bound.iter().all(Option::is_some));
}

#[test]
fn fig6_values_are_theorem_1_and_the_vsa_never_loses_to_the_sea() {
    let cfg = SweepConfig {
        t_samples: 60,
        free_t_samples: 0,
        ..small()
    };
    let data = go(&cfg);
    let v = &data.vsa;
    let tt = core::f64::consts::PI * (cfg.inertia_kg_m2 / cfg.k_max_nm_per_rad).sqrt();
    assert!((v.transition_time_secs - tt).abs() < 1e-15);
    let mut stiff = 0;
    for (i, &t) in data.terminal_times_secs.iter().enumerate() {
        let direct = vsa::plan(&cfg.vsa_params(t)).expect("Theorem 1");
        let vsa_speed = v.theorem_1_rad_per_sec[i].expect("a VSA plan");
        assert_eq!(vsa_speed, direct.final_speed_rad_per_sec);
        let sea_speed = v.sea_k_max_rad_per_sec[i].expect("a SEA plan");
        let sea_direct =
            sea::plan(&SeaKickParams::position(6.25, 1.0, t, cfg.theta_max_rad)).expect("SEA");
        assert_eq!(sea_speed, sea_direct.final_speed_rad_per_sec);
        // Fig. 6: the VSA is at least as fast, and the same for T ≤ T_t (Theorem 1, 1).
        assert!(
            vsa_speed >= sea_speed - 1e-12,
            "T = {t}: {vsa_speed} < {sea_speed}"
        );
        if t <= tt {
            assert!(
                (vsa_speed - sea_speed).abs() <= 1e-12 * sea_speed,
                "T = {t}"
            );
            stiff += 1;
        }
    }
    assert!(stiff >= 10, "{stiff} points below T_t");
    // And clearly faster beyond T_t (at T = 2 s: 28.917 rad/s, kick::vsa docs).
    let at2 = vsa::plan(&cfg.vsa_params(2.0)).expect("T = 2");
    assert!((at2.final_speed_rad_per_sec - 28.9166).abs() < 1e-3);
}

#[test]
fn fig6_free_search_is_at_least_theorem_1() {
    let cfg = SweepConfig {
        t_min_secs: 0.5,
        t_max_secs: 2.5,
        t_samples: 2,
        free_t_samples: 2,
        ..small()
    };
    let data = go(&cfg);
    let v = &data.vsa;
    assert_eq!(v.free_terminal_times_secs, vec![0.5, 2.5]);
    for (i, &t) in v.free_terminal_times_secs.iter().enumerate() {
        let free = v.free_rad_per_sec[i].expect("a free policy");
        let theorem = vsa::plan(&cfg.vsa_params(t))
            .expect("Theorem 1")
            .final_speed_rad_per_sec;
        assert!(free >= theorem - 1e-9, "T = {t}: {free} < {theorem}");
    }
    // kick::check docs: at 2.5 s the free search finds 35.1879 rad/s (Theorem 1: 33.8450).
    assert!(v.free_rad_per_sec[1].expect("2.5 s") > 35.0);
}

#[test]
fn fig5_has_an_interior_optimal_frequency_for_each_terminal_time() {
    let cfg = SweepConfig {
        omega_min_rad_per_sec: 0.5,
        omega_max_rad_per_sec: 8.0,
        iso_times_secs: vec![1.0, 1.9],
        constrained_omega_samples: 9,
        t_samples: 2,
        omega_samples: 2,
        free_t_samples: 0,
        ..SweepConfig::default()
    };
    let data = go(&cfg);
    assert_eq!(data.constrained.len(), 2);
    for c in &data.constrained {
        let o = c.optimum.expect("an optimum");
        let t = c.terminal_time_secs;
        assert!(
            o.omega_rad_per_sec > cfg.omega_min_rad_per_sec + 0.1
                && o.omega_rad_per_sec < cfg.omega_max_rad_per_sec - 0.1,
            "T = {t}: ω* = {}",
            o.omega_rad_per_sec
        );
        let curve: Vec<f64> = c
            .final_speed_rad_per_sec
            .iter()
            .flatten()
            .copied()
            .collect();
        let best = curve.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            o.final_speed_rad_per_sec >= best - 1e-6,
            "T = {t}: {o:?} vs {best}"
        );
        // Both ends of the curve are clearly slower than the optimum (§III-B: a bad
        // frequency costs up to half the speed).
        let first = c.final_speed_rad_per_sec[0].unwrap_or(0.0);
        assert!(first < 0.5 * o.final_speed_rad_per_sec, "T = {t}: {first}");
        // The speeds stay below the model-S bound 4 θ̇_max (kick::constrained docs).
        assert!(o.final_speed_rad_per_sec < 4.0 * cfg.theta_dot_max_rad_per_sec);
    }
    // kick::constrained docs: T = 1 s, ω* = 6.56 rad/s, 11.52 rad/s.
    let o = data.constrained[0].optimum.expect("T = 1 s");
    assert!((o.omega_rad_per_sec - 6.56).abs() < 0.05, "{o:?}");
    assert!((o.final_speed_rad_per_sec - 11.52).abs() < 0.01, "{o:?}");
}

/// A CSV field: empty, or a finite number.
fn number(s: &str) -> Option<f64> {
    if s.is_empty() {
        return None;
    }
    let x: f64 = s.parse().unwrap_or_else(|e| panic!("{s:?}: {e}"));
    assert!(x.is_finite(), "{s}");
    Some(x)
}

#[test]
fn csv_parses_back_with_the_configured_row_count_and_no_nan() {
    let cfg = SweepConfig {
        // Include model P's empty cells (ωT = 2π at T = 2, ω = π).
        t_min_secs: 1.0,
        t_max_secs: 2.0,
        t_samples: 3,
        omega_min_rad_per_sec: core::f64::consts::PI,
        omega_max_rad_per_sec: 4.0,
        omega_samples: 4,
        ..small()
    };
    let data = go(&cfg);
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("sweep.csv");
    write_csv(&data, &path).expect("csv");
    let text = std::fs::read_to_string(&path).expect("read");
    assert_eq!(text, csv_text(&data));
    assert!(!text.to_lowercase().contains("nan") && !text.contains("inf"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    assert_eq!(
        CSV_HEADER,
        "figure,model,terminal_time_secs,omega_rad_per_sec,final_speed_rad_per_sec"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), cfg.csv_rows());
    assert_eq!(
        cfg.csv_rows(),
        3 * 3 * 4 + 3 * 4 + 5 + 1 + 2 * 3 + 2,
        "grid, contours, Fig. 5 curve and optimum, Fig. 6 curves, free searches"
    );
    let mut models = BTreeSet::new();
    let mut empty_speed = 0;
    for r in &rows {
        assert_eq!(r.len(), 5, "{r:?}");
        models.insert((r[0], r[1]));
        let (t, w, v) = (number(r[2]), number(r[3]), number(r[4]));
        if v.is_none() {
            empty_speed += 1;
        }
        if r[1] == "sea_p" && t == Some(2.0) && w == Some(core::f64::consts::PI) {
            assert_eq!(v, None, "ωT = 2π: no plan");
        }
        if r[1] == "sea_s" {
            let (t, w) = (t.expect("T"), w.expect("ω"));
            let direct = sea::plan(&SeaKickParams::speed(w * w, 1.0, t)).expect("S");
            assert_eq!(v, Some(direct.final_speed_rad_per_sec), "round trip");
        }
        if r[0] == "fig6" && r[1] != "sea_k_max" {
            assert_eq!(w, None, "the VSA rows have no single ω");
        }
    }
    // Model P: 1 empty cell, its contour: 4 empty rows.
    assert_eq!(empty_speed, 1 + 4);
    let expected: BTreeSet<(&str, &str)> = [
        ("fig2", "sea_p"),
        ("fig3", "sea_s"),
        ("fig4", "sea_a"),
        ("fig2", "sea_p_free_time_optimum"),
        ("fig3", "sea_s_free_time_optimum"),
        ("fig4", "sea_a_free_time_optimum"),
        ("fig5", "constrained_sea_a"),
        ("fig5", "constrained_sea_a_optimum"),
        ("fig6", "vsa_theorem_1"),
        ("fig6", "sea_k_max"),
        ("fig6", "vsa_free"),
    ]
    .into_iter()
    .collect();
    assert_eq!(models, expected);
}

#[test]
fn png_has_the_signature_and_the_configured_size() {
    let data = go(&small());
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("sweep.png");
    plot_png(&data, &path).expect("png");
    // Twice in one process: the font is registered once.
    plot_png(&data, &path).expect("png again");
    let bytes = std::fs::read(&path).expect("read");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let decoder = png::Decoder::new(std::fs::File::open(&path).expect("open"));
    let mut reader = decoder.read_info().expect("a PNG");
    let info = reader.info();
    assert_eq!((info.width, info.height), (WIDTH_PX, HEIGHT_PX));
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).expect("decodes");
    let pixels = &buf[..frame.buffer_size()];
    // Not blank: white background, heatmap colours and lines.
    let distinct: BTreeSet<&[u8]> = pixels.chunks(3).take(2_000_000).collect();
    assert!(distinct.len() > 100, "{} colours", distinct.len());
    // An unwritable path is a plot error naming the path.
    let bad = dir.path().join("no-such-dir").join("x.png");
    match plot_png(&data, &bad) {
        Err(SweepError::Plot { path, .. }) => assert_eq!(path, bad),
        other => panic!("{other:?}"),
    }
}

#[test]
fn run_writes_both_files_and_reports_the_peaks() {
    let cfg = small();
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, png) = (dir.path().join("k.csv"), dir.path().join("k.png"));
    let report = run(&cfg, Some(&csv), Some(&png), &AtomicBool::new(false)).expect("run");
    assert!(csv.exists() && png.exists());
    assert_eq!(report.csv_path.as_deref(), Some(csv.as_path()));
    assert_eq!(report.csv_rows, cfg.csv_rows());
    let json = serde_json::to_value(&report).expect("json");
    assert!(json["peaks"].as_array().is_some_and(|p| p.len() >= 6));
    let peak = |model: &str| {
        report
            .peaks
            .iter()
            .find(|p| p.model == model)
            .unwrap_or_else(|| panic!("{model}"))
    };
    // Model S peaks at 4 u_max where ωT = 2π lies on the grid; otherwise below it.
    assert!(peak("sea_s").final_speed_rad_per_sec <= 12.0 + 1e-9);
    assert!(
        peak("vsa_theorem_1").final_speed_rad_per_sec >= peak("sea_k_max").final_speed_rad_per_sec
    );
    let gain = report.vsa_gain_over_sea.expect("a gain");
    assert!(gain.gain_rad_per_sec > 0.0);
    assert!(gain.terminal_time_secs > report.transition_time_secs);
    assert_eq!(report.cells_without_plan.len(), 3);
}

#[test]
fn a_set_stop_flag_interrupts_before_anything_is_written() {
    let dir = tempfile::tempdir().expect("tmp");
    let csv = dir.path().join("k.csv");
    match run(&small(), Some(&csv), None, &AtomicBool::new(true)) {
        Err(SweepError::Interrupted) => {}
        other => panic!("{other:?}"),
    }
    assert!(!csv.exists());
}

#[test]
fn a_stop_flag_set_mid_sweep_ends_it_within_one_step() {
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let setter = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(200));
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        })
    };
    let started = std::time::Instant::now();
    let r = compute(&SweepConfig::default(), &stop);
    let secs = started.elapsed().as_secs_f64();
    setter.join().expect("setter");
    assert!(matches!(r, Err(SweepError::Interrupted)), "{r:?}");
    // The longest step between two reads is one free search or one Fig. 5 optimum (< 1 s in
    // release; the debug test build runs the core optimized too).
    assert!(secs < 5.0, "{secs} s");
}

/// Every TOML key of the configuration is a flag whose id is `sweep.<key>` (the binary lays
/// flags over the `[sweep]` table by id).
#[cfg(feature = "cli")]
#[test]
fn every_key_is_a_flag_with_its_toml_path_as_id() {
    use clap::Args;
    let cmd = SweepConfig::augment_args(clap::Command::new("sweep"));
    let ids: BTreeSet<String> = cmd
        .get_arguments()
        .map(|a| a.get_id().as_str().to_owned())
        .collect();
    let table = toml::Table::try_from(SweepConfig::default()).expect("toml");
    let keys: BTreeSet<String> = table.keys().map(|k| format!("sweep.{k}")).collect();
    assert_eq!(ids, keys);
    for a in cmd.get_arguments() {
        assert!(a.get_help().is_some(), "{:?} has no help", a.get_id());
    }
}

#[test]
fn validate_names_the_field() {
    assert_eq!(SweepConfig::default().validate(), Ok(()));
    let cases: Vec<(SweepConfig, &str)> = vec![
        (
            SweepConfig {
                t_min_secs: 0.0,
                ..small()
            },
            "sweep.t_min_secs",
        ),
        (
            SweepConfig {
                t_min_secs: -1.0,
                ..small()
            },
            "sweep.t_min_secs",
        ),
        (
            SweepConfig {
                t_min_secs: 5.0,
                ..small()
            },
            "sweep.t_min_secs",
        ),
        (
            SweepConfig {
                t_max_secs: f64::NAN,
                ..small()
            },
            "sweep.t_max_secs",
        ),
        (
            SweepConfig {
                t_max_secs: 1e3,
                ..small()
            },
            "sweep.t_max_secs",
        ),
        (
            SweepConfig {
                t_samples: 1,
                ..small()
            },
            "sweep.t_samples",
        ),
        (
            SweepConfig {
                t_samples: 1_000_000,
                ..small()
            },
            "sweep.t_samples",
        ),
        (
            SweepConfig {
                omega_min_rad_per_sec: 10.0,
                ..small()
            },
            "sweep.omega_min_rad_per_sec",
        ),
        (
            SweepConfig {
                omega_max_rad_per_sec: 1e4,
                ..small()
            },
            "sweep.omega_max_rad_per_sec",
        ),
        (
            SweepConfig {
                omega_samples: 0,
                ..small()
            },
            "sweep.omega_samples",
        ),
        (
            SweepConfig {
                inertia_kg_m2: 0.0,
                ..small()
            },
            "sweep.inertia_kg_m2",
        ),
        (
            SweepConfig {
                theta_max_rad: -1.0,
                ..small()
            },
            "sweep.theta_max_rad",
        ),
        (
            SweepConfig {
                speed_u_max_rad_per_sec: 0.0,
                ..small()
            },
            "sweep.speed_u_max_rad_per_sec",
        ),
        (
            SweepConfig {
                theta_ddot_max_rad_per_sec2: f64::INFINITY,
                ..small()
            },
            "sweep.theta_ddot_max_rad_per_sec2",
        ),
        (
            SweepConfig {
                iso_times_secs: vec![],
                ..small()
            },
            "sweep.iso_times_secs",
        ),
        (
            SweepConfig {
                iso_times_secs: vec![1.0, 0.0],
                ..small()
            },
            "sweep.iso_times_secs",
        ),
        (
            SweepConfig {
                constrained_omega_samples: 1,
                ..small()
            },
            "sweep.constrained_omega_samples",
        ),
        (
            SweepConfig {
                k_min_nm_per_rad: 6.25,
                ..small()
            },
            "sweep.k_min_nm_per_rad",
        ),
        (
            SweepConfig {
                k_max_nm_per_rad: 0.0,
                ..small()
            },
            "sweep.k_max_nm_per_rad",
        ),
        (
            SweepConfig {
                free_t_samples: 1,
                ..small()
            },
            "sweep.free_t_samples",
        ),
    ];
    for (cfg, key) in cases {
        let e = cfg.validate().expect_err(key);
        assert_eq!(e.key, key, "{e}");
        assert!(e.to_string().starts_with(key), "{e}");
        match compute(&cfg, &AtomicBool::new(false)) {
            Err(SweepError::Config(c)) => assert_eq!(c.key, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    assert_eq!(
        SweepConfig {
            free_t_samples: 0,
            ..small()
        }
        .validate(),
        Ok(())
    );
}

#[test]
fn the_config_is_a_toml_table_that_rejects_unknown_keys() {
    let cfg: SweepConfig =
        vsa_cli::config::from_toml("t_max_secs = 3.0\niso_times_secs = [1.0, 2.0]\n", "x.toml")
            .expect("toml");
    assert_eq!(cfg.t_max_secs, 3.0);
    assert_eq!(cfg.iso_times_secs, vec![1.0, 2.0]);
    assert_eq!(cfg.t_samples, 100);
    let e = vsa_cli::config::from_toml::<SweepConfig>("t_maximum = 3.0\n", "x.toml")
        .expect_err("unknown key");
    assert!(e.to_string().contains("t_maximum"), "{e}");
    let d = SweepConfig::default();
    assert_eq!(
        (
            d.t_min_secs,
            d.t_max_secs,
            d.omega_min_rad_per_sec,
            d.omega_max_rad_per_sec
        ),
        (0.1, 5.0, 0.5, 10.0)
    );
    assert_eq!((d.k_min_nm_per_rad, d.k_max_nm_per_rad), (1.0, 6.25));
}

/// The default sweep (100 × 100, Figs. 2-6); run with
/// `cargo test --release -p vsa-cli --test kick_sweep -- --ignored --nocapture`.
#[test]
#[ignore = "the full default sweep: about 6 s in release"]
fn default_sweep_in_release() {
    let cfg = SweepConfig::default();
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, png) = (dir.path().join("kick.csv"), dir.path().join("kick.png"));
    let started = std::time::Instant::now();
    let report = run(&cfg, Some(&csv), Some(&png), &AtomicBool::new(false)).expect("run");
    let total = started.elapsed().as_secs_f64();
    println!(
        "default sweep: compute {:.2} s, with CSV and PNG {total:.2} s",
        report.compute_secs
    );
    println!("{}", serde_json::to_string_pretty(&report).expect("json"));
    if let Ok(keep) = std::env::var("KICK_SWEEP_KEEP") {
        std::fs::copy(&png, format!("{keep}.png")).expect("keep png");
        std::fs::copy(&csv, format!("{keep}.csv")).expect("keep csv");
    }
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text.lines().count(), 1 + cfg.csv_rows());
    assert!(report.compute_secs < 30.0, "{}", report.compute_secs);
}
