//! `vsa energy sweep`: the energy-saving maps of D3.2.2 Fig. 11 ([`super::map`]) for the
//! configured grid and joint, with gravity and horizontal (the paper does not say which it
//! used), as one tidy CSV ([`write_csv`]) and one PNG ([`super::plot`]), and a report of each
//! map's savings ([`SweepReport`]).
//!
//! # Gravity
//! By default both settings are computed: the joint with gravity as eq. (62)-(63) write it
//! (`mgL cos q`, `g = 9.81 m/s²`, so `q = 0` is horizontal and gravity's torque is largest
//! there) and the horizontal joint (no gravity). [`SweepConfig::no_gravity`] keeps only the
//! horizontal joint (`--no-gravity`), four maps instead of eight.
//!
//! # Interruption
//! The caller's stop flag is read before every amplitude row of every map set and once more
//! before anything is written; once it is set, [`run`] returns [`SweepError::Interrupted`] and
//! writes nothing.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use vsa_core::control::energy::error::{EnergyError, MIN_SAMPLES};
use vsa_core::control::energy::optimal::StiffnessBounds;
use vsa_core::error::{Allowed, ConfigError, in_range, non_negative, positive};

use super::map::{self, Cell, MapConfig, SavingMap};
use crate::config::Invalid;

/// Most grid points along `A` or `ω`.
pub const MAX_GRID_SAMPLES: usize = 1000;
/// Most samples of one cycle.
pub const MAX_SAMPLES_PER_CYCLE: usize = 100_000;
/// Largest amplitude `A` (rad).
pub const MAX_AMPLITUDE_RAD: f64 = core::f64::consts::PI;
/// Largest frequency `ω` (rad/s).
pub const MAX_OMEGA_RAD_PER_SEC: f64 = 1000.0;
/// Largest `|B|` (rad).
pub const MAX_OFFSET_RAD: f64 = core::f64::consts::PI;

/// The sweep's parameters (the `[sweep]` table; with the `cli` feature the flags of
/// `vsa energy sweep`, ids `sweep.<key>`). Defaults: issue 13 item 5, the paper's single
/// joint (§3.4.1, Fig. 11): `A ∈ [0.05, 1.5] rad`, `ω ∈ [0.5, 10] rad/s`, 0.135 kg at 0.1 m,
/// `J_m = 1e-5 kg m²`, no damping, `B = 0`, both gravity settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct SweepConfig {
    /// Smallest amplitude A of q_d = B + A sin ωt (rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "amplitude-min",
            id = "sweep.amplitude_min_rad",
            value_name = "RAD"
        )
    )]
    pub amplitude_min_rad: f64,
    /// Largest amplitude A (rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "amplitude-max",
            id = "sweep.amplitude_max_rad",
            value_name = "RAD"
        )
    )]
    pub amplitude_max_rad: f64,
    /// Grid points over [amplitude_min, amplitude_max].
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "amplitude-samples",
            id = "sweep.amplitude_samples",
            value_name = "N"
        )
    )]
    pub amplitude_samples: usize,
    /// Lowest frequency ω (rad/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "omega-min",
            id = "sweep.omega_min_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub omega_min_rad_per_sec: f64,
    /// Highest frequency ω (rad/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "omega-max",
            id = "sweep.omega_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub omega_max_rad_per_sec: f64,
    /// Grid points over [omega_min, omega_max].
    #[cfg_attr(
        feature = "cli",
        arg(long = "omega-samples", id = "sweep.omega_samples", value_name = "N")
    )]
    pub omega_samples: usize,
    /// The load at the link's end, a point mass m (kg); M = m L².
    #[cfg_attr(
        feature = "cli",
        arg(long = "mass", id = "sweep.mass_kg", value_name = "KG")
    )]
    pub mass_kg: f64,
    /// The link's length L (m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "length", id = "sweep.length_m", value_name = "M")
    )]
    pub length_m: f64,
    /// The motor inertia J_m (kg m²), the SEA's motor side.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "motor-inertia",
            id = "sweep.motor_inertia_kg_m2",
            value_name = "KG_M2"
        )
    )]
    pub motor_inertia_kg_m2: f64,
    /// The offset B of q_d = B + A sin ωt (rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "offset",
            id = "sweep.offset_rad",
            value_name = "RAD",
            allow_negative_numbers = true
        )
    )]
    pub offset_rad: f64,
    /// Lowest admissible spring stiffness K_min (N m/rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-min",
            id = "sweep.k_min_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_min_nm_per_rad: f64,
    /// Highest admissible spring stiffness K_max (N m/rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-max",
            id = "sweep.k_max_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_max_nm_per_rad: f64,
    /// Samples of each cycle for the cost integrals (spectrally accurate on the periodic grid).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "samples-per-cycle",
            id = "sweep.samples_per_cycle",
            value_name = "N"
        )
    )]
    pub samples_per_cycle: usize,
    /// Only the horizontal joint (no gravity); by default both, with gravity (mgL cos q, as
    /// eq. (62)-(63) write it) and horizontal.
    #[cfg_attr(feature = "cli", arg(long = "no-gravity", id = "sweep.no_gravity"))]
    pub no_gravity: bool,
}

