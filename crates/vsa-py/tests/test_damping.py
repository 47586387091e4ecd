"""vsa.simulate_damping_batch: the paper's numbers, equality with vsa.run's damp, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import vsa


def test_the_papers_case() -> None:
    # D3.2.2 §2.4.1 (README): kmin 2.240 s, kmax 2.072 s, switching 0.894 s (paper 2.06, 2.18,
    # 0.93).
    for law, settling in [("kmin", 2.240), ("kmax", 2.072), ("switching", 0.894)]:
        r = vsa.simulate_damping_batch([0.0683], law=law)
        assert r["settling_time_secs"].shape == (1,)
        assert r["settling_time_secs"][0] == pytest.approx(settling, abs=5e-4), law
    r = vsa.simulate_damping_batch(np.array([0.0683]))
    assert r["stiffness_switches"][0] == 37
    assert r["stiffness_switches"].dtype == np.int64


@pytest.mark.parametrize("law", ["switching", "kmin", "kmax", "anticipated"])
def test_each_member_is_what_vsa_damp_gives(law: str, tmp_path) -> None:
    impulses = np.array([0.0683, 0.01, 0.03, 0.1, 0.2, -0.05])
    r = vsa.simulate_damping_batch(impulses, law=law, duration_secs=3.0)
    for i, x in enumerate(impulses):
        run = vsa.run(
            {
                "experiment": "damp",
                "law": law,
                "duration_secs": 3.0,
                "impact": {"kind": "impulse", "impulse_nms": float(x)},
            },
            out=tmp_path / f"{law}{i}.mcap",
            arrays=False,
        )
        s = run["summary"]["laws"][law]
        want = s["settling_time_secs"]
        got = r["settling_time_secs"][i]
        if want is None:
            assert np.isnan(got)
        else:
            assert got == want, (law, x)
        assert r["peak_deflection_rad"][i] == s["peak_deflection_rad"]
        assert r["stiffness_switches"][i] == s["stiffness_switches"]


def test_a_large_batch_is_independent_of_its_chunking() -> None:
    rng = np.random.default_rng(7)
    impulses = rng.uniform(0.01, 0.2, 1000)
    big = vsa.simulate_damping_batch(impulses, duration_secs=2.0)
    idx = [0, 1, 127, 128, 500, 999]
    small = vsa.simulate_damping_batch(impulses[idx], duration_secs=2.0)
    for k in ("settling_time_secs", "peak_deflection_rad", "stiffness_switches"):
        assert np.array_equal(big[k][idx], small[k], equal_nan=True)
    assert vsa.simulate_damping_batch([])["settling_time_secs"].shape == (0,)


@pytest.mark.parametrize(
    ("kwargs", "field", "needle"),
    [
        ({"impulse_nm_s": [0.1, float("nan")]}, "impulse_nm_s", "member 1"),
        ({"impulse_nm_s": [0.1], "dt_secs": -1.0}, "dt_secs", "dt_secs = -1"),
        ({"impulse_nm_s": [0.1], "law": "pid"}, "law", "pid"),
        ({"impulse_nm_s": [0.1], "k_min_nm_per_rad": 2.0}, None, "k_min"),
        ({"impulse_nm_s": [0.1], "duration_secs": 1.0005, "dt_secs": 1e-3}, "duration_secs", "whole"),
    ],
)
def test_bad_input_names_the_argument(kwargs, field, needle) -> None:
    with pytest.raises(vsa.ConfigError) as info:
        vsa.simulate_damping_batch(**kwargs)
    if field is not None:
        assert info.value.field == field, str(info.value)
    assert needle in str(info.value), str(info.value)


def test_wrong_shapes_are_errors_not_crashes() -> None:
    with pytest.raises((TypeError, ValueError)):
        vsa.simulate_damping_batch([[0.1, 0.2]])
    with pytest.raises(TypeError):
        vsa.simulate_damping_batch(0.1, law=3)
