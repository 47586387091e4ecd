//! Errors of the host-side driver (feature `std`).
//!
//! One enum, [`Error`], with structured fields: every variant names the device ID and the
//! command (or the field, value and allowed range) it is about, and maps to a generic
//! [`vsa_core::hal::ErrorKind`] through [`hal::Error::kind`]. Statistics of the failed
//! exchange ([`RequestStats`]) travel with timeouts and bad replies, so retries are never
//! silent.
//!
//! A transport's own error ([`Transport::Error`]: `io::Error` for the serial port, the virtual
//! transport's for the simulated bus) is mapped once, into [`Error::Io`]: what the driver was
//! doing, the [`ErrorKind`] the transport gives it ([`Transport::error_kind`]) and the error
//! itself as the `source`, so `Error` is one type whatever the transport.

use core::fmt;
use std::io;
use std::time::Duration;

use vsa_core::hal::{self, ErrorKind};

use crate::codec::cmd;
use crate::params::ParamError;
use crate::transport::{RequestStats, Transport};

/// A command byte, displayed with its name: `GET_MEASUREMENTS (132)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Command(pub u8);

impl Command {
    /// The qbAPI name without the `CMD_` prefix ([`cmd::name`]), or `"unknown"`.
    pub const fn name(self) -> &'static str {
        match cmd::name(self.0) {
            Some(name) => name,
            None => "unknown",
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.name(), self.0)
    }
}

/// Why a serial port could not be opened.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenErrorKind {
    /// No such device (unplugged, or a typo in the path).
    NotFound,
    /// The user may not open it (Linux: add the user to the `dialout` group).
    PermissionDenied,
    /// Another process holds it (ports are opened exclusively).
    Busy,
    /// The path is not a valid device name.
    InvalidPath,
    /// Anything else (termios refused the settings, ...).
    Other,
}

impl fmt::Display for OpenErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            OpenErrorKind::NotFound => "no such device",
            OpenErrorKind::PermissionDenied => {
                "permission denied (on Linux, add the user to the `dialout` group)"
            }
            OpenErrorKind::Busy => "busy (another process has it open)",
            OpenErrorKind::InvalidPath => "not a valid device name",
            OpenErrorKind::Other => "cannot be opened",
        })
    }
}

/// What was wrong with the bytes that did arrive for a request (the last problem seen).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyProblem {
    /// A complete frame with a checksum that does not match its bytes.
    BadChecksum {
        /// Checksum carried.
        received: u8,
        /// Checksum computed.
        computed: u8,
    },
    /// A LEN byte the firmware would never send (`≤ 1` or `> 128`: a frame longer than 128).
    BadLength {
        /// The LEN byte.
        len: u8,
    },
    /// A valid frame from another device.
    WrongId {
        /// The ID that answered.
        got: u8,
    },
    /// A valid frame answering another command.
    WrongCommand {
        /// The command echoed.
        got: u8,
    },
    /// A valid frame with the wrong payload size for the command.
    WrongLength {
        /// Payload bytes expected.
        expected: usize,
        /// Payload bytes received.
        got: usize,
    },
    /// A long reply (GET_PARAM_LIST) without a `"::"` header for the ID asked.
    NoHeader {
        /// Bytes that did arrive.
        bytes: usize,
    },
    /// A long reply cut short (or one whose checksum does not match).
    Truncated {
        /// Body bytes expected.
        expected: usize,
        /// Body bytes received.
        got: usize,
    },
}

impl fmt::Display for ReplyProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ReplyProblem::BadChecksum { received, computed } => write!(
                f,
                "bad checksum: received 0x{received:02X}, computed 0x{computed:02X}"
            ),
            ReplyProblem::BadLength { len } => {
                write!(f, "frame length {len} outside 2..=128 (dropped)")
            }
            ReplyProblem::WrongId { got } => write!(f, "a reply came from ID {got} instead"),
            ReplyProblem::WrongCommand { got } => {
                write!(f, "a reply to {} came instead", Command(got))
            }
            ReplyProblem::WrongLength { expected, got } => {
                write!(f, "payload of {got} bytes, {expected} expected")
            }
            ReplyProblem::NoHeader { bytes } => {
                write!(
                    f,
                    "{bytes} bytes arrived without a frame header for this ID"
                )
            }
            ReplyProblem::Truncated { expected, got } => write!(
                f,
                "long reply incomplete or corrupted: {got} body bytes, {expected} expected"
            ),
        }
    }
}

