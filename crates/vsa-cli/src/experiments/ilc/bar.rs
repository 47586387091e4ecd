//! Experiment 3 (D3.2.2 §4.7.3, Fig. 32d, 37-38): a 2-DoF arm in a horizontal plane learns its
//! motion without the bar, then meets a brass bar lying where its tip passes at 0.94 s. With a
//! low stiffness the arm yields and cannot move the bar; with a high one it pushes it away and
//! returns to its trajectory.
//!
//! The paper gives no trajectory: Experiment 1's 2-DoF one is used (`q₁ = −(π/12) cos 2t`,
//! `q₂ = −q₁`), `R = 2`, constant presets. The bar is `vsa_sim::bar`'s (0.5 kg, 1 N of Coulomb
//! friction, a penalty contact at the tip): it is placed at rest so that the tip, following its
//! desired path, first touches it at 0.94 s (its centre `r_t + r_b` ahead of the tip's desired
//! position along the tip's desired velocity).

use std::sync::atomic::AtomicBool;

use serde::Serialize;
use vsa_core::control::ilc::DecentralizedJoint;
use vsa_core::disturbance::Impact;
use vsa_core::hal::Interval;
use vsa_sim::bar::{BarConfig, BarContact};
use vsa_sim::qbmove::chain::{ChainConfig, ILC_COUNTS_PER_TURN, Orientation};
use vsa_sim::{Sim, SimConfig};

use super::learn::{JointPlan, LearnSettings, TrialRecord, learn_from};
use super::run::{IlcRunError, SIM_STEP_SECS, chain_sim, nominal_inertia_kg_m2};
use super::spec::Experiment;

/// When the tip reaches the bar (s), D3.2.2 §4.7.3.
pub const IMPACT_AT_SECS: f64 = 0.94;

/// What the arm did to the bar, and the bar to the arm.
#[derive(Clone, Debug, Serialize)]
pub struct ImpactReport {
    /// The preset (rad).
    pub preset_rad: f64,
    /// The learning's error (Fig. 34a's measure) per iteration without the bar (rad).
    pub learning_error_rad: Vec<Option<f64>>,
    /// How far the bar moved (m).
    pub bar_travel_m: f64,
    /// The largest deflection `|q − r|` of each joint against its commanded equilibrium over
    /// the trial with the bar (rad; the spring itself sees the servo's output, 1/40 s behind).
    pub peak_deflection_rad: Vec<f64>,
    /// The largest `|e|` of any joint over the half second before the impact (rad).
    pub error_before_rad: f64,
    /// When after the impact the error was back below `error_before_rad` (s): the start of the
    /// first 0.2 s window after the first contact, within the trial, in which every joint's
    /// `|e|` stays below it; `None`: none. (The trajectory is periodic: the tip comes back to
    /// the bar's place every π s, so later cycles may touch it again.)
    pub recovered_after_secs: Option<f64>,
    /// The largest `|e|` after the impact (rad).
    pub peak_error_after_rad: f64,
}

/// Learn Experiment 3's motion at preset `preset_rad` for `iterations` trials without the bar,
/// then play the learned feed-forward once with the bar in place.
pub fn impact(
    preset_rad: f64,
    iterations: usize,
    rate_hz: f64,
    q_filter_hz: Option<f64>,
    stop: &AtomicBool,
) -> Result<ImpactReport, IlcRunError> {
    impact_observed(preset_rad, iterations, rate_hz, q_filter_hz, stop, |_| {
        Ok(())
    })
    .map(|(r, _, _)| r)
}

