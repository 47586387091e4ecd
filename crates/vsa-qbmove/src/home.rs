//! Going home: the [`Reset`] of a bus of cubes, for trials (the ILC experiments repeat a run
//! from the same pose).
//!
//! [`go_home`] checks the home pose against every cube's limits before anything moves (an
//! [`Error::Limit`] naming the cube, the field and the range), switches the motors on, moves each
//! cube's equilibrium from where it is to home at no more than
//! [`HomeConfig::max_speed_rad_per_sec`] (the preset goes straight to its home value: it does
//! not move the link), then waits until every cube has settled, for at most
//! [`HomeConfig::timeout_secs`] ([`Error::NotSettled`] otherwise): its measured equilibrium and
//! preset within [`HomeConfig::tolerance_rad`] of home and its shaft slower than
//! [`HomeConfig::settled_speed_rad_per_sec`] for [`HomeConfig::dwell_secs`] in a row. The shaft
//! rests where the spring leaves it: at the equilibrium on a cube alone, sagging under gravity
//! in a vertical chain. Then the motors go off, as [`Reset::reset`] promises, and also on any
//! error on the way.
//!
//! It needs only [`Actuator`] + [`Clock`], so it runs on any device (the qbmove bus, a virtual
//! chain); `impl Reset for QbmoveBus` uses [`HomeConfig::default`]: every cube at `r = 0` with
//! its softest preset.

use vsa_core::hal::{Actuator, Clock, JointCommand, JointState, Reset};

use crate::actuator::QbmoveBus;
use crate::error::Error;
use crate::transport::Transport;

/// Where home is and how to get there.
#[derive(Clone, Debug, PartialEq)]
pub struct HomeConfig {
    /// Each cube's home equilibrium `r` (rad); one value for all cubes, or one per cube.
    pub equilibrium_rad: Vec<f64>,
    /// Each cube's home preset `d` (rad); one value for all, or one per cube.
    pub preset_rad: Vec<f64>,
    /// Fastest the equilibrium moves on the way (rad/s).
    pub max_speed_rad_per_sec: f64,
    /// How close to home the measured equilibrium and preset must come (rad).
    pub tolerance_rad: f64,
    /// How slow a shaft must be to count as settled (rad/s). Above the velocity estimate's
    /// noise floor: a reading is ±1 encoder count (1.5 mrad), so two readings a period apart
    /// differ by up to 2 counts: 0.31 rad/s at the default 10 ms period.
    pub settled_speed_rad_per_sec: f64,
    /// How long every cube must stay settled (s).
    pub dwell_secs: f64,
    /// Longest wait for every cube to settle once the move is done (s).
    pub timeout_secs: f64,
    /// Command and check period (s).
    pub period_secs: f64,
}

impl Default for HomeConfig {
    fn default() -> Self {
        Self {
            equilibrium_rad: vec![0.0],
            preset_rad: vec![0.0],
            max_speed_rad_per_sec: 1.0,
            tolerance_rad: 0.03,
            settled_speed_rad_per_sec: 0.5,
            dwell_secs: 0.1,
            timeout_secs: 5.0,
            period_secs: 0.01,
        }
    }
}

fn per_cube(list: &[f64], i: usize) -> Option<f64> {
    match list.len() {
        1 => Some(list[0]),
        _ => list.get(i).copied(),
    }
}

/// What going home did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HomeReport {
    /// Time spent moving (s).
    pub move_secs: f64,
    /// Time spent waiting to settle after the move (s).
    pub settle_secs: f64,
}

