//! External disturbances to inject into a plant: the "impact" of the damping experiments.
//!
//! D3.2.2 §2.4.1 says only "an impulsive external torque of 1 N m after 0.2 s". A 1 ms pulse of
//! 1 N m never leaves the 0.05 rad settling band, so the paper's impact must have been larger;
//! three models are offered:
//! - [`DisturbanceKind::Impulse`]: an ideal impulse `J` (N m s), a jump `Δq̇ = J/I` (for an arm,
//!   `Δq̇ = M⁻¹ e_j J`). The default `J = 0.0683` N m s (≈ 1 N m for 68 ms) gives settling times
//!   of about 2.24 / 2.07 / 0.90 s for k_min / k_max / switching against the paper's
//!   2.06 / 2.18 / 0.93 s.
//! - [`DisturbanceKind::Release`]: the link released from rest at deflection `q0` (rad). With
//!   `q0 = 1.59` rad: about 2.08 / 2.19 / 0.90 s, and the only model found that also reproduces
//!   the paper's *order* (k_min settling before k_max): after any impulse k_max settles first,
//!   because the impulse response's amplitude scales as `1/ω`.
//! - [`DisturbanceKind::Pulse`]: a torque `τ` held for a duration (a finite-width impact).

use crate::error::{ConfigError, finite, non_negative, positive};

/// Relative slack within which a sub-interval counts as one full step of
/// [`Impact::for_each_substep`] (rounding of times in seconds, ~1e-16, is far below it; any
/// physical time scale far above it).
pub const STEP_SLACK: f64 = 1e-9;

/// What kind of disturbance, and its magnitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DisturbanceKind {
    /// No disturbance.
    None,
    /// An ideal impulse (N m s): an instantaneous change of momentum.
    Impulse {
        /// `J` (N m s).
        impulse_nms: f64,
    },
    /// A constant torque over an interval.
    Pulse {
        /// Torque (N m).
        torque_nm: f64,
        /// Duration (s).
        duration_secs: f64,
    },
    /// The joint's deflection set to `deflection_rad` with every velocity zero.
    Release {
        /// Deflection `q − r` at release (rad).
        deflection_rad: f64,
    },
}

/// A disturbance on one joint at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    /// When it starts (s).
    pub at_secs: f64,
    /// Which joint (0-based).
    pub joint: usize,
    /// What it is.
    pub kind: DisturbanceKind,
}

impl Impact {
    /// No disturbance at all.
    pub const NONE: Self = Self {
        at_secs: 0.0,
        joint: 0,
        kind: DisturbanceKind::None,
    };

    /// The default of the damping experiment: `J = 0.0683` N m s at 0.2 s on joint 0.
    pub const PAPER_IMPULSE: Self = Self {
        at_secs: 0.2,
        joint: 0,
        kind: DisturbanceKind::Impulse {
            impulse_nms: 0.0683,
        },
    };

    /// The release model of the damping experiment: `q0 = 1.59` rad at 0.2 s on joint 0.
    pub const PAPER_RELEASE: Self = Self {
        at_secs: 0.2,
        joint: 0,
        kind: DisturbanceKind::Release {
            deflection_rad: 1.59,
        },
    };

    /// Check the fields (`at_secs ≥ 0`, finite magnitudes, pulse duration `> 0`, joint index
    /// below `joints`).
    pub fn validate(&self, joints: usize) -> Result<(), ConfigError> {
        non_negative("impact_at_secs", self.at_secs)?;
        if self.joint >= joints {
            return Err(ConfigError::new(
                "impact_joint",
                self.joint as f64,
                crate::error::Allowed::Range {
                    min: 0.0,
                    max: joints.saturating_sub(1) as f64,
                },
            ));
        }
        match self.kind {
            DisturbanceKind::None => {}
            DisturbanceKind::Impulse { impulse_nms } => {
                finite("impulse_nms", impulse_nms)?;
            }
            DisturbanceKind::Pulse {
                torque_nm,
                duration_secs,
            } => {
                finite("torque_nm", torque_nm)?;
                positive("duration_secs", duration_secs)?;
            }
            DisturbanceKind::Release { deflection_rad } => {
                finite("deflection_rad", deflection_rad)?;
            }
        }
        Ok(())
    }

    /// Cover `[t_start, t_end)` with sub-steps of at most `max_step_secs`, split where the impact
    /// starts or ends: calls `substep(t0, t1, h, jump)` for each, `h` the step to integrate and
    /// `jump` telling whether the impact's instantaneous part (impulse, release) falls at `t0`.
    /// The plant integrates through this, so a joint and an arm see an impact identically.
    ///
    /// Times in seconds carry rounding: an interval of one control period computed as
    /// `t_end − t_start` is `max_step_secs` give or take an ulp. Within a relative
    /// [`STEP_SLACK`] of `max_step_secs`, an interval is one full step with `h = max_step_secs`
    /// exactly: no sliver sub-step of 1e-19 s, and the same `h` every period (so a cached step
    /// map is reused). The time still lands exactly on `t1`.
    pub fn for_each_substep(
        &self,
        t_start: f64,
        t_end: f64,
        max_step_secs: f64,
        mut substep: impl FnMut(f64, f64, f64, bool),
    ) {
        let full = max_step_secs * (1.0 + STEP_SLACK);
        let mut t0 = t_start;
        while t0 < t_end {
            let t1 = if t_end - t0 <= full {
                t_end
            } else {
                t0 + max_step_secs
            };
            let t1 = self.next_breakpoint(t0, t1);
            let h = t1 - t0;
            let h = if (h - max_step_secs).abs() <= STEP_SLACK * max_step_secs {
                max_step_secs
            } else {
                h
            };
            substep(t0, t1, h, self.jumps_in(t0, t1));
            t0 = t1;
        }
    }

    /// The first instant in `(t0, t1)` at which a step must be split (the impact's start, a
    /// pulse's end), or `t1`.
    pub fn next_breakpoint(&self, t0: f64, t1: f64) -> f64 {
        let mut next = t1;
        let mut consider = |b: f64| {
            if b > t0 && b < next {
                next = b;
            }
        };
        match self.kind {
            DisturbanceKind::None => {}
            DisturbanceKind::Pulse { duration_secs, .. } => {
                consider(self.at_secs);
                consider(self.at_secs + duration_secs);
            }
            _ => consider(self.at_secs),
        }
        next
    }

    /// The external torque on `joint` over a sub-interval that starts at `t0` (constant over it,
    /// since sub-intervals are split at [`next_breakpoint`](Self::next_breakpoint)).
    pub fn torque_nm(&self, joint: usize, t0: f64) -> f64 {
        match self.kind {
            DisturbanceKind::Pulse {
                torque_nm,
                duration_secs,
            } if joint == self.joint && t0 >= self.at_secs && t0 < self.at_secs + duration_secs => {
                torque_nm
            }
            _ => 0.0,
        }
    }

    /// Whether the instantaneous part (impulse, release) falls at the start of the sub-interval
    /// `[t0, t1)`.
    pub fn jumps_in(&self, t0: f64, t1: f64) -> bool {
        matches!(
            self.kind,
            DisturbanceKind::Impulse { .. } | DisturbanceKind::Release { .. }
        ) && self.at_secs >= t0
            && self.at_secs < t1
    }
}
