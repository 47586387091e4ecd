//! `vsa throw`'s configuration: one struct, [`ThrowConfig`], that is the TOML file and (with
//! the `cli` feature) the flags; [`ThrowConfig::resolve`] checks it and derives the arm, the
//! bandwidths and the outputs before anything is planned or written.
//!
//! The defaults are the issue's arm ([`ThrowArm::default`]: two qbmoves, link 1 0.10 m with the
//! elbow cube, link 2 a 0.15 m rod with a 0.06 kg ball, hanging at `q = 0`, shoulder 1.0 m above
//! the floor, motors ±2.876 rad and 8 rad/s, presets in [0, 0.575] rad), the bandwidth bound
//! with 20 % of the motor speed for the preset ([`Bandwidth::DEFAULT`]), `T = 1 s` in 200
//! control periods, `ε = 1e-6`, `w = 0`.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use vsa_core::control::throw::arm::{
    Bandwidth, Bandwidths, DeflectionPenalty, ThrowArm, ThrowProblem, Variant,
};
use vsa_core::error::{Allowed, ConfigError, finite, non_negative, positive};
use vsa_core::integrate::RK4_OMEGA_DT_MAX;
use vsa_core::model::spring::QbmoveSpring;

use crate::config::Invalid;
use crate::config::device::DeviceConfig;
use crate::experiments::catalog::{ExperimentKind, header};

/// Which arm `vsa throw` plans (and executes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ThrowVariant {
    /// The VSA: equilibrium and preset free.
    Vsa,
    /// The SEA: the preset frozen, one plan per value of `sea_presets` (the best is kept).
    Sea,
    /// The rigid arm `q = m` (a kinematic calculation, no simulator).
    Rigid,
}

impl ThrowVariant {
    /// Every variant, in run order.
    pub const ALL: [ThrowVariant; 3] = [ThrowVariant::Vsa, ThrowVariant::Sea, ThrowVariant::Rigid];

    /// The command-line / JSON / log name.
    pub fn name(self) -> &'static str {
        match self {
            ThrowVariant::Vsa => "vsa",
            ThrowVariant::Sea => "sea",
            ThrowVariant::Rigid => "rigid",
        }
    }
}

/// How the embedded coordinates' bandwidths are chosen ([`Bandwidth`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BandwidthKind {
    /// The corrected eq. (40) with the motor speed split (`preset_speed_share` to the preset):
    /// both motors keep their speed limit.
    Bound,
    /// The corrected eq. (40) with the whole motor speed for each coordinate (motors bounded
    /// by twice their limit only).
    PerCoordinate,
    /// Braun et al.'s 25 s⁻¹ (equilibrium) and 15 s⁻¹ (preset).
    Paper,
    /// `equilibrium_alpha_per_sec` and `preset_alpha_per_sec`.
    Fixed,
}

impl BandwidthKind {
    /// The name in TOML and JSON.
    pub fn name(self) -> &'static str {
        match self {
            BandwidthKind::Bound => "bound",
            BandwidthKind::PerCoordinate => "per-coordinate",
            BandwidthKind::Paper => "paper",
            BandwidthKind::Fixed => "fixed",
        }
    }
}