/// [`impact`], each trial (the learning's, then the one with the bar) handed to `on_trial`
/// (its error ends the run as [`IlcRunError::Record`]); also returns the plans and the
/// with-bar trial.
pub fn impact_observed(
    preset_rad: f64,
    iterations: usize,
    rate_hz: f64,
    q_filter_hz: Option<f64>,
    stop: &AtomicBool,
    mut on_trial: impl FnMut(&TrialRecord) -> Result<(), vsa_log::WriteError>,
) -> Result<(ImpactReport, [JointPlan; 2], TrialRecord), IlcRunError> {
    let e = Experiment::Three;
    let chain = ChainConfig::ilc(2, Orientation::Horizontal);
    let period_ns = (1e9 / rate_hz).round() as u64;
    let samples = (e.final_time_secs() * 1e9 / period_ns as f64).round() as usize + 1;
    let settings = LearnSettings {
        period_ns,
        r_weight: e.input_weight(),
        q_weight: e.state_weight(),
        epsilon: vsa_core::control::ilc::DEFAULT_EPSILON,
        q_filter_hz,
    };
    let mut plans = Vec::with_capacity(2);
    for j in 0..2 {
        let model = DecentralizedJoint::new(
            nominal_inertia_kg_m2(&chain, j),
            chain.damping_nm_s_per_rad,
            chain.spring,
            0.0,
        )?;
        plans.push(JointPlan::new(
            j,
            model,
            |t| e.desired(j, t),
            |_| preset_rad,
            samples,
            &settings,
        )?);
    }
    let plans: [JointPlan; 2] = [plans[0].clone(), plans[1].clone()];
    let hold = [plans[0].r0_rad[0], plans[1].r0_rad[0]];
    let mut free = chain_sim::<2>(&chain, preset_rad, hold)?;
    let learned = learn_from(
        &mut free,
        &plans,
        &settings,
        iterations,
        None,
        stop,
        &mut on_trial,
    )
    .map_err(from_learn)?;
    // The bar, first touched at 0.94 s on the desired path.
    let lengths = [chain.links[0].length_m, chain.links[1].length_m];
    let probe = BarContact::<2>::new(BarConfig::default(), lengths, 0.0, [0.0; 2])?;
    let q = nalgebra::SVector::<f64, 2>::new(
        e.desired(0, IMPACT_AT_SECS).0,
        e.desired(1, IMPACT_AT_SECS).0,
    );
    let qd = nalgebra::SVector::<f64, 2>::new(
        e.desired(0, IMPACT_AT_SECS).1,
        e.desired(1, IMPACT_AT_SECS).1,
    );
    let (p, jac) = probe.tip(&q);
    let v = [
        jac[0][0] * qd[0] + jac[1][0] * qd[1],
        jac[0][1] * qd[0] + jac[1][1] * qd[1],
    ];
    let speed = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-9);
    let reach = probe.config.radius_m + probe.config.tip_radius_m;
    let bar_at = [p[0] + reach * v[0] / speed, p[1] + reach * v[1] / speed];
    let mut plant = chain.plant_with_bar::<2>(preset_rad, BarConfig::default(), bar_at)?;
    // At rest holding the trial's first equilibria, as the trials without the bar started.
    {
        let mut bare = chain.plant_at::<2>(preset_rad, hold)?;
        vsa_sim::qbmove::chain::settle(&mut bare, hold, super::run::SETTLE_SECS, SIM_STEP_SECS);
        plant.plant.x = bare.x;
        plant.plant.equilibrium = bare.equilibrium;
        plant.plant.stiffness = bare.stiffness;
    }
    let config = SimConfig {
        dt_secs: SIM_STEP_SECS,
        counts_per_turn: Some(ILC_COUNTS_PER_TURN),
        max_deflection_rad: 1.0,
        motor_range_rad: Interval::new(
            -vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
            vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
        ),
    };
    let mut with_bar: Sim<_, 2> = Sim::new(plant, config, Impact::NONE)?;
    let mut record: Option<TrialRecord> = None;
    let mut peak_deflection = [0.0f64; 2];
    learn_from(
        &mut with_bar,
        &plans,
        &settings,
        1,
        Some(&learned.feedforward_rad),
        stop,
        |t: &TrialRecord| {
            record = Some(t.clone());
            Ok(())
        },
    )
    .map_err(from_learn)?;
    let bar = with_bar.plant().bar();
    let travel =
        ((bar.position_m[0] - bar_at[0]).powi(2) + (bar.position_m[1] - bar_at[1]).powi(2)).sqrt();
    let rec = record.ok_or_else(|| {
        IlcRunError::Learn(super::learn::LearnError::Joints {
            plans: 2,
            device: 0,
        })
    })?;
    // Deflections: the applied equilibrium lags through the servo; use the recorded input
    // as r (the spring sees the servo's output, within its 40 rad/s lag).
    for (j, peak) in peak_deflection.iter_mut().enumerate() {
        for k in 0..samples {
            let d = (rec.measured[j][k][0] - rec.applied_rad[j][k]).abs();
            if d.is_finite() {
                *peak = peak.max(d);
            }
        }
    }
    let dt = period_ns as f64 * 1e-9;
    let err = |k: usize| -> f64 {
        (0..2)
            .map(|j| (plans[j].q_rad[k] - rec.measured[j][k][0]).abs())
            .fold(0.0, f64::max)
    };
    let k_hit = (IMPACT_AT_SECS / dt).round() as usize;
    let k_before = ((IMPACT_AT_SECS - 0.5) / dt).round() as usize;
    let error_before = (k_before..k_hit).map(err).fold(0.0, f64::max);
    let window = (0.2 / dt).round() as usize;
    let mut recovered = None;
    let mut peak_after = 0.0f64;
    for k in k_hit..samples {
        peak_after = peak_after.max(err(k));
    }
    // The first 0.2 s window after the contact with the error below the level, once the
    // error has risen above it (the impact's effect).
    let mut disturbed = false;
    for k in k_hit..samples.saturating_sub(window) {
        if err(k) > error_before {
            disturbed = true;
            continue;
        }
        if disturbed && (k..k + window).map(err).fold(0.0, f64::max) <= error_before {
            recovered = Some((k - k_hit) as f64 * dt);
            break;
        }
    }
    let report = ImpactReport {
        preset_rad,
        learning_error_rad: learned.trials.iter().map(|t| t.error_rad).collect(),
        bar_travel_m: travel,
        peak_deflection_rad: peak_deflection.to_vec(),
        error_before_rad: error_before,
        recovered_after_secs: recovered,
        peak_error_after_rad: peak_after,
    };
    Ok((report, plans, rec))
}

fn from_learn(e: super::learn::LearnOrObserver<vsa_log::WriteError>) -> IlcRunError {
    match e {
        super::learn::LearnOrObserver::Learn(l) => IlcRunError::Learn(l),
        super::learn::LearnOrObserver::Observer(w) => IlcRunError::Record(w),
    }
}
