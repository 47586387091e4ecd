//! A batch of damping runs advanced in lock-step: the §2.4.1 experiment of `vsa damp`, one
//! member per impulse, for the Python binding `vsa.simulate_damping_batch`.
//!
//! # What each member is
//! Member `i` is exactly `vsa damp --law <law> --impulse J_i --rate 1/dt --dt dt` on the
//! simulator with the default linear spring (D3.2.2 §2.4.1's joint, `I q̈ = −k q − b q̇`, eq. (1)
//! with the linear spring of eq. (2) and `θ = q̂ = 0`): the link at rest at 0 with `k = k_min`,
//! hit at `impact_at_secs` by an ideal impulse `J_i` (a velocity jump `Δq̇ = J_i/I`), controlled
//! at rate `1/dt` by
//! - `kmin` / `kmax`: a constant stiffness;
//! - `switching`: D3.2.2 eq. (23), `k = k_max if (q − θ)·q̇ > 0 else k_min`;
//! - `anticipated`: eq. (23) on the state predicted `τ_a` ahead (§2.4.2,
//!   [`vsa_core::control::damping::AnticipatedDamping`], its acceleration estimate the raw
//!   difference of successive velocities, no low-pass), `k = k_max if (φ + τ_a q̇)(q̇ + τ_a q̈̂) > 0`.
//!   On the simulator's instant stiffness actuation `vsa damp`'s default horizon is 0, which is
//!   eq. (23) exactly.
//!
//! and metered from the impact as `vsa damp` meters it ([`vsa_core::metrics::ResponseMeters`]):
//! the settling time into the band `|q| ≤` [`BAND_RAD`] (the last entry, located between samples
//! by linear interpolation), the peak deflection `|q − r|`, the residual energy
//! `½ I q̇² + ½ k (q − r)²` at the end and the number of changes of the commanded stiffness.
//!
//! # The same arithmetic
//! `vsa damp` runs [`vsa_core::run::run`] on a [`crate::Sim`] of a
//! [`JointPlant`]: at tick `k` (time `t_k = (k·T_ns) as f64 · 1e-9`) the clock advances the plant
//! from `t_{k−1}` to `t_k` ([`Impact::for_each_substep`]: steps of `dt`, split where the impact
//! falls, its velocity jump applied at the start of the sub-step it begins), the state is read,
//! the law sampled on it and its command held (zero-order) until the next tick, then the meters
//! see the tick. With instant actuation and a linear spring each RK4 step is the cached affine
//! map `x ↦ Φx + γ` of the plant's fast path (built from three RK4 steps, `γ = RK4(0)`,
//! `Φ e_j = RK4(e_j) − γ`). The batch builds the same maps with the same
//! [`vsa_core::integrate::rk4_step`], one per distinct sub-step length and stiffness
//! (`k_min`, `k_max`), replays the same sub-step schedule (computed once, shared by every member),
//! and applies the maps, the law and the meters with the same operations in the same order:
//! its results equal `vsa damp`'s **bit for bit** (tested against the CLI in
//! `tests/damping_batch.rs` and against [`DampingBatch::run_reference`] here). No transcendental
//! function is involved; Rust does not contract `a·b + c` into a fused multiply-add.
//!
//! # The lock-step layout
//! Members are grouped into chunks of [`LANES`] members; a chunk's state is a structure of
//! arrays (`q[LANES]`, `q̇[LANES]`, `k[LANES]`, the meters' arrays), a few kilobytes that stay in
//! L1. Every tick runs one loop over the chunk's members with no data-dependent branch (the law
//! and the meters are selects, `k = if φ·q̇ > 0 {k_max} else {k_min}`), so the compiler
//! vectorizes it; the sub-step schedule, the sample time and which phases run (metering from the
//! impact on, control before the last tick) are decided once per tick for all members. Chunks
//! run in parallel on rayon's pool. A batch shorter than a chunk is padded to one chunk (the
//! padding members are computed and dropped).
//!
//! Settling times of members that have not settled at the end (outside the band at the last
//! sample, or non-finite) are `NaN` in [`DampingBatchResults::settling_time_secs`] and `None` in
//! [`DampingMember::settling_time_secs`] (where `vsa damp` reports `null`).

use core::fmt;
use core::sync::atomic::AtomicBool;

use rayon::prelude::*;
use vsa_core::ConfigError;
use vsa_core::control::PerJoint;
use vsa_core::control::damping::{AnticipatedDamping, ConstantStiffness, DampingLaw};
use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::error::{Allowed, finite, non_negative, positive, stiffness_pair};
use vsa_core::hal::{JointCommand, JointState};
use vsa_core::integrate::rk4_step;
use vsa_core::metrics::ResponseMeters;
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::{JointParams, JointPlant};
use vsa_core::model::links::{LinkInput, LinkState};
use vsa_core::model::spring::{LinearSpring, Spring};

use crate::{Sim, SimConfig, SimError};

/// The settling band around the target (rad): `vsa damp`'s default, D3.2.2 §2.4.1's 0.05 rad.
pub const BAND_RAD: f64 = 0.05;

/// The link position held, `θ = q̂` (rad): `vsa damp`'s default target.
pub const TARGET_RAD: f64 = 0.0;

