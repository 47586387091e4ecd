//! `vsa damp`: the oscillation-damping experiment of D3.2.2 §2.4.1, on the simulator.
//!
//! A link at rest is hit at `impact.at_secs`; each law then tries to bring it back into the
//! settling band. The laws:
//! - `kmin`, `kmax`: constant minimum / maximum stiffness (the paper's first two simulations);
//! - `switching`: the bang-bang damping law, eq. (23);
//! - `anticipated`: eq. (23) on the state predicted `τ_a` ahead, for slow stiffness actuation
//!   (§2.4.2; see [`vsa_core::control::damping`]);
//! - `pid`: PID on the motor equilibrium at constant mid-range stiffness
//!   ([`vsa_core::control::pid`]).
//!
//! Configuration: defaults are the paper's §2.4.1 case; a TOML file ([`DampConfig`]) overrides
//! them, and command-line flags override the file. Everything is validated before anything runs:
//! a bad value is an error naming the field, the value and the allowed range.
//!
//! The log's topics and the summary schema are documented in `docs/log-topics.md`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use vsa_core::ConfigError;
use vsa_core::control::damping::{AnticipatedDamping, ConstantStiffness, DampingLaw};
use vsa_core::control::pid::{Pid, PidGains};
use vsa_core::control::{JointController, PerJoint};
use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::error::{Allowed, positive};
use vsa_core::hal::{Actuator, Clock, JointCommand, JointState};
use vsa_core::metrics::ResponseMeters;
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::{JointParams, JointPlant};
use vsa_core::model::spring::{LinearSpring, QbmoveSpring, Spring, SpringModel};
use vsa_sim::{Sim, SimConfig};

use crate::runner::{HOLD, Observer, RunOutcome, RunSpec, StopReason, Tick};
use vsa_log::topics::{self, Device, JOINT_STATES, STIFFNESS, Topic};
use vsa_log::{
    Channel, ConfigRecord, DampSummary, ImpactKind as LogImpactKind, JointStates, Log, LogLevel,
    Recorder, Stiffness, StiffnessSwitch, Timestamp, WriteError,
};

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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LawChoice {
    /// `kmin`.
    Kmin,
    /// `kmax`.
    Kmax,
    /// `switching`.
    Switching,
    /// `anticipated`.
    Anticipated,
    /// `pid`.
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

/// The spring model of the simulated joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SpringKind {
    /// The ideal VSA of D3.2.2 eq. (2), stiffness set directly in `[k_min, k_max]`.
    Linear,
    /// The qbmove spring of D3.2.2 eq. (87), stiffness set through the preset.
    Qbmove,
}

/// How the stiffness follows its command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ActuationKind {
    /// Instantaneous (the paper's §2.4.1 simulation).
    Instant,
    /// A rate limit crossing the range in `stiffness_change_time_secs`.
    Rate,
    /// Braun et al.'s critically damped servo, 95 % of a step in `stiffness_change_time_secs`.
    Servo,
}

/// The disturbance model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ImpactKind {
    /// Ideal impulse `impulse_nms`.
    Impulse,
    /// Torque `torque_nm` for `duration_secs`.
    Pulse,
    /// Release from rest at `deflection_rad`.
    Release,
    /// No disturbance.
    None,
}

/// Constants of the qbmove spring, D3.2.2 eq. (87).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QbmoveConstants {
    /// `a` (1/rad).
    pub a_per_rad: f64,
    /// `k` (N m).
    pub k_nm: f64,
    /// `m` (N m/rad).
    pub m_nm_per_rad: f64,
    /// Largest preset (rad).
    pub preset_max_rad: f64,
}

impl Default for QbmoveConstants {
    fn default() -> Self {
        let s = QbmoveSpring::PAPER_EQ_87;
        Self {
            a_per_rad: s.a_per_rad,
            k_nm: s.k_nm,
            m_nm_per_rad: s.m_nm_per_rad,
            preset_max_rad: s.preset_max_rad,
        }
    }
}

