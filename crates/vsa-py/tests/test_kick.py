"""The kick and hammer bindings: the paper's numbers (docs/kick.md, the core's tests), a CasADi +
Ipopt direct solve of the same 200-interval problem, pickling, bad input."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import vsa

PI = math.pi


def test_sea_kick_table_i_at_the_defaults() -> None:
    # docs/kick.md, `vsa kick --model sea-*` at T = 2 s, k = 6.25 (ω = 2.5 rad/s): the switch
    # instant (4 decimals) and the planned speed (5 decimals).
    for model, t1, speed in [
        ("position", 1.6504, 19.57696),
        ("speed", 0.7758, 9.83126),
        ("acceleration", 0.4389, 38.71441),
    ]:
        r = vsa.sea_kick(model)
        assert r["switch_times_secs"].shape == (1,)
        assert r["switch_times_secs"][0] == pytest.approx(t1, abs=5e-5), model
        assert r["final_speed_rad_per_sec"] == pytest.approx(speed, abs=5e-6), model
        assert abs(r["final_position_rad"]) <= 1e-9, model
        t = r["time_secs"]
        assert t.shape == (1001,) and t.dtype == np.float64 and t[-1] == 2.0
        for key in ["input", "motor_rad", "position_rad", "velocity_rad_per_sec"]:
            assert r[key].shape == (1001,), key
        assert r["velocity_rad_per_sec"][-1] == pytest.approx(speed, abs=5e-6)
        assert ("motor_rad_per_sec" in r) == (model != "position")
    # The aliases of the CLI's Table I columns.
    assert vsa.sea_kick("S")["final_speed_rad_per_sec"] == vsa.sea_kick("speed")["final_speed_rad_per_sec"]


def test_sea_kick_plan_is_consistent_with_an_rk4_simulation() -> None:
    # Model A's plan: integrate q̈ = ω²(θ − q) with the returned θ(t) (RK4 on the grid).
    r = vsa.sea_kick("acceleration", samples=20001)
    t, th = r["time_secs"], r["motor_rad"]
    w2 = r["omega_rad_per_sec"] ** 2
    h = t[1] - t[0]
    q, v = 0.0, 0.0
    for i in range(len(t) - 1):
        a, b = th[i], th[i + 1]
        m = 0.5 * (a + b)
        k1q, k1v = v, w2 * (a - q)
        k2q, k2v = v + 0.5 * h * k1v, w2 * (m - q - 0.5 * h * k1q)
        k3q, k3v = v + 0.5 * h * k2v, w2 * (m - q - 0.5 * h * k2q)
        k4q, k4v = v + h * k3v, w2 * (b - q - h * k3q)
        q += h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    assert abs(q) < 1e-4
    assert v == pytest.approx(r["final_speed_rad_per_sec"], rel=1e-5)


def test_model_s_reaches_four_times_the_motor_speed() -> None:
    # VSA Kick paper §I (ref. [10]), the core's sea test: ωT = 2π gives t₁ = T/2, 4 u_max.
    r = vsa.sea_kick("speed", stiffness_nm_per_rad=1.0, terminal_time_secs=2 * PI)
    assert r["switch_times_secs"][0] == pytest.approx(PI, abs=1e-12)
    assert r["final_speed_rad_per_sec"] == pytest.approx(12.0, rel=1e-12)
    # The optimal constant stiffness of model S: ω* = 2π/T, 4 u_max (§III-A).
    o = vsa.optimal_constant_stiffness("speed", terminal_time_secs=2.0)
    assert o["omega_rad_per_sec"] == pytest.approx(PI, rel=1e-6)
    assert o["final_speed_rad_per_sec"] == pytest.approx(12.0, rel=1e-9)
    assert o["stiffness_nm_per_rad"] == pytest.approx(PI**2, rel=1e-5)
    assert o["plan"]["final_speed_rad_per_sec"] == o["final_speed_rad_per_sec"]
    f = vsa.free_time_optimum("speed", stiffness_nm_per_rad=6.25)
    assert f["terminal_time_secs"] == pytest.approx(2 * PI / 2.5, rel=1e-6)
    assert f["final_speed_rad_per_sec"] == pytest.approx(12.0, rel=1e-9)
    # Model A: one ω*T for every T (the speed scales as T).
    a1 = vsa.optimal_constant_stiffness("A", terminal_time_secs=1.0)
    a2 = vsa.optimal_constant_stiffness("A", terminal_time_secs=2.0)
    assert a1["omega_rad_per_sec"] * 1.0 == pytest.approx(a2["omega_rad_per_sec"] * 2.0, rel=1e-6)
    # Model P has none.
    with pytest.raises(vsa.UnsupportedError) as e:
        vsa.optimal_constant_stiffness("position")
    assert e.value.field == "model"


def test_vsa_kick_theorem_1() -> None:
    # docs/kick.md and the core's vsa tests at T = 2 s: k_max → k_min at π/(2ω_max) = 0.6283 s,
    # θ and k back at 1.40231 s (5e-5), 28.9166 rad/s (1e-3); the CLI's playback table 28.91663.
    r = vsa.vsa_kick(terminal_time_secs=2.0)
    assert r["structure"] == "s2_s12"
    assert r["soften_secs"] == pytest.approx(PI / 5.0, abs=1e-12)
    assert r["stiffen_secs"] == pytest.approx(1.40231, abs=5e-5)
    assert r["final_speed_rad_per_sec"] == pytest.approx(28.91663, abs=5e-6)
    np.testing.assert_allclose(r["switch_times_secs"], [r["soften_secs"], r["theta_switch_secs"]])
    assert abs(r["final_position_rad"]) < 1e-9
    assert r["transition_time_secs"] == pytest.approx(PI / 2.5, rel=1e-15)
    assert r["velocity_rad_per_sec"][-1] == pytest.approx(r["final_speed_rad_per_sec"], rel=1e-9)
    assert set(np.unique(r["stiffness_nm_per_rad"])) == {1.0, 6.25}
    # Below T_t the stiff SEA: one θ switch.
    s = vsa.vsa_kick(terminal_time_secs=1.0)
    assert s["structure"] == "sea_stiff" and s["switch_times_secs"].shape == (1,)
    assert np.all(s["stiffness_nm_per_rad"] == 6.25)


def test_kick_search_class_b_and_a() -> None:
    # The core's check tests: class (b) at 1 and 2 s (10.929737, 28.916630, pinned to 1e-6);
    # ilqr.rs's table: class (b) at 2.5 s 35.187888, the wind-up (θ = +θ_max first, two θ
    # switches).
    for t, v in [(1.0, 10.929737), (2.0, 28.916630)]:
        r = vsa.kick_search(terminal_time_secs=t)
        assert r["final_speed_rad_per_sec"] == pytest.approx(v, abs=1e-6), t
    b = vsa.kick_search(terminal_time_secs=2.5)
    assert b["final_speed_rad_per_sec"] == pytest.approx(35.187888, abs=1e-6)
    assert b["theta_start_rad"] == PI and b["theta_switch_times_secs"].shape == (2,)
    assert abs(b["final_position_rad"]) < 1e-6
    assert b["velocity_rad_per_sec"][-1] == pytest.approx(b["final_speed_rad_per_sec"], rel=1e-9)
    # Class (a) at the hammer time T_h = 2.7378 s peaks at the hammer speed (34.459177).
    a = vsa.kick_search(terminal_time_secs=2.7378, relaxation="one_reversal")
    assert a["relaxation"] == "one_reversal"
    assert a["final_speed_rad_per_sec"] == pytest.approx(34.459, abs=2e-3)


def test_kick_ilqr_reaches_class_b_at_2_5_seconds() -> None:
    # ilqr.rs's table (200 steps, T = 2.5 s): neutral 35.183892, warm from class (b) 35.185118,
    # warm from Theorem 1 33.842150 (the paper's structure, a local optimum); |q_N| ≤ 1e-7.
    n = vsa.kick_ilqr()
    assert n["converged"] and n["steps"] == 200
    assert n["final_speed_rad_per_sec"] == pytest.approx(35.183892, abs=1e-6)
    assert abs(n["final_position_rad"]) <= 1e-7
    assert n["time_secs"].shape == (201,) and n["position_rad"].shape == (201,)
    assert n["motor_rad"].shape == (200,) and n["stiffness_nm_per_rad"].shape == (200,)
    assert np.all(np.abs(n["motor_rad"]) <= PI)
    assert np.all((n["stiffness_nm_per_rad"] >= 1.0) & (n["stiffness_nm_per_rad"] <= 6.25))
    assert n["velocity_rad_per_sec"][-1] == n["final_speed_rad_per_sec"]
    # Class (b)'s structure: θ starts at +θ_max, two θ switches.
    assert n["motor_rad"][0] > 0 and n["theta_switch_times_secs"].shape == (2,)
    b = vsa.kick_ilqr(start="class_b")
    assert b["final_speed_rad_per_sec"] == pytest.approx(35.185118, abs=1e-6)
    t1 = vsa.kick_ilqr(start="theorem_1")
    assert t1["final_speed_rad_per_sec"] == pytest.approx(33.842150, abs=1e-6)
    assert t1["motor_rad"][0] < 0 and t1["theta_switch_times_secs"].shape == (1,)
    # A given start: the class (b) warm start's own controls converge at once to the same plan.
    g = vsa.kick_ilqr(start=np.column_stack([b["motor_rad"], b["stiffness_nm_per_rad"]]))
    assert g["final_speed_rad_per_sec"] == pytest.approx(b["final_speed_rad_per_sec"], rel=1e-9)
    # The trajectory is the exact oscillator step (eq. (10)) of the controls.
    q, v = exact_rollout(n["motor_rad"], n["stiffness_nm_per_rad"], n["h_secs"])
    np.testing.assert_allclose(q, n["position_rad"], atol=1e-9)
    np.testing.assert_allclose(v, n["velocity_rad_per_sec"], rtol=1e-9, atol=1e-9)


def exact_rollout(theta, k, h, m=1.0):
    """The core's KickDynamics step in numpy: the oscillator about θ over each period."""
    q, v = [0.0], [0.0]
    for th, kk in zip(theta, k):
        w = math.sqrt(kk / m)
        s, c = math.sin(w * h), math.cos(w * h)
        d = q[-1] - th
        q.append(th + d * c + v[-1] * s / w)
        v.append(v[-1] * c - w * d * s)
    return np.array(q), np.array(v)


