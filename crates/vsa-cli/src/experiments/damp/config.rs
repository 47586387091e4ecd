//! `vsa damp`'s configuration: one struct, [`DampConfig`], that is the TOML file and (with the
//! `cli` feature) the flags; [`DampConfig::resolve`] checks it and derives everything a run
//! needs ([`Resolved`]) before anything is touched.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use vsa_core::control::damping::AnticipatedDamping;
use vsa_core::control::pid::PidGains;
use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::error::Allowed;
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::JointParams;
use vsa_core::model::spring::{LinearSpring, Spring, SpringModel};
use vsa_sim::SimConfig;

use crate::config::device::{DeviceConfig, DeviceKind, Target};
use crate::config::impact::{ImpactConfig, ImpactKind};
use crate::config::plant::{ActuationKind, PlantConfig, SpringKind};
use crate::config::safety::SafetyConfig;
use crate::config::{Invalid, approx_eq};
use crate::device::DeviceSetup;
use crate::runner::RunSpec;

/// A damping law, by its command-line name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Constant minimum stiffness.
    Kmin,
    /// Constant maximum stiffness.
    Kmax,
    /// The switching law, D3.2.2 eq. (23).
    Switching,
    /// Eq. (23) on the predicted state (slow stiffness actuation).
    Anticipated,
    /// PID on the motor equilibrium at constant mid-range stiffness.
    Pid,
}

impl Law {
    /// Every law, in the order `all` runs them.
    pub const ALL: [Law; 5] = [
        Law::Kmin,
        Law::Kmax,
        Law::Switching,
        Law::Anticipated,
        Law::Pid,
    ];

    /// The command-line / JSON name.
    pub fn name(self) -> &'static str {
        match self {
            Law::Kmin => "kmin",
            Law::Kmax => "kmax",
            Law::Switching => "switching",
            Law::Anticipated => "anticipated",
            Law::Pid => "pid",
        }
    }

    /// The settling time D3.2.2 §2.4.1 reports for this law (s), where it reports one.
    pub fn paper_settling_secs(self) -> Option<f64> {
        match self {
            Law::Kmin => Some(2.06),
            Law::Kmax => Some(2.18),
            Law::Switching => Some(0.93),
            Law::Anticipated | Law::Pid => None,
        }
    }
}

/// Which laws to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum LawChoice {
    /// Constant minimum stiffness.
    Kmin,
    /// Constant maximum stiffness.
    Kmax,
    /// The bang-bang switching law, D3.2.2 eq. (23).
    Switching,
    /// Eq. (23) on the state predicted ahead, for slow stiffness actuation (§2.4.2).
    Anticipated,
    /// PID on the motor equilibrium at constant mid-range stiffness.
    Pid,
    /// Every law, one after the other, with a comparison table.
    All,
}

impl LawChoice {
    /// The laws this choice runs.
    pub fn laws(self) -> Vec<Law> {
        match self {
            LawChoice::Kmin => vec![Law::Kmin],
            LawChoice::Kmax => vec![Law::Kmax],
            LawChoice::Switching => vec![Law::Switching],
            LawChoice::Anticipated => vec![Law::Anticipated],
            LawChoice::Pid => vec![Law::Pid],
            LawChoice::All => Law::ALL.to_vec(),
        }
    }
}

/// The anticipated law (the `[anticipated]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct AnticipatedConfig {
    /// Anticipation horizon of the `anticipated` law (s); default half the stiffness actuator's
    /// min-to-max time (0.05 s for the qbmove's 0.1 s; 0 with instant actuation).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "anticipation",
            id = "anticipated.horizon_secs",
            value_name = "SECS"
        )
    )]
    pub horizon_secs: Option<f64>,
    /// Time constant of the `anticipated` law's low-pass on its acceleration estimate (s); 0
    /// (default): the raw difference of successive velocities. On a quantized, noisy encoder
    /// (a qbmove's) 0.02 roughly halves the settling time.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "accel-filter",
            id = "anticipated.accel_filter_secs",
            value_name = "SECS"
        )
    )]
    pub accel_filter_secs: f64,
}

