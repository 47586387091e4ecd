//! `vsa energy`: the optimal spring for a cycle, and that cycle run on the simulator with it.
//!
//! 1. The desired cycle ([`super::config`]: sinusoids or a CSV fitted by a Fourier series) is
//!    sampled on [`SAMPLES`] points with the arm's inverse dynamics `f`, the exact `ḟ` and the
//!    spectral `f̈` (`vsa_core::control::energy::dynamics`).
//! 2. Per joint, the cycle's coefficients (§3.2, Table 1) give the optimum: `K̂` (SEA, eq. (46)
//!    or (48)) or `K̂, q̂_e` (PEA, Table 1) for a linear spring in `[k_min, k_max]`; for a qbmove
//!    (eq. (87)) the constant preset `d̂` (and the PEA's `q̂_e`) minimizing the same index
//!    through the spring's nonlinear torque (Remark 4, numerically). The costs at the bounds and
//!    of the rigid actuator come with it.
//! 3. The torque the cycle needs, rigid and with the optimum, is checked against
//!    `torque_limit_nm` before anything runs.
//! 4. The cycle runs on the torque-driven SEA or PEA of `vsa_sim::energy` with the chosen
//!    spring (the linear `K̂`, or the qbmove at `d̂`; feed-forward eq. (44), (26) or their
//!    nonlinear forms, plus the PD of [`Gains::default`]) for `cycles` cycles; the last is
//!    measured: `J₁`, `J₂` and the RMS current of eq. (64) with `K_I = 18.4 mN m/A` (§3.6.3),
//!    compared with the values the cycle gives for that spring (the coefficients for a linear
//!    one, the nonlinear cost of Remark 4 for a qbmove); they agree within [`AGREEMENT`] on the
//!    defaults, and the report says whether they did.
//!
//! # Log
//! `/energy/joint_<n>` (`vsa.EnergySample`, the measured cycle, at most
//! [`MAX_LOGGED_PER_CYCLE`] samples per joint), `/energy/cost/joint_<n>` (`vsa.EnergyCostSample`,
//! the cost curve: [`COST_CURVE_POINTS`] springs over the range, for `vsa report`),
//! `/energy/loop_timing` (`vsa.LoopTiming`, every control step of the measured cycle on the
//! simulated clock: the period is the RK4 step `h`, every part 0 s),
//! `/energy/summary` (`vsa.EnergySummary`), `/log`
//! (`foxglove.Log`) and the resolved configuration as the `config` metadata record.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use vsa_core::ConfigError;
use vsa_core::control::energy::coefficients::cycle_coefficients;
use vsa_core::control::energy::dynamics::{arm_cycle_fdd, arm_inverse_dynamics, sample_arm_cycle};
use vsa_core::control::energy::error::EnergyError;
use vsa_core::control::energy::optimal::{
    Cost, CycleSamples, PreloadBounds, SpringCurve, StiffnessBounds, pea_nonlinear_cost,
    pea_nonlinear_optimum_with_preload, pea_optimum, sea_nonlinear_cost, sea_nonlinear_motor,
    sea_nonlinear_optimum, sea_optimum,
};
use vsa_core::control::energy::spectral::SpectralDifferentiator;
use vsa_core::control::energy::trajectory::PeriodicTrajectory;
use vsa_core::control::energy::{PeaCoefficients, SeaCoefficients};
use vsa_core::model::arm::{Link, PlanarArm};
use vsa_core::model::spring::{LinearSpring, QbmoveSpring, Spring};
use vsa_log::{
    ConfigRecord, EnergyCostSample, EnergyJoint, EnergySample, EnergySummary, Log, LogLevel,
    LoopTiming, Recorder, Timestamp, WriteError,
};
use vsa_sim::energy::{
    Actuation, Desired, Effort, Gains, Run, TORQUE_CONSTANT_NM_PER_A, TrackSample, track_observed,
};

use super::JointAnswer;
use super::config::{ActuationKind, IndexKind, ModelKind, Resolved, SpringKind, TrajectorySource};
use crate::config::Invalid;
use crate::progress::Progress;

/// Samples of the analysed cycle (`2⁴·5³`: the spectral `f̈` needs prime factors ≤ 7).
pub const SAMPLES: usize = 2000;

/// The simulated `J₁`, `J₂` agree with the computed ones within this fraction on the defaults.
pub const AGREEMENT: f64 = 0.05;

/// At most this many samples per joint and cycle go to the log.
pub const MAX_LOGGED_PER_CYCLE: u32 = 2000;

/// Grid points of the qbmove's preset search (then golden section).
const PRESET_GRID: u32 = 64;

/// Why `vsa energy` did not run.
#[derive(Debug, thiserror::Error)]
pub enum EnergyRunError {
    /// A configuration value (nothing was written).
    #[error(transparent)]
    Config(#[from] Invalid),
    /// The cycle needs more torque than `torque_limit_nm` (nothing was written).
    #[error(
        "torque_limit_nm = {limit_nm} is exceeded: joint_{joint} needs {torque_nm:.4} N m at t = {t_secs:.4} s ({which}); lower the trajectory's speed or raise the limit"
    )]
    TorqueLimit {
        /// The joint, from 1.
        joint: usize,
        /// When in the cycle (s).
        t_secs: f64,
        /// The torque needed (N m).
        torque_nm: f64,
        /// The limit (N m).
        limit_nm: f64,
        /// `rigid actuator` or `with the optimal spring`.
        which: &'static str,
    },
    /// The machinery refused the cycle (nothing was written).
    #[error("{0}")]
    Energy(#[from] EnergyError),
    /// The log cannot be created.
    #[error("out = {path}: cannot create the log: {source}")]
    Output {
        /// The path.
        path: PathBuf,
        /// Why.
        source: WriteError,
    },
    /// Writing the log failed.
    #[error("writing the log: {0}")]
    Log(#[from] WriteError),
}

impl From<ConfigError> for EnergyRunError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e.into())
    }
}

