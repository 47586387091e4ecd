//! `vsa energy`'s configuration: [`EnergyConfig`] (the TOML file and, with the `cli` feature,
//! the flags); [`EnergyConfig::resolve`] checks it, fills in the model's defaults and loads the
//! trajectory (a sinusoid per joint, or a CSV of one sampled cycle fitted by a Fourier series).
//!
//! # The trajectory
//! Either `q_j(t) = B_j + A_j sin(ω t + φ_j)` (`offset_rad`, `amplitude_rad`,
//! `omega_rad_per_sec`, `phase_rad`; D3.2.2 §3.4.1 writes `B + A sin ωt`, Table 2 `A cos ωt + B`,
//! i.e. `φ = π/2`), or `trajectory_csv`: a file with a header line, the first column
//! `time_secs`, then one column per joint in rad, holding **one cycle** sampled uniformly
//! (`t_i = t_0 + i Δt`; the period is `n Δt`, so the last row is not the first one repeated; a
//! last row equal to the first at `t_0 + (n − 1)Δt` is taken as the cycle's closing sample and
//! dropped). Each column is fitted by the Fourier series of `csv_harmonics` harmonics that the
//! samples determine (the discrete Fourier coefficients, i.e. the least-squares fit on the
//! uniform grid), and the cycle is that series: analytic derivatives, as for a sinusoid. A column
//! the series cannot follow (an RMS residual above [`MAX_FIT_RESIDUAL_FRACTION`] of its range:
//! a cycle that does not close, or content beyond the harmonics kept) is refused.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use vsa_core::control::energy::trajectory::{FourierSeries, MAX_HARMONICS};
use vsa_core::error::{non_negative, positive};

use crate::config::Invalid;
use crate::config::device::DeviceConfig;
use crate::experiments::catalog::{ExperimentKind, header};

/// The actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ActuationKind {
    /// A series spring between motor and link (eq. (27)-(28)).
    Sea,
    /// A spring in parallel with the motor, relaxed at a pre-load `q_e` (eq. (26)).
    Pea,
}

/// The index minimized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum IndexKind {
    /// `J₁ = ∫(τ θ̇)² dt`, the squared power (eq. (36)).
    J1,
    /// `J₂ = ∫τ² dt`, the squared torque (eq. (37)).
    J2,
}

/// The spring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SpringKind {
    /// A linear spring of any stiffness in `[k_min, k_max]`: the optimum is `K̂` (and `q̂_e`).
    Linear,
    /// A qbmove used as the spring (eq. (87)): the optimum is a constant preset `d̂` (and, for
    /// the PEA, the equilibrium offset `q̂_e`), with the saving against the stiffest preset.
    Qbmove,
}

/// The arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// D3.2.2 §3.4.2's pick and place (Table 2): point masses 0.34 and 0.135 kg at the ends of
    /// links of 0.1 m, horizontal, `q₁ = 0.45 cos 4.5t + 1.5`, `q₂ = 1.5 cos 4.5t + 0.1`.
    TwoLink,
    /// One joint (eq. (62)-(63)): 0.135 kg at 0.1 m, gravity `mgL cos q`,
    /// `q = 0.5 sin 5t`.
    SingleJoint,
}

impl ModelKind {
    /// Joints of the model.
    pub fn joints(self) -> usize {
        match self {
            Self::TwoLink => 2,
            Self::SingleJoint => 1,
        }
    }
}

/// A CSV trajectory's fit is refused above this RMS residual, as a fraction of the column's
/// range (peak to peak).
pub const MAX_FIT_RESIDUAL_FRACTION: f64 = 0.01;

/// Fewest samples a CSV cycle may have.
pub const MIN_CSV_SAMPLES: usize = 16;

