//! Running `vsa damp`: each law on a fresh device from the factory, recorded into one log.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde_json::{Value, json};
use vsa_core::control::damping::{AnticipatedDamping, ConstantStiffness, DampingLaw};
use vsa_core::control::pid::Pid;
use vsa_core::control::{JointController, PerJoint};
use vsa_core::hal::{Actuator, Clock, JointCommand, JointLimits, JointState};
use vsa_core::metrics::ResponseMeters;
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::JointPlant;
use vsa_core::model::spring::{Spring, SpringModel};
use vsa_log::{ConfigRecord, DampSummary, Log, LogLevel, Recorder, Timestamp, WriteError};
use vsa_sim::Sim;

use super::config::{Law, Resolved};
use super::summary::{DampReport, DisturbanceSource, LawSummary, LoopStats, Status};
use super::topics::{
    Channels, DampObserver, LOG_TOPIC, SUMMARY_TOPIC, law_topics, stiffness_input,
};
use crate::config::Invalid;
use crate::device::{self, Device, DeviceError};
use crate::progress::Progress;
use crate::runner::{HOLD, RunOutcome, StopReason};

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

/// The seed of the simulator's encoder noise (`plant.encoder_noise_counts`): every run of a
/// configuration draws the same noise.
pub const ENCODER_NOISE_SEED: u64 = 0x5EED_DA4D;

/// The simulator `vsa damp` runs on.
pub type DampSim = Sim<JointPlant<SpringModel>>;

