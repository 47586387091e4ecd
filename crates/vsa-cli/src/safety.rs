//! The safety envelope checked on every reading of a hardware run (virtual or serial device).
//!
//! [`Envelope::check`] runs on each tick's measured states, before the controller sees them; a
//! state outside the envelope is an [`EnvelopeViolation`] (kind [`ErrorKind::Limit`], never
//! tolerated as a transient read error), so the tick loop ends the run at once and switches the
//! motors off, and the experiment finalizes its log and exits with code 1 naming the joint, the
//! quantity, the value and the limit.

use std::fmt;

use vsa_core::hal::{ErrorKind, Interval, JointLimits, JointState};

use crate::config::safety::{
    DEFAULT_MAX_DEFLECTION_RAD, DEFAULT_MAX_SHAFT_SPEED_RAD_PER_SEC, SafetyConfig, per_joint,
};

/// What left the envelope.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// The shaft angle `q` (rad).
    ShaftAngle,
    /// The shaft speed `|q̇|` (rad/s).
    ShaftSpeed,
    /// The spring deflection `|q − r|` (rad).
    Deflection,
}

impl Quantity {
    /// Name in messages.
    pub const fn name(self) -> &'static str {
        match self {
            Quantity::ShaftAngle => "shaft angle",
            Quantity::ShaftSpeed => "shaft speed",
            Quantity::Deflection => "deflection |q − r|",
        }
    }
    /// Unit.
    pub const fn unit(self) -> &'static str {
        match self {
            Quantity::ShaftSpeed => "rad/s",
            _ => "rad",
        }
    }
    /// The configuration key that sets the limit.
    pub const fn key(self) -> &'static str {
        match self {
            Quantity::ShaftAngle => "safety.shaft_min_rad / safety.shaft_max_rad",
            Quantity::ShaftSpeed => "safety.max_shaft_speed_rad_per_sec",
            Quantity::Deflection => "safety.max_deflection_rad",
        }
    }
}

/// A measured state outside the envelope.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub struct EnvelopeViolation {
    /// The joint (0-based).
    pub joint: usize,
    /// The cube's ID on a bus.
    pub id: Option<u8>,
    /// What left the envelope.
    pub quantity: Quantity,
    /// The measured value.
    pub value: f64,
    /// The limit it broke: `[min, max]` for the angle, `[−max, max]` otherwise.
    pub allowed: Interval,
}

impl fmt::Display for EnvelopeViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "joint {}", self.joint + 1)?;
        if let Some(id) = self.id {
            write!(f, " (cube {id})")?;
        }
        let u = self.quantity.unit();
        write!(
            f,
            " left the safety envelope: {} = {:.4} {u}",
            self.quantity.name(),
            self.value
        )?;
        match self.quantity {
            Quantity::ShaftAngle => write!(
                f,
                " is outside [{:.4}, {:.4}] {u}",
                self.allowed.min, self.allowed.max
            )?,
            _ => write!(f, " exceeds {:.4} {u}", self.allowed.max)?,
        }
        write!(f, " ({}); motors switched off", self.quantity.key())
    }
}

impl vsa_core::hal::Error for EnvelopeViolation {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Limit
    }
}

/// One joint's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointEnvelope {
    /// Shaft angle range (rad).
    pub shaft_rad: Interval,
    /// Largest `|q̇|` (rad/s).
    pub max_shaft_speed_rad_per_sec: f64,
    /// Largest `|q − r|` (rad).
    pub max_deflection_rad: f64,
}

/// The resolved envelope of a device's joints.
///
/// The shaft angle and the deflection are measured directly and are checked on every reading.
/// The shaft speed is a backward difference of two readings (the qbmove reports no velocity):
/// one reading disturbed by a stalled request makes one spike, so the speed must exceed its
/// limit in **two readings in a row** (one control period later) to stop the run; a speed that
/// is not finite stops it at once.
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    joints: Vec<JointEnvelope>,
    ids: Vec<u8>,
    /// Per joint: whether the previous reading's speed was over the limit.
    fast: Vec<bool>,
}

impl Envelope {
    /// The envelope of `config` (checked with [`SafetyConfig::validate`]) on joints with the
    /// device's `limits` (their motor range is the default shaft range), cubes `ids`.
    pub fn new(config: &SafetyConfig, limits: &[JointLimits], ids: &[u8]) -> Self {
        let joints: Vec<JointEnvelope> = limits
            .iter()
            .enumerate()
            .map(|(j, l)| JointEnvelope {
                shaft_rad: Interval::new(
                    per_joint(config.shaft_min_rad.as_deref(), j).unwrap_or(l.motor_rad.min),
                    per_joint(config.shaft_max_rad.as_deref(), j).unwrap_or(l.motor_rad.max),
                ),
                max_shaft_speed_rad_per_sec: per_joint(
                    config.max_shaft_speed_rad_per_sec.as_deref(),
                    j,
                )
                .unwrap_or(DEFAULT_MAX_SHAFT_SPEED_RAD_PER_SEC),
                max_deflection_rad: per_joint(config.max_deflection_rad.as_deref(), j)
                    .unwrap_or(DEFAULT_MAX_DEFLECTION_RAD),
            })
            .collect();
        let fast = vec![false; joints.len()];
        Self {
            joints,
            ids: ids.to_vec(),
            fast,
        }
    }

