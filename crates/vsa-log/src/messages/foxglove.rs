//! The well-known Foxglove types we write: [`JointStates`] and [`Log`].
//!
//! Their `JSON_SCHEMA` is the official file from foxglove/foxglove-sdk, kept unmodified in
//! `schemas/foxglove/` (MIT; the source commit is in `schemas/foxglove/SOURCE.md`), so Foxglove
//! shows these topics with no set-up and every message can be validated against the real thing.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::message::{Message, Timestamp, absent};

/// A `foxglove.JointStates` message: the state of a set of joints at one time.
///
/// The current Foxglove schema is `{timestamp, joints: [{name, position, velocity,
/// acceleration, effort}]}`: an array of per-joint objects, not ROS's parallel arrays.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointStates {
    /// When the joint states were sampled.
    pub timestamp: Timestamp,
    /// One entry per joint.
    pub joints: Vec<JointState>,
}

impl Message for JointStates {
    const SCHEMA_NAME: &'static str = "foxglove.JointStates";
    /// 1: the official schema at the commit recorded in `schemas/foxglove/SOURCE.md`.
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/foxglove/JointStates.json");
}

/// One joint of a [`JointStates`] (`foxglove.JointState`). SI units: rad, rad/s, rad/s², N m
/// for revolute joints (the qbmove's motors report their current, in A, as effort).
///
/// Every value is optional and left out of the message when `None` **or not finite**: the
/// schema says `number`, JSON has no NaN, and Foxglove's "NaN when not available" is what an
/// absent field means in JSON.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Joint name (`shaft`, `motor_1`, `motor_2`, …, qbrobotics' names).
    pub name: Cow<'static, str>,
    /// Position in rad.
    #[serde(default, skip_serializing_if = "absent")]
    pub position: Option<f64>,
    /// Velocity in rad/s.
    #[serde(default, skip_serializing_if = "absent")]
    pub velocity: Option<f64>,
    /// Acceleration in rad/s².
    #[serde(default, skip_serializing_if = "absent")]
    pub acceleration: Option<f64>,
    /// Effort: torque in N m (a motor current in A where that is what is measured).
    #[serde(default, skip_serializing_if = "absent")]
    pub effort: Option<f64>,
}

impl JointState {
    /// A joint with a name and no values yet; add them with [`position`](Self::position),
    /// [`velocity`](Self::velocity), [`effort`](Self::effort).
    pub fn named(name: impl Into<Cow<'static, str>>) -> Self {
        Self {
            name: name.into(),
            ..Self::default()
        }
    }

    /// With a position (rad); a non-finite value is left out of the message.
    pub fn position(mut self, rad: f64) -> Self {
        self.position = Some(rad);
        self
    }

    /// With a velocity (rad/s); a non-finite value is left out of the message.
    pub fn velocity(mut self, rad_per_sec: f64) -> Self {
        self.velocity = Some(rad_per_sec);
        self
    }

    /// With an acceleration (rad/s²); a non-finite value is left out of the message.
    pub fn acceleration(mut self, rad_per_sec2: f64) -> Self {
        self.acceleration = Some(rad_per_sec2);
        self
    }

    /// With an effort (N m, or A for a motor current); a non-finite value is left out.
    pub fn effort(mut self, effort: f64) -> Self {
        self.effort = Some(effort);
        self
    }
}

/// Severity of a [`Log`] (`foxglove.LogLevel`), written as its integer value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum LogLevel {
    /// 0.
    #[default]
    Unknown = 0,
    /// 1.
    Debug = 1,
    /// 2.
    Info = 2,
    /// 3.
    Warning = 3,
    /// 4.
    Error = 4,
    /// 5.
    Fatal = 5,
}

impl Serialize for LogLevel {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u8(*self as u8)
    }
}

impl<'de> Deserialize<'de> for LogLevel {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(match u8::deserialize(deserializer)? {
            1 => Self::Debug,
            2 => Self::Info,
            3 => Self::Warning,
            4 => Self::Error,
            5 => Self::Fatal,
            _ => Self::Unknown,
        })
    }
}

/// A `foxglove.Log` message: one log line. (The schema's newer optional `message_id` and
/// `lineage` are not written; reading ignores them.)
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Log {
    /// When it was logged.
    pub timestamp: Timestamp,
    /// Severity.
    pub level: LogLevel,
    /// The text.
    pub message: String,
    /// Process or node name (e.g. `vsa damp`).
    pub name: String,
    /// Source file.
    pub file: String,
    /// Line in `file`.
    pub line: u32,
}

impl Message for Log {
    const SCHEMA_NAME: &'static str = "foxglove.Log";
    /// 1: the official schema at the commit recorded in `schemas/foxglove/SOURCE.md`.
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/foxglove/Log.json");
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use serde_json::json;

    #[test]
    fn missing_and_non_finite_values_are_left_out() {
        let j = JointState::named("motor_1")
            .position(0.25)
            .velocity(f64::NAN)
            .effort(f64::INFINITY);
        assert_eq!(
            serde_json::to_value(&j).unwrap(),
            json!({"name": "motor_1", "position": 0.25})
        );
        let back: JointState = serde_json::from_str(r#"{"name":"x","velocity":null}"#).unwrap();
        assert_eq!(back, JointState::named("x"));
    }

    #[test]
    fn log_levels_are_integers() {
        let log = Log {
            level: LogLevel::Warning,
            ..Log::default()
        };
        let v = serde_json::to_value(&log).unwrap();
        assert_eq!(v["level"], 3);
        assert_eq!(serde_json::from_value::<Log>(v).unwrap(), log);
    }
}
