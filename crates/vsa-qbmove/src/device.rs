//! The device API (feature `std`): one qbmove cube on a [`Bus`], SI at the surface, the raw
//! wire values alongside.
//!
//! A [`Device`] is a small, copyable description of one cube — its ID, its firmware variant,
//! its resolutions and limits — whose methods take the bus they talk over, so several cubes
//! share one bus (`cube.get_measurements(&mut bus)`). [`Device::load_limits`] fills the
//! description from the cube itself (parameter list and GET_INFO); until then it holds the
//! factory defaults (resolution 1, ±15000 ticks, max stiffness 3000).
//!
//! Every command is checked against those limits **before** anything is written: a value
//! outside them is [`Error::Limit`] (field, value, range) and the bus sees no byte.
//!
//! # Firmware quirks handled here (fact sheet §4.1)
//! - **GET_CURR_AND_MEAS and GET_VELOCITIES**: the ADV and maker-pro firmwares write the
//!   positions (velocities) at wrong offsets, so only the currents and motor 1 are valid, and
//!   the ADV never computes velocities. This API therefore reads positions with GET_MEASUREMENTS
//!   and currents with GET_CURRENTS and offers neither of the two broken commands (the codec
//!   still decodes them).
//! - **GET_INPUTS sign**: the ADV returns the references negated; the codec negates them back
//!   for [`Firmware::Advanced`]. With [`Firmware::Unknown`] the sign is not known and
//!   [`Device::get_inputs`] is refused ([`Error::FirmwareUnknown`]).
//! - **SET_ZEROS sign**: the ADV stores `−v≪res` as the offset of sensors 1-2 and `+v≪res` for
//!   sensor 3 (whose reading it negates), the maker pro `+v≪res` for all. [`Device::set_zeros`]
//!   sends the offsets each firmware needs to read zero at the present position; refused with
//!   [`Firmware::Unknown`].
//! - **ACK_ERROR looks like a ping reply** (`:: id 02 00 00`): a reply is always interpreted
//!   as the answer to what was sent, and stale input is flushed before every request, so a
//!   late ping reply is not taken for an ACK (nor the reverse).
//! - **No reply to a parameter set** on the legacy firmwares: [`Device::set_param`] does not
//!   wait for one.
//! - **Broadcast** (ID 0): allowed for commands without a reply (set baud rate on every cube
//!   at once), refused for requests that expect one.

use std::time::Duration;

use vsa_core::hal::Interval;

use crate::codec::{BROADCAST_ID, Firmware, Reply, Request, cmd};
use crate::error::{Command, Error};
use crate::info::Info;
use crate::params::{ParamList, ParamValue, slot};
use crate::transport::{BaudRate, Bus, RequestStats, Transport};
use crate::units::{
    self, DEFAULT_MAX_STIFFNESS_TICKS, DEFAULT_POSITION_LIMIT_TICKS, DEFAULT_RESOLUTION,
};

/// Position measurements of one cube.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Measurements {
    /// Motor 1 (rad).
    pub motor_1_rad: f64,
    /// Motor 2 (rad).
    pub motor_2_rad: f64,
    /// Output shaft (rad).
    pub shaft_rad: f64,
    /// The wire values: motor 1, motor 2, shaft (ticks at each sensor's resolution).
    pub raw_ticks: [i16; 3],
}

impl Measurements {
    /// Convert wire ticks at resolutions `res`.
    pub fn from_ticks(raw_ticks: [i16; 3], res: [u8; 3]) -> Self {
        let rad = |i: usize| units::ticks_to_rad(i32::from(raw_ticks[i]), res[i]);
        Self {
            motor_1_rad: rad(0),
            motor_2_rad: rad(1),
            shaft_rad: rad(2),
            raw_ticks,
        }
    }
    /// The equilibrium `(m1 + m2)/2` (rad).
    pub fn equilibrium_rad(&self) -> f64 {
        0.5 * (self.motor_1_rad + self.motor_2_rad)
    }
    /// The preset `(m1 − m2)/2` (rad).
    pub fn preset_rad(&self) -> f64 {
        0.5 * (self.motor_1_rad - self.motor_2_rad)
    }
}

