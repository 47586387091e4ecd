"""vsa's models and simulation: springs against eq. (2)/(87), simulate against scipy's solve_ivp,
the damping law against simulate_damping_batch, batch == serial, pickle, bad input."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import vsa

A, K, M = 6.7328, 0.0222, 0.5  # D3.2.2 eq. (87)


# --- springs ------------------------------------------------------------------------------------


def test_qbmove_spring_is_eq_87_and_the_sum_of_two_springs() -> None:
    s = vsa.QbmoveSpring()
    phi = np.linspace(-0.5, 0.5, 41)[:, None]
    d = np.linspace(0.0, s.preset_max_rad, 7)[None, :]
    tau = s.torque(phi, d)
    assert tau.shape == (41, 7)
    eq87 = 2 * K * np.cosh(A * d) * np.sinh(A * phi) + M * phi
    two = K * np.sinh(A * (phi - d)) + K * np.sinh(A * (phi + d)) + M * phi
    np.testing.assert_allclose(tau, eq87, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(tau, two, rtol=1e-12, atol=1e-15)
    sigma = s.stiffness(phi, d)
    np.testing.assert_allclose(sigma, 2 * A * K * np.cosh(A * d) * np.cosh(A * phi) + M, rtol=1e-13)
    energy = s.energy(phi, d)
    np.testing.assert_allclose(energy, 2 * K * np.cosh(A * d) * (np.cosh(A * phi) - 1) / A + M * phi**2 / 2,
                               rtol=1e-12, atol=1e-16)
    # Scalars in, a float out; the stiffness range at zero deflection, 0.799 to 7.69 N m/rad.
    assert isinstance(s.stiffness(0.0, 0.0), float)
    lo, hi = s.stiffness_range
    assert lo == pytest.approx(2 * A * K + M, rel=1e-14)
    assert hi == pytest.approx(2 * A * K * math.cosh(A * 3000 * math.pi / 16384) + M, rel=1e-14)
    assert (round(lo, 3), round(hi, 2)) == (0.799, 7.69)
    # The inverse, and the motor-angle form (r = (m1 + m2)/2, d = (m1 − m2)/2).
    target = np.array([0.8, 1.0, 3.0, 7.0])
    np.testing.assert_allclose(s.stiffness(0.0, s.preset_for_stiffness(target)), target, rtol=1e-12)
    m1, m2, q = 0.7, 0.1, 0.45
    assert s.torque_from_motors(q, m1, m2) == s.torque(q - 0.5 * (m1 + m2), 0.5 * (m1 - m2))
    assert s.stiffness_from_motors([q, q], m1, m2).tolist() == [s.stiffness(q - 0.5 * (m1 + m2), 0.5 * (m1 - m2))] * 2


def test_linear_spring_is_eq_2() -> None:
    s = vsa.LinearSpring(k_min_nm_per_rad=0.2, k_max_nm_per_rad=2.0)
    assert s.stiffness_range == (0.2, 2.0)
    phi = np.array([-0.3, 0.0, 0.5])
    assert s.torque(phi, 1.5).tolist() == (1.5 * phi).tolist()
    assert s.stiffness(phi, 1.5).tolist() == [1.5] * 3
    np.testing.assert_allclose(s.energy(phi, 1.5), 0.5 * 1.5 * phi**2, rtol=1e-15)


# --- simulate against solve_ivp ----------------------------------------------------------------


def joint_rhs(joint: vsa.Joint, r: float, u: float):
    """I q̈ = −τ_e(q − r, u) − b q̇, with the spring's closed form written out here."""
    spring = joint.spring
    inertia, b = joint.inertia_kg_m2, joint.damping_nm_s_per_rad

    def tau_e(phi: float) -> float:
        if isinstance(spring, vsa.QbmoveSpring):
            a, k, m = spring.a_per_rad, spring.k_nm, spring.m_nm_per_rad
            return 2 * k * math.cosh(a * u) * math.sinh(a * phi) + m * phi
        return u * phi

    return lambda t, x: [x[1], (-tau_e(x[0] - r) - b * x[1]) / inertia]


