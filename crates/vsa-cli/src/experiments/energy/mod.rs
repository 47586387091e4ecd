//! Energy-optimal springs for cyclic tasks (D3.2.2 §3), as a user asks it: "which spring do I
//! mount, and how much do I save?" (issue 13, in progress).
//!
//! - [`TwoLinkCase`]: the paper's two-link pick and place (§3.4.2, Table 2, Fig. 12) with its
//!   defaults, and [`analyze`]: the optimal SEA stiffness (or PEA stiffness and pre-load) per
//!   joint from the core's machinery (`vsa_core::control::energy`: the arm's inverse dynamics,
//!   spectral `f̈`, the cycle coefficients, the closed-form/cubic optima), with the costs at
//!   the bounds and of the rigid actuator;
//! - [`simulate`]: the same cycle run on the torque-driven plants of `vsa_sim::energy` with a
//!   chosen spring, measuring `J₁`, `J₂` and the RMS motor current (eq. (64)).
//!
//! - [`map`]: the energy-saving maps of Fig. 11 (data and CSV).
//!
//! # The model (a deviation the paper forces)
//! The paper gives `m₁ = 0.34 kg`, `m₂ = 0.135 kg`, `L₁ = L₂ = 0.1 m`, `J_m = 1e-5 kg m²` and
//! `q₁ = 0.45 cos 4.5t + 1.5`, `q₂ = 1.5 cos 4.5t + 0.1`, but not where the masses sit, the
//! links' own inertia, the plane or the damping; its `K̂ = (0.2, 0.09) N m/rad` does not follow
//! from the parameters it states. Here, by default: **point masses at the link ends, a
//! horizontal plane (no gravity), no damping** (issue 13 item 4).

pub mod map;
pub mod plot;
pub mod sweep;

use serde::Serialize;
use vsa_core::ConfigError;
use vsa_core::control::energy::coefficients::cycle_coefficients;
use vsa_core::control::energy::dynamics::{arm_cycle_fdd, sample_arm_cycle};
use vsa_core::control::energy::error::EnergyError;
use vsa_core::control::energy::optimal::{
    Cost, PreloadBounds, StiffnessBounds, pea_optimum, sea_optimum,
};
use vsa_core::control::energy::spectral::SpectralDifferentiator;
use vsa_core::control::energy::trajectory::{PeriodicTrajectory, Sinusoid};
use vsa_core::model::arm::{Link, PlanarArm};
use vsa_core::model::spring::LinearSpring;
use vsa_sim::energy::{Actuation, Desired, Effort, Gains, Run, TORQUE_CONSTANT_NM_PER_A, track};

/// The actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ActuationKind {
    /// A series spring (eq. (27)-(28)).
    Sea,
    /// A parallel spring with a pre-load (eq. (26)).
    Pea,
}

/// The paper's two-link pick and place (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLinkCase {
    /// Masses at the link ends (kg): Table 2's 0.34, 0.135.
    pub mass_kg: [f64; 2],
    /// Link lengths (m): 0.1, 0.1.
    pub length_m: [f64; 2],
    /// Motor inertias (kg m²): 1e-5.
    pub motor_inertia_kg_m2: [f64; 2],
    /// Gravity in the arm's plane (m/s²): 0 (horizontal).
    pub gravity_m_per_s2: f64,
    /// `q_j = A_j cos(ωt) + B_j`: amplitudes (rad) 0.45, 1.5.
    pub amplitude_rad: [f64; 2],
    /// Offsets (rad) 1.5, 0.1.
    pub offset_rad: [f64; 2],
    /// `ω` (rad/s): 4.5.
    pub omega_rad_per_sec: f64,
    /// The admissible stiffness (N m/rad).
    pub stiffness_range_nm_per_rad: (f64, f64),
}

impl Default for TwoLinkCase {
    fn default() -> Self {
        Self {
            mass_kg: [0.34, 0.135],
            length_m: [0.1, 0.1],
            motor_inertia_kg_m2: [1e-5, 1e-5],
            gravity_m_per_s2: 0.0,
            amplitude_rad: [0.45, 1.5],
            offset_rad: [1.5, 0.1],
            omega_rad_per_sec: 4.5,
            stiffness_range_nm_per_rad: (1e-3, 100.0),
        }
    }
}