def test_constrained_sea_kick() -> None:
    # docs/kick.md, `vsa kick --model sea-constrained` at the defaults (T = 2 s, ω = 2.5):
    # θ̈ −30 to 0.1 s, coast, +30 from 0.686 to 0.886 s, coast, the turn at −2.058 rad,
    # 9.38839 rad/s.
    r = vsa.constrained_sea_kick()
    assert r["final_speed_rad_per_sec"] == pytest.approx(9.38839, abs=5e-6)
    assert abs(r["final_position_rad"]) < 1e-6
    assert r["reversals"] == 1
    assert r["turn_positions_rad"] == pytest.approx([-2.058], abs=5e-4)
    np.testing.assert_allclose(r["switch_times_secs"][:3], [0.1, 0.686, 0.886], atol=5e-4)
    assert np.max(np.abs(r["motor_rad"])) <= PI + 1e-9
    assert np.max(np.abs(r["motor_rad_per_sec"])) <= 3.0 + 1e-9
    assert np.max(np.abs(r["motor_rad_per_sec2"])) <= 30.0
    assert r["velocity_rad_per_sec"][-1] == pytest.approx(r["final_speed_rad_per_sec"], rel=1e-6)
    more = vsa.constrained_sea_kick(reversals=3)
    assert more["final_speed_rad_per_sec"] >= r["final_speed_rad_per_sec"]
    # §III-B / docs/kick.md: each Fig. 5 curve has an interior optimum near 11.5-11.9 rad/s.
    o = vsa.constrained_optimal_stiffness(terminal_time_secs=1.9)
    assert 0.5 < o["omega_rad_per_sec"] < 8.0
    assert 11.4 < o["final_speed_rad_per_sec"] < 12.0


