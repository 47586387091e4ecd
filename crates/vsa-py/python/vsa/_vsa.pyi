"""Stubs of the native module ``vsa._vsa`` (hand-written; checked with ``mypy.stubtest``)."""

import os
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["__version__", "lqr", "read_log", "read_topic", "run", "simulate_damping_batch"]

__version__: str

def lqr(
    A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.complex128]]: ...

def read_topic(path: str | os.PathLike[str], topic: str) -> dict[str, npt.NDArray[Any]]: ...
def read_log(path: str | os.PathLike[str]) -> dict[str, Any]: ...
def run(
    experiment: str | os.PathLike[str] | dict[str, Any],
    *,
    out: str | os.PathLike[str] | None = None,
    confirm: bool = False,
    arrays: bool = True,
) -> dict[str, Any]: ...
def simulate_damping_batch(
    impulse_nm_s: npt.ArrayLike,
    *,
    law: str = "switching",
    inertia_kg_m2: float = 0.00326,
    k_min_nm_per_rad: float = 0.3,
    k_max_nm_per_rad: float = 1.0,
    damping_nm_s_per_rad: float = 0.01,
    impact_at_secs: float = 0.2,
    duration_secs: float = 5.0,
    dt_secs: float = 1e-3,
) -> dict[str, npt.NDArray[Any]]: ...

# models and simulation

# kick and hammer

# energy and throw

# TVLQR, ILC, iLQR

# devices
