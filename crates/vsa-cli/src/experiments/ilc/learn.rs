//! The learning loop of D3.2.2 §4 (Fig. 31) on any device: each ILC iteration is one run of
//! the core's tick loop ([`vsa_core::run::run`]) with the TVLQR feedback and the current
//! feed-forward as one whole-arm controller ([`IlcTrial`]), the device [`Reset`] between
//! trials, and the recorded input and error handed to the learner ([`ilc::update`], then the
//! Q-filter [`ilc::q_filter`]). The same code runs on the simulator, on a virtual qbmove bus
//! and on real cubes.
//!
//! Before the first trial, per joint ([`JointPlan::new`]): the nominal feed-forward `r⁰(t)`
//! (§4.4, the inverse dynamics of the decentralized model eq. (72)), the linearization
//! eq. (76)-(77) along `(q_d, r⁰)`, the TVLQR of eq. (79)-(80) (`S(t)`, `K_on(t)`), and the
//! off-line gains eq. (83), (85), (86) (`K_off(t)`, with the eq. (82) factor reported).

use std::sync::atomic::AtomicBool;

use vsa_core::control::ilc::{
    self, DecentralizedJoint, GainReport, IlcError, IlcJoint, IlcTrial, Mat2, NewtonConfig,
    Trajectory,
};
use vsa_core::control::lqr::{self, JointSweep, LqrError, PerSample};
use vsa_core::hal::{Actuator, Clock, JointCommand, JointState, Reset};
use vsa_core::model::spring::QbmoveSpring;
use vsa_core::run::{Observer, RunSpec, Tick};

use super::spec;

/// How the learning runs (the weights of eq. (78), `ε` of eq. (85), the Q-filter, the rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnSettings {
    /// The control period (ns).
    pub period_ns: u64,
    /// `R` of eq. (78), `> 0`.
    pub r_weight: f64,
    /// `Q = [[q11, q12], [q12, q22]]` of eq. (78) as `[q11, q12, q22]`, positive semidefinite.
    pub q_weight: [f64; 3],
    /// `ε ∈ [0, 1)` of eq. (85).
    pub epsilon: f64,
    /// The Q-filter's cut-off (Hz); `None`: the literal law of the paper.
    pub q_filter_hz: Option<f64>,
}

/// Why learning could not start or go on (a trial that fails on the device is not one of
/// these: it is that iteration's outcome, and the learning stops there).
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// An ILC routine refused its input (which joint is said).
    #[error("joint {joint}: {source}")]
    Ilc {
        /// The joint (0-based).
        joint: usize,
        /// The routine's error.
        source: IlcError,
    },
    /// The Riccati sweep failed.
    #[error("joint {joint}: TVLQR: {source}")]
    Lqr {
        /// The joint (0-based).
        joint: usize,
        /// The sweep's error.
        source: LqrError,
    },
    /// A plan for a different number of joints than the device has.
    #[error("{plans} joint plans for a device of {device} joints")]
    Joints {
        /// Plans given.
        plans: usize,
        /// The device's joints.
        device: usize,
    },
}

/// One joint's learning data, from its decentralized model and desired trajectory.
#[derive(Clone, Debug)]
pub struct JointPlan {
    /// The controller's model of the joint (eq. (72)-(73)).
    pub model: DecentralizedJoint<QbmoveSpring>,
    /// `q_d(t_n)` (rad).
    pub q_rad: Vec<f64>,
    /// `q̇_d(t_n)` (rad/s).
    pub qd_rad_per_sec: Vec<f64>,
    /// `q̈_d(t_n)` (rad/s²).
    pub qdd_rad_per_s2: Vec<f64>,
    /// The preset `d(t_n)` (rad).
    pub preset_rad: Vec<f64>,
    /// The nominal feed-forward `r⁰(t_n)` (rad).
    pub r0_rad: Vec<f64>,
    /// `A(t_n)` of eq. (77).
    pub a: Vec<Mat2>,
    /// `b(t_n)` of `B = [0, b]ᵀ`, eq. (77).
    pub b: Vec<f64>,
    /// `S(t_n)` of eq. (80).
    pub s: Vec<Mat2>,
    /// `K_on(t_n)` of eq. (79).
    pub k_on: Vec<[f64; 2]>,
    /// `K_off(t_n)` of eq. (83), (85), (86).
    pub k_off: Vec<[f64; 2]>,
    /// The gains' report (the eq. (82) factor).
    pub gains: GainReport,
}

