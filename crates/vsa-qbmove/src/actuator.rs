//! [`vsa_core::hal::Actuator`] and [`Clock`] for a bus of N qbmove cubes (feature `std`).
//!
//! One [`QbmoveBus`] drives every cube on one serial line (the ILC experiments chain three):
//! [`Actuator::read`] reads every cube's state, [`Actuator::command`] commands every cube.
//!
//! # Safety behaviour
//! - **Nothing moves on connect**: [`QbmoveBus::connect`] only pings and reads (parameter list,
//!   GET_INFO); it never sends a reference or an activation. It refuses a cube that is not in
//!   position control with references from the bus (parameter slots 5-6): SET_INPUTS would
//!   otherwise be read as currents or PWM.
//! - **Enable**: for every cube, read the measurements, refuse if a motor stands outside its
//!   limits (the firmware would jump to the limit), send SET_INPUTS with the *measured* motor
//!   ticks, switch the watchdog on ([`QbmoveBusConfig::watchdog`], default 500 ms), send
//!   ACTIVATE and (by default) check GET_ACTIVATE. A failure on any cube switches all of them
//!   off again.
//! - **Commands are checked before anything is sent**: every command of the call is converted
//!   and checked against its cube's [`JointLimits`] (motor ranges from parameter slot 11, the
//!   maximum preset from GET_INFO's "Max stiffness"); one value out of range refuses the whole
//!   call with [`Error::Limit`] and the bus sees no byte. [`LimitMode::Clamp`] clamps instead
//!   (counted in [`QbmoveBus::clamped_commands`]); NaN is always refused.
//! - While disabled, commands are checked but not sent (the firmware sets the references to the
//!   measured position at activation anyway).
//! - **Motors off**: [`Actuator::set_enabled`]`(false)`, [`QbmoveBus::shutdown`] and `Drop`
//!   send ACTIVATE(off) to every cube (best effort: every cube is tried, the first error is
//!   returned) and switch the watchdog off.
//! - **Ctrl-C**: the CLI's runner (`vsa_cli::runner::run`) calls `set_enabled(false)` at the end
//!   of every run, including one interrupted by the first Ctrl-C. A second Ctrl-C exits the
//!   process without running destructors; then the **watchdog** switches the motors off after
//!   its period without bus traffic. That is why it is on during runs. Programs with their own
//!   loop should call [`QbmoveBus::shutdown`] from their stop path.
//!
//! # Units and model
//! Positions are converted with each cube's resolutions; the joint's equilibrium is
//! `r = (m1 + m2)/2` and its preset `d = (m1 − m2)/2`. [`JointCommand::EquilibriumPreset`] is
//! sent as SET_POS_STIFF with the fraction `d / d_max`; [`JointCommand::EquilibriumStiffness`]
//! is turned into a preset by the spring model ([`QbmoveSpring::PAPER_EQ_87`] by default, with
//! `d_max` set to the cube's). The state's velocity is the backward difference of the shaft
//! angle between reads; its stiffness is the model's `∂τ/∂q` at the measured preset and
//! deflection.

use std::time::Duration;

use vsa_core::hal::{Actuator, Clock, Interval, JointCommand, JointLimits, JointState};
use vsa_core::model::spring::{QbmoveSpring, Spring};

use crate::codec::{Firmware, Request};
use crate::device::{Device, MOTORS_ON};
use crate::error::{Command, Error};
use crate::transport::{BaudRate, Bus, BusConfig, SerialTransport, Transport, TransportInstant};

/// The reply latency assumed of a cube's firmware when the achievable rate is computed: the
/// time from the request's last byte to the reply's first (100 µs, what `vsa serve` emulates by
/// default; the firmware polls its UART in its main loop).
pub const REPLY_LATENCY: Duration = Duration::from_micros(100);