/// Where the trajectory came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajectoryReport {
    /// `sinusoid` or `csv`.
    pub source: &'static str,
    /// The CSV file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// The CSV's rows used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// The Fourier fit's RMS residual per joint (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit_residual_rad: Option<Vec<f64>>,
}

/// What the simulated cycle measured on one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SimulatedJoint {
    /// `J₁` from the coefficients at the spring as run (W² s).
    pub computed_j1: f64,
    /// `J₂` from the coefficients at the spring as run (N² m² s).
    pub computed_j2: f64,
    /// `J₁` measured (W² s).
    pub measured_j1: f64,
    /// `J₂` measured (N² m² s).
    pub measured_j2: f64,
    /// The RMS motor current, eq. (64) (A).
    pub rms_current_a: f64,
}

/// One joint of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointReport {
    /// The optimum and its alternatives.
    #[serde(flatten)]
    pub answer: JointAnswer,
    /// For a qbmove: `1 − cost_at_optimum / cost_at_k_max`, the saving against its stiffest
    /// preset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saving_vs_stiffest_preset: Option<f64>,
    /// The largest motor torque of the cycle with the optimum (N m).
    pub peak_torque_nm: f64,
    /// The largest motor torque of the rigid actuator (N m).
    pub peak_rigid_torque_nm: f64,
    /// The simulated cycle; absent when it did not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulated: Option<SimulatedJoint>,
}

/// The simulation's settings and agreement.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulationReport {
    /// Cycles run (the last measured).
    pub cycles: u32,
    /// RK4 steps per cycle.
    pub steps_per_cycle: u32,
    /// The PD's `k_p` (N m/rad).
    pub kp_nm_per_rad: f64,
    /// The PD's `k_d` (N m s/rad).
    pub kd_nm_s_per_rad: f64,
    /// The largest `|measured/computed − 1|` over joints and both indices.
    pub max_relative_deviation: f64,
    /// `max_relative_deviation ≤` [`AGREEMENT`].
    pub within_5_percent: bool,
    /// The largest `|q_d − q|` of the measured cycle (rad).
    pub max_tracking_error_rad: f64,
}

/// What `vsa energy` found (its `--json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnergyReport {
    /// The arm.
    pub model: ModelKind,
    /// The actuator.
    pub actuation: ActuationKind,
    /// The index minimized.
    pub index: IndexKind,
    /// The spring.
    pub spring: SpringKind,
    /// The cycle's period (s).
    pub period_secs: f64,
    /// Where the trajectory came from.
    pub trajectory: TrajectoryReport,
    /// Per joint, `joint_1`, `joint_2`, ….
    pub joints: BTreeMap<String, JointReport>,
    /// `1 − Σ cost(optimum) / Σ cost(rigid)` of the index minimized (a fraction).
    pub saving_vs_rigid: f64,
    /// For a qbmove: `1 − Σ cost(optimum) / Σ cost(stiffest preset)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saving_vs_stiffest_preset: Option<f64>,
    /// The simulated cycle; absent when it did not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulation: Option<SimulationReport>,
    /// Why the simulation did not run, when it did not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_simulated: Option<String>,
    /// The log.
    pub out: PathBuf,
    /// The stop flag ended the run before the simulation finished.
    pub interrupted: bool,
    /// Every part ran.
    pub completed: bool,
    /// `completed`, `interrupted` or what failed.
    pub stop: String,
}

/// An arm of point masses at the link ends (massless rods) with the core's planar dynamics.
pub fn point_mass_arm<const N: usize>(
    mass_kg: [f64; N],
    length_m: [f64; N],
    damping_nm_s_per_rad: [f64; N],
    gravity_m_per_s2: f64,
) -> Result<PlanarArm<N, LinearSpring>, ConfigError> {
    let links = core::array::from_fn(|j| Link {
        mass_kg: mass_kg[j],
        com_m: length_m[j],
        inertia_kg_m2: 0.0,
        length_m: length_m[j],
    });
    PlanarArm::new(
        links,
        damping_nm_s_per_rad,
        [LinearSpring::PAPER_2_4_1; N],
        gravity_m_per_s2,
    )
}

/// The sampled cycle: per joint `q, q̇, q̈, f, ḟ, f̈` (joint-major, [`SAMPLES`] each).
pub struct Cycle {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    f: Vec<f64>,
    fd: Vec<f64>,
    fdd: Vec<f64>,
    /// The period (s).
    pub period_secs: f64,
}