/// Members per lock-step chunk: its state arrays (12 of `LANES` `f64`s, 12 KiB; 9 of them, 9 KiB,
/// touched every tick) stay in L1.
pub const LANES: usize = 128;

/// The law every member runs (`vsa damp --law`; `pid` is not offered).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BatchLaw {
    /// Constant minimum stiffness.
    Kmin,
    /// Constant maximum stiffness.
    Kmax,
    /// D3.2.2 eq. (23): `k = k_max if (q − θ)·q̇ > 0 else k_min`.
    Switching,
    /// Eq. (23) on the state predicted `horizon_secs` ahead (D3.2.2 §2.4.2), the acceleration
    /// the raw difference of successive velocity samples (`anticipated.accel_filter_secs = 0`).
    Anticipated {
        /// The anticipation horizon `τ_a ≥ 0` (s); `vsa damp`'s default on the simulator's
        /// instant actuation is 0.
        horizon_secs: f64,
    },
}

impl BatchLaw {
    /// The law by its `vsa damp --law` name (`kmin`, `kmax`, `switching`, `anticipated`, the
    /// latter with `vsa damp`'s default horizon on the simulator, 0 s).
    pub fn from_name(name: &str) -> Result<Self, DampingBatchError> {
        match name {
            "kmin" => Ok(BatchLaw::Kmin),
            "kmax" => Ok(BatchLaw::Kmax),
            "switching" => Ok(BatchLaw::Switching),
            "anticipated" => Ok(BatchLaw::Anticipated { horizon_secs: 0.0 }),
            other => Err(DampingBatchError::UnknownLaw(other.to_owned())),
        }
    }

    /// The `vsa damp --law` name.
    pub fn name(&self) -> &'static str {
        match self {
            BatchLaw::Kmin => "kmin",
            BatchLaw::Kmax => "kmax",
            BatchLaw::Switching => "switching",
            BatchLaw::Anticipated { .. } => "anticipated",
        }
    }
}

/// Why a batch cannot run: each names the field, the value and what is allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DampingBatchError {
    /// A parameter out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// One member's impulse is not a finite number.
    #[error("member {index}: {source}")]
    Impulse {
        /// The member (0-based).
        index: usize,
        /// `impulse_nm_s = NaN is out of range: must be a finite number`.
        source: ConfigError,
    },
    /// `duration_secs` is not a whole number of steps `dt_secs`.
    #[error(
        "duration_secs = {duration_secs} is out of range: must be a whole number of dt_secs = \
         {dt_secs} steps (e.g. {nearest_secs})"
    )]
    NotMultiple {
        /// The duration given (s).
        duration_secs: f64,
        /// The step given (s).
        dt_secs: f64,
        /// The nearest whole number of steps (s).
        nearest_secs: f64,
    },
    /// The simulator refused the configuration (not expected once the fields are checked).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// An unknown law name.
    #[error("law = {0:?} is not a law: must be one of kmin, kmax, switching, anticipated")]
    UnknownLaw(String),
}

impl DampingBatchError {
    /// The field the error is about.
    pub fn field(&self) -> &str {
        match self {
            DampingBatchError::Config(e) => e.field,
            DampingBatchError::Impulse { .. } => "impulse_nm_s",
            DampingBatchError::NotMultiple { .. } => "duration_secs",
            DampingBatchError::UnknownLaw(_) => "law",
            DampingBatchError::Sim(_) => "simulator",
        }
    }
}

/// A batch of damping runs (see the [module docs](self)): every parameter of
/// `vsa.simulate_damping_batch` but the impulses. SI units throughout; defaults are D3.2.2
/// §2.4.1's (and `vsa damp`'s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingBatch {
    /// The law (default [`BatchLaw::Switching`]).
    pub law: BatchLaw,
    /// Link inertia `I` (kg m²), default 0.00326.
    pub inertia_kg_m2: f64,
    /// Minimum stiffness `k_min` (N m/rad), default 0.3.
    pub k_min_nm_per_rad: f64,
    /// Maximum stiffness `k_max` (N m/rad), default 1.0.
    pub k_max_nm_per_rad: f64,
    /// Viscous friction `b` (N m s/rad), default 0.01.
    pub damping_nm_s_per_rad: f64,
    /// When the impulse hits (s), default 0.2.
    pub impact_at_secs: f64,
    /// Run length (s), a whole number of `dt_secs`; default 5.
    pub duration_secs: f64,
    /// Control period and integration step (s), default 1e-3.
    pub dt_secs: f64,
}

impl Default for DampingBatch {
    fn default() -> Self {
        let p = JointParams::<LinearSpring>::PAPER_2_4_1;
        Self {
            law: BatchLaw::Switching,
            inertia_kg_m2: p.inertia_kg_m2,
            k_min_nm_per_rad: p.spring.k_min_nm_per_rad,
            k_max_nm_per_rad: p.spring.k_max_nm_per_rad,
            damping_nm_s_per_rad: p.damping_nm_s_per_rad,
            impact_at_secs: Impact::PAPER_IMPULSE.at_secs,
            duration_secs: 5.0,
            dt_secs: 1e-3,
        }
    }
}