impl Default for SweepConfig {
    fn default() -> Self {
        let m = MapConfig::default();
        Self {
            amplitude_min_rad: m.amplitude_rad.0,
            amplitude_max_rad: m.amplitude_rad.1,
            amplitude_samples: 60,
            omega_min_rad_per_sec: m.omega_rad_per_sec.0,
            omega_max_rad_per_sec: m.omega_rad_per_sec.1,
            omega_samples: 80,
            mass_kg: m.mass_kg,
            length_m: m.length_m,
            motor_inertia_kg_m2: m.motor_inertia_kg_m2,
            offset_rad: m.offset_rad,
            k_min_nm_per_rad: m.stiffness_range_nm_per_rad.0,
            k_max_nm_per_rad: m.stiffness_range_nm_per_rad.1,
            samples_per_cycle: m.samples,
            no_gravity: false,
        }
    }
}

/// `0 < lo < hi ≤ cap`, all finite: `lo` then `hi` positive, `hi` under the cap, `lo` below
/// `hi` (the `order` reason).
fn ordered(
    (lo_field, lo): (&'static str, f64),
    (hi_field, hi): (&'static str, f64),
    cap: f64,
    order: &'static str,
) -> Result<(), ConfigError> {
    positive(lo_field, lo)?;
    positive(hi_field, hi)?;
    if hi > cap {
        return Err(ConfigError::new(
            hi_field,
            hi,
            Allowed::AtMost {
                max: cap,
                reason: "the sweep's bound",
            },
        ));
    }
    if lo >= hi {
        return Err(ConfigError::new(
            lo_field,
            lo,
            Allowed::AtMost {
                max: hi,
                reason: order,
            },
        ));
    }
    Ok(())
}

/// A grid size or sample count in `[min, max]`.
fn count(field: &'static str, n: usize, min: usize, max: usize) -> Result<(), ConfigError> {
    in_range(field, n as f64, min as f64, max as f64).map(|_| ())
}

impl SweepConfig {
    /// Every value in range; the error names the key (`sweep.k_min_nm_per_rad`), the value and
    /// what is allowed (the core's wording, e.g. `sweep.k_min_nm_per_rad = 0 is out of range:
    /// must be a finite number > 0`): `0 < A_min < A_max ≤ π rad`, `0 < ω_min < ω_max ≤
    /// 1000 rad/s`, grid sizes in `[2, 1000]`, mass and length finite and `> 0`, `J_m` finite
    /// and `≥ 0`, `|B| ≤ π rad`, `0 < K_min < K_max` (finite), samples per cycle in
    /// `[8, 100000]`.
    pub fn validate(&self) -> Result<(), Invalid> {
        self.check().map_err(|e| Invalid::from_core("sweep", e))
    }

    fn check(&self) -> Result<(), ConfigError> {
        ordered(
            ("amplitude_min_rad", self.amplitude_min_rad),
            ("amplitude_max_rad", self.amplitude_max_rad),
            MAX_AMPLITUDE_RAD,
            "amplitude_min must be below amplitude_max",
        )?;
        count(
            "amplitude_samples",
            self.amplitude_samples,
            2,
            MAX_GRID_SAMPLES,
        )?;
        ordered(
            ("omega_min_rad_per_sec", self.omega_min_rad_per_sec),
            ("omega_max_rad_per_sec", self.omega_max_rad_per_sec),
            MAX_OMEGA_RAD_PER_SEC,
            "omega_min must be below omega_max",
        )?;
        count("omega_samples", self.omega_samples, 2, MAX_GRID_SAMPLES)?;
        positive("mass_kg", self.mass_kg)?;
        positive("length_m", self.length_m)?;
        non_negative("motor_inertia_kg_m2", self.motor_inertia_kg_m2)?;
        in_range(
            "offset_rad",
            self.offset_rad,
            -MAX_OFFSET_RAD,
            MAX_OFFSET_RAD,
        )?;
        StiffnessBounds::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad)?;
        count(
            "samples_per_cycle",
            self.samples_per_cycle,
            MIN_SAMPLES,
            MAX_SAMPLES_PER_CYCLE,
        )
    }

    /// The gravity settings computed, in the order of the CSV and the PNG's rows: `[true,
    /// false]`, or `[false]` with [`SweepConfig::no_gravity`].
    pub fn gravity_settings(&self) -> &'static [bool] {
        if self.no_gravity {
            &[false]
        } else {
            &[true, false]
        }
    }

    /// The maps' configuration for one gravity setting.
    pub fn map_config(&self, gravity: bool) -> MapConfig {
        MapConfig {
            mass_kg: self.mass_kg,
            length_m: self.length_m,
            motor_inertia_kg_m2: self.motor_inertia_kg_m2,
            gravity,
            offset_rad: self.offset_rad,
            amplitude_rad: (
                self.amplitude_min_rad,
                self.amplitude_max_rad,
                self.amplitude_samples,
            ),
            omega_rad_per_sec: (
                self.omega_min_rad_per_sec,
                self.omega_max_rad_per_sec,
                self.omega_samples,
            ),
            stiffness_range_nm_per_rad: (self.k_min_nm_per_rad, self.k_max_nm_per_rad),
            samples: self.samples_per_cycle,
        }
    }

    /// The number of data rows [`write_csv`] writes (the header not counted): four maps per
    /// gravity setting, one row per cell.
    pub fn csv_rows(&self) -> usize {
        4 * self.gravity_settings().len() * self.amplitude_samples * self.omega_samples
    }
}