def test_hammer() -> None:
    # docs/kick.md and the core's hammer tests: soften at 0.628 s, throw at 2.199 s, hit at
    # 2.7378 s at 34.4592 rad/s (1e-4) = ω_max θ_max √((2+ρ)² − 1), ρ = ω_max/ω_min.
    r = vsa.hammer()
    assert r["soften_at_secs"] == pytest.approx(PI / 5, abs=1e-12)
    assert r["throw_at_secs"] == pytest.approx(PI / 5 + PI / 2, abs=1e-12)
    assert r["hit_at_secs"] == pytest.approx(2.7378, abs=5e-5)
    assert r["final_speed_rad_per_sec"] == pytest.approx(34.4592, abs=1e-4)
    assert r["final_speed_rad_per_sec"] == pytest.approx(2.5 * PI * math.sqrt(4.5**2 - 1), rel=1e-12)
    assert r["backswing_rad"] == pytest.approx(-PI * 3.5, rel=1e-12)
    np.testing.assert_allclose(r["switch_times_secs"], [r["soften_at_secs"], r["throw_at_secs"]])
    # The closed-form plan: the link reaches q = 0 at the hit with the hit speed, and the
    # backswing stops at −θ_max(1 + ρ) at the throw.
    assert abs(r["final_position_rad"]) < 1e-9
    assert r["velocity_rad_per_sec"][-1] == pytest.approx(r["final_speed_rad_per_sec"], rel=1e-9)
    assert np.min(r["position_rad"]) == pytest.approx(r["backswing_rad"], rel=1e-5)


