"""Beyond one machine (issue 16, item 3): a sweep on a dask LocalCluster of worker processes
equals the serial run; results and errors cross process boundaries by pickle."""

from __future__ import annotations

import importlib.util
import pathlib
import pickle

import numpy as np
import pytest

import vsa

EXAMPLE = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "dask_sweep.py"


def load_example():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("dask_sweep", EXAMPLE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_sweep_on_a_local_cluster_equals_the_serial_run() -> None:
    distributed = pytest.importorskip("dask.distributed")
    ex = load_example()
    inertias = [0.00326, 0.0045]
    k_maxes = [0.8, 1.0, 1.2]
    serial = ex.sweep(inertias, k_maxes)
    assert serial.shape == (2, 3, len(ex.IMPULSES_NM_S))
    # The paper's point (0.00326 kg m², 1.0 N m/rad, 0.0683 N m s): 0.894 s (test_damping.py).
    paper = ex.IMPULSES_NM_S.index(0.0683)
    assert serial[0, 1, paper] == pytest.approx(0.894, abs=5e-4)
    # The grid is not flat: the sweep sees the parameters.
    assert np.unique(np.round(serial[:, :, paper], 6)).size > 3
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        # Worker processes, not threads of this one.
        pids = set(client.run(lambda: __import__("os").getpid()).values())
        assert len(pids) == 2 and __import__("os").getpid() not in pids
        remote = ex.sweep(inertias, k_maxes, ex.dask_mapper(client))
    np.testing.assert_array_equal(remote, serial)


def test_results_pickle() -> None:
    r = vsa.simulate_damping_batch([0.0683, 0.1])
    back = pickle.loads(pickle.dumps(r))
    assert back.keys() == r.keys()
    for k in r:
        np.testing.assert_array_equal(back[k], r[k])
        assert back[k].dtype == r[k].dtype


def test_errors_raised_in_a_worker_arrive_as_the_same_class() -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        fut = client.submit(vsa.simulate_damping_batch, [0.0683], inertia_kg_m2=-1.0)
        with pytest.raises(vsa.ConfigError) as e:
            fut.result()
    assert e.value.field == "inertia_kg_m2"
    assert "inertia_kg_m2" in str(e.value)
