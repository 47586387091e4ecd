//! `vsa kick sweep`: the data of the VSA Kick paper's Figs. 2-6 (Garabini et al., ICRA 2012;
//! `vsa_core::control::kick`), as one tidy CSV ([`write_csv`]) and one PNG ([`super::plot`]).
//!
//! # What is computed ([`compute`])
//! - **Figs. 2, 3, 4** (§III-A, Table I): the final speed `q̇(T)` of the one-switch SEA kick
//!   ([`sea::plan`]) of model P (`u_max = θ_max`), S (`u_max = θ̇` bound) and A (`u_max = θ̈`
//!   bound) on a `(T, ω)` grid, with the stiffness `k = m ω²`. A cell without a switching time in
//!   `(0, T)` ([`KickError::NoSwitchingTime`]: model P at `ωT` a multiple of `2π`) is `None`,
//!   never NaN. With them, the paper's "upper bound contour" (§III-A: "the SEA maximum
//!   velocities of the unconstrained terminal time problem"): for each `ω`, the free-time
//!   optimum `(T*, q̇*)` of [`optimal::free_time_optimum`], which exists for S and A; model P
//!   has none (its speed grows with `ωT` over the one-switch range,
//!   [`KickError::NoInteriorOptimum`]), so its contour is all `None`.
//! - **Fig. 5** (§III-B): model A under the motor limits `|θ| ≤ θ_max`, `|θ̇| ≤ θ̇_max`,
//!   `|θ̈| ≤ θ̈_max`, one motor reversal ([`constrained::plan_one_reversal`]): `q̇(T)` over `ω`
//!   for each iso-terminal-time `T` of [`SweepConfig::iso_times_secs`], and per `T` the optimal
//!   constant stiffness ([`constrained::optimal_constant_stiffness`]: its scan of
//!   [`CONSTRAINED_SCAN_SAMPLES`] points and golden refinement run between the neighbours of the
//!   curve's best sample, so the optimum is on the best sampled lobe and never below a sampled
//!   point). One constrained plan costs 1-30 ms in release on this 2-core machine (more for
//!   larger `ωT`: it simulates with RK4), so Fig. 5 has its own, coarser `ω` grid,
//!   [`SweepConfig::constrained_omega_samples`] (default 60 points). Note (core docs of
//!   [`constrained`]): `q̇(T)` over `ω` has further lobes near `ωT ≈ 13`, nearly as fast as the
//!   first (`T = 1.9 s`: 11.87 rad/s at `ω = 3.39`, 11.83 at 6.79 rad/s; at `T = 2.5 s` the
//!   second lobe is the faster), so "the" optimum over a wide `ω` range can sit on either.
//! - **Fig. 6** (§IV, Theorem 1): over the `T` grid, the VSA's speed ([`vsa::plan`], `k_min`,
//!   `k_max`, `θ_max`; `None` where it reports no soft phase), the SEA at `k = k_max`
//!   ([`sea::plan`], model P, `θ_max`), and the best policy with `θ(t)` and `k(t)` both free
//!   ([`check::search`] with [`Relaxation::Free`], a local multi-start search: a lower bound of
//!   that problem's optimum). One such search costs about 0.3 s in release (0.2-0.7 s), far
//!   above the 20 ms that a full `T` grid would allow, so it runs on its own coarse `T` grid of
//!   [`SweepConfig::free_t_samples`] points (default 12, 0 skips it; 25 points would take the
//!   default sweep to about 11 s).
//!
//! # Cost
//! The default sweep (100 × 100 `(T, ω)` grid for three models and their contours, 5 iso-T
//! curves of 60 points and their optima, 100 Theorem 1 and SEA points, 12 free searches) takes
//! about 6.3 s in release on the shared 2-core machine, single-threaded: Figs. 2-4 0.03 s,
//! Fig. 5 2.6 s, the free searches 3.6 s, the CSV (30 717 rows, 2 MB) and the PNG 0.03 s. Measured with `cargo test --release -p vsa-cli --test kick_sweep -- --ignored
//! --nocapture` (test `default_sweep_in_release`, which prints [`SweepReport`] with its
//! [`SweepTimings`]).
//!
//! # Interruption
//! The caller's stop flag is read before every row of the `(T, ω)` grid, every point of Fig. 5
//! and every free search of Fig. 6; once it is set, [`compute`] returns
//! [`SweepError::Interrupted`] and no partial data (nothing has been written).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use vsa_core::control::kick::check::{self, Relaxation};
use vsa_core::control::kick::constrained::{self, ConstrainedSeaParams, MotorLimits};
use vsa_core::control::kick::sea::{self, SeaKickParams, SeaModel};
use vsa_core::control::kick::vsa::{self, VsaKickParams};
use vsa_core::control::kick::{KickError, optimal};

use crate::config::Invalid;

/// Samples of the constant-stiffness scan behind each Fig. 5 optimum
/// ([`constrained::StiffnessScan::samples`], before its golden refinement), over the two
/// curve intervals around the curve's best sample.
pub const CONSTRAINED_SCAN_SAMPLES: usize = 5;
/// Most grid points along `T` or `ω` of Figs. 2-4 and 6.
pub const MAX_GRID_SAMPLES: usize = 2000;
/// Most `ω` points of each Fig. 5 curve (each a simulated plan search, 1-30 ms).
pub const MAX_CONSTRAINED_OMEGA_SAMPLES: usize = 400;
/// Most free-policy searches of Fig. 6 (each 0.2-0.7 s).
pub const MAX_FREE_T_SAMPLES: usize = 200;
/// Most iso-terminal times of Fig. 5.
pub const MAX_ISO_TIMES: usize = 20;
/// Largest `T` (s): keeps `ωT` and the searches' cost bounded.
pub const MAX_TERMINAL_TIME_SECS: f64 = 100.0;
/// Largest iso-terminal time of Fig. 5 (s): the constrained planner's own cap.
pub const MAX_ISO_TIME_SECS: f64 = 20.0;
/// Largest `ω` (rad/s): the constrained planner's own cap.
pub const MAX_OMEGA_RAD_PER_SEC: f64 = 200.0;

