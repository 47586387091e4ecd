//! Our own `vsa.*` types. Their schemas are `schemas/vsa/<Name>.json` (JSON Schema 2020-12,
//! `additionalProperties: false`, `$id` ending in `/v<SCHEMA_VERSION>`), validated by the same
//! conformance tests as the Foxglove ones.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::message::{Message, Timestamp, absent};

/// `vsa.Stiffness`: the commanded and actual stiffness of one joint, every control tick.
///
/// The stiffness preset as a fraction of its range lives here (`stiffness_fraction`), not in
/// `foxglove.JointStates`: it is not a joint position in rad.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Stiffness {
    /// When.
    pub timestamp: Timestamp,
    /// The joint (`shaft`).
    pub joint: Cow<'static, str>,
    /// The stiffness the law commanded (N m/rad); absent on the final, read-only tick and for
    /// laws that command the equilibrium and preset instead.
    #[serde(default, skip_serializing_if = "absent")]
    pub commanded_stiffness_nm_per_rad: Option<f64>,
    /// `∂τ_e/∂q` at the current deflection, after the stiffness actuator's dynamics (N m/rad).
    pub actual_stiffness_nm_per_rad: f64,
    /// The commanded motor equilibrium (rad); absent on the final, read-only tick.
    #[serde(default, skip_serializing_if = "absent")]
    pub commanded_equilibrium_rad: Option<f64>,
    /// The motor equilibrium `r = (m1 + m2)/2` (rad).
    pub equilibrium_rad: f64,
    /// The spring deflection `q − r` (rad).
    pub deflection_rad: f64,
    /// The preset `d = (m1 − m2)/2` (rad, motor side).
    pub preset_rad: f64,
    /// Where the stiffness input sits in its range, a fraction in [0, 1] (for a qbmove, the
    /// preset as a fraction of its maximum).
    pub stiffness_fraction: f64,
}

impl Message for Stiffness {
    const SCHEMA_NAME: &'static str = "vsa.Stiffness";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/Stiffness.json");
}

/// `vsa.StiffnessSwitch`: a change of the commanded stiffness (a controller switch event).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StiffnessSwitch {
    /// The tick of the switch.
    pub timestamp: Timestamp,
    /// The joint.
    pub joint: Cow<'static, str>,
    /// The stiffness commanded before (N m/rad).
    pub from_nm_per_rad: f64,
    /// The stiffness commanded from now on (N m/rad).
    pub to_nm_per_rad: f64,
    /// The spring deflection at the switch (rad).
    pub deflection_rad: f64,
    /// The link velocity at the switch (rad/s).
    pub velocity_rad_per_sec: f64,
}

impl Message for StiffnessSwitch {
    const SCHEMA_NAME: &'static str = "vsa.StiffnessSwitch";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/StiffnessSwitch.json");
}

/// The disturbance model of an [`Impact`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImpactKind {
    /// An ideal impulse (`impulse_nms`).
    #[default]
    Impulse,
    /// A torque pulse (`torque_nm` for `duration_secs`).
    Pulse,
    /// A release from rest at a deflection (`deflection_rad`).
    Release,
    /// No disturbance.
    None,
}

/// `vsa.Impact`: the disturbance injected into the plant. Only the fields of its `kind` are
/// present.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Impact {
    /// When the impact happens.
    pub timestamp: Timestamp,
    /// The joint hit.
    pub joint: Cow<'static, str>,
    /// The model.
    pub kind: ImpactKind,
    /// Impulse (N m s), for `impulse`.
    #[serde(default, skip_serializing_if = "absent")]
    pub impulse_nms: Option<f64>,
    /// Torque (N m), for `pulse`.
    #[serde(default, skip_serializing_if = "absent")]
    pub torque_nm: Option<f64>,
    /// Pulse length (s), for `pulse`.
    #[serde(default, skip_serializing_if = "absent")]
    pub duration_secs: Option<f64>,
    /// Deflection at release (rad), for `release`.
    #[serde(default, skip_serializing_if = "absent")]
    pub deflection_rad: Option<f64>,
}