/// Motor currents of one cube.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Currents {
    /// Motor 1, motor 2 (A).
    pub amps: [f64; 2],
    /// The wire values (mA).
    pub raw_ma: [i16; 2],
}

/// The motor references the cube holds (GET_INPUTS), sign corrected for the firmware.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Inputs {
    /// Motor 1, motor 2 (rad).
    pub motor_rad: [f64; 2],
    /// The wire values, sign corrected (ticks).
    pub raw_ticks: [i16; 2],
}

/// The limits of one cube, in wire ticks as the cube states them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceLimits {
    /// `[inf, sup]` of motor 1 and motor 2 (wire ticks; parameter slot 11).
    pub motor_ticks: [[i32; 2]; 2],
    /// The largest preset (wire ticks at motor 1's resolution; GET_INFO's "Max stiffness").
    pub max_stiffness_ticks: i32,
    /// The current limit (mA; parameter slot 13), if read.
    pub current_limit_ma: Option<i16>,
}

impl Default for DeviceLimits {
    /// Factory defaults after `CMD_INIT_MEM` (fact sheet §4.3).
    fn default() -> Self {
        let l = DEFAULT_POSITION_LIMIT_TICKS;
        Self {
            motor_ticks: [[-l, l], [-l, l]],
            max_stiffness_ticks: DEFAULT_MAX_STIFFNESS_TICKS,
            current_limit_ma: None,
        }
    }
}

/// One qbmove cube. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Device {
    /// Bus ID (1 … 254; 0 = broadcast, for commands without a reply only).
    pub id: u8,
    /// The firmware variant, which decides the signs of SET_ZEROS and GET_INPUTS (default
    /// [`Firmware::Advanced`]). [`Info::firmware`] tells it from the GET_INFO text.
    pub firmware: Firmware,
    /// Resolution shift per sensor (motor 1, motor 2, shaft; parameter slot 7).
    pub resolutions: [u8; 3],
    /// The limits every command is checked against.
    pub limits: DeviceLimits,
    /// Input mode (parameter slot 5; 0 = references from the bus), once read.
    pub input_mode: Option<u8>,
    /// Control mode (parameter slot 6; 0 = position), once read. SET_INPUTS carries positions
    /// only in position mode (mA in current mode, PWM in PWM mode).
    pub control_mode: Option<u8>,
}

/// The GET_ACTIVATE byte for motors on.
pub const MOTORS_ON: u8 = 0x03;

/// The SET_WATCHDOG byte for a period: the firmware counts in units of 2 cs (qbAPI sends
/// `wdt_cs / 2`), 1 … 250, i.e. 20 ms … 5 s; `None` or zero switches it off. The real-time
/// period was not checked on hardware (fact sheet §9).
pub fn watchdog_byte(period: Option<Duration>) -> Result<u8, (f64, f64, f64)> {
    let Some(p) = period.filter(|p| !p.is_zero()) else {
        return Ok(0);
    };
    let units = (p.as_secs_f64() * 50.0).round();
    if (1.0..=250.0).contains(&units) {
        Ok(units as u8)
    } else {
        Err((p.as_secs_f64(), 0.02, 5.0))
    }
}

impl Device {
    /// Cube `id` with the factory defaults and [`Firmware::Advanced`].
    pub fn new(id: u8) -> Self {
        Self {
            id,
            firmware: Firmware::Advanced,
            resolutions: [DEFAULT_RESOLUTION; 3],
            limits: DeviceLimits::default(),
            input_mode: None,
            control_mode: None,
        }
    }

    /// The same cube with another firmware setting.
    pub fn with_firmware(mut self, firmware: Firmware) -> Self {
        self.firmware = firmware;
        self
    }

    fn limit(&self, field: &'static str, value: f64, range: Interval) -> Result<(), Error> {
        if range.contains(value) {
            Ok(())
        } else {
            Err(Error::Limit {
                id: self.id,
                field,
                value,
                min: range.min,
                max: range.max,
            })
        }
    }