/// Everything the driver can fail with. See the [module docs](self).
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The serial port could not be opened.
    #[error("cannot open serial port {path}: {kind}")]
    Open {
        /// The path given.
        path: String,
        /// Why, in a form to react to.
        kind: OpenErrorKind,
        /// The port library's error.
        #[source]
        source: serialport::Error,
    },
    /// Reading, writing or flushing the port failed (e.g. the adapter was unplugged).
    #[error("serial port failed while {op}: {source}")]
    Io {
        /// What the driver was doing (`"writing a frame"`, ...).
        op: &'static str,
        /// What kind of failure, as the transport classifies it ([`Transport::error_kind`]).
        kind: ErrorKind,
        /// The transport's error ([`Transport::Error`]; `io::Error` for a serial port): reach
        /// it with `downcast_ref`.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// No reply at all within the deadline, on every attempt.
    #[error(
        "no reply from ID {id} to {command} within {timeout:?} ({attempts} attempt(s), {retries} retries)",
        attempts = .stats.attempts, retries = .stats.retries
    )]
    Timeout {
        /// The device asked.
        id: u8,
        /// The command sent.
        command: Command,
        /// The deadline of each attempt.
        timeout: Duration,
        /// What happened on the wire.
        stats: RequestStats,
    },
    /// Bytes arrived, but none of them was the reply (wrong ID, wrong command, bad checksum, a
    /// frame longer than 128, ...), on every attempt.
    #[error(
        "no valid reply from ID {id} to {command}: {problem} ({attempts} attempt(s), {retries} retries)",
        attempts = .stats.attempts, retries = .stats.retries
    )]
    BadReply {
        /// The device asked.
        id: u8,
        /// The command sent.
        command: Command,
        /// The last problem seen.
        problem: ReplyProblem,
        /// What happened on the wire.
        stats: RequestStats,
    },
    /// The device answered ACK_ERROR (store, restore or init failed).
    #[error("ID {id} answered ACK_ERROR to {command}")]
    Nack {
        /// The device.
        id: u8,
        /// The command.
        command: Command,
    },
    /// A value outside the device's limits; nothing was sent.
    #[error("{field} = {value} is out of range for ID {id}: allowed [{min}, {max}]; nothing sent")]
    Limit {
        /// The device.
        id: u8,
        /// The field, with its unit (`motor_1_rad`, `stiffness_fraction`, ...).
        field: &'static str,
        /// The value given (NaN if not a number).
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A command whose signs depend on the firmware (ADV or maker pro), while the device's
    /// firmware is [`Firmware::Unknown`](crate::codec::Firmware::Unknown); nothing was sent.
    #[error(
        "{command} depends on the firmware's sign conventions and the firmware of ID {id} is unknown; set it to Advanced or MakerPro"
    )]
    FirmwareUnknown {
        /// The device.
        id: u8,
        /// The refused command.
        command: Command,
    },
    /// A command that expects a reply sent to the broadcast ID 0 (every cube would answer at
    /// once), or an ID that cannot be used.
    #[error("ID {id} cannot be used for {command}: {reason}")]
    BadId {
        /// The ID.
        id: u8,
        /// The command.
        command: Command,
        /// Why.
        reason: &'static str,
    },
    /// The parameter list (GET_PARAM_LIST) did not have the expected layout.
    #[error("parameter list of ID {id}: {problem}")]
    ParamList {
        /// The device.
        id: u8,
        /// What was wrong.
        #[source]
        problem: ParamError,
    },
    /// ACTIVATE was sent but GET_ACTIVATE does not report the motors in the state asked.
    #[error(
        "ID {id} reports activation byte 0x{state:02X} after ACTIVATE(0x{wanted:02X}); the firmware refuses to switch on when an encoder reads beyond ±26000 internal ticks"
    )]
    Activation {
        /// The device.
        id: u8,
        /// What was asked (0x03 on, 0x00 off).
        wanted: u8,
        /// What GET_ACTIVATE reports.
        state: u8,
    },
    /// The cube is in a mode the operation cannot work in (e.g. an actuator driving motor
    /// positions on a cube in current control mode).
    #[error("ID {id}: {field} is {value}, but {expected} is needed ({reason})")]
    Mode {
        /// The device.
        id: u8,
        /// The parameter (`control_mode`, `input_mode`).
        field: &'static str,
        /// Its value.
        value: u8,
        /// The value needed.
        expected: u8,
        /// Why.
        reason: &'static str,
    },
    /// An operation that needs the motors off was asked while they are on.
    #[error("ID {id}: {operation} needs the motors off")]
    MotorsOn {
        /// The device.
        id: u8,
        /// The operation.
        operation: &'static str,
    },
    /// A slice of the wrong length (one entry per joint / cube).
    #[error("{what}: {got} given, {expected} expected (one per cube)")]
    WrongCount {
        /// What was passed.
        what: &'static str,
        /// Entries expected.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// Going home ([`crate::home`]): a cube did not settle at its home pose in time (its motors
    /// were switched off).
    #[error(
        "ID {id} did not settle at home within {waited_secs:.2} s: motors {error_rad:.4} rad from \
         home (tolerance {tolerance_rad} rad), shaft moving at {speed_rad_per_sec:+.3} rad/s; motors off"
    )]
    NotSettled {
        /// The cube.
        id: u8,
        /// Its motors' distance from home: the larger of the equilibrium's and the preset's (rad).
        error_rad: f64,
        /// Its shaft's speed (rad/s).
        speed_rad_per_sec: f64,
        /// The tolerance it had to reach (rad).
        tolerance_rad: f64,
        /// How long it was given (s).
        waited_secs: f64,
    },
}