impl Message for Impact {
    const SCHEMA_NAME: &'static str = "vsa.Impact";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/Impact.json");
}

/// `vsa.DampSummary`: what one law's damping run measured, written when its run ends (the
/// run summary of `vsa damp`; `vsa damp --json` prints the same numbers per law).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DampSummary {
    /// The end of the run.
    pub timestamp: Timestamp,
    /// The law (`kmin`, `kmax`, `switching`, `anticipated`, `pid`).
    pub law: String,
    /// Settling time into the band from the impact (s); absent if it did not settle.
    #[serde(default, skip_serializing_if = "absent")]
    pub settling_time_secs: Option<f64>,
    /// Whether it settled.
    pub settled: bool,
    /// The paper's settling time for this law (s), when the configuration is the paper's case.
    #[serde(default, skip_serializing_if = "absent")]
    pub paper_settling_time_secs: Option<f64>,
    /// Largest `|q − q̂|` after the impact (rad).
    pub peak_error_rad: f64,
    /// Largest spring deflection `|q − r|` after the impact (rad).
    pub peak_deflection_rad: f64,
    /// Mechanical energy left at the end, `½ I q̇² + U(q − r, u)` (J); absent when the run
    /// recorded no state (or the state was not finite).
    #[serde(default, skip_serializing_if = "absent")]
    pub residual_energy_j: Option<f64>,
    /// Changes of the commanded stiffness.
    pub stiffness_switches: u32,
    /// Samples recorded.
    pub ticks: u64,
    /// Ticks skipped because a read failed transiently.
    pub missed_ticks: u64,
    /// Whether every period ran.
    pub completed: bool,
    /// `completed`, `interrupted` or `failed at T s: …`.
    pub stop: String,
}

impl Message for DampSummary {
    const SCHEMA_NAME: &'static str = "vsa.DampSummary";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/DampSummary.json");
}

/// `vsa.KickPlanSample`: the planned kick at one control tick (`vsa kick`): what the plan
/// commands and, where the planner has a closed form, the link state it predicts, so the plan
/// and the executed joint states overlay in one plot.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KickPlanSample {
    /// When (the tick).
    pub timestamp: Timestamp,
    /// The planned motor position `θ` (rad).
    pub motor_rad: f64,
    /// The planned motor speed `θ̇` (rad/s), for the models whose input integrates to `θ`
    /// (speed, acceleration, constrained).
    #[serde(default, skip_serializing_if = "absent")]
    pub motor_rad_per_sec: Option<f64>,
    /// The planned motor acceleration `θ̈` (rad/s²), for the acceleration-input models.
    #[serde(default, skip_serializing_if = "absent")]
    pub motor_rad_per_sec2: Option<f64>,
    /// The planned stiffness `k` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// The link position `q` the plan predicts (rad), where the planner has it in closed form.
    #[serde(default, skip_serializing_if = "absent")]
    pub position_rad: Option<f64>,
    /// The link speed `q̇` the plan predicts (rad/s), where the planner has it in closed form.
    #[serde(default, skip_serializing_if = "absent")]
    pub velocity_rad_per_sec: Option<f64>,
}

impl Message for KickPlanSample {
    const SCHEMA_NAME: &'static str = "vsa.KickPlanSample";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/KickPlanSample.json");
}

/// Which input of a kick switches in a [`KickSwitch`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KickInput {
    /// The motor position `θ` (`from_rad` / `to_rad`).
    #[default]
    MotorPosition,
    /// The motor speed `θ̇` (`from_rad_per_sec` / `to_rad_per_sec`).
    MotorSpeed,
    /// The motor acceleration `θ̈` (`from_rad_per_sec2` / `to_rad_per_sec2`).
    MotorAcceleration,
    /// The stiffness `k` (`from_nm_per_rad` / `to_nm_per_rad`).
    Stiffness,
}