/// The PID baseline (the `[pid]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Closed-loop triple pole of the PID tuning (rad/s); default √(k_max/I).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "pid-omega",
            id = "pid.omega_rad_per_sec",
            value_name = "RAD_PER_SEC"
        )
    )]
    pub omega_rad_per_sec: Option<f64>,
    /// The PID's constant stiffness (N m/rad); default mid-range (k_min + k_max)/2.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "pid-stiffness",
            id = "pid.stiffness_nm_per_rad",
            value_name = "NM_PER_RAD"
        )
    )]
    pub stiffness_nm_per_rad: Option<f64>,
}

/// The whole experiment: the TOML file (every key optional) and, with the `cli` feature, the
/// flags of `vsa damp` (each overrides the key of the same path).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct DampConfig {
    /// Which law to run, or all of them with a comparison table.
    #[cfg_attr(
        feature = "cli",
        arg(long = "law", id = "law", value_enum, value_name = "LAW")
    )]
    pub law: LawChoice,
    /// Run length per law (s).
    #[cfg_attr(
        feature = "cli",
        arg(long = "duration", id = "duration_secs", value_name = "SECS")
    )]
    pub duration_secs: f64,
    /// Control rate (Hz).
    #[cfg_attr(feature = "cli", arg(long = "rate", id = "rate_hz", value_name = "HZ"))]
    pub rate_hz: f64,
    /// Integration step of the simulator (s); default the control period.
    #[cfg_attr(feature = "cli", arg(long = "dt", id = "dt_secs", value_name = "SECS"))]
    pub dt_secs: Option<f64>,
    /// Settling band around the target (rad).
    #[cfg_attr(
        feature = "cli",
        arg(long = "band", id = "band_rad", value_name = "RAD")
    )]
    pub band_rad: f64,
    /// The link position to hold, q̂ (rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "target",
            id = "target_rad",
            value_name = "RAD",
            allow_hyphen_values = true
        )
    )]
    pub target_rad: f64,
    /// Output MCAP file; default per device: damp.mcap (simulator), damp-virtual.mcap,
    /// `damp-serial-<UTC time>.mcap` (never overwritten), damp-dry-run.mcap.
    #[cfg_attr(feature = "cli", arg(long = "out", id = "out", value_name = "PATH"))]
    pub out: Option<PathBuf>,
    /// The simulated joint (the virtual cubes get its link and spring).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub plant: PlantConfig,
    /// The disturbance.
    #[cfg_attr(feature = "cli", command(flatten))]
    pub impact: ImpactConfig,
    /// The anticipated law.
    #[cfg_attr(feature = "cli", command(flatten))]
    pub anticipated: AnticipatedConfig,
    /// The PID baseline.
    #[cfg_attr(feature = "cli", command(flatten))]
    pub pid: PidConfig,
    /// Where to run.
    #[cfg_attr(feature = "cli", command(flatten))]
    pub device: DeviceConfig,
    /// The safety envelope of runs on a bus.
    #[cfg_attr(feature = "cli", command(flatten))]
    pub safety: SafetyConfig,
}

impl Default for DampConfig {
    fn default() -> Self {
        Self {
            law: LawChoice::All,
            duration_secs: 5.0,
            rate_hz: 1000.0,
            dt_secs: None,
            band_rad: 0.05,
            target_rad: 0.0,
            out: None,
            plant: PlantConfig::default(),
            impact: ImpactConfig::default(),
            anticipated: AnticipatedConfig::default(),
            pid: PidConfig::default(),
            device: DeviceConfig::default(),
            safety: SafetyConfig::default(),
        }
    }
}

/// Everything [`DampConfig::resolve`] derives, checked.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The configuration as given (after file and flags), with every derived default filled in
    /// (what `--print-config` prints; running it gives the same run).
    pub config: DampConfig,
    /// The device.
    pub target: Target,
    /// Whether this is a dry run (a serial device replaced by a virtual bus).
    pub dry_run: bool,
    /// The output file.
    pub out: PathBuf,
    /// The spring.
    pub spring: SpringModel,
    /// The joint.
    pub params: JointParams<SpringModel>,
    /// Stiffness actuation.
    pub stiffness_actuation: Actuation,
    /// The law's soft value (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// The law's stiff value (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// Anticipation horizon (s).
    pub horizon_secs: f64,
    /// PID gains.
    pub pid_gains: PidGains,
    /// PID stiffness (N m/rad).
    pub pid_stiffness_nm_per_rad: f64,
    /// PID pole (rad/s).
    pub pid_omega_rad_per_sec: f64,
    /// Timing.
    pub spec: RunSpec,
    /// Simulator settings.
    pub sim: SimConfig,
    /// The disturbance.
    pub impact: Impact,
    /// What the bus devices need.
    pub setup: DeviceSetup,
}