impl JointPlan {
    /// Joint `joint`'s plan: its model, desired trajectory and presets over `samples` samples
    /// of `settings.period_ns`.
    pub fn new(
        joint: usize,
        model: DecentralizedJoint<QbmoveSpring>,
        desired: impl Fn(f64) -> (f64, f64, f64),
        preset: impl Fn(f64) -> f64,
        samples: usize,
        settings: &LearnSettings,
    ) -> Result<Self, LearnError> {
        let dt = settings.period_ns as f64 * 1e-9;
        let ilc = |source| LearnError::Ilc { joint, source };
        let mut q = Vec::with_capacity(samples);
        let mut qd = Vec::with_capacity(samples);
        let mut qdd = Vec::with_capacity(samples);
        let mut d = Vec::with_capacity(samples);
        for k in 0..samples {
            let t = k as f64 * dt;
            let (a, b, c) = desired(t);
            q.push(a);
            qd.push(b);
            qdd.push(c);
            d.push(preset(t));
        }
        let traj = Trajectory {
            q_rad: &q,
            qd_rad_per_sec: &qd,
            qdd_rad_per_s2: &qdd,
            preset_rad: &d,
        };
        let mut r0 = vec![0.0; samples];
        model
            .nominal_feedforward(&traj, &NewtonConfig::default(), &mut r0)
            .map_err(ilc)?;
        let mut a = vec![[[0.0; 2]; 2]; samples];
        let mut b = vec![0.0; samples];
        model
            .linearize_along(&traj, &r0, &mut a, &mut b)
            .map_err(ilc)?;
        let b_col: Vec<[f64; 2]> = b.iter().map(|&x| [0.0, x]).collect();
        let [q11, q12, q22] = settings.q_weight;
        let mut s3 = vec![[0.0; 3]; samples];
        let mut k_on = vec![[0.0; 2]; samples];
        lqr::tvlqr_joint(
            &JointSweep {
                dt_secs: dt,
                a: PerSample::Samples(&a),
                b: PerSample::Samples(&b_col),
                q: PerSample::Constant([[q11, q12], [q12, q22]]),
                r: PerSample::Constant(settings.r_weight),
            },
            &mut s3,
            &mut k_on,
        )
        .map_err(|source| LearnError::Lqr { joint, source })?;
        let s: Vec<Mat2> = s3.iter().map(|x| [[x[0], x[1]], [x[1], x[2]]]).collect();
        let mut k_off = vec![[0.0; 2]; samples];
        let gains = ilc::offline_gains(&s, &b, settings.r_weight, settings.epsilon, &mut k_off)
            .map_err(ilc)?;
        Ok(Self {
            model,
            q_rad: q,
            qd_rad_per_sec: qd,
            qdd_rad_per_s2: qdd,
            preset_rad: d,
            r0_rad: r0,
            a,
            b,
            s,
            k_on,
            k_off,
            gains,
        })
    }

    /// The horizon (samples).
    pub fn samples(&self) -> usize {
        self.q_rad.len()
    }
}

