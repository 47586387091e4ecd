"""Stubs of the native module ``vsa._vsa`` (hand-written; checked with ``mypy.stubtest``)."""

import os
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["__version__", "lqr", "read_log", "read_topic"]

__version__: str

def lqr(
    A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.complex128]]: ...

def read_topic(path: str | os.PathLike[str], topic: str) -> dict[str, npt.NDArray[Any]]: ...
def read_log(path: str | os.PathLike[str]) -> dict[str, Any]: ...
