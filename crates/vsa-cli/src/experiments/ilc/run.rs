//! Running `vsa ilc` on the simulated chain of D3.2.2 §4.7 (the controller does not model its
//! servo motors, Coulomb friction, encoder quantization, coupling or gravity): the chain set at
//! rest under its weight, the constant disturbances measured by a static test, the plans made,
//! the trials run and logged.
//!
//! # The log
//! - `/ilc/iterations` (`vsa.IlcIteration`): one message per iteration, stamped at the
//!   iteration's index in seconds (a plot's time axis counts iterations): the error of
//!   Fig. 34a, its reduction, the feed-forward/feedback ratio of Fig. 34b, how it ended;
//! - `/ilc/first/joint_<n>` and `/ilc/last/joint_<n>` (`vsa.IlcSample`): the tracked trajectory
//!   of the first and the last iteration, every tick from the trial's start (so the two
//!   overlay), with the input's parts;
//! - `/ilc/first/loop_timing` and `/ilc/last/loop_timing` (`vsa.LoopTiming`): every observed
//!   tick's timing of the same two trials on the device's clock, stamped from the trial's start
//!   (the other trials' ticks are not logged: at the defaults, 150 trials of 4002 ticks, they
//!   would add about 17.6 MB to a log of 1.28 MB, `docs/log-topics.md`);
//! - `/log`: the plans (the eq. (82) factor, the measured `Δ`), a refused or failed trial.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use vsa_core::control::ilc::DecentralizedJoint;
use vsa_core::disturbance::Impact;
use vsa_core::hal::Interval;
use vsa_log::{
    Channel, ConfigRecord, IlcIteration, IlcSample, Log, LogLevel, LoopTiming, Recorder, Timestamp,
    WriteError,
};
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::home::{HomeConfig, HomedBus};
use vsa_qbmove::transport::Bus;
use vsa_sim::qbmove::chain::{
    ChainConfig, ChainSimPlant, ILC_COUNTS_PER_TURN, Orientation, settle,
};
use vsa_sim::qbmove::{VirtualBusConfig, VirtualTransport};
use vsa_sim::{Sim, SimConfig};

use super::config::Resolved;
use super::learn::{
    JointPlan, LearnError, LearnOrObserver, LearnSettings, TrialRecord, constant_disturbances,
    learn,
};
use crate::progress::Progress;

/// How long the chain settles under its weight before the static test and the trials (s).
pub const SETTLE_SECS: f64 = 5.0;
/// The simulator's largest step (s).
pub const SIM_STEP_SECS: f64 = 1e-3;