/// `vsa.KickSwitch`: one switch of a kick's input, stamped at the tick that applies it. Only
/// the `from_*` / `to_*` pair of its `input` is present.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KickSwitch {
    /// The tick that applies the switch.
    pub timestamp: Timestamp,
    /// The input that switches.
    pub input: KickInput,
    /// When the plan switches (s); absent for a closed-loop law's switch (the hammer).
    #[serde(default, skip_serializing_if = "absent")]
    pub planned_at_secs: Option<f64>,
    /// Motor position before (rad), for `motor_position`.
    #[serde(default, skip_serializing_if = "absent")]
    pub from_rad: Option<f64>,
    /// Motor position after (rad), for `motor_position`.
    #[serde(default, skip_serializing_if = "absent")]
    pub to_rad: Option<f64>,
    /// Motor speed before (rad/s), for `motor_speed`.
    #[serde(default, skip_serializing_if = "absent")]
    pub from_rad_per_sec: Option<f64>,
    /// Motor speed after (rad/s), for `motor_speed`.
    #[serde(default, skip_serializing_if = "absent")]
    pub to_rad_per_sec: Option<f64>,
    /// Motor acceleration before (rad/s²), for `motor_acceleration`.
    #[serde(default, skip_serializing_if = "absent")]
    pub from_rad_per_sec2: Option<f64>,
    /// Motor acceleration after (rad/s²), for `motor_acceleration`.
    #[serde(default, skip_serializing_if = "absent")]
    pub to_rad_per_sec2: Option<f64>,
    /// Stiffness before (N m/rad), for `stiffness`.
    #[serde(default, skip_serializing_if = "absent")]
    pub from_nm_per_rad: Option<f64>,
    /// Stiffness after (N m/rad), for `stiffness`.
    #[serde(default, skip_serializing_if = "absent")]
    pub to_nm_per_rad: Option<f64>,
    /// The link position at the tick (rad).
    pub position_rad: f64,
    /// The link speed at the tick (rad/s).
    pub velocity_rad_per_sec: f64,
}

impl Message for KickSwitch {
    const SCHEMA_NAME: &'static str = "vsa.KickSwitch";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/KickSwitch.json");
}

/// `vsa.KickSummary`: the plan of `vsa kick` and what its playback on the simulator reached,
/// written when the run ends (`vsa kick --json` prints the same numbers).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KickSummary {
    /// The end of the run.
    pub timestamp: Timestamp,
    /// The model (`sea-position`, `sea-speed`, `sea-accel`, `sea-constrained`, `vsa`,
    /// `hammer`).
    pub model: String,
    /// The structure of the plan, in words (which switching sequence).
    pub structure: String,
    /// The terminal time `T` (s); for the free-time hammer, the predicted hit time.
    pub terminal_time_secs: f64,
    /// The link speed the plan reaches at `T` (rad/s).
    pub planned_final_speed_rad_per_sec: f64,
    /// The link position the plan reaches at `T` (rad): 0 up to the planner's tolerance.
    pub planned_final_position_rad: f64,
    /// The simulated link position at `T` (rad); absent when the run ended before `T`.
    #[serde(default, skip_serializing_if = "absent")]
    pub simulated_final_position_rad: Option<f64>,
    /// The simulated link speed at `T` (rad/s); absent when the run ended before `T`.
    #[serde(default, skip_serializing_if = "absent")]
    pub simulated_final_speed_rad_per_sec: Option<f64>,
    /// The hammer: when the simulated link passed `q = 0` moving forward (s); absent for the
    /// fixed-time models and when it did not.
    #[serde(default, skip_serializing_if = "absent")]
    pub simulated_hit_at_secs: Option<f64>,
    /// Every switch instant of the plan (s), increasing.
    pub switch_times_secs: Vec<f64>,
    /// The switch instants of the motor input (`θ`, or `θ̇` / `θ̈` for the speed and
    /// acceleration models) (s).
    pub motor_switch_times_secs: Vec<f64>,
    /// The switch instants of the stiffness (s).
    pub stiffness_switch_times_secs: Vec<f64>,
    /// How the plan was played back (the commands' sampling).
    pub playback: String,
    /// The control rate of the playback (Hz).
    pub rate_hz: f64,
    /// Samples recorded.
    pub ticks: u64,
    /// Whether every period ran.
    pub completed: bool,
    /// `completed`, `interrupted` or `failed at T s: …`.
    pub stop: String,
}

