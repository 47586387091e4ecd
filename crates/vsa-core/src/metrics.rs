//! Streaming measures of a response, updated sample by sample with no storage.
//!
//! D3.2.2 §2.4.1 defines the settling time as "the time, from the impact instant, to reach an
//! error position that remains in a neighbourhood of the origin of radius 0.05 rad".
//! [`SettlingMeter`] measures exactly that: the last instant the error is outside the band,
//! located between samples by linear interpolation, minus the impact time.
//!
//! [`ResponseMeters`] bundles the measures of one joint's response to an impact (settling, peak
//! error, peak deflection, stiffness switches) as an [`Observer`] of the tick loop
//! ([`crate::run`]); the CLI's damping experiment and [`crate::closed_loop`] both use it, so the
//! metering exists once.

use core::convert::Infallible;

use crate::hal::{JointCommand, JointState};
use crate::run::{Observer, Tick};

/// Settling time into a band `|e| ≤ band` that is never left again, measured from `from_secs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettlingMeter {
    band: f64,
    from_secs: f64,
    prev: Option<(f64, f64)>,
    /// The last instant at which `|e|` was seen crossing into the band (or `None` if it is
    /// outside now).
    entered_at: Option<f64>,
    outside_now: bool,
}

impl SettlingMeter {
    /// A meter for band `band_rad`, counting from `from_secs` (the impact).
    pub const fn new(band_rad: f64, from_secs: f64) -> Self {
        Self {
            band: band_rad,
            from_secs,
            prev: None,
            entered_at: None,
            outside_now: false,
        }
    }

    /// Feed the error `e` at time `t_secs` (samples before `from_secs` are ignored).
    #[inline]
    pub fn update(&mut self, t_secs: f64, error: f64) {
        if t_secs < self.from_secs {
            return;
        }
        let a = error.abs();
        // NaN counts as outside.
        let outside = a.is_nan() || a > self.band;
        if outside {
            self.outside_now = true;
            self.entered_at = None;
        } else if self.outside_now || self.entered_at.is_none() {
            // Entered the band between the previous sample and this one (or was in it from the
            // first sample): interpolate the crossing of |e| = band.
            let t_in = match self.prev {
                Some((t0, a0)) if self.outside_now && a0 > a => {
                    t0 + (t_secs - t0) * (a0 - self.band) / (a0 - a)
                }
                Some((t0, _)) if self.outside_now => t0,
                _ => self.from_secs,
            };
            self.entered_at = Some(t_in);
            self.outside_now = false;
        }
        self.prev = Some((t_secs, a));
    }

    /// The settling time (s from `from_secs`), or `None` while the error is outside the band (the
    /// response has not settled within the samples seen).
    pub fn settling_time_secs(&self) -> Option<f64> {
        self.entered_at.map(|t| (t - self.from_secs).max(0.0))
    }
}

/// The largest `|e|` seen from `from_secs` on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeakMeter {
    from_secs: f64,
    peak: f64,
}

impl PeakMeter {
    /// A meter counting from `from_secs`.
    pub const fn new(from_secs: f64) -> Self {
        Self {
            from_secs,
            peak: 0.0,
        }
    }
    /// Feed `e` at `t_secs`.
    #[inline]
    pub fn update(&mut self, t_secs: f64, error: f64) {
        if t_secs >= self.from_secs && error.abs() > self.peak {
            self.peak = error.abs();
        }
    }
    /// The peak `|e|` so far.
    pub const fn peak(&self) -> f64 {
        self.peak
    }
}

/// Counts changes of a commanded value (the stiffness switches of a bang-bang law).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SwitchCounter {
    last: Option<f64>,
    count: u32,
}

impl SwitchCounter {
    /// Feed the commanded value; returns whether it changed.
    #[inline]
    pub fn update(&mut self, value: f64) -> bool {
        let changed = matches!(self.last, Some(v) if v != value);
        if changed {
            self.count += 1;
        }
        self.last = Some(value);
        changed
    }
    /// How many changes so far.
    pub const fn count(&self) -> u32 {
        self.count
    }
}