/// The simulated plant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Spring model.
    pub spring: SpringKind,
    /// Link inertia about the joint (kg m²); §2.4.1: `0.001 + 0.226·0.1²`.
    pub inertia_kg_m2: f64,
    /// Viscous friction (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// Minimum stiffness (N m/rad). Linear spring: its range; qbmove: the law's soft value
    /// (default: the spring's minimum, 0.80).
    pub k_min_nm_per_rad: Option<f64>,
    /// Maximum stiffness (N m/rad). Linear spring: its range; qbmove: the law's stiff value
    /// (default: the spring's maximum, 7.69).
    pub k_max_nm_per_rad: Option<f64>,
    /// Constants of the qbmove spring (used when `spring = "qbmove"`).
    pub qbmove: QbmoveConstants,
    /// Stiffness actuation model.
    pub stiffness_actuation: ActuationKind,
    /// Time from minimum to maximum stiffness (s) for `rate` and `servo`; the qbmove's is 0.1.
    pub stiffness_change_time_secs: f64,
    /// Encoder resolution (counts per turn); absent for exact measurements.
    pub counts_per_turn: Option<u32>,
    /// Largest deflection the RK4 stability check assumes (rad).
    pub max_deflection_rad: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        let p = JointParams::<LinearSpring>::PAPER_2_4_1;
        Self {
            spring: SpringKind::Linear,
            inertia_kg_m2: p.inertia_kg_m2,
            damping_nm_s_per_rad: p.damping_nm_s_per_rad,
            k_min_nm_per_rad: None,
            k_max_nm_per_rad: None,
            qbmove: QbmoveConstants::default(),
            stiffness_actuation: ActuationKind::Instant,
            stiffness_change_time_secs: 0.1,
            counts_per_turn: None,
            max_deflection_rad: 0.5,
        }
    }
}

/// The disturbance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpactConfig {
    /// Model.
    pub kind: ImpactKind,
    /// When (s).
    pub at_secs: f64,
    /// Impulse (N m s), for `impulse`.
    pub impulse_nms: f64,
    /// Torque (N m), for `pulse`.
    pub torque_nm: f64,
    /// Pulse length (s), for `pulse`.
    pub duration_secs: f64,
    /// Deflection at release (rad), for `release`.
    pub deflection_rad: f64,
}

impl Default for ImpactConfig {
    fn default() -> Self {
        Self {
            kind: ImpactKind::Impulse,
            at_secs: 0.2,
            impulse_nms: 0.0683,
            torque_nm: 1.0,
            duration_secs: 0.0683,
            deflection_rad: 1.59,
        }
    }
}

impl ImpactConfig {
    /// The core's impact.
    pub fn impact(&self) -> Impact {
        let kind = match self.kind {
            ImpactKind::Impulse => DisturbanceKind::Impulse {
                impulse_nms: self.impulse_nms,
            },
            ImpactKind::Pulse => DisturbanceKind::Pulse {
                torque_nm: self.torque_nm,
                duration_secs: self.duration_secs,
            },
            ImpactKind::Release => DisturbanceKind::Release {
                deflection_rad: self.deflection_rad,
            },
            ImpactKind::None => DisturbanceKind::None,
        };
        Impact {
            at_secs: self.at_secs,
            joint: 0,
            kind,
        }
    }
}

/// The anticipated law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct AnticipatedConfig {
    /// Anticipation horizon `τ_a` (s); default half the stiffness actuator's min-to-max time
    /// (0.05 s for the qbmove's 0.1 s; 0 with instant actuation, where eq. (23) needs none).
    pub horizon_secs: Option<f64>,
}

/// The PID baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Closed-loop triple pole `ω_c` (rad/s); default `√(k_max/I)`.
    pub omega_rad_per_sec: Option<f64>,
    /// The constant stiffness (N m/rad); default mid-range `(k_min + k_max)/2`.
    pub stiffness_nm_per_rad: Option<f64>,
}

/// The whole experiment, as in a TOML file (every key optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampConfig {
    /// Which laws.
    pub law: LawChoice,
    /// Run length (s).
    pub duration_secs: f64,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Integration step (s); default the control period.
    pub dt_secs: Option<f64>,
    /// Settling band (rad).
    pub band_rad: f64,
    /// The link position to hold (rad).
    pub target_rad: f64,
    /// Output MCAP path.
    pub out: PathBuf,
    /// The plant.
    pub plant: PlantConfig,
    /// The disturbance.
    pub impact: ImpactConfig,
    /// The anticipated law.
    pub anticipated: AnticipatedConfig,
    /// The PID baseline.
    pub pid: PidConfig,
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
            out: PathBuf::from("damp.mcap"),
            plant: PlantConfig::default(),
            impact: ImpactConfig::default(),
            anticipated: AnticipatedConfig::default(),
            pid: PidConfig::default(),
        }
    }
}