    /// The joints' limits.
    pub fn joints(&self) -> &[JointEnvelope] {
        &self.joints
    }

    /// Forget the readings so far (after a reset: a speed over the limit before it does not
    /// make the first reading after it a second one in a row).
    pub fn restart(&mut self) {
        self.fast.iter_mut().for_each(|f| *f = false);
    }

    /// Check measured `states` (one per joint); the first quantity out of its limit, if any
    /// (the speed over two readings in a row, see the [type docs](Envelope)). A non-finite
    /// reading counts as outside.
    pub fn check(&mut self, states: &[JointState]) -> Result<(), EnvelopeViolation> {
        for (j, (s, e)) in states.iter().zip(&self.joints).enumerate() {
            let was_fast = self.fast.get(j).copied().unwrap_or(false);
            let v = |quantity, value, allowed| EnvelopeViolation {
                joint: j,
                id: self.ids.get(j).copied(),
                quantity,
                value,
                allowed,
            };
            let q = s.shaft_rad;
            if !(q >= e.shaft_rad.min && q <= e.shaft_rad.max) {
                return Err(v(Quantity::ShaftAngle, q, e.shaft_rad));
            }
            let w = e.max_shaft_speed_rad_per_sec;
            let over = s.shaft_rad_per_sec.abs() > w;
            if let Some(f) = self.fast.get_mut(j) {
                *f = over;
            }
            if !s.shaft_rad_per_sec.is_finite() || (over && was_fast) {
                return Err(v(
                    Quantity::ShaftSpeed,
                    s.shaft_rad_per_sec,
                    Interval::new(-w, w),
                ));
            }
            let d = e.max_deflection_rad;
            if s.deflection_rad().is_nan() || s.deflection_rad().abs() > d {
                return Err(v(
                    Quantity::Deflection,
                    s.deflection_rad(),
                    Interval::new(-d, d),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits {
            motor_rad: Interval::new(-2.0, 2.0),
            equilibrium_rad: Interval::new(-2.0, 2.0),
            preset_rad: Interval::new(0.0, 0.5),
            stiffness_nm_per_rad: Interval::new(0.8, 7.7),
            stiffness_change_time_secs: 0.1,
        }
    }

    #[test]
    fn defaults_come_from_the_device_and_each_quantity_is_checked() {
        let mut env = Envelope::new(&SafetyConfig::default(), &[limits(), limits()], &[1, 2]);
        assert_eq!(env.joints()[1].shaft_rad, Interval::new(-2.0, 2.0));
        let ok = JointState::default();
        assert_eq!(env.check(&[ok, ok]), Ok(()));
        let fast = JointState {
            shaft_rad_per_sec: 70.0,
            ..ok
        };
        // One fast reading is a spike of the difference estimate; two in a row stop the run.
        assert_eq!(env.check(&[ok, fast]), Ok(()));
        assert_eq!(env.check(&[ok, ok]), Ok(()), "a spike alone");
        assert_eq!(env.check(&[ok, fast]), Ok(()));
        // A reset in between: the next fast reading is the first again.
        env.restart();
        assert_eq!(env.check(&[ok, fast]), Ok(()), "after a restart");
        let e = env.check(&[ok, fast]).expect_err("too fast");
        assert_eq!(
            (e.joint, e.id, e.quantity),
            (1, Some(2), Quantity::ShaftSpeed)
        );
        assert_eq!(
            e.to_string(),
            "joint 2 (cube 2) left the safety envelope: shaft speed = 70.0000 rad/s exceeds \
             62.8319 rad/s (safety.max_shaft_speed_rad_per_sec); motors switched off"
        );
        let far = JointState {
            shaft_rad: 2.5,
            motor_1_rad: 2.5,
            motor_2_rad: 2.5,
            ..ok
        };
        assert_eq!(
            env.check(&[far, ok]).expect_err("far").quantity,
            Quantity::ShaftAngle
        );
        let bent = JointState {
            shaft_rad: 1.9,
            ..ok
        };
        assert_eq!(
            env.check(&[bent, ok]).expect_err("bent").quantity,
            Quantity::Deflection
        );
        let nan = JointState {
            shaft_rad: f64::NAN,
            ..ok
        };
        assert!(env.check(&[nan, ok]).is_err());
        let inf = JointState {
            shaft_rad_per_sec: f64::INFINITY,
            ..ok
        };
        assert!(env.check(&[inf, ok]).is_err(), "a non-finite speed at once");
        use vsa_core::hal::Error as _;
        assert_eq!(e.kind(), ErrorKind::Limit);
    }

    #[test]
    fn configured_limits_override_the_defaults() {
        let c = SafetyConfig {
            shaft_max_rad: Some(vec![1.0]),
            max_deflection_rad: Some(vec![0.2]),
            ..SafetyConfig::default()
        };
        let env = Envelope::new(&c, &[limits()], &[]);
        assert_eq!(env.joints()[0].shaft_rad, Interval::new(-2.0, 1.0));
        assert_eq!(env.joints()[0].max_deflection_rad, 0.2);
    }
}