impl Message for KickSummary {
    const SCHEMA_NAME: &'static str = "vsa.KickSummary";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/KickSummary.json");
}

/// `vsa.IlcSample`: one joint at one tick of an ILC trial (`vsa ilc`: the first and the last
/// iteration), the tracked trajectory and the input's parts.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IlcSample {
    /// The tick, from the trial's start.
    pub timestamp: Timestamp,
    /// The iteration (0 = the first trial).
    pub iteration: u32,
    /// The joint.
    pub joint: Cow<'static, str>,
    /// The desired position `q_d` (rad).
    pub desired_rad: f64,
    /// The desired speed `q̇_d` (rad/s).
    pub desired_rad_per_sec: f64,
    /// The measured position `q` (rad).
    pub position_rad: f64,
    /// The measured speed `q̇` (rad/s).
    pub velocity_rad_per_sec: f64,
    /// The tracking error `q_d − q` (rad).
    pub error_rad: f64,
    /// The whole input applied, the equilibrium `r` (rad).
    pub input_rad: f64,
    /// Its feed-forward part `ff^k` (rad).
    pub feedforward_rad: f64,
    /// Its feedback part `r − ff^k` (rad).
    pub feedback_rad: f64,
    /// The nominal feed-forward `r⁰` (rad).
    pub nominal_rad: f64,
    /// The preset commanded `d` (rad).
    pub preset_rad: f64,
}

impl Message for IlcSample {
    const SCHEMA_NAME: &'static str = "vsa.IlcSample";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/IlcSample.json");
}

/// `vsa.IlcIteration`: what one ILC iteration measured (`vsa ilc`, one message per
/// iteration, stamped at the iteration's index in seconds so a plot's time axis counts
/// iterations).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IlcIteration {
    /// The iteration's index, as seconds.
    pub timestamp: Timestamp,
    /// The iteration (0 = the first trial).
    pub iteration: u32,
    /// The time-normalized L1 error averaged over joints, D3.2.2 Fig. 34a (rad); absent when
    /// the trial did not complete.
    #[serde(default, skip_serializing_if = "absent")]
    pub error_rad: Option<f64>,
    /// `1 − error / first error`; absent when the trial did not complete.
    #[serde(default, skip_serializing_if = "absent")]
    pub error_reduction: Option<f64>,
    /// `∫|ff − r⁰| / ∫|r_fb|`, D3.2.2 Fig. 34b; absent without feedback or a complete trial.
    #[serde(default, skip_serializing_if = "absent")]
    pub feedforward_ratio: Option<f64>,
    /// Whether the trial ran to its end.
    pub completed: bool,
    /// `completed`, `interrupted` or `failed at T s: …`.
    pub stop: String,
}

impl Message for IlcIteration {
    const SCHEMA_NAME: &'static str = "vsa.IlcIteration";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/IlcIteration.json");
}

/// `vsa.EnergySample`: one joint at one step of the measured cycle of `vsa energy` (the
/// torque-driven SEA or PEA tracking the desired cycle with the chosen spring, D3.2.2 §3).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergySample {
    /// The step, from the measured cycle's start.
    pub timestamp: Timestamp,
    /// The joint (`joint_1`, …).
    pub joint: Cow<'static, str>,
    /// The desired link position `q_d` (rad).
    pub desired_rad: f64,
    /// The link position `q` (rad).
    pub position_rad: f64,
    /// The link speed `q̇` (rad/s).
    pub velocity_rad_per_sec: f64,
    /// The motor position `θ` (rad); for the PEA the link's.
    pub motor_position_rad: f64,
    /// The motor speed `θ̇` (rad/s); for the PEA the link's.
    pub motor_velocity_rad_per_sec: f64,
    /// The motor torque `τ` (N m).
    pub motor_torque_nm: f64,
    /// The motor power `τ θ̇` (W).
    pub motor_power_w: f64,
    /// The motor current `τ / K_I` (A), eq. (64)'s integrand.
    pub motor_current_a: f64,
}

