//! The qbmove frame codec: pure, `no_std`, allocation-free.
//!
//! Wire layout (fact sheet §2), host → device and device → host alike:
//!
//! | byte | value |
//! |---|---|
//! | 0, 1 | `0x3A 0x3A` (`"::"`) |
//! | 2 | device ID (0 = broadcast, host → device only) |
//! | 3 | LEN = 1 (command) + N (payload) + 1 (checksum) |
//! | 4 | command (in replies: the command echoed, or an ACK value) |
//! | 5 … 4+N | payload, multi-byte values big-endian |
//! | 5+N | XOR of bytes 4 … 4+N |
//!
//! [`Request`] is the one vocabulary of requests, shared by the host driver and the virtual
//! firmware (vsa-sim): [`Request::encode`] writes every request the qbmove firmwares (ADV, maker
//! pro) handle, [`Request::parse`] (and [`Request::from_frame`]) reads them back, field by field
//! as the firmware reads them;
//! [`Decoder`] parses a byte stream into [`Frame`]s, checking header, LEN (2 … 128, as the
//! firmware does) and checksum, and resynchronizes after garbage, truncation or corruption by
//! rescanning from the byte after a failed start. [`Reply`] interprets a frame as the answer to a
//! given request, with the firmware quirks of fact sheet §4.1.

use core::fmt;

/// Frame start, `"::"`.
pub const START: [u8; 2] = [0x3A, 0x3A];
/// Broadcast ID: every cube accepts it (use only for commands without a reply).
pub const BROADCAST_ID: u8 = 0;
/// Largest LEN the firmware accepts (it drops `LEN ≤ 1` and `LEN > 128`).
pub const MAX_LEN: usize = 128;
/// Largest payload: LEN minus the command and checksum bytes.
pub const MAX_PAYLOAD: usize = MAX_LEN - 2;
/// Largest encoded frame (`"::"`, ID, LEN, then LEN bytes).
pub const MAX_FRAME: usize = 4 + MAX_LEN;

/// Command codes (qbAPI `commands.h`, fact sheet §3) of the commands the qbmove firmware handles.
#[allow(missing_docs)]
pub mod cmd {
    pub const PING: u8 = 0;
    pub const SET_ZEROS: u8 = 1;
    pub const STORE_PARAMS: u8 = 3;
    pub const STORE_DEFAULT_PARAMS: u8 = 4;
    pub const RESTORE_PARAMS: u8 = 5;
    pub const GET_INFO: u8 = 6;
    pub const BOOTLOADER: u8 = 9;
    pub const INIT_MEM: u8 = 10;
    pub const CALIBRATE: u8 = 11;
    pub const GET_PARAM_LIST: u8 = 12;
    pub const ACTIVATE: u8 = 128;
    pub const GET_ACTIVATE: u8 = 129;
    pub const SET_INPUTS: u8 = 130;
    pub const GET_INPUTS: u8 = 131;
    pub const GET_MEASUREMENTS: u8 = 132;
    pub const GET_CURRENTS: u8 = 133;
    pub const GET_CURR_AND_MEAS: u8 = 134;
    pub const SET_POS_STIFF: u8 = 135;
    pub const GET_VELOCITIES: u8 = 137;
    pub const GET_COUNTERS: u8 = 138;
    pub const SET_WATCHDOG: u8 = 143;
    pub const SET_BAUDRATE: u8 = 144;

    /// The qbAPI name (without the `CMD_` prefix) of a command the qbmove firmware handles, or
    /// `None` for any other byte.
    pub const fn name(command: u8) -> Option<&'static str> {
        Some(match command {
            PING => "PING",
            SET_ZEROS => "SET_ZEROS",
            STORE_PARAMS => "STORE_PARAMS",
            STORE_DEFAULT_PARAMS => "STORE_DEFAULT_PARAMS",
            RESTORE_PARAMS => "RESTORE_PARAMS",
            GET_INFO => "GET_INFO",
            BOOTLOADER => "BOOTLOADER",
            INIT_MEM => "INIT_MEM",
            CALIBRATE => "CALIBRATE",
            GET_PARAM_LIST => "GET_PARAM_LIST",
            ACTIVATE => "ACTIVATE",
            GET_ACTIVATE => "GET_ACTIVATE",
            SET_INPUTS => "SET_INPUTS",
            GET_INPUTS => "GET_INPUTS",
            GET_MEASUREMENTS => "GET_MEASUREMENTS",
            GET_CURRENTS => "GET_CURRENTS",
            GET_CURR_AND_MEAS => "GET_CURR_AND_MEAS",
            SET_POS_STIFF => "SET_POS_STIFF",
            GET_VELOCITIES => "GET_VELOCITIES",
            GET_COUNTERS => "GET_COUNTERS",
            SET_WATCHDOG => "SET_WATCHDOG",
            SET_BAUDRATE => "SET_BAUDRATE",
            _ => return None,
        })
    }
}

/// Acknowledgement values: `ACK_ERROR = 0`, `ACK_OK = 1` (there is no NACK).
pub const ACK_OK: u8 = 1;
/// See [`ACK_OK`].
pub const ACK_ERROR: u8 = 0;

/// `CMD_SET_BAUDRATE` divider byte for 2 Mbaud (any value but 13 selects it).
pub const BAUD_DIVIDER_2M: u8 = 3;
/// `CMD_SET_BAUDRATE` divider byte for 460.8 kbaud.
pub const BAUD_DIVIDER_460K8: u8 = 13;

/// How a request is answered (fact sheet §4.1): this decides how the bus reads after writing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyKind {
    /// No reply at all (set-type commands).
    None,
    /// A frame echoing the command.
    Frame,
    /// An ACK frame `:: id 02 vv vv` (does not echo the command; ACK_ERROR equals a ping reply).
    Ack,
    /// Raw, unframed ASCII (GET_INFO): read until the line goes quiet.
    Text,
    /// A long frame whose LEN byte is wrong (GET_PARAM_LIST, index 0: LEN = 1151 mod 256): read
    /// until the line goes quiet.
    LongFrame,
}