/// Why a sweep failed.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A configuration value out of range (nothing was computed).
    #[error(transparent)]
    Config(#[from] Invalid),
    /// The core's energy machinery refused a cell (a bug or an unforeseen combination).
    #[error("the maps with gravity = {gravity}: {source}")]
    Energy {
        /// The gravity setting being computed.
        gravity: bool,
        /// The core's error.
        source: EnergyError,
    },
    /// Writing a file.
    #[error("writing {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Drawing or encoding the PNG.
    #[error("plotting {}: {message}", path.display())]
    Plot {
        /// The file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// The stop flag was set; nothing was written.
    #[error("interrupted")]
    Interrupted,
}

/// Everything [`compute`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepData {
    /// The configuration it was computed for.
    pub config: SweepConfig,
    /// The `A` grid (rad).
    pub amplitudes_rad: Vec<f64>,
    /// The `ω` grid (rad/s).
    pub omegas_rad_per_sec: Vec<f64>,
    /// Per gravity setting of [`SweepConfig::gravity_settings`], the four maps of
    /// [`map::saving_maps`] (SEA J₁, SEA J₂, PEA J₁, PEA J₂), cells row-major over `(A, ω)`.
    pub maps: Vec<SavingMap>,
    /// Time spent computing (s).
    pub compute_secs: f64,
}

/// The maps of `cfg` (validated first); [`SweepError::Interrupted`] once `stop` is set.
pub fn compute(cfg: &SweepConfig, stop: &AtomicBool) -> Result<SweepData, SweepError> {
    cfg.validate()?;
    let started = Instant::now();
    let mut maps = Vec::with_capacity(4 * cfg.gravity_settings().len());
    for &gravity in cfg.gravity_settings() {
        let set = map::saving_maps_until(&cfg.map_config(gravity), stop)
            .map_err(|source| SweepError::Energy { gravity, source })?
            .ok_or(SweepError::Interrupted)?;
        maps.extend(set);
    }
    let axes = cfg.map_config(false);
    Ok(SweepData {
        config: cfg.clone(),
        amplitudes_rad: axes.amplitudes_rad(),
        omegas_rad_per_sec: axes.omegas_rad_per_sec(),
        maps,
        compute_secs: started.elapsed().as_secs_f64(),
    })
}

/// The CSV text of [`write_csv`].
pub fn csv_text(data: &SweepData) -> String {
    map::csv(&data.maps)
}

