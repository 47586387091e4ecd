//! Running `vsa throw`: plan each arm with the core's multi-start iLQR
//! ([`vsa_core::control::throw::arm`]), execute the VSA's and the best SEA's plans open loop on
//! the simulator through `hal::Actuator`, and record plans, executed states and summaries into
//! one log.
//!
//! # Planning
//! - **SEA**: one plan per preset of `sea_presets` (each the best of the three equilibrium
//!   guesses); the best distance is the SEA's, every preset's is reported.
//! - **VSA**: the preset guesses `[0.5·d_max, d_max]` (three equilibrium guesses each) and, when
//!   the SEA ran, a warm start from the best SEA plan's commands.
//! - **Rigid**: `q = m` with the motors' speed bound, three guesses. It is a kinematic
//!   calculation (the joint *is* the motor): nothing to execute on the simulator.
//!
//! Progress is reported **per start** (the core's planner has no per-iteration hook): its
//! iLQR iterations, cost, stop reason and distance ([`StartReport`]).
//!
//! # Execution
//! The simulated arm is the core's [`VsaPlant`] of the same
//! [`PlanarArm`](vsa_core::model::arm::PlanarArm)
//! ([`ThrowArm::planar_arm`](vsa_core::control::throw::arm::ThrowArm::planar_arm)) with servo actuation of `κ = α_r` (equilibrium) and `κ = α_d`
//! (preset), starting where the plan starts ([`ThrowArm::vsa_start`](vsa_core::control::throw::arm::ThrowArm::vsa_start)). Each control period `h =
//! T/steps` the plan's command `u_k = (r₁*, d₁*, r₂*, d₂*)` is sent as
//! `JointCommand::EquilibriumPreset` per joint and held; the plant integrates with RK4 at
//! `dt_secs` (default `min(1 ms, h)`), the servos in closed form. The joint states read at the
//! ticks `k·h` give the RMS link-angle difference from the plan and, at `T`, the executed
//! release distance. The motor speeds `ṁ₁,₂ = ṙ ± ḋ` are the servo states' rates, sampled at
//! every integration step.
//!
//! Each tick's timing (`/throw/<variant>/loop_timing`, `vsa.LoopTiming`) is measured on the
//! simulator's clock as the core's loop measures it: the tick's start against the previous
//! tick's and against its deadline `k·h`, the read, the command's lookup in the plan (the
//! control) and the write. The simulated clock moves only when the loop waits, so the period is
//! `h` and every part 0 s. (The loop is not the core's: it waits in integration steps between
//! ticks to sample the servos' rates.)

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use vsa_core::control::ilqr::{IlqrWorkspace, Stop};
use vsa_core::control::throw::arm::{
    Guess, PlanEvent, Start, ThrowError, ThrowPlanReport, Variant, plan_rigid, plan_vsa,
};
use vsa_core::disturbance::Impact;
use vsa_core::hal::{Actuator, Clock, Interval, JointCommand, JointState};
use vsa_core::model::actuation::Actuation;
use vsa_core::model::arm::ArmPlant;
use vsa_core::model::discrete::ModelError;
use vsa_core::model::plant::VsaPlant;
use vsa_core::model::spring::{QbmoveSpring, Spring};
use vsa_log::topics::{self, Device, JOINT_STATES, STIFFNESS, Topic};
use vsa_log::{
    Channel, ConfigRecord, JointStates, Log, LogLevel, LoopTiming, Recorder, Stiffness,
    ThrowPlanSample, ThrowSummary, Timestamp, WriteError,
};
use vsa_sim::{Sim, SimConfig};

use super::config::{Resolved, ThrowVariant};

/// State and command sizes of the VSA/SEA plan, and of the rigid arm's.
const NX: usize = 12;
const NU: usize = 4;
const NX_RIGID: usize = 4;
const NU_RIGID: usize = 2;