/// Every request the qbmove firmware handles. Values are the wire's (ticks, mA, raw bytes):
/// conversion to SI happens in [`crate::units`] and the device API.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request<'a> {
    /// `CMD_PING`.
    Ping,
    /// `CMD_SET_ZEROS` with one offset per sensor (qbAPI sends 3).
    SetZeros([i16; 3]),
    /// `CMD_STORE_PARAMS`.
    StoreParams,
    /// `CMD_STORE_DEFAULT_PARAMS`.
    StoreDefaultParams,
    /// `CMD_RESTORE_PARAMS`.
    RestoreParams,
    /// `CMD_GET_INFO` with the info type (0 = all; the only one the qbmove handles).
    GetInfo(u16),
    /// `CMD_BOOTLOADER`.
    Bootloader,
    /// `CMD_INIT_MEM`.
    InitMem,
    /// `CMD_CALIBRATE` (max-stiffness calibration; the cube is deaf until done).
    Calibrate,
    /// `CMD_GET_PARAM_LIST` with index 0: the whole list.
    GetParamList,
    /// `CMD_GET_PARAM_LIST` with index `k > 0` followed by the value bytes (big-endian): set
    /// list slot `k`. The legacy qbmove firmware sends no reply.
    SetParam {
        /// 1-based list slot (fact sheet §4.4).
        index: u16,
        /// The value(s), already big-endian.
        value: &'a [u8],
    },
    /// `CMD_ACTIVATE`: both motors on (`0x03`) or off (`0x00`).
    Activate(bool),
    /// `CMD_ACTIVATE` with any other byte (the driver never sends one): the firmware powers
    /// both motors for any nonzero byte, and GET_ACTIVATE reports the byte as sent.
    /// [`Request::parse`] reads `0x03` and `0x00` as [`Request::Activate`].
    ActivateRaw(u8),
    /// `CMD_GET_ACTIVATE`.
    GetActivate,
    /// `CMD_SET_INPUTS`: motor references (wire ticks in position mode).
    SetInputs([i16; 2]),
    /// `CMD_GET_INPUTS`.
    GetInputs,
    /// `CMD_GET_MEASUREMENTS`.
    GetMeasurements,
    /// `CMD_GET_CURRENTS`.
    GetCurrents,
    /// `CMD_GET_CURR_AND_MEAS`.
    GetCurrAndMeas,
    /// `CMD_SET_POS_STIFF`: equilibrium (wire ticks) and stiffness (32767 = full preset).
    SetPosStiff {
        /// Equilibrium (wire ticks).
        position: i16,
        /// Preset as `stiffness/32768` of the maximum.
        stiffness: i16,
    },
    /// `CMD_GET_VELOCITIES` (unusable on the qbmove firmwares, fact sheet §4.1).
    GetVelocities,
    /// `CMD_GET_COUNTERS` (ADV only).
    GetCounters,
    /// `CMD_SET_WATCHDOG` with the byte the firmware takes (2 cs units; 0 = off; ≤ 250).
    SetWatchdog(u8),
    /// `CMD_SET_BAUDRATE` with the divider byte ([`BAUD_DIVIDER_2M`], [`BAUD_DIVIDER_460K8`]).
    SetBaudrate(u8),
}

/// Why a request could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall {
        /// Bytes needed.
        required: usize,
        /// Bytes given.
        available: usize,
    },
    /// The payload does not fit one frame (LEN ≤ 128).
    PayloadTooLong {
        /// Payload bytes.
        len: usize,
        /// The largest allowed.
        max: usize,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::BufferTooSmall {
                required,
                available,
            } => write!(
                f,
                "buffer too small: {required} bytes needed, {available} given"
            ),
            EncodeError::PayloadTooLong { len, max } => {
                write!(f, "payload of {len} bytes exceeds the frame limit of {max}")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// Why bytes are not a request the qbmove firmware handles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParseError {
    /// There is no command byte.
    Empty,
    /// A command the qbmove firmware does not handle (it ignores it and sends nothing).
    UnknownCommand {
        /// The command byte.
        command: u8,
    },
    /// Fewer payload bytes than the command's fields take.
    TooShort {
        /// The command byte.
        command: u8,
        /// Payload bytes its fields take.
        needed: usize,
        /// Payload bytes given.
        got: usize,
    },
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ParseError::Empty => write!(f, "empty request: no command byte"),
            ParseError::UnknownCommand { command } => write!(
                f,
                "command {command} is not one the qbmove firmware handles"
            ),
            ParseError::TooShort {
                command,
                needed,
                got,
            } => write!(
                f,
                "{} ({command}) request has {got} payload bytes, its fields take {needed}",
                cmd::name(command).unwrap_or("unknown")
            ),
        }
    }
}

impl core::error::Error for ParseError {}

/// A small stack buffer for payloads.
struct Payload {
    bytes: [u8; MAX_PAYLOAD],
    len: usize,
}

