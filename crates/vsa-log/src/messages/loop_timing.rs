//! `vsa.LoopTiming`: how long one tick of the control loop took.

use serde::{Deserialize, Serialize};

use crate::message::{Message, Timestamp, absent};

/// `vsa.LoopTiming`: one tick of the control loop as the device's clock measured it: the
/// period since the previous tick's start, how late the tick started against its deadline
/// `start + k·T`, the time spent reading the joints, in the controller and commanding, and
/// whether it overran (ended after the next tick was due). On the simulator the clock is
/// simulated time: the period is the control period and every part takes 0 s.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopTiming {
    /// The tick's scheduled time `k·T`.
    pub timestamp: Timestamp,
    /// The tick's index `k` (from 0).
    pub tick: u64,
    /// Time from the previous tick's start to this one's (s); absent on the first tick.
    #[serde(default, skip_serializing_if = "absent")]
    pub period_secs: Option<f64>,
    /// How late the tick started against its deadline `start + k·T` (s, ≥ 0).
    pub late_secs: f64,
    /// Reading every joint (s).
    pub read_secs: f64,
    /// The controller's step (s); 0 on a tick that commanded nothing (the last one).
    pub control_secs: f64,
    /// Commanding every joint (s); 0 on a tick that commanded nothing.
    pub write_secs: f64,
    /// Whether read, control and write ended after the next tick was due.
    pub overrun: bool,
}

impl Message for LoopTiming {
    const SCHEMA_NAME: &'static str = "vsa.LoopTiming";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/LoopTiming.json");
}