/// The constant disturbances `Δ_i` of eq. (73) from a static test (D3.2.2 §4.3: "constant
/// disturbances Δ_i can be compensated … by a proper constant input action obtained before
/// starting the learning phase"): every joint's equilibrium commanded at `start_rad[i]` with
/// preset `preset_rad[i]` for `settle_ns`, then one reading; at rest eq. (72) gives
/// `I Δ = τ_e(q − r, d)`, so `Δ_i = τ_e(q_i − r_i, d_i)/I_i` (rad/s²) with the measured `q`,
/// `r`, `d` and the controller's spring model and inertia `inertia_kg_m2[i]`. Gravity at the
/// start pose and any offset (a parallel spring, a sagging link) go into `Δ`; what changes
/// along the trajectory is `η`, for the learning. The device is reset first and left with its
/// motors off.
pub fn constant_disturbances<D, const N: usize>(
    device: &mut D,
    spring: &QbmoveSpring,
    inertia_kg_m2: &[f64; N],
    start_rad: &[f64; N],
    preset_rad: &[f64; N],
    settle_ns: u64,
) -> Result<[f64; N], D::Error>
where
    D: Actuator + Clock + Reset,
{
    use vsa_core::model::spring::Spring as _;
    device.reset()?;
    let commands: [JointCommand; N] = core::array::from_fn(|i| JointCommand::EquilibriumPreset {
        equilibrium_rad: start_rad[i],
        preset_rad: preset_rad[i],
    });
    let t0 = device.now_ns();
    let result = (|| {
        device.set_enabled(true)?;
        device.command(&commands)?;
        device.wait_until_ns(t0 + settle_ns);
        let mut s = [JointState::default(); N];
        device.read(&mut s)?;
        Ok(s)
    })();
    let off = device.set_enabled(false);
    let s = result?;
    off?;
    Ok(core::array::from_fn(|i| {
        let u = spring
            .input_for_preset(s[i].preset_rad())
            .unwrap_or(spring.input_range().min);
        spring.torque(s[i].deflection_rad(), u) / inertia_kg_m2[i]
    }))
}

/// What one trial did.
#[derive(Clone, Debug)]
pub struct TrialRecord {
    /// The iteration (0 = the first trial, with `ff = r⁰`).
    pub iteration: usize,
    /// The paper's error measure (Fig. 34a) over the trial (rad); `None` if the trial did not
    /// complete.
    pub error_rad: Option<f64>,
    /// The feed-forward/feedback ratio (Fig. 34b); `None` if the trial did not complete or
    /// had no feedback.
    pub feedforward_ratio: Option<f64>,
    /// Why the trial ended.
    pub stop: crate::runner::StopReason,
    /// Per joint: the feed-forward played `ff^k` (rad).
    pub feedforward_rad: Vec<Vec<f64>>,
    /// Per joint: the whole input applied `r^k` (rad).
    pub applied_rad: Vec<Vec<f64>>,
    /// Per joint: the measured `[q, q̇]`.
    pub measured: Vec<Vec<[f64; 2]>>,
    /// Every observed tick's timing on the device's clock ([`crate::runner::loop_timing`]), in
    /// tick order, stamped from the trial's start; empty if the device could not be reset.
    pub timing: Vec<vsa_log::LoopTiming>,
}

/// Keeps every observed tick's [`crate::runner::loop_timing`] of a trial.
struct TimingRecorder<'a>(&'a mut Vec<vsa_log::LoopTiming>);

impl Observer for TimingRecorder<'_> {
    type Error = core::convert::Infallible;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error> {
        self.0.push(crate::runner::loop_timing(tick));
        Ok(())
    }
}

impl TrialRecord {
    /// Whether the trial ran to its end.
    pub fn completed(&self) -> bool {
        matches!(self.stop, crate::runner::StopReason::Completed)
    }
}

/// What one trial gave, without its samples.
#[derive(Clone, Debug)]
pub struct TrialSummary {
    /// The iteration (0 = the first trial).
    pub iteration: usize,
    /// The paper's error measure (rad); `None` if the trial did not complete.
    pub error_rad: Option<f64>,
    /// The feed-forward/feedback ratio; `None` if the trial did not complete or had no
    /// feedback.
    pub feedforward_ratio: Option<f64>,
    /// Why the trial ended.
    pub stop: crate::runner::StopReason,
}