/// Everything [`DampConfig::resolve`] derives, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    /// The configuration as given (after file and flags).
    pub config: DampConfig,
    /// The spring.
    pub spring: SpringModel,
    /// The joint.
    pub params: JointParams<SpringModel>,
    /// Stiffness actuation.
    pub stiffness_actuation: Actuation,
    /// The law's soft and stiff values (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// See `k_min_nm_per_rad`.
    pub k_max_nm_per_rad: f64,
    /// Anticipation horizon (s).
    pub horizon_secs: f64,
    /// PID gains and stiffness.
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
}

fn stiffness_in(
    field: &'static str,
    k: f64,
    range: vsa_core::hal::Interval,
) -> Result<f64, ConfigError> {
    positive(field, k)?;
    let slack = 1e-9 * range.max;
    if k < range.min - slack || k > range.max + slack {
        return Err(ConfigError::new(
            field,
            k,
            Allowed::Range {
                min: range.min,
                max: range.max,
            },
        ));
    }
    Ok(range.clamp(k))
}

impl DampConfig {
    /// Validate and derive everything a run needs; nothing runs before this succeeds.
    pub fn resolve(&self) -> Result<Resolved, ConfigError> {
        positive("duration_secs", self.duration_secs)?;
        positive("rate_hz", self.rate_hz)?;
        positive("band_rad", self.band_rad)?;
        vsa_core::error::finite("target_rad", self.target_rad)?;
        let p = &self.plant;
        positive("plant.inertia_kg_m2", p.inertia_kg_m2)?;
        vsa_core::error::non_negative("plant.damping_nm_s_per_rad", p.damping_nm_s_per_rad)?;
        let (spring, k_min, k_max) = match p.spring {
            SpringKind::Linear => {
                let k_min = p.k_min_nm_per_rad.unwrap_or(0.3);
                let k_max = p.k_max_nm_per_rad.unwrap_or(1.0);
                let s = LinearSpring::new(k_min, k_max)?;
                (SpringModel::Linear(s), k_min, k_max)
            }
            SpringKind::Qbmove => {
                let q = p.qbmove;
                let s = QbmoveSpring::new(q.a_per_rad, q.k_nm, q.m_nm_per_rad, q.preset_max_rad)?;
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
                vsa_core::error::stiffness_pair(k_min, k_max)?;
                (SpringModel::Qbmove(s), k_min, k_max)
            }
        };
        let params = JointParams::new(p.inertia_kg_m2, p.damping_nm_s_per_rad, spring)?;
        let width = spring.input_range().width();
        let stiffness_actuation = match p.stiffness_actuation {
            ActuationKind::Instant => Actuation::INSTANT,
            ActuationKind::Rate => {
                Actuation::rate_from_transition(p.stiffness_change_time_secs, width)?
            }
            ActuationKind::Servo => Actuation::servo_from_transition(p.stiffness_change_time_secs)?,
        };
        positive(
            "plant.stiffness_change_time_secs",
            p.stiffness_change_time_secs,
        )?;
        // 0 for instant actuation, so the anticipated law's default horizon is then 0 (eq. (23)).
        let change_time = stiffness_actuation.transition_secs(width);
        let horizon_secs = match self.anticipated.horizon_secs {
            Some(h) => vsa_core::error::non_negative("anticipated.horizon_secs", h)?,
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
        )?;
        let period_secs = 1.0 / self.rate_hz;
        let period_ns = (period_secs * 1e9).round() as u64;
        if period_ns == 0 {
            return Err(ConfigError::new(
                "rate_hz",
                self.rate_hz,
                Allowed::AtMost {
                    max: 1e9,
                    reason: "the control period must be at least 1 ns",
                },
            ));
        }
        let periods = (self.duration_secs / period_secs).round() as u64;
        if periods == 0 {
            return Err(ConfigError::new(
                "duration_secs",
                self.duration_secs,
                Allowed::AtLeast {
                    min: period_secs,
                    reason: "at least one control period",
                },
            ));
        }
        let dt_secs = match self.dt_secs {
            Some(dt) => positive("dt_secs", dt)?,
            None => period_secs,
        };
        if let Some(c) = p.counts_per_turn
            && c == 0
        {
            return Err(ConfigError::new(
                "plant.counts_per_turn",
                0.0,
                Allowed::Positive,
            ));
        }
        vsa_core::error::non_negative("plant.max_deflection_rad", p.max_deflection_rad)?;
        let impact = self.impact.impact();
        impact.validate(1)?;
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
        params
            .check_step(dt_secs, max_deflection_rad)
            .map_err(|e| match (self.dt_secs, e.allowed) {
                (None, Allowed::AtMost { max, .. }) => ConfigError::new(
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
        Ok(Resolved {
            config: self.clone(),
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
        })
    }

    /// Whether this is the paper's §2.4.1 case (so the paper's numbers are comparable).
    pub fn is_paper_case(&self) -> bool {
        let d = DampConfig::default();
        self.plant == d.plant
            && self.band_rad == d.band_rad
            && self.target_rad == 0.0
            && (self.impact == d.impact
                || (self.impact.kind == ImpactKind::Release
                    && self.impact.deflection_rad == d.impact.deflection_rad
                    && self.impact.at_secs == d.impact.at_secs))
    }
}

/// One law's controller, chosen at run time.
#[derive(Clone, Copy, Debug)]
pub enum DampController {
    /// `kmin` / `kmax`.
    Constant(ConstantStiffness),
    /// `switching`.
    Switching(DampingLaw),
    /// `anticipated`.
    Anticipated(AnticipatedDamping),
    /// `pid`.
    Pid(Pid),
}

impl JointController for DampController {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        match self {
            DampController::Constant(c) => c.step(t_ns, state),
            DampController::Switching(c) => c.step(t_ns, state),
            DampController::Anticipated(c) => c.step(t_ns, state),
            DampController::Pid(c) => c.step(t_ns, state),
        }
    }
    fn reset(&mut self) {
        match self {
            DampController::Constant(c) => c.reset(),
            DampController::Switching(c) => c.reset(),
            DampController::Anticipated(c) => c.reset(),
            DampController::Pid(c) => c.reset(),
        }
    }
}

impl Resolved {
    /// The controller for `law`, with the equilibrium limits of `limits`.
    pub fn controller(
        &self,
        law: Law,
        limits: &vsa_core::hal::JointLimits,
    ) -> Result<DampController, ConfigError> {
        let target = self.config.target_rad;
        let law_ = DampingLaw::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad, target)?;
        Ok(match law {
            Law::Kmin => DampController::Constant(ConstantStiffness {
                stiffness_nm_per_rad: self.k_min_nm_per_rad,
                equilibrium_rad: target,
            }),
            Law::Kmax => DampController::Constant(ConstantStiffness {
                stiffness_nm_per_rad: self.k_max_nm_per_rad,
                equilibrium_rad: target,
            }),
            Law::Switching => DampController::Switching(law_),
            Law::Anticipated => {
                DampController::Anticipated(AnticipatedDamping::new(law_, self.horizon_secs)?)
            }
            Law::Pid => DampController::Pid(Pid::new(
                self.pid_gains,
                target,
                self.pid_stiffness_nm_per_rad,
                limits.equilibrium_rad,
            )?),
        })
    }

    /// A fresh simulated plant at rest at the target, soft.
    pub fn simulator(&self) -> Result<Sim<JointPlant<SpringModel>>, vsa_sim::SimError> {
        let u0 = self
            .spring
            .input_for_stiffness(self.k_min_nm_per_rad)
            .map_err(vsa_sim::SimError::Config)?;
        let plant = JointPlant::at_rest(
            self.params,
            Actuation::INSTANT,
            self.stiffness_actuation,
            [self.config.target_rad],
            [u0],
        );
        Sim::joint(plant, self.sim, self.impact)
    }

    /// The resolved configuration as JSON (recorded as MCAP metadata and printed with `--json`).
    pub fn to_json(&self) -> Value {
        json!({
            "config": &self.config,
            "derived": {
                "k_min_nm_per_rad": self.k_min_nm_per_rad,
                "k_max_nm_per_rad": self.k_max_nm_per_rad,
                "stiffness_range_nm_per_rad": [self.spring.stiffness_range().min, self.spring.stiffness_range().max],
                "stiffness_change_time_secs": self.stiffness_actuation.transition_secs(self.spring.input_range().width()),
                "anticipation_horizon_secs": self.horizon_secs,
                "pid": {
                    "kp": self.pid_gains.kp,
                    "ki_per_sec": self.pid_gains.ki_per_sec,
                    "kd_secs": self.pid_gains.kd_secs,
                    "omega_rad_per_sec": self.pid_omega_rad_per_sec,
                    "stiffness_nm_per_rad": self.pid_stiffness_nm_per_rad,
                },
                "period_ns": self.spec.period_ns,
                "periods": self.spec.periods(),
                "dt_secs": self.sim.dt_secs,
            }
        })
    }
}

/// What one law's run measured (printed under `laws.<law>` by `--json`; the log's
/// `vsa.DampSummary` message carries the same numbers, see [`LawSummary::message`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LawSummary {
    /// Settling time into the band from the impact (s); `null` if not settled by the end.
    pub settling_time_secs: Option<f64>,
    /// Whether it settled.
    pub settled: bool,
    /// The paper's settling time for this law (s), when the configuration is the paper's.
    pub paper_settling_time_secs: Option<f64>,
    /// Largest `|q − q̂|` after the impact (rad).
    pub peak_error_rad: f64,
    /// Largest spring deflection `|q − r|` after the impact (rad).
    pub peak_deflection_rad: f64,
    /// Mechanical energy left at the end, `½ I q̇² + U(q − r, u)` (J).
    pub residual_energy_j: f64,
    /// Changes of the commanded stiffness.
    pub stiffness_switches: u32,
    /// Samples recorded.
    pub ticks: u64,
    /// Ticks skipped because a read failed transiently (on a bus; 0 on the simulator).
    pub missed_ticks: u64,
    /// Whether every period ran.
    pub completed: bool,
    /// `completed`, `interrupted` or `failed: …`.
    pub stop: String,
}

