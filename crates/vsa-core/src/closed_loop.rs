//! A plant and a controller run together in vsa-core alone, with no I/O, through the one tick
//! loop ([`crate::run::run`]) on the plant-backed device ([`PlantDevice`]): what the firmware
//! example runs on a Cortex-M, and the host reference its results are compared against bit for
//! bit. The CLI's experiments run the same loop on any device (the simulator, a qbmove bus) and
//! measure with the same meters ([`ResponseMeters`]).

use core::convert::Infallible;
use core::sync::atomic::AtomicBool;

use crate::control::damping::DampingLaw;
use crate::control::{Controller, PerJoint};
use crate::device::{DeviceConfig, PlantDevice, SimError};
use crate::disturbance::Impact;
use crate::error::{ConfigError, positive};
use crate::hal::{JointCommand, JointState};
use crate::math::Fnv1a;
use crate::metrics::ResponseMeters;
use crate::model::joint::{JointParams, JointPlant};
use crate::model::spring::{LinearSpring, Spring};
use crate::run::{Either, Observer, RunError, RunSpec, StopReason, Tick, run};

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
    /// [`TrajectoryHash`] of the run: every measured state and command, bit for bit.
    pub state_hash: u64,
}

/// FNV-1a over the bits of every tick of a run: each joint's measured state (stamp, shaft
/// angle and velocity, both motors, stiffness) and the command sent (equilibrium, and the
/// stiffness or preset): a fingerprint of the trajectory, equal on a host and on a
/// microcontroller only if every bit of the run is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrajectoryHash(Fnv1a);

impl TrajectoryHash {
    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0.finish()
    }
}

impl Observer for TrajectoryHash {
    type Error = Infallible;
    #[inline]
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Infallible> {
        let h = &mut self.0;
        h.write_u64(tick.t_ns);
        for s in tick.states {
            h.write_u64(s.stamp_ns);
            for v in [
                s.shaft_rad,
                s.shaft_rad_per_sec,
                s.motor_1_rad,
                s.motor_2_rad,
                s.stiffness_nm_per_rad,
            ] {
                h.write_f64(v);
            }
        }
        for c in tick.commands.unwrap_or(&[]) {
            let (a, b) = match *c {
                JointCommand::Motors {
                    motor_1_rad,
                    motor_2_rad,
                } => (motor_1_rad, motor_2_rad),
                JointCommand::EquilibriumPreset {
                    equilibrium_rad,
                    preset_rad,
                } => (equilibrium_rad, preset_rad),
                JointCommand::EquilibriumStiffness {
                    equilibrium_rad,
                    stiffness_nm_per_rad,
                } => (equilibrium_rad, stiffness_nm_per_rad),
            };
            h.write_f64(a);
            h.write_f64(b);
        }
        Ok(())
    }
}

/// Run `controller` on `plant` (from its current state, clock at 0) for `cfg.duration_secs`
/// through the tick loop on a [`PlantDevice`] (steps of `cfg.dt_secs`, `cfg.impact`), with
/// `observer` beside the meters and the trajectory hash; `plant` is left where the run ended.
/// The controller is given `t_ns = k · period_ns`. A device error (a refused command, a
/// diverged state) ends the run and is returned.
pub fn run_joint<S, C, O>(
    plant: &mut JointPlant<S>,
    controller: C,
    cfg: &RunConfig,
    observer: O,
) -> Result<RunSummary, SimError>
where
    S: Spring + Clone,
    C: Controller<Error = Infallible>,
    O: Observer<Error = Infallible>,
{
    cfg.validate(1)?;
    let config = DeviceConfig {
        dt_secs: cfg.dt_secs,
        ..DeviceConfig::default()
    };
    let mut device = PlantDevice::new(plant.clone(), config, cfg.impact)?;
    let spec = RunSpec::new(cfg.period_ns(), cfg.steps() * cfg.period_ns());
    let mut meters = ResponseMeters::new(0, cfg.target_rad, cfg.band_rad, cfg.impact.at_secs);
    let mut hash = TrajectoryHash::default();
    let mut states = [JointState::default()];
    let mut commands = [JointCommand::EquilibriumStiffness {
        equilibrium_rad: 0.0,
        stiffness_nm_per_rad: 0.0,
    }];
    let outcome = match run(
        &mut device,
        controller,
        &spec,
        &AtomicBool::new(false),
        &mut states,
        &mut commands,
        (&mut meters, &mut hash, observer),
    ) {
        Ok(outcome) => outcome,
        Err(Either::First(never) | Either::Second(Either::First(never))) => match never {},
        Err(Either::Second(Either::Second(never))) => match never {},
    };
    *plant = device.plant().clone();
    match outcome.stop {
        StopReason::Completed | StopReason::Interrupted => {}
        StopReason::Failed(RunError::Device { error, .. }) => return Err(error),
        StopReason::Failed(RunError::JointCount { device, controller }) => {
            return Err(SimError::WrongLength {
                expected: device,
                got: controller,
            });
        }
        StopReason::Failed(RunError::BufferLength { len, joints, .. }) => {
            return Err(SimError::WrongLength {
                expected: joints,
                got: len,
            });
        }
        StopReason::Failed(RunError::Controller { error, .. }) => match error {},
    }
    Ok(RunSummary {
        settling_time_secs: meters.settling_time_secs(),
        peak_error_rad: meters.peak_error_rad(),
        residual_energy_j: plant.energy_j(),
        stiffness_switches: meters.stiffness_switches(),
        steps: spec.periods(),
        state_hash: hash.finish(),
    })
}

/// The firmware's reference run: the §2.4.1 joint under the switching law (eq. (23), instant
/// stiffness), an ideal impulse of `impulse_nms` at 0.2 s, 1 ms steps for 5 s, through the tick
/// loop on the plant-backed device. The firmware example and the host run exactly this, and
/// must agree bit for bit.
pub fn damping_reference(impulse_nms: f64) -> Result<RunSummary, SimError> {
    let k = JointParams::<LinearSpring>::PAPER_2_4_1.spring;
    let law = DampingLaw::new(k.k_min_nm_per_rad, k.k_max_nm_per_rad, 0.0)?;
    let mut plant = JointPlant::paper_2_4_1();
    let mut cfg = RunConfig::PAPER_2_4_1;
    cfg.impact.kind = crate::disturbance::DisturbanceKind::Impulse { impulse_nms };
    run_joint(&mut plant, PerJoint([law]), &cfg, ())
}