/// Drive every joint of `dev` home (see the [module docs](self)); `ids` name the cubes in errors
/// (joint `i` is `ids[i]`; missing IDs are reported as joint numbers from 1).
pub fn go_home<D>(dev: &mut D, ids: &[u8], home: &HomeConfig) -> Result<HomeReport, Error>
where
    D: Actuator<Error = Error> + Clock,
{
    let n = dev.joints();
    let id = |i: usize| ids.get(i).copied().unwrap_or((i + 1).min(255) as u8);
    for (what, list) in [
        ("home equilibrium_rad", &home.equilibrium_rad),
        ("home preset_rad", &home.preset_rad),
    ] {
        if list.len() != 1 && list.len() != n {
            return Err(Error::WrongCount {
                what,
                expected: n,
                got: list.len(),
            });
        }
    }
    for (field, v) in [
        ("home max_speed_rad_per_sec", home.max_speed_rad_per_sec),
        ("home tolerance_rad", home.tolerance_rad),
        (
            "home settled_speed_rad_per_sec",
            home.settled_speed_rad_per_sec,
        ),
        ("home timeout_secs", home.timeout_secs),
        ("home dwell_secs", home.dwell_secs),
        ("home period_secs", home.period_secs),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Limit {
                id: id(0),
                field,
                value: v,
                min: f64::MIN_POSITIVE,
                max: f64::INFINITY,
            });
        }
    }
    let mut poses = Vec::with_capacity(n);
    for i in 0..n {
        let l = dev.limits(i);
        let r = per_cube(&home.equilibrium_rad, i).unwrap_or(0.0);
        let d = per_cube(&home.preset_rad, i).unwrap_or(0.0);
        for (field, v, range) in [
            ("home equilibrium_rad", r, l.equilibrium_rad),
            ("home preset_rad", d, l.preset_rad),
        ] {
            if !(v.is_finite() && v >= range.min && v <= range.max) {
                return Err(Error::Limit {
                    id: id(i),
                    field,
                    value: v,
                    min: range.min,
                    max: range.max,
                });
            }
        }
        // The motors must reach it too: m = r ± d within the motor range.
        for m in [r + d, r - d] {
            if m < l.motor_rad.min || m > l.motor_rad.max {
                return Err(Error::Limit {
                    id: id(i),
                    field: "home motor angle (r ± d)",
                    value: m,
                    min: l.motor_rad.min,
                    max: l.motor_rad.max,
                });
            }
        }
        poses.push((r, d));
    }
    let result = drive(dev, &poses, home, &id);
    // Motors off at the end, as `Reset` promises, and on any error on the way; the first error
    // is the one reported.
    let off = dev.set_enabled(false);
    let report = result?;
    off?;
    Ok(report)
}