/// How long the wire needs for one control tick on a bus of `cubes` cubes at `baud`: per cube a
/// GET_MEASUREMENTS request and its reply (and GET_CURRENTS with `read_currents`), each reply
/// after `reply_latency`, and one SET_POS_STIFF (no reply); 10 bits per byte (8N1). The sizes
/// are the encoded frames' (GET_MEASUREMENTS 6 + 12 bytes, SET_POS_STIFF 10; docs/hardware.md).
/// A loop on that bus cannot tick faster than once per this time ([`achievable_rate_hz`]).
pub fn tick_wire_time(
    cubes: usize,
    baud: BaudRate,
    read_currents: bool,
    reply_latency: Duration,
) -> Duration {
    let mut buf = [0u8; crate::codec::MAX_FRAME];
    let mut len = |r: Request<'_>| r.encode(1, &mut buf).unwrap_or(crate::codec::MAX_FRAME) as u64;
    // A reply is framed as a request with the body in place of the payload: `"::"`, ID, LEN,
    // command, body, checksum.
    let (meas_req, cmd) = (
        len(Request::GetMeasurements),
        len(Request::SetPosStiff {
            position: 0,
            stiffness: 0,
        }),
    );
    let meas_reply = len(Request::SetInputs([0, 0])) + 2; // 3 × i16 body
    let mut bytes = meas_req + meas_reply + cmd;
    let mut replies = 1;
    if read_currents {
        bytes += len(Request::GetCurrents) + len(Request::SetInputs([0, 0])); // 2 × i16 body
        replies += 1;
    }
    let ns_per_byte = 10.0e9 / f64::from(baud.bits_per_sec());
    let per_cube =
        Duration::from_nanos((bytes as f64 * ns_per_byte).round() as u64) + reply_latency * replies;
    per_cube * u32::try_from(cubes).unwrap_or(u32::MAX)
}

/// The fastest control rate (Hz) a bus of `cubes` cubes at `baud` allows
/// (1 / [`tick_wire_time`] with [`REPLY_LATENCY`]): 4167 Hz for one cube at 2 Mbaud, 1389 Hz
/// for three, 471 Hz for three at 460.8 kbaud. Over USB the adapter's latency timer lowers it
/// further (docs/hardware.md).
pub fn achievable_rate_hz(cubes: usize, baud: BaudRate, read_currents: bool) -> f64 {
    let t = tick_wire_time(cubes.max(1), baud, read_currents, REPLY_LATENCY);
    1.0 / t.as_secs_f64()
}

/// What to do with a command outside the limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LimitMode {
    /// Refuse the whole call with [`Error::Limit`]; nothing is sent (default).
    #[default]
    Refuse,
    /// Clamp each value into its range and send (NaN is still refused).
    Clamp,
}

/// Settings of a [`QbmoveBus`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QbmoveBusConfig {
    /// The firmware of every cube; `None` tells it from each cube's GET_INFO text (and leaves
    /// it [`Firmware::Unknown`] if not recognized). Default: [`Firmware::Advanced`].
    pub firmware: Option<Firmware>,
    /// Read resolutions and limits from each cube (parameter list and GET_INFO) on connect
    /// (default). Off: the factory defaults (resolution 1, ±15000 ticks, max stiffness 3000).
    pub read_device_limits: bool,
    /// Also read the motor currents in every [`Actuator::read`] (one more request per cube;
    /// default off, currents read as 0).
    pub read_currents: bool,
    /// Watchdog period while enabled (default 500 ms; `None` = off).
    pub watchdog: Option<Duration>,
    /// Refuse or clamp commands outside the limits (default refuse).
    pub limit_mode: LimitMode,
    /// Check GET_ACTIVATE after switching on and off (default on).
    pub verify_activation: bool,
    /// The spring model used for stiffness commands and reported stiffness (its
    /// `preset_max_rad` is replaced by each cube's).
    pub spring: QbmoveSpring,
    /// Minimum-to-maximum stiffness time reported in the limits (s): about 0.1 s for the
    /// qbmove (D3.2.2 §2.4.2).
    pub stiffness_change_time_secs: f64,
}