/// One member's results (the numbers of `vsa damp`'s summary for its impulse).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingMember {
    /// Settling time into `|q − θ| ≤` [`BAND_RAD`] from the impact (s); `None`: not settled by
    /// the end.
    pub settling_time_secs: Option<f64>,
    /// Largest spring deflection `|q − r|` from the impact on (rad); with `r = θ = 0` also the
    /// largest error.
    pub peak_deflection_rad: f64,
    /// `½ I q̇² + ½ k (q − r)²` at the last sample (J).
    pub residual_energy_j: f64,
    /// Changes of the commanded stiffness.
    pub stiffness_switches: u32,
}

/// Every member's results, one array per measure (index = member), ready for numpy.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DampingBatchResults {
    /// Settling times (s); `NaN`: not settled.
    pub settling_time_secs: Vec<f64>,
    /// Peak deflections (rad).
    pub peak_deflection_rad: Vec<f64>,
    /// Residual energies (J).
    pub residual_energy_j: Vec<f64>,
    /// Stiffness switches.
    pub stiffness_switches: Vec<u32>,
}

impl DampingBatchResults {
    /// Number of members.
    pub fn len(&self) -> usize {
        self.settling_time_secs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.settling_time_secs.is_empty()
    }

    /// Member `i`'s results (settling `None` where the array holds `NaN`).
    pub fn member(&self, i: usize) -> DampingMember {
        let s = self.settling_time_secs[i];
        DampingMember {
            settling_time_secs: (!s.is_nan()).then_some(s),
            peak_deflection_rad: self.peak_deflection_rad[i],
            residual_energy_j: self.residual_energy_j[i],
            stiffness_switches: self.stiffness_switches[i],
        }
    }
}

/// One RK4 step of the joint under a held stiffness as the affine map the plant caches:
/// `q⁺ = (q_q·q + q_v·q̇) + q_g`, `q̇⁺ = (v_q·q + v_v·q̇) + v_g` (summed in that order, as the
/// plant's fast path does).
#[derive(Clone, Copy, Debug, PartialEq)]
struct StepMap {
    q_q: f64,
    q_v: f64,
    q_g: f64,
    v_q: f64,
    v_v: f64,
    v_g: f64,
}

impl StepMap {
    /// The map of one RK4 step of `h_secs` of `params` at stiffness `k`, built as the plant
    /// builds it: `γ = RK4(0)`, `Φ e_j = RK4(e_j) − γ`.
    fn build(params: &JointParams<LinearSpring>, h_secs: f64, k: f64) -> Self {
        let u = LinkInput {
            equilibrium_rad: [TARGET_RAD],
            stiffness_input: [k],
            external_torque_nm: [0.0],
        };
        let u = [u; 3];
        let step = |q: f64, qd: f64| rk4_step(params, 0.0, &LinkState::new([q], [qd]), h_secs, &u);
        let g = step(0.0, 0.0);
        let p = step(1.0, 0.0);
        let v = step(0.0, 1.0);
        Self {
            q_q: p.q[0] - g.q[0],
            q_v: v.q[0] - g.q[0],
            q_g: g.q[0],
            v_q: p.qd[0] - g.qd[0],
            v_v: v.qd[0] - g.qd[0],
            v_g: g.qd[0],
        }
    }
}

/// The maps of one sub-step length at `k_min` and `k_max`.
#[derive(Clone, Copy, Debug)]
struct MapPair {
    h_secs: f64,
    soft: StepMap,
    stiff: StepMap,
}

/// One sub-step of the schedule: which map, and whether the impulse's jump comes first.
#[derive(Clone, Copy, Debug)]
struct Substep {
    map: usize,
    jump: bool,
}

/// The checked batch: the shared schedule and maps.
#[derive(Clone, Debug)]
struct Plan {
    law: BatchLaw,
    params: JointParams<LinearSpring>,
    k_min: f64,
    k_max: f64,
    from_secs: f64,
    period_ns: u64,
    periods: u64,
    maps: Vec<MapPair>,
    subs: Vec<Substep>,
    /// `subs[tick_subs[k − 1]..tick_subs[k]]` advance the plant from tick `k − 1` to tick `k`.
    tick_subs: Vec<usize>,
}

impl DampingBatch {
    /// Check every field (named as `vsa.simulate_damping_batch` names it): `I > 0`,
    /// `0 < k_min ≤ k_max`, `b ≥ 0`, `impact_at_secs ≥ 0`, `dt_secs > 0` within the RK4
    /// stability bound `√(k_max/I)·dt ≤ 2.8` and at least 1 ns, `duration_secs > 0` a whole
    /// number of steps, an anticipation horizon `≥ 0`.
    pub fn validate(&self) -> Result<(), DampingBatchError> {
        self.plan().map(|_| ())
    }