/// The sweep's parameters (the `[sweep]` table; with the `cli` feature the flags of
/// `vsa kick sweep`, ids `sweep.<key>`). Defaults: the paper's Figs. 2-6 and the project's motor
/// limits (issue 11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct SweepConfig {
    /// Shortest terminal time T of Figs. 2-4 and 6 (s).
    #[cfg_attr(
        feature = "cli",
        arg(long = "t-min", id = "sweep.t_min_secs", value_name = "SECS")
    )]
    pub t_min_secs: f64,
    /// Longest terminal time T of Figs. 2-4 and 6 (s).
    #[cfg_attr(
        feature = "cli",
        arg(long = "t-max", id = "sweep.t_max_secs", value_name = "SECS")
    )]
    pub t_max_secs: f64,
    /// Grid points over [t_min, t_max] (Figs. 2-4 and 6).
    #[cfg_attr(
        feature = "cli",
        arg(long = "t-samples", id = "sweep.t_samples", value_name = "N")
    )]
    pub t_samples: usize,
    /// Lowest link frequency ω = √(k/m) of Figs. 2-5 (rad/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "omega-min",
            id = "sweep.omega_min_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub omega_min_rad_per_sec: f64,
    /// Highest link frequency ω of Figs. 2-5 (rad/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "omega-max",
            id = "sweep.omega_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub omega_max_rad_per_sec: f64,
    /// Grid points over [omega_min, omega_max] (Figs. 2-4).
    #[cfg_attr(
        feature = "cli",
        arg(long = "omega-samples", id = "sweep.omega_samples", value_name = "N")
    )]
    pub omega_samples: usize,
    /// Link inertia m (kg m²); the stiffness of a cell is k = m ω².
    #[cfg_attr(
        feature = "cli",
        arg(long = "inertia", id = "sweep.inertia_kg_m2", value_name = "KG_M2")
    )]
    pub inertia_kg_m2: f64,
    /// Motor position bound θ_max (rad): model P's u_max (Fig. 2), the VSA's (Fig. 6) and the
    /// constrained SEA's (Fig. 5).
    #[cfg_attr(
        feature = "cli",
        arg(long = "theta-max", id = "sweep.theta_max_rad", value_name = "RAD")
    )]
    pub theta_max_rad: f64,
    /// Model S's bound on the motor speed, u_max (rad/s; Fig. 3).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "speed-u-max",
            id = "sweep.speed_u_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub speed_u_max_rad_per_sec: f64,
    /// Model A's bound on the motor acceleration, u_max (rad/s²; Fig. 4).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "accel-u-max",
            id = "sweep.accel_u_max_rad_per_sec2",
            value_name = "RAD_PER_SEC2"
        )
    )]
    pub accel_u_max_rad_per_sec2: f64,
    /// The constrained SEA's motor speed limit θ̇_max (rad/s; Fig. 5).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "theta-dot-max",
            id = "sweep.theta_dot_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub theta_dot_max_rad_per_sec: f64,
    /// The constrained SEA's motor acceleration limit θ̈_max (rad/s²; Fig. 5).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "theta-ddot-max",
            id = "sweep.theta_ddot_max_rad_per_sec2",
            value_name = "RAD_PER_SEC2"
        )
    )]
    pub theta_ddot_max_rad_per_sec2: f64,
    /// The iso-terminal times of Fig. 5 (s), e.g. `1,1.5,1.9,2.5,3`.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "iso-times",
            id = "sweep.iso_times_secs",
            value_name = "SECS",
            value_delimiter = ','
        )
    )]
    pub iso_times_secs: Vec<f64>,
    /// Points over [omega_min, omega_max] of each Fig. 5 curve (each a constrained plan search,
    /// 1-30 ms in release).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "constrained-omega-samples",
            id = "sweep.constrained_omega_samples",
            value_name = "N"
        )
    )]
    pub constrained_omega_samples: usize,
    /// The VSA's lowest stiffness k_min (N m/rad; Fig. 6: ω_min = 1 rad/s with m = 1).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-min",
            id = "sweep.k_min_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_min_nm_per_rad: f64,
    /// The VSA's highest stiffness k_max (N m/rad; Fig. 6: ω_max = 2.5 rad/s with m = 1), also
    /// the stiffness of Fig. 6's SEA.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "k-max",
            id = "sweep.k_max_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub k_max_nm_per_rad: f64,
    /// Points over [t_min, t_max] of Fig. 6's search with θ and k free (each 0.2-0.7 s in
    /// release); 0 skips it.
    #[cfg_attr(
        feature = "cli",
        arg(long = "free-t-samples", id = "sweep.free_t_samples", value_name = "N")
    )]
    pub free_t_samples: usize,
}

impl Default for SweepConfig {
    fn default() -> Self {
        let limits = MotorLimits::default();
        Self {
            t_min_secs: 0.1,
            t_max_secs: 5.0,
            t_samples: 100,
            omega_min_rad_per_sec: 0.5,
            omega_max_rad_per_sec: 10.0,
            omega_samples: 100,
            inertia_kg_m2: 1.0,
            theta_max_rad: core::f64::consts::PI,
            speed_u_max_rad_per_sec: sea::DEFAULT_SPEED_U_MAX_RAD_PER_SEC,
            accel_u_max_rad_per_sec2: sea::DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2,
            theta_dot_max_rad_per_sec: limits.theta_dot_max_rad_per_sec,
            theta_ddot_max_rad_per_sec2: limits.theta_ddot_max_rad_per_sec2,
            iso_times_secs: vec![1.0, 1.5, 1.9, 2.5, 3.0],
            constrained_omega_samples: 60,
            k_min_nm_per_rad: 1.0,
            k_max_nm_per_rad: 6.25,
            free_t_samples: 12,
        }
    }
}