impl Payload {
    fn new() -> Self {
        Self {
            bytes: [0; MAX_PAYLOAD],
            len: 0,
        }
    }
    fn push(&mut self, b: &[u8]) -> Result<(), EncodeError> {
        let end = self.len + b.len();
        if end > MAX_PAYLOAD {
            return Err(EncodeError::PayloadTooLong {
                len: end,
                max: MAX_PAYLOAD,
            });
        }
        self.bytes[self.len..end].copy_from_slice(b);
        self.len = end;
        Ok(())
    }
    fn as_slice(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

impl Request<'_> {
    /// The command byte.
    pub const fn command(&self) -> u8 {
        match self {
            Request::Ping => cmd::PING,
            Request::SetZeros(_) => cmd::SET_ZEROS,
            Request::StoreParams => cmd::STORE_PARAMS,
            Request::StoreDefaultParams => cmd::STORE_DEFAULT_PARAMS,
            Request::RestoreParams => cmd::RESTORE_PARAMS,
            Request::GetInfo(_) => cmd::GET_INFO,
            Request::Bootloader => cmd::BOOTLOADER,
            Request::InitMem => cmd::INIT_MEM,
            Request::Calibrate => cmd::CALIBRATE,
            Request::GetParamList | Request::SetParam { .. } => cmd::GET_PARAM_LIST,
            Request::Activate(_) | Request::ActivateRaw(_) => cmd::ACTIVATE,
            Request::GetActivate => cmd::GET_ACTIVATE,
            Request::SetInputs(_) => cmd::SET_INPUTS,
            Request::GetInputs => cmd::GET_INPUTS,
            Request::GetMeasurements => cmd::GET_MEASUREMENTS,
            Request::GetCurrents => cmd::GET_CURRENTS,
            Request::GetCurrAndMeas => cmd::GET_CURR_AND_MEAS,
            Request::SetPosStiff { .. } => cmd::SET_POS_STIFF,
            Request::GetVelocities => cmd::GET_VELOCITIES,
            Request::GetCounters => cmd::GET_COUNTERS,
            Request::SetWatchdog(_) => cmd::SET_WATCHDOG,
            Request::SetBaudrate(_) => cmd::SET_BAUDRATE,
        }
    }

    /// How the firmware answers this request.
    pub const fn reply_kind(&self) -> ReplyKind {
        match self {
            Request::Ping
            | Request::GetActivate
            | Request::GetInputs
            | Request::GetMeasurements
            | Request::GetCurrents
            | Request::GetCurrAndMeas
            | Request::GetVelocities
            | Request::GetCounters => ReplyKind::Frame,
            Request::SetZeros(_)
            | Request::StoreParams
            | Request::StoreDefaultParams
            | Request::RestoreParams
            | Request::Bootloader
            | Request::InitMem
            | Request::Calibrate => ReplyKind::Ack,
            Request::GetInfo(_) => ReplyKind::Text,
            Request::GetParamList => ReplyKind::LongFrame,
            Request::SetParam { .. }
            | Request::Activate(_)
            | Request::ActivateRaw(_)
            | Request::SetInputs(_)
            | Request::SetPosStiff { .. }
            | Request::SetWatchdog(_)
            | Request::SetBaudrate(_) => ReplyKind::None,
        }
    }

    fn payload(&self) -> Result<Payload, EncodeError> {
        let mut p = Payload::new();
        match *self {
            Request::SetZeros(z) => {
                for v in z {
                    p.push(&v.to_be_bytes())?;
                }
            }
            Request::GetInfo(t) => p.push(&t.to_be_bytes())?,
            Request::GetParamList => p.push(&0u16.to_be_bytes())?,
            Request::SetParam { index, value } => {
                p.push(&index.to_be_bytes())?;
                p.push(value)?;
            }
            Request::Activate(on) => p.push(&[if on { 0x03 } else { 0x00 }])?,
            Request::ActivateRaw(b) => p.push(&[b])?,
            Request::SetInputs([a, b]) => {
                p.push(&a.to_be_bytes())?;
                p.push(&b.to_be_bytes())?;
            }
            Request::SetPosStiff {
                position,
                stiffness,
            } => {
                p.push(&position.to_be_bytes())?;
                p.push(&stiffness.to_be_bytes())?;
            }
            Request::SetWatchdog(w) => p.push(&[w])?,
            Request::SetBaudrate(d) => p.push(&[d])?,
            _ => {}
        }
        Ok(p)
    }

    /// Encode for device `id` into `out`; returns the frame length. One frame, to be written
    /// in one write (a truncated frame swallows the start of the next on the firmware).
    pub fn encode(&self, id: u8, out: &mut [u8]) -> Result<usize, EncodeError> {
        let p = self.payload()?;
        encode_frame(id, self.command(), p.as_slice(), out)
    }
}

impl<'a> Request<'a> {
    /// Parse a frame body: the command byte, then the payload. Each field is read at the
    /// offset the firmware reads it from, and bytes after the command's fields (the checksum,
    /// or anything else) are ignored, as the firmware ignores them; only the value of a
    /// [`SetParam`](Request::SetParam) takes everything after its index (give exactly the
    /// payload there, as [`from_frame`](Self::from_frame) does). The checksum is not checked
    /// (the [`Decoder`] has).
    ///
    /// `parse` reads back what [`encode`](Self::encode) wrote: `Request::parse` of an encoded
    /// request's command and payload gives the request again, except for the two spellings
    /// that share bytes with another: [`ActivateRaw`](Request::ActivateRaw) of `0x03` or
    /// `0x00` (read as [`Activate`](Request::Activate)) and a `SetParam` with index 0 (read as
    /// [`GetParamList`](Request::GetParamList)).
    pub fn parse(body: &'a [u8]) -> Result<Self, ParseError> {
        match body.split_first() {
            Some((&command, payload)) => Self::from_parts(command, payload),
            None => Err(ParseError::Empty),
        }
    }

    /// Parse a decoded frame's command and payload (see [`parse`](Self::parse)).
    pub fn from_frame(frame: &'a Frame) -> Result<Self, ParseError> {
        Self::from_parts(frame.command, frame.payload())
    }