/// The whole experiment: the TOML file (every key optional) and, with the `cli` feature, the
/// flags of `vsa throw` (each overrides the key of the same name).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct ThrowConfig {
    /// Link 1's length, shoulder to elbow (m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "upper-length", id = "upper_length_m", value_name = "M")
    )]
    pub upper_length_m: f64,
    /// The elbow cube's mass at link 1's end (kg).
    #[cfg_attr(
        feature = "cli",
        arg(long = "elbow-mass", id = "elbow_mass_kg", value_name = "KG")
    )]
    pub elbow_mass_kg: f64,
    /// The elbow cube's inertia about its centre (kg m²).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "elbow-inertia",
            id = "elbow_inertia_kg_m2",
            value_name = "KG_M2"
        )
    )]
    pub elbow_inertia_kg_m2: f64,
    /// Link 2's length, elbow to ball (m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "forearm-length", id = "forearm_length_m", value_name = "M")
    )]
    pub forearm_length_m: f64,
    /// Link 2's rod mass, uniform (kg).
    #[cfg_attr(
        feature = "cli",
        arg(long = "forearm-mass", id = "forearm_mass_kg", value_name = "KG")
    )]
    pub forearm_mass_kg: f64,
    /// The ball at link 2's tip (kg).
    #[cfg_attr(
        feature = "cli",
        arg(long = "ball-mass", id = "ball_mass_kg", value_name = "KG")
    )]
    pub ball_mass_kg: f64,
    /// Viscous friction per joint (N m s/rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "damping",
            id = "damping_nm_s_per_rad",
            value_name = "NM_S_PER_RAD"
        )
    )]
    pub damping_nm_s_per_rad: f64,
    /// Gravity along −y (m/s²).
    #[cfg_attr(
        feature = "cli",
        arg(long = "gravity", id = "gravity_m_per_s2", value_name = "M_PER_S2")
    )]
    pub gravity_m_per_s2: f64,
    /// The direction q₁ = 0 points along (rad from +x); −π/2: the arm hangs at q = 0.
    #[cfg_attr(
        feature = "cli",
        arg(long = "base-angle", id = "base_angle_rad", value_name = "RAD")
    )]
    pub base_angle_rad: f64,
    /// The shoulder's height above the floor (m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "shoulder-height", id = "shoulder_height_m", value_name = "M")
    )]
    pub shoulder_height_m: f64,
    /// The qbmove spring's a (1/rad), D3.2.2 eq. (87).
    #[cfg_attr(
        feature = "cli",
        arg(long = "spring-a", id = "spring_a_per_rad", value_name = "PER_RAD")
    )]
    pub spring_a_per_rad: f64,
    /// The qbmove spring's k (N m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "spring-k", id = "spring_k_nm", value_name = "NM")
    )]
    pub spring_k_nm: f64,
    /// The qbmove spring's m (N m/rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "spring-m",
            id = "spring_m_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub spring_m_nm_per_rad: f64,
    /// The largest preset d_max (rad); the preset range is [0, d_max].
    #[cfg_attr(
        feature = "cli",
        arg(long = "preset-max", id = "preset_max_rad", value_name = "RAD")
    )]
    pub preset_max_rad: f64,
    /// Each motor's range ±m_max (rad).
    #[cfg_attr(
        feature = "cli",
        arg(long = "motor-limit", id = "motor_limit_rad", value_name = "RAD")
    )]
    pub motor_limit_rad: f64,
    /// Each motor's speed limit (rad/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "motor-speed-max",
            id = "motor_speed_max_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub motor_speed_max_rad_per_sec: f64,
    /// How the servo bandwidths are chosen.
    #[cfg_attr(
        feature = "cli",
        arg(long = "bandwidth", id = "bandwidth", value_enum, value_name = "KIND")
    )]
    pub bandwidth: BandwidthKind,
    /// `bound`: the preset's share of the motor speed, in (0, 1).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "preset-speed-share",
            id = "preset_speed_share",
            value_name = "FRACTION"
        )
    )]
    pub preset_speed_share: f64,
    /// `fixed`: the equilibrium's bandwidth α_r (1/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "equilibrium-alpha",
            id = "equilibrium_alpha_per_sec",
            value_name = "PER_SEC"
        )
    )]
    pub equilibrium_alpha_per_sec: f64,
    /// `fixed`: the preset's bandwidth α_d (1/s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "preset-alpha",
            id = "preset_alpha_per_sec",
            value_name = "PER_SEC"
        )
    )]
    pub preset_alpha_per_sec: f64,
    /// The release time T (s).
    #[cfg_attr(
        feature = "cli",
        arg(long = "horizon", id = "horizon_secs", value_name = "SECS")
    )]
    pub horizon_secs: f64,
    /// Control periods in T.
    #[cfg_attr(feature = "cli", arg(long = "steps", id = "steps", value_name = "N"))]
    pub steps: usize,
    /// ε, the commands' regularization weight of eq. (48).
    #[cfg_attr(
        feature = "cli",
        arg(long = "epsilon", id = "epsilon", value_name = "WEIGHT")
    )]
    pub epsilon: f64,
    /// w, the spring torques' effort weight of eq. (48).
    #[cfg_attr(
        feature = "cli",
        arg(long = "effort-weight", id = "effort_weight", value_name = "WEIGHT")
    )]
    pub effort_weight: f64,
    /// A soft limit on the springs' deflections |q − r| (rad), `> 0`; none by default
    /// (`DeflectionPenalty`, the paper's penalty treatment of constraints it cannot embed).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "deflection-limit",
            id = "deflection_limit_rad",
            value_name = "RAD"
        )
    )]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deflection_limit_rad: Option<f64>,
    /// ρ, the weight of the deflection limit's penalty (per rad² s), `≥ 0`.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "deflection-weight",
            id = "deflection_weight",
            value_name = "WEIGHT"
        )
    )]
    pub deflection_weight: f64,
    /// The iLQR's most iterations per start.
    #[cfg_attr(
        feature = "cli",
        arg(long = "max-iterations", id = "max_iterations", value_name = "N")
    )]
    pub max_iterations: usize,
    /// The SEA's frozen presets (rad), each in [0, preset_max_rad]; default 5 values evenly
    /// over [0, preset_max_rad].
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "sea-presets",
            id = "sea_presets",
            value_name = "RAD,…",
            value_delimiter = ','
        )
    )]
    pub sea_presets: Option<Vec<f64>>,
    /// The arms to plan: vsa, sea, rigid (the VSA's warm start is the best SEA plan when both
    /// run).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "variants",
            id = "variants",
            value_enum,
            value_name = "VARIANT,…",
            value_delimiter = ','
        )
    )]
    pub variants: Vec<ThrowVariant>,
    /// The simulator's integration step (s); default min(1 ms, T/steps).
    #[cfg_attr(feature = "cli", arg(long = "dt", id = "dt_secs", value_name = "SECS"))]
    pub dt_secs: Option<f64>,
    /// Output MCAP file; default throw.mcap.
    #[cfg_attr(feature = "cli", arg(long = "out", id = "out", value_name = "PATH"))]
    pub out: Option<PathBuf>,
    /// Output PNG (stiffness and link-speed profiles); default the MCAP's path with `.png`.
    #[cfg_attr(feature = "cli", arg(long = "plot", id = "plot", value_name = "PATH"))]
    pub plot: Option<PathBuf>,
    /// Where to run (the `[device]` table): only `sim`; the other kinds are refused with the
    /// reason (docs/experiments.md).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub device: DeviceConfig,
}