fn drive<D>(
    dev: &mut D,
    poses: &[(f64, f64)],
    home: &HomeConfig,
    id: &dyn Fn(usize) -> u8,
) -> Result<HomeReport, Error>
where
    D: Actuator<Error = Error> + Clock,
{
    let n = poses.len();
    let mut states = vec![JointState::default(); n];
    dev.read(&mut states)?;
    dev.set_enabled(true)?;
    let period_ns = (home.period_secs * 1e9).round().max(1.0) as u64;
    let start = dev.now_ns();
    // Where each equilibrium starts: what the motors hold now.
    let from: Vec<f64> = states.iter().map(JointState::equilibrium_rad).collect();
    let distance = from
        .iter()
        .zip(poses)
        .map(|(a, (r, _))| (r - a).abs())
        .fold(0.0, f64::max);
    let move_secs = distance / home.max_speed_rad_per_sec;
    let mut cmds = vec![
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.0,
            preset_rad: 0.0,
        };
        n
    ];
    let mut k = 0u64;
    loop {
        let t = (dev.now_ns().saturating_sub(start)) as f64 * 1e-9;
        let s = if move_secs > 0.0 {
            (t / move_secs).min(1.0)
        } else {
            1.0
        };
        for (i, c) in cmds.iter_mut().enumerate() {
            let (r, d) = poses[i];
            *c = JointCommand::EquilibriumPreset {
                equilibrium_rad: from[i] + s * (r - from[i]),
                preset_rad: d,
            };
        }
        dev.command(&cmds)?;
        if s >= 1.0 {
            break;
        }
        k += 1;
        dev.wait_until_ns(start + k * period_ns);
    }
    let moved = dev.now_ns();
    let deadline = moved + (home.timeout_secs * 1e9) as u64;
    let dwell_ns = (home.dwell_secs * 1e9) as u64;
    let mut settled_since: Option<u64> = None;
    loop {
        k += 1;
        dev.wait_until_ns(start + k * period_ns);
        dev.read(&mut states)?;
        let unsettled = states
            .iter()
            .zip(poses)
            .enumerate()
            .map(|(i, (st, (r, d)))| {
                let motors = (st.equilibrium_rad() - r)
                    .abs()
                    .max((st.preset_rad() - d).abs());
                (i, motors, st.shaft_rad_per_sec)
            })
            .find(|&(_, e, v)| {
                e.is_nan()
                    || v.is_nan()
                    || e > home.tolerance_rad
                    || v.abs() > home.settled_speed_rad_per_sec
            });
        let now = dev.now_ns();
        match unsettled {
            None => {
                let since = *settled_since.get_or_insert(now);
                if now - since >= dwell_ns {
                    return Ok(HomeReport {
                        move_secs: (moved - start) as f64 * 1e-9,
                        settle_secs: (now - moved) as f64 * 1e-9,
                    });
                }
            }
            Some(_) => settled_since = None,
        }
        if now >= deadline {
            let (i, e, v) = unsettled.unwrap_or((0, 0.0, states[0].shaft_rad_per_sec));
            return Err(Error::NotSettled {
                id: id(i),
                error_rad: e,
                speed_rad_per_sec: v,
                tolerance_rad: home.tolerance_rad,
                waited_secs: (now - moved) as f64 * 1e-9,
            });
        }
    }
}

/// A bus of cubes goes home with [`HomeConfig::default`] (every cube at `r = 0`, softest
/// preset), then its motors are off.
impl<T: Transport> Reset for QbmoveBus<T> {
    fn reset(&mut self) -> Result<(), Error> {
        let ids: Vec<u8> = self.devices().map(|d| d.id).collect();
        go_home(self, &ids, &HomeConfig::default()).map(|_| ())
    }
}

/// A bus of cubes whose [`Reset`] goes to a home of its own (the ILC trials of D3.2.2 §4 start
/// at the trajectory's first pose, not at `r = 0`). Everything else is the bus's.
pub struct HomedBus<T: Transport> {
    /// The cubes.
    pub cubes: QbmoveBus<T>,
    /// Where [`Reset::reset`] sends them.
    pub home: HomeConfig,
}

impl<T: Transport> Actuator for HomedBus<T> {
    type Error = Error;
    fn joints(&self) -> usize {
        self.cubes.joints()
    }
    fn limits(&self, joint: usize) -> vsa_core::hal::JointLimits {
        self.cubes.limits(joint)
    }
    fn set_enabled(&mut self, on: bool) -> Result<(), Error> {
        self.cubes.set_enabled(on)
    }
    fn read(&mut self, out: &mut [JointState]) -> Result<(), Error> {
        self.cubes.read(out)
    }
    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), Error> {
        self.cubes.command(cmds)
    }
}

impl<T: Transport> Clock for HomedBus<T> {
    fn now_ns(&self) -> u64 {
        self.cubes.now_ns()
    }
    fn wait_until_ns(&mut self, deadline_ns: u64) {
        self.cubes.wait_until_ns(deadline_ns);
    }
}

/// [`go_home`] with [`HomedBus::home`], then the motors are off.
impl<T: Transport> Reset for HomedBus<T> {
    fn reset(&mut self) -> Result<(), Error> {
        let ids: Vec<u8> = self.cubes.devices().map(|d| d.id).collect();
        go_home(&mut self.cubes, &ids, &self.home).map(|_| ())
    }
}