    /// Parse a command byte and the payload after it (see [`parse`](Self::parse)).
    pub fn from_parts(command: u8, payload: &'a [u8]) -> Result<Self, ParseError> {
        let need = |needed: usize| {
            if payload.len() >= needed {
                Ok(())
            } else {
                Err(ParseError::TooShort {
                    command,
                    needed,
                    got: payload.len(),
                })
            }
        };
        let i16_at = |at: usize| i16::from_be_bytes([payload[at], payload[at + 1]]);
        Ok(match command {
            cmd::PING => Request::Ping,
            cmd::SET_ZEROS => {
                need(6)?;
                Request::SetZeros([i16_at(0), i16_at(2), i16_at(4)])
            }
            cmd::STORE_PARAMS => Request::StoreParams,
            cmd::STORE_DEFAULT_PARAMS => Request::StoreDefaultParams,
            cmd::RESTORE_PARAMS => Request::RestoreParams,
            cmd::GET_INFO => {
                need(2)?;
                Request::GetInfo(u16::from_be_bytes([payload[0], payload[1]]))
            }
            cmd::BOOTLOADER => Request::Bootloader,
            cmd::INIT_MEM => Request::InitMem,
            cmd::CALIBRATE => Request::Calibrate,
            cmd::GET_PARAM_LIST => {
                need(2)?;
                match u16::from_be_bytes([payload[0], payload[1]]) {
                    0 => Request::GetParamList,
                    index => Request::SetParam {
                        index,
                        value: &payload[2..],
                    },
                }
            }
            cmd::ACTIVATE => {
                need(1)?;
                match payload[0] {
                    0x03 => Request::Activate(true),
                    0x00 => Request::Activate(false),
                    b => Request::ActivateRaw(b),
                }
            }
            cmd::GET_ACTIVATE => Request::GetActivate,
            cmd::SET_INPUTS => {
                need(4)?;
                Request::SetInputs([i16_at(0), i16_at(2)])
            }
            cmd::GET_INPUTS => Request::GetInputs,
            cmd::GET_MEASUREMENTS => Request::GetMeasurements,
            cmd::GET_CURRENTS => Request::GetCurrents,
            cmd::GET_CURR_AND_MEAS => Request::GetCurrAndMeas,
            cmd::SET_POS_STIFF => {
                need(4)?;
                Request::SetPosStiff {
                    position: i16_at(0),
                    stiffness: i16_at(2),
                }
            }
            cmd::GET_VELOCITIES => Request::GetVelocities,
            cmd::GET_COUNTERS => Request::GetCounters,
            cmd::SET_WATCHDOG => {
                need(1)?;
                Request::SetWatchdog(payload[0])
            }
            cmd::SET_BAUDRATE => {
                need(1)?;
                Request::SetBaudrate(payload[0])
            }
            command => return Err(ParseError::UnknownCommand { command }),
        })
    }
}

/// Encode any frame: `"::"`, `id`, LEN, `command`, `payload`, XOR checksum.
pub fn encode_frame(
    id: u8,
    command: u8,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if payload.len() > MAX_PAYLOAD {
        return Err(EncodeError::PayloadTooLong {
            len: payload.len(),
            max: MAX_PAYLOAD,
        });
    }
    let total = 6 + payload.len();
    if out.len() < total {
        return Err(EncodeError::BufferTooSmall {
            required: total,
            available: out.len(),
        });
    }
    out[0] = START[0];
    out[1] = START[1];
    out[2] = id;
    out[3] = (payload.len() + 2) as u8;
    out[4] = command;
    out[5..5 + payload.len()].copy_from_slice(payload);
    out[5 + payload.len()] = checksum(command, payload);
    Ok(total)
}

/// XOR of the command and payload bytes (from 0), fact sheet §2.
pub fn checksum(command: u8, payload: &[u8]) -> u8 {
    payload.iter().fold(command, |acc, b| acc ^ b)
}

/// One decoded frame: the ID, the command (or ACK value) byte and the payload.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Device ID.
    pub id: u8,
    /// Command echo or ACK value.
    pub command: u8,
    payload: [u8; MAX_PAYLOAD],
    len: u8,
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Frame")
            .field("id", &self.id)
            .field("command", &self.command)
            .field("payload", &self.payload())
            .finish()
    }
}

impl Frame {
    /// A frame from parts (payload ≤ [`MAX_PAYLOAD`] bytes, else `None`).
    pub fn new(id: u8, command: u8, payload: &[u8]) -> Option<Self> {
        if payload.len() > MAX_PAYLOAD {
            return None;
        }
        let mut p = [0; MAX_PAYLOAD];
        p[..payload.len()].copy_from_slice(payload);
        Some(Self {
            id,
            command,
            payload: p,
            len: payload.len() as u8,
        })
    }
    /// The payload bytes (between the command and the checksum).
    pub fn payload(&self) -> &[u8] {
        &self.payload[..usize::from(self.len)]
    }
    /// Encode back to wire bytes.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        encode_frame(self.id, self.command, self.payload(), out)
    }
}