impl Default for ThrowConfig {
    fn default() -> Self {
        let a = ThrowArm::default();
        Self {
            upper_length_m: a.upper_length_m,
            elbow_mass_kg: a.elbow_mass_kg,
            elbow_inertia_kg_m2: a.elbow_inertia_kg_m2,
            forearm_length_m: a.forearm_length_m,
            forearm_mass_kg: a.forearm_mass_kg,
            ball_mass_kg: a.ball_mass_kg,
            damping_nm_s_per_rad: a.damping_nm_s_per_rad,
            gravity_m_per_s2: a.gravity_m_per_s2,
            base_angle_rad: a.base_angle_rad,
            shoulder_height_m: a.shoulder_height_m,
            spring_a_per_rad: a.spring.a_per_rad,
            spring_k_nm: a.spring.k_nm,
            spring_m_nm_per_rad: a.spring.m_nm_per_rad,
            preset_max_rad: a.spring.preset_max_rad,
            motor_limit_rad: a.motor_limit_rad,
            motor_speed_max_rad_per_sec: a.motor_speed_max_rad_per_sec,
            bandwidth: BandwidthKind::Bound,
            preset_speed_share: 0.2,
            equilibrium_alpha_per_sec: 25.0,
            preset_alpha_per_sec: 15.0,
            horizon_secs: 1.0,
            steps: 200,
            epsilon: 1e-6,
            effort_weight: 0.0,
            deflection_limit_rad: None,
            deflection_weight: DeflectionPenalty::DEFAULT_WEIGHT,
            max_iterations: 200,
            sea_presets: None,
            variants: ThrowVariant::ALL.to_vec(),
            dt_secs: None,
            out: None,
            plot: None,
            device: DeviceConfig::default(),
        }
    }
}

/// Everything [`ThrowConfig::resolve`] derives, checked.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The configuration with every derived default filled in (what `--print-config` prints;
    /// running it gives the same run).
    pub config: ThrowConfig,
    /// The arm.
    pub arm: ThrowArm,
    /// The bandwidth choice.
    pub bandwidth: Bandwidth,
    /// Its bandwidths.
    pub bandwidths: Bandwidths,
    /// The largest motor speed any plan can reach under them (rad/s).
    pub motor_speed_bound_rad_per_sec: f64,
    /// The SEA's presets (rad).
    pub sea_presets: Vec<f64>,
    /// The soft deflection limit ([`DeflectionPenalty::NONE`] without `deflection_limit_rad`).
    pub deflection: DeflectionPenalty,
    /// The variants, each once, in run order (vsa, sea, rigid).
    pub variants: Vec<ThrowVariant>,
    /// The simulator's integration step (s).
    pub dt_secs: f64,
    /// The MCAP file.
    pub out: PathBuf,
    /// The PNG file.
    pub plot: PathBuf,
}

