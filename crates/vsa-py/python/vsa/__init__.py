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
from ._vsa import Arm, Joint, LinearSpring, Link, QbmoveSpring, simulate, simulate_batch

# kick and hammer
from ._vsa import (
    sea_kick,
    vsa_kick,
    kick_search,
    kick_ilqr,
    constrained_sea_kick,
    optimal_constant_stiffness,
    free_time_optimum,
    constrained_optimal_stiffness,
    hammer,
)

# energy and throw
from ._vsa import energy_closed_forms, energy_cost_map, energy_optimum, plan_throw

# TVLQR, ILC, iLQR
from ._vsa import IlcLearner, discrete_tvlqr, ilqr, tvlqr

# devices
from ._vsa import Device, QbmoveBus, Sim, VirtualQbmoveServer, run_controller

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
__all__ += ["LinearSpring", "QbmoveSpring", "Joint", "Link", "Arm", "simulate", "simulate_batch"]

# kick and hammer
__all__ += [
    "sea_kick",
    "vsa_kick",
    "kick_search",
    "kick_ilqr",
    "constrained_sea_kick",
    "optimal_constant_stiffness",
    "free_time_optimum",
    "constrained_optimal_stiffness",
    "hammer",
]

# energy and throw
__all__ += ["energy_optimum", "energy_cost_map", "energy_closed_forms", "plan_throw"]

# TVLQR, ILC, iLQR
__all__ += ["tvlqr", "discrete_tvlqr", "IlcLearner", "ilqr"]

# devices
__all__ += ["Device", "Sim", "QbmoveBus", "VirtualQbmoveServer", "run_controller"]