fn positive(key: &str, x: f64) -> Result<f64, Invalid> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(Invalid::new(
            key,
            x,
            "is out of range: must be a finite number > 0",
        ))
    }
}

fn samples(key: &str, n: usize, min: usize, max: usize) -> Result<(), Invalid> {
    if (min..=max).contains(&n) {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            n,
            format!("is out of range: must be in [{min}, {max}]"),
        ))
    }
}

/// `[lo, hi]` with `0 < lo < hi ≤ cap`, `lo` checked first.
fn range(lo_key: &str, lo: f64, hi_key: &str, hi: f64, cap: f64) -> Result<(), Invalid> {
    positive(lo_key, lo)?;
    positive(hi_key, hi)?;
    if hi > cap {
        return Err(Invalid::new(
            hi_key,
            hi,
            format!("is out of range: must be ≤ {cap}"),
        ));
    }
    if lo >= hi {
        return Err(Invalid::new(
            lo_key,
            lo,
            format!("is out of range: must be < {hi_key} = {hi}"),
        ));
    }
    Ok(())
}

impl SweepConfig {
    /// Every value in range; the error names the key (`sweep.t_min_secs`), the value and what
    /// is allowed: times and frequencies finite and `> 0` with `min < max` (`T ≤ 100 s`,
    /// `ω ≤ 200 rad/s`), grid sizes in `[2, 2000]` (Fig. 5: `[2, 400]`; the free searches:
    /// 0 or `[2, 200]`), 1 to 20 iso-times in `(0, 20]` s, inertia, bounds and limits `> 0`,
    /// `k_min < k_max`.
    pub fn validate(&self) -> Result<(), Invalid> {
        range(
            "sweep.t_min_secs",
            self.t_min_secs,
            "sweep.t_max_secs",
            self.t_max_secs,
            MAX_TERMINAL_TIME_SECS,
        )?;
        samples("sweep.t_samples", self.t_samples, 2, MAX_GRID_SAMPLES)?;
        range(
            "sweep.omega_min_rad_per_sec",
            self.omega_min_rad_per_sec,
            "sweep.omega_max_rad_per_sec",
            self.omega_max_rad_per_sec,
            MAX_OMEGA_RAD_PER_SEC,
        )?;
        samples(
            "sweep.omega_samples",
            self.omega_samples,
            2,
            MAX_GRID_SAMPLES,
        )?;
        positive("sweep.inertia_kg_m2", self.inertia_kg_m2)?;
        positive("sweep.theta_max_rad", self.theta_max_rad)?;
        positive(
            "sweep.speed_u_max_rad_per_sec",
            self.speed_u_max_rad_per_sec,
        )?;
        positive(
            "sweep.accel_u_max_rad_per_sec2",
            self.accel_u_max_rad_per_sec2,
        )?;
        positive(
            "sweep.theta_dot_max_rad_per_sec",
            self.theta_dot_max_rad_per_sec,
        )?;
        positive(
            "sweep.theta_ddot_max_rad_per_sec2",
            self.theta_ddot_max_rad_per_sec2,
        )?;
        let n = self.iso_times_secs.len();
        if n == 0 || n > MAX_ISO_TIMES {
            return Err(Invalid::new(
                "sweep.iso_times_secs",
                format!("{:?}", self.iso_times_secs),
                format!("must hold 1 to {MAX_ISO_TIMES} times"),
            ));
        }
        for &t in &self.iso_times_secs {
            if !(t.is_finite() && t > 0.0 && t <= MAX_ISO_TIME_SECS) {
                return Err(Invalid::new(
                    "sweep.iso_times_secs",
                    t,
                    format!("is out of range: every time must be in (0, {MAX_ISO_TIME_SECS}] s"),
                ));
            }
        }
        samples(
            "sweep.constrained_omega_samples",
            self.constrained_omega_samples,
            2,
            MAX_CONSTRAINED_OMEGA_SAMPLES,
        )?;
        positive("sweep.k_min_nm_per_rad", self.k_min_nm_per_rad)?;
        positive("sweep.k_max_nm_per_rad", self.k_max_nm_per_rad)?;
        if self.k_min_nm_per_rad >= self.k_max_nm_per_rad {
            return Err(Invalid::new(
                "sweep.k_min_nm_per_rad",
                self.k_min_nm_per_rad,
                format!(
                    "is out of range: must be < sweep.k_max_nm_per_rad = {}",
                    self.k_max_nm_per_rad
                ),
            ));
        }
        if self.free_t_samples != 0 {
            samples(
                "sweep.free_t_samples",
                self.free_t_samples,
                2,
                MAX_FREE_T_SAMPLES,
            )?;
        }
        Ok(())
    }

    /// The constrained SEA's motor limits (Fig. 5): `θ_max` shared with models P and the VSA.
    pub fn motor_limits(&self) -> MotorLimits {
        MotorLimits {
            theta_max_rad: self.theta_max_rad,
            theta_dot_max_rad_per_sec: self.theta_dot_max_rad_per_sec,
            theta_ddot_max_rad_per_sec2: self.theta_ddot_max_rad_per_sec2,
        }
    }

    /// The input bound `u_max` of a SEA model (P: `θ_max`, S: the speed bound, A: the
    /// acceleration bound), in the unit of [`SeaModel::u_max_unit`].
    pub fn u_max(&self, model: SeaModel) -> f64 {
        match model {
            SeaModel::Position => self.theta_max_rad,
            SeaModel::Speed => self.speed_u_max_rad_per_sec,
            SeaModel::Acceleration => self.accel_u_max_rad_per_sec2,
        }
    }

