//! Streaming measures of a response, updated sample by sample with no storage.
//!
//! D3.2.2 §2.4.1 defines the settling time as "the time, from the impact instant, to reach an
//! error position that remains in a neighbourhood of the origin of radius 0.05 rad".
//! [`SettlingMeter`] measures exactly that: the last instant the error is outside the band,
//! located between samples by linear interpolation, minus the impact time.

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
}