fn stiffness_in(key: &'static str, k: f64, range: vsa_core::hal::Interval) -> Result<f64, Invalid> {
    vsa_core::error::positive(key, k)?;
    let slack = 1e-9 * range.max;
    if k < range.min - slack || k > range.max + slack {
        return Err(vsa_core::ConfigError::new(
            key,
            k,
            Allowed::Range {
                min: range.min,
                max: range.max,
            },
        )
        .into());
    }
    Ok(range.clamp(k))
}

/// Refuse a control rate the bus cannot carry: one tick needs the wire time of every cube's
/// read and command ([`vsa_qbmove::actuator::achievable_rate_hz`]); above it every tick would
/// overrun. The simulator has no such bound.
pub fn check_rate(rate_hz: f64, target: &Target) -> Result<(), Invalid> {
    let baud = match target {
        Target::Sim => return Ok(()),
        Target::Virtual { baud, .. } => *baud,
        Target::Serial { bus, .. } => bus.baud,
    };
    let cubes = target.ids().len();
    let max_hz = vsa_qbmove::actuator::achievable_rate_hz(cubes, baud, false);
    if rate_hz > max_hz {
        return Err(Invalid::new(
            "rate_hz",
            rate_hz,
            format!(
                "is unreachable on this bus: {cubes} cube(s) at {} baud allow at most {:.0} Hz \
                 (per cube and tick a GET_MEASUREMENTS request and reply and a SET_POS_STIFF, \
                 plus {} µs of reply latency); lower --rate or use fewer cubes",
                baud.bits_per_sec(),
                max_hz.floor(),
                vsa_qbmove::actuator::REPLY_LATENCY.as_micros()
            ),
        ));
    }
    Ok(())
}

/// `YYYYMMDDTHHMMSSZ` of the current UTC time (for log names that never collide).
fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

impl DampConfig {
    /// The default output file of a run on `target` (`dry_run`: a serial device replaced by a
    /// virtual bus): `damp.mcap` on the simulator, `damp-virtual.mcap` on a virtual bus,
    /// `damp-dry-run.mcap` for a dry run, and `damp-serial-<UTC time>.mcap` on real cubes, so
    /// a hardware run never overwrites another.
    pub fn default_out(target: &Target, dry_run: bool) -> PathBuf {
        PathBuf::from(match (target.kind(), dry_run) {
            (_, true) => "damp-dry-run.mcap".to_owned(),
            (DeviceKind::Sim, _) => "damp.mcap".to_owned(),
            (DeviceKind::Virtual, _) => "damp-virtual.mcap".to_owned(),
            (DeviceKind::Serial, _) => format!("damp-serial-{}.mcap", utc_stamp()),
        })
    }