impl Default for QbmoveBusConfig {
    fn default() -> Self {
        Self {
            firmware: Some(Firmware::Advanced),
            read_device_limits: true,
            read_currents: false,
            watchdog: Some(Duration::from_millis(500)),
            limit_mode: LimitMode::Refuse,
            verify_activation: true,
            spring: QbmoveSpring::PAPER_EQ_87,
            stiffness_change_time_secs: 0.1,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Cube {
    device: Device,
    spring: QbmoveSpring,
    limits: JointLimits,
    last_shaft: Option<(u64, i16)>,
}

impl Cube {
    fn new(device: Device, config: &QbmoveBusConfig) -> Self {
        let mut spring = config.spring;
        spring.preset_max_rad = device.preset_max_rad();
        let (a, b) = (device.motor_range_rad(0), device.motor_range_rad(1));
        let limits = JointLimits {
            motor_rad: Interval::new(a.min.max(b.min), a.max.min(b.max)),
            equilibrium_rad: device.equilibrium_range_rad(),
            preset_rad: Interval::new(0.0, spring.preset_max_rad),
            stiffness_nm_per_rad: spring.stiffness_range(),
            stiffness_change_time_secs: config.stiffness_change_time_secs,
        };
        Self {
            device,
            spring,
            limits,
            last_shaft: None,
        }
    }
}

/// A checked command, ready to send.
#[derive(Clone, Copy, Debug)]
enum Planned {
    Inputs([i16; 2]),
    PosStiff(i16, i16),
}

/// A bus of N qbmove cubes as one [`Actuator`] + [`Clock`]. See the [module docs](self).
#[derive(Debug)]
pub struct QbmoveBus<T: Transport = SerialTransport> {
    bus: Bus<T>,
    cubes: Vec<Cube>,
    config: QbmoveBusConfig,
    enabled: bool,
    origin: T::Instant,
    clamped: u64,
}

impl QbmoveBus<SerialTransport> {
    /// Open `path` at `baud` and [`connect`](Self::connect) to the cubes `ids`.
    pub fn open(
        path: &str,
        baud: BaudRate,
        ids: &[u8],
        config: QbmoveBusConfig,
    ) -> Result<Self, Error> {
        let bus = Bus::open_with(path, baud, BusConfig::default())?;
        Self::connect(bus, ids, config)
    }
}

impl<T: Transport> QbmoveBus<T> {
    /// Take `bus` and the cubes `ids` (in joint order). Pings each cube (an ID that does not
    /// answer is an error naming it) and, per `config`, reads its limits and firmware. Sends
    /// no reference and no activation: nothing moves.
    pub fn connect(mut bus: Bus<T>, ids: &[u8], config: QbmoveBusConfig) -> Result<Self, Error> {
        for (i, &id) in ids.iter().enumerate() {
            let reason = if id == 0 {
                Some("ID 0 is the broadcast address")
            } else if ids[..i].contains(&id) {
                Some("the ID is listed twice")
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(Error::BadId {
                    id,
                    command: Command(crate::codec::cmd::PING),
                    reason,
                });
            }
        }
        let mut cubes = Vec::with_capacity(ids.len());
        for &id in ids {
            let mut device = Device::new(id).with_firmware(config.firmware.unwrap_or_default());
            device.ping(&mut bus)?;
            if config.read_device_limits {
                let (_, info) = device.load_limits(&mut bus)?;
                if config.firmware.is_none() {
                    device.firmware = info.firmware().unwrap_or(Firmware::Unknown);
                }
                for (field, value, reason) in [
                    (
                        "control_mode",
                        device.control_mode,
                        "the commands are motor positions (0 = position control)",
                    ),
                    (
                        "input_mode",
                        device.input_mode,
                        "the references must come from the bus (0 = external)",
                    ),
                ] {
                    if let Some(value @ 1..) = value {
                        return Err(Error::Mode {
                            id,
                            field,
                            value,
                            expected: 0,
                            reason,
                        });
                    }
                }
            } else if config.firmware.is_none() {
                let info = device.get_info(&mut bus)?;
                device.firmware = info.firmware().unwrap_or(Firmware::Unknown);
            }
            cubes.push(Cube::new(device, &config));
        }
        Ok(Self {
            origin: bus.now(),
            bus,
            cubes,
            config,
            enabled: false,
            clamped: 0,
        })
    }

    /// The bus (statistics, settings).
    pub fn bus(&self) -> &Bus<T> {
        &self.bus
    }
    /// The bus, mutably (e.g. to change deadlines or retries).
    pub fn bus_mut(&mut self) -> &mut Bus<T> {
        &mut self.bus
    }
    /// The cubes, in joint order.
    pub fn devices(&self) -> impl Iterator<Item = &Device> {
        self.cubes.iter().map(|c| &c.device)
    }
    /// The settings.
    pub fn config(&self) -> &QbmoveBusConfig {
        &self.config
    }
    /// Whether the motors were switched on by this bus.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }
    /// Commands clamped so far ([`LimitMode::Clamp`]).
    pub fn clamped_commands(&self) -> u64 {
        self.clamped
    }

    /// Requests per [`Actuator::read`]: one per cube, two with currents.
    pub fn requests_per_read(&self) -> usize {
        self.cubes.len() * if self.config.read_currents { 2 } else { 1 }
    }

    /// Set the reply deadline from a control period: 80 % of the period per request, shared
    /// among its retries, at least 0.5 ms. Returns the deadline set.
    ///
    /// The deadline says when a reply is *lost*, not when the tick is over: a reply that comes
    /// late but within it makes the tick overrun (the loop's schedule catches up; overruns are
    /// counted) and keeps the measurement, where a per-tick share (period / cubes) turned every
    /// bit of scheduling jitter into a missed measurement. A cube that stops answering costs
    /// at most one deadline per read. (With an FTDI adapter, the latency timer must be below
    /// it: see [`crate::transport`].)
    pub fn fit_to_period(&mut self, period: Duration) -> Duration {
        let tries = self.bus.config().max_repeats.saturating_add(1);
        let t = (period.mul_f64(0.8) / tries).max(Duration::from_micros(500));
        self.bus.set_reply_timeout(t);
        t
    }

    /// Switch every cube's motors off (as `set_enabled(false)`); for stop paths and Ctrl-C
    /// handlers. Safe to call any time, repeatedly.
    pub fn shutdown(&mut self) -> Result<(), Error> {
        self.set_enabled(false)
    }

    fn now(&self) -> u64 {
        let elapsed = self.bus.now().saturating_since(self.origin);
        u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX)
    }

    fn all_off(&mut self) -> Result<(), Error> {
        let mut first = None;
        for i in 0..self.cubes.len() {
            let d = self.cubes[i].device;
            let r = d
                .activate(&mut self.bus, false)
                .and_then(|()| d.set_watchdog(&mut self.bus, None));
            let r = r.and_then(|()| {
                if self.config.verify_activation {
                    match d.wait_activation(&mut self.bus, false)? {
                        0 => Ok(()),
                        state => Err(Error::Activation {
                            id: d.id,
                            wanted: 0,
                            state,
                        }),
                    }
                } else {
                    Ok(())
                }
            });
            if let Err(e) = r {
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }

    fn enable(&mut self) -> Result<(), Error> {
        let now = self.now();
        for i in 0..self.cubes.len() {
            let cube = self.cubes[i];
            let d = cube.device;
            let m = d.get_measurements(&mut self.bus)?;
            for (motor, field, rad) in [
                (0, "motor_1_rad (measured before enabling)", m.motor_1_rad),
                (1, "motor_2_rad (measured before enabling)", m.motor_2_rad),
            ] {
                let r = d.motor_range_rad(motor);
                if !r.contains(rad) {
                    return Err(Error::Limit {
                        id: d.id,
                        field,
                        value: rad,
                        min: r.min,
                        max: r.max,
                    });
                }
            }
            // References = where the motors are: nothing moves when they switch on.
            d.set_motor_ticks(&mut self.bus, [m.raw_ticks[0], m.raw_ticks[1]])?;
            d.set_watchdog(&mut self.bus, self.config.watchdog)?;
            d.activate(&mut self.bus, true)?;
            if self.config.verify_activation {
                let state = d.wait_activation(&mut self.bus, true)?;
                if state & MOTORS_ON != MOTORS_ON {
                    return Err(Error::Activation {
                        id: d.id,
                        wanted: MOTORS_ON,
                        state,
                    });
                }
            }
            self.cubes[i].last_shaft = Some((now, m.raw_ticks[2]));
        }
        Ok(())
    }

    fn checked(&self, field: &'static str, id: u8, v: f64, r: Interval) -> Result<f64, Error> {
        if r.contains(v) {
            return Ok(v);
        }
        if self.config.limit_mode == LimitMode::Clamp && !v.is_nan() {
            return Ok(r.clamp(v));
        }
        Err(Error::Limit {
            id,
            field,
            value: v,
            min: r.min,
            max: r.max,
        })
    }

    fn plan(&self, cube: &Cube, cmd: &JointCommand) -> Result<(Planned, bool), Error> {
        let d = &cube.device;
        let l = &cube.limits;
        let id = d.id;
        let clamped = |a: f64, b: f64| a != b;
        match *cmd {
            JointCommand::Motors {
                motor_1_rad,
                motor_2_rad,
            } => {
                let m1 = self.checked("motor_1_rad", id, motor_1_rad, l.motor_rad)?;
                let m2 = self.checked("motor_2_rad", id, motor_2_rad, l.motor_rad)?;
                let ticks = d.motor_ticks_for(m1, m2)?;
                Ok((
                    Planned::Inputs(ticks),
                    clamped(m1, motor_1_rad) || clamped(m2, motor_2_rad),
                ))
            }
            JointCommand::EquilibriumPreset {
                equilibrium_rad,
                preset_rad,
            } => {
                let r = self.checked("equilibrium_rad", id, equilibrium_rad, l.equilibrium_rad)?;
                let p = self.checked("preset_rad", id, preset_rad, l.preset_rad)?;
                let fraction = if l.preset_rad.max > 0.0 {
                    (p / l.preset_rad.max).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (pos, stiff) = d.pos_stiff_for(r, fraction)?;
                Ok((
                    Planned::PosStiff(pos, stiff),
                    clamped(r, equilibrium_rad) || clamped(p, preset_rad),
                ))
            }
            JointCommand::EquilibriumStiffness {
                equilibrium_rad,
                stiffness_nm_per_rad,
            } => {
                let r = self.checked("equilibrium_rad", id, equilibrium_rad, l.equilibrium_rad)?;
                let s = self.checked(
                    "stiffness_nm_per_rad",
                    id,
                    stiffness_nm_per_rad,
                    l.stiffness_nm_per_rad,
                )?;
                let preset = cube
                    .spring
                    .input_for_stiffness(s)
                    .map_err(|_| Error::Limit {
                        id,
                        field: "stiffness_nm_per_rad",
                        value: stiffness_nm_per_rad,
                        min: l.stiffness_nm_per_rad.min,
                        max: l.stiffness_nm_per_rad.max,
                    })?;
                let fraction = if l.preset_rad.max > 0.0 {
                    (preset / l.preset_rad.max).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (pos, stiff) = d.pos_stiff_for(r, fraction)?;
                Ok((
                    Planned::PosStiff(pos, stiff),
                    clamped(r, equilibrium_rad) || clamped(s, stiffness_nm_per_rad),
                ))
            }
        }
    }
}

impl<T: Transport> Actuator for QbmoveBus<T> {
    type Error = Error;

    fn joints(&self) -> usize {
        self.cubes.len()
    }

    fn limits(&self, joint: usize) -> JointLimits {
        self.cubes[joint].limits
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), Error> {
        if on {
            if self.enabled {
                return Ok(());
            }
            match self.enable() {
                Ok(()) => {
                    self.enabled = true;
                    Ok(())
                }
                Err(e) => {
                    // Whatever was switched on goes off again; the enable error is the one
                    // reported.
                    let _ = self.all_off();
                    Err(e)
                }
            }
        } else {
            self.enabled = false;
            self.all_off()
        }
    }

    fn read(&mut self, out: &mut [JointState]) -> Result<(), Error> {
        if out.len() != self.cubes.len() {
            return Err(Error::WrongCount {
                what: "joint states",
                expected: self.cubes.len(),
                got: out.len(),
            });
        }
        for (i, state) in out.iter_mut().enumerate() {
            let d = self.cubes[i].device;
            // Stamped when the request leaves: the firmware samples its encoders when the request
            // arrives, and a reply held up on the way back (a USB or pty stall of a few ms) must
            // not shrink the interval of the velocity's backward difference (a stall of 1.8 ms
            // in a 2 ms period made it ten times too large).
            let stamp_ns = self.now();
            let m = d.get_measurements(&mut self.bus)?;
            let currents_a = if self.config.read_currents {
                d.get_currents(&mut self.bus)?.amps
            } else {
                [0.0; 2]
            };
            let cube = &mut self.cubes[i];
            let shaft_rad_per_sec = match cube.last_shaft {
                Some((t0, q0)) if stamp_ns > t0 => shaft_velocity(
                    q0,
                    m.raw_ticks[2],
                    (stamp_ns - t0) as f64 * 1e-9,
                    d.rad_per_tick(2),
                ),
                _ => 0.0,
            };
            cube.last_shaft = Some((stamp_ns, m.raw_ticks[2]));
            let preset = m.preset_rad().abs();
            let deflection = m.shaft_rad - m.equilibrium_rad();
            *state = JointState {
                stamp_ns,
                shaft_rad: m.shaft_rad,
                shaft_rad_per_sec,
                motor_1_rad: m.motor_1_rad,
                motor_2_rad: m.motor_2_rad,
                currents_a,
                stiffness_nm_per_rad: cube.spring.stiffness(deflection, preset),
            };
        }
        Ok(())
    }

    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), Error> {
        if cmds.len() != self.cubes.len() {
            return Err(Error::WrongCount {
                what: "joint commands",
                expected: self.cubes.len(),
                got: cmds.len(),
            });
        }
        // Check every command before sending any.
        let mut plans = Vec::with_capacity(cmds.len());
        let mut clamped = 0;
        for (cube, cmd) in self.cubes.iter().zip(cmds) {
            let (plan, was_clamped) = self.plan(cube, cmd)?;
            clamped += u64::from(was_clamped);
            plans.push(plan);
        }
        self.clamped += clamped;
        if !self.enabled {
            return Ok(());
        }
        for (cube, plan) in self.cubes.iter().zip(plans) {
            let request = match plan {
                Planned::Inputs(t) => Request::SetInputs(t),
                Planned::PosStiff(position, stiffness) => Request::SetPosStiff {
                    position,
                    stiffness,
                },
            };
            self.bus.send(cube.device.id, &request)?;
        }
        Ok(())
    }
}

/// The transport's clock, from the moment of [`QbmoveBus::connect`]: over a serial port the
/// wall clock (waiting sleeps, then spins for the last 100 µs), over a virtual transport its
/// virtual time (waiting advances it and the simulated cubes: a tick loop runs
/// deterministically, as fast as the simulation computes).
impl<T: Transport> Clock for QbmoveBus<T> {
    fn now_ns(&self) -> u64 {
        self.now()
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        let deadline = self.origin.after(Duration::from_nanos(deadline_ns));
        self.bus.transport_mut().wait_until(deadline);
    }
}

impl<T: Transport> Drop for QbmoveBus<T> {
    /// Motors off on every cube if this bus switched them on (best effort; errors are ignored
    /// here — call [`QbmoveBus::shutdown`] to see them). A bus that never enabled the motors
    /// (a read-only session such as `vsa read`) leaves them as it found them.
    fn drop(&mut self) {
        if !self.enabled {
            return;
        }
        for i in 0..self.cubes.len() {
            let d = self.cubes[i].device;
            let _ = d.activate(&mut self.bus, false);
            let _ = d.set_watchdog(&mut self.bus, None);
        }
    }
}

/// Backward difference of two wire readings (rad/s); the difference is taken modulo 2^16
/// ticks, so a reading that wraps around the `i16` range does not give a spike.
fn shaft_velocity(q0: i16, q1: i16, dt_secs: f64, rad_per_tick: f64) -> f64 {
    f64::from(q1.wrapping_sub(q0)) * rad_per_tick / dt_secs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_achievable_rate_follows_from_the_frames_the_baud_and_the_latency() {
        // 6 + 12 + 10 bytes at 5 µs plus 100 µs per cube (docs/hardware.md: 720 µs for three).
        let t = tick_wire_time(3, BaudRate::B2000000, false, REPLY_LATENCY);
        assert_eq!(t, Duration::from_micros(720));
        let hz = achievable_rate_hz(1, BaudRate::B2000000, false);
        assert!((hz - 1e6 / 240.0).abs() < 1e-6, "{hz}");
        let hz = achievable_rate_hz(3, BaudRate::B460800, false);
        assert!((470.0..472.0).contains(&hz), "{hz}");
        // Currents: one more request (6 bytes) and reply (10 bytes) and latency per cube.
        let t = tick_wire_time(1, BaudRate::B2000000, true, REPLY_LATENCY);
        assert_eq!(t, Duration::from_micros(240 + 16 * 5 + 100));
    }
    use crate::units;

    #[test]
    fn velocity_unwraps_the_int16_wire_value() {
        let k = units::rad_per_tick(1);
        let v = shaft_velocity(32760, -32760, 1e-3, k);
        assert!((v - 16.0 * k * 1e3).abs() < 1e-9, "{v}");
    }

    #[test]
    fn limits_follow_the_device() {
        let c = Cube::new(Device::new(1), &QbmoveBusConfig::default());
        assert!((c.limits.motor_rad.max - 2.876).abs() < 1e-3);
        assert!((c.limits.preset_rad.max - 0.5752).abs() < 1e-4);
        assert!((c.limits.stiffness_nm_per_rad.min - 0.7989).abs() < 1e-3);
        assert!((c.limits.stiffness_nm_per_rad.max - 7.69).abs() < 0.01);
    }
}