impl Message for EnergySample {
    const SCHEMA_NAME: &'static str = "vsa.EnergySample";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/EnergySample.json");
}

/// One joint of a [`EnergySummary`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyJoint {
    /// The joint (`joint_1`, …).
    pub joint: Cow<'static, str>,
    /// The spring's stiffness as run (N m/rad): `K̂`, or the qbmove's stiffness at zero
    /// deflection at the chosen preset.
    pub stiffness_nm_per_rad: f64,
    /// The PEA's pre-load `q_e` as run (rad); absent for the SEA.
    #[serde(default, skip_serializing_if = "absent")]
    pub preload_rad: Option<f64>,
    /// The qbmove's preset `d` as run (rad); absent for a linear spring.
    #[serde(default, skip_serializing_if = "absent")]
    pub preset_rad: Option<f64>,
    /// `J₁` computed from the cycle's coefficients at this spring (W² s).
    pub computed_j1: f64,
    /// `J₂` computed from the cycle's coefficients at this spring (N² m² s).
    pub computed_j2: f64,
    /// `J₁` measured over the simulated cycle (W² s).
    pub measured_j1: f64,
    /// `J₂` measured over the simulated cycle (N² m² s).
    pub measured_j2: f64,
    /// The RMS motor current over the simulated cycle, eq. (64) (A).
    pub rms_current_a: f64,
}

/// `vsa.EnergySummary`: what `vsa energy` computed and what its simulated cycle measured
/// (written when the run ends).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergySummary {
    /// The end of the measured cycle.
    pub timestamp: Timestamp,
    /// `sea` or `pea`.
    pub actuation: String,
    /// The index minimized: `j1` or `j2`.
    pub index: String,
    /// `linear` or `qbmove`.
    pub spring: String,
    /// The cycle's period `T` (s).
    pub period_secs: f64,
    /// `1 − Σ J(optimum) / Σ J(rigid)` of the index minimized, computed.
    pub saving_vs_rigid: f64,
    /// The largest `|measured/computed − 1|` over the joints and both indices.
    pub max_relative_deviation: f64,
    /// The largest `|q_d − q|` over the measured cycle (rad).
    pub max_tracking_error_rad: f64,
    /// Per joint.
    pub joints: Vec<EnergyJoint>,
}

impl Message for EnergySummary {
    const SCHEMA_NAME: &'static str = "vsa.EnergySummary";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/EnergySummary.json");
}

/// `vsa.EnergyCostSample`: one point of `vsa energy`'s cost curve, `J₁` and `J₂` of one
/// joint's cycle computed at one spring (the stiffness swept over its range; the PEA's pre-load
/// held at the optimum's), so a plot shows the optimum against the stiffness.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyCostSample {
    /// The start of the run (the curve is computed before the cycle runs).
    pub timestamp: Timestamp,
    /// The joint (`joint_1`, …).
    pub joint: Cow<'static, str>,
    /// The spring's stiffness (N m/rad): `K` for a linear spring, the qbmove's stiffness at zero
    /// deflection at [`preset_rad`](Self::preset_rad).
    pub stiffness_nm_per_rad: f64,
    /// The qbmove's preset `d` (rad); absent for a linear spring.
    #[serde(default, skip_serializing_if = "absent")]
    pub preset_rad: Option<f64>,
    /// The PEA's pre-load `q_e` (rad), held at the optimum's; absent for the SEA.
    #[serde(default, skip_serializing_if = "absent")]
    pub preload_rad: Option<f64>,
    /// `J₁ = ∫(τ θ̇)² dt` of the cycle with this spring (W² s).
    pub computed_j1: f64,
    /// `J₂ = ∫τ² dt` of the cycle with this spring (N² m² s).
    pub computed_j2: f64,
}

impl Message for EnergyCostSample {
    const SCHEMA_NAME: &'static str = "vsa.EnergyCostSample";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/EnergyCostSample.json");
}