    fn sign_dependent(&self, command: u8) -> Result<(), Error> {
        if self.firmware == Firmware::Unknown {
            Err(Error::FirmwareUnknown {
                id: self.id,
                command: Command(command),
            })
        } else {
            Ok(())
        }
    }

    /// Radians per wire tick of sensor `i` (0 motor 1, 1 motor 2, 2 shaft).
    pub fn rad_per_tick(&self, sensor: usize) -> f64 {
        units::rad_per_tick(self.resolutions[sensor.min(2)])
    }

    /// The range of motor `motor` (0 or 1) in wire ticks, within the wire's `i16`.
    pub fn motor_range_ticks(&self, motor: usize) -> [i32; 2] {
        let [lo, hi] = self.limits.motor_ticks[motor.min(1)];
        let (w0, w1) = (i32::from(i16::MIN) + 1, i32::from(i16::MAX));
        [lo.clamp(w0, w1), hi.clamp(w0, w1)]
    }

    /// The range of motor `motor` (0 or 1) in rad.
    pub fn motor_range_rad(&self, motor: usize) -> Interval {
        let [lo, hi] = self.motor_range_ticks(motor);
        let k = self.rad_per_tick(motor);
        Interval::new(f64::from(lo) * k, f64::from(hi) * k)
    }

    /// The largest preset `d_max` (rad): the max stiffness at motor 1's resolution.
    pub fn preset_max_rad(&self) -> f64 {
        f64::from(self.limits.max_stiffness_ticks.max(0)) * self.rad_per_tick(0)
    }

    /// The equilibrium range for SET_POS_STIFF (rad): both motors' ranges narrowed by `d_max`
    /// on each side, as the firmware clamps motor 1's (`[inf + max, sup − max]`), whatever the
    /// preset asked.
    pub fn equilibrium_range_rad(&self) -> Interval {
        let (a, b) = (self.motor_range_rad(0), self.motor_range_rad(1));
        let d = self.preset_max_rad();
        Interval::new(a.min.max(b.min) + d, a.max.min(b.max) - d)
    }

    /// Fill resolutions, limits and modes from the cube: GET_PARAM_LIST (slots 5-7, 11, 13) and
    /// GET_INFO ("Max stiffness", 3000 if missing). The firmware setting is left alone (see
    /// [`Info::firmware`]). Returns what was read.
    pub fn load_limits<T: Transport>(
        &mut self,
        bus: &mut Bus<T>,
    ) -> Result<(ParamList, Info), Error> {
        let params = self.get_param_list(bus)?;
        let info = self.get_info(bus)?;
        self.apply(&params, &info)?;
        Ok((params, info))
    }

    /// Take resolutions, limits and modes from a parameter list and an info text.
    pub fn apply(&mut self, params: &ParamList, info: &Info) -> Result<(), Error> {
        let id = self.id;
        let e = |problem| Error::ParamList { id, problem };
        self.resolutions = params.resolutions().map_err(e)?;
        self.input_mode = params.input_mode().ok();
        self.control_mode = params.control_mode().ok();
        let [i1, s1, i2, s2] = params.position_limits().map_err(e)?;
        self.limits.motor_ticks = [[i1, s1], [i2, s2]];
        self.limits.current_limit_ma = params.current_limit_ma().ok();
        self.limits.max_stiffness_ticks = info.max_stiffness_ticks_or_default();
        Ok(())
    }

    /// CMD_PING.
    pub fn ping<T: Transport>(&self, bus: &mut Bus<T>) -> Result<RequestStats, Error> {
        bus.request(self.id, &Request::Ping, self.firmware)
            .map(|(_, s)| s)
    }

    /// CMD_GET_INFO: the text, read until quiet, parsed.
    pub fn get_info<T: Transport>(&self, bus: &mut Bus<T>) -> Result<Info, Error> {
        bus.request_info(self.id, 0)
            .map(|(text, _)| Info::parse(&text))
    }