/// Why `vsa ilc` could not run or record.
#[derive(Debug, thiserror::Error)]
pub enum IlcRunError {
    /// The chain or the simulator refused its configuration.
    #[error("the simulated chain: {0}")]
    Sim(#[from] vsa_sim::SimError),
    /// The chain's configuration.
    #[error("the chain: {0}")]
    Chain(#[from] vsa_core::ConfigError),
    /// The virtual qbmove bus could not be started or its cubes connected.
    #[error("the virtual qbmove bus: {0}")]
    Bus(String),
    /// The static test on the virtual bus failed.
    #[error("the static test on the bus: {0}")]
    BusTest(#[from] vsa_qbmove::error::Error),
    /// Planning or learning refused its input.
    #[error(transparent)]
    Learn(#[from] LearnError),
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
    /// The configuration could not be encoded for the log.
    #[error("cannot encode the resolved configuration as TOML for the log's config record")]
    EncodeConfig(#[from] toml::ser::Error),
}

/// One joint of the controller's model and what its plan found.
#[derive(Clone, Debug, Serialize)]
pub struct JointModelReport {
    /// The inertia the controller assumes (kg m²).
    pub inertia_kg_m2: f64,
    /// The damping it assumes (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// `Δ` of eq. (73) from the static test (rad/s²).
    pub disturbance_rad_per_s2: f64,
    /// The largest eq. (82) factor over the trial (`ε` for eq. (85)'s gains).
    pub convergence_factor: f64,
}

/// What `vsa ilc` did (printed by `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct IlcReport {
    /// `ilc`.
    pub experiment: &'static str,
    /// D3.2.2 §4.7's experiment number.
    pub paper_experiment: u8,
    /// Cubes in the chain.
    pub chain: usize,
    /// The error of Fig. 34a per iteration (rad); `null` for a trial that did not complete.
    pub error_per_iteration: Vec<Option<f64>>,
    /// `1 − last/first` of the completed trials.
    pub error_reduction: Option<f64>,
    /// The feed-forward/feedback ratio of Fig. 34b per iteration.
    pub feedforward_ratio_per_iteration: Vec<Option<f64>>,
    /// The controller's model per joint.
    pub joints: Vec<JointModelReport>,
    /// Iterations run.
    pub iterations: usize,
    /// Whether every asked-for iteration completed.
    pub completed: bool,
    /// Whether the stop flag ended the learning.
    pub interrupted: bool,
    /// How the last trial ended.
    pub stop: String,
    /// The log.
    pub out: PathBuf,
    /// Experiment 3: what each preset's learned motion did with the bar.
    pub impacts: Vec<super::bar::ImpactReport>,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

/// The controller's model inertia of joint `j`: the links beyond it held straight, point and
/// rigid bodies about the joint's axis (the plant's varies with the pose).
pub fn nominal_inertia_kg_m2(chain: &ChainConfig, j: usize) -> f64 {
    let mut i = 0.0;
    let mut base = 0.0;
    for l in chain.links.iter().skip(j) {
        let r = base + l.com_m;
        i += l.inertia_kg_m2 + l.mass_kg * r * r;
        base += l.length_m;
    }
    i
}

/// The chain of `res`, simulated (4096 counts per turn, 1 ms steps), at rest under its weight
/// holding its equilibria at `hold_rad`.
pub fn chain_sim<const N: usize>(
    chain: &ChainConfig,
    preset_rad: f64,
    hold_rad: [f64; N],
) -> Result<Sim<ChainSimPlant<N>, N>, IlcRunError> {
    let config = SimConfig {
        dt_secs: SIM_STEP_SECS,
        counts_per_turn: Some(ILC_COUNTS_PER_TURN),
        max_deflection_rad: 1.0,
        motor_range_rad: Interval::new(
            -vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
            vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
        ),
    };
    let mut plant = chain.plant_at::<N>(preset_rad, hold_rad)?;
    settle(&mut plant, hold_rad, SETTLE_SECS, SIM_STEP_SECS);
    Ok(Sim::new(plant, config, Impact::NONE)?)
}

/// The chain behind the emulated qbmove firmware, through the driver in virtual time, sent home
/// to `start_rad` with `preset_rad` between trials.
fn virtual_bus<const N: usize>(
    chain: &ChainConfig,
    ids: &[u8],
    start_rad: &[f64; N],
    preset_rad: &[f64; N],
) -> Result<HomedBus<VirtualTransport>, IlcRunError> {
    let mut cfg = VirtualBusConfig::with_ids(ids);
    cfg.chain = Some(chain.clone());
    let transport = VirtualTransport::new(&cfg).map_err(|e| IlcRunError::Bus(e.to_string()))?;
    let cubes = QbmoveBus::connect(Bus::new(transport), ids, QbmoveBusConfig::default())
        .map_err(|e| IlcRunError::Bus(e.to_string()))?;
    Ok(HomedBus {
        cubes,
        home: HomeConfig {
            equilibrium_rad: start_rad.to_vec(),
            preset_rad: preset_rad.to_vec(),
            timeout_secs: 15.0,
            ..HomeConfig::default()
        },
    })
}

fn log_line(level: LogLevel, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(0),
        level,
        message,
        name: "vsa ilc".into(),
        file: file!().into(),
        line: line!(),
    }
}

/// Run the experiment `res` on the simulated chain and record it into `res.out` (created first;
/// finalized whatever happens).
pub fn run(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<IlcReport, IlcRunError> {
    if res.experiment == super::spec::Experiment::Three {
        return run_bar(res, stop, progress);
    }
    match res.cubes {
        1 => run_n::<1>(res, stop, progress),
        2 => run_n::<2>(res, stop, progress),
        _ => run_n::<3>(res, stop, progress),
    }
}

/// Experiment 3: for each preset (0 and 0.44 rad, or the configured one) learn without the
/// bar, then play the learned motion into it; logged under `/ilc/d_<preset>/`.
fn run_bar(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<IlcReport, IlcRunError> {
    let presets: Vec<f64> = match res.config.preset_rad {
        Some(d) => vec![d],
        None => vec![0.0, 0.44],
    };
    let mut rec = Recorder::create(&res.out).map_err(|source| IlcRunError::Output {
        path: res.out.clone(),
        source,
    })?;
    rec.config(
        &ConfigRecord::new()
            .with("toml", res.to_toml()?)
            .with("experiment", "ilc")
            .with("device", "sim")
            .with("vsa_version", crate::VERSION),
    )?;
    let log_ch = rec.channel::<Log>("/log")?;
    let mut impacts = Vec::new();
    let mut first_errors: Vec<Option<f64>> = Vec::new();
    let mut first_ratios: Vec<Option<f64>> = Vec::new();
    for (n, &d) in presets.iter().enumerate() {
        let scope = format!("/ilc/d_{d:.2}");
        let it_ch = rec.channel::<IlcIteration>(format!("{scope}/iterations"))?;
        let hit: Vec<Channel<IlcSample>> = (1..=2)
            .map(|j| rec.channel(format!("{scope}/impact/joint_{j}")))
            .collect::<Result<_, _>>()?;
        let hit_timing = rec.channel::<LoopTiming>(format!("{scope}/impact/loop_timing"))?;
        progress.begin(&format!("ilc d = {d}"), res.config.iterations as u64 + 1);
        let mut first: Option<f64> = None;
        let mut errors = Vec::new();
        let mut ratios = Vec::new();
        let (report, plans, with_bar) = super::bar::impact_observed(
            d,
            res.config.iterations,
            res.config.rate_hz,
            res.q_filter_hz,
            stop,
            |t| {
                if first.is_none() {
                    first = t.error_rad;
                }
                errors.push(t.error_rad);
                ratios.push(t.feedforward_ratio);
                let at_ns = t.iteration as u64 * 1_000_000_000;
                progress.tick();
                rec.write(
                    it_ch,
                    at_ns,
                    &IlcIteration {
                        timestamp: Timestamp::from_ns(at_ns),
                        iteration: t.iteration as u32,
                        error_rad: t.error_rad,
                        error_reduction: match (first, t.error_rad) {
                            (Some(f), Some(e)) if f > 0.0 => Some(1.0 - e / f),
                            _ => None,
                        },
                        feedforward_ratio: t.feedforward_ratio,
                        completed: t.completed(),
                        stop: t.stop.to_string(),
                    },
                )
            },
        )?;
        progress.tick();
        write_trial(&mut rec, &hit, &plans, &with_bar, res.period_ns)?;
        write_timing(&mut rec, hit_timing, &with_bar)?;
        rec.write(
            log_ch,
            0,
            &log_line(
                LogLevel::Info,
                format!(
                    "d = {d} rad: the bar moved {:.4} m; peak deflection {:?} rad; error before \
                     the impact {:.4} rad, back below it {} after",
                    report.bar_travel_m,
                    report.peak_deflection_rad,
                    report.error_before_rad,
                    report
                        .recovered_after_secs
                        .map_or("never".to_owned(), |s| format!("{s:.3} s"))
                ),
            ),
        )?;
        if n == 0 {
            first_errors = errors;
            first_ratios = ratios;
        }
        impacts.push(report);
    }
    progress.finish();
    let stats = rec.finish()?;
    let done: Vec<f64> = first_errors.iter().flatten().copied().collect();
    let error_reduction = match (done.first(), done.last()) {
        (Some(&f), Some(&l)) if f > 0.0 => Some(1.0 - l / f),
        _ => None,
    };
    let completed =
        first_errors.len() == res.config.iterations && first_errors.iter().all(Option::is_some);
    Ok(IlcReport {
        experiment: "ilc",
        paper_experiment: 3,
        chain: 2,
        iterations: first_errors.len(),
        error_per_iteration: first_errors,
        error_reduction,
        feedforward_ratio_per_iteration: first_ratios,
        joints: Vec::new(),
        completed,
        interrupted: stop.load(std::sync::atomic::Ordering::Relaxed),
        stop: if completed {
            "completed".into()
        } else {
            "stopped".into()
        },
        out: res.out.clone(),
        impacts,
        messages: stats
            .topics
            .iter()
            .map(|(t, s)| (t.clone(), s.message_count))
            .collect(),
    })
}

struct Logs {
    iterations: Channel<IlcIteration>,
    first: Vec<Channel<IlcSample>>,
    last: Vec<Channel<IlcSample>>,
    first_timing: Channel<LoopTiming>,
    last_timing: Channel<LoopTiming>,
    log: Channel<Log>,
}

/// Write `trial`'s tick timings on `ch`, each at its tick's time from the trial's start.
fn write_timing(
    rec: &mut Recorder,
    ch: Channel<LoopTiming>,
    trial: &TrialRecord,
) -> Result<(), WriteError> {
    for m in &trial.timing {
        rec.write(ch, m.timestamp.to_ns(), m)?;
    }
    Ok(())
}

fn write_trial(
    rec: &mut Recorder,
    channels: &[Channel<IlcSample>],
    plans: &[JointPlan],
    trial: &TrialRecord,
    period_ns: u64,
) -> Result<(), WriteError> {
    for (j, (ch, plan)) in channels.iter().zip(plans).enumerate() {
        let name = format!("joint_{}", j + 1);
        for k in 0..plan.samples() {
            let m = trial.measured[j][k];
            let (r, ff) = (trial.applied_rad[j][k], trial.feedforward_rad[j][k]);
            if !(m[0].is_finite() && m[1].is_finite() && r.is_finite()) {
                break;
            }
            let t_ns = k as u64 * period_ns;
            rec.write(
                *ch,
                t_ns,
                &IlcSample {
                    timestamp: Timestamp::from_ns(t_ns),
                    iteration: trial.iteration as u32,
                    joint: name.clone().into(),
                    desired_rad: plan.q_rad[k],
                    desired_rad_per_sec: plan.qd_rad_per_sec[k],
                    position_rad: m[0],
                    velocity_rad_per_sec: m[1],
                    error_rad: plan.q_rad[k] - m[0],
                    input_rad: r,
                    feedforward_rad: ff,
                    feedback_rad: r - ff,
                    nominal_rad: plan.r0_rad[k],
                    preset_rad: plan.preset_rad[k],
                },
            )?;
        }
    }
    Ok(())
}

fn run_n<const N: usize>(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<IlcReport, IlcRunError> {
    let e = res.experiment;
    let chain = ChainConfig::ilc(N, Orientation::Vertical);
    let mut rec = Recorder::create(&res.out).map_err(|source| IlcRunError::Output {
        path: res.out.clone(),
        source,
    })?;
    rec.config(
        &ConfigRecord::new()
            .with("toml", res.to_toml()?)
            .with("experiment", "ilc")
            .with("device", res.device.name())
            .with("vsa_version", crate::VERSION),
    )?;
    let logs = Logs {
        iterations: rec.channel("/ilc/iterations")?,
        first: (1..=N)
            .map(|n| rec.channel(format!("/ilc/first/joint_{n}")))
            .collect::<Result<_, _>>()?,
        last: (1..=N)
            .map(|n| rec.channel(format!("/ilc/last/joint_{n}")))
            .collect::<Result<_, _>>()?,
        first_timing: rec.channel("/ilc/first/loop_timing")?,
        last_timing: rec.channel("/ilc/last/loop_timing")?,
        log: rec.channel("/log")?,
    };
    let settings = LearnSettings {
        period_ns: res.period_ns,
        r_weight: res.r_weight,
        q_weight: e.state_weight(),
        epsilon: res.config.epsilon,
        q_filter_hz: res.q_filter_hz,
    };
    let start: [f64; N] = core::array::from_fn(|j| e.desired(j, 0.0).0);
    let presets: [f64; N] = core::array::from_fn(|j| res.preset_rad(j, 0.0));
    let inertia: [f64; N] =
        core::array::from_fn(|j| nominal_inertia_kg_m2(&chain, j) * res.config.inertia_scale);
    // The static test: Δ of eq. (73) at the trajectory's start.
    let settle_ns = (SETTLE_SECS * 1e9) as u64;
    let mut bus = match res.device {
        super::config::IlcDevice::Virtual => Some(virtual_bus(&chain, &res.ids, &start, &presets)?),
        super::config::IlcDevice::Sim => None,
    };
    let delta = match &mut bus {
        Some(b) => constant_disturbances(b, &chain.spring, &inertia, &start, &presets, settle_ns)?,
        None => {
            let mut probe = chain_sim::<N>(&chain, presets[0], start)?;
            constant_disturbances(
                &mut probe,
                &chain.spring,
                &inertia,
                &start,
                &presets,
                settle_ns,
            )?
        }
    };
    let mut plans = Vec::with_capacity(N);
    for j in 0..N {
        let model = DecentralizedJoint::new(
            inertia[j],
            chain.damping_nm_s_per_rad,
            chain.spring,
            delta[j],
        )?;
        plans.push(JointPlan::new(
            j,
            model,
            |t| e.desired(j, t),
            |t| res.preset_rad(j, t),
            res.samples,
            &settings,
        )?);
    }
    let plans: [JointPlan; N] = plans.try_into().map_err(|_| LearnError::Joints {
        plans: 0,
        device: N,
    })?;
    let joints: Vec<JointModelReport> = plans
        .iter()
        .map(|p| JointModelReport {
            inertia_kg_m2: p.model.inertia_kg_m2,
            damping_nm_s_per_rad: p.model.damping_nm_s_per_rad,
            disturbance_rad_per_s2: p.model.disturbance_rad_per_s2,
            convergence_factor: p.gains.max_convergence_factor,
        })
        .collect();
    rec.write(
        logs.log,
        0,
        &log_line(
            LogLevel::Info,
            format!(
                "experiment {}, {N} cube(s), R = {}, ε = {}, Q-filter {}; per joint (I, β, Δ, eq. (82) factor): {}",
                res.config.case,
                res.r_weight,
                res.config.epsilon,
                res.q_filter_hz.map_or("off".to_owned(), |f| format!("{f} Hz")),
                joints
                    .iter()
                    .map(|j| format!(
                        "({:.5} kg m², {} N m s/rad, {:.4} rad/s², {:.3})",
                        j.inertia_kg_m2,
                        j.damping_nm_s_per_rad,
                        j.disturbance_rad_per_s2,
                        j.convergence_factor
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
    )?;
    // The trials start at rest holding the nominal feed-forward's first sample.
    let hold: [f64; N] = core::array::from_fn(|j| plans[j].r0_rad[0]);
    progress.begin("ilc", res.config.iterations as u64);
    let mut first_error: Option<f64> = None;
    let mut last: Option<TrialRecord> = None;
    let on_trial = |t: &TrialRecord| -> Result<(), WriteError> {
        if t.iteration == 0 {
            write_trial(&mut rec, &logs.first, &plans, t, res.period_ns)?;
            write_timing(&mut rec, logs.first_timing, t)?;
            first_error = t.error_rad;
        }
        let reduction = match (first_error, t.error_rad) {
            (Some(f), Some(e)) if f > 0.0 => Some(1.0 - e / f),
            _ => None,
        };
        let at_ns = t.iteration as u64 * 1_000_000_000;
        rec.write(
            logs.iterations,
            at_ns,
            &IlcIteration {
                timestamp: Timestamp::from_ns(at_ns),
                iteration: t.iteration as u32,
                error_rad: t.error_rad,
                error_reduction: reduction,
                feedforward_ratio: t.feedforward_ratio,
                completed: t.completed(),
                stop: t.stop.to_string(),
            },
        )?;
        if !t.completed() {
            rec.write(
                logs.log,
                at_ns,
                &log_line(
                    LogLevel::Error,
                    format!("iteration {}: the trial {}", t.iteration, t.stop),
                ),
            )?;
        }
        last = Some(t.clone());
        progress.tick();
        Ok(())
    };
    let result = match &mut bus {
        Some(b) => {
            b.home.equilibrium_rad = hold.to_vec();
            learn(b, &plans, &settings, res.config.iterations, stop, on_trial)
        }
        None => {
            let mut device = chain_sim::<N>(&chain, presets[0], hold)?;
            learn(
                &mut device,
                &plans,
                &settings,
                res.config.iterations,
                stop,
                on_trial,
            )
        }
    };
    progress.finish();
    let trials = match result {
        Ok(t) => t,
        Err(LearnOrObserver::Learn(e)) => {
            rec.finish()?;
            return Err(e.into());
        }
        Err(LearnOrObserver::Observer(e)) => return Err(e.into()),
    };
    if let Some(t) = &last {
        write_trial(&mut rec, &logs.last, &plans, t, res.period_ns)?;
        write_timing(&mut rec, logs.last_timing, t)?;
    }
    let errors: Vec<Option<f64>> = trials.iter().map(|t| t.error_rad).collect();
    let done: Vec<f64> = errors.iter().flatten().copied().collect();
    let error_reduction = match (done.first(), done.last()) {
        (Some(&f), Some(&l)) if f > 0.0 => Some(1.0 - l / f),
        _ => None,
    };
    let stop_text = trials
        .last()
        .map_or("not run".to_owned(), |t| t.stop.to_string());
    let interrupted = trials
        .last()
        .is_some_and(|t| matches!(t.stop, crate::runner::StopReason::Interrupted));
    let stats = rec.finish()?;
    Ok(IlcReport {
        experiment: "ilc",
        paper_experiment: res.config.case,
        chain: N,
        error_reduction,
        feedforward_ratio_per_iteration: trials.iter().map(|t| t.feedforward_ratio).collect(),
        error_per_iteration: errors,
        joints,
        iterations: trials.len(),
        completed: trials.len() == res.config.iterations && trials.iter().all(|t| t.completed()),
        interrupted,
        stop: stop_text,
        out: res.out.clone(),
        impacts: Vec::new(),
        messages: stats
            .topics
            .iter()
            .map(|(t, s)| (t.clone(), s.message_count))
            .collect(),
    })
}

/// The terminal table: the error and the ratio at the first, some intermediate and the last
/// iteration.
pub fn table(r: &IlcReport) -> String {
    let n = r.error_per_iteration.len();
    let mut rows: Vec<usize> = [0usize, 1, 2, 4, 9, 19, 49, 99, 149]
        .into_iter()
        .filter(|&i| i < n)
        .collect();
    if n > 0 && !rows.contains(&(n - 1)) {
        rows.push(n - 1);
    }
    let mut t = format!(
        "Experiment {} (D3.2.2 §4.7), {} cube(s)\n{:>10} {:>16} {:>12}\n",
        r.paper_experiment, r.chain, "iteration", "error (rad)", "ff/fb"
    );
    for i in rows {
        let e = r.error_per_iteration[i].map_or("-".to_owned(), |e| format!("{e:.6}"));
        let q = r.feedforward_ratio_per_iteration[i].map_or("-".to_owned(), |q| format!("{q:.3}"));
        t += &format!("{:>10} {e:>16} {q:>12}\n", i + 1);
    }
    if let Some(red) = r.error_reduction {
        t += &format!("error reduction: {:.1} %\n", 100.0 * red);
    }
    for i in &r.impacts {
        t += &format!(
            "d = {:.2} rad: the bar moved {:.4} m, peak deflection {:.4} rad, back on track {}\n",
            i.preset_rad,
            i.bar_travel_m,
            i.peak_deflection_rad.iter().copied().fold(0.0, f64::max),
            i.recovered_after_secs
                .map_or("never".to_owned(), |s| format!("{s:.2} s after the impact"))
        );
    }
    t += &format!("status: {}\n", r.stop);
    t
}
