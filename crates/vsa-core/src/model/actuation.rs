//! How fast the motors follow their commands: the equilibrium `r` and the stiffness input `u`
//! (the preset `d` of a qbmove, or `k` of an ideal VSA) each move through an [`Actuation`].
//!
//! Real stiffness actuation takes time: the qbmove needs about 0.1 s from minimum to maximum
//! stiffness (D3.2.2 §2.4.2). The models, each per coordinate:
//! - **instant**: the value jumps to the command (the ideal VSA of D3.2.2 §2.4.1);
//! - **rate limit**: the value ramps towards the command at most at `rate` per second;
//! - **servo**: the critically damped closed-loop motor of Braun et al. eq. (25),
//!   `ÿ + 2κ ẏ + κ² y = κ² y_d`;
//! - **servo + rate limit**: the servo tracks a rate-limited ramp of the command.
//!
//! The servo ignores the spring's reaction torque: this is Braun et al.'s high-gain/high-gear
//! assumption (C.2/C.3 after eq. (14)). Under it the actuator does not depend on the link, so over
//! a step with a held command its trajectory has a closed form, evaluated here exactly at the
//! three instants RK4 samples (start, middle, end): actuation adds no integration error and no
//! step-size limit.
//!
//! For the qbmove the dynamics act on `(r, d)`; for linear servos this equals acting on the two
//! motors `m1 = r + d`, `m2 = r − d`.

use crate::error::{ConfigError, positive};

/// The step response of the critically damped servo reaches 95 % of a step at `κ·t = 4.744`
/// (root of `(1 + x) e^{−x} = 0.05`); [`Actuation::servo_from_transition`] uses it to turn a
/// min-to-max time into `κ`.
pub const SERVO_95_PERCENT_KAPPA_T: f64 = 4.743_864_518_520_948;

/// An actuation model for one coordinate. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Actuation {
    /// Servo bandwidth `κ` (1/s) of Braun et al. eq. (25); `None` for no servo lag.
    pub kappa_per_sec: Option<f64>,
    /// Largest rate of the (reference) value (units of the coordinate per second); `None` for
    /// unlimited.
    pub rate_per_sec: Option<f64>,
}

impl Actuation {
    /// The ideal, instantaneous actuator.
    pub const INSTANT: Self = Self {
        kappa_per_sec: None,
        rate_per_sec: None,
    };

    /// A checked actuation model (each given value finite and `> 0`).
    pub fn new(kappa_per_sec: Option<f64>, rate_per_sec: Option<f64>) -> Result<Self, ConfigError> {
        if let Some(k) = kappa_per_sec {
            positive("kappa_per_sec", k)?;
        }
        if let Some(r) = rate_per_sec {
            positive("rate_per_sec", r)?;
        }
        Ok(Self {
            kappa_per_sec,
            rate_per_sec,
        })
    }

    /// A pure rate limit that crosses `range_width` in `transition_secs`.
    pub fn rate_from_transition(
        transition_secs: f64,
        range_width: f64,
    ) -> Result<Self, ConfigError> {
        positive("stiffness_change_time_secs", transition_secs)?;
        Self::new(None, Some(range_width / transition_secs))
    }

    /// A critically damped servo whose step response reaches 95 % in `transition_secs`:
    /// `κ = 4.744 / transition_secs`.
    pub fn servo_from_transition(transition_secs: f64) -> Result<Self, ConfigError> {
        positive("stiffness_change_time_secs", transition_secs)?;
        Self::new(Some(SERVO_95_PERCENT_KAPPA_T / transition_secs), None)
    }

    /// Whether the value always equals the command.
    pub fn is_instant(&self) -> bool {
        self.kappa_per_sec.is_none() && self.rate_per_sec.is_none()
    }

    /// Time to cross `range_width` from rest (to 95 % for a servo; the two add when combined).
    pub fn transition_secs(&self, range_width: f64) -> f64 {
        let ramp = self.rate_per_sec.map_or(0.0, |r| range_width / r);
        let servo = self
            .kappa_per_sec
            .map_or(0.0, |k| SERVO_95_PERCENT_KAPPA_T / k);
        ramp + servo
    }
}

/// The state of one actuated coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorState {
    /// The rate-limited reference the servo tracks (equals `value` without a servo).
    pub reference: f64,
    /// The coordinate's value.
    pub value: f64,
    /// Its rate (per second).
    pub rate: f64,
}

impl ActuatorState {
    /// At rest at `value`.
    pub const fn at_rest(value: f64) -> Self {
        Self {
            reference: value,
            value,
            rate: 0.0,
        }
    }