    /// CMD_GET_PARAM_LIST (index 0), parsed.
    pub fn get_param_list<T: Transport>(&self, bus: &mut Bus<T>) -> Result<ParamList, Error> {
        let (body, _) = bus.request_param_list(self.id)?;
        ParamList::parse(&body).map_err(|problem| Error::ParamList {
            id: self.id,
            problem,
        })
    }

    /// CMD_ACTIVATE: both motors on (`0x03`) or off. No reply; see [`get_activation`](Self::get_activation).
    pub fn activate<T: Transport>(&self, bus: &mut Bus<T>, on: bool) -> Result<(), Error> {
        bus.send(self.id, &Request::Activate(on)).map(drop)
    }

    /// Poll GET_ACTIVATE until the motors are on (`on`) or off, as the firmware applies
    /// CMD_ACTIVATE on its next control cycle (about 1 ms): up to 6 reads, 2 ms apart (the
    /// official Simulink block makes 5 tries; the pauses are on the bus's clock, [`Bus::wait`]).
    /// Returns the last activation byte read.
    pub fn wait_activation<T: Transport>(&self, bus: &mut Bus<T>, on: bool) -> Result<u8, Error> {
        let mut state = self.get_activation(bus)?;
        for _ in 0..5 {
            if (state & MOTORS_ON == MOTORS_ON) == on && (on || state == 0) {
                break;
            }
            bus.wait(Duration::from_millis(2));
            state = self.get_activation(bus)?;
        }
        Ok(state)
    }

    /// CMD_GET_ACTIVATE: the activation byte ([`MOTORS_ON`] = both on, 0 = off).
    pub fn get_activation<T: Transport>(&self, bus: &mut Bus<T>) -> Result<u8, Error> {
        match bus.request(self.id, &Request::GetActivate, self.firmware)? {
            (Reply::Activation(b), _) => Ok(b),
            _ => Err(self.unexpected(cmd::GET_ACTIVATE)),
        }
    }

    fn unexpected(&self, command: u8) -> Error {
        // `Reply::parse` only returns the variant of the request; kept as an error, not a
        // panic, for safety.
        Error::BadId {
            id: self.id,
            command: Command(command),
            reason: "the codec returned a reply of another kind",
        }
    }