impl Resolved {
    /// The controller for `law`, with the equilibrium limits of `limits`.
    pub fn controller(&self, law: Law, limits: &JointLimits) -> Result<DampController, Invalid> {
        let target = self.config.target_rad;
        let law_ = DampingLaw::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad, target)
            .map_err(|e| Invalid::from_core("plant", e))?;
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
            Law::Anticipated => DampController::Anticipated(
                AnticipatedDamping::new(law_, self.horizon_secs)
                    .and_then(|l| l.with_accel_filter(self.config.anticipated.accel_filter_secs))
                    .map_err(|e| Invalid::from_core("anticipated", e))?,
            ),
            Law::Pid => DampController::Pid(
                Pid::new(
                    self.pid_gains,
                    target,
                    self.pid_stiffness_nm_per_rad,
                    limits.equilibrium_rad,
                )
                .map_err(|e| Invalid::from_core("pid", e))?,
            ),
        })
    }

    /// Check what `law` would command against a device's `limits` (read from the cubes on a
    /// bus: GET_PARAM_LIST and GET_INFO): the target equilibrium and every stiffness the law
    /// commands must lie within them, or the run is refused before anything is enabled (the
    /// driver would otherwise refuse the first such command mid-run). `device` names the
    /// device in the message (`cube 1`).
    pub fn check_limits(
        &self,
        law: Law,
        limits: &JointLimits,
        device: &str,
    ) -> Result<(), Invalid> {
        let within = |key: &str, value: f64, range: vsa_core::hal::Interval, what: &str| {
            let slack = 1e-9 * range.max.abs().max(1.0);
            if value >= range.min - slack && value <= range.max + slack {
                Ok(())
            } else {
                Err(Invalid::new(
                    key,
                    value,
                    format!(
                        "is beyond {device}'s limits: its {what} range is [{}, {}] (read from the \
                         device); nothing was commanded",
                        range.min, range.max
                    ),
                ))
            }
        };
        within(
            "target_rad",
            self.config.target_rad,
            limits.equilibrium_rad,
            "equilibrium",
        )?;
        let k = limits.stiffness_nm_per_rad;
        match law {
            Law::Kmin => within(
                "plant.k_min_nm_per_rad",
                self.k_min_nm_per_rad,
                k,
                "stiffness",
            ),
            Law::Kmax => within(
                "plant.k_max_nm_per_rad",
                self.k_max_nm_per_rad,
                k,
                "stiffness",
            ),
            Law::Switching | Law::Anticipated => {
                within(
                    "plant.k_min_nm_per_rad",
                    self.k_min_nm_per_rad,
                    k,
                    "stiffness",
                )?;
                within(
                    "plant.k_max_nm_per_rad",
                    self.k_max_nm_per_rad,
                    k,
                    "stiffness",
                )
            }
            Law::Pid => within(
                "pid.stiffness_nm_per_rad",
                self.pid_stiffness_nm_per_rad,
                k,
                "stiffness",
            ),
        }
    }

    /// A fresh simulated plant at rest at the target, soft.
    pub fn simulator(&self) -> Result<DampSim, vsa_sim::SimError> {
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
        Sim::joint(plant, self.sim, self.impact)?.with_encoder_noise(
            self.config.plant.encoder_noise_counts.unwrap_or(0),
            ENCODER_NOISE_SEED,
        )
    }

    /// The resolved configuration as JSON (recorded as MCAP metadata and printed with `--json`).
    pub fn to_json(&self) -> Value {
        json!({
            "config": &self.config,
            "derived": {
                "device": self.target.kind().name(),
                "dry_run": self.dry_run,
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

/// Why `vsa damp` could not run or record (a law's device failing is not one of these: it is
/// that law's outcome in the report).
#[derive(Debug, thiserror::Error)]
pub enum DampError {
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

/// One law's run on an open device: its summary, the outcome, and whether it left the envelope.
struct LawRun {
    summary: LawSummary,
    outcome: RunOutcome,
    /// Whether the tick loop ran (false: the controller did not fit the device's limits).
    ran: bool,
}

fn run_on_device<D>(
    res: &Resolved,
    law: Law,
    device: &mut Device<D>,
    rec: &mut Recorder,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<LawRun, WriteError>
where
    D: Actuator<Error = vsa_sim::SimError> + Clock,
{
    let limits = device.limits(0);
    let t = law_topics(law, device.log_device(0));
    let ch = Channels::open(rec, &t)?;
    let controller = match res.controller(law, &limits) {
        Ok(c) => PerJoint::new([c]),
        Err(e) => {
            // Limits of a real device the configuration does not fit (e.g. a cube's motor
            // range narrower than the simulator's): this law's outcome, nothing was enabled.
            return Ok(LawRun {
                summary: LawSummary::without_run(
                    Status::Failed,
                    Some("limit"),
                    format!("not run: {e}"),
                ),
                outcome: RunOutcome {
                    ticks: 0,
                    stop: StopReason::Completed,
                    overruns: 0,
                    missed: 0,
                },
                ran: false,
            });
        }
    };
    let knows = device.knows_impacts();
    let mut meters = if knows {
        ResponseMeters::new(
            0,
            res.config.target_rad,
            res.config.band_rad,
            res.impact.at_secs,
        )
    } else {
        ResponseMeters::from_departure(0, res.config.target_rad, res.config.band_rad)
    };
    let mut spec = res.spec;
    if device.is_bus() {
        // On a bus a late or corrupted reply now and then is a missed tick, not the end of the
        // run; a cube that stops answering still ends it after 10 in a row.
        spec.tolerated_read_errors = 10;
    }
    progress.begin(law.name(), spec.periods() + 1);
    let mut obs = DampObserver {
        rec,
        ch,
        spring: res.spring,
        last_cmd_k: None,
        progress,
        timing: LoopStats::default(),
    };
    let (mut states, mut commands) = ([JointState::default()], [HOLD]);
    let outcome: RunOutcome = vsa_core::run::run(
        device,
        controller,
        &spec,
        stop,
        &mut states,
        &mut commands,
        (&mut meters, &mut obs),
    )
    .map_err(vsa_core::run::Either::into_second)?
    .into();
    let DampObserver {
        rec, ch, timing, ..
    } = obs;
    let now_secs = device.now_ns() as f64 * 1e-9;
    let applied = device.applied_impacts(now_secs);
    for a in applied.iter().filter(|a| a.joint == 0) {
        ch.write_impact(rec, a)?;
    }
    let (disturbance_at_secs, disturbance) = if !knows {
        (meters.disturbance_at_secs(), DisturbanceSource::Detected)
    } else if let Some(a) = applied.iter().find(|a| a.joint == 0) {
        (Some(a.at_secs), DisturbanceSource::Applied)
    } else {
        (meters.disturbance_at_secs(), DisturbanceSource::Configured)
    };
    let residual = meters.last_state().map_or(f64::NAN, |s| {
        0.5 * res.params.inertia_kg_m2 * s.shaft_rad_per_sec * s.shaft_rad_per_sec
            + res
                .spring
                .energy(s.deflection_rad(), stiffness_input(&res.spring, s))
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
    let status = match &outcome.stop {
        StopReason::Completed => Status::Completed,
        StopReason::Interrupted => Status::Interrupted,
        StopReason::Failed(_) => Status::Failed,
    };
    let summary = LawSummary {
        settling_time_secs: settling,
        settled: settling.is_some(),
        paper_settling_time_secs: paper,
        peak_error_rad: meters.peak_error_rad(),
        peak_deflection_rad: meters.peak_deflection_rad(),
        residual_energy_j: residual,
        stiffness_switches: meters.stiffness_switches(),
        disturbance_at_secs,
        disturbance,
        ticks: outcome.ticks,
        missed_ticks: outcome.missed,
        overruns: outcome.overruns,
        loop_timing: timing,
        completed: outcome.completed(),
        status,
        error_kind: outcome.stop.failure().map(|f| f.kind.as_str()),
        stop: outcome.stop.to_string(),
    };
    Ok(LawRun {
        summary,
        outcome,
        ran: true,
    })
}

/// Every law of the run against `device`'s limits, every joint ([`Resolved::check_limits`]).
fn check_device_limits<D: Actuator>(
    res: &Resolved,
    laws: &[Law],
    device: &Device<D>,
) -> Result<(), Invalid> {
    for j in 0..device.joints() {
        let name = match device.target().ids().get(j) {
            Some(id) => format!("cube {id}"),
            None => format!("simulated joint {}", j + 1),
        };
        let limits = device.limits(j);
        for &law in laws {
            res.check_limits(law, &limits, &name)?;
        }
    }
    Ok(())
}

fn log_line(level: LogLevel, t_ns: u64, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(t_ns),
        level,
        message,
        name: "vsa damp".into(),
        file: file!().into(),
        line: line!(),
    }
}

/// Run every selected law, each on a fresh device from the factory, recording into
/// `res.out`. The recorder is created first, so an unwritable path fails before anything is
/// opened; it is finalized whatever happens. Every law's outcome is in the report, also when
/// its device could not be opened; after an interrupt or a run that left the safety envelope
/// the remaining laws are not run (and say so). The log says why when a law did not run.
pub fn run(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<DampReport, DampError> {
    run_with_notes(res, stop, progress, &[])
}

/// [`run`], with `notes` (level, text) written to `/log` at t = 0 before the first law, e.g.
/// what `--realtime` got from the operating system.
pub fn run_with_notes(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
    notes: &[(LogLevel, String)],
) -> Result<DampReport, DampError> {
    let mut rec = Recorder::create(&res.out).map_err(|source| DampError::Output {
        path: res.out.clone(),
        source,
    })?;
    let config = ConfigRecord::new()
        .with("toml", res.to_toml()?)
        .with_json("json", &res.to_json())?
        .with("experiment", "damp")
        .with("device", res.target.kind().name())
        .with("vsa_version", crate::VERSION);
    rec.config(&config)?;
    let summary_ch = rec.channel::<DampSummary>(SUMMARY_TOPIC)?;
    let log_ch = rec.channel::<Log>(LOG_TOPIC)?;
    let laws = res.config.law.laws();
    let mut report = DampReport {
        experiment: "damp",
        device: res.target.kind().name(),
        dry_run: res.dry_run,
        out: res.out.clone(),
        laws: BTreeMap::new(),
        order: Vec::new(),
        completed: true,
        interrupted: false,
        left_envelope: false,
        refused: None,
        messages: BTreeMap::new(),
    };
    for (level, text) in notes {
        rec.write(log_ch, 0, &log_line(*level, 0, text.clone()))?;
    }
    if res.dry_run {
        rec.write(
            log_ch,
            0,
            &log_line(
                LogLevel::Info,
                0,
                "dry run: a virtual bus with the serial device's IDs instead of the cubes".into(),
            ),
        )?;
    }
    if matches!(res.target, crate::config::device::Target::Serial { .. }) {
        rec.write(
            log_ch,
            0,
            &log_line(
                LogLevel::Info,
                0,
                "real cubes: the configured impact is not applied (give it by hand); settling \
                 counts from the first sample outside the band"
                    .into(),
            ),
        )?;
    }
    let mut halt: Option<String> = None;
    let mut limits_checked = false;
    for &law in &laws {
        report.order.push(law.name().to_owned());
        if let Some(why) = &halt {
            let s = LawSummary::without_run(Status::NotRun, None, format!("not run: {why}"));
            report.completed = false;
            report.laws.insert(law.name().to_owned(), s);
            continue;
        }
        let summary = match device::open(&res.target, || res.simulator(), &res.setup) {
            Err(e) => {
                let text = format!("opening the {} device: {e}", res.target.kind().name());
                rec.write(
                    log_ch,
                    0,
                    &log_line(LogLevel::Error, 0, format!("{}: {text}", law.name())),
                )?;
                let kind = match &e {
                    device::OpenError::Bus(b) => Some(vsa_core::hal::Error::kind(b).as_str()),
                    device::OpenError::Sim(s) => Some(vsa_core::hal::Error::kind(s).as_str()),
                    _ => None,
                };
                LawSummary::without_run(Status::Failed, kind, format!("failed: {text}"))
            }
            Ok(mut dev) => {
                if !limits_checked {
                    // Every law against the first device's limits, before anything is enabled.
                    limits_checked = true;
                    if let Err(e) = check_device_limits(res, &laws, &dev) {
                        let text = e.to_string();
                        rec.write(
                            log_ch,
                            0,
                            &log_line(LogLevel::Error, 0, format!("refused: {text}")),
                        )?;
                        report.refused = Some(e);
                        halt = Some(format!("refused: {text}"));
                        report.completed = false;
                        report.laws.insert(
                            law.name().to_owned(),
                            LawSummary::without_run(
                                Status::NotRun,
                                Some("limit"),
                                format!("not run: refused: {text}"),
                            ),
                        );
                        continue;
                    }
                }
                let LawRun {
                    summary,
                    outcome,
                    ran,
                } = run_on_device(res, law, &mut dev, &mut rec, stop, progress)?;
                let end_ns = outcome.ticks.saturating_sub(1) * res.spec.period_ns;
                if ran {
                    rec.write(summary_ch, end_ns, &summary.message(law, end_ns))?;
                } else {
                    rec.write(
                        log_ch,
                        0,
                        &log_line(
                            LogLevel::Error,
                            0,
                            format!("{}: {}", law.name(), summary.stop),
                        ),
                    )?;
                }
                match &outcome.stop {
                    StopReason::Failed(f) => {
                        rec.write(
                            log_ch,
                            f.t_ns,
                            &log_line(
                                LogLevel::Error,
                                f.t_ns,
                                format!("{} run {}", law.name(), outcome.stop),
                            ),
                        )?;
                        if f.find::<DeviceError<vsa_sim::SimError>>()
                            .is_some_and(|d| matches!(d, DeviceError::Envelope(_)))
                        {
                            report.left_envelope = true;
                            halt = Some(format!("{} left the safety envelope", law.name()));
                        }
                    }
                    StopReason::Interrupted => {
                        report.interrupted = true;
                        halt = Some("interrupted".into());
                    }
                    StopReason::Completed => {}
                }
                summary
            }
        };
        report.completed &= summary.completed;
        report.laws.insert(law.name().to_owned(), summary);
    }
    progress.finish();
    let stats = rec.finish()?;
    report.messages = stats
        .topics
        .iter()
        .map(|(t, s)| (t.clone(), s.message_count))
        .collect();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::hal::Interval;

    fn limits(stiffness: Interval, equilibrium: Interval) -> JointLimits {
        JointLimits {
            motor_rad: Interval::new(-2.9, 2.9),
            equilibrium_rad: equilibrium,
            preset_rad: Interval::new(0.0, 0.5),
            stiffness_nm_per_rad: stiffness,
            stiffness_change_time_secs: 0.1,
        }
    }

    #[test]
    fn each_law_is_checked_against_the_limits_it_would_command_beyond() {
        // The paper's case: k in [0.3, 1] N m/rad, PID at 0.65, target 0.
        let res = super::super::DampConfig::default()
            .resolve(false)
            .expect("valid");
        let eq = Interval::new(-2.0, 2.0);
        let narrow = limits(Interval::new(0.3, 0.8), eq);
        for law in [Law::Kmin, Law::Pid] {
            assert_eq!(res.check_limits(law, &narrow, "cube 1"), Ok(()), "{law:?}");
        }
        for law in [Law::Kmax, Law::Switching, Law::Anticipated] {
            let e = res
                .check_limits(law, &narrow, "cube 1")
                .expect_err("k_max beyond");
            assert_eq!(e.key, "plant.k_max_nm_per_rad", "{law:?}");
            assert_eq!(
                e.to_string(),
                "plant.k_max_nm_per_rad = 1 is beyond cube 1's limits: its stiffness range is \
                 [0.3, 0.8] (read from the device); nothing was commanded"
            );
        }
        let stiff = limits(Interval::new(0.7, 2.0), eq);
        assert_eq!(
            res.check_limits(Law::Pid, &stiff, "cube 2")
                .expect_err("pid below")
                .key,
            "pid.stiffness_nm_per_rad"
        );
        assert_eq!(
            res.check_limits(Law::Kmin, &stiff, "cube 2")
                .expect_err("k_min below")
                .key,
            "plant.k_min_nm_per_rad"
        );
        // The target, for every law.
        let off = limits(Interval::new(0.1, 2.0), Interval::new(0.5, 1.0));
        let e = res
            .check_limits(Law::Kmin, &off, "cube 3")
            .expect_err("target");
        assert_eq!(e.key, "target_rad");
        assert!(
            e.to_string().contains("equilibrium range is [0.5, 1]"),
            "{e}"
        );
    }
}