/// What the streaming decoder found wrong (it has already resynchronized).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// A complete frame whose checksum does not match.
    BadChecksum {
        /// Device ID of the bad frame.
        id: u8,
        /// What the frame carried.
        received: u8,
        /// What its bytes give.
        computed: u8,
    },
    /// A LEN the firmware would drop (`≤ 1` or `> 128`).
    BadLength {
        /// The LEN byte.
        len: u8,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::BadChecksum {
                id,
                received,
                computed,
            } => write!(
                f,
                "bad checksum in a frame from ID {id}: received 0x{received:02X}, computed 0x{computed:02X}"
            ),
            DecodeError::BadLength { len } => {
                write!(f, "frame length {len} outside 2..=128")
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// A streaming frame decoder with resynchronization.
///
/// Feed it bytes as they arrive ([`push`](Self::push)); it returns a frame when one completes.
/// Garbage before a frame is skipped; a frame with a bad LEN or checksum is reported once and
/// the decoder rescans from the byte after that frame's first `':'`, so a valid frame hidden
/// inside (or right after) a corrupted or truncated one is still found: when the bytes of the
/// failed frame already hold a complete, valid frame, that frame is returned at once (the
/// failed "frame" was garbage before it, and is not reported). While a frame is incomplete, a
/// complete, checksum-valid frame found further on wins (a truncated frame does not swallow the
/// next one, unlike on the firmware), except one whose `"::"` is the pending frame's second
/// `':'` and ID: `"::" 0x3A …` is a frame from ID 58, as the firmware reads it, until its own
/// checksum fails. It never panics on any input and holds at most [`MAX_FRAME`] bytes.
#[derive(Clone)]
pub struct Decoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    /// Whether `"::"` occurs in the buffer at an offset ≥ 1 (only then can a frame hide behind
    /// an incomplete one; keeps the common path to a few comparisons per byte).
    inner_start: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Debug for Decoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Decoder")
            .field("buffered", &&self.buf[..self.len])
            .finish()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_FRAME],
            len: 0,
            inner_start: false,
        }
    }

    /// Drop everything buffered (e.g. after flushing the port).
    pub fn reset(&mut self) {
        self.len = 0;
        self.inner_start = false;
    }

    /// Bytes buffered towards an incomplete frame.
    pub fn buffered(&self) -> usize {
        self.len
    }

    fn drop_front(&mut self, n: usize) {
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
        self.inner_start = self.len > 2 && self.buf[1..self.len].windows(2).any(|w| w == START);
    }

    /// Whether a complete frame with a valid LEN and checksum starts at `k` in the buffer.
    fn valid_frame_at(&self, k: usize) -> bool {
        let b = &self.buf[k..self.len];
        if b.len() < 6 || b[0] != START[0] || b[1] != START[1] {
            return false;
        }
        let len = usize::from(b[3]);
        if len <= 1 || len > MAX_LEN || b.len() < 4 + len {
            return false;
        }
        checksum(b[4], &b[5..3 + len]) == b[3 + len]
    }

    /// Feed one byte. Returns a completed frame, an error for a frame that was dropped, or
    /// `None` while more bytes are needed.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        if self.len == self.buf.len() {
            // Cannot happen (frames are bounded), but never overflow: resync.
            self.drop_front(1);
        }
        self.buf[self.len] = byte;
        self.len += 1;
        if byte == START[1] && self.len >= 3 && self.buf[self.len - 2] == START[0] {
            self.inner_start = true;
        }
        self.scan()
    }

    /// Feed bytes until the first frame or error; returns it with the number of bytes consumed.
    /// Call again with the rest.
    pub fn push_slice(&mut self, bytes: &[u8]) -> (usize, Option<Result<Frame, DecodeError>>) {
        // Fast path: nothing pending and a whole valid frame at the front of `bytes` (what a
        // read of a reply usually returns) is decoded in place, without buffering byte by byte.
        if self.len == 0 && bytes.len() >= 6 && bytes[0] == START[0] && bytes[1] == START[1] {
            let len = usize::from(bytes[3]);
            if len > 1 && len <= MAX_LEN && bytes.len() >= 4 + len {
                let end = 3 + len;
                if checksum(bytes[4], &bytes[5..end]) == bytes[end]
                    && let Some(f) = Frame::new(bytes[2], bytes[4], &bytes[5..end])
                {
                    return (end + 1, Some(Ok(f)));
                }
            }
        }
        for (i, &b) in bytes.iter().enumerate() {
            if let Some(r) = self.push(b) {
                return (i + 1, Some(r));
            }
        }
        (bytes.len(), None)
    }

    fn scan(&mut self) -> Option<Result<Frame, DecodeError>> {
        loop {
            // Skip to a start byte (the common case: already there).
            if self.len == 0 {
                return None;
            }
            if self.buf[0] != START[0] {
                match self.buf[..self.len].iter().position(|&b| b == START[0]) {
                    Some(i) => self.drop_front(i),
                    None => {
                        self.reset();
                        return None;
                    }
                }
            }
            if self.len < 2 {
                return None;
            }
            if self.buf[1] != START[1] {
                self.drop_front(1);
                continue;
            }
            if self.len < 4 {
                return None;
            }
            let len = self.buf[3];
            if len <= 1 || usize::from(len) > MAX_LEN {
                self.drop_front(1);
                return Some(Err(DecodeError::BadLength { len }));
            }
            let total = 4 + usize::from(len);
            if self.len < total {
                // Incomplete. A truncated frame (or a stray "::" in garbage) would swallow the
                // frames after it, as on the firmware; the host does better: if a complete frame
                // with a valid checksum already sits further on, the pending one was not real.
                // From 2: a "frame" at 1 would be made of this one's second ':' and an ID of
                // 0x3A, i.e. the bytes of a frame from ID 58 (see the type's docs).
                if self.inner_start
                    && let Some(k) = (2..self.len).find(|&k| self.valid_frame_at(k))
                {
                    self.drop_front(k);
                    continue;
                }
                return None;
            }
            let id = self.buf[2];
            let command = self.buf[4];
            let payload_end = total - 1;
            let received = self.buf[payload_end];
            let computed = checksum(command, &self.buf[5..payload_end]);
            if received != computed {
                self.drop_front(1);
                // The failed frame's bytes hold a complete, valid frame: the failed one was
                // garbage before it (e.g. a stray ':' before a reply). Return that frame now:
                // reported as an error, it would wait in the buffer for the next byte.
                if let Some(k) = (0..self.len).find(|&k| self.valid_frame_at(k)) {
                    self.drop_front(k);
                    continue;
                }
                return Some(Err(DecodeError::BadChecksum {
                    id,
                    received,
                    computed,
                }));
            }
            let frame = Frame::new(id, command, &self.buf[5..payload_end]);
            self.drop_front(total);
            // `Frame::new` cannot fail here: the payload is at most LEN − 2 ≤ MAX_PAYLOAD.
            return frame.map(Ok);
        }
    }
}

/// Why a frame is not the reply to a request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyError {
    /// The frame came from another device.
    WrongId {
        /// The ID asked.
        expected: u8,
        /// The ID that answered.
        got: u8,
    },
    /// The frame answers another command.
    WrongCommand {
        /// The command sent.
        expected: u8,
        /// The command echoed.
        got: u8,
    },
    /// The payload has the wrong size for this command.
    WrongLength {
        /// The command.
        command: u8,
        /// Payload bytes expected.
        expected: usize,
        /// Payload bytes received.
        got: usize,
    },
    /// The request has no framed reply to interpret.
    NoFramedReply {
        /// The command.
        command: u8,
    },
}

impl fmt::Display for ReplyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplyError::WrongId { expected, got } => {
                write!(f, "reply from ID {got}, expected ID {expected}")
            }
            ReplyError::WrongCommand { expected, got } => {
                write!(f, "reply to command {got}, expected command {expected}")
            }
            ReplyError::WrongLength {
                command,
                expected,
                got,
            } => write!(
                f,
                "reply to command {command} has {got} payload bytes, expected {expected}"
            ),
            ReplyError::NoFramedReply { command } => {
                write!(f, "command {command} has no framed reply")
            }
        }
    }
}