/// The measures of one joint's response to an impact, fed from the tick loop (as an
/// [`Observer`]) or sample by sample ([`Self::update`]).
///
/// With `e = q − q̂` (the link's error from the target) and `t` the sample's time in seconds
/// (`t_ns as f64 * 1e-9` for a tick):
/// - the settling time into `|e| ≤ band` from the impact ([`SettlingMeter`]);
/// - the peak `|e|` and the peak spring deflection `|q − r|` from the impact ([`PeakMeter`]);
/// - the number of changes of the commanded stiffness ([`SwitchCounter`]; only
///   [`JointCommand::EquilibriumStiffness`] commands carry one);
/// - the last state seen (for a residual energy).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResponseMeters {
    joint: usize,
    target_rad: f64,
    band_rad: f64,
    /// Waiting for the first sample outside the band to start measuring
    /// ([`Self::from_departure`]).
    awaiting_departure: bool,
    from_secs: f64,
    settling: SettlingMeter,
    peak_error: PeakMeter,
    peak_deflection: PeakMeter,
    switches: SwitchCounter,
    last_state: Option<JointState>,
}

impl ResponseMeters {
    /// Meters for joint `joint` (0-based) regulated to `target_rad`, settling band `band_rad`,
    /// counting from the impact at `from_secs`.
    pub const fn new(joint: usize, target_rad: f64, band_rad: f64, from_secs: f64) -> Self {
        Self {
            joint,
            target_rad,
            band_rad,
            awaiting_departure: false,
            from_secs,
            settling: SettlingMeter::new(band_rad, from_secs),
            peak_error: PeakMeter::new(from_secs),
            peak_deflection: PeakMeter::new(from_secs),
            switches: SwitchCounter {
                last: None,
                count: 0,
            },
            last_state: None,
        }
    }

    /// Meters for a disturbance the run does not know of (a real cube hit by hand): they count
    /// from the first sample whose error `|q − q̂|` leaves the band (the departure), which
    /// [`Self::disturbance_at_secs`] then reports. Until then nothing is measured (no settling
    /// time, zero peaks).
    pub const fn from_departure(joint: usize, target_rad: f64, band_rad: f64) -> Self {
        let mut m = Self::new(joint, target_rad, band_rad, f64::INFINITY);
        m.awaiting_departure = true;
        m
    }

    /// When measuring starts (s): the impact given to [`Self::new`], or the detected departure
    /// of [`Self::from_departure`] (`None` while none was seen).
    pub fn disturbance_at_secs(&self) -> Option<f64> {
        (!self.awaiting_departure && self.from_secs.is_finite()).then_some(self.from_secs)
    }

    /// Feed the joint's `state` at `t_secs` and the command it was given (`None` when nothing
    /// was commanded).
    #[inline]
    pub fn update(&mut self, t_secs: f64, state: &JointState, command: Option<&JointCommand>) {
        let e = state.shaft_rad - self.target_rad;
        if self.awaiting_departure && (e.is_nan() || e.abs() > self.band_rad) {
            self.awaiting_departure = false;
            self.from_secs = t_secs;
            self.settling = SettlingMeter::new(self.band_rad, t_secs);
            self.peak_error = PeakMeter::new(t_secs);
            self.peak_deflection = PeakMeter::new(t_secs);
        }
        self.settling.update(t_secs, e);
        self.peak_error.update(t_secs, e);
        self.peak_deflection.update(t_secs, state.deflection_rad());
        if let Some(JointCommand::EquilibriumStiffness {
            stiffness_nm_per_rad,
            ..
        }) = command
        {
            self.switches.update(*stiffness_nm_per_rad);
        }
        self.last_state = Some(*state);
    }

    /// The settling time (s from the impact), `None` while outside the band.
    pub fn settling_time_secs(&self) -> Option<f64> {
        self.settling.settling_time_secs()
    }
    /// The largest `|q − q̂|` from the impact (rad).
    pub const fn peak_error_rad(&self) -> f64 {
        self.peak_error.peak()
    }
    /// The largest spring deflection `|q − r|` from the impact (rad).
    pub const fn peak_deflection_rad(&self) -> f64 {
        self.peak_deflection.peak()
    }
    /// Changes of the commanded stiffness.
    pub const fn stiffness_switches(&self) -> u32 {
        self.switches.count()
    }
    /// The last state fed.
    pub const fn last_state(&self) -> Option<&JointState> {
        self.last_state.as_ref()
    }
}

