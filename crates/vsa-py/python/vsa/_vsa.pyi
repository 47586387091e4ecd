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
def sea_kick(
    model: str,
    *,
    terminal_time_secs: float = 2.0,
    stiffness_nm_per_rad: float = 6.25,
    inertia_kg_m2: float = 1.0,
    u_max: float | None = None,
    samples: int = 1001,
) -> dict[str, Any]: ...
def vsa_kick(
    *,
    terminal_time_secs: float = 2.0,
    inertia_kg_m2: float = 1.0,
    theta_max_rad: float = ...,
    k_min_nm_per_rad: float = 1.0,
    k_max_nm_per_rad: float = 6.25,
    samples: int = 1001,
) -> dict[str, Any]: ...
def kick_search(
    *,
    terminal_time_secs: float = 2.0,
    relaxation: str = "free",
    inertia_kg_m2: float = 1.0,
    theta_max_rad: float = ...,
    k_min_nm_per_rad: float = 1.0,
    k_max_nm_per_rad: float = 6.25,
    samples: int = 1001,
) -> dict[str, Any]: ...
def kick_ilqr(
    *,
    terminal_time_secs: float = 2.5,
    steps: int = 200,
    start: str | npt.ArrayLike | None = None,
    inertia_kg_m2: float = 1.0,
    theta_max_rad: float = ...,
    k_min_nm_per_rad: float = 1.0,
    k_max_nm_per_rad: float = 6.25,
    continuation: bool | None = None,
    rho: float = 10.0,
    epsilon: float = 1e-6,
    position_tolerance_rad: float = 1e-7,
    max_outer_iterations: int = 20,
    max_iterations: int = 200,
) -> dict[str, Any]: ...
def constrained_sea_kick(
    *,
    terminal_time_secs: float = 2.0,
    stiffness_nm_per_rad: float = 6.25,
    inertia_kg_m2: float = 1.0,
    theta_max_rad: float = ...,
    motor_speed_max_rad_per_sec: float = 3.0,
    motor_accel_max_rad_per_sec2: float = 30.0,
    reversals: int = 1,
    samples: int = 1001,
) -> dict[str, Any]: ...
def optimal_constant_stiffness(
    model: str,
    *,
    terminal_time_secs: float = 2.0,
    inertia_kg_m2: float = 1.0,
    u_max: float | None = None,
    samples: int = 1001,
) -> dict[str, Any]: ...
def free_time_optimum(
    model: str,
    *,
    stiffness_nm_per_rad: float = 6.25,
    inertia_kg_m2: float = 1.0,
    u_max: float | None = None,
    samples: int = 1001,
) -> dict[str, Any]: ...
def constrained_optimal_stiffness(
    *,
    terminal_time_secs: float = 1.9,
    theta_max_rad: float = ...,
    motor_speed_max_rad_per_sec: float = 3.0,
    motor_accel_max_rad_per_sec2: float = 30.0,
    omega_min_rad_per_sec: float = 0.5,
    omega_max_rad_per_sec: float = 8.0,
    grid_samples: int = 16,
    reversals: int = 1,
) -> dict[str, Any]: ...
def hammer(
    *,
    inertia_kg_m2: float = 1.0,
    theta_max_rad: float = ...,
    k_min_nm_per_rad: float = 1.0,
    k_max_nm_per_rad: float = 6.25,
    samples: int = 1001,
) -> dict[str, Any]: ...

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
def energy_optimum(
    *,
    model: str = "two-link",
    actuation: str = "sea",
    index: str = "j1",
    amplitude_rad: npt.ArrayLike | None = None,
    offset_rad: npt.ArrayLike | None = None,
    phase_rad: npt.ArrayLike | None = None,
    omega_rad_per_sec: float | None = None,
    mass_kg: npt.ArrayLike | None = None,
    length_m: npt.ArrayLike | None = None,
    motor_inertia_kg_m2: npt.ArrayLike | None = None,
    damping_nm_s_per_rad: npt.ArrayLike | None = None,
    gravity_m_per_s2: float | None = None,
    k_min_nm_per_rad: float = 1e-3,
    k_max_nm_per_rad: float = 100.0,
) -> dict[str, Any]: ...
def energy_cost_map(
    stiffness_nm_per_rad: npt.ArrayLike,
    preload_rad: npt.ArrayLike | None = None,
    *,
    actuation: str = "sea",
    model: str = "two-link",
    amplitude_rad: npt.ArrayLike | None = None,
    offset_rad: npt.ArrayLike | None = None,
    phase_rad: npt.ArrayLike | None = None,
    omega_rad_per_sec: float | None = None,
    mass_kg: npt.ArrayLike | None = None,
    length_m: npt.ArrayLike | None = None,
    motor_inertia_kg_m2: npt.ArrayLike | None = None,
    damping_nm_s_per_rad: npt.ArrayLike | None = None,
    gravity_m_per_s2: float | None = None,
) -> dict[str, Any]: ...
def energy_closed_forms(
    amplitude_rad: float,
    offset_rad: float,
    omega_rad_per_sec: float,
    *,
    inertia_kg_m2: float,
    mgl_nm: float,
    damping_nm_s_per_rad: float = 0.0,
    motor_inertia_kg_m2: float | None = None,
) -> dict[str, float]: ...
def plan_throw(
    *,
    variants: Sequence[str] | None = None,
    sea_presets_rad: npt.ArrayLike | None = None,
    horizon_secs: float = 1.0,
    steps: int = 200,
    max_iterations: int = 200,
    epsilon: float = 1e-6,
    effort_weight: float = 0.0,
    deflection_limit_rad: float | None = None,
    deflection_weight: float = 1e7,
    bandwidth: str = "bound",
    preset_speed_share: float = 0.2,
    equilibrium_alpha_per_sec: float = 25.0,
    preset_alpha_per_sec: float = 15.0,
    upper_length_m: float = 0.1,
    elbow_mass_kg: float = 0.6,
    elbow_inertia_kg_m2: float = 0.001,
    forearm_length_m: float = 0.15,
    forearm_mass_kg: float = 0.05,
    ball_mass_kg: float = 0.06,
    damping_nm_s_per_rad: float = 0.0,
    gravity_m_per_s2: float = 9.81,
    base_angle_rad: float | None = None,
    shoulder_height_m: float = 1.0,
    spring_a_per_rad: float = 6.7328,
    spring_k_nm: float = 0.0222,
    spring_m_nm_per_rad: float = 0.5,
    preset_max_rad: float = 0.5752427954571154,
    motor_limit_rad: float = 2.8762139772855773,
    motor_speed_max_rad_per_sec: float = 8.0,
) -> dict[str, Any]: ...

__all__ += ["energy_optimum", "energy_cost_map", "energy_closed_forms", "plan_throw"]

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
