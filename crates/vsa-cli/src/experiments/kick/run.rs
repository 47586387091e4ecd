//! Running `vsa kick`: the plan played back on the simulator through `hal::Actuator`, recorded
//! into one log.
//!
//! # Playback: commands at the control rate
//! The plan is commanded as `EquilibriumStiffness { θ, k }` every control period `P` (no event
//! location): the command of the tick at `t` is the plan at the *middle* of its hold interval,
//! `t + P/2`, so a switch is applied at the tick nearest its instant (late or early by at most
//! `P/2`), and a continuous `θ(t)` (models S, A, constrained) is held at its value in the middle
//! of each hold (its mean to `O(P²)`). The simulator integrates the link exactly between ticks
//! (RK4 at `dt ≤ P`, the input constant on each step). What the sampling costs shows as the
//! difference between the simulated `q(T)`, `q̇(T)` and the planned ones; it shrinks linearly
//! with `P` (test `the_playback_converges_to_the_plan_as_the_rate_rises`). The playback's grid
//! ends on `T` ([`super::config::Grid`]), so the last tick reads the state at `T`.
//!
//! # The kick model's own limits
//! The simulated joint is the kick paper's eq. (1), `m q̈ = k(θ − q)`, frictionless, with the
//! stiffness set instantly within `[k_min, k_max]` (a linear spring) and the motor position
//! within `±θ_max` (not the qbmove's ±2.876 rad). Table I (S) and (A) bound only the motor's
//! speed or acceleration, not its position: for those two the motor range is widened to the
//! plan's travel, which the log and the report state. The simulator refuses any command outside
//! its limits (the run then fails with a `limit` error, nothing outside is applied).
//!
//! # The hammer
//! The free-time hammer law runs in closed loop ([`HammerLaw`], throwing when the backswing
//! stops) until 20 % past its predicted hit; the hit is the first tick after the throw where
//! `q` crosses 0 moving forward, its time and speed interpolated linearly between the two ticks.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use vsa_core::control::JointController;
use vsa_core::control::kick::hammer::{HammerLaw, MotorReference};
use vsa_core::disturbance::Impact;
use vsa_core::hal::{JointCommand, JointState};
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::{JointParams, JointPlant};
use vsa_core::model::spring::LinearSpring;
use vsa_core::run::Observer;
use vsa_log::topics::{self, Device, JOINT_STATES, STIFFNESS, Topic};
use vsa_log::{
    Channel, ConfigRecord, JointStates, KickInput, KickPlanSample, KickSummary, KickSwitch, Log,
    LogLevel, LoopTiming, Recorder, Stiffness, Timestamp, WriteError,
};
use vsa_sim::Sim;

use super::config::{Grid, KickModel, Resolved};
use super::plan::{KickPlan, PlanError, PlannedSwitch, Schedule};
use crate::progress::Progress;
use crate::runner::{RunOutcome, StopReason, Tick};

/// The topics of `vsa kick`'s log.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KickTopics {
    /// `/kick/plan`: the plan at every tick (inputs and predicted link state).
    pub plan: Topic<KickPlanSample>,
    /// `/kick/sim/joint_1/joint_states`: the executed joint states every tick.
    pub joint_states: Topic<JointStates>,
    /// `/kick/sim/joint_1/stiffness`: commanded and actual stiffness every tick.
    pub stiffness: Topic<Stiffness>,
    /// `/kick/switches`: each switch of an input, at the tick that applies it.
    pub switches: Topic<KickSwitch>,
    /// `/kick/summary`: the plan and what the playback reached, once at the end.
    pub summary: Topic<KickSummary>,
    /// `/kick/loop_timing`: every tick's timing (period, lateness, read / control / write
    /// time, overrun) on the simulator's stepped clock.
    pub loop_timing: Topic<LoopTiming>,
    /// `/log`: log lines (the playback's notes, failures).
    pub log: Topic<Log>,
}