def test_results_pickle() -> None:
    for r in [vsa.sea_kick("A"), vsa.vsa_kick(), vsa.hammer(), vsa.kick_ilqr(terminal_time_secs=2.0)]:
        back = pickle.loads(pickle.dumps(r))
        assert back.keys() == r.keys()
        for k, v in r.items():
            if isinstance(v, np.ndarray):
                np.testing.assert_array_equal(back[k], v)
            elif not isinstance(v, dict):
                assert back[k] == v


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: vsa.sea_kick("speed", terminal_time_secs=0.0), "terminal_time_secs"),
        (lambda: vsa.sea_kick("speed", terminal_time_secs=float("nan")), "terminal_time_secs"),
        (lambda: vsa.sea_kick("speed", stiffness_nm_per_rad=-1.0), "stiffness_nm_per_rad"),
        (lambda: vsa.sea_kick("jerk"), "model"),
        (lambda: vsa.sea_kick("speed", samples=1), "samples"),
        # Model P with ωT = 2π has no switching time in (0, T).
        (lambda: vsa.sea_kick("position", terminal_time_secs=2 * PI / 2.5), "terminal_time_secs"),
        (lambda: vsa.vsa_kick(k_min_nm_per_rad=7.0), "k_min_nm_per_rad"),
        (lambda: vsa.vsa_kick(inertia_kg_m2=0.0), "inertia_kg_m2"),
        (lambda: vsa.kick_search(relaxation="c"), "relaxation"),
        (lambda: vsa.kick_ilqr(steps=0), "steps"),
        (lambda: vsa.kick_ilqr(start="warm"), "start"),
        (lambda: vsa.kick_ilqr(steps=10, start=np.zeros((9, 2))), "start"),
        (lambda: vsa.kick_ilqr(steps=2, start=[[0.0, 1.0], [float("nan"), 1.0]]), "start"),
        (lambda: vsa.kick_ilqr(rho=-1.0), "rho"),
        (lambda: vsa.constrained_sea_kick(reversals=4), "reversals"),
        (lambda: vsa.constrained_sea_kick(motor_speed_max_rad_per_sec=0.0), "motor_speed_max_rad_per_sec"),
        (lambda: vsa.hammer(theta_max_rad=-1.0), "theta_max_rad"),
        (lambda: vsa.hammer(k_min_nm_per_rad=0.0), "k_min_nm_per_rad"),
    ],
)
def test_bad_input_names_the_argument(call, field) -> None:
    with pytest.raises(vsa.ConfigError) as e:
        call()
    assert e.value.field == field
    assert isinstance(e.value, ValueError)
    assert field in str(e.value) or field in ("model", "relaxation", "start", "samples", "steps")


def test_planner_failures_are_convergence_errors() -> None:
    # One inner solve from the neutral start cannot reach |q_N| ≤ 1e-7.
    with pytest.raises(vsa.ConvergenceError, match="not converged"):
        vsa.kick_ilqr(max_outer_iterations=1)
    # One iLQR iteration per inner solve cannot either; the error says where it stopped.
    with pytest.raises(vsa.ConvergenceError, match=r"q\(T\) = "):
        vsa.kick_ilqr(terminal_time_secs=2.0, max_iterations=1, max_outer_iterations=3)


# The CasADi direct solve of the same 200-interval problem (issue 16 item 4).


def casadi_kick(ca, t=2.5, n=200, m=1.0, th=PI, kmin=1.0, kmax=6.25, eps=1e-6, start=None):
    """The iLQR's discrete problem (ilqr.rs) by multiple shooting with Ipopt.

    The same step (the exact oscillator about θ, ω = √(k/m), over h = T/N), the same cost
    (−q̇_N + Σ ½εh‖(u − u_c)/s‖², ε = 1e-6), q_N = 0 as an equality (the iLQR's augmented
    Lagrangian converges to it), the same boxes and the same start (θ = 0, k mid-range, the
    link at rest: the iLQR's neutral start). Returns (speed, controls (n, 2), states (n+1, 2)).
    """
    h = t / n
    xs, us = ca.SX.sym("x", 2), ca.SX.sym("u", 2)
    w = ca.sqrt(us[1] / m)
    s, c, d = ca.sin(w * h), ca.cos(w * h), xs[0] - us[0]
    step = ca.Function("step", [xs, us], [ca.vertcat(us[0] + d * c + xs[1] * s / w, xs[1] * c - w * d * s)])
    u = ca.SX.sym("U", 2, n)
    x = ca.SX.sym("X", 2, n)  # x_1 … x_N
    prev = ca.horzcat(ca.SX.zeros(2, 1), x[:, :-1])
    defects = step.map(n)(prev, u) - x
    uc = np.array([0.0, 0.5 * (kmin + kmax)])
    sc = np.array([th, 0.5 * (kmax - kmin)])
    cost = -x[1, n - 1] + 0.5 * eps * h * ca.sumsqr((u - uc) / sc)
    g = ca.vertcat(ca.vec(defects), x[0, n - 1])
    z = ca.vertcat(ca.vec(u), ca.vec(x))
    solver = ca.nlpsol(
        "kick",
        "ipopt",
        {"x": z, "f": cost, "g": g},
        {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10},
    )
    lbz = np.concatenate([np.tile([-th, kmin], n), np.full(2 * n, -np.inf)])
    ubz = np.concatenate([np.tile([th, kmax], n), np.full(2 * n, np.inf)])
    z0 = np.concatenate([np.tile(uc, n), np.zeros(2 * n)]) if start is None else start
    zero = np.zeros(2 * n + 1)
    return solver, (z0, lbz, ubz, zero)


