//! Model-free oscillation damping by stiffness switching, D3.2.2 §2.
//!
//! The law, eq. (23) (from minimizing the terminal energy of `q̈ + ω²(q − θ) = 0`, eq. (3)-(22)):
//!
//! `k = k_max if (q − θ)·q̇ > 0 else k_min`
//!
//! stiff while the link moves away from the equilibrium, soft while it comes back. It needs no
//! model: only the sign of deflection times velocity. For an N-DoF arm it is applied per joint;
//! with viscous friction and `Ṁ − 2C` skew, `V = T + U_g + U_kmin` then has
//! `V̇ = −q̇ᵀBq̇ − q̇ᵀ(K − K_min)(q − θ) ≤ 0` (eq. (24)-(25)), provided the switches happen at the
//! crossings (event location, [`crate::integrate::rk4_step_located`]) and, where the arm's
//! coupling makes a joint *slide* on `q̇_i = 0`, the sliding (Filippov) solution is followed —
//! there joint `i`'s term of eq. (25) is zero. Sampled at a fixed rate, the law switches late and
//! `V` can rise slightly (measured in `tests/lyapunov.rs`).
//!
//! # Slow stiffness actuation: the anticipated law
//! The qbmove needs about 0.1 s from minimum to maximum stiffness, a large part of a quarter
//! period, so the paper "implemented a stiffness control law based on thresholds (experimentally
//! evaluated) on the position and the velocity of the link in order to anticipate the stiffness
//! switchings" (§2.4.2) without giving the thresholds. [`AnticipatedDamping`] makes the
//! anticipation explicit and tunable by one number: it evaluates eq. (23) on the state predicted
//! `τ_a` ahead, `x + τ_a ẋ`:
//!
//! `k = k_max if (φ + τ_a q̇)(q̇ + τ_a q̈) > 0 else k_min`, with `φ = q − θ`,
//!
//! which switches to stiff a little before the link crosses the equilibrium and to soft a little
//! before it stops, i.e. thresholds on position and velocity that scale with the motion. `q̈` is
//! estimated model-free, from successive velocity samples. The default `τ_a` is half the stiffness
//! actuator's min-to-max time ([`AnticipatedDamping::default_horizon_secs`]), roughly the delay
//! the actuator adds on the way to its new value.
//!
//! **On a real encoder** (our addition; the paper gives no estimator) the velocity is itself a
//! difference of quantized positions, and their second difference is mostly noise: on the
//! qbmove's 4096-count encoder at 500 Hz one count is 383 rad/s² of `q̈`, 19 rad/s of predicted
//! velocity at `τ_a = 0.05` s, against the few rad/s of a decaying swing. An optional first-order
//! low-pass on the estimate ([`AnticipatedDamping::with_accel_filter`], time constant `T_f`),
//!
//! `a_k = a_{k−1} + (â_k − a_{k−1})·Δt/(T_f + Δt)`, `â_k = (q̇_k − q̇_{k−1})/Δt`,
//!
//! keeps the anticipation and drops most of that noise: on the simulated qbmove with the virtual
//! cube's sensor (4096 counts, ±1 count of noise) at 500 Hz the settling time falls from about
//! 1.0 s to 0.58 s with `T_f = 0.02` s (docs/damp.md). `T_f = 0` (the default) is the raw
//! difference, exactly.

use crate::control::JointController;
use crate::error::{ConfigError, finite, non_negative, stiffness_pair};
use crate::hal::{JointCommand, JointState};

/// The stiffness-switching damping law, D3.2.2 §2 eq. (23).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingLaw {
    /// Stiffness while the link returns towards the equilibrium (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// Stiffness while the link moves away from it (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// The equilibrium the motors hold, `θ = q̂` (rad).
    pub equilibrium_rad: f64,
}

impl DampingLaw {
    /// A checked law: `0 < k_min ≤ k_max`, finite equilibrium.
    pub fn new(
        k_min_nm_per_rad: f64,
        k_max_nm_per_rad: f64,
        equilibrium_rad: f64,
    ) -> Result<Self, ConfigError> {
        stiffness_pair(k_min_nm_per_rad, k_max_nm_per_rad)?;
        finite("equilibrium_rad", equilibrium_rad)?;
        Ok(Self {
            k_min_nm_per_rad,
            k_max_nm_per_rad,
            equilibrium_rad,
        })
    }