    /// Validate and derive everything a run needs; nothing is opened or run before this
    /// succeeds. `dry_run` replaces a serial device by a virtual bus with the same IDs.
    pub fn resolve(&self, dry_run: bool) -> Result<Resolved, Invalid> {
        use vsa_core::error::{finite, non_negative, positive};
        positive("duration_secs", self.duration_secs)?;
        positive("rate_hz", self.rate_hz)?;
        positive("band_rad", self.band_rad)?;
        finite("target_rad", self.target_rad)?;
        let real_target = self.device.resolve()?;
        let target = if dry_run {
            real_target.dry_run()
        } else {
            real_target.clone()
        };
        let on_bus = target.kind() != DeviceKind::Sim;
        let p = &self.plant;
        positive("plant.inertia_kg_m2", p.inertia_kg_m2)?;
        non_negative("plant.damping_nm_s_per_rad", p.damping_nm_s_per_rad)?;
        let spring_kind = match (p.spring, on_bus) {
            (None, false) => SpringKind::Linear,
            (None, true) | (Some(SpringKind::Qbmove), _) => SpringKind::Qbmove,
            (Some(SpringKind::Linear), false) => SpringKind::Linear,
            (Some(SpringKind::Linear), true) => {
                return Err(Invalid::new(
                    "plant.spring",
                    "linear",
                    format!(
                        "is not a qbmove's: a {} device has the qbmove spring (drop plant.spring or set it to \"qbmove\")",
                        target.kind().name()
                    ),
                ));
            }
        };
        let (spring, k_min, k_max) = match spring_kind {
            SpringKind::Linear => {
                let k_min = p.k_min_nm_per_rad.unwrap_or(0.3);
                let k_max = p.k_max_nm_per_rad.unwrap_or(1.0);
                let s =
                    LinearSpring::new(k_min, k_max).map_err(|e| Invalid::from_core("plant", e))?;
                (SpringModel::Linear(s), k_min, k_max)
            }
            SpringKind::Qbmove => {
                let s = p
                    .qbmove
                    .spring()
                    .map_err(|e| Invalid::from_core("plant.qbmove", e))?;
                let range = s.stiffness_range();
                let k_min = stiffness_in(
                    "plant.k_min_nm_per_rad",
                    p.k_min_nm_per_rad.unwrap_or(range.min),
                    range,
                )?;
                let k_max = stiffness_in(
                    "plant.k_max_nm_per_rad",
                    p.k_max_nm_per_rad.unwrap_or(range.max),
                    range,
                )?;
                vsa_core::error::stiffness_pair(k_min, k_max)
                    .map_err(|e| Invalid::from_core("plant", e))?;
                (SpringModel::Qbmove(s), k_min, k_max)
            }
        };
        let params = JointParams::new(p.inertia_kg_m2, p.damping_nm_s_per_rad, spring)
            .map_err(|e| Invalid::from_core("plant", e))?;
        positive(
            "plant.stiffness_change_time_secs",
            p.stiffness_change_time_secs,
        )?;
        let width = spring.input_range().width();
        let stiffness_actuation = match p.stiffness_actuation {
            ActuationKind::Instant => Actuation::INSTANT,
            ActuationKind::Rate => {
                Actuation::rate_from_transition(p.stiffness_change_time_secs, width)
                    .map_err(|e| Invalid::from_core("plant", e))?
            }
            ActuationKind::Servo => Actuation::servo_from_transition(p.stiffness_change_time_secs)
                .map_err(|e| Invalid::from_core("plant", e))?,
        };
        // 0 for instant actuation, so the anticipated law's default horizon is then 0 (eq. (23));
        // a qbmove on a bus changes stiffness through its motor servos (0.1 s).
        let change_time = if on_bus {
            self.plant.stiffness_change_time_secs
        } else {
            stiffness_actuation.transition_secs(width)
        };
        non_negative(
            "anticipated.accel_filter_secs",
            self.anticipated.accel_filter_secs,
        )?;
        let horizon_secs = match self.anticipated.horizon_secs {
            Some(h) => non_negative("anticipated.horizon_secs", h)?,
            None => AnticipatedDamping::default_horizon_secs(change_time),
        };
        let pid_stiffness = match self.pid.stiffness_nm_per_rad {
            Some(k) => stiffness_in("pid.stiffness_nm_per_rad", k, spring.stiffness_range())?,
            None => 0.5 * (k_min + k_max),
        };
        let omega = match self.pid.omega_rad_per_sec {
            Some(w) => positive("pid.omega_rad_per_sec", w)?,
            None => vsa_core::math::sqrt(k_max / p.inertia_kg_m2),
        };
        let pid_gains = PidGains::triple_pole(
            p.inertia_kg_m2,
            p.damping_nm_s_per_rad,
            pid_stiffness,
            omega,
        )
        .map_err(|e| Invalid::from_core("pid", e))?;
        let period_secs = 1.0 / self.rate_hz;
        let period_ns = (period_secs * 1e9).round() as u64;
        if period_ns == 0 {
            return Err(vsa_core::ConfigError::new(
                "rate_hz",
                self.rate_hz,
                Allowed::AtMost {
                    max: 1e9,
                    reason: "the control period must be at least 1 ns",
                },
            )
            .into());
        }
        let periods = (self.duration_secs / period_secs).round() as u64;
        if periods == 0 {
            return Err(vsa_core::ConfigError::new(
                "duration_secs",
                self.duration_secs,
                Allowed::AtLeast {
                    min: period_secs,
                    reason: "at least one control period",
                },
            )
            .into());
        }
        let dt_secs = match self.dt_secs {
            Some(dt) => positive("dt_secs", dt)?,
            None => period_secs,
        };
        if p.counts_per_turn == Some(0) {
            return Err(Invalid::new(
                "plant.counts_per_turn",
                0,
                "is out of range: must be an integer > 0",
            ));
        }
        if let Some(n) = p.encoder_noise_counts {
            if n > 8 {
                return Err(Invalid::new(
                    "plant.encoder_noise_counts",
                    n,
                    "is out of range: must be in [0, 8] counts",
                ));
            }
            if n > 0 && !on_bus && p.counts_per_turn.is_none() {
                return Err(Invalid::new(
                    "plant.encoder_noise_counts",
                    n,
                    "needs a quantized encoder on the simulator: the noise is counted in encoder \
                     counts, so set plant.counts_per_turn (--counts-per-turn; the qbmove's is 4096)",
                ));
            }
        }
        non_negative("plant.max_deflection_rad", p.max_deflection_rad)?;
        let impact = self.impact.impact(0);
        impact
            .validate(1)
            .map_err(|e| Invalid::from_core("impact", e))?;
        // A release starts at its deflection: the stability check must cover it.
        let max_deflection_rad = match impact.kind {
            DisturbanceKind::Release { deflection_rad } => {
                p.max_deflection_rad.max(deflection_rad.abs())
            }
            _ => p.max_deflection_rad,
        };
        let sim = SimConfig {
            dt_secs,
            counts_per_turn: p.counts_per_turn,
            max_deflection_rad,
            ..SimConfig::default()
        };
        if !on_bus {
            params
                .check_step(dt_secs, max_deflection_rad)
                .map_err(|e| match (self.dt_secs, e.allowed) {
                    (None, Allowed::AtMost { max, .. }) => vsa_core::ConfigError::new(
                        "dt_secs",
                        dt_secs,
                        Allowed::AtMost {
                            max,
                            reason: "RK4 stability bound ω·dt ≤ 2.8 at the stiffest configured spring; \
                                 dt_secs defaults to 1/rate_hz: set --dt or raise --rate",
                        },
                    ),
                    _ => e,
                })?;
        }
        if on_bus {
            self.safety.validate(target.ids().len())?;
            check_rate(self.rate_hz, &target)?;
        }
        let mut setup = DeviceSetup::new(Duration::from_nanos(period_ns), self.safety.clone());
        setup.impact = impact;
        setup.cube.inertia_kg_m2 = p.inertia_kg_m2;
        setup.cube.damping_nm_s_per_rad = p.damping_nm_s_per_rad;
        if let Some(n) = p.encoder_noise_counts {
            setup.cube.encoder_noise_counts = n;
        }
        if let SpringModel::Qbmove(s) = spring {
            setup.spring = s;
            setup.cube.spring = s;
        }
        let out = match &self.out {
            Some(path) => path.clone(),
            None => Self::default_out(&real_target, dry_run),
        };
        // The configuration with every derived default filled in.
        let mut config = self.clone();
        config.dt_secs = Some(dt_secs);
        config.out = Some(out.clone());
        config.plant.spring = Some(spring_kind);
        config.plant.k_min_nm_per_rad = Some(k_min);
        config.plant.k_max_nm_per_rad = Some(k_max);
        config.anticipated.horizon_secs = Some(horizon_secs);
        config.pid.omega_rad_per_sec = Some(omega);
        config.pid.stiffness_nm_per_rad = Some(pid_stiffness);
        Ok(Resolved {
            config,
            target,
            dry_run,
            out,
            spring,
            params,
            stiffness_actuation,
            k_min_nm_per_rad: k_min,
            k_max_nm_per_rad: k_max,
            horizon_secs,
            pid_gains,
            pid_stiffness_nm_per_rad: pid_stiffness,
            pid_omega_rad_per_sec: omega,
            spec: RunSpec::new(period_ns, periods * period_ns),
            sim,
            impact,
            setup,
        })
    }