impl Default for KickTopics {
    fn default() -> Self {
        let device = Device::Sim { joint: 1 };
        Self {
            plan: Topic::new("/kick/plan"),
            joint_states: topics::device_topic(device, JOINT_STATES).scoped("/kick"),
            stiffness: topics::device_topic(device, STIFFNESS).scoped("/kick"),
            switches: Topic::new("/kick/switches"),
            summary: Topic::new("/kick/summary"),
            loop_timing: Topic::new("/kick/loop_timing"),
            log: topics::log(),
        }
    }
}

/// Why `vsa kick` could not plan, run or record (the simulator failing is not one of these: it
/// is the run's outcome in the report).
#[derive(Debug, thiserror::Error)]
pub enum KickRunError {
    /// No plan (the configuration has no solution, e.g. no switching time in `(0, T)`).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The simulator refused its configuration.
    #[error("the simulator: {0}")]
    Sim(#[from] vsa_sim::SimError),
    /// The output file cannot be created (nothing was run).
    #[error("cannot create the log")]
    Output {
        /// The path.
        path: PathBuf,
        /// Why.
        source: WriteError,
    },
    /// Writing the log failed.
    #[error(transparent)]
    Record(#[from] WriteError),
    /// The configuration could not be written as TOML into the log's metadata.
    #[error("cannot encode the resolved configuration as TOML for the log's config record")]
    EncodeConfig(#[from] toml::ser::Error),
}

/// The controller of the playback: the plan sampled at the middle of each hold interval, or
/// the hammer law in closed loop.
#[derive(Clone, Debug)]
pub enum KickController {
    /// A planned schedule.
    Playback {
        /// The plan.
        plan: Box<KickPlan>,
        /// Half the control period (s).
        half_period_secs: f64,
    },
    /// The free-time hammer.
    Hammer(HammerLaw),
}

impl JointController for KickController {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        match self {
            KickController::Playback {
                plan,
                half_period_secs,
            } => {
                let (_, k_max) = plan.stiffness_range_nm_per_rad;
                let p = plan.at(t_ns as f64 * 1e-9 + *half_period_secs);
                JointCommand::EquilibriumStiffness {
                    equilibrium_rad: p.map_or(0.0, |p| p.motor_rad),
                    stiffness_nm_per_rad: p.map_or(k_max, |p| p.stiffness_nm_per_rad),
                }
            }
            KickController::Hammer(h) => h.step(t_ns, state),
        }
    }
    fn reset(&mut self) {
        if let KickController::Hammer(h) = self {
            h.reset();
        }
    }
}

/// What the simulated playback reached.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Simulated {
    /// When the last tick read the state (s): `T` (the hammer: the end of its run).
    pub at_secs: Option<f64>,
    /// `q` at `T` (rad); `null` when the run ended before `T`.
    pub final_position_rad: Option<f64>,
    /// `q̇` at `T` (rad/s); `null` when the run ended before `T`.
    pub final_speed_rad_per_sec: Option<f64>,
    /// The hammer: when the link passed `q = 0` moving forward after the throw (s).
    pub hit_at_secs: Option<f64>,
    /// The hammer: its speed there (rad/s).
    pub hit_speed_rad_per_sec: Option<f64>,
    /// The largest `|θ|` commanded (rad).
    pub peak_motor_rad: f64,
}

/// What `vsa kick` planned and what its playback reached (printed by `--json`; the log's
/// `vsa.KickSummary` carries the same numbers).
#[derive(Clone, Debug, Serialize)]
pub struct KickReport {
    /// `kick`.
    pub experiment: &'static str,
    /// The model.
    pub model: &'static str,
    /// The switching structure, in words.
    pub structure: String,
    /// `T` (s); the hammer: its predicted hit time.
    pub terminal_time_secs: f64,
    /// The planned `q̇(T)` (rad/s); the hammer: its predicted hit speed.
    pub final_speed_rad_per_sec: f64,
    /// The planned `q(T)` (rad).
    pub final_position_rad: f64,
    /// `vsa`: Theorem 1's speed at the same `T` (rad/s).
    pub theorem_1_speed_rad_per_sec: Option<f64>,
    /// Every switch instant of the plan (s).
    pub switch_times_secs: Vec<f64>,
    /// The motor input's switch instants (s).
    pub motor_switch_times_secs: Vec<f64>,
    /// The stiffness's switch instants (s).
    pub stiffness_switch_times_secs: Vec<f64>,
    /// Every switch with its levels.
    pub switches: Vec<PlannedSwitch>,
    /// The playback's result.
    pub simulated: Simulated,
    /// How the plan was played back.
    pub playback: String,
    /// The playback's control rate, `1/period` (Hz).
    pub rate_hz: f64,
    /// The control period (ns).
    pub period_ns: u64,
    /// The simulator's motor range `±` (rad).
    pub motor_range_rad: f64,
    /// Ticks observed.
    pub ticks: u64,
    /// Whether every period ran.
    pub completed: bool,
    /// Whether the stop flag ended the run.
    pub interrupted: bool,
    /// `completed`, `interrupted` or `failed`.
    pub status: &'static str,
    /// The failure's kind (`limit`, …), if it failed.
    pub error_kind: Option<&'static str>,
    /// `completed`, `interrupted` or `failed at T s: …`.
    pub stop: String,
    /// The log.
    pub out: PathBuf,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

struct Channels {
    plan: Channel<KickPlanSample>,
    joint_states: Channel<JointStates>,
    stiffness: Channel<Stiffness>,
    switches: Channel<KickSwitch>,
    loop_timing: Channel<LoopTiming>,
}

/// Records the playback, detects the applied switches and the hammer's hit.
struct KickObserver<'a> {
    rec: &'a mut Recorder,
    ch: Channels,
    plan: &'a KickPlan,
    half_period_secs: f64,
    next_switch: usize,
    last_cmd: Option<(f64, f64)>,
    last: Option<(u64, JointState)>,
    thrown: bool,
    hit: Option<(f64, f64)>,
    peak_motor_rad: f64,
    progress: &'a mut dyn Progress,
}

fn switch_message(
    ts: Timestamp,
    input: KickInput,
    planned_at_secs: Option<f64>,
    from: f64,
    to: f64,
    s: &JointState,
) -> KickSwitch {
    let mut m = KickSwitch {
        timestamp: ts,
        input,
        planned_at_secs,
        position_rad: s.shaft_rad,
        velocity_rad_per_sec: s.shaft_rad_per_sec,
        ..KickSwitch::default()
    };
    let (f, t) = (Some(from), Some(to));
    match input {
        KickInput::MotorPosition => (m.from_rad, m.to_rad) = (f, t),
        KickInput::MotorSpeed => (m.from_rad_per_sec, m.to_rad_per_sec) = (f, t),
        KickInput::MotorAcceleration => (m.from_rad_per_sec2, m.to_rad_per_sec2) = (f, t),
        KickInput::Stiffness => (m.from_nm_per_rad, m.to_nm_per_rad) = (f, t),
    }
    m
}

impl Observer for KickObserver<'_> {
    type Error = WriteError;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let s = tick.states[0];
        let t_secs = tick.t_ns as f64 * 1e-9;
        let ts = Timestamp::from_ns(tick.t_ns);
        let (k_min, k_max) = self.plan.stiffness_range_nm_per_rad;
        let r = s.equilibrium_rad();
        let mut msg = crate::runner::measured_joint_states(tick.t_ns, &s);
        msg.joints[0].effort = Some(s.stiffness_nm_per_rad * (r - s.shaft_rad));
        self.rec.write(self.ch.joint_states, tick.t_ns, &msg)?;
        let cmd = tick.commands.map(|c| match c[0] {
            JointCommand::EquilibriumStiffness {
                equilibrium_rad,
                stiffness_nm_per_rad,
            } => (equilibrium_rad, stiffness_nm_per_rad),
            other => (other.equilibrium_rad(), f64::NAN),
        });
        self.rec.write(
            self.ch.stiffness,
            tick.t_ns,
            &Stiffness {
                timestamp: ts,
                joint: "shaft".into(),
                commanded_stiffness_nm_per_rad: cmd.map(|c| c.1),
                actual_stiffness_nm_per_rad: s.stiffness_nm_per_rad,
                commanded_equilibrium_rad: cmd.map(|c| c.0),
                equilibrium_rad: r,
                deflection_rad: s.deflection_rad(),
                preset_rad: s.preset_rad(),
                stiffness_fraction: ((s.stiffness_nm_per_rad - k_min) / (k_max - k_min))
                    .clamp(0.0, 1.0),
            },
        )?;
        if let Some(p) = self.plan.at(t_secs) {
            let (q, v) = p.link.unzip();
            self.rec.write(
                self.ch.plan,
                tick.t_ns,
                &KickPlanSample {
                    timestamp: ts,
                    motor_rad: p.motor_rad,
                    motor_rad_per_sec: p.motor_rad_per_sec,
                    motor_rad_per_sec2: p.motor_rad_per_sec2,
                    stiffness_nm_per_rad: p.stiffness_nm_per_rad,
                    position_rad: q,
                    velocity_rad_per_sec: v,
                },
            )?;
        }
        if let Some((theta, k)) = cmd {
            self.peak_motor_rad = self.peak_motor_rad.max(theta.abs());
            if matches!(self.plan.schedule, Schedule::Hammer(_)) {
                // Closed loop: a switch is a change of the commanded θ or k.
                if let Some((last_theta, last_k)) = self.last_cmd {
                    if last_theta != theta {
                        let m = switch_message(
                            ts,
                            KickInput::MotorPosition,
                            None,
                            last_theta,
                            theta,
                            &s,
                        );
                        self.rec.write(self.ch.switches, tick.t_ns, &m)?;
                        self.thrown = true;
                    }
                    if last_k != k {
                        let m = switch_message(ts, KickInput::Stiffness, None, last_k, k, &s);
                        self.rec.write(self.ch.switches, tick.t_ns, &m)?;
                    }
                }
            } else {
                // Planned: the switches whose instant this tick's command samples past.
                let sampled = t_secs + self.half_period_secs;
                while let Some(sw) = self.plan.switches.get(self.next_switch)
                    && sw.at_secs <= sampled
                {
                    let m = switch_message(ts, sw.input, Some(sw.at_secs), sw.from, sw.to, &s);
                    self.rec.write(self.ch.switches, tick.t_ns, &m)?;
                    self.next_switch += 1;
                }
            }
            self.last_cmd = Some((theta, k));
        }
        if self.thrown
            && self.hit.is_none()
            && let Some((t0, s0)) = self.last
            && s0.shaft_rad < 0.0
            && s.shaft_rad >= 0.0
            && s.shaft_rad_per_sec > 0.0
        {
            let f = -s0.shaft_rad / (s.shaft_rad - s0.shaft_rad);
            let t0 = t0 as f64 * 1e-9;
            self.hit = Some((
                t0 + f * (t_secs - t0),
                s0.shaft_rad_per_sec + f * (s.shaft_rad_per_sec - s0.shaft_rad_per_sec),
            ));
        }
        self.last = Some((tick.t_ns, s));
        self.rec.write(
            self.ch.loop_timing,
            tick.t_ns,
            &crate::runner::loop_timing(tick),
        )?;
        self.progress.tick();
        Ok(())
    }
}