impl LawSummary {
    /// The `vsa.DampSummary` message of `law`'s run ending at `end_ns`: the same numbers, with
    /// unknown values (not settled, no paper value, no final state) left out instead of `null`.
    pub fn message(&self, law: Law, end_ns: u64) -> DampSummary {
        DampSummary {
            timestamp: Timestamp::from_ns(end_ns),
            law: law.name().to_owned(),
            settling_time_secs: self.settling_time_secs,
            settled: self.settled,
            paper_settling_time_secs: self.paper_settling_time_secs,
            peak_error_rad: self.peak_error_rad,
            peak_deflection_rad: self.peak_deflection_rad,
            residual_energy_j: Some(self.residual_energy_j),
            stiffness_switches: self.stiffness_switches,
            ticks: self.ticks,
            missed_ticks: self.missed_ticks,
            completed: self.completed,
            stop: self.stop.clone(),
        }
    }
}

/// The topics of one law's run: the device's own topics under `/damp/<law>` (so the laws'
/// runs overlay in Foxglove and keep the device path, e.g.
/// `/damp/switching/sim/joint_1/joint_states` or `/damp/switching/qbmove/1/joint_states`), and
/// the law's experiment topics beside them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LawTopics {
    /// `/damp/<law>/<device>/joint_states`: the joint's states every tick.
    pub joint_states: Topic<JointStates>,
    /// `/damp/<law>/<device>/stiffness`: commanded and actual stiffness every tick.
    pub stiffness: Topic<Stiffness>,
    /// `/damp/<law>/switches`: each change of the commanded stiffness.
    pub switches: Topic<StiffnessSwitch>,
    /// `/damp/<law>/impact`: the disturbance, once.
    pub impact: Topic<vsa_log::Impact>,
}

