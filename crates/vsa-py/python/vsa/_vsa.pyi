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
from types import TracebackType
from collections.abc import Callable, Sequence
from typing import Protocol, Self, final

from typing_extensions import disjoint_base

class _Stepper(Protocol):
    def step(self, t_ns: int, states: dict[str, npt.NDArray[Any]], /) -> dict[str, Any]: ...

@disjoint_base
class Device:
    @property
    def joints(self) -> int: ...
    @property
    def kind(self) -> str: ...
    @property
    def closed(self) -> bool: ...
    @property
    def is_enabled(self) -> bool: ...
    @property
    def now_ns(self) -> int: ...
    def limits(self) -> dict[str, npt.NDArray[np.float64]]: ...
    def read(self) -> dict[str, npt.NDArray[Any]]: ...
    def command(
        self,
        *,
        equilibrium_rad: npt.ArrayLike | None = None,
        stiffness_nm_per_rad: npt.ArrayLike | None = None,
        preset_rad: npt.ArrayLike | None = None,
        motor_1_rad: npt.ArrayLike | None = None,
        motor_2_rad: npt.ArrayLike | None = None,
    ) -> None: ...
    def activate(self) -> None: ...
    def deactivate(self) -> None: ...
    def wait_until_ns(self, t_ns: int) -> None: ...
    def close(self) -> None: ...
    def __enter__(self) -> Self: ...
    def __exit__(
        self,
        *_args: type[BaseException] | BaseException | TracebackType | None,
    ) -> bool: ...

@final
class Sim(Device):
    def __new__(
        cls,
        *,
        spring: str = "linear",
        inertia_kg_m2: float = 0.00326,
        damping_nm_s_per_rad: float = 0.01,
        k_min_nm_per_rad: float = 0.3,
        k_max_nm_per_rad: float = 1.0,
        shaft_rad: float = 0.0,
        shaft_rad_per_sec: float = 0.0,
        dt_secs: float = 1e-3,
    ) -> Sim: ...

@final
class QbmoveBus(Device):
    def __new__(
        cls,
        port: str,
        *,
        ids: Sequence[int] = ...,
        baud: int = 2000000,
        timeout_secs: float = 0.004,
        retries: int = 0,
    ) -> QbmoveBus: ...
    @staticmethod
    def virtual(
        ids: Sequence[int] = ...,
        *,
        clock: str = "virtual",
        baud: int = 2000000,
        timeout_secs: float = 0.004,
        retries: int = 0,
    ) -> QbmoveBus: ...

@final
class VirtualQbmoveServer:
    def __new__(cls, ids: Sequence[int] = ..., *, baud: int = 2000000) -> VirtualQbmoveServer: ...
    @property
    def path(self) -> str: ...
    @property
    def ids(self) -> list[int]: ...
    @property
    def is_running(self) -> bool: ...
    def motors_on(self) -> list[bool]: ...
    def snapshot(self) -> list[dict[str, Any]]: ...
    def stop(self) -> None: ...
    def __enter__(self) -> Self: ...
    def __exit__(
        self,
        *_args: type[BaseException] | BaseException | TracebackType | None,
    ) -> bool: ...

def run_controller(
    device: Device,
    controller: Callable[[int, dict[str, npt.NDArray[Any]]], dict[str, Any]] | _Stepper,
    *,
    rate_hz: float,
    duration_secs: float,
    out: str | os.PathLike[str] | None = None,
) -> dict[str, Any]: ...

__all__ += ["Device", "Sim", "QbmoveBus", "VirtualQbmoveServer", "run_controller"]