/// Why `vsa throw` could not plan, run or record (the simulator failing during an execution is
/// not one of these: it is that arm's outcome in the report).
#[derive(Debug, thiserror::Error)]
pub enum ThrowRunError {
    /// The output file cannot be created (nothing was planned).
    #[error("cannot create the log {}", path.display())]
    Output {
        /// The path.
        path: PathBuf,
        /// Why.
        source: WriteError,
    },
    /// The plot's folder does not exist (nothing was planned).
    #[error("cannot write the plot {}: its folder does not exist", path.display())]
    PlotPath {
        /// The path.
        path: PathBuf,
    },
    /// A planner refused the problem or found no finite plan.
    #[error("planning the {variant} throw")]
    Plan {
        /// The arm.
        variant: &'static str,
        /// Why.
        source: ThrowError,
    },
    /// The simulator refused its configuration.
    #[error("the simulator: {0}")]
    Sim(#[from] vsa_sim::SimError),
    /// The arm's model refused its values.
    #[error(transparent)]
    Config(#[from] vsa_core::ConfigError),
    /// Writing the log failed.
    #[error(transparent)]
    Record(#[from] WriteError),
    /// The configuration could not be written as TOML into the log's metadata.
    #[error("cannot encode the resolved configuration as TOML for the log's config record")]
    EncodeConfig(#[from] toml::ser::Error),
    /// Drawing the PNG failed.
    #[error("cannot draw the plot {}: {message}", path.display())]
    Plot {
        /// The path.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// One start of a multi-start plan, done (the progress the planner reports).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StartReport {
    /// The arm.
    pub variant: &'static str,
    /// The SEA's frozen preset (rad).
    pub preset_rad: Option<f64>,
    /// The start's index within its multi-start.
    pub index: usize,
    /// Starts of this multi-start.
    pub starts: usize,
    /// The start, in words.
    pub start: String,
    /// The iLQR's accepted iterations.
    pub iterations: usize,
    /// The cost at the start's end.
    pub cost: f64,
    /// Why the iLQR stopped.
    pub stop: String,
    /// The start's release distance (m).
    pub distance_m: f64,
    /// Its commands' distance with the integration step refined (m).
    pub refined_distance_m: f64,
    /// Whether the two agree (else the start exploits the integrator's error and is rejected:
    /// it cannot be the best).
    pub accurate: bool,
}

impl StartReport {
    /// One line for a terminal or the log.
    pub fn line(&self) -> String {
        let which = match self.preset_rad {
            Some(p) => format!("{} d = {p:.4} rad", self.variant),
            None => self.variant.to_owned(),
        };
        let rejected = if self.accurate {
            String::new()
        } else {
            format!(
                "; rejected: {:.4} m with the step refined (the plan exploits the integrator's error)",
                self.refined_distance_m
            )
        };
        format!(
            "{which}: start {}/{} ({}): {} iterations, cost {:.6}, {}, distance {:.4} m{rejected}",
            self.index + 1,
            self.starts,
            self.start,
            self.iterations,
            self.cost,
            self.stop,
            self.distance_m
        )
    }
}

/// One iLQR iteration of one start, as [`run`] reports it (progress per iteration).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IterationReport {
    /// The arm.
    pub variant: &'static str,
    /// The SEA's frozen preset (rad).
    pub preset_rad: Option<f64>,
    /// The start's index within its multi-start.
    pub start_index: usize,
    /// Starts of this multi-start.
    pub starts: usize,
    /// The iteration (from 1).
    pub iteration: usize,
    /// The cost after it (`−d` plus the regularization).
    pub cost: f64,
    /// The accepted step size (0: rejected, the regularization is raised).
    pub step: f64,
    /// The relative projected gradient before it.
    pub projected_gradient_relative: f64,
}

impl IterationReport {
    /// One line for a terminal.
    pub fn line(&self) -> String {
        let which = match self.preset_rad {
            Some(p) => format!("{} d = {p:.4} rad", self.variant),
            None => self.variant.to_owned(),
        };
        format!(
            "{which}: start {}/{} iteration {}: cost {:.6}, step {:.3}, projected gradient {:.1e}",
            self.start_index + 1,
            self.starts,
            self.iteration,
            self.cost,
            self.step,
            self.projected_gradient_relative
        )
    }
}

/// What [`run`] reports while it plans.
#[derive(Clone, Copy, Debug)]
pub enum ThrowProgress<'a> {
    /// An iteration of a start.
    Iteration(&'a IterationReport),
    /// A start's end.
    Start(&'a StartReport),
}

/// The stop reason in words.
pub fn stop_label(stop: &Stop<ModelError>) -> String {
    match stop {
        Stop::ConvergedGradient => "converged (gradient)".into(),
        Stop::ConvergedCost => "converged (cost)".into(),
        Stop::MaxIterations => "max iterations".into(),
        Stop::LineSearchFailed { iteration } => {
            format!("line search failed at iteration {iteration}")
        }
        Stop::RegularizationLimit { iteration, step } => {
            format!("regularization limit at iteration {iteration}, step {step}")
        }
        Stop::NonFinite {
            iteration, step, ..
        } => format!("non-finite value at iteration {iteration}, step {step}"),
        Stop::Diverged { iteration, .. } => format!("diverged at iteration {iteration}"),
        Stop::Model {
            iteration,
            step,
            error,
        } => format!("model error at iteration {iteration}, step {step}: {error}"),
    }
}

/// A start in words.
pub fn start_label(start: &Start) -> String {
    match start {
        Start::Guess { guess, preset_rad } => {
            let g = match guess {
                Guess::Hold => "hold",
                Guess::Forward => "forward",
                Guess::BackThenForward => "back then forward",
            };
            format!("{g}, preset {preset_rad:.4} rad")
        }
        Start::Warm => "warm start from the best SEA plan".into(),
    }
}

/// A planned arm: its report and trajectory.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The arm.
    pub variant: ThrowVariant,
    /// The SEA's preset.
    pub preset_rad: Option<f64>,
    /// The planner's report.
    pub report: ThrowPlanReport,
    /// States, `(steps+1)·12` (VSA, SEA) or `(steps+1)·4` (rigid).
    pub x: Vec<f64>,
    /// Commands, `steps·4` or `steps·2`.
    pub u: Vec<f64>,
    /// The largest `ω·h` along the plan ([`stability`]); 0 for the rigid arm (exact steps).
    pub max_omega_h: f64,
}

/// The largest `ω_k·h` along a VSA/SEA plan's states, with `ω_k = √(σ_max,k · tr M(q_k)⁻¹)` the
/// arm's fastest natural frequency at step `k` (`σ_max,k` the stiffer spring at its planned
/// deflection `q − r` and preset `d`): the planner steps the arm with one RK4 step per control
/// period, which is stable for `ω·h ≤ 2.8` only. A plan beyond it went through a numerical
/// blow-up of the planner's model (its distance is not a throw the arm can make).
pub fn stability(r: &Resolved, x: &[f64]) -> f64 {
    let Ok(arm) = r.arm.planar_arm() else {
        return f64::NAN;
    };
    let spring = r.arm.spring;
    let h = r.h_secs();
    let mut worst = 0.0_f64;
    for s in x.chunks_exact(NX) {
        let q = nalgebra::SVector::<f64, 2>::new(s[0], s[1]);
        let sigma = (0..2)
            .map(|i| spring.stiffness(s[i] - s[4 + 4 * i], s[6 + 4 * i].max(0.0)))
            .fold(0.0_f64, f64::max);
        let trace = arm
            .mass_matrix(&q)
            .try_inverse()
            .map_or(f64::INFINITY, |m| m.trace());
        let w = (sigma * trace).sqrt() * h;
        // NaN (a blown-up state) counts as beyond any bound.
        worst = if w.is_nan() {
            f64::INFINITY
        } else {
            worst.max(w)
        };
    }
    worst
}

/// Whether `max_omega_h` is within RK4's stability bound.
pub fn stable(max_omega_h: f64) -> bool {
    max_omega_h <= vsa_core::integrate::RK4_OMEGA_DT_MAX
}

impl Plan {
    fn nx(&self) -> usize {
        if self.variant == ThrowVariant::Rigid {
            NX_RIGID
        } else {
            NX
        }
    }

    /// `(q₁, q₂, q̇₁, q̇₂)` at step `k`.
    pub fn link(&self, k: usize) -> [f64; 4] {
        let s = &self.x[k * self.nx()..];
        [s[0], s[1], s[2], s[3]]
    }

    /// The presets `(d₁, d₂)` at step `k` (servo states; `None` for the rigid arm).
    pub fn presets(&self, k: usize) -> Option<[f64; 2]> {
        (self.variant != ThrowVariant::Rigid).then(|| {
            let s = &self.x[k * NX..];
            [s[6], s[10]]
        })
    }
}

/// One SEA preset's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PresetResult {
    /// The frozen preset (rad).
    pub preset_rad: f64,
    /// Its planned release distance (m).
    pub distance_m: f64,
    /// The best start's iterations.
    pub iterations: usize,
    /// Why the best start's iLQR stopped.
    pub stop: String,
    /// The largest `ω·h` along the plan ([`stability`]).
    pub max_omega_h: f64,
    /// Whether it is within RK4's stability bound 2.8 (if not, the distance is an artifact of
    /// the planner's model blowing up).
    pub within_stability_bound: bool,
}

/// What one arm planned and, for the VSA and the SEA, what its execution reached.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VariantReport {
    /// The release distance (m): the executed one for the VSA and the SEA (`null` if the
    /// execution did not reach `T`), the planned (kinematic) one for the rigid arm.
    pub distance_m: Option<f64>,
    /// The planned release distance (m).
    pub planned_distance_m: f64,
    /// `simulator` or `kinematic`.
    pub execution: &'static str,
    /// The RMS difference of the executed link angles from the plan's, over every tick and
    /// both joints (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_link_error_rad: Option<f64>,
    /// The largest executed `|ṁ₁,₂|` (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_motor_speed_rad_per_sec: Option<f64>,
    /// The execution's end: `completed`, `interrupted` or `failed at T s: …`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub execution_stop: Option<String>,
    /// The best start's iLQR iterations.
    pub iterations: usize,
    /// Iterations over every start (for the SEA: every preset's).
    pub total_iterations: usize,
    /// Starts tried (for the SEA: every preset's).
    pub starts: usize,
    /// The best start.
    pub start: String,
    /// Why its iLQR stopped.
    pub stop: String,
    /// The largest `ω·h` along the plan ([`stability`]; 0 for the rigid arm, stepped exactly).
    pub max_omega_h: f64,
    /// Whether the plan stays within the planner's RK4 stability bound `ω·h ≤ 2.8`; if not,
    /// its planned distance is an artifact of the model blowing up (raise `steps`).
    pub within_stability_bound: bool,
    /// The VSA's largest planned preset (rad): the servo state `d`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_preset_rad: Option<f64>,
    /// The VSA's largest preset command `d*` (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_preset_command_rad: Option<f64>,
    /// The SEA's best preset (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset_rad: Option<f64>,
    /// Every SEA preset's result.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub presets: Option<Vec<PresetResult>>,
}

/// The bandwidths in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BandwidthReport {
    /// `bound`, `per-coordinate`, `paper` or `fixed`.
    pub kind: &'static str,
    /// `α_r` (1/s).
    pub equilibrium_per_sec: f64,
    /// `α_d` (1/s).
    pub preset_per_sec: f64,
}

/// What `vsa throw` planned and executed (printed by `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct ThrowReport {
    /// `throw`.
    pub experiment: &'static str,
    /// The VSA.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vsa: Option<VariantReport>,
    /// The best SEA.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sea: Option<VariantReport>,
    /// The rigid arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rigid: Option<VariantReport>,
    /// The servo bandwidths.
    pub bandwidths: BandwidthReport,
    /// The largest motor speed any plan can reach under them (rad/s).
    pub motor_speed_bound_rad_per_sec: f64,
    /// The motors' limit (rad/s).
    pub motor_speed_limit_rad_per_sec: f64,
    /// `T` (s).
    pub horizon_secs: f64,
    /// Control periods.
    pub steps: usize,
    /// The simulator's integration step (s).
    pub dt_secs: f64,
    /// Every start of every plan, in order.
    pub progress: Vec<StartReport>,
    /// Planning and execution wall time (s).
    pub compute_secs: f64,
    /// Whether every part ran (every plan, every execution to `T`).
    pub completed: bool,
    /// Whether the stop flag ended the run.
    pub interrupted: bool,
    /// `completed`, `interrupted` or what failed.
    pub stop: String,
    /// The log.
    pub out: PathBuf,
    /// The plot.
    pub plot: PathBuf,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

/// The topics of `vsa throw`'s log for one arm.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VariantTopics {
    /// `/throw/<variant>/plan`: the plan, per joint and step.
    pub plan: Topic<ThrowPlanSample>,
    /// `/throw/<variant>/sim/joint_<n>/joint_states`: the executed joint states every tick.
    pub joint_states: [Topic<JointStates>; 2],
    /// `/throw/<variant>/sim/joint_<n>/stiffness`: commanded and actual stiffness every tick.
    pub stiffness: [Topic<Stiffness>; 2],
    /// `/throw/<variant>/loop_timing`: every tick's timing on the simulator's clock.
    pub loop_timing: Topic<LoopTiming>,
}