    /// The VSA problem of Fig. 6 at terminal time `t_secs`.
    pub fn vsa_params(&self, t_secs: f64) -> VsaKickParams {
        VsaKickParams {
            inertia_kg_m2: self.inertia_kg_m2,
            theta_max_rad: self.theta_max_rad,
            k_min_nm_per_rad: self.k_min_nm_per_rad,
            k_max_nm_per_rad: self.k_max_nm_per_rad,
            terminal_time_secs: t_secs,
        }
    }

    /// The `T` grid of Figs. 2-4 and 6 (s), `t_samples` points from `t_min` to `t_max`.
    pub fn terminal_times_secs(&self) -> Vec<f64> {
        linspace(self.t_min_secs, self.t_max_secs, self.t_samples)
    }

    /// The `ω` grid of Figs. 2-4 (rad/s).
    pub fn omegas_rad_per_sec(&self) -> Vec<f64> {
        linspace(
            self.omega_min_rad_per_sec,
            self.omega_max_rad_per_sec,
            self.omega_samples,
        )
    }

    /// The `ω` grid of Fig. 5 (rad/s).
    pub fn constrained_omegas_rad_per_sec(&self) -> Vec<f64> {
        linspace(
            self.omega_min_rad_per_sec,
            self.omega_max_rad_per_sec,
            self.constrained_omega_samples,
        )
    }

    /// The `T` grid of Fig. 6's free searches (s; empty when `free_t_samples` is 0).
    pub fn free_terminal_times_secs(&self) -> Vec<f64> {
        linspace(self.t_min_secs, self.t_max_secs, self.free_t_samples)
    }

    /// The number of data rows [`write_csv`] writes for this configuration (the header not
    /// counted): `3·n_T·n_ω` grid cells and `3·n_ω` contour points (Figs. 2-4), `n_iso·n_ω5`
    /// curve points and `n_iso` optima (Fig. 5), `2·n_T` and `n_free` points (Fig. 6).
    pub fn csv_rows(&self) -> usize {
        let n_iso = self.iso_times_secs.len();
        3 * self.t_samples * self.omega_samples
            + 3 * self.omega_samples
            + n_iso * self.constrained_omega_samples
            + n_iso
            + 2 * self.t_samples
            + self.free_t_samples
    }
}

/// `n` evenly spaced points from `lo` to `hi`, both included (`n = 1`: `lo`).
fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => (0..n)
            .map(|i| {
                if i == n - 1 {
                    hi
                } else {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                }
            })
            .collect(),
    }
}

/// Why a sweep failed.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A configuration value out of range (nothing was computed).
    #[error(transparent)]
    Config(#[from] Invalid),
    /// A planner failed in a way the sweep does not map to an empty cell (a bug or an
    /// unforeseen parameter combination), with where.
    #[error("{figure} at {at}: {source}")]
    Plan {
        /// The figure (`fig2` … `fig6`).
        figure: &'static str,
        /// Where, e.g. `T = 1 s, ω = 2 rad/s`.
        at: String,
        /// The planner's error.
        source: KickError,
    },
    /// Reading or writing a file.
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

/// A SEA model's short name in the CSV and the report: `sea_p`, `sea_s`, `sea_a`.
pub fn model_name(model: SeaModel) -> &'static str {
    match model {
        SeaModel::Position => "sea_p",
        SeaModel::Speed => "sea_s",
        SeaModel::Acceleration => "sea_a",
    }
}

/// The paper figure of a SEA model's grid: `fig2` (P), `fig3` (S), `fig4` (A).
pub fn model_figure(model: SeaModel) -> &'static str {
    match model {
        SeaModel::Position => "fig2",
        SeaModel::Speed => "fig3",
        SeaModel::Acceleration => "fig4",
    }
}

/// The three SEA models in the order of Figs. 2, 3, 4.
pub const SEA_MODELS: [SeaModel; 3] = [SeaModel::Position, SeaModel::Speed, SeaModel::Acceleration];

/// A free-time optimum: the best terminal time and its speed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FreeTimePoint {
    /// `T*` (s).
    pub terminal_time_secs: f64,
    /// `q̇(T*)` (rad/s).
    pub final_speed_rad_per_sec: f64,
}

/// One SEA model's `(T, ω)` grid (Fig. 2, 3 or 4).
#[derive(Clone, Debug, PartialEq)]
pub struct SeaGrid {
    /// The model.
    pub model: SeaModel,
    /// Its input bound (unit of [`SeaModel::u_max_unit`]).
    pub u_max: f64,
    /// `q̇(T)` of [`sea::plan`] (rad/s), row-major by `T`: index `i_t · n_ω + i_ω`; `None`
    /// where there is no switching time in `(0, T)`.
    pub final_speed_rad_per_sec: Vec<Option<f64>>,
    /// For each `ω` of the grid, the free-time optimum over `T`
    /// ([`optimal::free_time_optimum`]; the paper's upper bound contour), `None` where there
    /// is no interior optimum (always for model P).
    pub upper_bound: Vec<Option<FreeTimePoint>>,
}

/// One iso-terminal-time curve of Fig. 5.
#[derive(Clone, Debug, PartialEq)]
pub struct IsoTimeCurve {
    /// `T` (s).
    pub terminal_time_secs: f64,
    /// `q̇(T)` of [`constrained::plan_one_reversal`] at each `ω` of
    /// [`SweepData::constrained_omegas_rad_per_sec`] (rad/s), `None` where no motion of the
    /// class reaches `q(T) = 0` with `q̇(T) > 0`.
    pub final_speed_rad_per_sec: Vec<Option<f64>>,
    /// The optimal constant stiffness ([`constrained::optimal_constant_stiffness`] over the
    /// sweep's `ω` range), if any plan was feasible.
    pub optimum: Option<OmegaOptimum>,
}