impl Cycle {
    /// Sample `arm` along `trajectories` (see the [module docs](self)).
    pub fn sample<const N: usize, T: PeriodicTrajectory>(
        arm: &PlanarArm<N, LinearSpring>,
        trajectories: &[T; N],
    ) -> Result<Self, EnergyError> {
        let n = SAMPLES;
        let mut c = Cycle {
            q: vec![0.0; N * n],
            qd: vec![0.0; N * n],
            qdd: vec![0.0; N * n],
            f: vec![0.0; N * n],
            fd: vec![0.0; N * n],
            fdd: vec![0.0; N * n],
            period_secs: 0.0,
        };
        c.period_secs = sample_arm_cycle(
            arm,
            trajectories,
            n,
            &mut c.q,
            &mut c.qd,
            &mut c.qdd,
            &mut c.f,
            &mut c.fd,
        )?;
        let mut tw = vec![nalgebra::Complex::new(0.0, 0.0); n];
        let mut ws = vec![nalgebra::Complex::new(0.0, 0.0); 3 * n];
        let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws)?;
        arm_cycle_fdd(&mut sd, c.period_secs, N, &c.fd, &mut c.fdd)?;
        Ok(c)
    }

    fn range(j: usize) -> core::ops::Range<usize> {
        j * SAMPLES..(j + 1) * SAMPLES
    }

    /// Joint `j`'s samples.
    pub fn joint(&self, j: usize) -> CycleSamples<'_> {
        let r = Self::range(j);
        CycleSamples {
            q_rad: &self.q[r.clone()],
            q_dot_rad_per_sec: &self.qd[r.clone()],
            q_ddot_rad_per_sec2: &self.qdd[r.clone()],
            f_nm: &self.f[r.clone()],
            f_dot_nm_per_sec: &self.fd[r.clone()],
            f_ddot_nm_per_sec2: &self.fdd[r],
            dt_secs: self.period_secs / SAMPLES as f64,
        }
    }

    /// Joint `j`'s coefficients (§3.2, Table 1).
    pub fn coefficients(
        &self,
        j: usize,
        motor_inertia_kg_m2: f64,
    ) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
        let s = self.joint(j);
        cycle_coefficients(
            j,
            motor_inertia_kg_m2,
            None,
            self.period_secs,
            s.q_rad,
            s.q_dot_rad_per_sec,
            s.q_ddot_rad_per_sec2,
            s.f_nm,
            s.f_dot_nm_per_sec,
            s.f_ddot_nm_per_sec2,
        )
    }

    /// The pre-load range searched for joint `j`: its motion's range widened by 3 rad.
    pub fn preload_bounds(&self, j: usize) -> Result<PreloadBounds, ConfigError> {
        let q = self.joint(j).q_rad;
        let (lo, hi) = q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        PreloadBounds::new(lo - 3.0, hi + 3.0)
    }
}

/// The cost of `index`.
pub fn cost_of(index: IndexKind) -> Cost {
    match index {
        IndexKind::J1 => Cost::SquaredPower,
        IndexKind::J2 => Cost::SquaredTorque,
    }
}

fn saving(cost: f64, reference: f64) -> f64 {
    if reference > 0.0 {
        1.0 - cost / reference
    } else {
        0.0
    }
}

/// `1 − Σ cost(optimum) / Σ cost(rigid)`.
pub(crate) fn total_saving(joints: &[JointAnswer]) -> f64 {
    let best: f64 = joints.iter().map(|j| j.cost_at_optimum).sum();
    let rigid: f64 = joints.iter().map(|j| j.cost_rigid).sum();
    saving(best, rigid)
}

/// Joint `j`'s optimal linear spring in `[k_lo, k_hi]` (with the coefficients it came from).
pub fn linear_optimum(
    c: &Cycle,
    j: usize,
    motor_inertia_kg_m2: f64,
    actuation: ActuationKind,
    cost: Cost,
    (k_lo, k_hi): (f64, f64),
) -> Result<(JointAnswer, (SeaCoefficients, PeaCoefficients)), EnergyError> {
    let bounds = StiffnessBounds::new(k_lo, k_hi)?;
    let coeffs = c.coefficients(j, motor_inertia_kg_m2)?;
    let answer = match actuation {
        ActuationKind::Sea => {
            let o = sea_optimum(&coeffs.0, cost, bounds)?;
            JointAnswer {
                optimal_stiffness_nm_per_rad: o.stiffness_nm_per_rad,
                optimal_preload_rad: None,
                optimal_preset_rad: None,
                cost_at_optimum: o.cost,
                cost_at_k_min: o.cost_at_k_min,
                cost_at_k_max: o.cost_at_k_max,
                cost_rigid: o.cost_rigid,
                saving_vs_rigid: saving(o.cost, o.cost_rigid),
            }
        }
        ActuationKind::Pea => {
            let o = pea_optimum(&coeffs.1, cost, bounds, c.preload_bounds(j)?)?;
            JointAnswer {
                optimal_stiffness_nm_per_rad: o.stiffness_nm_per_rad,
                optimal_preload_rad: Some(o.preload_rad),
                optimal_preset_rad: None,
                cost_at_optimum: o.cost,
                cost_at_k_min: o.cost_at_k_min,
                cost_at_k_max: o.cost_at_k_max,
                cost_rigid: o.cost_rigid,
                saving_vs_rigid: saving(o.cost, o.cost_rigid),
            }
        }
    };
    Ok((answer, coeffs))
}

/// Joint `j`'s optimal constant qbmove preset (eq. (87), Remark 4).
fn qbmove_optimum(
    c: &Cycle,
    j: usize,
    motor_inertia_kg_m2: f64,
    actuation: ActuationKind,
    cost: Cost,
) -> Result<JointAnswer, EnergyError> {
    let spring = QbmoveSpring::PAPER_EQ_87;
    let s = c.joint(j);
    let (o, preload) = match actuation {
        ActuationKind::Sea => (
            sea_nonlinear_optimum(&spring, &s, motor_inertia_kg_m2, cost, PRESET_GRID)?,
            None,
        ),
        ActuationKind::Pea => {
            let o = pea_nonlinear_optimum_with_preload(
                &spring,
                c.preload_bounds(j)?,
                &s,
                cost,
                PRESET_GRID,
            )?;
            (o.optimum, Some(o.preload_rad))
        }
    };
    Ok(JointAnswer {
        optimal_stiffness_nm_per_rad: o.stiffness_at_zero_nm_per_rad,
        optimal_preload_rad: preload,
        optimal_preset_rad: Some(o.parameter),
        cost_at_optimum: o.cost,
        cost_at_k_min: o.cost_at_min,
        cost_at_k_max: o.cost_at_max,
        cost_rigid: o.cost_rigid,
        saving_vs_rigid: saving(o.cost, o.cost_rigid),
    })
}