/// The most SEA presets.
pub const MAX_SEA_PRESETS: usize = 32;
/// The most control periods.
pub const MAX_STEPS: usize = 20_000;

/// The largest deflection the stability check of the control period assumes (rad).
pub const CHECK_DEFLECTION_RAD: f64 = 0.5;

/// The arm's fastest natural frequency (rad/s): the stiffest spring (largest preset,
/// [`CHECK_DEFLECTION_RAD`] of deflection) over elbow angles around the circle.
pub fn max_natural_frequency(arm: &ThrowArm) -> Result<f64, Invalid> {
    let planar = arm.planar_arm().map_err(spring_key)?;
    Ok((0..16)
        .map(|i| {
            let q = nalgebra::SVector::<f64, 2>::new(0.0, core::f64::consts::PI * i as f64 / 8.0);
            planar.max_natural_frequency(&q, CHECK_DEFLECTION_RAD)
        })
        .fold(0.0, f64::max))
}

/// The spring's field under its TOML key.
fn spring_key(e: ConfigError) -> Invalid {
    let key = match e.field {
        "a_per_rad" => "spring_a_per_rad",
        "k_nm" => "spring_k_nm",
        "m_nm_per_rad" => "spring_m_nm_per_rad",
        other => other,
    };
    let mut i = Invalid::from(e);
    i.key = key.into();
    i
}

impl ThrowConfig {
    /// The arm these values describe (unchecked).
    pub fn arm(&self) -> ThrowArm {
        ThrowArm {
            upper_length_m: self.upper_length_m,
            elbow_mass_kg: self.elbow_mass_kg,
            elbow_inertia_kg_m2: self.elbow_inertia_kg_m2,
            forearm_length_m: self.forearm_length_m,
            forearm_mass_kg: self.forearm_mass_kg,
            ball_mass_kg: self.ball_mass_kg,
            damping_nm_s_per_rad: self.damping_nm_s_per_rad,
            gravity_m_per_s2: self.gravity_m_per_s2,
            base_angle_rad: self.base_angle_rad,
            shoulder_height_m: self.shoulder_height_m,
            spring: QbmoveSpring {
                a_per_rad: self.spring_a_per_rad,
                k_nm: self.spring_k_nm,
                m_nm_per_rad: self.spring_m_nm_per_rad,
                preset_max_rad: self.preset_max_rad,
            },
            motor_limit_rad: self.motor_limit_rad,
            motor_speed_max_rad_per_sec: self.motor_speed_max_rad_per_sec,
        }
    }

    /// The bandwidth choice these values describe (unchecked).
    pub fn bandwidth_choice(&self) -> Bandwidth {
        match self.bandwidth {
            BandwidthKind::Bound => Bandwidth::Bound {
                preset_speed_share: self.preset_speed_share,
            },
            BandwidthKind::PerCoordinate => Bandwidth::PerCoordinate,
            BandwidthKind::Paper => Bandwidth::PAPER,
            BandwidthKind::Fixed => Bandwidth::Fixed {
                equilibrium_per_sec: self.equilibrium_alpha_per_sec,
                preset_per_sec: self.preset_alpha_per_sec,
            },
        }
    }