    /// Advance by `h_secs` under the held `command`; returns the value at the start, middle and
    /// end of the step (the instants RK4 samples) and leaves `self` at the end of the step.
    ///
    /// The rate-limited reference moves linearly over the step, at
    /// `clamp((command − reference)/h, ±rate)`, so it lands on the command exactly when it can.
    /// The servo's response to that ramp is the closed form of `ÿ + 2κẏ + κ²y = κ²(r₀ + v t)`:
    /// `y(t) = r₀ + v t − 2v/κ + (A + B t) e^{−κt}` with `A = y₀ − r₀ + 2v/κ`,
    /// `B = ẏ₀ − v + κA`.
    #[inline]
    pub fn advance(&mut self, act: &Actuation, command: f64, h_secs: f64) -> [f64; 3] {
        if act.kappa_per_sec.is_none() && act.rate_per_sec.is_none() {
            // Instant: the value is the command over the whole step.
            *self = Self::at_rest(command);
            return [command; 3];
        }
        // The reference over the step: r(t) = r0 + v t, landing on the command when the rate
        // limit allows it (without a limit it jumps to the command at the start of the step).
        let (r0, v, r_end) = match act.rate_per_sec {
            None => (command, 0.0, command),
            Some(rate) => {
                let r0 = self.reference;
                let gap = command - r0;
                if gap.abs() <= rate * h_secs {
                    (r0, gap / h_secs, command)
                } else {
                    let v = if gap > 0.0 { rate } else { -rate };
                    (r0, v, r0 + v * h_secs)
                }
            }
        };
        match act.kappa_per_sec {
            None => {
                let start = r0;
                let mid = r0 + 0.5 * v * h_secs;
                *self = Self {
                    reference: r_end,
                    value: r_end,
                    rate: v,
                };
                [start, mid, r_end]
            }
            Some(kappa) => {
                let a = self.value - r0 + 2.0 * v / kappa;
                let b = self.rate - v + kappa * a;
                let e_half = libm::exp(-0.5 * kappa * h_secs);
                let e_full = e_half * e_half;
                let at = |t: f64, e: f64| {
                    (
                        r0 + v * t - 2.0 * v / kappa + (a + b * t) * e,
                        v + (b - kappa * (a + b * t)) * e,
                    )
                };
                let (mid, _) = at(0.5 * h_secs, e_half);
                let (end, end_rate) = at(h_secs, e_full);
                let start = self.value;
                *self = Self {
                    reference: r_end,
                    value: end,
                    rate: end_rate,
                };
                [start, mid, end]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instant_follows_the_command() {
        let mut s = ActuatorState::at_rest(0.3);
        assert_eq!(s.advance(&Actuation::INSTANT, 1.0, 1e-3), [1.0, 1.0, 1.0]);
        assert_eq!(s.value, 1.0);
    }

    #[test]
    fn rate_limit_ramps_and_lands_exactly() {
        let act = Actuation::rate_from_transition(0.1, 0.7).expect("valid");
        let mut s = ActuatorState::at_rest(0.3);
        let mut steps = 0;
        while s.value != 1.0 {
            s.advance(&act, 1.0, 1e-3);
            steps += 1;
            assert!(steps < 1000);
        }
        assert_eq!(steps, 100);
    }

    #[test]
    fn servo_closed_form_matches_eq_25_integrated_finely() {
        // Integrate ÿ + 2κẏ + κ²y = κ² y_d with tiny explicit steps and compare.
        let kappa = 47.0;
        let act = Actuation::new(Some(kappa), Some(5.0)).expect("valid");
        let mut s = ActuatorState::at_rest(0.0);
        let (mut y, mut yd, mut r) = (0.0_f64, 0.0_f64, 0.0_f64);
        let h = 1e-3;
        let n = 1000;
        for _ in 0..200 {
            let v = ((1.0 - r) / h).clamp(-5.0, 5.0);
            for _ in 0..n {
                let dt = h / n as f64;
                let ydd = kappa * kappa * (r - y) - 2.0 * kappa * yd;
                y += dt * yd + 0.5 * dt * dt * ydd;
                yd += dt * ydd;
                r += v * dt;
            }
            s.advance(&act, 1.0, h);
            assert!((s.value - y).abs() < 2e-5, "{} vs {y}", s.value);
        }
    }

    #[test]
    fn servo_from_transition_reaches_95_percent_on_time() {
        let act = Actuation::servo_from_transition(0.1).expect("valid");
        let mut s = ActuatorState::at_rest(0.0);
        for _ in 0..100 {
            s.advance(&act, 1.0, 1e-3);
        }
        assert!((s.value - 0.95).abs() < 1e-9, "{}", s.value);
        assert!((act.transition_secs(1.0) - 0.1).abs() < 1e-12);
    }
}