impl VariantTopics {
    /// The topics of `variant`.
    pub fn new(variant: ThrowVariant) -> Self {
        let scope = format!("/throw/{}", variant.name());
        let dev = |j: u32| Device::Sim { joint: j };
        Self {
            plan: Topic::new(format!("{scope}/plan")),
            joint_states: [1, 2].map(|j| topics::device_topic(dev(j), JOINT_STATES).scoped(&scope)),
            stiffness: [1, 2].map(|j| topics::device_topic(dev(j), STIFFNESS).scoped(&scope)),
            loop_timing: Topic::new(format!("{scope}/loop_timing")),
        }
    }
}

/// `/throw/summary`: one `vsa.ThrowSummary` per arm.
pub fn summary_topic() -> Topic<ThrowSummary> {
    Topic::new("/throw/summary")
}

fn log_line(level: LogLevel, t_ns: u64, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(t_ns),
        level,
        message,
        name: "vsa throw".into(),
        file: file!().into(),
        line: line!(),
    }
}

/// The iLQR's buffers for one horizon.
struct Buffers {
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    ff: Vec<f64>,
    xt: Vec<f64>,
    ut: Vec<f64>,
}

impl Buffers {
    fn new(n: usize, nx: usize, nu: usize) -> Self {
        Self {
            x: vec![0.0; (n + 1) * nx],
            u: vec![0.0; n * nu],
            gains: vec![0.0; n * nu * nx],
            ff: vec![0.0; n * nu],
            xt: vec![0.0; (n + 1) * nx],
            ut: vec![0.0; n * nu],
        }
    }