    /// CMD_SET_INPUTS with motor angles (rad), checked against the motor ranges.
    pub fn set_motor_positions<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        motor_1_rad: f64,
        motor_2_rad: f64,
    ) -> Result<(), Error> {
        let ticks = self.motor_ticks_for(motor_1_rad, motor_2_rad)?;
        bus.send(self.id, &Request::SetInputs(ticks)).map(drop)
    }

    /// The wire ticks for motor angles (rad), checked against the motor ranges.
    pub fn motor_ticks_for(&self, motor_1_rad: f64, motor_2_rad: f64) -> Result<[i16; 2], Error> {
        self.limit("motor_1_rad", motor_1_rad, self.motor_range_rad(0))?;
        self.limit("motor_2_rad", motor_2_rad, self.motor_range_rad(1))?;
        let t = |rad: f64, m: usize| {
            units::rad_to_ticks(rad, self.resolutions[m]).ok_or(Error::Limit {
                id: self.id,
                field: if m == 0 { "motor_1_rad" } else { "motor_2_rad" },
                value: rad,
                min: self.motor_range_rad(m).min,
                max: self.motor_range_rad(m).max,
            })
        };
        let ticks = [t(motor_1_rad, 0)?, t(motor_2_rad, 1)?];
        self.check_motor_ticks(ticks)?;
        Ok(ticks)
    }

    fn check_motor_ticks(&self, ticks: [i16; 2]) -> Result<(), Error> {
        for (m, field) in [(0, "motor_1_ticks"), (1, "motor_2_ticks")] {
            let [lo, hi] = self.motor_range_ticks(m);
            self.limit(
                field,
                f64::from(ticks[m]),
                Interval::new(f64::from(lo), f64::from(hi)),
            )?;
        }
        Ok(())
    }

    /// CMD_SET_INPUTS with wire ticks, checked against the motor ranges.
    pub fn set_motor_ticks<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        ticks: [i16; 2],
    ) -> Result<(), Error> {
        self.check_motor_ticks(ticks)?;
        bus.send(self.id, &Request::SetInputs(ticks)).map(drop)
    }

    /// CMD_SET_POS_STIFF with the equilibrium (rad) and the preset as a fraction of the maximum
    /// (`stiffness_fraction` in [0, 1]; `d = fraction · d_max`), checked against
    /// [`equilibrium_range_rad`](Self::equilibrium_range_rad).
    pub fn set_position_and_preset<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        equilibrium_rad: f64,
        stiffness_fraction: f64,
    ) -> Result<(), Error> {
        let (position, stiffness) = self.pos_stiff_for(equilibrium_rad, stiffness_fraction)?;
        bus.send(
            self.id,
            &Request::SetPosStiff {
                position,
                stiffness,
            },
        )
        .map(drop)
    }

    /// The SET_POS_STIFF words for an equilibrium (rad) and a preset fraction, checked.
    pub fn pos_stiff_for(
        &self,
        equilibrium_rad: f64,
        stiffness_fraction: f64,
    ) -> Result<(i16, i16), Error> {
        self.limit(
            "stiffness_fraction",
            stiffness_fraction,
            Interval::new(0.0, 1.0),
        )?;
        let range = self.equilibrium_range_rad();
        self.limit("equilibrium_rad", equilibrium_rad, range)?;
        let bad = Error::Limit {
            id: self.id,
            field: "equilibrium_rad",
            value: equilibrium_rad,
            min: range.min,
            max: range.max,
        };
        let position = units::rad_to_ticks(equilibrium_rad, self.resolutions[0]).ok_or(bad)?;
        // In range by the check above; `None` only for NaN, already refused.
        let stiffness = units::stiffness_fraction_to_word(stiffness_fraction).unwrap_or(0);
        Ok((position, stiffness))
    }

    /// CMD_GET_MEASUREMENTS: motor 1, motor 2, shaft.
    pub fn get_measurements<T: Transport>(&self, bus: &mut Bus<T>) -> Result<Measurements, Error> {
        match bus.request(self.id, &Request::GetMeasurements, self.firmware)? {
            (Reply::Measurements(raw), _) => Ok(Measurements::from_ticks(raw, self.resolutions)),
            _ => Err(self.unexpected(cmd::GET_MEASUREMENTS)),
        }
    }

    /// CMD_GET_CURRENTS: motor currents.
    pub fn get_currents<T: Transport>(&self, bus: &mut Bus<T>) -> Result<Currents, Error> {
        match bus.request(self.id, &Request::GetCurrents, self.firmware)? {
            (Reply::Currents(raw_ma), _) => Ok(Currents {
                amps: [units::ma_to_a(raw_ma[0]), units::ma_to_a(raw_ma[1])],
                raw_ma,
            }),
            _ => Err(self.unexpected(cmd::GET_CURRENTS)),
        }
    }

    /// CMD_GET_INPUTS: the references the cube holds, sign corrected (refused when the
    /// firmware is unknown).
    pub fn get_inputs<T: Transport>(&self, bus: &mut Bus<T>) -> Result<Inputs, Error> {
        self.sign_dependent(cmd::GET_INPUTS)?;
        match bus.request(self.id, &Request::GetInputs, self.firmware)? {
            (Reply::Inputs(raw_ticks), _) => Ok(Inputs {
                motor_rad: [
                    units::ticks_to_rad(i32::from(raw_ticks[0]), self.resolutions[0]),
                    units::ticks_to_rad(i32::from(raw_ticks[1]), self.resolutions[1]),
                ],
                raw_ticks,
            }),
            _ => Err(self.unexpected(cmd::GET_INPUTS)),
        }
    }

    /// Write one parameter slot (no reply on the legacy firmwares; lives in RAM until
    /// [`store_params`](Self::store_params)). Refused while the motors are on (as V7 does),
    /// when a value is out of range, and for the offsets when the firmware is unknown. Updates
    /// this description's resolutions and limits when those slots are written.
    pub fn set_param<T: Transport>(
        &mut self,
        bus: &mut Bus<T>,
        value: &ParamValue,
    ) -> Result<(), Error> {
        if let Some((field, v, min, max)) = value.out_of_range() {
            return Err(Error::Limit {
                id: self.id,
                field,
                value: v,
                min,
                max,
            });
        }
        if value.slot() == slot::OFFSETS {
            self.sign_dependent(cmd::GET_PARAM_LIST)?;
        }
        if self.get_activation(bus)? & MOTORS_ON != 0 {
            return Err(Error::MotorsOn {
                id: self.id,
                operation: "setting a parameter",
            });
        }
        let bytes = value.to_bytes();
        bus.send(
            self.id,
            &Request::SetParam {
                index: value.slot(),
                value: &bytes,
            },
        )?;
        match *value {
            ParamValue::Resolutions(r) => self.resolutions = r,
            ParamValue::PositionLimits([i1, s1, i2, s2]) => {
                self.limits.motor_ticks = [[i1, s1], [i2, s2]]
            }
            ParamValue::CurrentLimit(c) => self.limits.current_limit_ma = Some(c),
            ParamValue::InputMode(m) => self.input_mode = Some(m),
            ParamValue::ControlMode(m) => self.control_mode = Some(m),
            _ => {}
        }
        Ok(())
    }

    /// CMD_SET_WATCHDOG: motors off after `period` without bus activity (20 ms … 5 s, in 20 ms
    /// steps; `None` = off). See [`watchdog_byte`].
    pub fn set_watchdog<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        period: Option<Duration>,
    ) -> Result<(), Error> {
        let byte = watchdog_byte(period).map_err(|(value, min, max)| Error::Limit {
            id: self.id,
            field: "watchdog_secs",
            value,
            min,
            max,
        })?;
        bus.send(self.id, &Request::SetWatchdog(byte)).map(drop)
    }

    /// CMD_SET_BAUDRATE: the cube switches at once (lost at reboot). Use ID 0 to switch every
    /// cube, then [`Bus::set_host_baud_rate`].
    pub fn set_baud_rate<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        baud: BaudRate,
    ) -> Result<(), Error> {
        bus.send(self.id, &Request::SetBaudrate(baud.divider()))
            .map(drop)
    }

    /// CMD_STORE_PARAMS: write the RAM parameters to EEPROM (answers with the old ID when the
    /// ID was changed). ACK_ERROR is [`Error::Nack`].
    pub fn store_params<T: Transport>(&self, bus: &mut Bus<T>) -> Result<(), Error> {
        self.ack(bus, &Request::StoreParams)
    }

    fn ack<T: Transport>(&self, bus: &mut Bus<T>, request: &Request<'_>) -> Result<(), Error> {
        if self.id == BROADCAST_ID {
            return Err(Error::BadId {
                id: self.id,
                command: Command(request.command()),
                reason: "every cube would answer a broadcast at once",
            });
        }
        bus.request(self.id, request, self.firmware).map(drop)
    }

    /// CMD_SET_ZEROS with raw offsets (wire ticks, the firmware's sign convention; refused when
    /// the firmware is unknown).
    pub fn set_zeros_raw<T: Transport>(
        &self,
        bus: &mut Bus<T>,
        offsets: [i16; 3],
    ) -> Result<(), Error> {
        self.sign_dependent(cmd::SET_ZEROS)?;
        self.ack(bus, &Request::SetZeros(offsets))
    }

    /// Make the present position read zero on all three sensors: with the motors off (checked),
    /// SET_ZEROS with zero offsets, GET_MEASUREMENTS (`w`, raw readings), then SET_ZEROS with
    /// the offsets that cancel them. Refused when the firmware is unknown. Returns the offsets
    /// sent; [`store_params`](Self::store_params) keeps them over a reboot.
    ///
    /// - ADV: the reading is `−(raw + off)` for the motors (`off = −v≪res`) and `raw + off` for
    ///   the shaft (`off = +v≪res`), so `v = −w` on all three.
    /// - Maker pro: the reading is `raw + off` with `off = +v≪res`, so `v = −w` as well.
    ///
    /// Both come out as qbAPI's documented "send −(current measurement)"; the per-firmware
    /// derivation is kept so that a firmware whose convention differs gets its own arm.
    pub fn set_zeros<T: Transport>(&self, bus: &mut Bus<T>) -> Result<[i16; 3], Error> {
        self.sign_dependent(cmd::SET_ZEROS)?;
        if self.get_activation(bus)? & MOTORS_ON != 0 {
            return Err(Error::MotorsOn {
                id: self.id,
                operation: "setting the zeros",
            });
        }
        self.ack(bus, &Request::SetZeros([0; 3]))?;
        // The firmware applies offsets at its next 1 kHz cycle and answers with the previous
        // cycle's reading: give it a few cycles.
        bus.wait(Duration::from_millis(10));
        let w = self.get_measurements(bus)?.raw_ticks;
        let offsets = match self.firmware {
            Firmware::Advanced | Firmware::MakerPro => w.map(i16::wrapping_neg),
            Firmware::Unknown => {
                return Err(Error::FirmwareUnknown {
                    id: self.id,
                    command: Command(cmd::SET_ZEROS),
                });
            }
        };
        self.ack(bus, &Request::SetZeros(offsets))?;
        Ok(offsets)
    }

    /// CMD_CALIBRATE: the max-stiffness calibration. The cube answers ACK_OK at once, then is
    /// **deaf** (RX interrupt off) while both motors step apart until a current exceeds 1 A;
    /// that preset becomes the new max stiffness (saved to EEPROM). Re-read
    /// [`load_limits`](Self::load_limits) afterwards. The motors move: only call this with the
    /// shaft free.
    pub fn calibrate<T: Transport>(&self, bus: &mut Bus<T>) -> Result<(), Error> {
        self.ack(bus, &Request::Calibrate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_bytes_follow_qbapi() {
        assert_eq!(watchdog_byte(None), Ok(0));
        assert_eq!(watchdog_byte(Some(Duration::ZERO)), Ok(0));
        // qbAPI: 500 cs → 250 (0xFA, fact sheet §5).
        assert_eq!(watchdog_byte(Some(Duration::from_secs(5))), Ok(250));
        assert_eq!(watchdog_byte(Some(Duration::from_millis(500))), Ok(25));
        assert!(watchdog_byte(Some(Duration::from_secs(6))).is_err());
        assert!(watchdog_byte(Some(Duration::from_millis(5))).is_err());
    }

    #[test]
    fn default_ranges_match_the_fact_sheet() {
        let d = Device::new(1);
        let r = d.motor_range_rad(0);
        assert!((r.max - 2.876).abs() < 1e-3, "{r:?}");
        assert!((d.preset_max_rad() - 0.5752).abs() < 1e-4);
        let e = d.equilibrium_range_rad();
        assert!((e.max - (2.876 - 0.5752)).abs() < 1e-3, "{e:?}");
        assert_eq!(d.motor_ticks_for(0.0, 0.0).ok(), Some([0, 0]));
        assert!(matches!(
            d.motor_ticks_for(3.0, 0.0),
            Err(Error::Limit {
                field: "motor_1_rad",
                ..
            })
        ));
        assert!(matches!(
            d.motor_ticks_for(0.0, f64::NAN),
            Err(Error::Limit {
                field: "motor_2_rad",
                ..
            })
        ));
        assert_eq!(d.pos_stiff_for(0.0, 0.5).ok(), Some((0, 16384)));
        assert!(matches!(
            d.pos_stiff_for(0.0, 1.5),
            Err(Error::Limit {
                field: "stiffness_fraction",
                ..
            })
        ));
        assert!(matches!(
            d.pos_stiff_for(2.5, 0.5),
            Err(Error::Limit {
                field: "equilibrium_rad",
                ..
            })
        ));
    }
}