/// The simulated actuation of a linear spring.
pub(crate) fn actuation<const N: usize>(
    kind: ActuationKind,
    stiffness_nm_per_rad: [f64; N],
    preload_rad: [f64; N],
    motor_inertia_kg_m2: [f64; N],
) -> Actuation<N> {
    match kind {
        ActuationKind::Sea => Actuation::Sea {
            stiffness_nm_per_rad,
            motor_inertia_kg_m2,
        },
        ActuationKind::Pea => Actuation::Pea {
            stiffness_nm_per_rad,
            preload_rad,
        },
    }
}

/// Run the cycle on the torque-driven plant of `vsa_sim::energy` (see the [module
/// docs](self)), handing each step of the measured cycle to `observe`.
pub(crate) fn simulate_cycle<const N: usize, T: PeriodicTrajectory>(
    arm: &PlanarArm<N, LinearSpring>,
    trajectories: &[T; N],
    c: &Cycle,
    act: &Actuation<N>,
    cycles: u32,
    steps_per_cycle: u32,
    observe: impl FnMut(&TrackSample<N>),
) -> Result<Effort<N>, EnergyError> {
    let n = SAMPLES;
    let run = Run {
        period_secs: c.period_secs,
        cycles,
        steps_per_cycle,
        gains: Gains::default(),
        torque_constant_nm_per_a: TORQUE_CONSTANT_NM_PER_A,
    };
    // The desired motion and inverse dynamics at t: exact for q, ḟ from the core; f̈ from the
    // sampled spectral one, interpolated linearly between samples.
    let dt = c.period_secs / n as f64;
    let desired = |t: f64| -> [Desired; N] {
        let d = core::array::from_fn(|j| trajectories[j].at(t));
        let (f, fd) = arm_inverse_dynamics(arm, &d);
        let x = (t / dt).rem_euclid(n as f64);
        let i = (x.floor() as usize).min(n - 1);
        let w = x - i as f64;
        core::array::from_fn(|j| {
            let a = c.fdd[j * n + i];
            let b = c.fdd[j * n + (i + 1) % n];
            Desired {
                q_rad: d[j].q,
                qd_rad_per_sec: d[j].qd,
                qdd_rad_per_s2: d[j].qdd,
                f_nm: f[j],
                fd_nm_per_sec: fd[j],
                fdd_nm_per_s2: a + w * (b - a),
            }
        })
    };
    Ok(track_observed(arm, act, &run, desired, observe)?)
}

/// A torque's magnitude (N m) and when in the cycle (s).
type Peak = (f64, f64);

/// The largest `|τ|` of joint `j`'s motor over the cycle and when: with the spring `answer`
/// (a linear `K̂`, or the qbmove at `d̂` through its nonlinear torque), and rigid.
fn peak_torques(
    c: &Cycle,
    j: usize,
    motor_inertia_kg_m2: f64,
    actuation: ActuationKind,
    spring: SpringKind,
    answer: &JointAnswer,
) -> Result<(Peak, Peak), EnergyError> {
    let s = c.joint(j);
    let k = answer.optimal_stiffness_nm_per_rad;
    let qe = answer.optimal_preload_rad.unwrap_or(0.0);
    let qb = QbmoveSpring::PAPER_EQ_87;
    let d = answer.optimal_preset_rad.unwrap_or(0.0);
    let mut with_spring = (0.0_f64, 0.0);
    let mut rigid = (0.0_f64, 0.0);
    for i in 0..SAMPLES {
        let t = i as f64 * s.dt_secs;
        let (q, qdd, f) = (s.q_rad[i], s.q_ddot_rad_per_sec2[i], s.f_nm[i]);
        let with = match (spring, actuation) {
            (SpringKind::Linear, ActuationKind::Sea) => {
                motor_inertia_kg_m2 * (s.f_ddot_nm_per_sec2[i] / k + qdd) + f
            }
            (SpringKind::Linear, ActuationKind::Pea) => f + k * (q - qe),
            (SpringKind::Qbmove, ActuationKind::Sea) => {
                let th = sea_nonlinear_motor(
                    &qb,
                    d,
                    [q, s.q_dot_rad_per_sec[i], qdd],
                    [f, s.f_dot_nm_per_sec[i], s.f_ddot_nm_per_sec2[i]],
                )?;
                motor_inertia_kg_m2 * th[2] + f
            }
            (SpringKind::Qbmove, ActuationKind::Pea) => f + qb.torque(q - qe, d),
        };
        let without = match actuation {
            ActuationKind::Sea => motor_inertia_kg_m2 * qdd + f,
            ActuationKind::Pea => f,
        };
        if with.abs() > with_spring.0 || !with.is_finite() {
            with_spring = (with.abs(), t);
        }
        if without.abs() > rigid.0 {
            rigid = (without.abs(), t);
        }
    }
    Ok((with_spring, rigid))
}

/// Points of the cost curves on `/energy/cost/joint_<n>`.
pub const COST_CURVE_POINTS: usize = 201;

