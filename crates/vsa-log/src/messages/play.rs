//! `vsa.PlaySummary`: what `vsa play` played and how the run ended.

use serde::{Deserialize, Serialize};

use crate::message::{Message, Timestamp, absent};

/// `vsa.PlaySummary`: a motor program played on a device (`vsa play`), once at the end of the
/// run: the program, the playback, how closely the joints followed the commanded equilibrium,
/// and how the run ended.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PlaySummary {
    /// The last tick.
    pub timestamp: Timestamp,
    /// The program's file.
    pub program: String,
    /// `motors` (both motor angles per joint) or `equilibrium_preset`.
    pub mode: String,
    /// Joints (cubes) played.
    pub joints: u32,
    /// The program's rows.
    pub rows: u64,
    /// The program's length (s): its last row's time.
    pub duration_secs: f64,
    /// The playback's rate (Hz).
    pub rate_hz: f64,
    /// The device kind: `sim`, `virtual` or `serial`.
    pub device: String,
    /// Ticks observed.
    pub ticks: u64,
    /// Ticks whose read failed (no sample, no command).
    pub missed_ticks: u64,
    /// Ticks that ended after the next one was due.
    pub overruns: u64,
    /// Largest `|q − r|` over the run and the joints: the link against the commanded
    /// equilibrium (rad); absent with no commanded tick.
    #[serde(default, skip_serializing_if = "absent")]
    pub max_deflection_rad: Option<f64>,
    /// Every tick ran.
    pub completed: bool,
    /// `completed`, `interrupted`, or `failed at T s: <reason>`.
    pub stop: String,
}

impl Message for PlaySummary {
    const SCHEMA_NAME: &'static str = "vsa.PlaySummary";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = include_str!("../../schemas/vsa/PlaySummary.json");
}