    fn plan(&self) -> Result<Plan, DampingBatchError> {
        positive("inertia_kg_m2", self.inertia_kg_m2)?;
        stiffness_pair(self.k_min_nm_per_rad, self.k_max_nm_per_rad)?;
        non_negative("damping_nm_s_per_rad", self.damping_nm_s_per_rad)?;
        non_negative("impact_at_secs", self.impact_at_secs)?;
        positive("dt_secs", self.dt_secs)?;
        positive("duration_secs", self.duration_secs)?;
        if let BatchLaw::Anticipated { horizon_secs } = self.law {
            non_negative("horizon_secs", horizon_secs)?;
        }
        let spring = LinearSpring::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad)?;
        let params = JointParams::new(self.inertia_kg_m2, self.damping_nm_s_per_rad, spring)?;
        params.check_step(self.dt_secs, SimConfig::default().max_deflection_rad)?;
        let period_ns = (self.dt_secs * 1e9).round() as u64;
        if period_ns == 0 {
            return Err(ConfigError::new(
                "dt_secs",
                self.dt_secs,
                Allowed::AtLeast {
                    min: 1e-9,
                    reason: "the control period must be at least 1 ns",
                },
            )
            .into());
        }
        let steps = self.duration_secs / self.dt_secs;
        let periods = steps.round();
        if periods < 1.0 || (steps - periods).abs() > 1e-9 * periods.max(1.0) {
            return Err(DampingBatchError::NotMultiple {
                duration_secs: self.duration_secs,
                dt_secs: self.dt_secs,
                nearest_secs: periods.max(1.0) * self.dt_secs,
            });
        }
        let periods = periods as u64;
        // The sub-step schedule of the plant's clock, as `PlantDevice::wait_until_ns` and
        // `VsaPlant::advance_to` walk it (the impulse's value does not change it).
        let impact = Impact {
            at_secs: self.impact_at_secs,
            joint: 0,
            kind: DisturbanceKind::Impulse { impulse_nms: 0.0 },
        };
        let mut maps: Vec<MapPair> = Vec::new();
        let mut subs = Vec::with_capacity(periods as usize + 2);
        let mut tick_subs = Vec::with_capacity(periods as usize + 1);
        tick_subs.push(0);
        let mut plant_t = 0.0;
        for k in 1..=periods {
            let t_end = (k * period_ns) as f64 * 1e-9;
            impact.for_each_substep(plant_t, t_end, self.dt_secs, |_, t1, h, jump| {
                let map = match maps.iter().position(|m| m.h_secs.to_bits() == h.to_bits()) {
                    Some(i) => i,
                    None => {
                        maps.push(MapPair {
                            h_secs: h,
                            soft: StepMap::build(&params, h, self.k_min_nm_per_rad),
                            stiff: StepMap::build(&params, h, self.k_max_nm_per_rad),
                        });
                        maps.len() - 1
                    }
                };
                subs.push(Substep { map, jump });
                plant_t = t1;
            });
            tick_subs.push(subs.len());
        }
        Ok(Plan {
            law: self.law,
            params,
            k_min: self.k_min_nm_per_rad,
            k_max: self.k_max_nm_per_rad,
            from_secs: self.impact_at_secs,
            period_ns,
            periods,
            maps,
            subs,
            tick_subs,
        })
    }

    fn check_impulses(impulses_nm_s: &[f64]) -> Result<(), DampingBatchError> {
        for (index, &j) in impulses_nm_s.iter().enumerate() {
            finite("impulse_nm_s", j)
                .map_err(|source| DampingBatchError::Impulse { index, source })?;
        }
        Ok(())
    }

    /// Run one member per impulse (N m s), in lock-step chunks of [`LANES`] on rayon's pool
    /// (the caller's pool when called inside [`rayon::ThreadPool::install`]). An empty slice
    /// gives empty results. The results do not depend on the number of threads or on the
    /// batch's other members.
    pub fn run(&self, impulses_nm_s: &[f64]) -> Result<DampingBatchResults, DampingBatchError> {
        let plan = self.plan()?;
        Self::check_impulses(impulses_nm_s)?;
        let chunks: Vec<Vec<DampingMember>> = impulses_nm_s
            .par_chunks(LANES)
            .map(|c| run_chunk(&plan, c))
            .collect();
        let n = impulses_nm_s.len();
        let mut out = DampingBatchResults {
            settling_time_secs: Vec::with_capacity(n),
            peak_deflection_rad: Vec::with_capacity(n),
            residual_energy_j: Vec::with_capacity(n),
            stiffness_switches: Vec::with_capacity(n),
        };
        for m in chunks.iter().flatten() {
            out.settling_time_secs
                .push(m.settling_time_secs.unwrap_or(f64::NAN));
            out.peak_deflection_rad.push(m.peak_deflection_rad);
            out.residual_energy_j.push(m.residual_energy_j);
            out.stiffness_switches.push(m.stiffness_switches);
        }
        Ok(out)
    }

    /// One member the scalar way, as `vsa damp` runs it (without its log): a [`Sim`] of the
    /// [`JointPlant`] driven by [`vsa_core::run::run`] with the law's controller, metered by
    /// [`ResponseMeters`]. The reference the batch equals, and the benchmark's one-after-another
    /// baseline.
    pub fn run_reference(&self, impulse_nm_s: f64) -> Result<DampingMember, DampingBatchError> {
        let plan = self.plan()?;
        Self::check_impulses(&[impulse_nm_s])?;
        let params = plan.params;
        let plant = JointPlant::at_rest(
            params,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [TARGET_RAD],
            [params.spring.input_for_stiffness(plan.k_min)?],
        );
        let impact = Impact {
            at_secs: self.impact_at_secs,
            joint: 0,
            kind: DisturbanceKind::Impulse {
                impulse_nms: impulse_nm_s,
            },
        };
        let config = SimConfig {
            dt_secs: self.dt_secs,
            ..SimConfig::default()
        };
        let mut sim = Sim::joint(plant, config, impact)?;
        let law = DampingLaw::new(plan.k_min, plan.k_max, TARGET_RAD)?;
        let constant = |k| ConstantStiffness {
            stiffness_nm_per_rad: k,
            equilibrium_rad: TARGET_RAD,
        };
        let spec = vsa_core::run::RunSpec::new(plan.period_ns, plan.periods * plan.period_ns);
        let mut meters = ResponseMeters::new(0, TARGET_RAD, BAND_RAD, self.impact_at_secs);
        let stop = AtomicBool::new(false);
        let (mut states, mut commands) = (
            [JointState::default()],
            [JointCommand::EquilibriumStiffness {
                equilibrium_rad: TARGET_RAD,
                stiffness_nm_per_rad: plan.k_min,
            }],
        );
        let mut go = |c: &mut dyn vsa_core::control::JointController| {
            vsa_core::run::run(
                &mut sim,
                PerJoint([c]),
                &spec,
                &stop,
                &mut states,
                &mut commands,
                &mut meters,
            )
            .map(|o| o.completed())
        };
        let completed = match self.law {
            BatchLaw::Kmin => go(&mut constant(plan.k_min)),
            BatchLaw::Kmax => go(&mut constant(plan.k_max)),
            BatchLaw::Switching => go(&mut { law }),
            BatchLaw::Anticipated { horizon_secs } => {
                go(&mut AnticipatedDamping::new(law, horizon_secs)?)
            }
        }
        .unwrap_or(false);
        let residual = meters.last_state().map_or(f64::NAN, |s| {
            0.5 * params.inertia_kg_m2 * s.shaft_rad_per_sec * s.shaft_rad_per_sec
                + params
                    .spring
                    .energy(s.deflection_rad(), s.stiffness_nm_per_rad)
        });
        Ok(DampingMember {
            settling_time_secs: if completed {
                meters.settling_time_secs()
            } else {
                None
            },
            peak_deflection_rad: meters.peak_deflection_rad(),
            residual_energy_j: residual,
            stiffness_switches: meters.stiffness_switches(),
        })
    }
}