impl TrialSummary {
    /// Whether the trial ran to its end.
    pub fn completed(&self) -> bool {
        matches!(self.stop, crate::runner::StopReason::Completed)
    }
}

/// Run `iterations` trials of the learning on `device` (see the [module docs](self)), handing
/// each trial's record (with its samples) to `on_trial` (for logs and progress; its error
/// ends the learning); returns every trial's summary. Learning stops after a trial that does
/// not complete (interrupted, refused, failed).
pub fn learn<D, const N: usize, E>(
    device: &mut D,
    plans: &[JointPlan; N],
    settings: &LearnSettings,
    iterations: usize,
    stop: &AtomicBool,
    on_trial: impl FnMut(&TrialRecord) -> Result<(), E>,
) -> Result<Vec<TrialSummary>, LearnOrObserver<E>>
where
    D: Actuator + Clock + Reset,
    D::Error: Send + Sync + 'static,
{
    learn_from(device, plans, settings, iterations, None, stop, on_trial).map(|l| l.trials)
}

/// What [`learn_from`] learned.
#[derive(Clone, Debug)]
pub struct Learned {
    /// Every trial's summary.
    pub trials: Vec<TrialSummary>,
    /// The feed-forward the next trial would play, per joint (rad).
    pub feedforward_rad: Vec<Vec<f64>>,
}

