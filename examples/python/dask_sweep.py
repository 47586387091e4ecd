"""Settling time over inertia × maximum stiffness, on a dask.distributed cluster (issue 16, item 3).

The damping experiment of D3.2.2 §2.4.1 (the switching law, eq. (23)) for every pair of a grid of
link inertias and maximum stiffnesses, each grid point one ``vsa.simulate_damping_batch`` call
over the impulses. The points are independent, so any executor that maps a function over them
runs the sweep: here a ``dask.distributed`` cluster of worker processes, each with its own
interpreter that imports ``vsa``; the result equals the serial loop's, value for value, because
each point is a pure function of its arguments.

Run it (a local cluster of two worker processes; pass a scheduler address to use a real one):

    python examples/python/dask_sweep.py
    python examples/python/dask_sweep.py tcp://scheduler:8786

With Ray the same sweep is ``ray.get([ray.remote(settling_point).remote(i, k) for i, k in
points(...)])`` (see docs/python.md, "Beyond one machine").
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence

import numpy as np

import vsa

#: The impulses of every grid point (N m s): the paper's 0.0683 and two around it.
IMPULSES_NM_S = (0.04, 0.0683, 0.1)


def settling_point(inertia_kg_m2: float, k_max_nm_per_rad: float) -> np.ndarray:
    """The settling times (s) of :data:`IMPULSES_NM_S` for one grid point (NaN: not settled)."""
    r = vsa.simulate_damping_batch(
        np.array(IMPULSES_NM_S),
        law="switching",
        inertia_kg_m2=inertia_kg_m2,
        k_max_nm_per_rad=k_max_nm_per_rad,
        duration_secs=4.0,
    )
    return r["settling_time_secs"]


def points(inertias: Sequence[float], k_maxes: Sequence[float]) -> list[tuple[float, float]]:
    """The grid, row-major: every inertia with every maximum stiffness."""
    return [(float(i), float(k)) for i in inertias for k in k_maxes]


def sweep(
    inertias: Sequence[float],
    k_maxes: Sequence[float],
    mapper: Callable[[Callable[[float, float], np.ndarray], Iterable[tuple[float, float]]], list[np.ndarray]]
    | None = None,
) -> np.ndarray:
    """Settling times, shape ``(len(inertias), len(k_maxes), len(IMPULSES_NM_S))``.

    ``mapper(f, pts)`` returns ``[f(*p) for p in pts]`` in order, however it likes; ``None`` runs
    the loop here, in this process.
    """
    pts = points(inertias, k_maxes)
    if mapper is None:
        results = [settling_point(*p) for p in pts]
    else:
        results = mapper(settling_point, pts)
    return np.array(results).reshape(len(inertias), len(k_maxes), len(IMPULSES_NM_S))


def dask_mapper(client):  # type: ignore[no-untyped-def]
    """A mapper that submits each grid point to the dask cluster behind ``client``."""

    def mapper(f, pts):  # type: ignore[no-untyped-def]
        futures = client.map(f, [p[0] for p in pts], [p[1] for p in pts], pure=False)
        return client.gather(futures)

    return mapper


def main(argv: list[str]) -> None:
    from dask.distributed import Client, LocalCluster

    inertias = np.linspace(0.002, 0.005, 4)
    k_maxes = np.linspace(0.6, 1.4, 5)
    if len(argv) > 1:
        client = Client(argv[1])
        cluster = None
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True)
        client = Client(cluster)
    try:
        grid = sweep(inertias, k_maxes, dask_mapper(client))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    paper = IMPULSES_NM_S.index(0.0683)
    print("settling time (s) of the paper's impulse, rows: inertia (kg m²), columns: k_max (N m/rad)")
    print("          " + " ".join(f"{k:7.2f}" for k in k_maxes))
    for i, row in zip(inertias, grid[:, :, paper]):
        print(f"{i:9.4f} " + " ".join(f"{t:7.3f}" for t in row))


if __name__ == "__main__":
    main(sys.argv)
