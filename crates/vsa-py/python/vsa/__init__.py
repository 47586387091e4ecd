"""``vsa``: control of variable-stiffness actuators, first of all the qbmove.

The Rust libraries of the ``vsa`` workspace (the papers' laws and planners, the simulators, the
qbmove bus, the MCAP log reader) as a Python module, numpy float64 arrays in and out. Every
function documents the shapes and units of its arguments; long calls release the GIL.

Errors are :class:`VsaError` subclasses, one per kind (:class:`ConfigError` for a bad argument,
also a ``ValueError``; :class:`LimitError`, :class:`TimeoutError`, ...).
"""

from __future__ import annotations

from ._errors import (
    ConfigError,
    ConvergenceError,
    DisconnectedError,
    DivergedError,
    LimitError,
    ProtocolError,
    TimeoutError,
    UnsupportedError,
    VsaError,
)
from ._vsa import __version__, lqr, read_log, read_topic, run, simulate_damping_batch

# models and simulation

# kick and hammer

# energy and throw

# TVLQR, ILC, iLQR
from ._vsa import IlcLearner, discrete_tvlqr, ilqr, tvlqr

# devices

__all__ = [
    "__version__",
    "lqr",
    "read_topic",
    "read_log",
    "run",
    "simulate_damping_batch",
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

# models and simulation

# kick and hammer

# energy and throw

# TVLQR, ILC, iLQR
__all__ += ["tvlqr", "discrete_tvlqr", "IlcLearner", "ilqr"]

# devices