impl Error {
    /// The driver's error for a transport error met while doing `op`.
    pub fn io<T: Transport + ?Sized>(op: &'static str, source: T::Error) -> Self {
        Error::Io {
            op,
            kind: T::error_kind(&source),
            source: Box::new(source),
        }
    }

    /// Statistics of the failed exchange, for timeouts and bad replies.
    pub fn stats(&self) -> Option<&RequestStats> {
        match self {
            Error::Timeout { stats, .. } | Error::BadReply { stats, .. } => Some(stats),
            _ => None,
        }
    }
}

/// How an `io::Error` of a serial port is classified: timeouts, hang-ups, the rest.
pub(crate) fn io_kind(e: &io::Error) -> ErrorKind {
    use io::ErrorKind as K;
    match e.kind() {
        K::TimedOut | K::WouldBlock => ErrorKind::Timeout,
        K::BrokenPipe
        | K::NotConnected
        | K::ConnectionReset
        | K::ConnectionAborted
        | K::UnexpectedEof
        | K::NotFound => ErrorKind::Disconnected,
        _ => ErrorKind::Other,
    }
}

impl hal::Error for Error {
    fn kind(&self) -> ErrorKind {
        match self {
            Error::Open { kind, .. } => match kind {
                OpenErrorKind::NotFound => ErrorKind::Disconnected,
                _ => ErrorKind::Other,
            },
            Error::Io { kind, .. } => *kind,
            Error::Timeout { .. } => ErrorKind::Timeout,
            Error::BadReply { .. } | Error::Nack { .. } | Error::ParamList { .. } => {
                ErrorKind::Protocol
            }
            Error::Limit { .. } => ErrorKind::Limit,
            Error::FirmwareUnknown { .. }
            | Error::BadId { .. }
            | Error::WrongCount { .. }
            | Error::Mode { .. } => ErrorKind::Unsupported,
            Error::Activation { .. } | Error::MotorsOn { .. } | Error::NotSettled { .. } => {
                ErrorKind::Other
            }
        }
    }
}

/// Map the port library's open error to an [`OpenErrorKind`].
pub(crate) fn open_kind(e: &serialport::Error) -> OpenErrorKind {
    match e.kind() {
        serialport::ErrorKind::NoDevice => OpenErrorKind::Busy,
        serialport::ErrorKind::InvalidInput => OpenErrorKind::InvalidPath,
        serialport::ErrorKind::Io(io::ErrorKind::NotFound) => OpenErrorKind::NotFound,
        serialport::ErrorKind::Io(io::ErrorKind::PermissionDenied) => {
            OpenErrorKind::PermissionDenied
        }
        _ => OpenErrorKind::Other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::hal::Error as _;

    #[test]
    fn messages_name_the_id_command_and_deadline() {
        let e = Error::Timeout {
            id: 3,
            command: Command(cmd::GET_MEASUREMENTS),
            timeout: Duration::from_millis(4),
            stats: RequestStats {
                attempts: 2,
                retries: 1,
                ..RequestStats::default()
            },
        };
        let s = e.to_string();
        assert!(s.contains("ID 3"), "{s}");
        assert!(s.contains("GET_MEASUREMENTS (132)"), "{s}");
        assert!(s.contains("4ms"), "{s}");
        assert!(s.contains("1 retries"), "{s}");
        assert_eq!(e.kind(), ErrorKind::Timeout);
        let e = Error::Limit {
            id: 1,
            field: "motor_1_rad",
            value: 3.0,
            min: -2.876,
            max: 2.876,
        };
        assert_eq!(e.kind(), ErrorKind::Limit);
        assert!(e.to_string().contains("motor_1_rad = 3"), "{e}");
    }

    #[test]
    fn a_transport_error_is_mapped_once_and_kept_as_the_source() {
        use crate::transport::SerialTransport;
        let e = Error::io::<SerialTransport>(
            "reading a reply",
            io::Error::new(io::ErrorKind::BrokenPipe, "hang-up"),
        );
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert_eq!(
            e.to_string(),
            "serial port failed while reading a reply: hang-up"
        );
        let source = std::error::Error::source(&e).expect("kept");
        let io = source.downcast_ref::<io::Error>().expect("an io::Error");
        assert_eq!(io.kind(), io::ErrorKind::BrokenPipe);
        let e = Error::io::<SerialTransport>("x", io::Error::from(io::ErrorKind::TimedOut));
        assert_eq!(e.kind(), ErrorKind::Timeout);
        let e = Error::io::<SerialTransport>("x", io::Error::other("?"));
        assert_eq!(e.kind(), ErrorKind::Other);
    }
}