/// An optimal constant stiffness.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OmegaOptimum {
    /// `ω*` (rad/s).
    pub omega_rad_per_sec: f64,
    /// `q̇(T)` at `ω*` (rad/s).
    pub final_speed_rad_per_sec: f64,
}

/// Fig. 6: the VSA against the SEA at `k_max`, over `T`.
#[derive(Clone, Debug, PartialEq)]
pub struct VsaCurves {
    /// `T_t = π√(m/k_max)` (s): Theorem 1's switch from the stiff SEA to `{S₂; S₁,₂}`.
    pub transition_time_secs: f64,
    /// `ω_max = √(k_max/m)` (rad/s), the SEA's frequency.
    pub omega_max_rad_per_sec: f64,
    /// Theorem 1's speed ([`vsa::plan`]) at each `T` of [`SweepData::terminal_times_secs`]
    /// (rad/s), `None` where it reports no soft phase.
    pub theorem_1_rad_per_sec: Vec<Option<f64>>,
    /// The SEA at `k = k_max` ([`sea::plan`] model P, `θ_max`) at each `T` (rad/s).
    pub sea_k_max_rad_per_sec: Vec<Option<f64>>,
    /// The `T` grid of the free searches (s).
    pub free_terminal_times_secs: Vec<f64>,
    /// The best policy found with `θ(t)` and `k(t)` free ([`check::search`],
    /// [`Relaxation::Free`]) at each free `T` (rad/s).
    pub free_rad_per_sec: Vec<Option<f64>>,
}

/// Everything [`compute`] found: the data of Figs. 2-6.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepData {
    /// The configuration it was computed for.
    pub config: SweepConfig,
    /// The `T` grid of Figs. 2-4 and 6 (s).
    pub terminal_times_secs: Vec<f64>,
    /// The `ω` grid of Figs. 2-4 (rad/s).
    pub omegas_rad_per_sec: Vec<f64>,
    /// Figs. 2, 3, 4: models P, S, A.
    pub sea: [SeaGrid; 3],
    /// The `ω` grid of Fig. 5 (rad/s).
    pub constrained_omegas_rad_per_sec: Vec<f64>,
    /// Fig. 5: one curve per iso-terminal time.
    pub constrained: Vec<IsoTimeCurve>,
    /// Fig. 6.
    pub vsa: VsaCurves,
    /// Time spent computing (s).
    pub compute_secs: f64,
    /// Time spent per part (s).
    pub timings: SweepTimings,
}

/// Where [`compute`]'s time went (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SweepTimings {
    /// Figs. 2-4: the `(T, ω)` grids and their contours.
    pub sea_grid_secs: f64,
    /// Fig. 5: the constrained curves and optima.
    pub constrained_secs: f64,
    /// Fig. 6: Theorem 1 and the SEA at `k_max`.
    pub vsa_secs: f64,
    /// Fig. 6: the free searches.
    pub free_search_secs: f64,
}

impl SeaGrid {
    /// The speed at grid indices `(i_t, i_ω)`; `None` outside the grid or without a plan.
    pub fn at(&self, i_t: usize, i_omega: usize, n_omega: usize) -> Option<f64> {
        if i_omega >= n_omega {
            return None;
        }
        self.final_speed_rad_per_sec
            .get(i_t * n_omega + i_omega)
            .copied()
            .flatten()
    }
}

impl SweepData {
    /// The grid of a SEA model (Fig. 2, 3 or 4).
    pub fn sea_grid(&self, model: SeaModel) -> &SeaGrid {
        match model {
            SeaModel::Position => &self.sea[0],
            SeaModel::Speed => &self.sea[1],
            SeaModel::Acceleration => &self.sea[2],
        }
    }
}

fn check_stop(stop: &AtomicBool) -> Result<(), SweepError> {
    if stop.load(Ordering::Relaxed) {
        Err(SweepError::Interrupted)
    } else {
        Ok(())
    }
}

/// A SEA plan's speed, `None` for [`KickError::NoSwitchingTime`]; other errors are the
/// sweep's.
fn sea_speed(params: &SeaKickParams, figure: &'static str) -> Result<Option<f64>, SweepError> {
    match sea::plan(params) {
        Ok(p) => Ok(Some(p.final_speed_rad_per_sec)),
        Err(KickError::NoSwitchingTime { .. }) => Ok(None),
        Err(source) => Err(SweepError::Plan {
            figure,
            at: format!(
                "T = {} s, k = {} N m/rad",
                params.final_time_secs, params.stiffness_nm_per_rad
            ),
            source,
        }),
    }
}

