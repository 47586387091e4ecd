"""The exceptions of `vsa`: one base, :class:`VsaError`, and a subclass per error kind.

Every exception carries the Rust error's detail: ``kind`` (``"config"``, ``"limit"``, ...),
``field`` (the argument or configuration key at fault, or ``None``) and a message that names the
value and the allowed range.
"""

from __future__ import annotations

import builtins

__all__ = [
    "VsaError",
    "ConfigError",
    "ProtocolError",
    "TimeoutError",
    "LimitError",
    "DisconnectedError",
    "UnsupportedError",
    "DivergedError",
    "ConvergenceError",
]


class VsaError(Exception):
    """Base class of every error ``vsa`` raises.

    Parameters
    ----------
    message : str
        What went wrong, naming the value and what was expected.
    kind : str, optional
        The Rust error kind (``"config"``, ``"protocol"``, ``"timeout"``, ``"limit"``,
        ``"disconnected"``, ``"unsupported"``, ``"diverged"``, ``"convergence"``, ``"other"``).
    field : str or None, optional
        The argument or configuration key at fault.
    """

    kind: str
    field: str | None

    def __init__(self, message: str, *, kind: str = "other", field: str | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.field = field

    def __reduce__(self):  # keep kind and field through pickle (multiprocessing, dask)
        return (_rebuild, (type(self), str(self), self.kind, self.field))


def _rebuild(cls: type, message: str, kind: str, field: str | None) -> VsaError:
    return cls(message, kind=kind, field=field)


class ConfigError(VsaError, ValueError):
    """A bad argument or configuration value (wrong shape, NaN, out of range)."""


class ProtocolError(VsaError):
    """A malformed reply on the qbmove bus (bad checksum, wrong length, another device's)."""


class TimeoutError(VsaError, builtins.TimeoutError):
    """A device did not answer within its deadline."""


class LimitError(VsaError, ValueError):
    """A command outside the device's limits; nothing was sent."""


class DisconnectedError(VsaError, ConnectionError):
    """The device or port went away, or the device was closed."""


class UnsupportedError(VsaError):
    """The device or model cannot do what was asked."""


class DivergedError(VsaError, ArithmeticError):
    """A simulation's state stopped being finite."""


class ConvergenceError(VsaError, ArithmeticError):
    """An iterative solver did not converge (or the problem has no solution it can reach)."""
