//! Energy-optimal springs for cyclic tasks (D3.2.2 §3), as a user asks it: "which spring do I
//! mount, and how much do I save?" (issue 13).
//!
//! - [`TwoLinkCase`]: the paper's two-link pick and place (§3.4.2, Table 2, Fig. 12) with its
//!   defaults, and [`analyze`]: the optimal SEA stiffness (or PEA stiffness and pre-load) per
//!   joint from the core's machinery (`vsa_core::control::energy`: the arm's inverse dynamics,
//!   spectral `f̈`, the cycle coefficients, the closed-form/cubic optima), with the costs at
//!   the bounds and of the rigid actuator;
//! - [`simulate`]: the same cycle run on the torque-driven plants of `vsa_sim::energy` with a
//!   chosen spring, measuring `J₁`, `J₂` and the RMS motor current (eq. (64)).
//!
//! - [`map`]: the energy-saving maps of Fig. 11 (data and CSV), [`sweep`] and [`plot`]:
//!   `vsa energy sweep` (the maps over a grid, CSV and a PNG heat map);
//! - [`config`] and [`mod@run`]: `vsa energy` (any trajectory, SEA or PEA, `J₁` or `J₂`, a linear
//!   spring or a qbmove), with the simulated cycle logged to MCAP.
//!
//! # The model (a deviation the paper forces)
//! The paper gives `m₁ = 0.34 kg`, `m₂ = 0.135 kg`, `L₁ = L₂ = 0.1 m`, `J_m = 1e-5 kg m²` and
//! `q₁ = 0.45 cos 4.5t + 1.5`, `q₂ = 1.5 cos 4.5t + 0.1`, but not where the masses sit, the
//! links' own inertia, the plane or the damping; its `K̂ = (0.2, 0.09) N m/rad` does not follow
//! from the parameters it states. Here, by default: **point masses at the link ends, a
//! horizontal plane (no gravity), no damping** (issue 13 item 4).

pub mod config;
pub mod map;
pub mod plot;
pub mod run;
pub mod sweep;

pub use config::{ActuationKind, EnergyConfig, IndexKind, ModelKind, SpringKind};
pub use run::{EnergyReport, EnergyRunError, run};

use serde::Serialize;
use vsa_core::ConfigError;
use vsa_core::control::energy::error::EnergyError;
use vsa_core::control::energy::optimal::Cost;
use vsa_core::control::energy::trajectory::Sinusoid;
use vsa_core::model::arm::PlanarArm;
use vsa_core::model::spring::LinearSpring;
use vsa_sim::energy::Effort;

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
    /// `K̂` (N m/rad); for a qbmove, its stiffness at zero deflection at `d̂`.
    pub optimal_stiffness_nm_per_rad: f64,
    /// `q̂_e` (rad), PEA only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optimal_preload_rad: Option<f64>,
    /// `d̂` (rad), qbmove only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optimal_preset_rad: Option<f64>,
    /// The cost at the optimum (J₁: W² s; J₂: N² m² s).
    pub cost_at_optimum: f64,
    /// At `K_min` (a qbmove: its softest preset).
    pub cost_at_k_min: f64,
    /// At `K_max` (a qbmove: its stiffest preset).
    pub cost_at_k_max: f64,
    /// Of the rigid actuator (SEA: `K → ∞`; PEA: no spring).
    pub cost_rigid: f64,
    /// `1 − cost_at_optimum / cost_rigid` (0 when the rigid cost is 0).
    pub saving_vs_rigid: f64,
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
pub const SAMPLES: usize = run::SAMPLES;

impl TwoLinkCase {
    /// The arm (point masses at the link ends, no damping).
    pub fn arm(&self) -> Result<PlanarArm<2, LinearSpring>, ConfigError> {
        run::point_mass_arm(self.mass_kg, self.length_m, [0.0; 2], self.gravity_m_per_s2)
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

/// The optimal springs of `case` for `actuation` and `cost` (see the [module docs](self)).
pub fn analyze(
    case: &TwoLinkCase,
    actuation: ActuationKind,
    cost: Cost,
) -> Result<Analysis, EnergyError> {
    let c = run::Cycle::sample(&case.arm()?, &case.trajectories()?)?;
    let (k_lo, k_hi) = case.stiffness_range_nm_per_rad;
    let joints = (0..2)
        .map(|j| {
            run::linear_optimum(
                &c,
                j,
                case.motor_inertia_kg_m2[j],
                actuation,
                cost,
                (k_lo, k_hi),
            )
            .map(|(a, _)| a)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Analysis {
        actuation,
        index: match cost {
            Cost::SquaredPower => "j1",
            Cost::SquaredTorque => "j2",
        },
        saving_vs_rigid: run::total_saving(&joints),
        joints,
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
    let c = run::Cycle::sample(&arm, &traj)?;
    let act = run::actuation(
        actuation,
        stiffness_nm_per_rad,
        preload_rad,
        case.motor_inertia_kg_m2,
    );
    run::simulate_cycle(&arm, &traj, &c, &act, 3, 4 * SAMPLES as u32, |_| {})
}