/// The topics of `law`'s run on `device`.
pub fn law_topics(law: Law, device: Device) -> LawTopics {
    let scope = format!("/damp/{}", law.name());
    LawTopics {
        joint_states: topics::device_topic(device, JOINT_STATES).scoped(&scope),
        stiffness: topics::device_topic(device, STIFFNESS).scoped(&scope),
        switches: Topic::new(format!("{scope}/switches")),
        impact: Topic::new(format!("{scope}/impact")),
    }
}

/// Topic of the per-law summary messages.
pub const SUMMARY_TOPIC: &str = "/damp/summary";
/// Topic of log lines (warnings, failures).
pub const LOG_TOPIC: &str = "/log";

struct Channels {
    joint_states: Channel<JointStates>,
    stiffness: Channel<Stiffness>,
    switches: Channel<StiffnessSwitch>,
    impact: Channel<vsa_log::Impact>,
}

/// Records one law's run and moves the progress bar; a [`ResponseMeters`] observing the same
/// ticks beside it does the measuring.
struct DampObserver<'a> {
    rec: &'a mut Recorder,
    ch: Channels,
    res: &'a Resolved,
    last_cmd_k: Option<f64>,
    impact_written: bool,
    progress: Option<&'a indicatif::ProgressBar>,
}

impl Resolved {
    /// The spring's stiffness input `u` in state `s`: the stiffness itself for the linear
    /// spring, the preset for the qbmove's.
    fn stiffness_input(&self, s: &JointState) -> f64 {
        match self.spring {
            SpringModel::Linear(_) => s.stiffness_nm_per_rad,
            SpringModel::Qbmove(_) => s.preset_rad(),
        }
    }
}