/// The whole experiment: the TOML file (every key optional) and the flags of `vsa energy`.
/// Per-joint values are lists (`--mass 0.34,0.135`), one entry per joint of the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct EnergyConfig {
    /// The arm: the two-link pick and place of Table 2 or a single joint.
    #[cfg_attr(
        feature = "cli",
        arg(long = "model", id = "model", value_enum, value_name = "MODEL")
    )]
    pub model: ModelKind,
    /// Series (sea) or parallel (pea) elastic actuation.
    #[cfg_attr(
        feature = "cli",
        arg(long = "actuation", id = "actuation", value_enum, value_name = "KIND")
    )]
    pub actuation: ActuationKind,
    /// The index minimized: j1 (squared power) or j2 (squared torque).
    #[cfg_attr(
        feature = "cli",
        arg(long = "index", id = "index", value_enum, value_name = "INDEX")
    )]
    pub index: IndexKind,
    /// A linear spring (K̂) or a qbmove (the preset d̂).
    #[cfg_attr(
        feature = "cli",
        arg(long = "spring", id = "spring", value_enum, value_name = "SPRING")
    )]
    pub spring: SpringKind,
    /// Amplitudes A_j (rad) of q_j = B_j + A_j sin(ωt + φ_j); default the model's.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "amplitude",
            id = "amplitude_rad",
            value_name = "RAD,…",
            value_delimiter = ','
        )
    )]
    pub amplitude_rad: Option<Vec<f64>>,
    /// Offsets B_j (rad); default the model's.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "offset",
            id = "offset_rad",
            value_name = "RAD,…",
            value_delimiter = ','
        )
    )]
    pub offset_rad: Option<Vec<f64>>,
    /// Phases φ_j (rad); default the model's (π/2 for Table 2's cosines).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "phase",
            id = "phase_rad",
            value_name = "RAD,…",
            value_delimiter = ','
        )
    )]
    pub phase_rad: Option<Vec<f64>>,
    /// ω (rad/s), common to the joints; default the model's.
    #[cfg_attr(
        feature = "cli",
        arg(long = "omega", id = "omega_rad_per_sec", value_name = "RAD_PER_SEC")
    )]
    pub omega_rad_per_sec: Option<f64>,
    /// One sampled cycle instead of the sinusoids: a CSV with a header, `time_secs` then one
    /// column per joint (rad), uniformly spaced.
    #[cfg_attr(
        feature = "cli",
        arg(long = "trajectory-csv", id = "trajectory_csv", value_name = "PATH")
    )]
    pub trajectory_csv: Option<PathBuf>,
    /// Harmonics of the Fourier series fitted to the CSV cycle (1-16).
    #[cfg_attr(
        feature = "cli",
        arg(long = "csv-harmonics", id = "csv_harmonics", value_name = "H")
    )]
    pub csv_harmonics: usize,
    /// Masses at the link ends (kg); default the model's.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "mass",
            id = "mass_kg",
            value_name = "KG,…",
            value_delimiter = ','
        )
    )]
    pub mass_kg: Option<Vec<f64>>,
    /// Link lengths (m); default the model's.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "length",
            id = "length_m",
            value_name = "M,…",
            value_delimiter = ','
        )
    )]
    pub length_m: Option<Vec<f64>>,
    /// Motor rotor inertias J_m (kg m²); default 1e-5 each.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "motor-inertia",
            id = "motor_inertia_kg_m2",
            value_name = "KG_M2,…",
            value_delimiter = ','
        )
    )]
    pub motor_inertia_kg_m2: Option<Vec<f64>>,
    /// Viscous joint damping (N m s/rad); default 0 each.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "damping",
            id = "damping_nm_s_per_rad",
            value_name = "NMS_PER_RAD,…",
            value_delimiter = ','
        )
    )]
    pub damping_nm_s_per_rad: Option<Vec<f64>>,
    /// Gravity in the arm's plane (m/s²); default the model's (0 two-link, 9.81 single joint).
    #[cfg_attr(
        feature = "cli",
        arg(long = "gravity", id = "gravity_m_per_s2", value_name = "M_PER_S2")
    )]
    pub gravity_m_per_s2: Option<f64>,
    /// The smallest admissible stiffness K_min (N m/rad), > 0 (linear spring).
    #[cfg_attr(
        feature = "cli",
        arg(long = "k-min", id = "k_min_nm_per_rad", value_name = "NM_PER_RAD")
    )]
    pub k_min_nm_per_rad: f64,
    /// The largest admissible stiffness K_max (N m/rad) (linear spring).
    #[cfg_attr(
        feature = "cli",
        arg(long = "k-max", id = "k_max_nm_per_rad", value_name = "NM_PER_RAD")
    )]
    pub k_max_nm_per_rad: f64,
    /// The motors' torque limit (N m): a cycle needing more, rigid or with the optimal
    /// spring, is refused.
    #[cfg_attr(
        feature = "cli",
        arg(long = "torque-limit", id = "torque_limit_nm", value_name = "NM")
    )]
    pub torque_limit_nm: f64,
    /// Cycles simulated (the last is measured).
    #[cfg_attr(feature = "cli", arg(long = "cycles", id = "cycles", value_name = "N"))]
    pub cycles: u32,
    /// RK4 steps per simulated cycle.
    #[cfg_attr(
        feature = "cli",
        arg(long = "steps-per-cycle", id = "steps_per_cycle", value_name = "N")
    )]
    pub steps_per_cycle: u32,
    /// Output MCAP file; default energy.mcap.
    #[cfg_attr(feature = "cli", arg(long = "out", id = "out", value_name = "PATH"))]
    pub out: Option<PathBuf>,
    /// Where to run (the `[device]` table): only `sim`; the other kinds are refused with the
    /// reason (docs/experiments.md).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub device: DeviceConfig,
}

