//! The exceptions: one `vsa.VsaError` base and a subclass per error kind of the Rust side.
//!
//! The classes are defined in Python (`python/vsa/_errors.py`) so that each can also derive from
//! the built-in exception a Python user catches for it (`ConfigError` is a `ValueError`,
//! `TimeoutError` the built-in `TimeoutError`, `DisconnectedError` a `ConnectionError`); the
//! native module raises them by name, with the Rust error's detail as attributes: `kind` (the
//! Rust error kind, e.g. `"limit"`), `field` (the argument or key at fault, or `None`) and the
//! message, which names the value and the allowed range.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use vsa_core::hal::ErrorKind;

/// The error kinds a binding raises (the Rust side's `ErrorKind`, plus configuration and
/// convergence, which are not device errors).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A bad argument or configuration value (`vsa.ConfigError`, a `ValueError`).
    Config,
    /// A malformed reply on the bus.
    Protocol,
    /// A device did not answer in time.
    Timeout,
    /// A command outside the device's limits (nothing was sent).
    Limit,
    /// The device or port went away (or was closed).
    Disconnected,
    /// The device or model cannot do what was asked.
    Unsupported,
    /// A simulation's state stopped being finite.
    Diverged,
    /// An iterative solver did not converge.
    Convergence,
    /// Anything else (`vsa.VsaError` itself).
    Other,
}

impl Kind {
    /// The Python class's name in `vsa._errors`.
    pub const fn class(self) -> &'static str {
        match self {
            Kind::Config => "ConfigError",
            Kind::Protocol => "ProtocolError",
            Kind::Timeout => "TimeoutError",
            Kind::Limit => "LimitError",
            Kind::Disconnected => "DisconnectedError",
            Kind::Unsupported => "UnsupportedError",
            Kind::Diverged => "DivergedError",
            Kind::Convergence => "ConvergenceError",
            Kind::Other => "VsaError",
        }
    }

    /// The stable lower-case name (the `kind` attribute).
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Config => "config",
            Kind::Protocol => "protocol",
            Kind::Timeout => "timeout",
            Kind::Limit => "limit",
            Kind::Disconnected => "disconnected",
            Kind::Unsupported => "unsupported",
            Kind::Diverged => "diverged",
            Kind::Convergence => "convergence",
            Kind::Other => "other",
        }
    }
}

impl From<ErrorKind> for Kind {
    fn from(k: ErrorKind) -> Self {
        match k {
            ErrorKind::Timeout => Kind::Timeout,
            ErrorKind::Protocol => Kind::Protocol,
            ErrorKind::Limit => Kind::Limit,
            ErrorKind::Disconnected => Kind::Disconnected,
            ErrorKind::Unsupported => Kind::Unsupported,
            ErrorKind::Diverged => Kind::Diverged,
            _ => Kind::Other,
        }
    }
}

/// A `vsa` exception of `kind` with `message`, naming `field`.
pub fn error(kind: Kind, field: Option<&str>, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| match build(py, kind, field, &message) {
        Ok(e) => e,
        Err(e) => e,
    })
}

fn build(py: Python<'_>, kind: Kind, field: Option<&str>, message: &str) -> PyResult<PyErr> {
    let module = py.import("vsa._errors")?;
    let class = module.getattr(kind.class())?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("kind", kind.name())?;
    kwargs.set_item("field", field)?;
    let instance = class.call((message,), Some(&kwargs))?;
    Ok(PyErr::from_value(instance))
}

/// A bad argument: `vsa.ConfigError` (a `ValueError`) naming `field`.
pub fn config(field: &str, message: impl Into<String>) -> PyErr {
    error(Kind::Config, Some(field), message)
}

/// The core's configuration error (it names the field, the value and the allowed range).
pub fn from_config(e: vsa_core::ConfigError) -> PyErr {
    config(e.field, e.to_string())
}