/// Joint `j`'s `J₁` and `J₂` over [`COST_CURVE_POINTS`] springs: a linear spring's stiffness
/// spaced geometrically over `[k_min, k_max]` (from the cycle's coefficients `coeffs`), or the
/// qbmove's preset spaced evenly over its range (the nonlinear cost of Remark 4); the PEA's
/// pre-load held at the optimum's.
fn cost_curve(
    res: &Resolved,
    cycle: &Cycle,
    j: usize,
    answer: &JointAnswer,
    coeffs: Option<&(SeaCoefficients, PeaCoefficients)>,
) -> Result<Vec<EnergyCostSample>, EnergyRunError> {
    let cfg = &res.config;
    let qe = answer.optimal_preload_rad;
    let joint = format!("joint_{}", j + 1);
    let last = (COST_CURVE_POINTS - 1) as f64;
    let mut out = Vec::with_capacity(COST_CURVE_POINTS);
    match (cfg.spring, coeffs) {
        (SpringKind::Linear, Some((sea, pea))) => {
            let (lo, hi) = (cfg.k_min_nm_per_rad, cfg.k_max_nm_per_rad);
            for i in 0..COST_CURVE_POINTS {
                let k = lo * (hi / lo).powf(i as f64 / last);
                let (j1, j2) = match (cfg.actuation, qe) {
                    (ActuationKind::Pea, Some(q)) => (pea.j1(k, q), pea.j2(k, q)),
                    _ => (sea.j1(k), sea.j2(k)),
                };
                out.push(EnergyCostSample {
                    timestamp: Timestamp::from_ns(0),
                    joint: joint.clone().into(),
                    stiffness_nm_per_rad: k,
                    preset_rad: None,
                    preload_rad: qe,
                    computed_j1: j1,
                    computed_j2: j2,
                });
            }
        }
        _ => {
            let spring = QbmoveSpring::PAPER_EQ_87;
            let (lo, hi) = spring.parameter_range();
            let s = cycle.joint(j);
            let jm = res.motor_inertia_kg_m2[j];
            for i in 0..COST_CURVE_POINTS {
                let d = lo + (hi - lo) * i as f64 / last;
                let at = |cost| match (cfg.actuation, qe) {
                    (ActuationKind::Pea, Some(q)) => pea_nonlinear_cost(&spring, d, q, &s, cost),
                    _ => sea_nonlinear_cost(&spring, d, &s, jm, cost),
                };
                out.push(EnergyCostSample {
                    timestamp: Timestamp::from_ns(0),
                    joint: joint.clone().into(),
                    stiffness_nm_per_rad: spring.stiffness_at_zero(d),
                    preset_rad: Some(d),
                    preload_rad: qe,
                    computed_j1: at(Cost::SquaredPower)?,
                    computed_j2: at(Cost::SquaredTorque)?,
                });
            }
        }
    }
    Ok(out)
}

fn log_line(level: LogLevel, t_ns: u64, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(t_ns),
        level,
        message,
        name: "vsa energy".into(),
        file: file!().into(),
        line: line!(),
    }
}

fn secs_to_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Analyse, check, simulate and log `res` (see the [module docs](self)). The log is finalized
/// whatever happens once it is created; errors before it is created (configuration, torque
/// limit, a cycle the machinery refuses) leave nothing behind.
pub fn run(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<EnergyReport, EnergyRunError> {
    match res.joints {
        1 => run_n::<1>(res, stop, progress),
        2 => run_n::<2>(res, stop, progress),
        other => Err(Invalid::new("model", other, "has 1 or 2 joints").into()),
    }
}

fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    core::array::from_fn(|j| v[j])
}