/// `vsa.ThrowPlanSample`: one joint of a planned throw (`vsa throw`) at one control step: the
/// link state the iLQR's model predicts and, for the VSA and the SEA, the embedded servo states
/// and the commands held over the step. The commands are absent on the last step (`T`, which
/// only reads).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ThrowPlanSample {
    /// The step's time, from the plan's start.
    pub timestamp: Timestamp,
    /// The arm: `vsa`, `sea` or `rigid`.
    pub variant: Cow<'static, str>,
    /// The joint (`joint_1`, `joint_2`).
    pub joint: Cow<'static, str>,
    /// The planned link angle `q` (rad).
    pub position_rad: f64,
    /// The planned link speed `q̇` (rad/s).
    pub velocity_rad_per_sec: f64,
    /// The planned equilibrium `r` (rad), the servo state; absent for the rigid arm.
    #[serde(default, skip_serializing_if = "absent")]
    pub equilibrium_rad: Option<f64>,
    /// The planned preset `d` (rad), the servo state; absent for the rigid arm.
    #[serde(default, skip_serializing_if = "absent")]
    pub preset_rad: Option<f64>,
    /// The command held over the step (rad): `r*` for the VSA and the SEA, the joint command
    /// `q*` for the rigid arm; absent on the last step.
    #[serde(default, skip_serializing_if = "absent")]
    pub equilibrium_command_rad: Option<f64>,
    /// The preset command `d*` held over the step (rad); absent for the rigid arm and on the
    /// last step.
    #[serde(default, skip_serializing_if = "absent")]
    pub preset_command_rad: Option<f64>,
}

impl Message for ThrowPlanSample {
    const SCHEMA_NAME: &'static str = "vsa.ThrowPlanSample";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/ThrowPlanSample.json");
}

/// `vsa.ThrowSummary`: one arm of `vsa throw` (the best of its starts): the planned release
/// distance and, for the arms executed on the simulator, what the execution reached.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ThrowSummary {
    /// The release time `T`.
    pub timestamp: Timestamp,
    /// The arm: `vsa`, `sea` or `rigid`.
    pub variant: Cow<'static, str>,
    /// `simulator` (the plan executed open loop) or `kinematic` (the rigid arm: no simulator).
    pub execution: Cow<'static, str>,
    /// The planned release distance (m), signed, forward positive.
    pub planned_distance_m: f64,
    /// The executed release distance (m); absent for the rigid arm or a failed execution.
    #[serde(default, skip_serializing_if = "absent")]
    pub executed_distance_m: Option<f64>,
    /// The RMS difference of the executed link angles from the plan's (rad).
    #[serde(default, skip_serializing_if = "absent")]
    pub rms_link_error_rad: Option<f64>,
    /// The largest executed motor speed `max |ṁ₁,₂|` over both joints (rad/s).
    #[serde(default, skip_serializing_if = "absent")]
    pub max_motor_speed_rad_per_sec: Option<f64>,
    /// The largest `ω·h` along the plan: the arm's fastest natural frequency at each planned
    /// state times the control period (0 for the rigid arm, stepped exactly).
    pub max_omega_h: f64,
    /// Whether `max_omega_h` is within the planner's RK4 stability bound 2.8 (if not, the
    /// planned distance is an artifact of the model blowing up).
    pub within_stability_bound: bool,
    /// The motors' speed limit (rad/s).
    pub motor_speed_limit_rad_per_sec: f64,
    /// The SEA's frozen preset (rad).
    #[serde(default, skip_serializing_if = "absent")]
    pub preset_rad: Option<f64>,
    /// The VSA's largest planned preset (rad).
    #[serde(default, skip_serializing_if = "absent")]
    pub max_preset_rad: Option<f64>,
    /// The best start's iLQR iterations.
    pub iterations: u64,
    /// Iterations over every start.
    pub total_iterations: u64,
    /// Starts tried.
    pub starts: u64,
    /// The best start, in words.
    pub start: String,
    /// Why the best start's iLQR stopped.
    pub stop: String,
}

impl Message for ThrowSummary {
    const SCHEMA_NAME: &'static str = "vsa.ThrowSummary";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/ThrowSummary.json");
}