impl Default for EnergyConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::TwoLink,
            actuation: ActuationKind::Sea,
            index: IndexKind::J1,
            spring: SpringKind::Linear,
            amplitude_rad: None,
            offset_rad: None,
            phase_rad: None,
            omega_rad_per_sec: None,
            trajectory_csv: None,
            csv_harmonics: 8,
            mass_kg: None,
            length_m: None,
            motor_inertia_kg_m2: None,
            damping_nm_s_per_rad: None,
            gravity_m_per_s2: None,
            k_min_nm_per_rad: 1e-3,
            k_max_nm_per_rad: 100.0,
            torque_limit_nm: 5.0,
            cycles: 3,
            steps_per_cycle: 8000,
            out: None,
            device: DeviceConfig::default(),
        }
    }
}

/// The trajectory of every joint, resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectorySource {
    /// Sinusoids from the configuration.
    Sinusoid,
    /// A CSV cycle of `samples` rows fitted with RMS residuals `fit_residual_rad` per joint.
    Csv {
        /// The file.
        path: PathBuf,
        /// Rows used (after a dropped closing row).
        samples: usize,
        /// The fit's RMS residual per joint (rad).
        fit_residual_rad: Vec<f64>,
    },
}

/// [`EnergyConfig`] checked, with every default filled in.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The configuration as run (what `--print-config` prints).
    pub config: EnergyConfig,
    /// Joints.
    pub joints: usize,
    /// The joints' trajectories (a sinusoid is a one-harmonic series).
    pub trajectories: Vec<FourierSeries>,
    /// Where they came from.
    pub source: TrajectorySource,
    /// Masses (kg), lengths (m), `J_m` (kg m²), damping (N m s/rad), one per joint.
    pub mass_kg: Vec<f64>,
    /// Link lengths (m).
    pub length_m: Vec<f64>,
    /// Motor inertias (kg m²).
    pub motor_inertia_kg_m2: Vec<f64>,
    /// Damping (N m s/rad).
    pub damping_nm_s_per_rad: Vec<f64>,
    /// Gravity (m/s²).
    pub gravity_m_per_s2: f64,
    /// The log.
    pub out: PathBuf,
}

impl Resolved {
    /// The configuration as an experiment file (its `experiment` key first).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(header(ExperimentKind::Energy) + &toml::to_string(&self.config)?)
    }
}