fn run_n<const N: usize>(
    res: &Resolved,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<EnergyReport, EnergyRunError> {
    let cfg = &res.config;
    let arm = point_mass_arm::<N>(
        array(&res.mass_kg),
        array(&res.length_m),
        array(&res.damping_nm_s_per_rad),
        res.gravity_m_per_s2,
    )?;
    let traj: [_; N] = core::array::from_fn(|j| res.trajectories[j]);
    let jm: [f64; N] = array(&res.motor_inertia_kg_m2);
    let cycle = Cycle::sample(&arm, &traj)?;
    let cost = cost_of(cfg.index);

    // The optimum per joint, and the torque it needs.
    let mut answers = Vec::with_capacity(N);
    let mut coeffs = Vec::with_capacity(N);
    for (j, &jm_j) in jm.iter().enumerate() {
        match cfg.spring {
            SpringKind::Linear => {
                let (a, c) = linear_optimum(
                    &cycle,
                    j,
                    jm_j,
                    cfg.actuation,
                    cost,
                    (cfg.k_min_nm_per_rad, cfg.k_max_nm_per_rad),
                )?;
                answers.push(a);
                coeffs.push(c);
            }
            SpringKind::Qbmove => {
                answers.push(qbmove_optimum(&cycle, j, jm_j, cfg.actuation, cost)?);
            }
        }
    }
    let mut joints = BTreeMap::new();
    for (j, a) in answers.iter().enumerate() {
        let (with, rigid) = peak_torques(&cycle, j, jm[j], cfg.actuation, cfg.spring, a)?;
        for (which, (tau, t)) in [("rigid actuator", rigid), ("with the optimal spring", with)] {
            if tau.is_nan() || tau > cfg.torque_limit_nm {
                return Err(EnergyRunError::TorqueLimit {
                    joint: j + 1,
                    t_secs: t,
                    torque_nm: tau,
                    limit_nm: cfg.torque_limit_nm,
                    which,
                });
            }
        }
        joints.insert(
            format!("joint_{}", j + 1),
            JointReport {
                answer: *a,
                saving_vs_stiffest_preset: (cfg.spring == SpringKind::Qbmove)
                    .then(|| saving(a.cost_at_optimum, a.cost_at_k_max)),
                peak_torque_nm: with.0,
                peak_rigid_torque_nm: rigid.0,
                simulated: None,
            },
        );
    }
    let saving_vs_stiffest_preset = (cfg.spring == SpringKind::Qbmove).then(|| {
        saving(
            answers.iter().map(|a| a.cost_at_optimum).sum(),
            answers.iter().map(|a| a.cost_at_k_max).sum(),
        )
    });
    let mut report = EnergyReport {
        model: cfg.model,
        actuation: cfg.actuation,
        index: cfg.index,
        spring: cfg.spring,
        period_secs: cycle.period_secs,
        trajectory: match &res.source {
            TrajectorySource::Sinusoid => TrajectoryReport {
                source: "sinusoid",
                path: None,
                samples: None,
                fit_residual_rad: None,
            },
            TrajectorySource::Csv {
                path,
                samples,
                fit_residual_rad,
            } => TrajectoryReport {
                source: "csv",
                path: Some(path.clone()),
                samples: Some(*samples),
                fit_residual_rad: Some(fit_residual_rad.clone()),
            },
        },
        joints,
        saving_vs_rigid: total_saving(&answers),
        saving_vs_stiffest_preset,
        simulation: None,
        not_simulated: None,
        out: res.out.clone(),
        interrupted: false,
        completed: false,
        stop: String::new(),
    };

    let k: Vec<f64> = answers
        .iter()
        .map(|a| a.optimal_stiffness_nm_per_rad)
        .collect();
    let presets: Vec<f64> = answers
        .iter()
        .map(|a| a.optimal_preset_rad.unwrap_or(0.0))
        .collect();
    check_step(res, cycle.period_secs, &k, &presets)?;

    // The log: from here on it is finalized whatever happens.
    let mut rec = Recorder::create(&res.out).map_err(|source| EnergyRunError::Output {
        path: res.out.clone(),
        source,
    })?;
    let outcome = simulate_and_log(
        res,
        &arm,
        &traj,
        &cycle,
        &answers,
        &coeffs,
        stop,
        progress,
        &mut rec,
        &mut report,
    );
    progress.finish();
    let finished = rec.finish();
    outcome?;
    finished?;
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn simulate_and_log<const N: usize, T: PeriodicTrajectory>(
    res: &Resolved,
    arm: &PlanarArm<N, LinearSpring>,
    traj: &[T; N],
    cycle: &Cycle,
    answers: &[JointAnswer],
    coeffs: &[(SeaCoefficients, PeaCoefficients)],
    stop: &AtomicBool,
    progress: &mut dyn Progress,
    rec: &mut Recorder,
    report: &mut EnergyReport,
) -> Result<(), EnergyRunError> {
    let cfg = &res.config;
    rec.config(
        &ConfigRecord::new()
            .with(
                "toml",
                res.to_toml()
                    .map_err(|e| Invalid::new("config", "", e.to_string()))?,
            )
            .with("experiment", "energy")
            .with("device", "sim")
            .with("vsa_version", crate::VERSION),
    )?;
    let log_ch = rec.channel::<Log>("/log")?;
    let sample_ch = (1..=N)
        .map(|j| rec.channel::<EnergySample>(format!("/energy/joint_{j}")))
        .collect::<Result<Vec<_>, _>>()?;
    let summary_ch = rec.channel::<EnergySummary>("/energy/summary")?;
    let timing_ch = rec.channel::<LoopTiming>("/energy/loop_timing")?;
    let cost_ch = (1..=N)
        .map(|j| rec.channel::<EnergyCostSample>(format!("/energy/cost/joint_{j}")))
        .collect::<Result<Vec<_>, _>>()?;
    for (j, ch) in cost_ch.iter().enumerate() {
        for sample in cost_curve(res, cycle, j, &answers[j], coeffs.get(j))? {
            rec.write(*ch, 0, &sample)?;
        }
    }
    for (name, j) in &report.joints {
        let a = &j.answer;
        let mut line = format!(
            "{name}: K̂ = {:.6} N m/rad, cost {:.6e} (rigid {:.6e}, saving {:.1} %)",
            a.optimal_stiffness_nm_per_rad,
            a.cost_at_optimum,
            a.cost_rigid,
            100.0 * a.saving_vs_rigid
        );
        if let Some(qe) = a.optimal_preload_rad {
            line.push_str(&format!(", q̂_e = {qe:.6} rad"));
        }
        if let Some(d) = a.optimal_preset_rad {
            line.push_str(&format!(", qbmove preset d̂ = {d:.6} rad"));
        }
        rec.write(log_ch, 0, &log_line(LogLevel::Info, 0, line))?;
    }
    if stop.load(Ordering::Relaxed) {
        report.interrupted = true;
        report.stop = "interrupted".into();
        return Ok(());
    }
    let k: [f64; N] = core::array::from_fn(|j| answers[j].optimal_stiffness_nm_per_rad);
    let qe: [f64; N] = core::array::from_fn(|j| answers[j].optimal_preload_rad.unwrap_or(0.0));
    let jm: [f64; N] = array(&res.motor_inertia_kg_m2);
    let preset: [f64; N] = core::array::from_fn(|j| answers[j].optimal_preset_rad.unwrap_or(0.0));
    let spring = QbmoveSpring::PAPER_EQ_87;
    let act = match (cfg.spring, cfg.actuation) {
        (SpringKind::Linear, kind) => actuation(kind, k, qe, jm),
        (SpringKind::Qbmove, ActuationKind::Sea) => Actuation::SeaQbmove {
            spring,
            preset_rad: preset,
            motor_inertia_kg_m2: jm,
        },
        (SpringKind::Qbmove, ActuationKind::Pea) => Actuation::PeaQbmove {
            spring,
            preset_rad: preset,
            preload_rad: qe,
        },
    };
    let stride = cfg.steps_per_cycle.div_ceil(MAX_LOGGED_PER_CYCLE).max(1);
    let mut step = 0_u32;
    let mut write_error = None;
    progress.begin("simulated cycle", u64::from(cfg.steps_per_cycle));
    let simulated = simulate_cycle(
        arm,
        traj,
        cycle,
        &act,
        cfg.cycles,
        cfg.steps_per_cycle,
        |s| {
            progress.tick();
            let logged = step.is_multiple_of(stride);
            step += 1;
            if write_error.is_some() {
                return;
            }
            let t_ns = secs_to_ns(s.t_secs);
            // The simulated clock is the step count (t = step·h): each tick starts on time, one
            // step after the previous, and computing the torque takes no simulated time.
            let timing = LoopTiming {
                timestamp: Timestamp::from_ns(t_ns),
                tick: u64::from(s.step),
                period_secs: (s.step > 0).then_some(s.step_secs),
                late_secs: 0.0,
                read_secs: 0.0,
                control_secs: 0.0,
                write_secs: 0.0,
                overrun: false,
            };
            if let Err(e) = rec.write(timing_ch, t_ns, &timing) {
                write_error = Some(e);
                return;
            }
            if !logged {
                return;
            }
            for (j, ch) in sample_ch.iter().enumerate() {
                let tau = s.motor_torque_nm[j];
                let msg = EnergySample {
                    timestamp: Timestamp::from_ns(t_ns),
                    joint: format!("joint_{}", j + 1).into(),
                    desired_rad: s.desired_rad[j],
                    position_rad: s.position_rad[j],
                    velocity_rad_per_sec: s.velocity_rad_per_sec[j],
                    motor_position_rad: s.motor_position_rad[j],
                    motor_velocity_rad_per_sec: s.motor_velocity_rad_per_sec[j],
                    motor_torque_nm: tau,
                    motor_power_w: tau * s.motor_velocity_rad_per_sec[j],
                    motor_current_a: tau / TORQUE_CONSTANT_NM_PER_A,
                };
                if let Err(e) = rec.write(*ch, t_ns, &msg) {
                    write_error = Some(e);
                    return;
                }
            }
        },
    );
    if let Some(e) = write_error {
        return Err(e.into());
    }
    let effort = match simulated {
        Ok(e) => e,
        Err(e) => {
            let why = format!("the simulated cycle failed: {e}");
            rec.write(log_ch, 0, &log_line(LogLevel::Error, 0, why.clone()))?;
            report.stop = why;
            return Ok(());
        }
    };
    let mut max_dev = 0.0_f64;
    let mut summary_joints = Vec::with_capacity(N);
    for j in 0..N {
        let (cj1, cj2) = match (cfg.spring, cfg.actuation) {
            (SpringKind::Linear, ActuationKind::Sea) => {
                let (sea, _) = &coeffs[j];
                (sea.j1(k[j]), sea.j2(k[j]))
            }
            (SpringKind::Linear, ActuationKind::Pea) => {
                let (_, pea) = &coeffs[j];
                (pea.j1(k[j], qe[j]), pea.j2(k[j], qe[j]))
            }
            (SpringKind::Qbmove, ActuationKind::Sea) => {
                let c = |cost| sea_nonlinear_cost(&spring, preset[j], &cycle.joint(j), jm[j], cost);
                (c(Cost::SquaredPower)?, c(Cost::SquaredTorque)?)
            }
            (SpringKind::Qbmove, ActuationKind::Pea) => {
                let c = |cost| pea_nonlinear_cost(&spring, preset[j], qe[j], &cycle.joint(j), cost);
                (c(Cost::SquaredPower)?, c(Cost::SquaredTorque)?)
            }
        };
        for (m, c) in [(effort.j1[j], cj1), (effort.j2[j], cj2)] {
            let dev = if c > 0.0 {
                (m / c - 1.0).abs()
            } else {
                m.abs()
            };
            max_dev = max_dev.max(dev);
        }
        let name = format!("joint_{}", j + 1);
        let sim = SimulatedJoint {
            computed_j1: cj1,
            computed_j2: cj2,
            measured_j1: effort.j1[j],
            measured_j2: effort.j2[j],
            rms_current_a: effort.rms_current_a[j],
        };
        if let Some(r) = report.joints.get_mut(&name) {
            r.simulated = Some(sim);
        }
        summary_joints.push(EnergyJoint {
            joint: name.into(),
            stiffness_nm_per_rad: k[j],
            preload_rad: answers[j].optimal_preload_rad,
            preset_rad: answers[j].optimal_preset_rad,
            computed_j1: cj1,
            computed_j2: cj2,
            measured_j1: effort.j1[j],
            measured_j2: effort.j2[j],
            rms_current_a: effort.rms_current_a[j],
        });
    }
    let gains = Gains::default();
    report.simulation = Some(SimulationReport {
        cycles: cfg.cycles,
        steps_per_cycle: cfg.steps_per_cycle,
        kp_nm_per_rad: gains.kp_nm_per_rad,
        kd_nm_s_per_rad: gains.kd_nm_s_per_rad,
        max_relative_deviation: max_dev,
        within_5_percent: max_dev <= AGREEMENT,
        max_tracking_error_rad: effort.max_tracking_error_rad,
    });
    let end_ns = secs_to_ns(cycle.period_secs);
    let level = if max_dev <= AGREEMENT {
        LogLevel::Info
    } else {
        LogLevel::Warning
    };
    rec.write(
        log_ch,
        end_ns,
        &log_line(
            level,
            end_ns,
            format!(
                "simulated cycle: measured J1/J2 within {:.2} % of the computed ones (max \
                 tracking error {:.3e} rad)",
                100.0 * max_dev,
                effort.max_tracking_error_rad
            ),
        ),
    )?;
    rec.write(
        summary_ch,
        end_ns,
        &EnergySummary {
            timestamp: Timestamp::from_ns(end_ns),
            actuation: lower(cfg.actuation),
            index: lower(cfg.index),
            spring: lower(cfg.spring),
            period_secs: cycle.period_secs,
            saving_vs_rigid: report.saving_vs_rigid,
            max_relative_deviation: max_dev,
            max_tracking_error_rad: effort.max_tracking_error_rad,
            joints: summary_joints,
        },
    )?;
    report.completed = true;
    report.stop = "completed".into();
    Ok(())
}

/// The RK4 step must resolve the SEA's fastest motor mode: the PD's damping `k_d/J_m` and the
/// motor on its spring `√((K + k_p)/J_m)` (for a qbmove, `K` is its stiffness at twice the
/// zero-deflection value, a margin for its stiffening). RK4 is stable on the negative real axis
/// to `h λ ≈ 2.78`; this asks `h λ ≤ 2`, and names the smallest `steps_per_cycle` that does.
fn check_step(
    res: &Resolved,
    period_secs: f64,
    stiffness_nm_per_rad: &[f64],
    preset_rad: &[f64],
) -> Result<(), EnergyRunError> {
    let cfg = &res.config;
    if cfg.actuation == ActuationKind::Pea {
        return Ok(());
    }
    let g = Gains::default();
    let mut rate = 0.0_f64;
    for (j, jm) in res.motor_inertia_kg_m2.iter().enumerate() {
        let k = match cfg.spring {
            SpringKind::Linear => stiffness_nm_per_rad[j],
            SpringKind::Qbmove => 2.0 * QbmoveSpring::PAPER_EQ_87.stiffness(0.0, preset_rad[j]),
        };
        rate = rate.max(g.kd_nm_s_per_rad / jm + ((k + g.kp_nm_per_rad) / jm).sqrt());
    }
    let h = period_secs / f64::from(cfg.steps_per_cycle);
    if h * rate > 2.0 {
        let needed = (period_secs * rate / 2.0).ceil();
        return Err(Invalid::new(
            "steps_per_cycle",
            cfg.steps_per_cycle,
            format!(
                "is too few for this spring: the motor's fastest mode ({rate:.0} rad/s) needs at \
                 least {needed} RK4 steps per cycle of {period_secs:.4} s"
            ),
        )
        .into());
    }
    Ok(())
}

/// A unit enum's serde name.
fn lower<T: Serialize>(v: T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// The table `vsa energy` prints.
pub fn table(r: &EnergyReport) -> String {
    use std::fmt::Write as _;
    let unit = match r.index {
        IndexKind::J1 => "W² s",
        IndexKind::J2 => "N² m² s",
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} {}, {} spring, minimizing {} ({unit}); cycle T = {:.4} s ({})",
        lower(r.model),
        lower(r.actuation),
        lower(r.spring),
        lower(r.index),
        r.period_secs,
        r.trajectory.source
    );
    let _ = writeln!(
        s,
        "{:<8} {:>12} {:>10} {:>10} {:>12} {:>12} {:>12} {:>12} {:>8}",
        "joint",
        "K̂ (N m/rad)",
        "q̂_e (rad)",
        "d̂ (rad)",
        "J at K̂",
        "J at K_min",
        "J at K_max",
        "J rigid",
        "saving"
    );
    let opt = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.4}"));
    for (name, j) in &r.joints {
        let a = &j.answer;
        let _ = writeln!(
            s,
            "{:<8} {:>12.5} {:>10} {:>10} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>7.1}%",
            name,
            a.optimal_stiffness_nm_per_rad,
            opt(a.optimal_preload_rad),
            opt(a.optimal_preset_rad),
            a.cost_at_optimum,
            a.cost_at_k_min,
            a.cost_at_k_max,
            a.cost_rigid,
            100.0 * a.saving_vs_rigid
        );
    }
    let _ = writeln!(
        s,
        "saving against the rigid actuator: {:.1} %",
        100.0 * r.saving_vs_rigid
    );
    if let Some(p) = r.saving_vs_stiffest_preset {
        let _ = writeln!(
            s,
            "saving against the qbmove's stiffest preset: {:.1} %",
            100.0 * p
        );
    }
    if let Some(sim) = &r.simulation {
        let _ = writeln!(
            s,
            "simulated ({} cycles, {} RK4 steps each, PD k_p = {} N m/rad, k_d = {} N m s/rad):",
            sim.cycles, sim.steps_per_cycle, sim.kp_nm_per_rad, sim.kd_nm_s_per_rad
        );
        let _ = writeln!(
            s,
            "{:<8} {:>12} {:>12} {:>12} {:>12} {:>10}",
            "joint", "J1 measured", "J1 computed", "J2 measured", "J2 computed", "I_RMS (A)"
        );
        for (name, j) in &r.joints {
            if let Some(m) = &j.simulated {
                let _ = writeln!(
                    s,
                    "{:<8} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>10.4}",
                    name,
                    m.measured_j1,
                    m.computed_j1,
                    m.measured_j2,
                    m.computed_j2,
                    m.rms_current_a
                );
            }
        }
        let _ = writeln!(
            s,
            "measured within {:.2} % of computed ({}); max tracking error {:.2e} rad",
            100.0 * sim.max_relative_deviation,
            if sim.within_5_percent {
                "within 5 %"
            } else {
                "NOT within 5 %"
            },
            sim.max_tracking_error_rad
        );
    }
    if let Some(why) = &r.not_simulated {
        let _ = writeln!(s, "not simulated: {why}");
    }
    s
}