fn log_line(level: LogLevel, t_ns: u64, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(t_ns),
        level,
        message,
        name: "vsa kick".into(),
        file: file!().into(),
        line: line!(),
    }
}

/// The playback's grid: to `T` for a planned kick, to 20 % past the predicted hit for the
/// hammer.
pub fn grid(r: &Resolved, plan: &KickPlan) -> Grid {
    match plan.schedule {
        Schedule::Hammer(p) => {
            // Free time: whole periods at the configured rate.
            let period_ns = ((1e9 / r.config.rate_hz).round() as u64).max(1);
            let periods = (1.2 * p.hit_at_secs * 1e9 / period_ns as f64).ceil() as u64;
            Grid {
                period_ns,
                periods: periods.max(1),
            }
        }
        _ => Grid::new(
            (r.config.terminal_time_secs * 1e9).round() as u64,
            r.config.rate_hz,
        ),
    }
}

/// The simulator's motor range for `plan` on `grid` (rad, `±`): `θ_max`, or for Table I (S)
/// and (A), which bound only the motor's speed or acceleration, the plan's travel if larger.
pub fn motor_range_rad(plan: &KickPlan, grid: &Grid) -> f64 {
    let theta_max = plan.theta_max_rad;
    let widen = matches!(plan.model, KickModel::SeaSpeed | KickModel::SeaAccel);
    if !widen {
        return theta_max;
    }
    let p = grid.period_ns as f64 * 1e-9;
    let travel = (0..grid.periods)
        .filter_map(|i| plan.at((i as f64 + 0.5) * p))
        .map(|x| x.motor_rad.abs())
        .fold(0.0, f64::max);
    theta_max.max(travel * (1.0 + 1e-9))
}