/// One joint's answer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointAnswer {
    /// `K̂` (N m/rad).
    pub optimal_stiffness_nm_per_rad: f64,
    /// `q̂_e` (rad), PEA only.
    pub optimal_preload_rad: Option<f64>,
    /// The cost at `K̂` (J₁: W² s; J₂: N² m² s).
    pub cost_at_optimum: f64,
    /// At `K_min`.
    pub cost_at_k_min: f64,
    /// At `K_max`.
    pub cost_at_k_max: f64,
    /// Of the rigid actuator (SEA: `K → ∞`; PEA: no spring).
    pub cost_rigid: f64,
}

/// What [`analyze`] found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Analysis {
    /// The actuator.
    pub actuation: ActuationKind,
    /// `j1` or `j2`.
    pub index: &'static str,
    /// Per joint.
    pub joints: Vec<JointAnswer>,
    /// `1 − Σ cost(K̂) / Σ cost(rigid)`.
    pub saving_vs_rigid: f64,
}

/// Samples of the cycle (a multiple of small primes for the spectral `f̈`).
pub const SAMPLES: usize = 2000;

impl TwoLinkCase {
    /// The arm (point masses at the link ends, no damping).
    pub fn arm(&self) -> Result<PlanarArm<2, LinearSpring>, ConfigError> {
        let link = |j: usize| Link {
            mass_kg: self.mass_kg[j],
            com_m: self.length_m[j],
            inertia_kg_m2: 0.0,
            length_m: self.length_m[j],
        };
        PlanarArm::new(
            [link(0), link(1)],
            [0.0; 2],
            [LinearSpring::PAPER_2_4_1; 2],
            self.gravity_m_per_s2,
        )
    }

    /// The joints' trajectories `A cos ωt + B` (as `A sin(ωt + π/2) + B`).
    pub fn trajectories(&self) -> Result<[Sinusoid; 2], ConfigError> {
        Ok([
            Sinusoid::new(
                self.offset_rad[0],
                self.amplitude_rad[0],
                self.omega_rad_per_sec,
                core::f64::consts::FRAC_PI_2,
            )?,
            Sinusoid::new(
                self.offset_rad[1],
                self.amplitude_rad[1],
                self.omega_rad_per_sec,
                core::f64::consts::FRAC_PI_2,
            )?,
        ])
    }
}

/// The sampled cycle: per joint `q, q̇, q̈, f, ḟ, f̈` (joint-major, [`SAMPLES`] each) and `T`.
struct Cycle {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    f: Vec<f64>,
    fd: Vec<f64>,
    fdd: Vec<f64>,
    period_secs: f64,
}

fn cycle(case: &TwoLinkCase) -> Result<Cycle, EnergyError> {
    let arm = case.arm()?;
    let traj = case.trajectories()?;
    let n = SAMPLES;
    let mut c = Cycle {
        q: vec![0.0; 2 * n],
        qd: vec![0.0; 2 * n],
        qdd: vec![0.0; 2 * n],
        f: vec![0.0; 2 * n],
        fd: vec![0.0; 2 * n],
        fdd: vec![0.0; 2 * n],
        period_secs: 0.0,
    };
    c.period_secs = sample_arm_cycle(
        &arm, &traj, n, &mut c.q, &mut c.qd, &mut c.qdd, &mut c.f, &mut c.fd,
    )?;
    let mut tw = vec![nalgebra::Complex::new(0.0, 0.0); n];
    let mut ws = vec![nalgebra::Complex::new(0.0, 0.0); 3 * n];
    let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws)?;
    arm_cycle_fdd(&mut sd, c.period_secs, 2, &c.fd, &mut c.fdd)?;
    Ok(c)
}