/// `values` (default `default`) with one finite entry per joint, each checked by `check`.
fn per_joint(
    key: &str,
    values: &Option<Vec<f64>>,
    default: &[f64],
    joints: usize,
    check: fn(&'static str, f64) -> Result<f64, vsa_core::ConfigError>,
) -> Result<Vec<f64>, Invalid> {
    let v = values.clone().unwrap_or_else(|| default.to_vec());
    if v.len() != joints {
        return Err(Invalid::new(
            key,
            format!("{v:?}"),
            format!("has {} entries: the model has {joints} joint(s)", v.len()),
        ));
    }
    for &x in &v {
        check("value", x).map_err(|e| {
            let mut i = Invalid::from(e);
            i.key = key.to_owned();
            i
        })?;
    }
    Ok(v)
}

fn finite_value(field: &'static str, x: f64) -> Result<f64, vsa_core::ConfigError> {
    vsa_core::error::finite(field, x)
}

/// A model's defaults (see [`ModelKind`]).
struct ModelDefaults {
    mass_kg: &'static [f64],
    length_m: &'static [f64],
    gravity_m_per_s2: f64,
    amplitude_rad: &'static [f64],
    offset_rad: &'static [f64],
    phase_rad: &'static [f64],
    omega: f64,
}

impl ModelDefaults {
    fn of(model: ModelKind) -> Self {
        match model {
            ModelKind::TwoLink => Self {
                mass_kg: &[0.34, 0.135],
                length_m: &[0.1, 0.1],
                gravity_m_per_s2: 0.0,
                amplitude_rad: &[0.45, 1.5],
                offset_rad: &[1.5, 0.1],
                phase_rad: &[core::f64::consts::FRAC_PI_2; 2],
                omega: 4.5,
            },
            ModelKind::SingleJoint => Self {
                mass_kg: &[0.135],
                length_m: &[0.1],
                gravity_m_per_s2: 9.81,
                amplitude_rad: &[0.5],
                offset_rad: &[0.0],
                phase_rad: &[0.0],
                omega: 5.0,
            },
        }
    }
}

impl EnergyConfig {
    /// Check everything, fill in the model's defaults and load the trajectory; errors name
    /// the key, the value and what is allowed.
    pub fn resolve(&self) -> Result<Resolved, Invalid> {
        ExperimentKind::Energy.check_device(self.device.resolve()?.kind())?;
        let joints = self.model.joints();
        let d = ModelDefaults::of(self.model);
        let (mass, length, gravity) = (d.mass_kg, d.length_m, d.gravity_m_per_s2);
        let (amp, off, phase, omega) = (d.amplitude_rad, d.offset_rad, d.phase_rad, d.omega);
        let mut config = self.clone();
        let mass_kg = per_joint("mass_kg", &self.mass_kg, mass, joints, positive)?;
        let length_m = per_joint("length_m", &self.length_m, length, joints, positive)?;
        let motor_inertia_kg_m2 = per_joint(
            "motor_inertia_kg_m2",
            &self.motor_inertia_kg_m2,
            &vec![1e-5; joints],
            joints,
            positive,
        )?;
        let damping_nm_s_per_rad = per_joint(
            "damping_nm_s_per_rad",
            &self.damping_nm_s_per_rad,
            &vec![0.0; joints],
            joints,
            non_negative,
        )?;
        let gravity_m_per_s2 = self.gravity_m_per_s2.unwrap_or(gravity);
        vsa_core::error::finite("gravity_m_per_s2", gravity_m_per_s2)?;
        positive("k_min_nm_per_rad", self.k_min_nm_per_rad)?;
        positive("k_max_nm_per_rad", self.k_max_nm_per_rad)?;
        if self.k_max_nm_per_rad <= self.k_min_nm_per_rad {
            return Err(Invalid::new(
                "k_max_nm_per_rad",
                self.k_max_nm_per_rad,
                format!(
                    "is out of range: must be > k_min_nm_per_rad = {}",
                    self.k_min_nm_per_rad
                ),
            ));
        }
        positive("torque_limit_nm", self.torque_limit_nm)?;
        if !(1..=1000).contains(&self.cycles) {
            return Err(Invalid::new(
                "cycles",
                self.cycles,
                "is out of range: must be in [1, 1000] (the last cycle is measured)",
            ));
        }
        if !(64..=1_000_000).contains(&self.steps_per_cycle) {
            return Err(Invalid::new(
                "steps_per_cycle",
                self.steps_per_cycle,
                "is out of range: must be in [64, 1000000]",
            ));
        }
        let (trajectories, source) = match &self.trajectory_csv {
            Some(path) => {
                for (key, given) in [
                    ("amplitude_rad", self.amplitude_rad.is_some()),
                    ("offset_rad", self.offset_rad.is_some()),
                    ("phase_rad", self.phase_rad.is_some()),
                    ("omega_rad_per_sec", self.omega_rad_per_sec.is_some()),
                ] {
                    if given {
                        return Err(Invalid::new(
                            key,
                            "",
                            "cannot be given with trajectory_csv: the CSV is the trajectory",
                        ));
                    }
                }
                if !(1..=MAX_HARMONICS).contains(&self.csv_harmonics) {
                    return Err(Invalid::new(
                        "csv_harmonics",
                        self.csv_harmonics,
                        format!("is out of range: must be in [1, {MAX_HARMONICS}]"),
                    ));
                }
                let (t, samples, res) = csv_trajectories(path, joints, self.csv_harmonics)?;
                (
                    t,
                    TrajectorySource::Csv {
                        path: path.clone(),
                        samples,
                        fit_residual_rad: res,
                    },
                )
            }
            None => {
                let a = per_joint(
                    "amplitude_rad",
                    &self.amplitude_rad,
                    amp,
                    joints,
                    finite_value,
                )?;
                let b = per_joint("offset_rad", &self.offset_rad, off, joints, finite_value)?;
                let p = per_joint("phase_rad", &self.phase_rad, phase, joints, finite_value)?;
                let w = positive("omega_rad_per_sec", self.omega_rad_per_sec.unwrap_or(omega))?;
                if a.iter().all(|a| *a == 0.0) {
                    return Err(Invalid::new(
                        "amplitude_rad",
                        format!("{a:?}"),
                        "is all zero: a joint at rest has no cycle to optimize for",
                    ));
                }
                config.amplitude_rad = Some(a.clone());
                config.offset_rad = Some(b.clone());
                config.phase_rad = Some(p.clone());
                config.omega_rad_per_sec = Some(w);
                let period = core::f64::consts::TAU / w;
                // B + A sin(ωt + φ) = B + A sin φ cos ωt + A cos φ sin ωt.
                let t = (0..joints)
                    .map(|j| {
                        FourierSeries::new(period, b[j], &[a[j] * p[j].sin()], &[a[j] * p[j].cos()])
                            .map_err(|e| Invalid::new("trajectory", "", e.to_string()))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                (t, TrajectorySource::Sinusoid)
            }
        };
        config.mass_kg = Some(mass_kg.clone());
        config.length_m = Some(length_m.clone());
        config.motor_inertia_kg_m2 = Some(motor_inertia_kg_m2.clone());
        config.damping_nm_s_per_rad = Some(damping_nm_s_per_rad.clone());
        config.gravity_m_per_s2 = Some(gravity_m_per_s2);
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("energy.mcap"));
        config.out = Some(out.clone());
        Ok(Resolved {
            config,
            joints,
            trajectories,
            source,
            mass_kg,
            length_m,
            motor_inertia_kg_m2,
            damping_nm_s_per_rad,
            gravity_m_per_s2,
            out,
        })
    }
}

/// Read a CSV cycle (see the [module docs](self)): the series per joint, the rows used and
/// the fits' RMS residuals.
pub fn csv_trajectories(
    path: &Path,
    joints: usize,
    harmonics: usize,
) -> Result<(Vec<FourierSeries>, usize, Vec<f64>), Invalid> {
    let key = "trajectory_csv";
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Invalid::new(key, &shown, format!("cannot be read: {e}")))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines
        .next()
        .ok_or_else(|| Invalid::new(key, &shown, "is empty: a header line is needed"))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.first() != Some(&"time_secs") || names.len() != joints + 1 {
        return Err(Invalid::new(
            key,
            &shown,
            format!(
                "has the header `{header}`: expected `time_secs` then {joints} joint column(s) (rad)"
            ),
        ));
    }
    let mut t = Vec::new();
    let mut q: Vec<Vec<f64>> = vec![Vec::new(); joints];
    for (line_no, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != joints + 1 {
            return Err(Invalid::new(
                key,
                &shown,
                format!(
                    "line {}: {} values, expected {}",
                    line_no + 1,
                    cells.len(),
                    joints + 1
                ),
            ));
        }
        let mut row = Vec::with_capacity(joints + 1);
        for c in &cells {
            let v: f64 = c.parse().map_err(|_| {
                Invalid::new(
                    key,
                    &shown,
                    format!("line {}: `{c}` is not a number", line_no + 1),
                )
            })?;
            if !v.is_finite() {
                return Err(Invalid::new(
                    key,
                    &shown,
                    format!("line {}: `{c}` is not finite", line_no + 1),
                ));
            }
            row.push(v);
        }
        t.push(row[0]);
        for j in 0..joints {
            q[j].push(row[j + 1]);
        }
    }
    let mut n = t.len();
    if n < 2 {
        return Err(Invalid::new(
            key,
            &shown,
            format!("has {n} samples: at least {MIN_CSV_SAMPLES} are needed for one cycle"),
        ));
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return Err(Invalid::new(
            key,
            &shown,
            "has times that do not increase: time_secs must be uniformly spaced, increasing",
        ));
    }
    for (i, &ti) in t.iter().enumerate() {
        let expected = t[0] + i as f64 * dt;
        if (ti - expected).abs() > 1e-3 * dt {
            return Err(Invalid::new(
                key,
                &shown,
                format!(
                    "is not uniformly sampled: time_secs = {ti} at row {}, expected {expected} (Δt = {dt} s)",
                    i + 1
                ),
            ));
        }
    }
    // A closing row repeating the first one is dropped.
    let scale = q
        .iter()
        .flatten()
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(1.0);
    if (0..joints).all(|j| (q[j][n - 1] - q[j][0]).abs() <= 1e-9 * scale) {
        n -= 1;
        t.truncate(n);
        for c in &mut q {
            c.truncate(n);
        }
    }
    if n < MIN_CSV_SAMPLES {
        return Err(Invalid::new(
            key,
            &shown,
            format!("has {n} samples: at least {MIN_CSV_SAMPLES} are needed for one cycle"),
        ));
    }
    if 2 * harmonics >= n {
        return Err(Invalid::new(
            "csv_harmonics",
            harmonics,
            format!(
                "is out of range: {n} samples determine fewer than {} harmonics",
                n / 2
            ),
        ));
    }
    let period = n as f64 * dt;
    let omega = core::f64::consts::TAU / period;
    let mut series = Vec::with_capacity(joints);
    let mut residuals = Vec::with_capacity(joints);
    for (j, col) in q.iter().enumerate() {
        let mean = col.iter().sum::<f64>() / n as f64;
        let mut a = vec![0.0; harmonics];
        let mut b = vec![0.0; harmonics];
        for (h, (ah, bh)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
            let k = (h + 1) as f64;
            for (i, &v) in col.iter().enumerate() {
                let x = k * omega * i as f64 * dt;
                *ah += v * x.cos();
                *bh += v * x.sin();
            }
            *ah *= 2.0 / n as f64;
            *bh *= 2.0 / n as f64;
        }
        let s = FourierSeries::new(period, mean, &a, &b)
            .map_err(|e| Invalid::new(key, &shown, e.to_string()))?;
        let mut sq = 0.0;
        for (i, &v) in col.iter().enumerate() {
            use vsa_core::control::energy::trajectory::PeriodicTrajectory;
            let d = s.at(i as f64 * dt).q - v;
            sq += d * d;
        }
        let rms = (sq / n as f64).sqrt();
        let (lo, hi) = col
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        let range = hi - lo;
        if range == 0.0 {
            return Err(Invalid::new(
                key,
                &shown,
                format!(
                    "joint_{} does not move: there is no cycle to optimize for",
                    j + 1
                ),
            ));
        }
        if rms > MAX_FIT_RESIDUAL_FRACTION * range {
            return Err(Invalid::new(
                key,
                &shown,
                format!(
                    "joint_{} is not a smooth periodic cycle: {harmonics} harmonics leave an RMS residual of {rms:.3e} rad, {:.1} % of its range (at most {} %); the cycle must close (the row after the last is the first) and csv_harmonics must cover its content",
                    j + 1,
                    100.0 * rms / range,
                    100.0 * MAX_FIT_RESIDUAL_FRACTION
                ),
            ));
        }
        series.push(s);
        residuals.push(rms);
    }
    Ok((series, n, residuals))
}