/// The state of one chunk of members, a structure of arrays (see the [module docs](self)).
struct Lanes {
    /// Link angle `q` (rad).
    q: [f64; LANES],
    /// Link velocity `q̇` (rad/s).
    qd: [f64; LANES],
    /// The impulse's velocity jump `J/I` (rad/s).
    jump: [f64; LANES],
    /// The stiffness commanded and held (N m/rad).
    k: [f64; LANES],
    /// The anticipated law's previous velocity sample (rad/s) and acceleration estimate
    /// (rad/s²).
    qd_prev: [f64; LANES],
    accel: [f64; LANES],
    /// Peak `|q − r|` from the impact (rad).
    peak: [f64; LANES],
    /// `|e|` at the previous metered sample (0 before the first: inside the band).
    prev_abs: [f64; LANES],
    /// Index of the last metered tick outside the band (−1: none).
    last_out: [f64; LANES],
    /// `|e|` at the last metered tick outside the band and at the tick after it.
    entry_before: [f64; LANES],
    entry_after: [f64; LANES],
    /// Changes of the commanded stiffness.
    switches: [f64; LANES],
}

/// Which law a tick's loop applies (a const parameter: one loop per law, no branch inside).
const LAW_KMIN: u8 = 0;
const LAW_KMAX: u8 = 1;
const LAW_SWITCHING: u8 = 2;
const LAW_ANTICIPATED: u8 = 3;

/// The per-tick constants every member shares.
#[derive(Clone, Copy)]
struct TickInputs<'a> {
    /// The sub-step map to apply before reading, when `advance`.
    map: &'a MapPair,
    /// Whether the tick has exactly one plain sub-step, applied in the tick's loop (otherwise
    /// the sub-steps ran before it, or there are none: tick 0).
    advance: bool,
    /// This tick's index as `f64` (for the settling meter's last-outside index).
    tick: f64,
    k_min: f64,
    k_max: f64,
    horizon_secs: f64,
    /// `t_k − t_{k−1}` for the anticipated law's difference, or `None` at its first sample.
    accel_dt_secs: Option<f64>,
}