/// Computes the data of Figs. 2-6 for `cfg` (see the [module docs](self) for what each figure
/// holds and what it costs). Single-threaded.
///
/// # Errors
/// [`SweepError::Config`] from [`SweepConfig::validate`]; [`SweepError::Interrupted`] once
/// `stop` is set (read between rows and points; no partial data is returned);
/// [`SweepError::Plan`] if a planner fails other than by having no plan for a cell.
pub fn compute(cfg: &SweepConfig, stop: &AtomicBool) -> Result<SweepData, SweepError> {
    cfg.validate()?;
    let started = Instant::now();
    let m = cfg.inertia_kg_m2;
    let ts = cfg.terminal_times_secs();
    let ws = cfg.omegas_rad_per_sec();
    let n_w = ws.len();

    // Figs. 2-4: the one-switch SEA over (T, ω), k = m ω².
    let mut sea_grids = SEA_MODELS.map(|model| SeaGrid {
        model,
        u_max: cfg.u_max(model),
        final_speed_rad_per_sec: Vec::with_capacity(ts.len() * n_w),
        upper_bound: Vec::with_capacity(n_w),
    });
    for &t in &ts {
        check_stop(stop)?;
        for grid in &mut sea_grids {
            for &w in &ws {
                let params = SeaKickParams {
                    model: grid.model,
                    stiffness_nm_per_rad: m * w * w,
                    inertia_kg_m2: m,
                    final_time_secs: t,
                    u_max: grid.u_max,
                };
                let v = sea_speed(&params, model_figure(grid.model))?;
                grid.final_speed_rad_per_sec.push(v);
            }
        }
    }
    // The upper bound contour: the free-time optimum for each ω.
    check_stop(stop)?;
    for grid in &mut sea_grids {
        for &w in &ws {
            let point = match optimal::free_time_optimum(grid.model, m, m * w * w, grid.u_max) {
                Ok(o) => Some(FreeTimePoint {
                    terminal_time_secs: o.final_time_secs,
                    final_speed_rad_per_sec: o.final_speed_rad_per_sec,
                }),
                Err(KickError::NoInteriorOptimum { .. }) => None,
                Err(source) => {
                    return Err(SweepError::Plan {
                        figure: model_figure(grid.model),
                        at: format!("the free-time optimum at ω = {w} rad/s"),
                        source,
                    });
                }
            };
            grid.upper_bound.push(point);
        }
    }

    let mut timings = SweepTimings {
        sea_grid_secs: started.elapsed().as_secs_f64(),
        ..SweepTimings::default()
    };
    let lap = Instant::now();

    // Fig. 5: the constrained SEA over ω for each iso-T, and its optimum.
    let limits = cfg.motor_limits();
    let ws5 = cfg.constrained_omegas_rad_per_sec();
    let mut curves = Vec::with_capacity(cfg.iso_times_secs.len());
    for &t in &cfg.iso_times_secs {
        let mut speeds = Vec::with_capacity(ws5.len());
        for &w in &ws5 {
            check_stop(stop)?;
            let v = constrained::plan_one_reversal(&ConstrainedSeaParams::new(w, t, &limits))
                .ok()
                .map(|p| p.final_speed_rad_per_sec)
                .filter(|v| v.is_finite());
            speeds.push(v);
        }
        check_stop(stop)?;
        // The optimum: the core's scan and golden refinement between the neighbours of the
        // curve's best sample (so it is never below a sampled point, and on its lobe).
        let best = speeds
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| (i, v)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let optimum = best.and_then(|(i, _)| {
            let scan = constrained::StiffnessScan {
                omega_min_rad_per_sec: ws5[i.saturating_sub(1)],
                omega_max_rad_per_sec: ws5[(i + 1).min(ws5.len() - 1)],
                samples: CONSTRAINED_SCAN_SAMPLES,
                ..constrained::StiffnessScan::new(t, &limits)
            };
            constrained::optimal_constant_stiffness(&scan)
                .ok()
                .filter(|o| o.final_speed_rad_per_sec.is_finite())
                .map(|o| OmegaOptimum {
                    omega_rad_per_sec: o.omega_rad_per_sec,
                    final_speed_rad_per_sec: o.final_speed_rad_per_sec,
                })
        });
        curves.push(IsoTimeCurve {
            terminal_time_secs: t,
            final_speed_rad_per_sec: speeds,
            optimum,
        });
    }

    timings.constrained_secs = lap.elapsed().as_secs_f64();
    let lap = Instant::now();

    // Fig. 6: VSA (Theorem 1), the SEA at k_max, and θ, k free.
    check_stop(stop)?;
    let mut theorem = Vec::with_capacity(ts.len());
    let mut sea_k_max = Vec::with_capacity(ts.len());
    for &t in &ts {
        theorem.push(match vsa::plan(&cfg.vsa_params(t)) {
            Ok(p) => Some(p.final_speed_rad_per_sec),
            Err(KickError::NoSoftPhase { .. } | KickError::NoSwitchingTime { .. }) => None,
            Err(source) => {
                return Err(SweepError::Plan {
                    figure: "fig6",
                    at: format!("T = {t} s"),
                    source,
                });
            }
        });
        sea_k_max.push(sea_speed(
            &SeaKickParams::position(cfg.k_max_nm_per_rad, m, t, cfg.theta_max_rad),
            "fig6",
        )?);
    }
    timings.vsa_secs = lap.elapsed().as_secs_f64();
    let lap = Instant::now();
    let free_ts = cfg.free_terminal_times_secs();
    let mut free = Vec::with_capacity(free_ts.len());
    for &t in &free_ts {
        check_stop(stop)?;
        free.push(match check::search(&cfg.vsa_params(t), Relaxation::Free) {
            Ok(p) => Some(p.final_speed_rad_per_sec).filter(|v| v.is_finite()),
            Err(
                KickError::NoSoftPhase { .. }
                | KickError::NoFeasiblePolicy { .. }
                | KickError::NoSwitchingTime { .. },
            ) => None,
            Err(source) => {
                return Err(SweepError::Plan {
                    figure: "fig6",
                    at: format!("T = {t} s"),
                    source,
                });
            }
        });
    }
    timings.free_search_secs = lap.elapsed().as_secs_f64();
    let omega_max = (cfg.k_max_nm_per_rad / m).sqrt();
    Ok(SweepData {
        config: cfg.clone(),
        terminal_times_secs: ts,
        omegas_rad_per_sec: ws,
        sea: sea_grids,
        constrained_omegas_rad_per_sec: ws5,
        constrained: curves,
        vsa: VsaCurves {
            transition_time_secs: core::f64::consts::PI / omega_max,
            omega_max_rad_per_sec: omega_max,
            theorem_1_rad_per_sec: theorem,
            sea_k_max_rad_per_sec: sea_k_max,
            free_terminal_times_secs: free_ts,
            free_rad_per_sec: free,
        },
        compute_secs: started.elapsed().as_secs_f64(),
        timings,
    })
}