impl Observer for DampObserver<'_> {
    type Error = WriteError;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let s = tick.states[0];
        let t_secs = tick.t_ns as f64 * 1e-9;
        let ts = Timestamp::from_ns(tick.t_ns);
        let u = self.res.stiffness_input(&s);
        let range = self.res.spring.input_range();
        let fraction = if range.width() > 0.0 {
            ((u - range.min) / range.width()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let tau = self.res.spring.torque(s.deflection_rad(), u);
        // Motor velocities and efforts are not measured: left out. The stiffness input's place
        // in its range is not a joint position: it is `stiffness_fraction` in vsa.Stiffness.
        let msg = JointStates {
            timestamp: ts,
            joints: vec![
                vsa_log::JointState::named("shaft")
                    .position(s.shaft_rad)
                    .velocity(s.shaft_rad_per_sec)
                    .effort(-tau),
                vsa_log::JointState::named("motor_1").position(s.motor_1_rad),
                vsa_log::JointState::named("motor_2").position(s.motor_2_rad),
            ],
        };
        self.rec.write(self.ch.joint_states, tick.t_ns, &msg)?;
        let (cmd_k, cmd_r) = match tick.commands.map(|c| c[0]) {
            Some(JointCommand::EquilibriumStiffness {
                equilibrium_rad,
                stiffness_nm_per_rad,
            }) => (Some(stiffness_nm_per_rad), Some(equilibrium_rad)),
            Some(other) => (None, Some(other.equilibrium_rad())),
            None => (None, None),
        };
        self.rec.write(
            self.ch.stiffness,
            tick.t_ns,
            &Stiffness {
                timestamp: ts,
                joint: "shaft".into(),
                commanded_stiffness_nm_per_rad: cmd_k,
                actual_stiffness_nm_per_rad: s.stiffness_nm_per_rad,
                commanded_equilibrium_rad: cmd_r,
                equilibrium_rad: s.equilibrium_rad(),
                deflection_rad: s.deflection_rad(),
                preset_rad: s.preset_rad(),
                stiffness_fraction: fraction,
            },
        )?;
        if let Some(k) = cmd_k {
            // A switch is a change of the commanded stiffness (what the meters count).
            if let Some(last) = self.last_cmd_k
                && last != k
            {
                self.rec.write(
                    self.ch.switches,
                    tick.t_ns,
                    &StiffnessSwitch {
                        timestamp: ts,
                        joint: "shaft".into(),
                        from_nm_per_rad: last,
                        to_nm_per_rad: k,
                        deflection_rad: s.deflection_rad(),
                        velocity_rad_per_sec: s.shaft_rad_per_sec,
                    },
                )?;
            }
            self.last_cmd_k = Some(k);
        }
        let imp = self.res.impact;
        if !self.impact_written
            && imp.kind != DisturbanceKind::None
            && t_secs + 0.5e-9 >= imp.at_secs
        {
            let at_ns = (imp.at_secs * 1e9).round() as u64;
            let mut msg = vsa_log::Impact {
                timestamp: Timestamp::from_ns(at_ns),
                joint: "shaft".into(),
                ..vsa_log::Impact::default()
            };
            match imp.kind {
                DisturbanceKind::Impulse { impulse_nms } => {
                    msg.kind = LogImpactKind::Impulse;
                    msg.impulse_nms = Some(impulse_nms);
                }
                DisturbanceKind::Pulse {
                    torque_nm,
                    duration_secs,
                } => {
                    msg.kind = LogImpactKind::Pulse;
                    msg.torque_nm = Some(torque_nm);
                    msg.duration_secs = Some(duration_secs);
                }
                DisturbanceKind::Release { deflection_rad } => {
                    msg.kind = LogImpactKind::Release;
                    msg.deflection_rad = Some(deflection_rad);
                }
                DisturbanceKind::None => msg.kind = LogImpactKind::None,
            }
            self.rec.write(self.ch.impact, at_ns, &msg)?;
            self.impact_written = true;
        }
        if let Some(p) = self.progress {
            p.inc(1);
        }
        Ok(())
    }
}

