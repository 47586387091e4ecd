//! A plant and a controller run together in vsa-core alone, with no I/O: what the firmware
//! example runs on a Cortex-M, and the host reference its results are compared against bit for
//! bit. (The tick loop, [`crate::run`], drives any [`crate::hal::Actuator`] instead; both step
//! the same plant types and the same controllers, and measure with the same meters.)

use crate::control::JointController;
use crate::control::damping::DampingLaw;
use crate::disturbance::Impact;
use crate::error::{ConfigError, positive};
use crate::hal::{JointCommand, JointState};
use crate::math::Fnv1a;
use crate::metrics::ResponseMeters;
use crate::model::joint::{CommandError, JointParams, JointPlant, target_for};
use crate::model::spring::{LinearSpring, Spring};

/// How a closed-loop run is timed and measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunConfig {
    /// Control period and integration step (s).
    pub dt_secs: f64,
    /// Run length (s).
    pub duration_secs: f64,
    /// The link position the controller regulates to, `q̂` (rad).
    pub target_rad: f64,
    /// Settling band around `q̂` (rad); D3.2.2 §2.4.1 uses 0.05.
    pub band_rad: f64,
    /// The disturbance.
    pub impact: Impact,
}

impl RunConfig {
    /// The §2.4.1 timing: 1 ms steps, 5 s, band 0.05 rad, the default impulse at 0.2 s.
    pub const PAPER_2_4_1: Self = Self {
        dt_secs: 1e-3,
        duration_secs: 5.0,
        target_rad: 0.0,
        band_rad: 0.05,
        impact: Impact::PAPER_IMPULSE,
    };

    /// Number of control periods.
    pub fn steps(&self) -> u64 {
        let n = self.duration_secs / self.dt_secs;
        // Round to the nearest whole step (5.0 / 1e-3 is 4999.999…).
        (n + 0.5) as u64
    }

    /// The control period in whole nanoseconds. Times are kept as `k · period_ns` and turned
    /// into seconds as `ns · 1e-9`, exactly as a [`crate::hal::Clock`]-driven simulator does, so
    /// a run here and the same run through the traits give the same bits.
    pub fn period_ns(&self) -> u64 {
        (self.dt_secs * 1e9 + 0.5) as u64
    }

    /// Check timing fields (`dt`, `duration`, `band` positive and finite; impact valid).
    pub fn validate(&self, joints: usize) -> Result<(), ConfigError> {
        positive("dt_secs", self.dt_secs)?;
        positive("duration_secs", self.duration_secs)?;
        positive("band_rad", self.band_rad)?;
        crate::error::finite("target_rad", self.target_rad)?;
        self.impact.validate(joints)
    }
}

/// What a run measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    /// Settling time into the band, from the impact (s); `None` if not settled by the end.
    pub settling_time_secs: Option<f64>,
    /// Largest `|q − q̂|` after the impact (rad).
    pub peak_error_rad: f64,
    /// Mechanical energy left at the end, `½ I q̇² + U(q − r, u)` (J).
    pub residual_energy_j: f64,
    /// How many times the commanded stiffness changed.
    pub stiffness_switches: u32,
    /// Control periods run.
    pub steps: u64,
    /// FNV-1a over the bits of every plant state of the run (time, link, both actuators).
    pub state_hash: u64,
}

fn hash_plant<S>(h: &mut Fnv1a, p: &JointPlant<S>) {
    for v in [
        p.t_secs,
        p.x[0],
        p.x[1],
        p.equilibrium.reference,
        p.equilibrium.value,
        p.equilibrium.rate,
        p.stiffness.reference,
        p.stiffness.value,
        p.stiffness.rate,
    ] {
        h.write_f64(v);
    }
}

/// Run `controller` on `plant` (starting at its time 0) for `cfg.duration_secs`, calling
/// `observe(state, command)` once per period with the state the controller saw and the command
/// it gave. The controller is given `t_ns = k · period_ns`; the response is measured by
/// [`ResponseMeters`], the same meters the tick loop's callers use.
pub fn run_joint<S: Spring, C: JointController>(
    plant: &mut JointPlant<S>,
    controller: &mut C,
    cfg: &RunConfig,
    mut observe: impl FnMut(&JointState, &JointCommand),
) -> Result<RunSummary, CommandError> {
    cfg.validate(1).map_err(CommandError::OutOfRange)?;
    let mut meters = ResponseMeters::new(0, cfg.target_rad, cfg.band_rad, cfg.impact.at_secs);
    let mut hash = Fnv1a::new();
    let n = cfg.steps();
    let period_ns = cfg.period_ns();
    for k in 0..n {
        let t_ns = k * period_ns;
        let t = t_ns as f64 * 1e-9;
        let state = plant.measure(t_ns);
        let cmd = controller.step(t_ns, &state);
        meters.update(t, &state, Some(&cmd));
        observe(&state, &cmd);
        let target = target_for(&plant.params.spring, &cmd)?;
        let t_next = ((k + 1) * period_ns) as f64 * 1e-9;
        plant.advance_to(t_next, cfg.dt_secs, &target, &cfg.impact);
        hash_plant(&mut hash, plant);
    }
    meters.update(plant.t_secs, &plant.measure(n * period_ns), None);
    Ok(RunSummary {
        settling_time_secs: meters.settling_time_secs(),
        peak_error_rad: meters.peak_error_rad(),
        residual_energy_j: plant.energy_j(),
        stiffness_switches: meters.stiffness_switches(),
        steps: n,
        state_hash: hash.finish(),
    })
}

/// The firmware's reference run: the §2.4.1 joint under the switching law (eq. (23), instant
/// stiffness), an ideal impulse of `impulse_nms` at 0.2 s, 1 ms steps for 5 s. The firmware
/// example and the host run exactly this, and must agree bit for bit.
pub fn damping_reference(impulse_nms: f64) -> Result<RunSummary, CommandError> {
    let k = JointParams::<LinearSpring>::PAPER_2_4_1.spring;
    let mut law = DampingLaw::new(k.k_min_nm_per_rad, k.k_max_nm_per_rad, 0.0)
        .map_err(CommandError::OutOfRange)?;
    let mut plant = JointPlant::paper_2_4_1();
    let mut cfg = RunConfig::PAPER_2_4_1;
    cfg.impact.kind = crate::disturbance::DisturbanceKind::Impulse { impulse_nms };
    run_joint(&mut plant, &mut law, &cfg, |_, _| {})
}