    /// Validate everything the plans, the simulator and the outputs need; nothing is planned,
    /// opened or run before this succeeds. Errors name the key, the value and the allowed
    /// range.
    pub fn resolve(&self) -> Result<Resolved, Invalid> {
        ExperimentKind::Throw.check_device(self.device.resolve()?.kind())?;
        QbmoveSpring::new(
            self.spring_a_per_rad,
            self.spring_k_nm,
            self.spring_m_nm_per_rad,
            self.preset_max_rad,
        )
        .map_err(spring_key)?;
        let arm = self.arm();
        arm.validate().map_err(spring_key)?;
        // Every bandwidth key is checked, used or not (a bad value is a bad file).
        if !(self.preset_speed_share > 0.0 && self.preset_speed_share < 1.0) {
            return Err(ConfigError::new(
                "preset_speed_share",
                self.preset_speed_share,
                Allowed::Range { min: 0.0, max: 1.0 },
            )
            .into());
        }
        positive("equilibrium_alpha_per_sec", self.equilibrium_alpha_per_sec)?;
        positive("preset_alpha_per_sec", self.preset_alpha_per_sec)?;
        let bandwidth = self.bandwidth_choice();
        let bandwidths = arm.bandwidths(bandwidth)?;
        positive("horizon_secs", self.horizon_secs)?;
        if self.horizon_secs > 10.0 {
            return Err(ConfigError::new(
                "horizon_secs",
                self.horizon_secs,
                Allowed::AtMost {
                    max: 10.0,
                    reason: "a throw lasts about a second",
                },
            )
            .into());
        }
        if self.steps < 2 || self.steps > MAX_STEPS {
            return Err(ConfigError::new(
                "steps",
                self.steps as f64,
                Allowed::Range {
                    min: 2.0,
                    max: MAX_STEPS as f64,
                },
            )
            .into());
        }
        // The planner steps the arm with one RK4 step per control period: beyond RK4's
        // stability bound its model blows up, and the iLQR "throws" through the blow-up.
        let omega = max_natural_frequency(&arm)?;
        let min_steps = (self.horizon_secs * omega / RK4_OMEGA_DT_MAX)
            .ceil()
            .max(2.0);
        if (self.steps as f64) < min_steps {
            return Err(ConfigError::new(
                "steps",
                self.steps as f64,
                Allowed::AtLeast {
                    min: min_steps,
                    reason: "the planner's RK4 step horizon_secs/steps must keep ω_max·h ≤ 2.8 \
                             (ω_max: the stiffest spring, at the largest preset and 0.5 rad of \
                             deflection)",
                },
            )
            .into());
        }
        finite("epsilon", self.epsilon)?;
        non_negative("epsilon", self.epsilon)?;
        non_negative("effort_weight", self.effort_weight)?;
        let deflection = match self.deflection_limit_rad {
            Some(l) => DeflectionPenalty::new(l, self.deflection_weight)?,
            None => {
                non_negative("deflection_weight", self.deflection_weight)?;
                DeflectionPenalty::NONE
            }
        };
        if self.max_iterations == 0 || self.max_iterations > 100_000 {
            return Err(ConfigError::new(
                "max_iterations",
                self.max_iterations as f64,
                Allowed::Range {
                    min: 1.0,
                    max: 100_000.0,
                },
            )
            .into());
        }
        let d_max = self.preset_max_rad;
        let sea_presets = match &self.sea_presets {
            Some(p) => p.clone(),
            None => (0..5).map(|i| d_max * i as f64 / 4.0).collect(),
        };
        if sea_presets.is_empty() || sea_presets.len() > MAX_SEA_PRESETS {
            return Err(Invalid::new(
                "sea_presets",
                format!("{sea_presets:?}"),
                format!("must hold 1 to {MAX_SEA_PRESETS} presets"),
            ));
        }
        for &p in &sea_presets {
            if !(p >= 0.0 && p <= d_max) {
                return Err(ConfigError::new(
                    "sea_presets",
                    p,
                    Allowed::Range {
                        min: 0.0,
                        max: d_max,
                    },
                )
                .into());
            }
        }
        let mut variants: Vec<ThrowVariant> = Vec::new();
        for v in ThrowVariant::ALL {
            if self.variants.contains(&v) {
                variants.push(v);
            }
        }
        if variants.is_empty() {
            return Err(Invalid::new(
                "variants",
                "[]",
                "must name at least one of vsa, sea, rigid",
            ));
        }
        let h = self.horizon_secs / self.steps as f64;
        let dt_secs = match self.dt_secs {
            Some(dt) => positive("dt_secs", dt)?,
            None => h.min(1e-3),
        };
        if dt_secs > h {
            return Err(ConfigError::new(
                "dt_secs",
                dt_secs,
                Allowed::AtMost {
                    max: h,
                    reason: "at most the control period horizon_secs/steps",
                },
            )
            .into());
        }
        let out = self.out.clone().unwrap_or_else(|| "throw.mcap".into());
        if out.as_os_str().is_empty() {
            return Err(Invalid::new("out", "\"\"", "must be a file path"));
        }
        let plot = self
            .plot
            .clone()
            .unwrap_or_else(|| out.with_extension("png"));
        if plot == out {
            return Err(Invalid::new(
                "plot",
                plot.display(),
                "must differ from out (the MCAP file)",
            ));
        }
        let mut config = self.clone();
        config.sea_presets = Some(sea_presets.clone());
        config.variants = variants.clone();
        config.dt_secs = Some(dt_secs);
        config.out = Some(out.clone());
        config.plot = Some(plot.clone());
        Ok(Resolved {
            config,
            arm,
            bandwidth,
            motor_speed_bound_rad_per_sec: arm.motor_speed_bound(&bandwidths),
            bandwidths,
            sea_presets,
            deflection,
            variants,
            dt_secs,
            out,
            plot,
        })
    }
}