    /// Whether this is the paper's §2.4.1 case on the simulator (so the paper's numbers are
    /// comparable). Numbers compare by value: a typed `0.00326` is the default inertia.
    pub fn is_paper_case(&self) -> bool {
        let d = DampConfig::default();
        let mut plant = self.plant;
        let mut default_plant = d.plant;
        // The derived defaults of the linear spring are the paper's range.
        for p in [&mut plant, &mut default_plant] {
            if p.spring.is_none() {
                p.spring = Some(SpringKind::Linear);
            }
            p.k_min_nm_per_rad.get_or_insert(0.3);
            p.k_max_nm_per_rad.get_or_insert(1.0);
        }
        matches!(self.device.kind, Some(DeviceKind::Sim))
            && plant.approx_eq(&default_plant)
            && approx_eq(self.band_rad, d.band_rad)
            && self.target_rad == 0.0
            && (self.impact.approx_eq(&d.impact)
                || (self.impact.kind == ImpactKind::Release
                    && approx_eq(self.impact.deflection_rad, d.impact.deflection_rad)
                    && approx_eq(self.impact.at_secs, d.impact.at_secs)))
    }
}

impl Resolved {
    /// The resolved configuration as an experiment file (its `experiment` key first): what
    /// `--print-config` prints, `vsa run` runs and the log's `config`
    /// record holds; loading it gives the same run.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(
            crate::experiments::catalog::header(crate::experiments::catalog::ExperimentKind::Damp)
                + &toml::to_string(&self.config)?,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn a_typed_default_inertia_is_the_paper_case_and_prints_as_typed() {
        let c: DampConfig = from_toml("[plant]\ninertia_kg_m2 = 0.00326\n", "t").expect("parses");
        assert!(c.is_paper_case());
        let r = c.resolve(false).expect("valid");
        let text = r.to_toml().expect("toml");
        assert!(text.contains("inertia_kg_m2 = 0.00326\n"), "{text}");
        let json = serde_json::to_string(&r.config).expect("json");
        assert!(json.contains("\"inertia_kg_m2\":0.00326,"), "{json}");
        let off: DampConfig = from_toml("[plant]\ninertia_kg_m2 = 0.0033\n", "t").expect("parses");
        assert!(!off.is_paper_case());
    }