def test_kick_against_a_casadi_ipopt_direct_solve() -> None:
    ca = pytest.importorskip("casadi")
    solver, (z0, lbz, ubz, zero) = casadi_kick(ca)
    r = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=zero, ubg=zero)
    assert solver.stats()["success"], solver.stats()["return_status"]
    z = np.array(r["x"]).ravel()
    uc = z[:400].reshape(200, 2)
    xc = np.vstack([[0.0, 0.0], z[400:].reshape(200, 2)])
    v_ipopt = xc[-1, 1]
    ours = vsa.kick_ilqr(terminal_time_secs=2.5, steps=200)  # the same neutral start
    v_vsa = ours["final_speed_rad_per_sec"]
    # Same optimum within 1e-3, relative (the speed is 35 rad/s: relative is the scale-free
    # statement, and 1e-3 relative is the core's own tolerance against class (b)). Seen: Ipopt
    # 35.185119, the iLQR 35.183892 (−3.5e-5; a neighbouring optimum, docs/throw.md).
    assert abs(v_vsa - v_ipopt) <= 1e-3 * abs(v_ipopt), (v_vsa, v_ipopt)
    # The objective: −q̇_N plus the regularization; both ≈ −35.18.
    assert abs(float(r["f"]) - (-v_vsa)) <= 1e-3 * abs(float(r["f"]))
    # Both meet q(T) = 0 and the boxes, and both share the structure (θ = +θ_max first, two
    # θ switches).
    assert abs(xc[-1, 0]) <= 1e-7 and abs(ours["final_position_rad"]) <= 1e-7
    signs = np.sign(uc[:, 0])
    assert signs[0] > 0 and np.count_nonzero(np.diff(signs[np.abs(uc[:, 0]) > 1e-3])) == 2
    # The same discretization: the Ipopt controls rolled out by the core's step reproduce
    # Ipopt's states, and the iLQR's do its.
    q, v = exact_rollout(uc[:, 0], uc[:, 1], 2.5 / 200)
    np.testing.assert_allclose(q, xc[:, 0], atol=1e-6)
    np.testing.assert_allclose(v, xc[:, 1], rtol=1e-6, atol=1e-6)
    # From class (b)'s warm start the iLQR lands on Ipopt's optimum itself (35.185118).
    warm = vsa.kick_ilqr(terminal_time_secs=2.5, start="class_b")
    assert abs(warm["final_speed_rad_per_sec"] - v_ipopt) <= 1e-5 * v_ipopt


def test_optimal_stiffness_bad_terminal_time_names_it() -> None:
    with pytest.raises(vsa.ConfigError, match="terminal_time_secs") as e:
        vsa.optimal_constant_stiffness("speed", terminal_time_secs=-1.0)
    assert e.value.field == "terminal_time_secs"
    with pytest.raises(vsa.ConfigError, match="grid_samples") as e:
        vsa.constrained_optimal_stiffness(grid_samples=1)
    assert e.value.field == "grid_samples"


def test_the_search_releases_the_gil() -> None:
    # While kick_search (0.2-0.7 s of Rust) runs in a thread, this thread keeps running Python;
    # with the GIL held it would block until the call returned (a count of 0 or 1).
    import threading
    import time

    out: dict = {}
    th = threading.Thread(target=lambda: out.update(vsa.kick_search(terminal_time_secs=2.5)))
    th.start()
    time.sleep(0.02)
    count = 0
    while th.is_alive():
        count += 1
    th.join()
    assert out["final_speed_rad_per_sec"] == pytest.approx(35.187888, abs=1e-6)
    assert count > 100