impl Resolved {
    /// The resolved configuration as an experiment file (its `experiment` key first): what
    /// `--print-config` prints, `vsa run` runs and the log's `config`
    /// record holds; loading it gives the same run.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(header(ExperimentKind::Throw) + &toml::to_string(&self.config)?)
    }

    /// The planning problem of `variant`.
    pub fn problem(&self, variant: Variant) -> ThrowProblem {
        ThrowProblem {
            arm: self.arm,
            bandwidths: self.bandwidths,
            variant,
            horizon_secs: self.config.horizon_secs,
            steps: self.config.steps,
            epsilon: self.config.epsilon,
            effort_weight: self.config.effort_weight,
            deflection: self.deflection,
        }
    }

    /// The control period `T/steps` (s).
    pub fn h_secs(&self) -> f64 {
        self.config.horizon_secs / self.config.steps as f64
    }

    /// The iLQR's options.
    pub fn ilqr(&self) -> vsa_core::control::ilqr::Ilqr {
        vsa_core::control::ilqr::Ilqr {
            max_iterations: self.config.max_iterations,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn the_defaults_are_the_issues_arm() {
        let r = ThrowConfig::default().resolve().expect("valid");
        assert_eq!(r.arm, ThrowArm::default());
        assert_eq!(r.bandwidth, Bandwidth::DEFAULT);
        assert_eq!(r.sea_presets.len(), 5);
        assert_eq!(r.sea_presets[4], r.arm.spring.preset_max_rad);
        assert_eq!(r.variants, ThrowVariant::ALL.to_vec());
        assert_eq!(r.dt_secs, 1e-3);
        assert_eq!(r.out, PathBuf::from("throw.mcap"));
        assert_eq!(r.plot, PathBuf::from("throw.png"));
        assert!(r.motor_speed_bound_rad_per_sec <= 8.0 + 1e-9);
    }

    #[test]
    fn the_printed_configuration_is_a_fixed_point() {
        for text in [
            "",
            "bandwidth = \"paper\"\nsea_presets = [0.1, 0.3]\n",
            "variants = [\"rigid\", \"vsa\"]\nsteps = 300\nout = \"a/b.mcap\"\n",
        ] {
            let c: ThrowConfig = from_toml(text, "t").expect("parses");
            let r = c.resolve().expect("valid");
            let printed = r.to_toml().expect("toml");
            let again: ThrowConfig = crate::experiments::catalog::load(
                &printed,
                "printed",
                crate::experiments::catalog::ExperimentKind::Throw,
            )
            .expect("reloads");
            assert_eq!(
                again.resolve().expect("valid").config,
                r.config,
                "{printed}"
            );
        }
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("upper_length_m = -0.1", "upper_length_m"),
            ("forearm_length_m = 0.0", "forearm_length_m"),
            ("elbow_mass_kg = -1.0", "elbow_mass_kg"),
            ("spring_a_per_rad = 0.0", "spring_a_per_rad"),
            ("spring_k_nm = nan", "spring_k_nm"),
            ("preset_max_rad = 3.0", "motor_limit_rad"),
            ("preset_speed_share = 1.5", "preset_speed_share"),
            ("preset_speed_share = 0.0", "preset_speed_share"),
            (
                "bandwidth = \"fixed\"\npreset_alpha_per_sec = -1.0",
                "preset_alpha_per_sec",
            ),
            ("horizon_secs = 0.0", "horizon_secs"),
            ("steps = 1", "steps"),
            ("steps = 50", "steps"),
            ("max_iterations = 0", "max_iterations"),
            ("sea_presets = [0.1, 0.9]", "sea_presets"),
            ("sea_presets = []", "sea_presets"),
            ("variants = []", "variants"),
            ("dt_secs = 0.01", "dt_secs"),
            ("effort_weight = -1.0", "effort_weight"),
            ("out = \"x.png\"", "plot"),
        ] {
            let c: ThrowConfig = from_toml(text, "t").expect("parses");
            let e = c.resolve().expect_err(text);
            assert_eq!(e.key, key, "{text}: {e}");
        }
        let e = from_toml::<ThrowConfig>("stepz = 3", "t").expect_err("unknown key");
        assert!(e.to_string().contains("stepz"), "{e}");
    }
}
