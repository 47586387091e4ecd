//! The parameter list (`CMD_GET_PARAM_LIST`, fact sheet §4.4): parse the long reply, encode a
//! set.
//!
//! Reply body (index 0): `0x0C`, the number of slots `n`, then `n` slots of 50 bytes; slot `k`
//! (1-based) starts at body offset `2 + 50·(k − 1)` and holds a type code, a value count, the
//! values big-endian, and an ASCII label (flag entries add a menu count after the label). Three
//! 150-byte menu texts, padding and the checksum follow: `50·n + 501` bytes (1151 for the ADV's
//! 13 slots).
//!
//! | k | meaning | values |
//! |---|---|---|
//! | 1 | device ID | u8 |
//! | 2 | position PID P, I, D | f32 ×3 |
//! | 3 | current PID | f32 ×3 |
//! | 4 | startup activation | flag |
//! | 5 | input mode | flag |
//! | 6 | control mode | flag |
//! | 7 | resolutions (shift per sensor) | u8 ×3 |
//! | 8 | measurement offsets (wire ticks; signs differ by firmware) | i16 ×3 |
//! | 9 | multipliers | f32 ×3 |
//! | 10 | position limit on/off | flag |
//! | 11 | limits `[inf1, sup1, inf2, sup2]` (wire ticks) | i32 ×4 |
//! | 12 | max steps `[neg, pos]` | i32 ×2 |
//! | 13 | current limit (mA) | i16 |
//!
//! Values are decoded by what each known slot holds (the table above), not by the type code
//! byte, whose numbering (assumed flag 0, i8 1, u8 2, i16 3, u16 4, i32 5, u32 6, f32 7,
//! f64 8, string 9) is only used for slots beyond 13. The maximum stiffness is **not** in the
//! list: it comes from GET_INFO's "Max stiffness:" line and only `CMD_CALIBRATE` changes it.
//!
//! Setting slot `k`: `0x0C, k (u16), value bytes (BE)`. The legacy qbmove firmwares send no
//! reply to a set, and the change lives in RAM until `CMD_STORE_PARAMS`.

/// Why a parameter list could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParamError {
    /// The body is shorter than its layout needs.
    #[error("body of {len} bytes is too short: {need} needed for {what}")]
    TooShort {
        /// Body bytes.
        len: usize,
        /// Bytes needed.
        need: usize,
        /// For what.
        what: &'static str,
    },
    /// The body does not start with the GET_PARAM_LIST echo.
    #[error("body starts with 0x{got:02X}, not the GET_PARAM_LIST echo 0x0C")]
    NotParamList {
        /// The first byte.
        got: u8,
    },
    /// A slot the caller asked for is not in the list.
    #[error("slot {slot} is not in the list ({count} slots)")]
    MissingSlot {
        /// The slot.
        slot: u16,
        /// Slots in the list.
        count: usize,
    },
    /// A slot holds another number of values than its meaning needs.
    #[error("slot {slot} holds {got} values, {expected} expected")]
    WrongCount {
        /// The slot.
        slot: u16,
        /// Values expected.
        expected: usize,
        /// Values found.
        got: usize,
    },
}

/// Bytes per slot.
pub const SLOT_BYTES: usize = 50;
/// Body offset of slot 1.
pub const FIRST_SLOT: usize = 2;

/// Slot numbers (1-based list positions) of the qbmove parameters.
#[allow(missing_docs)]
pub mod slot {
    pub const ID: u16 = 1;
    pub const POSITION_PID: u16 = 2;
    pub const CURRENT_PID: u16 = 3;
    pub const STARTUP_ACTIVATION: u16 = 4;
    pub const INPUT_MODE: u16 = 5;
    pub const CONTROL_MODE: u16 = 6;
    pub const RESOLUTIONS: u16 = 7;
    pub const OFFSETS: u16 = 8;
    pub const MULTIPLIERS: u16 = 9;
    pub const POSITION_LIMIT_ENABLED: u16 = 10;
    pub const POSITION_LIMITS: u16 = 11;
    pub const MAX_STEPS: u16 = 12;
    pub const CURRENT_LIMIT: u16 = 13;
}