/// The CSV header of [`write_csv`].
pub const CSV_HEADER: &str =
    "figure,model,terminal_time_secs,omega_rad_per_sec,final_speed_rad_per_sec";

/// A CSV field: the number in shortest round-trip form, empty for `None`.
fn field(out: &mut String, x: Option<f64>) {
    if let Some(x) = x.filter(|x| x.is_finite()) {
        let _ = write!(out, "{x}");
    }
}

fn row(
    out: &mut String,
    figure: &str,
    model: &str,
    t: Option<f64>,
    w: Option<f64>,
    v: Option<f64>,
) {
    out.push_str(figure);
    out.push(',');
    out.push_str(model);
    out.push(',');
    field(out, t);
    out.push(',');
    field(out, w);
    out.push(',');
    field(out, v);
    out.push('\n');
}

/// The CSV text of [`write_csv`].
pub fn csv_text(data: &SweepData) -> String {
    let mut out = String::with_capacity(64 * data.config.csv_rows() + 100);
    out.push_str(CSV_HEADER);
    out.push('\n');
    let n_w = data.omegas_rad_per_sec.len();
    for grid in &data.sea {
        let (fig, name) = (model_figure(grid.model), model_name(grid.model));
        for (i_t, &t) in data.terminal_times_secs.iter().enumerate() {
            for (i_w, &w) in data.omegas_rad_per_sec.iter().enumerate() {
                row(
                    &mut out,
                    fig,
                    name,
                    Some(t),
                    Some(w),
                    grid.at(i_t, i_w, n_w),
                );
            }
        }
    }
    for grid in &data.sea {
        let fig = model_figure(grid.model);
        let name = format!("{}_free_time_optimum", model_name(grid.model));
        for (&w, p) in data.omegas_rad_per_sec.iter().zip(&grid.upper_bound) {
            row(
                &mut out,
                fig,
                &name,
                p.map(|p| p.terminal_time_secs),
                Some(w),
                p.map(|p| p.final_speed_rad_per_sec),
            );
        }
    }
    for c in &data.constrained {
        for (&w, &v) in data
            .constrained_omegas_rad_per_sec
            .iter()
            .zip(&c.final_speed_rad_per_sec)
        {
            row(
                &mut out,
                "fig5",
                "constrained_sea_a",
                Some(c.terminal_time_secs),
                Some(w),
                v,
            );
        }
    }
    for c in &data.constrained {
        row(
            &mut out,
            "fig5",
            "constrained_sea_a_optimum",
            Some(c.terminal_time_secs),
            c.optimum.map(|o| o.omega_rad_per_sec),
            c.optimum.map(|o| o.final_speed_rad_per_sec),
        );
    }
    let v = &data.vsa;
    for (&t, &s) in data
        .terminal_times_secs
        .iter()
        .zip(&v.theorem_1_rad_per_sec)
    {
        row(&mut out, "fig6", "vsa_theorem_1", Some(t), None, s);
    }
    for (&t, &s) in data
        .terminal_times_secs
        .iter()
        .zip(&v.sea_k_max_rad_per_sec)
    {
        row(
            &mut out,
            "fig6",
            "sea_k_max",
            Some(t),
            Some(v.omega_max_rad_per_sec),
            s,
        );
    }
    for (&t, &s) in v.free_terminal_times_secs.iter().zip(&v.free_rad_per_sec) {
        row(&mut out, "fig6", "vsa_free", Some(t), None, s);
    }
    out
}

/// Writes `data` as one long-format CSV (std only), header [`CSV_HEADER`], one row per value:
///
/// | column | meaning |
/// |---|---|
/// | `figure` | the paper figure: `fig2` … `fig6` |
/// | `model` | `sea_p`, `sea_s`, `sea_a` (Figs. 2-4, the `(T, ω)` grid of [`sea::plan`]); `sea_p_free_time_optimum` etc. (the upper bound contour: `T` is the free-time optimum `T*` for that `ω`); `constrained_sea_a` (Fig. 5, one row per iso-T and `ω`); `constrained_sea_a_optimum` (Fig. 5, `ω` is the optimal `ω*` for that `T`); `vsa_theorem_1`, `sea_k_max`, `vsa_free` (Fig. 6: Theorem 1, the SEA at `k_max`, the search with `θ`, `k` free) |
/// | `terminal_time_secs` | `T` (s) |
/// | `omega_rad_per_sec` | `ω = √(k/m)` (rad/s); for `sea_k_max` `√(k_max/m)`; empty for the VSA rows (`k` varies) |
/// | `final_speed_rad_per_sec` | `q̇(T)` at `q(T) = 0` (rad/s) |
///
/// A field is empty where there is no plan (no switching time, no interior optimum, no
/// feasible motion); never `NaN`. Numbers are in shortest round-trip form. The row count is
/// [`SweepConfig::csv_rows`].
pub fn write_csv(data: &SweepData, path: &Path) -> Result<(), SweepError> {
    let io = |source| SweepError::Io {
        path: path.to_owned(),
        source,
    };
    let mut f = std::fs::File::create(path).map_err(io)?;
    f.write_all(csv_text(data).as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)
}

/// The fastest point of one series.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Peak {
    /// The paper figure (`fig2` … `fig6`).
    pub figure: String,
    /// The series, as in the CSV's `model` column (Fig. 5: `constrained_sea_a_t<T>`).
    pub model: String,
    /// `T` at the peak (s).
    pub terminal_time_secs: f64,
    /// `ω` at the peak (rad/s); `None` for the VSA.
    pub omega_rad_per_sec: Option<f64>,
    /// The speed there (rad/s).
    pub final_speed_rad_per_sec: f64,
}