    fn ws(&mut self) -> IlqrWorkspace<'_> {
        IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        }
    }
}

/// A progress callback for the core's planner that collects [`StartReport`]s and passes each
/// to `sink`.
fn reporter<'a>(
    variant: &'static str,
    preset_rad: Option<f64>,
    starts: usize,
    out: &'a mut Vec<StartReport>,
    sink: &'a mut dyn FnMut(ThrowProgress<'_>),
) -> impl FnMut(PlanEvent<'_>) + 'a {
    move |e| match e {
        PlanEvent::Iteration {
            start_index,
            progress,
        } => sink(ThrowProgress::Iteration(&IterationReport {
            variant,
            preset_rad,
            start_index,
            starts,
            iteration: progress.iteration,
            cost: progress.cost,
            step: progress.step,
            projected_gradient_relative: progress.projected_gradient_relative,
        })),
        PlanEvent::Start {
            index,
            start,
            report,
            distance_m,
            refined_distance_m,
            accurate,
        } => {
            let s = StartReport {
                variant,
                preset_rad,
                index,
                starts,
                start: start_label(start),
                iterations: report.iterations,
                cost: report.cost,
                stop: stop_label(&report.stop),
                distance_m,
                refined_distance_m,
                accurate,
            };
            sink(ThrowProgress::Start(&s));
            out.push(s);
        }
    }
}

/// Every plan of `r` (the SEA's presets, the VSA, the rigid arm; see the [module docs](self)),
/// with each start reported to `on_start` and collected in `progress`. Stops between plans when
/// `stop` is set (the plans made so far are returned).
pub fn plan_all(
    r: &Resolved,
    stop: &AtomicBool,
    progress: &mut Vec<StartReport>,
    on_start: &mut dyn FnMut(ThrowProgress<'_>),
) -> Result<(Vec<Plan>, Vec<Plan>), ThrowRunError> {
    let n = r.config.steps;
    let opts = r.ilqr();
    let mut buf = Buffers::new(n, NX, NU);
    let mut sea: Vec<Plan> = Vec::new();
    let mut out: Vec<Plan> = Vec::new();
    if r.variants.contains(&ThrowVariant::Sea) {
        for &p in &r.sea_presets {
            if stop.load(Ordering::Relaxed) {
                return Ok((out, sea));
            }
            let problem = r.problem(Variant::Sea { preset_rad: p });
            let (mut bx, mut bu) = (vec![0.0; (n + 1) * NX], vec![0.0; n * NU]);
            let mut cb = reporter("sea", Some(p), 3, progress, on_start);
            let report = match plan_vsa(
                &problem,
                &opts,
                &[p],
                None,
                &mut buf.ws(),
                &mut bx,
                &mut bu,
                Some(&mut cb),
            ) {
                Ok(report) => report,
                // Every start of this preset failed the refinement check: the preset is left
                // out (its starts are in the progress lines); the others still compete.
                Err(ThrowError::NoAccuratePlan { .. }) => continue,
                Err(source) => {
                    return Err(ThrowRunError::Plan {
                        variant: "sea",
                        source,
                    });
                }
            };
            let max_omega_h = stability(r, &bx);
            sea.push(Plan {
                variant: ThrowVariant::Sea,
                preset_rad: Some(p),
                report,
                x: bx,
                u: bu,
                max_omega_h,
            });
        }
    }
    // The best SEA among the plans within the planner's stability bound (if none is, the best
    // of all, flagged in the report).
    let best_of = |only_stable: bool| {
        sea.iter()
            .filter(|p| !only_stable || stable(p.max_omega_h))
            .max_by(|a, b| a.report.distance_m.total_cmp(&b.report.distance_m))
            .cloned()
    };
    let best_sea = best_of(true).or_else(|| best_of(false));
    if r.variants.contains(&ThrowVariant::Vsa) && !stop.load(Ordering::Relaxed) {
        let d_max = r.arm.spring.preset_max_rad;
        let guesses = [0.5 * d_max, d_max];
        let warm = best_sea.as_ref().map(|p| p.u.as_slice());
        let starts = 3 * guesses.len() + usize::from(warm.is_some());
        let problem = r.problem(Variant::Vsa);
        let (mut bx, mut bu) = (vec![0.0; (n + 1) * NX], vec![0.0; n * NU]);
        let mut cb = reporter("vsa", None, starts, progress, on_start);
        let report = plan_vsa(
            &problem,
            &opts,
            &guesses,
            warm,
            &mut buf.ws(),
            &mut bx,
            &mut bu,
            Some(&mut cb),
        )
        .map_err(|source| ThrowRunError::Plan {
            variant: "vsa",
            source,
        })?;
        let max_omega_h = stability(r, &bx);
        out.push(Plan {
            variant: ThrowVariant::Vsa,
            preset_rad: None,
            report,
            x: bx,
            u: bu,
            max_omega_h,
        });
    }
    if let Some(b) = best_sea {
        out.push(b);
    }
    if r.variants.contains(&ThrowVariant::Rigid) && !stop.load(Ordering::Relaxed) {
        let mut rb = Buffers::new(n, NX_RIGID, NU_RIGID);
        let problem = r.problem(Variant::Vsa);
        let (mut bx, mut bu) = (vec![0.0; (n + 1) * NX_RIGID], vec![0.0; n * NU_RIGID]);
        let mut cb = reporter("rigid", None, 3, progress, on_start);
        let report = plan_rigid(
            &problem,
            &opts,
            None,
            &mut rb.ws(),
            &mut bx,
            &mut bu,
            Some(&mut cb),
        )
        .map_err(|source| ThrowRunError::Plan {
            variant: "rigid",
            source,
        })?;
        out.push(Plan {
            variant: ThrowVariant::Rigid,
            preset_rad: None,
            report,
            x: bx,
            u: bu,
            max_omega_h: 0.0,
        });
    }
    Ok((out, sea))
}

/// What executing one plan on the simulator reached.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Execution {
    /// The release distance at `T` (m); `None` if the run did not reach `T`.
    pub distance_m: Option<f64>,
    /// RMS link-angle difference from the plan over the ticks read (rad).
    pub rms_link_error_rad: f64,
    /// The largest `|ṁ₁,₂|` (rad/s).
    pub max_motor_speed_rad_per_sec: f64,
    /// Every tick's time (s) and `(q₁, q₂, q̇₁, q̇₂, d₁, d₂)`.
    pub samples: Vec<(f64, [f64; 6])>,
    /// Whether every tick ran.
    pub completed: bool,
    /// Whether the stop flag ended it.
    pub interrupted: bool,
    /// `completed`, `interrupted` or `failed at T s: …`.
    pub stop: String,
}

/// The simulated arm for `plan`: the planner's arm, servo actuation at the bandwidths, at rest
/// where the plan starts.
pub fn simulator(
    r: &Resolved,
    plan: &Plan,
) -> Result<Sim<ArmPlant<2, QbmoveSpring>, 2>, ThrowRunError> {
    let arm = r.arm.planar_arm()?;
    let eq = Actuation::new(Some(r.bandwidths.equilibrium_per_sec), None)?;
    let pr = Actuation::new(Some(r.bandwidths.preset_per_sec), None)?;
    let variant = match plan.preset_rad {
        Some(p) => Variant::Sea { preset_rad: p },
        None => Variant::Vsa,
    };
    let x0 = r.arm.vsa_start(variant);
    let plant = VsaPlant::at_rest(arm, eq, pr, [x0[4], x0[8]], [x0[6], x0[10]]);
    let m = r.arm.motor_limit_rad;
    let config = SimConfig {
        dt_secs: r.dt_secs,
        counts_per_turn: None,
        max_deflection_rad: SimConfig::default().max_deflection_rad,
        motor_range_rad: Interval::new(-m, m),
    };
    Ok(Sim::arm(plant, config, Impact::NONE)?)
}

struct ExecChannels {
    joint_states: [Channel<JointStates>; 2],
    stiffness: [Channel<Stiffness>; 2],
    loop_timing: Channel<LoopTiming>,
}

/// Execute `plan` (VSA or SEA) open loop on the simulator, recording every tick.
fn execute(
    r: &Resolved,
    plan: &Plan,
    rec: &mut Recorder,
    ch: &ExecChannels,
    stop: &AtomicBool,
) -> Result<Execution, ThrowRunError> {
    let mut sim = simulator(r, plan)?;
    let n = r.config.steps;
    let h_ns = ((r.h_secs() * 1e9).round() as u64).max(1);
    let dt_ns = ((r.dt_secs * 1e9).round() as u64).max(1);
    let subs = h_ns.div_ceil(dt_ns).max(1);
    let spring = r.arm.spring;
    let release = r.arm.release()?;
    let mut exec = Execution::default();
    let mut states = [JointState::default(); 2];
    let mut sq = 0.0;
    let mut count = 0usize;
    let mut fail: Option<(u64, String)> = None;
    let mut max_speed = 0.0_f64;
    let mut track = |sim: &Sim<ArmPlant<2, QbmoveSpring>, 2>| {
        let p = sim.plant();
        for i in 0..2 {
            let (rd, dd) = (p.equilibrium[i].rate, p.stiffness[i].rate);
            max_speed = max_speed.max((rd + dd).abs()).max((rd - dd).abs());
        }
    };
    if let Err(e) = sim.set_enabled(true) {
        fail = Some((0, e.to_string()));
    }
    track(&sim);
    let mut last = None;
    let mut previous_start_ns: Option<u64> = None;
    let secs = |ns: u64| ns as f64 * 1e-9;
    for k in 0..=n {
        if fail.is_some() {
            break;
        }
        if stop.load(Ordering::Relaxed) {
            exec.interrupted = true;
            break;
        }
        let t_ns = k as u64 * h_ns;
        let started_ns = sim.now_ns();
        if let Err(e) = sim.read(&mut states) {
            fail = Some((t_ns, e.to_string()));
            break;
        }
        let read_ns = sim.now_ns();
        let cmd = (k < n).then(|| {
            let u = &plan.u[k * NU..(k + 1) * NU];
            [
                JointCommand::EquilibriumPreset {
                    equilibrium_rad: u[0],
                    preset_rad: u[1],
                },
                JointCommand::EquilibriumPreset {
                    equilibrium_rad: u[2],
                    preset_rad: u[3],
                },
            ]
        });
        let control_ns = sim.now_ns();
        let planned = plan.link(k);
        let ts = Timestamp::from_ns(t_ns);
        let p = sim.plant();
        for (i, s) in states.iter().enumerate() {
            sq += (s.shaft_rad - planned[i]).powi(2);
            count += 1;
            let (r_i, d_i) = (s.equilibrium_rad(), s.preset_rad());
            let (rd, dd) = (p.equilibrium[i].rate, p.stiffness[i].rate);
            let joints = vec![
                vsa_log::JointState::named("shaft")
                    .position(s.shaft_rad)
                    .velocity(s.shaft_rad_per_sec)
                    .effort(-spring.torque(s.shaft_rad - r_i, d_i)),
                vsa_log::JointState::named("motor_1")
                    .position(s.motor_1_rad)
                    .velocity(rd + dd),
                vsa_log::JointState::named("motor_2")
                    .position(s.motor_2_rad)
                    .velocity(rd - dd),
            ];
            rec.write(
                ch.joint_states[i],
                t_ns,
                &JointStates {
                    timestamp: ts,
                    joints,
                },
            )?;
            let c = cmd.map(|c| match c[i] {
                JointCommand::EquilibriumPreset {
                    equilibrium_rad,
                    preset_rad,
                } => (equilibrium_rad, preset_rad),
                other => (other.equilibrium_rad(), d_i),
            });
            rec.write(
                ch.stiffness[i],
                t_ns,
                &Stiffness {
                    timestamp: ts,
                    joint: Cow::Owned(format!("joint_{}", i + 1)),
                    commanded_stiffness_nm_per_rad: c.map(|c| spring.stiffness(0.0, c.1)),
                    actual_stiffness_nm_per_rad: s.stiffness_nm_per_rad,
                    commanded_equilibrium_rad: c.map(|c| c.0),
                    equilibrium_rad: r_i,
                    deflection_rad: s.deflection_rad(),
                    preset_rad: d_i,
                    stiffness_fraction: (d_i / spring.preset_max_rad).clamp(0.0, 1.0),
                },
            )?;
        }
        let [a, b] = states;
        exec.samples.push((
            t_ns as f64 * 1e-9,
            [
                a.shaft_rad,
                b.shaft_rad,
                a.shaft_rad_per_sec,
                b.shaft_rad_per_sec,
                a.preset_rad(),
                b.preset_rad(),
            ],
        ));
        last = Some((k, states));
        let write_start_ns = sim.now_ns();
        if let Some(cmd) = &cmd
            && let Err(e) = sim.command(cmd)
        {
            fail = Some((t_ns, e.to_string()));
            break;
        }
        let end_ns = sim.now_ns();
        let commanded = cmd.is_some();
        rec.write(
            ch.loop_timing,
            t_ns,
            &LoopTiming {
                timestamp: ts,
                tick: k as u64,
                period_secs: previous_start_ns.map(|p| secs(started_ns.saturating_sub(p))),
                late_secs: secs(started_ns.saturating_sub(t_ns)),
                read_secs: secs(read_ns.saturating_sub(started_ns)),
                control_secs: if commanded {
                    secs(control_ns.saturating_sub(read_ns))
                } else {
                    0.0
                },
                write_secs: if commanded {
                    secs(end_ns.saturating_sub(write_start_ns))
                } else {
                    0.0
                },
                overrun: end_ns > t_ns + h_ns,
            },
        )?;
        previous_start_ns = Some(started_ns);
        if !commanded {
            break;
        }
        for j in 1..=subs {
            sim.wait_until_ns(t_ns + (j * h_ns / subs));
            track(&sim);
        }
    }
    let _ = sim.set_enabled(false);
    exec.rms_link_error_rad = if count > 0 {
        (sq / count as f64).sqrt()
    } else {
        0.0
    };
    exec.max_motor_speed_rad_per_sec = max_speed;
    exec.completed = fail.is_none() && !exec.interrupted && last.is_some_and(|(k, _)| k == n);
    if exec.completed
        && let Some((_, [a, b])) = last
    {
        let d = release.distance(
            &[a.shaft_rad, b.shaft_rad],
            &[a.shaft_rad_per_sec, b.shaft_rad_per_sec],
        );
        exec.distance_m = d.is_finite().then_some(d);
    }
    exec.stop = match (&fail, exec.interrupted) {
        (Some((t, e)), _) => format!("failed at {:.3} s: {e}", *t as f64 * 1e-9),
        (None, true) => "interrupted".into(),
        (None, false) if exec.completed => "completed".into(),
        (None, false) => "incomplete".into(),
    };
    Ok(exec)
}

/// Write `plan` into the log: one `vsa.ThrowPlanSample` per joint and step.
fn write_plan(
    rec: &mut Recorder,
    ch: Channel<ThrowPlanSample>,
    plan: &Plan,
    h_ns: u64,
    n: usize,
) -> Result<(), WriteError> {
    let name = plan.variant.name();
    for k in 0..=n {
        let t_ns = k as u64 * h_ns;
        let link = plan.link(k);
        for i in 0..2 {
            let (eq, pr, ec, pc) = if plan.variant == ThrowVariant::Rigid {
                let c = (k < n).then(|| plan.u[k * NU_RIGID + i]);
                (None, None, c, None)
            } else {
                let s = &plan.x[k * NX..];
                let c = (k < n).then(|| {
                    let u = &plan.u[k * NU..];
                    (u[2 * i], u[2 * i + 1])
                });
                (
                    Some(s[4 + 4 * i]),
                    Some(s[6 + 4 * i].max(0.0)),
                    c.map(|c| c.0),
                    c.map(|c| c.1.max(0.0)),
                )
            };
            rec.write(
                ch,
                t_ns,
                &ThrowPlanSample {
                    timestamp: Timestamp::from_ns(t_ns),
                    variant: name.into(),
                    joint: Cow::Owned(format!("joint_{}", i + 1)),
                    position_rad: link[i],
                    velocity_rad_per_sec: link[2 + i],
                    equilibrium_rad: eq,
                    preset_rad: pr,
                    equilibrium_command_rad: ec,
                    preset_command_rad: pc,
                },
            )?;
        }
    }
    Ok(())
}

fn variant_report(plan: &Plan, exec: Option<&Execution>, sea: &[Plan], n: usize) -> VariantReport {
    let rep = &plan.report;
    let is_sea = plan.variant == ThrowVariant::Sea;
    let max_preset = (plan.variant == ThrowVariant::Vsa).then(|| {
        (0..=n)
            .filter_map(|k| plan.presets(k))
            .fold(0.0_f64, |m, d| m.max(d[0]).max(d[1]))
    });
    let max_preset_command = (plan.variant == ThrowVariant::Vsa).then(|| {
        (0..n).fold(0.0_f64, |m, k| {
            m.max(plan.u[k * NU + 1]).max(plan.u[k * NU + 3])
        })
    });
    let (total_iterations, starts) = if is_sea {
        sea.iter().fold((0, 0), |(a, b), p| {
            (a + p.report.total_iterations, b + p.report.starts)
        })
    } else {
        (rep.total_iterations, rep.starts)
    };
    VariantReport {
        distance_m: match exec {
            Some(e) => e.distance_m,
            None => Some(rep.distance_m),
        },
        planned_distance_m: rep.distance_m,
        execution: if exec.is_some() {
            "simulator"
        } else {
            "kinematic"
        },
        rms_link_error_rad: exec.map(|e| e.rms_link_error_rad),
        max_motor_speed_rad_per_sec: exec.map(|e| e.max_motor_speed_rad_per_sec),
        execution_stop: exec.map(|e| e.stop.clone()),
        iterations: rep.report.iterations,
        total_iterations,
        starts,
        start: start_label(&rep.start),
        stop: stop_label(&rep.report.stop),
        max_omega_h: plan.max_omega_h,
        within_stability_bound: stable(plan.max_omega_h),
        max_preset_rad: max_preset,
        max_preset_command_rad: max_preset_command,
        preset_rad: plan.preset_rad,
        presets: is_sea.then(|| {
            sea.iter()
                .map(|p| PresetResult {
                    preset_rad: p.preset_rad.unwrap_or(0.0),
                    distance_m: p.report.distance_m,
                    iterations: p.report.report.iterations,
                    stop: stop_label(&p.report.report.stop),
                    max_omega_h: p.max_omega_h,
                    within_stability_bound: stable(p.max_omega_h),
                })
                .collect()
        }),
    }
}

fn summary_message(
    v: &VariantReport,
    variant: ThrowVariant,
    t_ns: u64,
    limit: f64,
) -> ThrowSummary {
    ThrowSummary {
        timestamp: Timestamp::from_ns(t_ns),
        variant: variant.name().into(),
        execution: v.execution.into(),
        planned_distance_m: v.planned_distance_m,
        executed_distance_m: if v.execution == "simulator" {
            v.distance_m
        } else {
            None
        },
        rms_link_error_rad: v.rms_link_error_rad,
        max_motor_speed_rad_per_sec: v.max_motor_speed_rad_per_sec,
        max_omega_h: v.max_omega_h,
        within_stability_bound: v.within_stability_bound,
        motor_speed_limit_rad_per_sec: limit,
        preset_rad: v.preset_rad,
        max_preset_rad: v.max_preset_rad,
        iterations: v.iterations as u64,
        total_iterations: v.total_iterations as u64,
        starts: v.starts.max(1) as u64,
        start: v.start.clone(),
        stop: v.stop.clone(),
    }
}

/// Plan, execute, record into `r.out` and draw `r.plot`. The recorder is created first (an
/// unwritable path fails before anything is planned) and finalized whatever happens later: a
/// failed plan leaves a log with its error on `/log`; a failed or interrupted execution is that
/// arm's outcome in the report.
pub fn run(
    r: &Resolved,
    stop: &AtomicBool,
    on_start: &mut dyn FnMut(ThrowProgress<'_>),
) -> Result<ThrowReport, ThrowRunError> {
    let began = std::time::Instant::now();
    if let Some(dir) = r.plot.parent()
        && !dir.as_os_str().is_empty()
        && !dir.is_dir()
    {
        return Err(ThrowRunError::PlotPath {
            path: r.plot.clone(),
        });
    }
    let mut rec = Recorder::create(&r.out).map_err(|source| ThrowRunError::Output {
        path: r.out.clone(),
        source,
    })?;
    let config = ConfigRecord::new()
        .with("toml", r.to_toml()?)
        .with_json("json", &serde_json::to_value(&r.config).unwrap_or_default())?
        .with("experiment", "throw")
        .with("device", "sim")
        .with("vsa_version", crate::VERSION);
    rec.config(&config)?;
    let log_ch = rec.channel(topics::log())?;
    let summary_ch = rec.channel(summary_topic())?;
    let n = r.config.steps;
    let h_ns = ((r.h_secs() * 1e9).round() as u64).max(1);
    let t_end = n as u64 * h_ns;
    let mut progress = Vec::new();
    let planned = plan_all(r, stop, &mut progress, on_start);
    for s in &progress {
        rec.write(log_ch, 0, &log_line(LogLevel::Info, 0, s.line()))?;
    }
    let (plans, sea) = match planned {
        Ok(p) => p,
        Err(e) => {
            rec.write(log_ch, 0, &log_line(LogLevel::Error, 0, format!("{e}")))?;
            rec.finish()?;
            return Err(e);
        }
    };
    let mut report = ThrowReport {
        experiment: "throw",
        vsa: None,
        sea: None,
        rigid: None,
        bandwidths: BandwidthReport {
            kind: r.config.bandwidth.name(),
            equilibrium_per_sec: r.bandwidths.equilibrium_per_sec,
            preset_per_sec: r.bandwidths.preset_per_sec,
        },
        motor_speed_bound_rad_per_sec: r.motor_speed_bound_rad_per_sec,
        motor_speed_limit_rad_per_sec: r.arm.motor_speed_max_rad_per_sec,
        horizon_secs: r.config.horizon_secs,
        steps: n,
        dt_secs: r.dt_secs,
        progress,
        compute_secs: 0.0,
        completed: true,
        interrupted: false,
        stop: "completed".into(),
        out: r.out.clone(),
        plot: r.plot.clone(),
        messages: BTreeMap::new(),
    };
    for plan in &plans {
        let t = VariantTopics::new(plan.variant);
        let plan_ch = rec.channel(&t.plan)?;
        write_plan(&mut rec, plan_ch, plan, h_ns, n)?;
        let exec = if plan.variant == ThrowVariant::Rigid {
            rec.write(
                log_ch,
                0,
                &log_line(
                    LogLevel::Info,
                    0,
                    "rigid: a kinematic calculation (q = m under the motors' speed bound), not \
                     executed on the simulator"
                        .into(),
                ),
            )?;
            None
        } else {
            let ch = ExecChannels {
                joint_states: [
                    rec.channel(&t.joint_states[0])?,
                    rec.channel(&t.joint_states[1])?,
                ],
                stiffness: [rec.channel(&t.stiffness[0])?, rec.channel(&t.stiffness[1])?],
                loop_timing: rec.channel(&t.loop_timing)?,
            };
            let e = execute(r, plan, &mut rec, &ch, stop)?;
            if !e.completed {
                let level = if e.interrupted {
                    LogLevel::Warning
                } else {
                    LogLevel::Error
                };
                rec.write(
                    log_ch,
                    t_end,
                    &log_line(
                        level,
                        t_end,
                        format!("{} execution {}", plan.variant.name(), e.stop),
                    ),
                )?;
                report.completed = false;
                report.interrupted |= e.interrupted;
                report.stop = format!("{} execution {}", plan.variant.name(), e.stop);
            }
            Some(e)
        };
        let v = variant_report(plan, exec.as_ref(), &sea, n);
        if !v.within_stability_bound {
            rec.write(
                log_ch,
                0,
                &log_line(
                    LogLevel::Warning,
                    0,
                    unstable_note(plan.variant, v.max_omega_h),
                ),
            )?;
        }
        rec.write(
            summary_ch,
            t_end,
            &summary_message(&v, plan.variant, t_end, r.arm.motor_speed_max_rad_per_sec),
        )?;
        match plan.variant {
            ThrowVariant::Vsa => report.vsa = Some(v),
            ThrowVariant::Sea => report.sea = Some(v),
            ThrowVariant::Rigid => report.rigid = Some(v),
        }
    }
    let missing: Vec<&str> = r
        .variants
        .iter()
        .filter(|v| !plans.iter().any(|p| p.variant == **v))
        .map(|v| v.name())
        .collect();
    if !missing.is_empty() {
        report.completed = false;
        if stop.load(Ordering::Relaxed) {
            report.interrupted = true;
            report.stop = format!("interrupted before planning {}", missing.join(", "));
        }
        rec.write(
            log_ch,
            t_end,
            &log_line(LogLevel::Warning, t_end, report.stop.clone()),
        )?;
    }
    let stats = rec.finish()?;
    report.messages = stats
        .topics
        .iter()
        .map(|(t, s)| (t.clone(), s.message_count))
        .collect();
    // An interrupt before the first plan leaves nothing to draw (and no PNG).
    if !plans.is_empty() {
        super::plot::plot_png(r, &plans, &r.plot).map_err(|message| ThrowRunError::Plot {
            path: r.plot.clone(),
            message,
        })?;
    }
    report.compute_secs = began.elapsed().as_secs_f64();
    Ok(report)
}

fn unstable_note(variant: ThrowVariant, max_omega_h: f64) -> String {
    format!(
        "{}: the plan leaves the planner's RK4 stability bound (ω·h up to {max_omega_h:.3} > 2.8): \
         its planned distance is an artifact of the model blowing up, not a throw; raise steps",
        variant.name()
    )
}

/// The terminal report: one row per arm, the SEA's presets, the bandwidths.
pub fn table(r: &ThrowReport) -> String {
    let mut t = format!(
        "{:<16} {:>12} {:>13} {:>15} {:>15} {:>11}  {}\n",
        "variant",
        "planned (m)",
        "executed (m)",
        "RMS Δq (rad)",
        "max |ṁ| (rad/s)",
        "iterations",
        "stop"
    );
    let f = |x: Option<f64>, p: usize| x.map_or("-".to_owned(), |v| format!("{v:.p$}"));
    for (name, v) in [("vsa", &r.vsa), ("sea", &r.sea), ("rigid", &r.rigid)] {
        let Some(v) = v else { continue };
        let label = match v.preset_rad {
            Some(p) => format!("{name} d={p:.4}"),
            None => name.to_owned(),
        };
        let executed = if v.execution == "kinematic" {
            "kinematic".to_owned()
        } else {
            f(v.distance_m, 4)
        };
        t += &format!(
            "{:<16} {:>12.4} {:>13} {:>15} {:>15} {:>11}  {}\n",
            label,
            v.planned_distance_m,
            executed,
            f(v.rms_link_error_rad, 5),
            f(v.max_motor_speed_rad_per_sec, 4),
            format!("{}/{}", v.iterations, v.total_iterations),
            v.stop
        );
    }
    if let Some(v) = &r.vsa
        && let (Some(d), Some(c)) = (v.max_preset_rad, v.max_preset_command_rad)
    {
        t += &format!(
            "vsa: largest planned preset {d:.4} rad (largest command {c:.4} rad); best start: {}\n",
            v.start
        );
    }
    if let Some(s) = &r.sea
        && let Some(ps) = &s.presets
    {
        t += "sea presets (planned distance):";
        for p in ps {
            t += &format!(" {:.4} rad → {:.4} m;", p.preset_rad, p.distance_m);
        }
        t.pop();
        t += "\n";
    }
    for (variant, v) in [(ThrowVariant::Vsa, &r.vsa), (ThrowVariant::Sea, &r.sea)] {
        if let Some(v) = v
            && !v.within_stability_bound
        {
            t += &format!("warning: {}\n", unstable_note(variant, v.max_omega_h));
        }
    }
    if let Some(s) = &r.sea
        && let Some(ps) = &s.presets
    {
        let bad: Vec<String> = ps
            .iter()
            .filter(|p| !p.within_stability_bound)
            .map(|p| format!("{:.4}", p.preset_rad))
            .collect();
        if !bad.is_empty() {
            let choice = if bad.len() == ps.len() {
                "all of them: the SEA row is the farthest artifact"
            } else {
                "the best SEA is chosen among the others"
            };
            t += &format!(
                "warning: the SEA plans at presets {} rad leave the planner's RK4 stability bound \
                 (their distances are artifacts; {choice})\n",
                bad.join(", ")
            );
        }
    }
    if r.rigid.is_some() {
        t +=
            "rigid: a kinematic calculation (q = m under the motors' speed bound), not simulated\n";
    }
    t += &format!(
        "bandwidths ({}): α_r = {:.4} 1/s, α_d = {:.4} 1/s; motor speed bound {:.4} rad/s (limit {:.4})\n",
        r.bandwidths.kind,
        r.bandwidths.equilibrium_per_sec,
        r.bandwidths.preset_per_sec,
        r.motor_speed_bound_rad_per_sec,
        r.motor_speed_limit_rad_per_sec
    );
    t += &format!(
        "T = {} s, {} steps; iterations are best start / all starts; plot: {}\n",
        r.horizon_secs,
        r.steps,
        r.plot.display()
    );
    t += &format!("status: {}\n", r.stop);
    t
}

#[cfg(test)]
mod tests {
    use super::StartReport;

    #[test]
    fn a_rejected_start_says_why_in_its_line() {
        let mut s = StartReport {
            variant: "sea",
            preset_rad: Some(0.575),
            index: 0,
            starts: 3,
            start: "hold, preset 0.5750 rad".into(),
            iterations: 57,
            cost: -6.3876,
            stop: "max iterations".into(),
            distance_m: 6.3876,
            refined_distance_m: 6.4689,
            accurate: false,
        };
        assert!(
            s.line().ends_with(
                "distance 6.3876 m; rejected: 6.4689 m with the step refined (the plan exploits \
                 the integrator's error)"
            ),
            "{}",
            s.line()
        );
        s.accurate = true;
        assert!(s.line().ends_with("distance 6.3876 m"), "{}", s.line());
    }
}