    #[test]
    fn the_printed_configuration_is_a_fixed_point() {
        for text in [
            "",
            "[plant]\nspring = \"qbmove\"\nstiffness_actuation = \"servo\"\n",
            "[device]\nkind = \"virtual\"\nids = [2]\n",
        ] {
            let c: DampConfig = from_toml(text, "t").expect("parses");
            let r = c.resolve(false).expect("valid");
            let printed = r.to_toml().expect("toml");
            let again: DampConfig = crate::experiments::catalog::load(
                &printed,
                "printed",
                crate::experiments::catalog::ExperimentKind::Damp,
            )
            .expect("reloads");
            let r2 = again.resolve(false).expect("valid again");
            assert_eq!(r2.config, r.config, "{printed}");
            assert_eq!(r2.spec, r.spec);
        }
    }

    #[test]
    fn field_errors_carry_their_table_prefix() {
        let c: DampConfig = from_toml("[plant]\nk_min_nm_per_rad = -1\n", "t").expect("parses");
        let e = c.resolve(false).expect_err("negative");
        assert_eq!(e.key, "plant.k_min_nm_per_rad", "{e}");
        let c: DampConfig = from_toml(
            "[plant]\nspring = \"linear\"\n[device]\nkind = \"virtual\"\n",
            "t",
        )
        .expect("parses");
        assert_eq!(
            c.resolve(false).expect_err("linear on a bus").key,
            "plant.spring"
        );
    }

    #[test]
    fn default_outputs_depend_on_the_device() {
        let serial = Target::Serial {
            bus: crate::hw::BusOptions {
                port: "/dev/ttyUSB0".into(),
                baud: vsa_qbmove::transport::BaudRate::B2000000,
                timeout: Duration::from_millis(4),
                retries: 0,
            },
            ids: vec![1],
        };
        assert_eq!(
            DampConfig::default_out(&Target::Sim, false),
            PathBuf::from("damp.mcap")
        );
        assert_eq!(
            DampConfig::default_out(&serial, true),
            PathBuf::from("damp-dry-run.mcap")
        );
        let name = DampConfig::default_out(&serial, false);
        let name = name.to_string_lossy();
        assert!(
            name.starts_with("damp-serial-20") && name.ends_with("Z.mcap"),
            "{name}"
        );
        assert_eq!(name.len(), "damp-serial-20261216T075100Z.mcap".len());
    }
}
