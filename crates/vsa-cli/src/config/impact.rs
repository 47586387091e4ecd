//! The disturbance (the `[impact]` table): what hits the link, and when.
//!
//! The simulator and the virtual bus apply it (the virtual cube `at_secs` after its motors are
//! switched on, so a run sees it at `at_secs` of its own clock); a real cube cannot be hit by
//! software, so on a serial device it is not applied (the run measures from the first
//! departure from the settling band instead, see [`crate::experiments::damp`]).

use serde::{Deserialize, Serialize};
use vsa_core::disturbance::{DisturbanceKind, Impact};

/// The disturbance model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ImpactKind {
    /// An ideal impulse (impulse_nms).
    Impulse,
    /// A torque (torque_nm) held for a time (duration_secs).
    Pulse,
    /// Release from rest at a deflection (deflection_rad).
    Release,
    /// No disturbance.
    None,
}

/// The disturbance (the `[impact]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct ImpactConfig {
    /// Disturbance model.
    #[cfg_attr(
        feature = "cli",
        arg(long = "impact", id = "impact.kind", value_enum, value_name = "MODEL")
    )]
    pub kind: ImpactKind,
    /// When the disturbance happens (s from the start of the run).
    #[cfg_attr(
        feature = "cli",
        arg(long = "impact-at", id = "impact.at_secs", value_name = "SECS")
    )]
    pub at_secs: f64,
    /// Impulse of `--impact impulse` (N m s).
    #[cfg_attr(
        feature = "cli",
        arg(long = "impulse", id = "impact.impulse_nms", value_name = "NMS")
    )]
    pub impulse_nms: f64,
    /// Torque of `--impact pulse` (N m).
    #[cfg_attr(
        feature = "cli",
        arg(long = "torque", id = "impact.torque_nm", value_name = "NM")
    )]
    pub torque_nm: f64,
    /// Length of `--impact pulse` (s).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "pulse-duration",
            id = "impact.duration_secs",
            value_name = "SECS"
        )
    )]
    pub duration_secs: f64,
    /// Deflection of `--impact release` (rad).
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "release-deflection",
            id = "impact.deflection_rad",
            value_name = "RAD"
        )
    )]
    pub deflection_rad: f64,
}

impl Default for ImpactConfig {
    fn default() -> Self {
        Self {
            kind: ImpactKind::Impulse,
            at_secs: 0.2,
            impulse_nms: 0.0683,
            torque_nm: 1.0,
            duration_secs: 0.0683,
            deflection_rad: 1.59,
        }
    }
}

impl ImpactConfig {
    /// The core's impact on joint `joint` (0-based).
    pub fn impact(&self, joint: usize) -> Impact {
        let kind = match self.kind {
            ImpactKind::Impulse => DisturbanceKind::Impulse {
                impulse_nms: self.impulse_nms,
            },
            ImpactKind::Pulse => DisturbanceKind::Pulse {
                torque_nm: self.torque_nm,
                duration_secs: self.duration_secs,
            },
            ImpactKind::Release => DisturbanceKind::Release {
                deflection_rad: self.deflection_rad,
            },
            ImpactKind::None => DisturbanceKind::None,
        };
        Impact {
            at_secs: self.at_secs,
            joint,
            kind,
        }
    }

    /// Whether both are the same disturbance, numbers compared by value: only the values the
    /// kind uses count (an impulse's `torque_nm` does not).
    pub fn approx_eq(&self, o: &Self) -> bool {
        use super::approx_eq as eq;
        if self.kind != o.kind {
            return false;
        }
        match self.kind {
            ImpactKind::None => true,
            ImpactKind::Impulse => {
                eq(self.at_secs, o.at_secs) && eq(self.impulse_nms, o.impulse_nms)
            }
            ImpactKind::Pulse => {
                eq(self.at_secs, o.at_secs)
                    && eq(self.torque_nm, o.torque_nm)
                    && eq(self.duration_secs, o.duration_secs)
            }
            ImpactKind::Release => {
                eq(self.at_secs, o.at_secs) && eq(self.deflection_rad, o.deflection_rad)
            }
        }
    }
}