/// Bytes per value of known slot `k`, or from the type code for unknown ones.
fn value_size(slot: u16, type_code: u8) -> usize {
    match slot {
        slot::ID
        | slot::STARTUP_ACTIVATION
        | slot::INPUT_MODE
        | slot::CONTROL_MODE
        | slot::RESOLUTIONS
        | slot::POSITION_LIMIT_ENABLED => 1,
        slot::OFFSETS | slot::CURRENT_LIMIT => 2,
        slot::POSITION_PID
        | slot::CURRENT_PID
        | slot::MULTIPLIERS
        | slot::POSITION_LIMITS
        | slot::MAX_STEPS => 4,
        _ => match type_code {
            3 | 4 => 2,
            5..=7 => 4,
            8 => 8,
            _ => 1,
        },
    }
}

/// One slot of the list, as received.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamSlot {
    /// 1-based slot number.
    pub index: u16,
    /// The type code byte as sent.
    pub type_code: u8,
    /// Number of values.
    pub count: u8,
    /// The values' bytes (big-endian), `count × size`.
    pub values: Vec<u8>,
    /// The label text (e.g. `"11 - Pos. limits [inf, sup]:"`).
    pub label: String,
}

impl ParamSlot {
    fn take<const N: usize>(&self, expected: usize) -> Result<Vec<[u8; N]>, ParamError> {
        if usize::from(self.count) != expected || self.values.len() < expected * N {
            return Err(ParamError::WrongCount {
                slot: self.index,
                expected,
                got: usize::from(self.count),
            });
        }
        Ok(self
            .values
            .chunks_exact(N)
            .take(expected)
            .map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                a
            })
            .collect())
    }
}

/// A parsed parameter list. See the [module docs](self).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamList {
    /// Every slot, in order (slot `k` at position `k − 1`).
    pub slots: Vec<ParamSlot>,
}

impl ParamList {
    /// Parse a GET_PARAM_LIST reply body (from the `0x0C` echo; the checksum, menus and padding
    /// after the slots are not needed).
    pub fn parse(body: &[u8]) -> Result<Self, ParamError> {
        if body.len() < FIRST_SLOT {
            return Err(ParamError::TooShort {
                len: body.len(),
                need: FIRST_SLOT,
                what: "the header",
            });
        }
        if body[0] != crate::codec::cmd::GET_PARAM_LIST {
            return Err(ParamError::NotParamList { got: body[0] });
        }
        let n = usize::from(body[1]);
        let need = FIRST_SLOT + SLOT_BYTES * n;
        if body.len() < need {
            return Err(ParamError::TooShort {
                len: body.len(),
                need,
                what: "the slots",
            });
        }
        let slots = (0..n)
            .map(|i| {
                let index = (i + 1) as u16;
                let s = &body[FIRST_SLOT + SLOT_BYTES * i..FIRST_SLOT + SLOT_BYTES * (i + 1)];
                let (type_code, count) = (s[0], s[1]);
                let size = value_size(index, type_code);
                let end = (2 + usize::from(count) * size).min(SLOT_BYTES);
                let label: String = s[end..]
                    .iter()
                    .take_while(|&&b| b != 0)
                    .filter(|b| b.is_ascii() && !b.is_ascii_control())
                    .map(|&b| char::from(b))
                    .collect();
                ParamSlot {
                    index,
                    type_code,
                    count,
                    values: s[2..end].to_vec(),
                    label: label.trim().to_owned(),
                }
            })
            .collect();
        Ok(Self { slots })
    }

    /// Slot `k` (1-based).
    pub fn slot(&self, k: u16) -> Result<&ParamSlot, ParamError> {
        usize::from(k)
            .checked_sub(1)
            .and_then(|i| self.slots.get(i))
            .ok_or(ParamError::MissingSlot {
                slot: k,
                count: self.slots.len(),
            })
    }

    fn u8s<const C: usize>(&self, k: u16) -> Result<[u8; C], ParamError> {
        let v = self.slot(k)?.take::<1>(C)?;
        let mut out = [0u8; C];
        for (o, b) in out.iter_mut().zip(v) {
            *o = b[0];
        }
        Ok(out)
    }

    fn f32s(&self, k: u16) -> Result<[f32; 3], ParamError> {
        let v = self.slot(k)?.take::<4>(3)?;
        Ok([
            f32::from_be_bytes(v[0]),
            f32::from_be_bytes(v[1]),
            f32::from_be_bytes(v[2]),
        ])
    }

    fn i32s<const C: usize>(&self, k: u16) -> Result<[i32; C], ParamError> {
        let v = self.slot(k)?.take::<4>(C)?;
        let mut out = [0i32; C];
        for (o, b) in out.iter_mut().zip(v) {
            *o = i32::from_be_bytes(b);
        }
        Ok(out)
    }

