//! A PID baseline on the motor equilibrium at constant stiffness (D3.2.2 §2.4.2 compares the
//! damping law against "PID control based on error position of the link for a constant stiffness
//! reference (half of the range of the qbmove)", experimentally tuned).
//!
//! `e = q − q̂`, `r = q̂ − (K_p e + K_i ∫e dt + K_d q̇)`, the stiffness held at its mid-range value.
//!
//! # Tuning
//! [`PidGains::triple_pole`] places the three closed-loop poles of the linearized joint
//! (`I q̈ = −k(q − r) − b q̇`, instant motors) at `−ω_c`:
//! `I s³ + (b + k K_d) s² + k(1 + K_p) s + k K_i = I (s + ω_c)³`, i.e.
//! `K_p = 3Iω_c²/k − 1`, `K_d = (3Iω_c − b)/k`, `K_i = Iω_c³/k`. The experiment's default is
//! `ω_c = √(k_max/I)`: the closed loop is as fast as the stiffest open-loop joint, critically
//! damped. The integrator stops integrating while the equilibrium command is clamped
//! (conditional anti-windup).

use crate::control::JointController;
use crate::error::{ConfigError, finite, positive};
use crate::hal::{Interval, JointCommand, JointState};

/// PID gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains {
    /// Proportional gain (rad of equilibrium per rad of error).
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki_per_sec: f64,
    /// Derivative gain (s).
    pub kd_secs: f64,
}

impl PidGains {
    /// Triple pole at `−ω_c` for the joint `(I, b)` at stiffness `k` (see the [module docs](self)).
    /// Errors if `ω_c < √(k/(3I))` (that would need `K_p < 0`).
    pub fn triple_pole(
        inertia_kg_m2: f64,
        damping_nm_s_per_rad: f64,
        stiffness_nm_per_rad: f64,
        omega_c_rad_per_sec: f64,
    ) -> Result<Self, ConfigError> {
        let (i, k, w) = (inertia_kg_m2, stiffness_nm_per_rad, omega_c_rad_per_sec);
        positive("inertia_kg_m2", i)?;
        positive("stiffness_nm_per_rad", k)?;
        positive("pid_omega_rad_per_sec", w)?;
        let w_min = crate::math::sqrt(k / (3.0 * i));
        if w < w_min {
            return Err(ConfigError::new(
                "pid_omega_rad_per_sec",
                w,
                crate::error::Allowed::AtLeast {
                    min: w_min,
                    reason: "√(k/3I): a slower triple pole needs K_p < 0",
                },
            ));
        }
        Ok(Self {
            kp: 3.0 * i * w * w / k - 1.0,
            ki_per_sec: i * w * w * w / k,
            kd_secs: (3.0 * i * w - damping_nm_s_per_rad) / k,
        })
    }
}

/// PID on the motor equilibrium at constant stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pid {
    /// Gains.
    pub gains: PidGains,
    /// The link position to hold `q̂` (rad).
    pub target_rad: f64,
    /// The constant stiffness (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// Where the equilibrium command may go (rad).
    pub equilibrium_limits: Interval,
    integral: f64,
    prev_t: Option<f64>,
}

impl Pid {
    /// A checked PID.
    pub fn new(
        gains: PidGains,
        target_rad: f64,
        stiffness_nm_per_rad: f64,
        equilibrium_limits: Interval,
    ) -> Result<Self, ConfigError> {
        finite("pid_kp", gains.kp)?;
        finite("pid_ki_per_sec", gains.ki_per_sec)?;
        finite("pid_kd_secs", gains.kd_secs)?;
        finite("target_rad", target_rad)?;
        positive("stiffness_nm_per_rad", stiffness_nm_per_rad)?;
        Ok(Self {
            gains,
            target_rad,
            stiffness_nm_per_rad,
            equilibrium_limits,
            integral: 0.0,
            prev_t: None,
        })
    }
}

impl JointController for Pid {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        let t_secs = t_ns as f64 * 1e-9;
        let e = state.shaft_rad - self.target_rad;
        let dt = self.prev_t.map_or(0.0, |t0| (t_secs - t0).max(0.0));
        self.prev_t = Some(t_secs);
        let g = self.gains;
        let trial_integral = self.integral + e * dt;
        let u = g.kp * e + g.ki_per_sec * trial_integral + g.kd_secs * state.shaft_rad_per_sec;
        let raw = self.target_rad - u;
        let r = self.equilibrium_limits.clamp(raw);
        if r == raw {
            self.integral = trial_integral;
        }
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: r,
            stiffness_nm_per_rad: self.stiffness_nm_per_rad,
        }
    }
    fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_t = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triple_pole_gains_give_the_characteristic_polynomial() {
        let (i, b, k, w) = (0.00326, 0.01, 0.65, 17.5);
        let g = PidGains::triple_pole(i, b, k, w).expect("valid");
        assert!(((b + k * g.kd_secs) - 3.0 * i * w).abs() < 1e-12);
        assert!((k * (1.0 + g.kp) - 3.0 * i * w * w).abs() < 1e-12);
        assert!((k * g.ki_per_sec - i * w * w * w).abs() < 1e-12);
        assert!(PidGains::triple_pole(i, b, k, 1.0).is_err());
    }
}