/// What a sweep found, for the CLI to print or serialize as JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepReport {
    /// The fastest point of every series: each SEA model's grid, each Fig. 5 curve (its
    /// optimal constant stiffness), and Fig. 6's Theorem 1, SEA at `k_max` and free search.
    pub peaks: Vec<Peak>,
    /// Grid cells without a plan, per SEA model (`sea_p`, `sea_s`, `sea_a`).
    pub cells_without_plan: BTreeMap<String, usize>,
    /// Fig. 6: the largest `q̇_VSA − q̇_SEA` over `T` (Theorem 1 against the SEA at `k_max`).
    pub vsa_gain_over_sea: Option<VsaGain>,
    /// Fig. 6: `T_t = π√(m/k_max)` (s).
    pub transition_time_secs: f64,
    /// Rows of the CSV (header not counted).
    pub csv_rows: usize,
    /// The CSV written, if any.
    pub csv_path: Option<PathBuf>,
    /// The PNG written, if any.
    pub png_path: Option<PathBuf>,
    /// Time spent computing (s).
    pub compute_secs: f64,
    /// Where the time went.
    pub timings: SweepTimings,
}

/// The VSA's largest gain over the SEA at `k_max` (Fig. 6).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VsaGain {
    /// Where (s).
    pub terminal_time_secs: f64,
    /// `q̇_VSA − q̇_SEA` there (rad/s).
    pub gain_rad_per_sec: f64,
}

fn peak_of(
    figure: &str,
    model: &str,
    points: impl Iterator<Item = (f64, Option<f64>, Option<f64>)>,
) -> Option<Peak> {
    let mut best: Option<Peak> = None;
    for (t, w, v) in points {
        if let Some(v) = v.filter(|v| v.is_finite())
            && best.as_ref().is_none_or(|b| v > b.final_speed_rad_per_sec)
        {
            best = Some(Peak {
                figure: figure.to_owned(),
                model: model.to_owned(),
                terminal_time_secs: t,
                omega_rad_per_sec: w,
                final_speed_rad_per_sec: v,
            });
        }
    }
    best
}

/// The report of `data` (no paths).
pub fn summarize(data: &SweepData) -> SweepReport {
    let n_w = data.omegas_rad_per_sec.len();
    let ts = &data.terminal_times_secs;
    let ws = &data.omegas_rad_per_sec;
    let mut peaks = Vec::new();
    let mut cells_without_plan = BTreeMap::new();
    for grid in &data.sea {
        let cells = ts.iter().enumerate().flat_map(|(i_t, &t)| {
            ws.iter()
                .enumerate()
                .map(move |(i_w, &w)| (t, Some(w), grid.at(i_t, i_w, n_w)))
        });
        peaks.extend(peak_of(
            model_figure(grid.model),
            model_name(grid.model),
            cells,
        ));
        let empty = grid
            .final_speed_rad_per_sec
            .iter()
            .filter(|v| v.is_none())
            .count();
        cells_without_plan.insert(model_name(grid.model).to_owned(), empty);
    }
    for c in &data.constrained {
        if let Some(o) = c.optimum {
            peaks.push(Peak {
                figure: "fig5".into(),
                model: format!("constrained_sea_a_t{}", c.terminal_time_secs),
                terminal_time_secs: c.terminal_time_secs,
                omega_rad_per_sec: Some(o.omega_rad_per_sec),
                final_speed_rad_per_sec: o.final_speed_rad_per_sec,
            });
        }
    }
    let v = &data.vsa;
    peaks.extend(peak_of(
        "fig6",
        "vsa_theorem_1",
        ts.iter()
            .zip(&v.theorem_1_rad_per_sec)
            .map(|(&t, &s)| (t, None, s)),
    ));
    peaks.extend(peak_of(
        "fig6",
        "sea_k_max",
        ts.iter()
            .zip(&v.sea_k_max_rad_per_sec)
            .map(|(&t, &s)| (t, Some(v.omega_max_rad_per_sec), s)),
    ));
    peaks.extend(peak_of(
        "fig6",
        "vsa_free",
        v.free_terminal_times_secs
            .iter()
            .zip(&v.free_rad_per_sec)
            .map(|(&t, &s)| (t, None, s)),
    ));
    let mut gain: Option<VsaGain> = None;
    for ((&t, a), b) in ts
        .iter()
        .zip(&v.theorem_1_rad_per_sec)
        .zip(&v.sea_k_max_rad_per_sec)
    {
        if let (Some(a), Some(b)) = (a, b) {
            let g = a - b;
            if gain.is_none_or(|b| g > b.gain_rad_per_sec) {
                gain = Some(VsaGain {
                    terminal_time_secs: t,
                    gain_rad_per_sec: g,
                });
            }
        }
    }
    SweepReport {
        peaks,
        cells_without_plan,
        vsa_gain_over_sea: gain,
        transition_time_secs: v.transition_time_secs,
        csv_rows: data.config.csv_rows(),
        csv_path: None,
        png_path: None,
        compute_secs: data.compute_secs,
        timings: data.timings,
    }
}

/// The whole `vsa kick sweep`: [`compute`], then [`write_csv`] to `csv_path` and
/// [`super::plot::plot_png`] to `png_path` (each skipped when `None`), and the report.
pub fn run(
    cfg: &SweepConfig,
    csv_path: Option<&Path>,
    png_path: Option<&Path>,
    stop: &AtomicBool,
) -> Result<SweepReport, SweepError> {
    let data = compute(cfg, stop)?;
    if let Some(p) = csv_path {
        write_csv(&data, p)?;
    }
    if let Some(p) = png_path {
        super::plot::plot_png(&data, p)?;
    }
    let mut report = summarize(&data);
    report.csv_path = csv_path.map(Path::to_owned);
    report.png_path = png_path.map(Path::to_owned);
    Ok(report)
}