    /// Slot 1: the device ID.
    pub fn id(&self) -> Result<u8, ParamError> {
        Ok(self.u8s::<1>(slot::ID)?[0])
    }
    /// Slot 2: position PID gains `[P, I, D]`.
    pub fn position_pid(&self) -> Result<[f32; 3], ParamError> {
        self.f32s(slot::POSITION_PID)
    }
    /// Slot 3: current PID gains `[P, I, D]`.
    pub fn current_pid(&self) -> Result<[f32; 3], ParamError> {
        self.f32s(slot::CURRENT_PID)
    }
    /// Slot 4: whether the motors switch on at power-up.
    pub fn startup_activation(&self) -> Result<bool, ParamError> {
        Ok(self.u8s::<1>(slot::STARTUP_ACTIVATION)?[0] != 0)
    }
    /// Slot 5: input mode (0 = commands from the bus).
    pub fn input_mode(&self) -> Result<u8, ParamError> {
        Ok(self.u8s::<1>(slot::INPUT_MODE)?[0])
    }
    /// Slot 6: control mode (0 = position, 1 PWM, 2 current, 3 current + position,
    /// 4 deflection, 5 deflection + current).
    pub fn control_mode(&self) -> Result<u8, ParamError> {
        Ok(self.u8s::<1>(slot::CONTROL_MODE)?[0])
    }
    /// Slot 7: resolution shift per sensor (motor 1, motor 2, shaft).
    pub fn resolutions(&self) -> Result<[u8; 3], ParamError> {
        self.u8s::<3>(slot::RESOLUTIONS)
    }
    /// Slot 8: measurement offsets (wire ticks, as the firmware reports them).
    pub fn offsets(&self) -> Result<[i16; 3], ParamError> {
        let v = self.slot(slot::OFFSETS)?.take::<2>(3)?;
        Ok([
            i16::from_be_bytes(v[0]),
            i16::from_be_bytes(v[1]),
            i16::from_be_bytes(v[2]),
        ])
    }
    /// Slot 9: measurement multipliers.
    pub fn multipliers(&self) -> Result<[f32; 3], ParamError> {
        self.f32s(slot::MULTIPLIERS)
    }
    /// Slot 10: whether the firmware clamps references to the position limits.
    pub fn position_limit_enabled(&self) -> Result<bool, ParamError> {
        Ok(self.u8s::<1>(slot::POSITION_LIMIT_ENABLED)?[0] != 0)
    }
    /// Slot 11: position limits `[inf1, sup1, inf2, sup2]` (wire ticks).
    pub fn position_limits(&self) -> Result<[i32; 4], ParamError> {
        self.i32s::<4>(slot::POSITION_LIMITS)
    }
    /// Slot 12: max steps per cycle `[neg, pos]`.
    pub fn max_steps(&self) -> Result<[i32; 2], ParamError> {
        self.i32s::<2>(slot::MAX_STEPS)
    }
    /// Slot 13: current limit (mA).
    pub fn current_limit_ma(&self) -> Result<i16, ParamError> {
        let v = self.slot(slot::CURRENT_LIMIT)?.take::<2>(1)?;
        Ok(i16::from_be_bytes(v[0]))
    }
}

/// A value to write into one slot (`CMD_GET_PARAM_LIST` with index `k > 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamValue {
    /// Slot 1: the device ID (1 … 254; takes effect after STORE_PARAMS, which answers with the
    /// old ID).
    Id(u8),
    /// Slot 2: position PID `[P, I, D]`.
    PositionPid([f32; 3]),
    /// Slot 3: current PID `[P, I, D]`.
    CurrentPid([f32; 3]),
    /// Slot 4: motors on at power-up (written as 0x03 / 0x00, the ACTIVATE byte).
    StartupActivation(bool),
    /// Slot 5: input mode.
    InputMode(u8),
    /// Slot 6: control mode.
    ControlMode(u8),
    /// Slot 7: resolution shifts (0 … 8).
    Resolutions([u8; 3]),
    /// Slot 8: measurement offsets (wire ticks; the sign convention is the firmware's).
    Offsets([i16; 3]),
    /// Slot 9: multipliers.
    Multipliers([f32; 3]),
    /// Slot 10: position limiting on/off.
    PositionLimitEnabled(bool),
    /// Slot 11: `[inf1, sup1, inf2, sup2]` (wire ticks).
    PositionLimits([i32; 4]),
    /// Slot 12: `[neg, pos]`.
    MaxSteps([i32; 2]),
    /// Slot 13: current limit (mA).
    CurrentLimit(i16),
}

