"""Energy-optimal springs (D3.2.2 §3) and the throw planner (docs/throw.md): the numbers of
docs/energy.md, docs/throw-cli.md and the Rust tests, the closed forms, the maps' minima, bad
input."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import vsa


def rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


# ---------------------------------------------------------------------------------------------
# Energy: docs/energy.md "Numbers" (vsa energy --json; crates/vsa-cli/tests/cli_energy.rs)


def test_table_2_sea_j1_is_vsa_energys_default() -> None:
    r = vsa.energy_optimum()
    k = r["stiffness_nm_per_rad"]
    assert k.shape == (2,) and k.dtype == np.float64
    # cli_energy.rs: |k1 − 0.67| < 0.01, |k2 − 0.0352| < 0.001, |saving − 0.584| < 0.005.
    assert abs(k[0] - 0.67) < 0.01
    assert abs(k[1] - 0.0352) < 0.001
    assert abs(r["saving_vs_rigid_total"] - 0.584) < 0.005
    assert r["saving_vs_rigid_total"] == pytest.approx(
        1.0 - r["cost"].sum() / r["cost_rigid"].sum(), abs=1e-12
    )
    assert np.all(np.isnan(r["preload_rad"]))
    assert r["period_secs"] == pytest.approx(2 * np.pi / 4.5, rel=1e-12)
    assert np.all(r["cost"] <= r["cost_at_k_min"]) and np.all(r["cost"] <= r["cost_at_k_max"])


@pytest.mark.parametrize(
    "actuation, index, k, qe, saving",
    [
        # docs/energy.md: Table 2, SEA J2 "both at K_min = 1e-3", 35.2 %. Joint 1's optimum is
        # in fact eq. (48)'s stationary point 1.0397e-3, 4 % above K_min (the same number
        # `vsa energy --index j2 --json` gives; the docs round it to the bound).
        ("sea", "j2", (1.04e-3, 1e-3), None, 0.352),
        # PEA J1: K̂ (0.429, 0.0372), q̂_e (1.490, 0.119), 96.3 %.
        ("pea", "j1", (0.429, 0.0372), (1.490, 0.119), 0.963),
        # PEA J2: K̂ (0.323, 0.0367), q̂_e (1.500, 0.124), 91.1 %.
        ("pea", "j2", (0.323, 0.0367), (1.500, 0.124), 0.911),
    ],
)
def test_table_2_other_cases(actuation, index, k, qe, saving) -> None:
    r = vsa.energy_optimum(actuation=actuation, index=index)
    # The docs print three significant digits: half a unit in the last place.
    for got, want in zip(r["stiffness_nm_per_rad"], k):
        assert rel(got, want) < 0.5 * 10 ** (np.floor(np.log10(want)) - 2) / want + 1e-12
    if qe is not None:
        for got, want in zip(r["preload_rad"], qe):
            # Three decimals (the docs truncate joint 1's 1.49054 to 1.490).
            assert abs(got - want) <= 1e-3
        assert np.all(r["preload_min_rad"] < r["preload_rad"])
        assert np.all(r["preload_rad"] < r["preload_max_rad"])
    assert abs(r["saving_vs_rigid_total"] - saving) <= 5e-4
    assert r["actuation"] == actuation and r["index"] == index


def test_single_joint_pea_small_amplitude_is_the_resonance() -> None:
    # cli_energy.rs: the horizontal single joint, A = 0.05: K̂ → ω²M = 25·0.135·0.01 within 1e-3.
    r = vsa.energy_optimum(model="single-joint", actuation="pea", gravity_m_per_s2=0.0, amplitude_rad=[0.05])
    expected = 25.0 * 0.135 * 0.01
    assert rel(r["stiffness_nm_per_rad"][0], expected) < 1e-3
    assert r["saving_vs_rigid_total"] > 0.999


@pytest.mark.parametrize("b, a", [(0.3, 0.7), (-0.8, 1.3), (0.0, 0.4), (1.2, 2.6)])
def test_pea_optimum_meets_the_bessel_closed_forms(b: float, a: float) -> None:
    assert check_closed_forms(b, a) >= (0 if (b, a) in [(0.0, 0.4), (-0.8, 1.3)] else 2)


def check_closed_forms(b: float, a: float) -> int:
    # optimal/tests.rs pea_table_1_meets_the_bessel_closed_forms: the numerical Table 1 optimum
    # against §3.4.1's closed forms (J₂'s corrected), K̂ within 1e-10 relative, q̂_e 1e-10.
    m, length, g, w = 0.135, 0.1, 9.81, 4.0
    common = dict(
        model="single-joint",
        actuation="pea",
        amplitude_rad=[a],
        offset_rad=[b],
        phase_rad=[0.0],
        omega_rad_per_sec=w,
        damping_nm_s_per_rad=[0.002],
        k_min_nm_per_rad=1e-4,
        k_max_nm_per_rad=1e4,
    )
    cf = vsa.energy_closed_forms(a, b, w, inertia_kg_m2=m * length**2, mgl_nm=m * g * length, damping_nm_s_per_rad=0.002)
    interior = 0
    for index in ["j1", "j2"]:
        r = vsa.energy_optimum(index=index, **common)
        e_cf = cf[f"pea_{index}_preload_rad"]
        lo, hi = r["preload_min_rad"][0], r["preload_max_rad"][0]
        # vsa energy searches the pre-load over the motion's range widened by 3 rad.
        assert (lo, hi) == pytest.approx((b - a - 3.0, b + a + 3.0), abs=1e-6)
        k_cf = cf[f"pea_{index}_stiffness_nm_per_rad"]
        k, e = r["stiffness_nm_per_rad"][0], r["preload_rad"][0]
        if lo < e_cf < hi and 1e-4 < k_cf < 1e4:
            interior += 1
            assert rel(k, k_cf) <= 1e-10
            assert abs(e - e_cf) <= 1e-10
        else:
            # The closed form is outside the box (a negative K̂, a pre-load beyond the range):
            # the optimum is on its boundary.
            assert k in (1e-4, 1e4) or e in (lo, hi), (k, e, k_cf, e_cf)
    return interior


def test_the_closed_forms() -> None:
    # §3.4.1 by hand (J_n from scipy's values at A = 0.7).
    j0, j1, j2 = 0.8812008886074054, 0.32899574154005894, 0.0587869443641917
    a, b, w, m, mgl = 0.7, 0.3, 4.0, 0.01, 0.05
    cf = vsa.energy_closed_forms(a, b, w, inertia_kg_m2=m, mgl_nm=mgl, motor_inertia_kg_m2=0.005)
    k1 = w * w * m + 8 * mgl * j2 * np.sin(b) / a**2
    assert cf["pea_j1_stiffness_nm_per_rad"] == pytest.approx(k1, rel=1e-14)
    assert cf["pea_j1_preload_rad"] == pytest.approx(b + 2 * mgl * a * j1 * np.cos(b) / (a * a * k1), rel=1e-14)
    k2 = w * w * m + 2 * mgl * j1 * np.sin(b) / a
    assert cf["pea_j2_stiffness_nm_per_rad"] == pytest.approx(k2, rel=1e-14)
    corrected = b + mgl * j0 * np.cos(b) / k2
    printed = b + a * mgl * j0 * np.cos(b) / (a * a * w * w * m + 2 * mgl * j1 * np.sin(b))
    assert cf["pea_j2_preload_rad"] == pytest.approx(corrected, rel=1e-14)
    # docs/energy.md: the corrected pre-load is 0.5420631, the printed one 0.63436.
    assert cf["pea_j2_preload_rad"] == pytest.approx(0.5420631, abs=5e-8)
    assert printed == pytest.approx(0.63436, abs=5e-6)
    assert cf["pea_small_amplitude_stiffness_nm_per_rad"] == pytest.approx(w * w * m + mgl * np.sin(b), rel=1e-15)
    assert cf["sea_j2_small_amplitude_stiffness_nm_per_rad"] == pytest.approx(m * 0.005 * w * w / (m + 0.005), rel=1e-15)
    assert "sea_j2_small_amplitude_stiffness_nm_per_rad" not in vsa.energy_closed_forms(a, b, w, inertia_kg_m2=m, mgl_nm=mgl)


# ---------------------------------------------------------------------------------------------
# Energy: the maps


@pytest.mark.parametrize("index", ["j1", "j2"])
def test_the_sea_maps_minimum_is_the_optimum(index: str) -> None:
    ks = np.geomspace(1e-3, 100.0, 4001)
    mp = vsa.energy_cost_map(ks)
    assert mp[index].shape == (2, ks.size) and mp[index].dtype == np.float64
    np.testing.assert_array_equal(mp["stiffness_nm_per_rad"], ks)
    o = vsa.energy_optimum(index=index)
    ratio = ks[1] / ks[0]
    for j in range(2):
        i = int(np.argmin(mp[index][j]))
        # The grid's best point is within one grid step of K̂, and no grid point is below the
        # optimum (it is the minimum over [K_min, K_max]).
        assert abs(np.log(ks[i] / o["stiffness_nm_per_rad"][j])) <= np.log(ratio) * (1 + 1e-9)
        assert mp[index][j].min() >= o["cost"][j] * (1 - 1e-12)
        # The ends are the costs at the bounds, the rigid cost the limit K → ∞.
        assert mp[index][j][0] == pytest.approx(o["cost_at_k_min"][j], rel=1e-12)
        assert mp[index][j][-1] == pytest.approx(o["cost_at_k_max"][j], rel=1e-12)
        assert mp[f"cost_rigid_{index}"][j] == pytest.approx(o["cost_rigid"][j], rel=1e-12)


@pytest.mark.parametrize("index", ["j1", "j2"])
def test_the_pea_maps_minimum_is_the_optimum(index: str) -> None:
    o = vsa.energy_optimum(actuation="pea", index=index)
    for j in range(2):
        k0, e0 = o["stiffness_nm_per_rad"][j], o["preload_rad"][j]
        ks = np.linspace(0.5 * k0, 1.5 * k0, 201)
        es = np.linspace(e0 - 0.2, e0 + 0.2, 161)
        mp = vsa.energy_cost_map(ks, es, actuation="pea")
        assert mp[index].shape == (2, ks.size, es.size)
        i, l_ = np.unravel_index(int(np.argmin(mp[index][j])), (ks.size, es.size))
        assert abs(ks[i] - k0) <= (ks[1] - ks[0]) * (1 + 1e-9)
        assert abs(es[l_] - e0) <= (es[1] - es[0]) * (1 + 1e-9)
        assert mp[index][j].min() >= o["cost"][j] * (1 - 1e-12)
        # K = 0 is the joint without spring.
        mp0 = vsa.energy_cost_map([0.0], [e0], actuation="pea")
        assert mp0[index][j, 0, 0] == pytest.approx(o["cost_rigid"][j], rel=1e-12)


def test_results_pickle() -> None:
    for r in [
        vsa.energy_optimum(actuation="pea"),
        vsa.energy_cost_map([0.1, 1.0]),
        vsa.energy_closed_forms(0.5, 0.1, 5.0, inertia_kg_m2=0.00135, mgl_nm=0.132),
    ]:
        back = pickle.loads(pickle.dumps(r))
        assert back.keys() == r.keys()
        for key, v in r.items():
            np.testing.assert_array_equal(back[key], v)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(model="three-link"), "model"),
        (dict(actuation="rigid"), "actuation"),
        (dict(index="j3"), "index"),
        (dict(mass_kg=[0.34]), "mass_kg"),
        (dict(mass_kg=[0.34, float("nan")]), "mass_kg"),
        (dict(amplitude_rad=[0.45, float("inf")]), "amplitude_rad"),
        (dict(omega_rad_per_sec=-1.0), "omega_rad_per_sec"),
        (dict(k_min_nm_per_rad=0.0), "k_min_nm_per_rad"),
        (dict(k_min_nm_per_rad=10.0, k_max_nm_per_rad=1.0), "k_max_nm_per_rad"),
        (dict(motor_inertia_kg_m2=[1e-5, -1.0]), "motor_inertia_kg_m2"),
    ],
)
def test_energy_bad_input_names_the_argument(kwargs, field) -> None:
    with pytest.raises(vsa.ConfigError) as e:
        vsa.energy_optimum(**kwargs)
    assert e.value.field == field, e.value
    assert field in str(e.value)
    assert isinstance(e.value, ValueError)


def test_map_bad_input_names_the_argument() -> None:
    cases = [
        (([],), {}, "stiffness_nm_per_rad"),
        (([0.0, 1.0],), {}, "stiffness_nm_per_rad"),  # the SEA's K must be > 0
        (([1.0, float("nan")],), {}, "stiffness_nm_per_rad"),
        (([1.0], [0.1]), {}, "preload_rad"),  # no pre-load for the SEA
        (([1.0],), dict(actuation="pea"), "preload_rad"),  # the PEA needs one
        (([1.0], [float("nan")]), dict(actuation="pea"), "preload_rad"),
        (([-1.0], [0.0]), dict(actuation="pea"), "stiffness_nm_per_rad"),
        (([1.0],), dict(mass_kg=[1.0, 2.0, 3.0]), "mass_kg"),
    ]
    for args, kwargs, field in cases:
        with pytest.raises(vsa.ConfigError) as e:
            vsa.energy_cost_map(*args, **kwargs)
        assert e.value.field == field, (args, kwargs, e.value)
    with pytest.raises(vsa.ConfigError) as e:
        vsa.energy_closed_forms(-0.1, 0.0, 1.0, inertia_kg_m2=1.0, mgl_nm=0.0)
    assert e.value.field == "amplitude_rad"


# ---------------------------------------------------------------------------------------------
# Throw


def test_the_rigid_arm_is_vsa_throws() -> None:
    # docs/throw-cli.md's default run: rigid 1.2092 m, 33/52 iterations, converged (cost).
    r = vsa.plan_throw(variants=["rigid"])
    rigid = r["rigid"]
    assert rigid["distance_m"] == pytest.approx(1.2092, abs=5e-5)
    assert (rigid["iterations"], rigid["total_iterations"], rigid["starts"]) == (33, 52, 3)
    assert rigid["converged"] and rigid["stop"] == "converged (cost)"
    assert rigid["accurate"] and rigid["refined_distance_m"] == rigid["distance_m"]
    n = 200
    assert r["steps"] == n and r["release_time_secs"] == 1.0
    assert rigid["time_secs"].shape == (n + 1,) and rigid["time_secs"][-1] == pytest.approx(1.0)
    assert rigid["link_speed_rad_per_sec"].shape == (n + 1, 2)
    assert rigid["commands"].shape == (n, 2)
    # The rigid arm keeps its joint speed bound (8 rad/s).
    assert np.abs(rigid["link_speed_rad_per_sec"]).max() <= 8.0 * (1 + 1e-9)
    assert "vsa" not in r and "sea" not in r and r["sea_presets"] == []
    assert len(r["progress"]) == 3
    assert "stiffness_nm_per_rad" not in rigid


def test_the_stiffest_sea_preset_is_vsa_throws() -> None:
    # docs/throw-cli.md: sea d=0.5752 → 7.6425 m planned (the presets are planned independently,
    # so one preset alone gives the same plan).
    d_max = 0.5752427954571154
    r = vsa.plan_throw(variants=["sea"], sea_presets_rad=[d_max])
    sea = r["sea"]
    assert sea["distance_m"] == pytest.approx(7.6425, abs=5e-5)
    assert sea["preset_rad"] == d_max
    assert [p["preset_rad"] for p in r["sea_presets"]] == [d_max]
    assert r["sea_presets"][0]["distance_m"] == sea["distance_m"]
    n = 200
    # The frozen preset stays frozen (commands and servo states); the motors are r ± d.
    np.testing.assert_array_equal(sea["commands"][:, [1, 3]], d_max)
    np.testing.assert_allclose(sea["preset_trajectory_rad"], d_max, rtol=0, atol=1e-12)
    m = sea["motor_rad"]
    assert m.shape == (n + 1, 2, 2)
    np.testing.assert_allclose(m[:, :, 0] - m[:, :, 1], 2 * sea["preset_trajectory_rad"], atol=1e-12)
    assert np.abs(m).max() <= 2.8762139772855773 + 1e-12
    assert sea["max_omega_h"] <= 2.8
    assert sea["accurate"]
    assert abs(sea["refined_distance_m"] - sea["distance_m"]) <= 0.01 * sea["distance_m"]


def test_a_small_throw_as_the_cli_test() -> None:
    # A smaller run than cli_throw.rs's SMALL (200 steps, one SEA preset 0.575, 40 iterations per
    # start instead of 0.431, 0.575 and 60, to stay well within 20 s on a dev build): as there,
    # the VSA throws at least as far as the best SEA, and both farther than the rigid arm
    # (measured: 8.50, 6.20, 1.21 m planned; the CLI test's executed ones at its settings were
    # 8.9, 6.2, 1.2 m).
    r = vsa.plan_throw(sea_presets_rad=[0.575], max_iterations=40)
    dv, ds, dr = (r[v]["distance_m"] for v in ["vsa", "sea", "rigid"])
    assert dv >= ds > dr
    assert dr == pytest.approx(1.209, abs=1e-3)
    # Progress per start: 3 for the SEA preset, 2·3 + the warm start for the VSA, 3 for rigid.
    assert len(r["progress"]) == 3 + 7 + 3
    assert [p["variant"] for p in r["progress"]] == ["sea"] * 3 + ["vsa"] * 7 + ["rigid"] * 3
    assert all(p["accurate"] for p in r["progress"] if p["variant"] == "vsa" and p["distance_m"] == dv)
    vsa_ = r["vsa"]
    assert vsa_["starts"] == 7 and vsa_["iterations"] <= 40
    assert vsa_["total_iterations"] <= 7 * 40
    n = 200
    for key in ["link_position_rad", "link_speed_rad_per_sec", "equilibrium_rad", "preset_trajectory_rad",
                "stiffness_nm_per_rad", "spring_torque_nm"]:
        assert vsa_[key].shape == (n + 1, 2), key
    assert vsa_["commands"].shape == (n, 4)
    # Every embedded constraint holds on the plan: presets in [0, d_max], motors within range
    # and within the 8 rad/s speed bound of the default bandwidths.
    d = vsa_["preset_trajectory_rad"]
    assert d.min() >= -1e-12 and d.max() <= 0.5752427954571154 + 1e-12
    assert np.abs(vsa_["motor_rad"]).max() <= 2.8762139772855773 + 1e-12
    assert np.abs(vsa_["motor_speed_rad_per_sec"]).max() <= r["bandwidths"]["motor_speed_bound_rad_per_sec"] + 1e-9
    assert r["bandwidths"]["motor_speed_bound_rad_per_sec"] == pytest.approx(8.0, abs=1e-12)
    assert r["bandwidths"]["equilibrium_per_sec"] == pytest.approx(3.7804, abs=1e-4)
    assert r["bandwidths"]["preset_per_sec"] == pytest.approx(7.5607, abs=1e-4)
    # The stiffness is the spring's slope: positive; the VSA starts at the minimum preset.
    assert np.all(vsa_["stiffness_nm_per_rad"] > 0)
    assert vsa_["preset_trajectory_rad"][0].tolist() == [0.0, 0.0]
    # The planned release: the last link state.
    np.testing.assert_array_equal(vsa_["link_position_rad"][0], [0.0, 0.0])
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back["vsa"]["commands"], vsa_["commands"])
    assert back["vsa"]["distance_m"] == dv


def test_the_plan_is_deterministic() -> None:
    a = vsa.plan_throw(variants=["rigid"], max_iterations=10)
    b = vsa.plan_throw(variants=["rigid"], max_iterations=10)
    np.testing.assert_array_equal(a["rigid"]["commands"], b["rigid"]["commands"])
    assert a["rigid"]["distance_m"] == b["rigid"]["distance_m"]
    assert not a["rigid"]["converged"] or a["rigid"]["iterations"] <= 10


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(variants=["catapult"]), "variants"),
        (dict(variants=[]), "variants"),
        (dict(bandwidth="fast"), "bandwidth"),
        (dict(steps=50), "steps"),  # below the RK4 stability bound (124 for the default arm)
        (dict(horizon_secs=-1.0), "horizon_secs"),
        (dict(preset_speed_share=1.5), "preset_speed_share"),
        (dict(sea_presets_rad=[0.1, 2.0]), "sea_presets_rad"),
        (dict(upper_length_m=float("nan")), "upper_length_m"),
        (dict(max_iterations=0), "max_iterations"),
    ],
)
def test_throw_bad_input_names_the_argument(kwargs, field) -> None:
    with pytest.raises(vsa.ConfigError) as e:
        vsa.plan_throw(**kwargs)
    assert e.value.field == field, e.value
    assert field in str(e.value)


def test_no_accurate_plan_is_a_convergence_error() -> None:
    # docs/throw.md: with the paper's bandwidths (25 and 15 1/s) at 200 steps every VSA plan fails
    # the refinement check (here already after 15 iterations per start).
    with pytest.raises(vsa.ConvergenceError) as e:
        vsa.plan_throw(variants=["vsa"], bandwidth="paper", max_iterations=15)
    assert e.value.field == "steps"
    assert "all 6 plans" in str(e.value)
    assert not isinstance(e.value, vsa.ConfigError)
