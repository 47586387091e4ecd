"""Stubs of the native module ``vsa._vsa`` (hand-written; checked with ``mypy.stubtest``)."""

import os
from collections.abc import Sequence
from typing import Any, final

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
__all__ += ["Arm", "Joint", "LinearSpring", "Link", "QbmoveSpring", "simulate", "simulate_batch"]

@final
class LinearSpring:
    def __new__(cls, *, k_min_nm_per_rad: float = 0.3, k_max_nm_per_rad: float = 1.0) -> LinearSpring: ...
    @property
    def k_min_nm_per_rad(self) -> float: ...
    @property
    def k_max_nm_per_rad(self) -> float: ...
    @property
    def stiffness_range(self) -> tuple[float, float]: ...
    @property
    def input_range(self) -> tuple[float, float]: ...
    def torque(self, deflection_rad: npt.ArrayLike, stiffness_nm_per_rad: npt.ArrayLike) -> Any: ...
    def stiffness(self, deflection_rad: npt.ArrayLike, stiffness_nm_per_rad: npt.ArrayLike) -> Any: ...
    def energy(self, deflection_rad: npt.ArrayLike, stiffness_nm_per_rad: npt.ArrayLike) -> Any: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...

@final
class QbmoveSpring:
    def __new__(
        cls,
        *,
        a_per_rad: float = 6.7328,
        k_nm: float = 0.0222,
        m_nm_per_rad: float = 0.5,
        preset_max_rad: float = ...,
    ) -> QbmoveSpring: ...
    @property
    def a_per_rad(self) -> float: ...
    @property
    def k_nm(self) -> float: ...
    @property
    def m_nm_per_rad(self) -> float: ...
    @property
    def preset_max_rad(self) -> float: ...
    @property
    def stiffness_range(self) -> tuple[float, float]: ...
    @property
    def input_range(self) -> tuple[float, float]: ...
    def torque(self, deflection_rad: npt.ArrayLike, preset_rad: npt.ArrayLike) -> Any: ...
    def stiffness(self, deflection_rad: npt.ArrayLike, preset_rad: npt.ArrayLike) -> Any: ...
    def energy(self, deflection_rad: npt.ArrayLike, preset_rad: npt.ArrayLike) -> Any: ...
    def torque_from_motors(
        self, shaft_rad: npt.ArrayLike, motor_1_rad: npt.ArrayLike, motor_2_rad: npt.ArrayLike
    ) -> Any: ...
    def stiffness_from_motors(
        self, shaft_rad: npt.ArrayLike, motor_1_rad: npt.ArrayLike, motor_2_rad: npt.ArrayLike
    ) -> Any: ...
    def preset_for_stiffness(self, stiffness_nm_per_rad: npt.ArrayLike) -> Any: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...

@final
class Joint:
    def __new__(
        cls,
        *,
        inertia_kg_m2: float = 0.00326,
        damping_nm_s_per_rad: float = 0.01,
        spring: LinearSpring | QbmoveSpring | None = None,
    ) -> Joint: ...
    @property
    def inertia_kg_m2(self) -> float: ...
    @property
    def damping_nm_s_per_rad(self) -> float: ...
    @property
    def spring(self) -> LinearSpring | QbmoveSpring: ...
    @property
    def dof(self) -> int: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...

@final
class Link:
    def __new__(
        cls,
        *,
        mass_kg: float = 0.226,
        com_m: float = 0.1,
        inertia_kg_m2: float = 0.001,
        length_m: float = 0.1,
    ) -> Link: ...
    @staticmethod
    def qbmove_cube() -> Link: ...
    @staticmethod
    def rod(*, mass_kg: float, length_m: float) -> Link: ...
    @staticmethod
    def point_mass(*, mass_kg: float, length_m: float) -> Link: ...
    @property
    def mass_kg(self) -> float: ...
    @property
    def com_m(self) -> float: ...
    @property
    def inertia_kg_m2(self) -> float: ...
    @property
    def length_m(self) -> float: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...

@final
class Arm:
    def __new__(
        cls,
        links: Sequence[Link] | None = None,
        *,
        springs: LinearSpring | QbmoveSpring | Sequence[LinearSpring | QbmoveSpring] | None = None,
        damping_nm_s_per_rad: float | npt.ArrayLike | None = None,
        gravity_m_per_s2: float = 0.0,
        base_angle_rad: float = 0.0,
    ) -> Arm: ...
    @property
    def links(self) -> list[Link]: ...
    @property
    def springs(self) -> list[LinearSpring | QbmoveSpring]: ...
    @property
    def damping_nm_s_per_rad(self) -> npt.NDArray[np.float64]: ...
    @property
    def gravity_m_per_s2(self) -> float: ...
    @property
    def base_angle_rad(self) -> float: ...
    @property
    def dof(self) -> int: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    def mass_matrix(self, q: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def __getnewargs_ex__(self) -> tuple[tuple[list[Link]], dict[str, Any]]: ...

def simulate(
    model: Joint | Arm,
    inputs: npt.ArrayLike | None = None,
    *,
    x0: npt.ArrayLike | None = None,
    dt_secs: float = 1e-3,
    duration_secs: float | None = None,
    law: str | None = None,
    k_min_nm_per_rad: float | None = None,
    k_max_nm_per_rad: float | None = None,
    equilibrium_rad: float | npt.ArrayLike | None = None,
    horizon_secs: float = 0.0,
    accel_filter_secs: float = 0.0,
    impulse_nm_s: float | None = None,
    impact_at_secs: float = 0.2,
    impact_joint: int = 0,
    band_rad: float = 0.05,
    max_deflection_rad: float = 0.5,
) -> dict[str, npt.NDArray[Any]]: ...
def simulate_batch(
    model: Joint | Arm | Sequence[Joint | Arm],
    inputs: npt.ArrayLike | None = None,
    *,
    x0: npt.ArrayLike | None = None,
    dt_secs: float = 1e-3,
    duration_secs: float | None = None,
    law: str | None = None,
    k_min_nm_per_rad: float | None = None,
    k_max_nm_per_rad: float | None = None,
    equilibrium_rad: float | npt.ArrayLike | None = None,
    horizon_secs: float = 0.0,
    accel_filter_secs: float = 0.0,
    impulse_nm_s: float | npt.ArrayLike | None = None,
    impact_at_secs: float = 0.2,
    impact_joint: int = 0,
    band_rad: float = 0.05,
    max_deflection_rad: float = 0.5,
) -> dict[str, npt.NDArray[Any]]: ...

# kick and hammer

# energy and throw

# TVLQR, ILC, iLQR

# devices