    /// Whether eq. (23) selects `k_max`: `(q − θ)·q̇ > 0`.
    #[inline]
    pub fn is_stiff(deflection_rad: f64, velocity_rad_per_sec: f64) -> bool {
        deflection_rad * velocity_rad_per_sec > 0.0
    }

    /// The stiffness of eq. (23) for deflection `q − θ` and velocity `q̇`.
    #[inline]
    pub fn stiffness(&self, deflection_rad: f64, velocity_rad_per_sec: f64) -> f64 {
        if Self::is_stiff(deflection_rad, velocity_rad_per_sec) {
            self.k_max_nm_per_rad
        } else {
            self.k_min_nm_per_rad
        }
    }

    fn command(&self, stiffness_nm_per_rad: f64) -> JointCommand {
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: self.equilibrium_rad,
            stiffness_nm_per_rad,
        }
    }
}

impl JointController for DampingLaw {
    fn step(&mut self, _t_ns: u64, state: &JointState) -> JointCommand {
        self.command(self.stiffness(state.deflection_rad(), state.shaft_rad_per_sec))
    }
}

/// Constant stiffness at a fixed equilibrium: the k_min and k_max baselines of §2.4.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstantStiffness {
    /// The stiffness held (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// The equilibrium held (rad).
    pub equilibrium_rad: f64,
}

impl JointController for ConstantStiffness {
    fn step(&mut self, _t_ns: u64, _state: &JointState) -> JointCommand {
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: self.equilibrium_rad,
            stiffness_nm_per_rad: self.stiffness_nm_per_rad,
        }
    }
}

/// Eq. (23) evaluated on the state predicted `τ_a` ahead (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnticipatedDamping {
    /// The underlying law.
    pub law: DampingLaw,
    /// The anticipation horizon `τ_a` (s); 0 gives eq. (23) exactly.
    pub horizon_secs: f64,
    /// Time constant of the low-pass on the `q̈` estimate (s); 0: the raw difference.
    pub accel_filter_secs: f64,
    prev: Option<(f64, f64)>,
    accel: f64,
}

impl AnticipatedDamping {
    /// The default horizon: half the stiffness actuator's min-to-max time (s).
    pub fn default_horizon_secs(stiffness_change_time_secs: f64) -> f64 {
        0.5 * stiffness_change_time_secs
    }

    /// A checked anticipated law (`horizon_secs ≥ 0`).
    pub fn new(law: DampingLaw, horizon_secs: f64) -> Result<Self, ConfigError> {
        non_negative("anticipation_secs", horizon_secs)?;
        Ok(Self {
            law,
            horizon_secs,
            accel_filter_secs: 0.0,
            prev: None,
            accel: 0.0,
        })
    }

    /// The same law with a first-order low-pass of time constant `accel_filter_secs ≥ 0` on its
    /// acceleration estimate (see the [module docs](self)); 0 is the raw difference.
    pub fn with_accel_filter(mut self, accel_filter_secs: f64) -> Result<Self, ConfigError> {
        non_negative("accel_filter_secs", accel_filter_secs)?;
        self.accel_filter_secs = accel_filter_secs;
        Ok(self)
    }

    /// Whether the predicted state selects `k_max`.
    pub fn is_stiff(&self, deflection_rad: f64, velocity: f64, accel: f64) -> bool {
        let tau = self.horizon_secs;
        DampingLaw::is_stiff(deflection_rad + tau * velocity, velocity + tau * accel)
    }
}