/// [`learn`] from the feed-forward `initial_rad` (per joint; `None`: `r⁰`), also returning
/// the feed-forward learned. `iterations = 1` with a learned feed-forward replays it once
/// (Experiment 3: the learned motion meets the bar).
pub fn learn_from<D, const N: usize, E>(
    device: &mut D,
    plans: &[JointPlan; N],
    settings: &LearnSettings,
    iterations: usize,
    initial_rad: Option<&[Vec<f64>]>,
    stop: &AtomicBool,
    mut on_trial: impl FnMut(&TrialRecord) -> Result<(), E>,
) -> Result<Learned, LearnOrObserver<E>>
where
    D: Actuator + Clock + Reset,
    D::Error: Send + Sync + 'static,
{
    if device.joints() != N {
        return Err(LearnOrObserver::Learn(LearnError::Joints {
            plans: N,
            device: device.joints(),
        }));
    }
    let n = plans.first().map_or(0, JointPlan::samples);
    let dt = settings.period_ns as f64 * 1e-9;
    let mut ff: Vec<Vec<f64>> = match initial_rad {
        Some(v) if v.len() == N && v.iter().all(|x| x.len() == n) => v.to_vec(),
        Some(_) => {
            return Err(LearnOrObserver::Learn(LearnError::Joints {
                plans: N,
                device: initial_rad.map_or(0, <[Vec<f64>]>::len),
            }));
        }
        None => plans.iter().map(|p| p.r0_rad.clone()).collect(),
    };
    let mut applied: Vec<Vec<f64>> = vec![vec![f64::NAN; n]; N];
    let mut measured: Vec<Vec<[f64; 2]>> = vec![vec![[f64::NAN; 2]; n]; N];
    let mut out = Vec::with_capacity(iterations);
    let spec = RunSpec::new(settings.period_ns, n as u64 * settings.period_ns);
    let mut timing = Vec::with_capacity(n + 1);
    for iteration in 0..iterations {
        timing.clear();
        let reset = device.reset();
        let stop_reason = match reset {
            Err(e) => crate::runner::StopReason::Failed(crate::runner::RunFailure {
                t_ns: 0,
                kind: vsa_core::hal::Error::kind(&e),
                op: None,
                error: std::sync::Arc::new(e),
            }),
            Ok(()) => {
                let limits: Vec<_> = (0..N).map(|j| device.limits(j)).collect();
                let mut ap = applied.iter_mut();
                let mut me = measured.iter_mut();
                let joints: [IlcJoint<'_>; N] = core::array::from_fn(|j| IlcJoint {
                    q_rad: &plans[j].q_rad,
                    qd_rad_per_sec: &plans[j].qd_rad_per_sec,
                    preset_rad: &plans[j].preset_rad,
                    feedforward_rad: &ff[j],
                    k_on: &plans[j].k_on,
                    limits: limits[j],
                    applied_rad: ap.next().map_or(&mut [][..], |v| &mut v[..]),
                    measured: me.next().map_or(&mut [][..], |v| &mut v[..]),
                });
                let mut trial = IlcTrial::new(joints, settings.period_ns).map_err(|source| {
                    LearnOrObserver::Learn(LearnError::Ilc { joint: 0, source })
                })?;
                let mut states = [JointState::default(); N];
                let mut commands = [JointCommand::EquilibriumPreset {
                    equilibrium_rad: 0.0,
                    preset_rad: 0.0,
                }; N];
                let outcome = vsa_core::run::run(
                    device,
                    &mut trial,
                    &spec,
                    stop,
                    &mut states,
                    &mut commands,
                    TimingRecorder(&mut timing),
                )
                .unwrap_or_else(|never: core::convert::Infallible| match never {});
                crate::runner::RunOutcome::from(outcome).stop
            }
        };
        let completed = matches!(stop_reason, crate::runner::StopReason::Completed);
        let (error_rad, ratio) = if completed {
            let errors: Vec<Vec<f64>> = (0..N)
                .map(|j| {
                    plans[j]
                        .q_rad
                        .iter()
                        .zip(&measured[j])
                        .map(|(qd, m)| qd - m[0])
                        .collect()
                })
                .collect();
            let e_refs: Vec<&[f64]> = errors.iter().map(Vec::as_slice).collect();
            let learned: Vec<Vec<f64>> = (0..N)
                .map(|j| {
                    ff[j]
                        .iter()
                        .zip(&plans[j].r0_rad)
                        .map(|(f, r)| f - r)
                        .collect()
                })
                .collect();
            let feedback: Vec<Vec<f64>> = (0..N)
                .map(|j| applied[j].iter().zip(&ff[j]).map(|(a, f)| a - f).collect())
                .collect();
            let l_refs: Vec<&[f64]> = learned.iter().map(Vec::as_slice).collect();
            let f_refs: Vec<&[f64]> = feedback.iter().map(Vec::as_slice).collect();
            (
                Some(spec::error_integral(&e_refs, dt)),
                spec::feedforward_ratio(&l_refs, &f_refs, dt),
            )
        } else {
            (None, None)
        };
        let record = TrialRecord {
            iteration,
            error_rad,
            feedforward_ratio: ratio,
            stop: stop_reason,
            feedforward_rad: ff.clone(),
            applied_rad: applied.clone(),
            measured: measured.clone(),
            timing: timing.clone(),
        };
        on_trial(&record).map_err(LearnOrObserver::Observer)?;
        out.push(TrialSummary {
            iteration,
            error_rad,
            feedforward_ratio: ratio,
            stop: record.stop,
        });
        if !completed {
            break;
        }
        for j in 0..N {
            let mut next = vec![0.0; n];
            ilc::update(
                &applied[j],
                &measured[j],
                &plans[j].q_rad,
                &plans[j].qd_rad_per_sec,
                &plans[j].k_off,
                &mut next,
            )
            .map_err(|source| LearnOrObserver::Learn(LearnError::Ilc { joint: j, source }))?;
            ilc::q_filter(&mut next, &plans[j].r0_rad, settings.q_filter_hz, dt)
                .map_err(|source| LearnOrObserver::Learn(LearnError::Ilc { joint: j, source }))?;
            ff[j] = next;
        }
    }
    Ok(Learned {
        trials: out,
        feedforward_rad: ff,
    })
}

/// [`learn`]'s error: the learning's own, or the observer's.
#[derive(Debug, thiserror::Error)]
pub enum LearnOrObserver<E> {
    /// The learning's.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The observer's.
    #[error("recording a trial: {0}")]
    Observer(E),
}