impl core::error::Error for ReplyError {}

/// Which qbmove firmware answers: the ADV and maker-pro firmwares differ in the signs of
/// `SET_ZEROS` offsets and `GET_INPUTS` (fact sheet §4.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Firmware {
    /// qbmove advanced (`QBADV`): `GET_INPUTS` returns the references negated.
    #[default]
    Advanced,
    /// qbmove maker pro (`QBMMP`).
    MakerPro,
    /// Not known: sign-dependent commands are refused.
    Unknown,
}

/// A reply, interpreted. Positions and currents are the wire's (ticks, mA).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    /// `PING` answered.
    Pong,
    /// An ACK: `true` for ACK_OK. (ACK_ERROR is byte for byte a ping reply: only what was sent
    /// tells them apart.)
    Ack(bool),
    /// `GET_ACTIVATE`: the activation byte (0x03 on, 0x00 off).
    Activation(u8),
    /// `GET_INPUTS`: the motor references, sign corrected for the firmware.
    Inputs([i16; 2]),
    /// `GET_MEASUREMENTS`: motor 1, motor 2, shaft (wire ticks).
    Measurements([i16; 3]),
    /// `GET_CURRENTS`: motor currents (mA).
    Currents([i16; 2]),
    /// `GET_CURR_AND_MEAS`: currents (mA) and motor 1 position; on the ADV and maker-pro
    /// firmwares only these are valid (the others are written at wrong offsets), so motor 2 and
    /// the shaft are `None` there.
    CurrentsAndMeasurements {
        /// Currents (mA).
        currents: [i16; 2],
        /// Positions (wire ticks) where valid.
        positions: [Option<i16>; 3],
    },
    /// `GET_VELOCITIES` raw values (unusable on the qbmove firmwares).
    Velocities([i16; 3]),
    /// `GET_COUNTERS` (ADV).
    Counters([u16; 20]),
}

fn i16_at(p: &[u8], i: usize) -> i16 {
    i16::from_be_bytes([p[2 * i], p[2 * i + 1]])
}