def arm2_rhs(arm: vsa.Arm, u: np.ndarray):
    """The textbook two-link arm with a qbmove spring in each joint (D3.2.2 eq. (1), (87))."""
    l1, l2 = arm.links
    s1, s2 = arm.springs
    b = arm.damping_nm_s_per_rad
    g = arm.gravity_m_per_s2

    def tau_e(s: vsa.QbmoveSpring, phi: float, d: float) -> float:
        return 2 * s.k_nm * math.cosh(s.a_per_rad * d) * math.sinh(s.a_per_rad * phi) + s.m_nm_per_rad * phi

    def f(t: float, x: np.ndarray) -> list[float]:
        q1, q2, v1, v2 = x
        c2, s2_ = math.cos(q2), math.sin(q2)
        m11 = (l1.inertia_kg_m2 + l2.inertia_kg_m2 + l1.mass_kg * l1.com_m**2
               + l2.mass_kg * (l1.length_m**2 + l2.com_m**2 + 2 * l1.length_m * l2.com_m * c2))
        m12 = l2.inertia_kg_m2 + l2.mass_kg * (l2.com_m**2 + l1.length_m * l2.com_m * c2)
        m22 = l2.inertia_kg_m2 + l2.mass_kg * l2.com_m**2
        h = l2.mass_kg * l1.length_m * l2.com_m * s2_
        cor = np.array([-h * (2 * v1 * v2 + v2 * v2), h * v1 * v1])
        grav = np.array([
            g * (l1.mass_kg * l1.com_m + l2.mass_kg * l1.length_m) * math.cos(q1)
            + g * l2.mass_kg * l2.com_m * math.cos(q1 + q2),
            g * l2.mass_kg * l2.com_m * math.cos(q1 + q2),
        ])
        tau = np.array([
            -tau_e(s1, q1 - u[0], u[1]) - b[0] * v1,
            -tau_e(s2, q2 - u[2], u[3]) - b[1] * v2,
        ])
        qdd = np.linalg.solve([[m11, m12], [m12, m22]], tau - cor - grav)
        return [v1, v2, qdd[0], qdd[1]]

    return f


def integrate_held(rhs_for, x0: np.ndarray, inputs: np.ndarray, dt: float) -> np.ndarray:
    """DOP853 with tight tolerances, the inputs held over each step (the same zero-order hold)."""
    xs = [np.asarray(x0, float)]
    for k, u in enumerate(inputs):
        sol = solve_ivp(rhs_for(u), (k * dt, (k + 1) * dt), xs[-1], method="DOP853", rtol=1e-12, atol=1e-13)
        xs.append(sol.y[:, -1])
    return np.array(xs)


# Tolerance: RK4's global error is O(h⁴). At dt = 1 ms the linear joint's fastest mode is
# ω = √(k_max/I) = √(1/0.00326) = 17.5 rad/s (ωh = 0.0175): local error ~(ωh)⁵/120 ≈ 1.4e-11 per
# step relative, ≈ 1e-8 relative over 1000 steps (measured 4.4e-9 rad/s on a 3 rad/s swing:
# tolerance 1e-8). The qbmove joint at d ≤ 0.3 and deflections ≤ 0.3 rad has
# σ ≤ 2·6.7328·0.0222·cosh(2.02)² + 0.5 ≈ 8 N m/rad, ω ≈ 50 rad/s, (ωh)⁵/120 ≈ 2.6e-9 per step,
# ≈ 3e-6 over 1000 steps if it stayed that stiff; it does not (measured 3.8e-8 rad/s):
# tolerance 1e-6. Both still fail for a wrong sign or coefficient (1e-2 within 100 steps).