impl ParamValue {
    /// The slot it writes.
    pub const fn slot(&self) -> u16 {
        match self {
            ParamValue::Id(_) => slot::ID,
            ParamValue::PositionPid(_) => slot::POSITION_PID,
            ParamValue::CurrentPid(_) => slot::CURRENT_PID,
            ParamValue::StartupActivation(_) => slot::STARTUP_ACTIVATION,
            ParamValue::InputMode(_) => slot::INPUT_MODE,
            ParamValue::ControlMode(_) => slot::CONTROL_MODE,
            ParamValue::Resolutions(_) => slot::RESOLUTIONS,
            ParamValue::Offsets(_) => slot::OFFSETS,
            ParamValue::Multipliers(_) => slot::MULTIPLIERS,
            ParamValue::PositionLimitEnabled(_) => slot::POSITION_LIMIT_ENABLED,
            ParamValue::PositionLimits(_) => slot::POSITION_LIMITS,
            ParamValue::MaxSteps(_) => slot::MAX_STEPS,
            ParamValue::CurrentLimit(_) => slot::CURRENT_LIMIT,
        }
    }

    /// The value bytes, big-endian.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16);
        match *self {
            ParamValue::Id(v) | ParamValue::InputMode(v) | ParamValue::ControlMode(v) => {
                out.push(v)
            }
            ParamValue::StartupActivation(on) => out.push(if on { 0x03 } else { 0x00 }),
            ParamValue::PositionLimitEnabled(on) => out.push(u8::from(on)),
            ParamValue::PositionPid(v) | ParamValue::CurrentPid(v) | ParamValue::Multipliers(v) => {
                v.iter()
                    .for_each(|x| out.extend_from_slice(&x.to_be_bytes()))
            }
            ParamValue::Resolutions(v) => out.extend_from_slice(&v),
            ParamValue::Offsets(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            ParamValue::PositionLimits(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            ParamValue::MaxSteps(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            ParamValue::CurrentLimit(v) => out.extend_from_slice(&v.to_be_bytes()),
        }
        out
    }

    /// The first field outside its range: `(field, value, min, max)`.
    pub fn out_of_range(&self) -> Option<(&'static str, f64, f64, f64)> {
        let bad = |field, v: f64, min: f64, max: f64| {
            (!(min..=max).contains(&v)).then_some((field, v, min, max))
        };
        match *self {
            ParamValue::Id(v) => bad("id", f64::from(v), 1.0, 254.0),
            ParamValue::Resolutions(r) => r
                .iter()
                .find_map(|&v| bad("resolution", f64::from(v), 0.0, 8.0)),
            ParamValue::ControlMode(v) => bad("control_mode", f64::from(v), 0.0, 5.0),
            ParamValue::PositionLimits([i1, s1, i2, s2]) => {
                let lim = f64::from(i16::MAX);
                [
                    ("limit_inf_1_ticks", i1),
                    ("limit_sup_1_ticks", s1),
                    ("limit_inf_2_ticks", i2),
                    ("limit_sup_2_ticks", s2),
                ]
                .iter()
                .find_map(|&(f, v)| bad(f, f64::from(v), -lim, lim))
                .or_else(|| bad("limit_sup_1_ticks", f64::from(s1), f64::from(i1), lim))
                .or_else(|| bad("limit_sup_2_ticks", f64::from(s2), f64::from(i2), lim))
            }
            ParamValue::CurrentLimit(v) => {
                bad("current_limit_ma", f64::from(v), 0.0, f64::from(i16::MAX))
            }
            ParamValue::PositionPid(v) | ParamValue::CurrentPid(v) | ParamValue::Multipliers(v) => {
                v.iter().find_map(|&x| {
                    (!x.is_finite()).then_some(("gain", f64::from(x), f64::MIN, f64::MAX))
                })
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{MAX_FRAME, Request};

    /// A 13-slot ADV body as the firmware builds it.
    pub(crate) fn adv_body() -> Vec<u8> {
        let mut b = vec![0u8; 1151];
        b[0] = 0x0C;
        b[1] = 13;
        let mut put = |k: usize, ty: u8, vals: &[u8], count: u8, label: &str| {
            let o = 2 + 50 * (k - 1);
            b[o] = ty;
            b[o + 1] = count;
            b[o + 2..o + 2 + vals.len()].copy_from_slice(vals);
            let l = o + 2 + vals.len();
            b[l..l + label.len()].copy_from_slice(label.as_bytes());
        };
        put(1, 2, &[7], 1, "1 - Device ID:");
        let pid: Vec<u8> = [-0.1f32, 0.0, -0.8]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        put(2, 7, &pid, 3, "2 - Position PID [P, I, D]:");
        put(7, 2, &[1, 1, 2], 3, "7 - Resolutions:");
        let off: Vec<u8> = [10i16, -20, 30]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        put(8, 3, &off, 3, "8 - Measurement Offsets:");
        put(10, 0, &[1], 1, "10 - Pos. limit active: YES");
        let lim: Vec<u8> = [-15000i32, 15000, -14000, 14500]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        put(11, 5, &lim, 4, "11 - Pos. limits [inf, sup]:");
        put(13, 3, &1500i16.to_be_bytes(), 1, "13 - Current limit:");
        let n = b.len();
        b[n - 1] = crate::codec::checksum(b[0], &b[1..n - 1]);
        b
    }

    #[test]
    fn parses_the_adv_list() {
        let p = ParamList::parse(&adv_body()).expect("parses");
        assert_eq!(p.slots.len(), 13);
        assert_eq!(p.id(), Ok(7));
        assert_eq!(p.position_pid(), Ok([-0.1, 0.0, -0.8]));
        assert_eq!(p.resolutions(), Ok([1, 1, 2]));
        assert_eq!(p.offsets(), Ok([10, -20, 30]));
        assert_eq!(p.position_limit_enabled(), Ok(true));
        assert_eq!(p.position_limits(), Ok([-15000, 15000, -14000, 14500]));
        assert_eq!(p.current_limit_ma(), Ok(1500));
        assert_eq!(
            p.slot(11).expect("slot").label,
            "11 - Pos. limits [inf, sup]:"
        );
        assert_eq!(
            p.slot(14),
            Err(ParamError::MissingSlot {
                slot: 14,
                count: 13
            })
        );
        // Slot 3 was left empty: count 0.
        assert_eq!(
            p.current_pid(),
            Err(ParamError::WrongCount {
                slot: 3,
                expected: 3,
                got: 0
            })
        );
        assert!(matches!(
            ParamList::parse(&adv_body()[..300]),
            Err(ParamError::TooShort { .. })
        ));
        assert_eq!(
            ParamList::parse(&[0x0D, 0]),
            Err(ParamError::NotParamList { got: 0x0D })
        );
    }

    fn frame(v: ParamValue) -> Vec<u8> {
        let bytes = v.to_bytes();
        let mut out = [0u8; MAX_FRAME];
        let n = Request::SetParam {
            index: v.slot(),
            value: &bytes,
        }
        .encode(1, &mut out)
        .expect("fits");
        out[..n].to_vec()
    }

    /// The fact sheet's §5 set-param frames.
    #[test]
    fn set_frames_match_the_golden_bytes() {
        assert_eq!(
            frame(ParamValue::Id(2)),
            [0x3A, 0x3A, 0x01, 0x05, 0x0C, 0x00, 0x01, 0x02, 0x0F]
        );
        assert_eq!(
            frame(ParamValue::PositionPid([0.1, 0.0, 0.8])),
            [
                0x3A, 0x3A, 0x01, 0x10, 0x0C, 0x00, 0x02, 0x3D, 0xCC, 0xCC, 0xCD, 0x00, 0x00, 0x00,
                0x00, 0x3F, 0x4C, 0xCC, 0xCD, 0x8C
            ]
        );
        assert_eq!(
            ParamValue::PositionLimits([-1, 2, -3, 4]).to_bytes().len(),
            16
        );
    }

    #[test]
    fn ranges_are_checked() {
        assert_eq!(
            ParamValue::Id(0).out_of_range(),
            Some(("id", 0.0, 1.0, 254.0))
        );
        assert_eq!(ParamValue::Id(5).out_of_range(), None);
        assert!(ParamValue::Resolutions([1, 9, 1]).out_of_range().is_some());
        assert!(
            ParamValue::PositionLimits([100, -100, -5, 5])
                .out_of_range()
                .is_some()
        );
        assert!(
            ParamValue::PositionLimits([-15000, 15000, -15000, 15000])
                .out_of_range()
                .is_none()
        );
        assert!(
            ParamValue::PositionPid([f32::NAN, 0.0, 0.0])
                .out_of_range()
                .is_some()
        );
    }
}