impl Observer for ResponseMeters {
    type Error = Infallible;
    /// Feeds the metered joint's state and command at `tick.t_ns as f64 * 1e-9`; a tick without
    /// that joint is ignored.
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Infallible> {
        if let Some(state) = tick.states.get(self.joint) {
            let command = tick.commands.and_then(|c| c.get(self.joint));
            self.update(tick.t_ns as f64 * 1e-9, state, command);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_interpolates_the_last_entry() {
        let mut m = SettlingMeter::new(0.05, 1.0);
        m.update(0.5, 1.0); // before the impact: ignored
        m.update(1.0, 0.0);
        assert_eq!(m.settling_time_secs(), Some(0.0));
        m.update(1.1, 0.2);
        assert_eq!(m.settling_time_secs(), None);
        m.update(1.2, 0.04); // crossed |e| = 0.05 at 1.1 + 0.1·0.15/0.16
        m.update(1.3, -0.06); // out again
        m.update(1.4, 0.0); // in again at 1.3 + 0.1·(0.01/0.06)
        m.update(1.5, 0.049);
        let t = m.settling_time_secs().expect("settled");
        assert!((t - (0.3 + 0.1 * 0.01 / 0.06)).abs() < 1e-12, "{t}");
    }

    #[test]
    fn peak_and_switches() {
        let mut p = PeakMeter::new(0.0);
        p.update(0.0, -0.3);
        p.update(0.1, 0.2);
        assert_eq!(p.peak(), 0.3);
        let mut s = SwitchCounter::default();
        for v in [0.3, 0.3, 1.0, 1.0, 0.3, 1.0] {
            s.update(v);
        }
        assert_eq!(s.count(), 3);
    }

    #[test]
    fn from_departure_counts_from_the_first_sample_outside_the_band() {
        let at = |q| JointState {
            shaft_rad: q,
            ..JointState::default()
        };
        let mut m = ResponseMeters::from_departure(0, 0.0, 0.05);
        m.update(0.0, &at(0.01), None);
        m.update(0.1, &at(-0.02), None);
        assert_eq!(m.disturbance_at_secs(), None);
        assert_eq!(m.settling_time_secs(), None);
        assert_eq!(m.peak_error_rad(), 0.0);
        m.update(0.2, &at(0.5), None); // the hit
        m.update(0.3, &at(-0.3), None);
        m.update(0.4, &at(0.0), None); // in at 0.3 + 0.1·0.25/0.3
        assert_eq!(m.disturbance_at_secs(), Some(0.2));
        assert_eq!(m.peak_error_rad(), 0.5);
        let t = m.settling_time_secs().expect("settled");
        assert!((t - (0.1 + 0.1 * 0.25 / 0.3)).abs() < 1e-12, "{t}");
        // A known impact reports its own time.
        assert_eq!(
            ResponseMeters::new(0, 0.0, 0.05, 0.2).disturbance_at_secs(),
            Some(0.2)
        );
    }

    #[test]
    fn response_meters_meter_one_joint_from_the_tick() {
        let mut m = ResponseMeters::new(1, 0.0, 0.05, 0.0);
        let stiff = |k| JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: k,
        };
        let at = |q| JointState {
            shaft_rad: q,
            ..JointState::default()
        };
        for (k, q, cmd) in [(0u64, 0.3, 0.3), (1, -0.2, 1.0), (2, 0.01, 0.3)] {
            let states = [at(9.0), at(q)];
            let commands = [stiff(5.0), stiff(cmd)];
            let tick = Tick {
                index: k,
                t_ns: k * 100_000_000,
                started_ns: k * 100_000_000,
                states: &states,
                commands: Some(&commands),
                timing: crate::run::TickTiming::default(),
            };
            m.on_tick(&tick).expect("infallible");
        }
        assert_eq!(m.peak_error_rad(), 0.3);
        assert_eq!(m.peak_deflection_rad(), 0.3);
        assert_eq!(m.stiffness_switches(), 2);
        assert!(m.settling_time_secs().is_some());
        assert_eq!(m.last_state().map(|s| s.shaft_rad), Some(0.01));
    }
}
