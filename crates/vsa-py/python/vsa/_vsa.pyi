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
from typing import final

def tvlqr(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    Q: npt.ArrayLike,
    R: npt.ArrayLike,
    *,
    dt_secs: float,
    samples: int | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def discrete_tvlqr(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    Q: npt.ArrayLike,
    R: npt.ArrayLike,
    *,
    dt_secs: float,
    Qf: npt.ArrayLike | None = None,
    steps: int | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def ilqr(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    Q: npt.ArrayLike,
    R: npt.ArrayLike,
    x0: npt.ArrayLike,
    *,
    horizon: int,
    Qf: npt.ArrayLike | None = None,
    u_lo: npt.ArrayLike | None = None,
    u_hi: npt.ArrayLike | None = None,
    u_init: npt.ArrayLike | None = None,
    x_ref: npt.ArrayLike | None = None,
    u_ref: npt.ArrayLike | None = None,
    max_iterations: int = 100,
    tol_gradient: float = 1e-10,
    tol_cost: float = 1e-14,
) -> dict[str, Any]: ...

@final
class IlcLearner:
    def __new__(
        cls,
        q_rad: npt.ArrayLike,
        qd_rad_per_sec: npt.ArrayLike,
        A: npt.ArrayLike,
        b_rad_per_s2_per_rad: npt.ArrayLike,
        *,
        dt_secs: float,
        q_weight: npt.ArrayLike,
        r_weight: float,
        epsilon: float = 0.9,
        feedforward_rad: npt.ArrayLike | None = None,
        q_filter_hz: float | None = None,
    ) -> IlcLearner: ...
    def update(
        self, error: npt.ArrayLike, *, applied_rad: npt.ArrayLike | None = None
    ) -> npt.NDArray[np.float64]: ...
    @property
    def feedforward_rad(self) -> npt.NDArray[np.float64]: ...
    @property
    def nominal_feedforward_rad(self) -> npt.NDArray[np.float64]: ...
    @property
    def iteration(self) -> int: ...
    @property
    def samples(self) -> int: ...
    @property
    def dt_secs(self) -> float: ...
    @property
    def k_on(self) -> npt.NDArray[np.float64]: ...
    @property
    def k_off(self) -> npt.NDArray[np.float64]: ...
    @property
    def s(self) -> npt.NDArray[np.float64]: ...
    @property
    def convergence_factor(self) -> float: ...
    @property
    def position_velocity_ratio_per_sec(self) -> float: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...
    def __getstate__(self) -> tuple[npt.NDArray[np.float64], int]: ...
    def __setstate__(self, state: tuple[npt.ArrayLike, int]) -> None: ...

__all__ += ["tvlqr", "discrete_tvlqr", "IlcLearner", "ilqr"]

# devices