/// The simulated kick joint, at rest at 0 with the plan's initial stiffness.
pub fn simulator(
    r: &Resolved,
    plan: &KickPlan,
    range_rad: f64,
) -> Result<Sim<JointPlant<LinearSpring>>, vsa_sim::SimError> {
    let c = &r.config;
    let spring = LinearSpring::new(c.k_min_nm_per_rad, c.k_max_nm_per_rad)
        .map_err(vsa_sim::SimError::Config)?;
    let params =
        JointParams::new(c.inertia_kg_m2, 0.0, spring).map_err(vsa_sim::SimError::Config)?;
    let k0 = plan
        .at(0.0)
        .map_or(c.k_max_nm_per_rad, |p| p.stiffness_nm_per_rad);
    let joint = JointPlant::at_rest(params, Actuation::INSTANT, Actuation::INSTANT, [0.0], [k0]);
    Sim::joint(joint, r.sim(range_rad), Impact::NONE)
}

/// Plan, play back on the simulator and record into `r.out`. The plan comes first (a
/// configuration without a plan leaves no log), then the recorder (an unwritable path fails
/// before the simulator runs), which is finalized whatever the playback does; a failed or
/// interrupted playback is the report's outcome, with the log holding what ran.
pub fn run(
    r: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<KickReport, KickRunError> {
    let plan = KickPlan::new(r)?;
    run_plan(r, &plan, stop, progress)
}

/// [`run`] with a plan made beforehand ([`KickPlan::new`]).
pub fn run_plan(
    r: &Resolved,
    plan: &KickPlan,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<KickReport, KickRunError> {
    let c = &r.config;
    let grid = grid(r, plan);
    let range = motor_range_rad(plan, &grid);
    let mut sim = simulator(r, plan, range)?;
    let mut rec = Recorder::create(&r.out).map_err(|source| KickRunError::Output {
        path: r.out.clone(),
        source,
    })?;
    let config = ConfigRecord::new()
        .with("toml", r.to_toml()?)
        .with_json("json", &serde_json::to_value(&r.config).unwrap_or_default())?
        .with("experiment", "kick")
        .with("model", c.model.name())
        .with("device", "sim")
        .with("vsa_version", crate::VERSION);
    rec.config(&config)?;
    let t = KickTopics::default();
    let summary_ch = rec.channel(&t.summary)?;
    let log_ch = rec.channel(&t.log)?;
    let ch = Channels {
        plan: rec.channel(&t.plan)?,
        joint_states: rec.channel(&t.joint_states)?,
        stiffness: rec.channel(&t.stiffness)?,
        switches: rec.channel(&t.switches)?,
        loop_timing: rec.channel(&t.loop_timing)?,
    };
    let period_secs = grid.period_ns as f64 * 1e-9;
    let half = 0.5 * period_secs;
    let mut playback = if matches!(plan.schedule, Schedule::Hammer(_)) {
        format!(
            "closed loop at {:.3} Hz (the law's switches on the ticks)",
            1.0 / period_secs
        )
    } else {
        format!(
            "EquilibriumStiffness commands at {:.3} Hz, each the plan at the middle of its hold \
             interval (a switch lands on the tick nearest its instant, within ±{:.3} ms); no event \
             location",
            1.0 / period_secs,
            half * 1e3
        )
    };
    let end_ns = grid.end_ns();
    let t_ns = (plan.terminal_time_secs * 1e9).round() as u64;
    if !matches!(plan.schedule, Schedule::Hammer(_)) && end_ns != t_ns {
        playback += &format!(
            "; the last tick is at {:.9} s, {} ns off T",
            end_ns as f64 * 1e-9,
            end_ns.abs_diff(t_ns)
        );
    }
    rec.write(
        log_ch,
        0,
        &log_line(LogLevel::Info, 0, plan.structure.clone()),
    )?;
    if range > plan.theta_max_rad {
        rec.write(
            log_ch,
            0,
            &log_line(
                LogLevel::Info,
                0,
                format!(
                    "{}: Table I bounds the motor's {} only; the simulator's motor range is \
                     widened from ±{:.4} rad to the plan's travel, ±{range:.4} rad",
                    c.model.name(),
                    if c.model == KickModel::SeaSpeed {
                        "speed"
                    } else {
                        "acceleration"
                    },
                    plan.theta_max_rad
                ),
            ),
        )?;
    }
    let controller = match plan.schedule {
        Schedule::Hammer(_) => KickController::Hammer(
            HammerLaw::new(
                c.k_min_nm_per_rad,
                c.k_max_nm_per_rad,
                MotorReference::ThrowAtStop {
                    back_rad: -c.theta_max_rad,
                    throw_rad: c.theta_max_rad,
                },
            )
            .map_err(PlanError::Hammer)?,
        ),
        _ => KickController::Playback {
            plan: Box::new(plan.clone()),
            half_period_secs: half,
        },
    };
    progress.begin(c.model.name(), grid.periods + 1);
    let mut obs = KickObserver {
        rec: &mut rec,
        ch,
        plan,
        half_period_secs: half,
        next_switch: 0,
        last_cmd: None,
        last: None,
        thrown: false,
        hit: None,
        peak_motor_rad: 0.0,
        progress,
    };
    let outcome: RunOutcome =
        crate::runner::run(&mut sim, &mut [controller], &grid.spec(), stop, &mut obs)?;
    let KickObserver {
        last,
        hit,
        peak_motor_rad,
        progress,
        ..
    } = obs;
    progress.finish();
    let completed = outcome.completed();
    let at_end = last.filter(|(t, _)| completed && *t == end_ns);
    let is_hammer = matches!(plan.schedule, Schedule::Hammer(_));
    let simulated = Simulated {
        at_secs: last.map(|(t, _)| t as f64 * 1e-9),
        final_position_rad: if is_hammer {
            hit.map(|_| 0.0)
        } else {
            at_end.map(|(_, s)| s.shaft_rad)
        },
        final_speed_rad_per_sec: if is_hammer {
            hit.map(|h| h.1)
        } else {
            at_end.map(|(_, s)| s.shaft_rad_per_sec)
        },
        hit_at_secs: hit.map(|h| h.0),
        hit_speed_rad_per_sec: hit.map(|h| h.1),
        peak_motor_rad,
    };
    let last_ns = last.map_or(0, |(t, _)| t);
    if let StopReason::Failed(f) = &outcome.stop {
        rec.write(
            log_ch,
            f.t_ns,
            &log_line(
                LogLevel::Error,
                f.t_ns,
                format!("the playback {}", outcome.stop),
            ),
        )?;
    }
    let report_base = KickReport {
        experiment: "kick",
        model: c.model.name(),
        structure: plan.structure.clone(),
        terminal_time_secs: plan.terminal_time_secs,
        final_speed_rad_per_sec: plan.final_speed_rad_per_sec,
        final_position_rad: plan.final_position_rad,
        theorem_1_speed_rad_per_sec: plan.theorem_1_speed_rad_per_sec,
        switch_times_secs: plan.switch_times_secs(),
        motor_switch_times_secs: plan.motor_switch_times_secs(),
        stiffness_switch_times_secs: plan.stiffness_switch_times_secs(),
        switches: plan.switches.clone(),
        simulated,
        playback,
        rate_hz: 1.0 / period_secs,
        period_ns: grid.period_ns,
        motor_range_rad: range,
        ticks: outcome.ticks,
        completed,
        interrupted: matches!(outcome.stop, StopReason::Interrupted),
        status: outcome.stop.label(),
        error_kind: outcome.stop.failure().map(|f| f.kind.as_str()),
        stop: outcome.stop.to_string(),
        out: r.out.clone(),
        messages: BTreeMap::new(),
    };
    rec.write(summary_ch, last_ns, &report_base.message(last_ns))?;
    let stats = rec.finish()?;
    let mut report = report_base;
    report.messages = stats
        .topics
        .iter()
        .map(|(t, s)| (t.clone(), s.message_count))
        .collect();
    Ok(report)
}

impl KickReport {
    /// The log's `vsa.KickSummary` at `t_ns`.
    pub fn message(&self, t_ns: u64) -> KickSummary {
        KickSummary {
            timestamp: Timestamp::from_ns(t_ns),
            model: self.model.into(),
            structure: self.structure.clone(),
            terminal_time_secs: self.terminal_time_secs,
            planned_final_speed_rad_per_sec: self.final_speed_rad_per_sec,
            planned_final_position_rad: self.final_position_rad,
            simulated_final_position_rad: self.simulated.final_position_rad,
            simulated_final_speed_rad_per_sec: self.simulated.final_speed_rad_per_sec,
            simulated_hit_at_secs: self.simulated.hit_at_secs,
            switch_times_secs: self.switch_times_secs.clone(),
            motor_switch_times_secs: self.motor_switch_times_secs.clone(),
            stiffness_switch_times_secs: self.stiffness_switch_times_secs.clone(),
            playback: self.playback.clone(),
            rate_hz: self.rate_hz,
            ticks: self.ticks,
            completed: self.completed,
            stop: self.stop.clone(),
        }
    }
}

/// The terminal report: the plan, its switches and the playback next to it.
pub fn table(r: &KickReport) -> String {
    let mut t = format!("kick model {}: {}\n", r.model, r.structure);
    let f = |x: Option<f64>, unit: &str| x.map_or("-".to_owned(), |v| format!("{v:.6} {unit}"));
    let is_hammer = r.model == KickModel::Hammer.name();
    t += &format!(
        "{:<28} {:>18} {:>18}\n",
        "",
        if is_hammer { "predicted" } else { "planned" },
        "simulated"
    );
    if is_hammer {
        t += &format!(
            "{:<28} {:>18} {:>18}\n",
            "hit at",
            format!("{:.6} s", r.terminal_time_secs),
            f(r.simulated.hit_at_secs, "s")
        );
        t += &format!(
            "{:<28} {:>18} {:>18}\n",
            "hit speed",
            format!("{:.6} rad/s", r.final_speed_rad_per_sec),
            f(r.simulated.hit_speed_rad_per_sec, "rad/s")
        );
    } else {
        t += &format!(
            "{:<28} {:>18} {:>18}\n",
            format!("q(T), T = {} s", r.terminal_time_secs),
            format!("{:.3e} rad", r.final_position_rad),
            r.simulated
                .final_position_rad
                .map_or("-".to_owned(), |v| format!("{v:.3e} rad"))
        );
        t += &format!(
            "{:<28} {:>18} {:>18}\n",
            "q̇(T)",
            format!("{:.6} rad/s", r.final_speed_rad_per_sec),
            f(r.simulated.final_speed_rad_per_sec, "rad/s")
        );
    }
    if let Some(v) = r.theorem_1_speed_rad_per_sec {
        t += &format!("{:<28} {:>18}\n", "Theorem 1 at T", format!("{v:.6} rad/s"));
    }
    t += "switches (planned):\n";
    for s in &r.switches {
        let unit = match s.input {
            KickInput::MotorPosition => "rad",
            KickInput::MotorSpeed => "rad/s",
            KickInput::MotorAcceleration => "rad/s²",
            KickInput::Stiffness => "N m/rad",
        };
        let name = match s.input {
            KickInput::MotorPosition => "θ",
            KickInput::MotorSpeed => "θ̇",
            KickInput::MotorAcceleration => "θ̈",
            KickInput::Stiffness => "k",
        };
        t += &format!(
            "  {:>10.6} s  {name} {:.4} → {:.4} {unit}\n",
            s.at_secs, s.from, s.to
        );
    }
    t += &format!("playback: {}\n", r.playback);
    t += &format!("status: {}\n", r.stop);
    t
}