/// Writes `data` as one long-format CSV (std only), header [`map::CSV_HEADER`], one row per
/// cell of every map:
///
/// | column | meaning |
/// |---|---|
/// | `gravity` | `true`: with gravity (`mgL cos q`); `false`: the horizontal joint |
/// | `actuation` | `sea` or `pea` |
/// | `index` | `j1` (`∫(τθ̇)² dt`, the squared mechanical power) or `j2` (`∫τ² dt`) |
/// | `amplitude_rad` | `A` (rad) |
/// | `omega_rad_per_sec` | `ω` (rad/s) |
/// | `saving_fraction` | `1 − J(K̂)/J(stiff)` (0 to 1) |
/// | `stiffness_nm_per_rad` | the optimal `K̂` within `[K_min, K_max]` (N m/rad) |
/// | `preload_rad` | the PEA's optimal pre-load `q̂_e` (rad); empty for the SEA |
///
/// The row count is [`SweepConfig::csv_rows`]; numbers in shortest round-trip form.
pub fn write_csv(data: &SweepData, path: &Path) -> Result<(), SweepError> {
    let io = |source| SweepError::Io {
        path: path.to_owned(),
        source,
    };
    let mut f = std::fs::File::create(path).map_err(io)?;
    f.write_all(csv_text(data).as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)
}

/// One map's savings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapSummary {
    /// With gravity or horizontal.
    pub gravity: bool,
    /// `sea` or `pea`.
    pub actuation: &'static str,
    /// `j1` or `j2`.
    pub index: &'static str,
    /// The smallest saving over the grid (fraction).
    pub min_saving_fraction: f64,
    /// The largest saving (fraction), at [`MapSummary::best`].
    pub max_saving_fraction: f64,
    /// The mean over the grid's cells (fraction).
    pub mean_saving_fraction: f64,
    /// The cell of the largest saving (the first, scanning row-major over `(A, ω)`), with its
    /// `K̂` and, for the PEA, `q̂_e`.
    pub best: Cell,
}

/// What a sweep found, for the CLI to print or serialize as JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepReport {
    /// Per map, in the CSV's order (per gravity setting: SEA J₁, SEA J₂, PEA J₁, PEA J₂).
    pub maps: Vec<MapSummary>,
    /// Rows of the CSV (header not counted), whether or not it was written.
    pub csv_rows: usize,
    /// The CSV written, if any.
    pub csv_path: Option<PathBuf>,
    /// The PNG written, if any.
    pub png_path: Option<PathBuf>,
    /// Time spent computing the maps (s).
    pub compute_secs: f64,
    /// Time spent writing the CSV and the PNG (s).
    pub write_secs: f64,
}

fn summary(m: &SavingMap) -> Option<MapSummary> {
    let first = *m.cells.first()?;
    let mut best = first;
    let (mut lo, mut sum) = (first.saving_fraction, 0.0);
    for c in &m.cells {
        lo = lo.min(c.saving_fraction);
        sum += c.saving_fraction;
        if c.saving_fraction > best.saving_fraction {
            best = *c;
        }
    }
    Some(MapSummary {
        gravity: m.gravity,
        actuation: m.actuation,
        index: m.index,
        min_saving_fraction: lo,
        max_saving_fraction: best.saving_fraction,
        mean_saving_fraction: sum / m.cells.len() as f64,
        best,
    })
}

/// The report of `data` (no paths, no write time).
pub fn summarize(data: &SweepData) -> SweepReport {
    SweepReport {
        maps: data.maps.iter().filter_map(summary).collect(),
        csv_rows: data.maps.iter().map(|m| m.cells.len()).sum(),
        csv_path: None,
        png_path: None,
        compute_secs: data.compute_secs,
        write_secs: 0.0,
    }
}

/// The whole `vsa energy sweep`: [`compute`], then [`write_csv`] to `csv_path` and
/// [`super::plot::plot_png`] to `png_path` (each skipped when `None`), and the report. The
/// stop flag is read during the computation and once before writing: if it is set, nothing
/// is written and the result is [`SweepError::Interrupted`].
pub fn run(
    cfg: &SweepConfig,
    csv_path: Option<&Path>,
    png_path: Option<&Path>,
    stop: &AtomicBool,
) -> Result<SweepReport, SweepError> {
    let data = compute(cfg, stop)?;
    if stop.load(Ordering::Relaxed) {
        return Err(SweepError::Interrupted);
    }
    let lap = Instant::now();
    if let Some(p) = csv_path {
        write_csv(&data, p)?;
    }
    if let Some(p) = png_path {
        super::plot::plot_png(&data, p)?;
    }
    let mut report = summarize(&data);
    report.write_secs = lap.elapsed().as_secs_f64();
    report.csv_path = csv_path.map(Path::to_owned);
    report.png_path = png_path.map(Path::to_owned);
    Ok(report)
}