impl Reply {
    /// Interpret `frame` as the reply to `request` sent to device `id`.
    pub fn parse(
        request: &Request<'_>,
        id: u8,
        frame: &Frame,
        firmware: Firmware,
    ) -> Result<Self, ReplyError> {
        if id != BROADCAST_ID && frame.id != id {
            return Err(ReplyError::WrongId {
                expected: id,
                got: frame.id,
            });
        }
        let command = request.command();
        let p = frame.payload();
        let need = |n: usize| {
            if p.len() == n {
                Ok(())
            } else {
                Err(ReplyError::WrongLength {
                    command,
                    expected: n,
                    got: p.len(),
                })
            }
        };
        match request.reply_kind() {
            ReplyKind::Ack => {
                need(0)?;
                return Ok(Reply::Ack(frame.command == ACK_OK));
            }
            ReplyKind::Frame => {}
            ReplyKind::None | ReplyKind::Text | ReplyKind::LongFrame => {
                return Err(ReplyError::NoFramedReply { command });
            }
        }
        if frame.command != command {
            return Err(ReplyError::WrongCommand {
                expected: command,
                got: frame.command,
            });
        }
        Ok(match request {
            Request::Ping => {
                need(0)?;
                Reply::Pong
            }
            Request::GetActivate => {
                need(1)?;
                Reply::Activation(p[0])
            }
            Request::GetInputs => {
                need(4)?;
                let (a, b) = (i16_at(p, 0), i16_at(p, 1));
                match firmware {
                    Firmware::Advanced => Reply::Inputs([a.wrapping_neg(), b.wrapping_neg()]),
                    _ => Reply::Inputs([a, b]),
                }
            }
            Request::GetMeasurements => {
                need(6)?;
                Reply::Measurements([i16_at(p, 0), i16_at(p, 1), i16_at(p, 2)])
            }
            Request::GetCurrents => {
                need(4)?;
                Reply::Currents([i16_at(p, 0), i16_at(p, 1)])
            }
            Request::GetCurrAndMeas => {
                need(10)?;
                let currents = [i16_at(p, 0), i16_at(p, 1)];
                // ADV and maker pro write motor 2 and the shaft at wrong offsets: only motor 1
                // is where the layout says (fact sheet §4.1).
                let positions = [Some(i16_at(p, 2)), None, None];
                Reply::CurrentsAndMeasurements {
                    currents,
                    positions,
                }
            }
            Request::GetVelocities => {
                need(6)?;
                Reply::Velocities([i16_at(p, 0), i16_at(p, 1), i16_at(p, 2)])
            }
            Request::GetCounters => {
                need(40)?;
                let mut c = [0u16; 20];
                for (i, v) in c.iter_mut().enumerate() {
                    *v = u16::from_be_bytes([p[2 * i], p[2 * i + 1]]);
                }
                Reply::Counters(c)
            }
            _ => return Err(ReplyError::NoFramedReply { command }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc(r: Request<'_>) -> ([u8; MAX_FRAME], usize) {
        let mut b = [0u8; MAX_FRAME];
        let n = r.encode(1, &mut b).expect("fits");
        (b, n)
    }

    fn check(r: Request<'_>, hex: &[u8]) {
        let (b, n) = enc(r);
        assert_eq!(&b[..n], hex, "{r:?}");
    }

    fn decode_all(bytes: &[u8]) -> (heapless_vec::Frames, usize) {
        let mut d = Decoder::new();
        let mut frames = heapless_vec::Frames::default();
        let mut errors = 0;
        for &b in bytes {
            match d.push(b) {
                Some(Ok(f)) => frames.push(f),
                Some(Err(_)) => errors += 1,
                None => {}
            }
        }
        (frames, errors)
    }

    mod heapless_vec {
        use super::Frame;
        #[derive(Default)]
        pub struct Frames {
            pub items: [Option<Frame>; 8],
            pub len: usize,
        }
        impl Frames {
            pub fn push(&mut self, f: Frame) {
                self.items[self.len] = Some(f);
                self.len += 1;
            }
        }
    }

    /// Every request of the fact sheet's §5 (bytes the official C library wrote).
    #[test]
    fn golden_requests_of_section_5() {
        check(Request::Ping, &[0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
        check(
            Request::Activate(true),
            &[0x3A, 0x3A, 0x01, 0x03, 0x80, 0x03, 0x83],
        );
        check(
            Request::Activate(false),
            &[0x3A, 0x3A, 0x01, 0x03, 0x80, 0x00, 0x80],
        );
        check(
            Request::SetInputs([1000, -1000]),
            &[0x3A, 0x3A, 0x01, 0x06, 0x82, 0x03, 0xE8, 0xFC, 0x18, 0x8D],
        );
        check(
            Request::SetPosStiff {
                position: 1000,
                stiffness: 16383,
            },
            &[0x3A, 0x3A, 0x01, 0x06, 0x87, 0x03, 0xE8, 0x3F, 0xFF, 0xAC],
        );
        check(
            Request::GetMeasurements,
            &[0x3A, 0x3A, 0x01, 0x02, 0x84, 0x84],
        );
        check(Request::GetCurrents, &[0x3A, 0x3A, 0x01, 0x02, 0x85, 0x85]);
        check(
            Request::SetWatchdog(0xFA),
            &[0x3A, 0x3A, 0x01, 0x03, 0x8F, 0xFA, 0x75],
        );
        check(
            Request::SetBaudrate(BAUD_DIVIDER_460K8),
            &[0x3A, 0x3A, 0x01, 0x03, 0x90, 0x0D, 0x9D],
        );
        check(
            Request::SetBaudrate(BAUD_DIVIDER_2M),
            &[0x3A, 0x3A, 0x01, 0x03, 0x90, 0x03, 0x93],
        );
        check(
            Request::SetZeros([10, -20, 30]),
            &[
                0x3A, 0x3A, 0x01, 0x08, 0x01, 0x00, 0x0A, 0xFF, 0xEC, 0x00, 0x1E, 0x06,
            ],
        );
        check(
            Request::SetParam {
                index: 1,
                value: &[2],
            },
            &[0x3A, 0x3A, 0x01, 0x05, 0x0C, 0x00, 0x01, 0x02, 0x0F],
        );
        let mut pid = [0u8; 12];
        pid[..4].copy_from_slice(&0.1f32.to_be_bytes());
        pid[4..8].copy_from_slice(&0.0f32.to_be_bytes());
        pid[8..].copy_from_slice(&0.8f32.to_be_bytes());
        check(
            Request::SetParam {
                index: 2,
                value: &pid,
            },
            &[
                0x3A, 0x3A, 0x01, 0x10, 0x0C, 0x00, 0x02, 0x3D, 0xCC, 0xCC, 0xCD, 0x00, 0x00, 0x00,
                0x00, 0x3F, 0x4C, 0xCC, 0xCD, 0x8C,
            ],
        );
        check(
            Request::GetParamList,
            &[0x3A, 0x3A, 0x01, 0x04, 0x0C, 0x00, 0x00, 0x0C],
        );
        check(Request::StoreParams, &[0x3A, 0x3A, 0x01, 0x02, 0x03, 0x03]);
        check(
            Request::GetInfo(0),
            &[0x3A, 0x3A, 0x01, 0x04, 0x06, 0x00, 0x00, 0x06],
        );
        check(Request::Calibrate, &[0x3A, 0x3A, 0x01, 0x02, 0x0B, 0x0B]);
    }

    fn parse_one(bytes: &[u8], r: Request<'_>, fw: Firmware) -> Reply {
        let (frames, errors) = decode_all(bytes);
        assert_eq!((frames.len, errors), (1, 0), "{bytes:02X?}");
        let f = frames.items[0].expect("frame");
        Reply::parse(&r, 1, &f, fw).expect("reply")
    }

    /// Every reply of the fact sheet's §5, decoded to the values the C library gave.
    #[test]
    fn golden_replies_of_section_5() {
        let fw = Firmware::MakerPro;
        assert_eq!(
            parse_one(&[0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00], Request::Ping, fw),
            Reply::Pong
        );
        assert_eq!(
            parse_one(
                &[
                    0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF
                ],
                Request::GetMeasurements,
                fw
            ),
            Reply::Measurements([1000, -1000, 100])
        );
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x06, 0x85, 0x00, 0x96, 0xFF, 0xE7, 0x0B],
                Request::GetCurrents,
                fw
            ),
            Reply::Currents([150, -25])
        );
        assert_eq!(
            parse_one(
                &[
                    0x3A, 0x3A, 0x01, 0x0C, 0x86, 0x00, 0x96, 0xFF, 0xE7, 0x03, 0xE8, 0xFC, 0x18,
                    0x00, 0x64, 0x63
                ],
                Request::GetCurrAndMeas,
                fw
            ),
            Reply::CurrentsAndMeasurements {
                currents: [150, -25],
                positions: [Some(1000), None, None],
            }
        );
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x06, 0x83, 0x01, 0xF4, 0xFE, 0x0C, 0x84],
                Request::GetInputs,
                fw
            ),
            Reply::Inputs([500, -500])
        );
        // ADV returns the references negated; the codec negates them back.
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x06, 0x83, 0x01, 0xF4, 0xFE, 0x0C, 0x84],
                Request::GetInputs,
                Firmware::Advanced
            ),
            Reply::Inputs([-500, 500])
        );
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x03, 0x81, 0x03, 0x82],
                Request::GetActivate,
                fw
            ),
            Reply::Activation(3)
        );
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01],
                Request::SetZeros([10, -20, 30]),
                fw
            ),
            Reply::Ack(true)
        );
        // ACK_ERROR looks exactly like a ping reply.
        assert_eq!(
            parse_one(
                &[0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00],
                Request::StoreParams,
                fw
            ),
            Reply::Ack(false)
        );
    }

    #[test]
    fn replies_are_checked_against_the_request() {
        let f = Frame::new(2, cmd::GET_MEASUREMENTS, &[0; 6]).expect("frame");
        assert_eq!(
            Reply::parse(&Request::GetMeasurements, 1, &f, Firmware::Advanced),
            Err(ReplyError::WrongId {
                expected: 1,
                got: 2
            })
        );
        let f = Frame::new(1, cmd::GET_CURRENTS, &[0; 4]).expect("frame");
        assert_eq!(
            Reply::parse(&Request::GetMeasurements, 1, &f, Firmware::Advanced),
            Err(ReplyError::WrongCommand {
                expected: cmd::GET_MEASUREMENTS,
                got: cmd::GET_CURRENTS
            })
        );
        let f = Frame::new(1, cmd::GET_MEASUREMENTS, &[0; 4]).expect("frame");
        assert!(matches!(
            Reply::parse(&Request::GetMeasurements, 1, &f, Firmware::Advanced),
            Err(ReplyError::WrongLength { .. })
        ));
    }

    #[test]
    fn decoder_resynchronizes_after_garbage_truncation_and_corruption() {
        let (good, n) = enc(Request::SetInputs([1000, -1000]));
        let good = &good[..n];
        let mut stream = [0u8; 64];
        let mut k = 0;
        let mut put = |b: &[u8], k: &mut usize| {
            stream[*k..*k + b.len()].copy_from_slice(b);
            *k += b.len();
        };
        put(&[0x00, 0x3A, 0x17, 0xFF], &mut k); // garbage with a stray ':'
        put(&good[..5], &mut k); // truncated frame
        put(good, &mut k); // a good one
        let mut bad = [0u8; 10];
        bad.copy_from_slice(good);
        bad[6] ^= 0x40; // corrupted payload byte
        put(&bad, &mut k);
        put(good, &mut k);
        let (frames, errors) = decode_all(&stream[..k]);
        // The truncated frame swallows bytes of the next and fails its checksum; the rescan
        // finds the good frame inside it. The corrupted one fails; the last is found.
        assert_eq!(frames.len, 2, "errors {errors}");
        assert!(errors >= 2);
        for f in frames.items.iter().take(frames.len).flatten() {
            assert_eq!(f.command, cmd::SET_INPUTS);
            assert_eq!(f.payload(), &[0x03, 0xE8, 0xFC, 0x18]);
        }
    }

    #[test]
    fn bad_lengths_are_dropped_like_the_firmware_does() {
        let (frames, errors) =
            decode_all(&[0x3A, 0x3A, 0x01, 0x01, 0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
        assert_eq!((frames.len, errors), (1, 1));
        let (frames, errors) =
            decode_all(&[0x3A, 0x3A, 0x01, 0x81, 0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
        assert_eq!((frames.len, errors), (1, 1));
    }

    #[test]
    fn requests_parse_back_as_the_firmware_reads_them_and_errors_name_the_command() {
        let (b, n) = enc(Request::SetInputs([1000, -1000]));
        // The body without the checksum, with it, and the decoded frame read alike.
        assert_eq!(
            Request::parse(&b[4..n - 1]),
            Ok(Request::SetInputs([1000, -1000]))
        );
        assert_eq!(
            Request::parse(&b[4..n]),
            Ok(Request::SetInputs([1000, -1000]))
        );
        let (frames, _) = decode_all(&b[..n]);
        let f = frames.items[0].expect("frame");
        assert_eq!(
            Request::from_frame(&f),
            Ok(Request::SetInputs([1000, -1000]))
        );
        assert_eq!(
            Request::parse(&[cmd::ACTIVATE, 0x01]),
            Ok(Request::ActivateRaw(1))
        );
        assert_eq!(
            Request::parse(&[cmd::ACTIVATE, 0x03]),
            Ok(Request::Activate(true))
        );
        assert_eq!(
            Request::parse(&[cmd::GET_PARAM_LIST, 0, 0, 9]),
            Ok(Request::GetParamList)
        );
        assert_eq!(
            Request::parse(&[cmd::GET_PARAM_LIST, 0, 13, 0x05, 0xDC]),
            Ok(Request::SetParam {
                index: 13,
                value: &[0x05, 0xDC]
            })
        );
        assert_eq!(Request::parse(&[]), Err(ParseError::Empty));
        let e = Request::parse(&[136]).expect_err("GET_EMG");
        assert_eq!(e, ParseError::UnknownCommand { command: 136 });
        let e = Request::parse(&[cmd::SET_POS_STIFF, 1, 2]).expect_err("short");
        assert_eq!(
            e,
            ParseError::TooShort {
                command: cmd::SET_POS_STIFF,
                needed: 4,
                got: 2
            }
        );
        let mut text = [0u8; 96];
        let mut w = Buf(&mut text, 0);
        core::fmt::write(&mut w, format_args!("{e}")).expect("fits");
        let n = w.1;
        assert_eq!(
            core::str::from_utf8(&text[..n]).expect("utf-8"),
            "SET_POS_STIFF (135) request has 2 payload bytes, its fields take 4"
        );
    }

    struct Buf<'a>(&'a mut [u8], usize);
    impl core::fmt::Write for Buf<'_> {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let end = self.1 + s.len();
            self.0
                .get_mut(self.1..end)
                .ok_or(core::fmt::Error)?
                .copy_from_slice(s.as_bytes());
            self.1 = end;
            Ok(())
        }
    }

    #[test]
    fn encode_checks_sizes() {
        let mut small = [0u8; 5];
        assert_eq!(
            Request::Ping.encode(1, &mut small),
            Err(EncodeError::BufferTooSmall {
                required: 6,
                available: 5
            })
        );
        let long = [0u8; 200];
        let mut b = [0u8; 300];
        assert!(matches!(
            Request::SetParam {
                index: 3,
                value: &long
            }
            .encode(1, &mut b),
            Err(EncodeError::PayloadTooLong { .. })
        ));
    }
}