/// The optimal springs of `case` for `actuation` and `cost` (see the [module docs](self)).
pub fn analyze(
    case: &TwoLinkCase,
    actuation: ActuationKind,
    cost: Cost,
) -> Result<Analysis, EnergyError> {
    let c = cycle(case)?;
    let n = SAMPLES;
    let (k_lo, k_hi) = case.stiffness_range_nm_per_rad;
    let bounds = StiffnessBounds::new(k_lo, k_hi)?;
    let mut joints = Vec::with_capacity(2);
    for j in 0..2 {
        let r = j * n..(j + 1) * n;
        let (sea, pea) = cycle_coefficients(
            j,
            case.motor_inertia_kg_m2[j],
            None,
            c.period_secs,
            &c.q[r.clone()],
            &c.qd[r.clone()],
            &c.qdd[r.clone()],
            &c.f[r.clone()],
            &c.fd[r.clone()],
            &c.fdd[r],
        )?;
        joints.push(match actuation {
            ActuationKind::Sea => {
                let o = sea_optimum(&sea, cost, bounds)?;
                JointAnswer {
                    optimal_stiffness_nm_per_rad: o.stiffness_nm_per_rad,
                    optimal_preload_rad: None,
                    cost_at_optimum: o.cost,
                    cost_at_k_min: o.cost_at_k_min,
                    cost_at_k_max: o.cost_at_k_max,
                    cost_rigid: o.cost_rigid,
                }
            }
            ActuationKind::Pea => {
                let span = case.amplitude_rad[j].abs() + 3.0;
                let qe = PreloadBounds::new(case.offset_rad[j] - span, case.offset_rad[j] + span)?;
                let o = pea_optimum(&pea, cost, bounds, qe)?;
                JointAnswer {
                    optimal_stiffness_nm_per_rad: o.stiffness_nm_per_rad,
                    optimal_preload_rad: Some(o.preload_rad),
                    cost_at_optimum: o.cost,
                    cost_at_k_min: o.cost_at_k_min,
                    cost_at_k_max: o.cost_at_k_max,
                    cost_rigid: o.cost_rigid,
                }
            }
        });
    }
    let best: f64 = joints.iter().map(|j| j.cost_at_optimum).sum();
    let rigid: f64 = joints.iter().map(|j| j.cost_rigid).sum();
    Ok(Analysis {
        actuation,
        index: match cost {
            Cost::SquaredPower => "j1",
            Cost::SquaredTorque => "j2",
        },
        joints,
        saving_vs_rigid: if rigid > 0.0 { 1.0 - best / rigid } else { 0.0 },
    })
}

/// Run `case`'s cycle on the torque-driven SEA or PEA plant with `stiffness_nm_per_rad` (and,
/// for the PEA, `preload_rad`), tracking with the feed-forward plus the default PD; measure
/// the effort over the third cycle.
pub fn simulate(
    case: &TwoLinkCase,
    actuation: ActuationKind,
    stiffness_nm_per_rad: [f64; 2],
    preload_rad: [f64; 2],
) -> Result<Effort<2>, EnergyError> {
    let arm = case.arm()?;
    let traj = case.trajectories()?;
    let c = cycle(case)?;
    let n = SAMPLES;
    let act = match actuation {
        ActuationKind::Sea => Actuation::Sea {
            stiffness_nm_per_rad,
            motor_inertia_kg_m2: case.motor_inertia_kg_m2,
        },
        ActuationKind::Pea => Actuation::Pea {
            stiffness_nm_per_rad,
            preload_rad,
        },
    };
    let run = Run {
        period_secs: c.period_secs,
        cycles: 3,
        steps_per_cycle: 4 * n as u32,
        gains: Gains::default(),
        torque_constant_nm_per_a: TORQUE_CONSTANT_NM_PER_A,
    };
    // The desired motion and inverse dynamics at t: exact for q, ḟ from the core; f̈ from the
    // sampled spectral one, interpolated linearly between samples.
    let dt = c.period_secs / n as f64;
    let desired = |t: f64| -> [Desired; 2] {
        let d = [traj[0].at(t), traj[1].at(t)];
        let (f, fd) = vsa_core::control::energy::dynamics::arm_inverse_dynamics(&arm, &d);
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
    Ok(track(&arm, &act, &run, desired)?)
}