/// `c ? a : b` without a branch (a bit mask), so the member loop stays straight-line code the
/// compiler vectorizes into blends (a branch there becomes per-lane conditional stores).
#[inline(always)]
fn select(c: bool, a: f64, b: f64) -> f64 {
    let m = u64::from(c).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// One step of a map: `Row::apply` of the plant's affine step, `(Φ_q q + Φ_q̇ q̇) + γ`.
#[inline(always)]
fn step(m: &StepMap, q: f64, qd: f64) -> (f64, f64) {
    let mut q1 = m.q_q * q;
    q1 += m.q_v * qd;
    let mut v1 = m.v_q * q;
    v1 += m.v_v * qd;
    (q1 + m.q_g, v1 + m.v_g)
}

/// `q⁺, q̇⁺` of the map of the held stiffness: both maps applied, the result selected (cheaper
/// than selecting six coefficients; each result is its map's, bit for bit).
#[inline(always)]
fn apply(pair: &MapPair, k: f64, k_max: f64, q: f64, qd: f64) -> (f64, f64) {
    let stiff = k == k_max;
    let (q_s, v_s) = step(&pair.stiff, q, qd);
    let (q_m, v_m) = step(&pair.soft, q, qd);
    (select(stiff, q_s, q_m), select(stiff, v_s, v_m))
}

/// One tick over every member of a chunk: advance (when `ADVANCE`, by `inp.map`), meter (when
/// `METER`), control (when `CONTROL`, with law `LAW`; `FIRST`: the first control tick, which
/// counts no switch).
#[inline(always)]
fn tick<
    const LAW: u8,
    const ADVANCE: bool,
    const METER: bool,
    const CONTROL: bool,
    const FIRST: bool,
>(
    s: &mut Lanes,
    inp: TickInputs<'_>,
) {
    let band = BAND_RAD;
    // Every shared value in a local, before the loop.
    let pair = *inp.map;
    let (k_min, k_max, tick_f, tau) = (inp.k_min, inp.k_max, inp.tick, inp.horizon_secs);
    let accel_dt = inp.accel_dt_secs;
    for i in 0..LANES {
        let (mut q, mut qd) = (s.q[i], s.qd[i]);
        if ADVANCE {
            (q, qd) = apply(&pair, s.k[i], k_max, q, qd);
            s.q[i] = q;
            s.qd[i] = qd;
        }
        // The measured state: deflection `q − r` with `r = θ = 0`, error `q − θ`.
        let phi = q - TARGET_RAD;
        if METER {
            // `SettlingMeter::update`, `PeakMeter::update` as selects: the last tick outside
            // the band (NaN counts as outside) with its `|e|`, and `|e|` at the tick after it
            // (the entry the meter interpolates).
            let a = phi.abs();
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let (outside, was_outside) = (!(a <= band), !(s.prev_abs[i] <= band));
            s.last_out[i] = select(outside, tick_f, s.last_out[i]);
            s.entry_before[i] = select(outside, a, s.entry_before[i]);
            s.entry_after[i] = select(was_outside, a, s.entry_after[i]);
            s.peak[i] = select(a > s.peak[i], a, s.peak[i]);
            s.prev_abs[i] = a;
        }
        if CONTROL {
            let stiff = match LAW {
                LAW_KMIN => false,
                LAW_KMAX => true,
                LAW_SWITCHING => DampingLaw::is_stiff(phi, qd),
                _ => {
                    // `AnticipatedDamping::step` with no low-pass.
                    if let Some(dt) = accel_dt {
                        s.accel[i] = (qd - s.qd_prev[i]) / dt;
                    }
                    s.qd_prev[i] = qd;
                    DampingLaw::is_stiff(phi + tau * qd, qd + tau * s.accel[i])
                }
            };
            let k = select(stiff, k_max, k_min);
            if !FIRST {
                s.switches[i] += select(k != s.k[i], 1.0, 0.0);
            }
            s.k[i] = k;
        }
    }
}

/// [`tick`] for the law `LAW`, the phases chosen at run time (once per tick, for the chunk).
#[inline(always)]
fn tick_law<const LAW: u8>(
    s: &mut Lanes,
    inp: TickInputs<'_>,
    meter: bool,
    control: bool,
    first: bool,
) {
    match (inp.advance, meter, control, first) {
        (true, true, true, _) => tick::<LAW, true, true, true, false>(s, inp),
        (true, false, true, _) => tick::<LAW, true, false, true, false>(s, inp),
        (true, true, false, _) => tick::<LAW, true, true, false, false>(s, inp),
        (true, false, false, _) => tick::<LAW, true, false, false, false>(s, inp),
        (false, true, true, true) => tick::<LAW, false, true, true, true>(s, inp),
        (false, false, true, true) => tick::<LAW, false, false, true, true>(s, inp),
        (false, true, true, false) => tick::<LAW, false, true, true, false>(s, inp),
        (false, false, true, false) => tick::<LAW, false, false, true, false>(s, inp),
        (false, true, false, _) => tick::<LAW, false, true, false, false>(s, inp),
        (false, false, false, _) => {}
    }
}

/// Run one chunk (at most [`LANES`] members; the rest padded with zero impulses and dropped).
fn run_chunk(plan: &Plan, impulses_nm_s: &[f64]) -> Vec<DampingMember> {
    let inertia = plan.params.inertia_kg_m2;
    let mut s = Box::new(Lanes {
        q: [TARGET_RAD; LANES],
        qd: [0.0; LANES],
        jump: [0.0; LANES],
        k: [plan.k_min; LANES],
        qd_prev: [0.0; LANES],
        accel: [0.0; LANES],
        peak: [0.0; LANES],
        prev_abs: [0.0; LANES],
        last_out: [-1.0; LANES],
        entry_before: [0.0; LANES],
        entry_after: [0.0; LANES],
        switches: [0.0; LANES],
    });
    for (j, &imp) in s.jump.iter_mut().zip(impulses_nm_s) {
        // `JointParams::velocity_jump`: `Δq̇ = J/I`.
        *j = imp / inertia;
    }
    let (law, horizon_secs) = match plan.law {
        BatchLaw::Kmin => (LAW_KMIN, 0.0),
        BatchLaw::Kmax => (LAW_KMAX, 0.0),
        BatchLaw::Switching => (LAW_SWITCHING, 0.0),
        BatchLaw::Anticipated { horizon_secs } => (LAW_ANTICIPATED, horizon_secs),
    };
    let t_of = |k: u64| (k * plan.period_ns) as f64 * 1e-9;
    let n = plan.periods;
    let mut t_prev = 0.0;
    for k in 0..=n {
        let t = t_of(k);
        let mut map = None;
        if k >= 1 {
            let subs = &plan.subs[plan.tick_subs[k as usize - 1]..plan.tick_subs[k as usize]];
            match subs {
                [one] if !one.jump => map = Some(&plan.maps[one.map]),
                _ => {
                    // The sub-steps around the impact: one pass each, the jump first.
                    for sub in subs {
                        let pair = &plan.maps[sub.map];
                        if sub.jump {
                            for i in 0..LANES {
                                s.qd[i] += s.jump[i];
                            }
                        }
                        for i in 0..LANES {
                            (s.q[i], s.qd[i]) = apply(pair, s.k[i], plan.k_max, s.q[i], s.qd[i]);
                        }
                    }
                }
            }
        }
        let inp = TickInputs {
            map: map.unwrap_or(&plan.maps[0]),
            advance: map.is_some(),
            tick: k as f64,
            k_min: plan.k_min,
            k_max: plan.k_max,
            horizon_secs,
            accel_dt_secs: (k >= 1 && t > t_prev).then_some(t - t_prev),
        };
        // `SettlingMeter` ignores samples before the impact, `PeakMeter` counts from it.
        let meter = t >= plan.from_secs;
        let control = k < n;
        let first = k == 0;
        match law {
            LAW_KMIN => tick_law::<LAW_KMIN>(&mut s, inp, meter, control, first),
            LAW_KMAX => tick_law::<LAW_KMAX>(&mut s, inp, meter, control, first),
            LAW_SWITCHING => tick_law::<LAW_SWITCHING>(&mut s, inp, meter, control, first),
            _ => tick_law::<LAW_ANTICIPATED>(&mut s, inp, meter, control, first),
        }
        t_prev = t;
    }
    let band = BAND_RAD;
    let from = plan.from_secs;
    (0..impulses_nm_s.len())
        .map(|i| {
            // `SettlingMeter::settling_time_secs` from the last entry.
            let settling = if s.prev_abs[i].is_nan() || s.prev_abs[i] > band {
                None
            } else if s.last_out[i] < 0.0 {
                // In the band from the first metered sample: entered at the impact itself,
                // `(from − from).max(0)`.
                Some(0.0)
            } else {
                let j = s.last_out[i] as u64;
                let (t0, t1) = (t_of(j), t_of(j + 1));
                let (a0, a) = (s.entry_before[i], s.entry_after[i]);
                let t_in = if a0 > a {
                    t0 + (t1 - t0) * (a0 - band) / (a0 - a)
                } else {
                    t0
                };
                Some((t_in - from).max(0.0))
            };
            let (q, qd) = (s.q[i], s.qd[i]);
            let phi = q - TARGET_RAD;
            DampingMember {
                settling_time_secs: settling,
                peak_deflection_rad: s.peak[i],
                residual_energy_j: 0.5 * inertia * qd * qd + plan.params.spring.energy(phi, s.k[i]),
                stiffness_switches: s.switches[i] as u32,
            }
        })
        .collect()
}

impl fmt::Display for BatchLaw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const IMPULSES: [f64; 8] = [0.0683, 0.01, 0.03, 0.1, 0.2, 0.0, -0.05, 0.0371];

    fn laws() -> [BatchLaw; 5] {
        [
            BatchLaw::Kmin,
            BatchLaw::Kmax,
            BatchLaw::Switching,
            BatchLaw::Anticipated { horizon_secs: 0.0 },
            BatchLaw::Anticipated { horizon_secs: 0.02 },
        ]
    }

    #[test]
    fn the_batch_equals_the_scalar_run_bit_for_bit() {
        for law in laws() {
            let b = DampingBatch {
                law,
                ..DampingBatch::default()
            };
            let r = b.run(&IMPULSES).expect("valid");
            for (i, &j) in IMPULSES.iter().enumerate() {
                let want = b.run_reference(j).expect("valid");
                assert_eq!(r.member(i), want, "{law:?} J = {j}");
            }
        }
    }

    #[test]
    fn the_paper_case_settles_as_the_readme_says() {
        for (law, want, switches) in [
            (BatchLaw::Kmin, 2.240, 0),
            (BatchLaw::Kmax, 2.072, 0),
            (BatchLaw::Switching, 0.894, 37),
        ] {
            let b = DampingBatch {
                law,
                ..DampingBatch::default()
            };
            let m = b.run(&[0.0683]).expect("valid").member(0);
            let s = m.settling_time_secs.expect("settles");
            assert!((s - want).abs() < 5e-4, "{law:?}: {s}");
            assert_eq!(m.stiffness_switches, switches, "{law:?}");
        }
    }

    #[test]
    fn split_sub_steps_and_other_steps_equal_the_scalar_run() {
        // An impact between ticks (the step is split there), a finer step, other values.
        let b = DampingBatch {
            law: BatchLaw::Switching,
            inertia_kg_m2: 0.005,
            k_min_nm_per_rad: 0.2,
            k_max_nm_per_rad: 1.5,
            damping_nm_s_per_rad: 0.0,
            impact_at_secs: 0.1234567,
            duration_secs: 2.0,
            dt_secs: 5e-4,
        };
        for law in laws() {
            let b = DampingBatch { law, ..b };
            let r = b.run(&IMPULSES).expect("valid");
            for (i, &j) in IMPULSES.iter().enumerate() {
                assert_eq!(
                    r.member(i),
                    b.run_reference(j).expect("valid"),
                    "{law:?} {j}"
                );
            }
        }
    }

    #[test]
    fn results_do_not_depend_on_the_chunking_or_the_threads() {
        // 1000 members over 2 threads vs each alone (a padded chunk of one) on one thread.
        let impulses: Vec<f64> = (0..1000).map(|i| 0.001 + 0.0002 * f64::from(i)).collect();
        let b = DampingBatch::default();
        let all = b.run(&impulses).expect("valid");
        assert_eq!(all.len(), 1000);
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        for i in [0, 1, 127, 128, 129, 500, 999] {
            let alone = one_thread
                .install(|| b.run(&impulses[i..=i]))
                .expect("valid");
            assert_eq!(alone.member(0), all.member(i), "member {i}");
        }
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool");
        assert_eq!(two.install(|| b.run(&impulses)).expect("valid"), all);
        // Some large impulses do not settle within 5 s at k_min: NaN there, None per member.
        let big = DampingBatch {
            law: BatchLaw::Kmin,
            duration_secs: 1.0,
            ..b
        }
        .run(&[0.5])
        .expect("valid");
        assert!(big.settling_time_secs[0].is_nan());
        assert_eq!(big.member(0).settling_time_secs, None);
    }

    #[test]
    fn an_empty_batch_is_empty() {
        let r = DampingBatch::default().run(&[]).expect("valid");
        assert!(r.is_empty());
        assert_eq!(r, DampingBatchResults::default());
    }

    #[test]
    fn bad_inputs_name_their_field() {
        let d = DampingBatch::default();
        let e = d.run(&[0.1, f64::NAN]).expect_err("NaN impulse");
        assert_eq!(e.field(), "impulse_nm_s");
        assert_eq!(
            e.to_string(),
            "member 1: impulse_nm_s = NaN is out of range: must be a finite number"
        );
        assert!(d.run(&[f64::INFINITY]).is_err());
        let bad = |b: DampingBatch, field: &str, text: &str| {
            let e = b.run(&[0.1]).expect_err(field);
            assert_eq!(e.field(), field, "{e}");
            assert!(e.to_string().contains(text), "{e}");
        };
        bad(
            DampingBatch {
                dt_secs: -1e-3,
                ..d
            },
            "dt_secs",
            "dt_secs = -0.001 is out of range: must be a finite number > 0",
        );
        bad(
            DampingBatch { dt_secs: 0.25, ..d },
            "dt_secs",
            "RK4 stability",
        );
        bad(
            DampingBatch {
                dt_secs: 1e-12,
                ..d
            },
            "dt_secs",
            "at least 1 ns",
        );
        bad(
            DampingBatch {
                duration_secs: 5.0005,
                ..d
            },
            "duration_secs",
            "duration_secs = 5.0005 is out of range: must be a whole number of dt_secs = 0.001 steps",
        );
        bad(
            DampingBatch {
                duration_secs: 0.0,
                ..d
            },
            "duration_secs",
            "must be a finite number > 0",
        );
        bad(
            DampingBatch {
                inertia_kg_m2: 0.0,
                ..d
            },
            "inertia_kg_m2",
            "inertia_kg_m2 = 0",
        );
        bad(
            DampingBatch {
                k_min_nm_per_rad: 2.0,
                ..d
            },
            "k_min_nm_per_rad",
            "k_min must not exceed k_max",
        );
        bad(
            DampingBatch {
                k_max_nm_per_rad: f64::NAN,
                ..d
            },
            "k_max_nm_per_rad",
            "NaN",
        );
        bad(
            DampingBatch {
                damping_nm_s_per_rad: -0.1,
                ..d
            },
            "damping_nm_s_per_rad",
            "≥ 0",
        );
        bad(
            DampingBatch {
                impact_at_secs: -0.2,
                ..d
            },
            "impact_at_secs",
            "≥ 0",
        );
        bad(
            DampingBatch {
                law: BatchLaw::Anticipated { horizon_secs: -1.0 },
                ..d
            },
            "horizon_secs",
            "≥ 0",
        );
        let e = BatchLaw::from_name("pid").expect_err("not offered");
        assert_eq!(e.field(), "law");
        assert!(
            e.to_string().contains("kmin, kmax, switching, anticipated"),
            "{e}"
        );
        for name in ["kmin", "kmax", "switching", "anticipated"] {
            assert_eq!(BatchLaw::from_name(name).expect("a law").name(), name);
        }
    }
}