impl JointController for AnticipatedDamping {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        let t_secs = t_ns as f64 * 1e-9;
        let v = state.shaft_rad_per_sec;
        if let Some((t0, v0)) = self.prev
            && t_secs > t0
        {
            let dt = t_secs - t0;
            let raw = (v - v0) / dt;
            let tf = self.accel_filter_secs;
            self.accel = if tf > 0.0 {
                self.accel + (raw - self.accel) * dt / (tf + dt)
            } else {
                raw
            };
        }
        self.prev = Some((t_secs, v));
        let k = if self.is_stiff(state.deflection_rad(), v, self.accel) {
            self.law.k_max_nm_per_rad
        } else {
            self.law.k_min_nm_per_rad
        };
        self.law.command(k)
    }
    fn reset(&mut self) {
        self.prev = None;
        self.accel = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(q: f64, qd: f64) -> JointState {
        JointState {
            shaft_rad: q,
            shaft_rad_per_sec: qd,
            ..JointState::default()
        }
    }

    #[test]
    fn eq_23_truth_table() {
        let mut law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let k = |law: &mut DampingLaw, q, qd| match law.step(0, &state(q, qd)) {
            JointCommand::EquilibriumStiffness {
                stiffness_nm_per_rad,
                ..
            } => stiffness_nm_per_rad,
            _ => f64::NAN,
        };
        assert_eq!(k(&mut law, 0.1, 1.0), 1.0); // moving away: stiff
        assert_eq!(k(&mut law, -0.1, -1.0), 1.0);
        assert_eq!(k(&mut law, 0.1, -1.0), 0.3); // coming back: soft
        assert_eq!(k(&mut law, -0.1, 1.0), 0.3);
        assert_eq!(k(&mut law, 0.0, 1.0), 0.3); // on the boundary: soft
        assert_eq!(k(&mut law, 0.2, 0.0), 0.3);
    }

    #[test]
    fn anticipation_switches_before_the_crossing() {
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let a = AnticipatedDamping::new(law, 0.05).expect("valid");
        // Coming back (φ > 0, q̇ < 0), 0.04 s before the crossing: eq. (23) says soft,
        // the prediction 0.05 s ahead is past the crossing, so stiff.
        assert!(!DampingLaw::is_stiff(0.04, -1.0));
        assert!(a.is_stiff(0.04, -1.0, 0.0));
        // Far from the crossing both agree.
        assert!(!a.is_stiff(0.5, -1.0, 0.0));
        assert!(AnticipatedDamping::new(law, -1.0).is_err());
        assert!(DampingLaw::new(1.0, 0.3, 0.0).is_err());
    }

    /// The acceleration estimate: without the filter the raw difference of the last two
    /// velocities; with it, the backward-Euler low-pass of the module docs, whose response to a
    /// constant acceleration `A` from rest is `A·(1 − (T_f/(T_f + Δt))^n)` after `n` updates.
    #[test]
    fn the_acceleration_estimate_is_the_difference_or_its_low_pass() {
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let (dt, a_true, tf) = (1e-3, 40.0, 0.02);
        let mut raw = AnticipatedDamping::new(law, 0.05).expect("valid");
        let mut filtered = raw.with_accel_filter(tf).expect("valid");
        assert!(raw.with_accel_filter(-0.1).is_err());
        assert!(raw.with_accel_filter(f64::NAN).is_err());
        let ratio: f64 = tf / (tf + dt);
        for n in 0..200u32 {
            let t_ns = u64::from(n) * 1_000_000;
            let st = state(0.1, a_true * f64::from(n) * dt);
            raw.step(t_ns, &st);
            filtered.step(t_ns, &st);
            if n >= 1 {
                assert!((raw.accel - a_true).abs() < 1e-9, "{}", raw.accel);
                let expect = a_true * (1.0 - ratio.powi(n as i32));
                assert!(
                    (filtered.accel - expect).abs() < 1e-9 * a_true,
                    "n = {n}: {} against {expect}",
                    filtered.accel
                );
            }
        }
        // A velocity that jumps by one encoder step and back (noise) moves the raw estimate by
        // the whole step over Δt, the filtered one by Δt/(T_f + Δt) of it.
        let mut raw = AnticipatedDamping::new(law, 0.05).expect("valid");
        let mut filtered = raw.with_accel_filter(tf).expect("valid");
        for (n, v) in [(0u64, 0.0), (1, 0.77)] {
            raw.step(n * 1_000_000, &state(0.1, v));
            filtered.step(n * 1_000_000, &state(0.1, v));
        }
        assert!((raw.accel - 770.0).abs() < 1e-6);
        assert!((filtered.accel - 770.0 * dt / (tf + dt)).abs() < 1e-6);
    }
}