@pytest.mark.parametrize("spring", [vsa.LinearSpring(), vsa.QbmoveSpring()])
def test_the_joint_matches_solve_ivp(spring) -> None:
    joint = vsa.Joint(spring=spring)
    dt, steps = 1e-3, 1000
    rng = np.random.default_rng(3)
    lo, hi = spring.input_range
    hi = min(hi, 0.3) if isinstance(spring, vsa.QbmoveSpring) else hi
    # Inputs held in blocks of 50 steps: equilibrium in ±0.2 rad, stiffness input in range.
    blocks = np.column_stack([rng.uniform(-0.2, 0.2, steps // 50), rng.uniform(lo, hi, steps // 50)])
    inputs = np.repeat(blocks, 50, axis=0)
    x0 = np.array([0.1, 2.0])
    r = vsa.simulate(joint, inputs, x0=x0, dt_secs=dt)
    assert r["time_secs"].shape == (steps + 1,)
    assert r["state"].shape == (steps + 1, 2)
    assert r["inputs"].shape == (steps, 2)
    np.testing.assert_array_equal(r["inputs"], inputs)
    np.testing.assert_array_equal(r["state"][0], x0)
    assert r["time_secs"][-1] == pytest.approx(1.0)
    ref = integrate_held(lambda u: joint_rhs(joint, u[0], u[1]), x0, inputs, dt)
    err = np.abs(r["state"] - ref).max()
    # Measured: 4.4e-9 (linear), 3.8e-8 (qbmove), both on the velocity.
    tol = 1e-8 if isinstance(spring, vsa.LinearSpring) else 1e-6
    assert err < tol, err
    # The motion is not trivial (the test could fail): it swings by tenths of a radian.
    assert np.ptp(r["state"][:, 0]) > 0.1


def test_the_two_link_qbmove_arm_matches_solve_ivp() -> None:
    arm = vsa.Arm(gravity_m_per_s2=9.81)
    assert arm.dof == 2 and arm.nx == 4 and arm.nu == 4
    dt, steps = 1e-3, 500
    t = np.arange(steps) * dt
    inputs = np.column_stack([0.3 * np.sin(4 * t), np.full(steps, 0.2), -0.2 * np.cos(3 * t), np.full(steps, 0.1)])
    x0 = np.array([0.2, -0.3, 0.0, 1.0])
    r = vsa.simulate(arm, inputs, x0=x0, dt_secs=dt)
    assert r["state"].shape == (steps + 1, 4)
    ref = integrate_held(lambda u: arm2_rhs(arm, u), x0, inputs, dt)
    err = np.abs(r["state"] - ref).max(axis=0)
    # Positions 1e-7, velocities 1e-5 (measured 3e-8 and 2.5e-6: the light second link's fast
    # mode, ω ≈ 60 rad/s, is where RK4's h⁴ error shows); it is RK4's truncation error and not
    # a model mismatch: halving the step divides it by 2⁴ = 16.
    assert err[:2].max() < 1e-7 and err[2:].max() < 1e-5, err
    assert np.ptp(r["state"][:, 1]) > 0.1
    half = vsa.simulate(arm, np.repeat(inputs, 2, axis=0), x0=x0, dt_secs=dt / 2)
    ref_half = integrate_held(lambda u: arm2_rhs(arm, u), x0, np.repeat(inputs, 2, axis=0), dt / 2)
    err_half = np.abs(half["state"][::2] - ref_half[::2]).max()
    assert 12 < err.max() / err_half < 20, (err.max(), err_half)
    # The mass matrix is the textbook one too.
    l1, l2 = arm.links
    q2 = -0.7
    m = arm.mass_matrix([0.1, q2])
    m12 = l2.inertia_kg_m2 + l2.mass_kg * (l2.com_m**2 + l1.length_m * l2.com_m * math.cos(q2))
    assert m[0, 1] == pytest.approx(m12, rel=1e-14) and m[1, 0] == m[0, 1]


def test_held_inputs_equal_repeated_rows() -> None:
    joint = vsa.Joint()
    a = vsa.simulate(joint, [0.1, 0.5], x0=[0.0, 1.0], duration_secs=0.3)
    b = vsa.simulate(joint, np.tile([0.1, 0.5], (300, 1)), x0=[0.0, 1.0])
    np.testing.assert_array_equal(a["state"], b["state"])


# --- the damping law ---------------------------------------------------------------------------


@pytest.mark.parametrize("law", ["switching", "anticipated", "kmin", "kmax"])
def test_a_law_run_agrees_with_simulate_damping_batch(law: str) -> None:
    impulses = [0.0683, 0.03, -0.1]
    batch = vsa.simulate_damping_batch(impulses, law=law, duration_secs=3.0)
    for i, j in enumerate(impulses):
        r = vsa.simulate(vsa.Joint(), law=law, impulse_nm_s=j, duration_secs=3.0)
        assert r["settling_time_secs"] == batch["settling_time_secs"][i], (law, j)
        assert r["peak_deflection_rad"] == batch["peak_deflection_rad"][i]
        assert r["stiffness_switches"] == batch["stiffness_switches"][i]
        # The trajectory behind it: at rest until the impact, then the measured peak; the
        # stiffness row is what the law picked (k_min or k_max), the inputs its commands.
        state = r["state"]
        assert state.shape == (3001, 2)
        assert np.all(state[:200] == 0.0)
        assert np.abs(state[200:, 0]).max() == batch["peak_deflection_rad"][i]
        assert set(np.unique(r["inputs"][:, 1])) <= {0.3, 1.0}
        if law == "switching":
            # Eq. (23) on each tick's state: k_max iff q·q̇ > 0.
            want = np.where(state[:-1, 0] * state[:-1, 1] > 0, 1.0, 0.3)
            np.testing.assert_array_equal(r["inputs"][:, 1], want)


def test_the_papers_switching_case_settles_at_0_894() -> None:
    r = vsa.simulate(vsa.Joint(), law="switching", impulse_nm_s=0.0683)
    assert float(r["settling_time_secs"]) == pytest.approx(0.894, abs=5e-4)
    assert int(r["stiffness_switches"]) == 37
    # Settling read off the trajectory: the last sample outside |q| ≤ 0.05 is just before it.
    q = r["state"][:, 0]
    last_out = np.nonzero(np.abs(q) > 0.05)[0][-1]
    assert r["time_secs"][last_out] - 0.2 < float(r["settling_time_secs"]) <= r["time_secs"][last_out + 1] - 0.2


def test_the_law_on_the_qbmove_arm_damps_both_joints() -> None:
    arm = vsa.Arm(gravity_m_per_s2=0.0)
    r = vsa.simulate(arm, law="switching", impulse_nm_s=0.05, impact_joint=1, duration_secs=3.0)
    assert r["state"].shape == (3001, 4)
    assert r["stiffness_nm_per_rad"].shape == (3001, 2)
    soft = vsa.simulate(arm, law="kmin", impulse_nm_s=0.05, impact_joint=1, duration_secs=3.0)
    # Eq. (23) dissipates faster than the soft spring alone.
    energy = lambda s: np.abs(s["state"][-500:, 2:]).max()
    assert energy(r) < energy(soft)


# --- batch == serial ---------------------------------------------------------------------------


def test_batch_over_initial_states_equals_serial() -> None:
    arm = vsa.Arm(gravity_m_per_s2=9.81)
    rng = np.random.default_rng(7)
    x0s = rng.uniform(-0.3, 0.3, (9, 4))
    inputs = np.tile([0.0, 0.2, 0.1, 0.3], (400, 1))
    b = vsa.simulate_batch(arm, inputs, x0=x0s)
    assert b["state"].shape == (9, 401, 4) and b["inputs"].shape == (9, 400, 4)
    for i in range(9):
        s = vsa.simulate(arm, inputs, x0=x0s[i])
        np.testing.assert_array_equal(b["state"][i], s["state"])
        np.testing.assert_array_equal(b["inputs"][i], s["inputs"])
    np.testing.assert_array_equal(b["time_secs"], s["time_secs"])


def test_batch_over_models_inputs_and_impulses_equals_serial() -> None:
    joints = [vsa.Joint(inertia_kg_m2=i) for i in (0.002, 0.00326, 0.005)]
    inputs = np.random.default_rng(1).uniform([-0.1, 0.3], [0.1, 1.0], (3, 200, 2))
    b = vsa.simulate_batch(joints, inputs, x0=[0.0, 1.0])
    for i, j in enumerate(joints):
        np.testing.assert_array_equal(b["state"][i], vsa.simulate(j, inputs[i], x0=[0.0, 1.0])["state"])
    impulses = np.linspace(-0.1, 0.1, 7)
    b = vsa.simulate_batch(vsa.Joint(), law="switching", impulse_nm_s=impulses, duration_secs=2.0)
    d = vsa.simulate_damping_batch(impulses, duration_secs=2.0)
    np.testing.assert_array_equal(b["settling_time_secs"], d["settling_time_secs"])
    np.testing.assert_array_equal(b["stiffness_switches"], d["stiffness_switches"])
    for i, j in enumerate(impulses):
        s = vsa.simulate(vsa.Joint(), law="switching", impulse_nm_s=j, duration_secs=2.0)
        np.testing.assert_array_equal(b["state"][i], s["state"])
        np.testing.assert_array_equal(b["stiffness_nm_per_rad"][i], s["stiffness_nm_per_rad"])


# --- pickle, repr ------------------------------------------------------------------------------


def test_models_pickle_and_give_the_same_results() -> None:
    models = [
        vsa.LinearSpring(k_min_nm_per_rad=0.2),
        vsa.QbmoveSpring(m_nm_per_rad=0.0),
        vsa.Link.qbmove_cube(),
        vsa.Link.rod(mass_kg=0.3, length_m=0.2),
        vsa.Joint(inertia_kg_m2=0.004, spring=vsa.QbmoveSpring()),
        vsa.Arm([vsa.Link.qbmove_cube(), vsa.Link.rod(mass_kg=0.3, length_m=0.2), vsa.Link()],
                springs=[vsa.QbmoveSpring(), vsa.LinearSpring(), vsa.QbmoveSpring(k_nm=0.03)],
                damping_nm_s_per_rad=[0.01, 0.02, 0.0], gravity_m_per_s2=9.81, base_angle_rad=0.5),
    ]
    for m in models:
        back = pickle.loads(pickle.dumps(m))
        assert back == m and type(back) is type(m)
        assert repr(back) == repr(m)
        assert repr(m).startswith(type(m).__name__ + "(")
    arm = models[-1]
    back = pickle.loads(pickle.dumps(arm))
    u = np.tile([0.0, 0.2, 0.1, 0.5, 0.0, 0.1], (100, 1))
    np.testing.assert_array_equal(vsa.simulate(arm, u)["state"], vsa.simulate(back, u)["state"])
    assert arm.dof == 3 and arm.damping_nm_s_per_rad.tolist() == [0.01, 0.02, 0.0]
    assert isinstance(arm.springs[1], vsa.LinearSpring)


# --- bad input ---------------------------------------------------------------------------------


def bad(field: str, f, *args, **kw) -> str:
    with pytest.raises(vsa.ConfigError) as e:
        f(*args, **kw)
    assert e.value.field == field, (field, str(e.value))
    assert field in str(e.value)
    return str(e.value)


def test_bad_input_names_the_argument() -> None:
    joint = vsa.Joint()
    u = np.tile([0.0, 0.5], (10, 1))
    bad("inertia_kg_m2", vsa.Joint, inertia_kg_m2=-1.0)
    bad("damping_nm_s_per_rad", vsa.Joint, damping_nm_s_per_rad=float("nan"))
    bad("spring", vsa.Joint, spring="qbmove")
    bad("k_min_nm_per_rad", vsa.LinearSpring, k_min_nm_per_rad=2.0)
    bad("a_per_rad", vsa.QbmoveSpring, a_per_rad=0.0)
    bad("mass_kg", vsa.Link, mass_kg=-0.1)
    bad("links", vsa.Arm, [vsa.Link()] * 4)
    bad("links", vsa.Arm, [])
    bad("springs", vsa.Arm, springs=[vsa.QbmoveSpring()] * 3)
    bad("damping_nm_s_per_rad", vsa.Arm, damping_nm_s_per_rad=[0.01, -1.0])
    bad("model", vsa.simulate, "joint", u)
    assert "(10, 3)" in bad("inputs", vsa.simulate, joint, np.zeros((10, 3)))
    bad("inputs", vsa.simulate, joint, [[0.0, float("nan")]])
    bad("inputs", vsa.simulate, joint, [["a", "b"]])
    assert "1.5" in bad("inputs", vsa.simulate, joint, [[0.0, 1.5]])  # k beyond k_max
    bad("inputs", vsa.simulate, joint)
    bad("x0", vsa.simulate, joint, u, x0=[0.0, 0.0, 0.0])
    bad("x0", vsa.simulate, joint, u, x0=[0.0, float("inf")])
    assert "RK4 stability" in bad("dt_secs", vsa.simulate, joint, u, dt_secs=0.2)
    bad("dt_secs", vsa.simulate, joint, u, dt_secs=-1e-3)
    bad("duration_secs", vsa.simulate, joint, [0.0, 0.5], duration_secs=0.0105)
    bad("duration_secs", vsa.simulate, joint, u, duration_secs=1.0)
    bad("law", vsa.simulate, joint, law="pid")
    bad("inputs", vsa.simulate, joint, u, law="switching")
    bad("k_min_nm_per_rad", vsa.simulate, joint, law="switching", k_min_nm_per_rad=0.1)
    bad("impact_joint", vsa.simulate, joint, law="switching", impact_joint=1)
    bad("horizon_secs", vsa.simulate, joint, law="anticipated", horizon_secs=-0.1)
    bad("impulse_nm_s", vsa.simulate, joint, law="switching", impulse_nm_s=float("nan"))
    bad("impulse_nm_s", vsa.simulate, joint, u, impulse_nm_s=0.1)  # open loop has no impact
    assert "0 to 0" in bad("impact_joint", vsa.simulate, joint, law="switching", impact_joint=-1)
    # The closed loop's parameters are refused in open loop, not ignored.
    for name, value in [
        ("k_max_nm_per_rad", 0.9),
        ("equilibrium_rad", 0.1),
        ("horizon_secs", 0.01),
        ("accel_filter_secs", 0.02),
        ("impact_at_secs", 0.5),
        ("impact_joint", 1),
        ("band_rad", 0.1),
    ]:
        assert "closed-loop run" in bad(name, vsa.simulate, joint, u, **{name: value})
    bad("deflection_rad", vsa.QbmoveSpring().torque, [0.1, float("nan")], 0.2)
    bad("preset_rad", vsa.QbmoveSpring().torque, [0.1, 0.2], [0.1, 0.2, 0.3])
    bad("stiffness_nm_per_rad", vsa.QbmoveSpring().preset_for_stiffness, 20.0)
    # The batch: sizes that disagree, and a member's failure names the member.
    bad("inputs", vsa.simulate_batch, joint, np.zeros((3, 10, 2)) + [0.0, 0.5], x0=np.zeros((4, 2)))
    bad("model", vsa.simulate_batch, [joint, vsa.Arm()], u)
    msg = bad("inputs", vsa.simulate_batch, joint, np.stack([u, u + [0.0, 1.0]]))
    assert msg.startswith("member 1:")


def test_a_diverging_run_raises_diverged() -> None:
    # Within the step check at 0.5 rad of deflection, but released far beyond it the qbmove
    # spring (cosh) stiffens until RK4 blows up.
    with pytest.raises(vsa.DivergedError):
        vsa.simulate(vsa.Joint(spring=vsa.QbmoveSpring()), [0.0, 0.5], x0=[3.0, 0.0], duration_secs=1.0,
                     dt_secs=1e-3)