/// Run one law on `device` (a fresh simulator, or a qbmove bus), recording into `rec` under
/// the topics of `log_device` ([`law_topics`]); returns its summary and outcome.
pub fn run_law<D: Actuator + Clock>(
    res: &Resolved,
    law: Law,
    device: &mut D,
    log_device: Device,
    rec: &mut Recorder,
    stop: &AtomicBool,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<(LawSummary, RunOutcome), RunLawError> {
    let limits = device.limits(0);
    let controller = PerJoint::new([res.controller(law, &limits)?]);
    let t = law_topics(law, log_device);
    let ch = Channels {
        joint_states: rec.channel(&t.joint_states)?,
        stiffness: rec.channel(&t.stiffness)?,
        switches: rec.channel(&t.switches)?,
        impact: rec.channel(&t.impact)?,
    };
    let mut meters = ResponseMeters::new(
        0,
        res.config.target_rad,
        res.config.band_rad,
        res.impact.at_secs,
    );
    let mut obs = DampObserver {
        rec,
        ch,
        res,
        last_cmd_k: None,
        impact_written: false,
        progress,
    };
    let (mut states, mut commands) = ([JointState::default()], [HOLD]);
    let outcome: RunOutcome = vsa_core::run::run(
        device,
        controller,
        &res.spec,
        stop,
        &mut states,
        &mut commands,
        (&mut meters, &mut obs),
    )
    .map_err(vsa_core::run::Either::into_second)?
    .into();
    let residual = meters.last_state().map_or(f64::NAN, |s| {
        0.5 * res.params.inertia_kg_m2 * s.shaft_rad_per_sec * s.shaft_rad_per_sec
            + res
                .spring
                .energy(s.deflection_rad(), res.stiffness_input(s))
    });
    let paper = if res.config.is_paper_case() {
        law.paper_settling_secs()
    } else {
        None
    };
    let settling = if outcome.completed() {
        meters.settling_time_secs()
    } else {
        None
    };
    let summary = LawSummary {
        settling_time_secs: settling,
        settled: settling.is_some(),
        paper_settling_time_secs: paper,
        peak_error_rad: meters.peak_error_rad(),
        peak_deflection_rad: meters.peak_deflection_rad(),
        residual_energy_j: residual,
        stiffness_switches: meters.stiffness_switches(),
        ticks: outcome.ticks,
        missed_ticks: outcome.missed,
        completed: outcome.completed(),
        stop: match &outcome.stop {
            StopReason::Completed => "completed".to_owned(),
            StopReason::Interrupted => "interrupted".to_owned(),
            StopReason::Failed { t_ns, message, .. } => {
                format!("failed at {:.3} s: {message}", *t_ns as f64 * 1e-9)
            }
        },
    };
    Ok((summary, outcome))
}

/// Why [`run_law`] could not run or record.
#[derive(Debug, thiserror::Error)]
pub enum RunLawError {
    /// The simulator refused the configuration.
    #[error(transparent)]
    Sim(#[from] vsa_sim::SimError),
    /// A configuration value out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Writing the log failed.
    #[error(transparent)]
    Record(#[from] WriteError),
    /// The configuration could not be written as TOML into the log's metadata.
    #[error("cannot encode the resolved configuration as TOML for the log's config record")]
    EncodeConfig(#[from] toml::ser::Error),
    /// The qbmove bus could not be opened or connected.
    #[error(transparent)]
    Bus(#[from] vsa_qbmove::error::Error),
}

/// Where `vsa damp` runs: the simulator, or cubes on a (real or virtual) qbmove bus.
#[derive(Clone, Debug)]
pub enum Target {
    /// A fresh simulator per law.
    Simulator,
    /// The first of `ids` on the bus at `bus.port` (connected afresh per law).
    Bus {
        /// How to reach the bus.
        bus: crate::hw::BusOptions,
        /// The cube(s): the damping experiment drives the first.
        ids: Vec<u8>,
    },
}

/// The result of the whole experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DampReport {
    /// `"damp"`.
    pub experiment: &'static str,
    /// Output path.
    pub out: PathBuf,
    /// Per law, keyed by name.
    pub laws: BTreeMap<String, LawSummary>,
    /// Laws in the order run.
    pub order: Vec<String>,
    /// Whether every run completed.
    pub completed: bool,
    /// Whether a run was interrupted.
    pub interrupted: bool,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

/// Run every selected law, recording into `res.config.out`. The recorder is created first, so an
/// unwritable path fails before anything runs; it is finalized whatever happens.
pub fn run(
    res: &Resolved,
    target: &Target,
    stop: &AtomicBool,
    show_progress: bool,
) -> Result<DampReport, RunLawError> {
    let mut rec = Recorder::create(&res.config.out)?;
    let config = ConfigRecord::new()
        .with("toml", toml::to_string(&res.config)?)
        .with_json("json", &res.to_json())?
        .with("experiment", "damp")
        .with("vsa_version", crate::VERSION);
    rec.config(&config)?;
    let summary_ch = rec.channel::<DampSummary>(SUMMARY_TOPIC)?;
    let log_ch = rec.channel::<Log>(LOG_TOPIC)?;
    let laws = res.config.law.laws();
    let bar = show_progress.then(|| {
        let b = indicatif::ProgressBar::new((res.spec.periods() + 1) * laws.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg:12} [{bar:40}] {percent:>3}% {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let mut report = DampReport {
        experiment: "damp",
        out: res.config.out.clone(),
        laws: BTreeMap::new(),
        order: Vec::new(),
        completed: true,
        interrupted: false,
        messages: BTreeMap::new(),
    };
    for law in laws {
        if let Some(b) = &bar {
            b.set_message(law.name());
        }
        let (summary, outcome) = match target {
            Target::Simulator => {
                let mut sim = res.simulator()?;
                let device = Device::sim_joint_index(0);
                run_law(res, law, &mut sim, device, &mut rec, stop, bar.as_ref())?
            }
            Target::Bus { bus, ids } => {
                let config = vsa_qbmove::actuator::QbmoveBusConfig {
                    spring: match res.spring {
                        SpringModel::Qbmove(s) => s,
                        SpringModel::Linear(_) => QbmoveSpring::PAPER_EQ_87,
                    },
                    ..Default::default()
                };
                let b = bus.open()?;
                let mut cubes = vsa_qbmove::actuator::QbmoveBus::connect(b, &ids[..1], config)?;
                cubes.fit_to_period(std::time::Duration::from_nanos(res.spec.period_ns));
                // On a bus a late or corrupted reply now and then is a missed tick, not the end
                // of the run; a cube that stops answering still ends it after 10 in a row.
                let mut on_bus = res.clone();
                on_bus.spec.tolerated_read_errors = 10;
                let device = Device::Qbmove { id: ids[0] };
                run_law(
                    &on_bus,
                    law,
                    &mut cubes,
                    device,
                    &mut rec,
                    stop,
                    bar.as_ref(),
                )?
            }
        };
        let end_ns = outcome.ticks.saturating_sub(1) * res.spec.period_ns;
        rec.write(summary_ch, end_ns, &summary.message(law, end_ns))?;
        if let StopReason::Failed { t_ns, message, .. } = &outcome.stop {
            rec.write(
                log_ch,
                *t_ns,
                &Log {
                    timestamp: Timestamp::from_ns(*t_ns),
                    level: LogLevel::Error,
                    message: format!("{} run failed: {message}", law.name()),
                    name: "vsa damp".into(),
                    file: file!().into(),
                    line: line!(),
                },
            )?;
        }
        report.completed &= summary.completed;
        report.order.push(law.name().to_owned());
        report.laws.insert(law.name().to_owned(), summary);
        if outcome.stop == StopReason::Interrupted {
            report.interrupted = true;
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let stats = rec.finish()?;
    report.messages = stats
        .topics
        .iter()
        .map(|(t, s)| (t.clone(), s.message_count))
        .collect();
    Ok(report)
}

/// The summary table printed on the terminal.
pub fn table(report: &DampReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let paper = report
        .laws
        .values()
        .any(|l| l.paper_settling_time_secs.is_some());
    let _ = write!(s, "{:<12} {:>13}", "law", "settling (s)");
    if paper {
        let _ = write!(s, " {:>10}", "paper (s)");
    }
    let _ = writeln!(
        s,
        " {:>16} {:>16} {:>19} {:>9}",
        "peak error (rad)", "peak |q-r| (rad)", "residual energy (J)", "switches"
    );
    for name in &report.order {
        let l = &report.laws[name];
        let settle = match l.settling_time_secs {
            Some(t) => format!("{t:.3}"),
            None if !l.completed => l.stop.split(':').next().unwrap_or("").to_owned(),
            None => "not settled".to_owned(),
        };
        let _ = write!(s, "{name:<12} {settle:>13}");
        if paper {
            let p = l
                .paper_settling_time_secs
                .map_or("-".to_owned(), |p| format!("{p:.2}"));
            let _ = write!(s, " {p:>10}");
        }
        let _ = writeln!(
            s,
            " {:>16.4} {:>16.4} {:>19.3e} {:>9}",
            l.peak_error_rad, l.peak_deflection_rad, l.residual_energy_j, l.stiffness_switches
        );
    }
    s
}
