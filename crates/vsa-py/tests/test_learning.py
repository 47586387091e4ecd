"""vsa.tvlqr, vsa.discrete_tvlqr, vsa.IlcLearner and vsa.ilqr against scipy and numpy.

- The continuous TVLQR (D3.2.2 eq. (79)-(80)) against ``scipy.integrate.solve_ivp`` of the
  Riccati ODE at tight tolerances, and its order in ``dt``.
- The discrete recursion against the same recursion written in numpy, up to 8 × 4.
- The ILC learner (eq. (69)-(71), (83)-(86)) stepped trial by trial on a plant written here in
  numpy; its Q-filter against ``scipy.signal``.
- The box-constrained iLQR against the TVLQR on a linear-quadratic problem and against
  ``scipy.optimize`` with bounds.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize
import scipy.signal

import vsa

# ---------------------------------------------------------------------------------------------
# TVLQR (continuous)


def riccati_reference(a_of_t, b_of_t, q, r, t_fin, t_eval):
    """−Ṡ = AᵀS + SA − SBR⁻¹BᵀS + Q, S(t_fin) = 0, by solve_ivp backward in time (DOP853)."""
    rinv = np.linalg.inv(r)

    def rhs(t, y):
        s = y.reshape(2, 2)
        a, b = a_of_t(t), b_of_t(t)
        ds = -(a.T @ s + s @ a - s @ b @ rinv @ b.T @ s + q)
        return ds.ravel()

    sol = scipy.integrate.solve_ivp(
        rhs, (t_fin, 0.0), np.zeros(4), method="DOP853", rtol=1e-13, atol=1e-15,
        t_eval=t_eval[::-1], dense_output=False,
    )
    assert sol.success
    return sol.y.T[::-1].reshape(-1, 2, 2)


Q2 = np.array([[2.0, 0.3], [0.3, 0.5]])
R1 = np.array([[0.7]])


def linear_in_time(t):
    return np.array([[0.0, 1.0], [-4.0 - 2.0 * t, -0.5 + 0.3 * t]])


def b_linear(t):
    return np.array([[0.0], [1.0 + 0.5 * t]])


def sweep(a_of_t, b_of_t, t_fin, dt):
    n = int(round(t_fin / dt)) + 1
    t = np.arange(n) * dt
    a = np.array([a_of_t(x) for x in t])
    b = np.array([b_of_t(x) for x in t])
    k, s = vsa.tvlqr(a, b, Q2, R1, dt_secs=dt)
    return t, k, s


def test_tvlqr_matches_solve_ivp_of_the_riccati_ode_to_rk4_accuracy():
    # Data linear in t between samples: the core's RK4 with interpolated midpoints is fourth
    # order, so at dt = 1e-3 over 3 s its error is O(dt⁴) ≈ 1e-12 of |S| (measured 2.7e-12).
    t_fin = 3.0
    t, k, s = sweep(linear_in_time, b_linear, t_fin, 1e-3)
    ref = riccati_reference(linear_in_time, b_linear, Q2, R1, t_fin, t)
    scale = np.abs(ref).max()
    err = np.abs(s - ref).max()
    assert err <= 1e-11 * scale, err / scale
    # K = R⁻¹BᵀS at every sample (eq. (79)).
    k_ref = np.array([np.linalg.solve(R1, b_linear(x).T @ sr) for x, sr in zip(t, ref)])
    assert np.abs(k - k_ref).max() <= 1e-11 * np.abs(k_ref).max()
    assert k.shape == (len(t), 1, 2) and s.shape == (len(t), 2, 2)
    assert np.all(s[-1] == 0.0) and np.all(k[-1] == 0.0)
    assert np.array_equal(s, np.transpose(s, (0, 2, 1)))


def test_tvlqr_is_fourth_order_for_linear_data_and_second_order_for_curved_data():
    def a_curved(t):
        return np.array([[0.0, 1.0], [-4.0 - 2.0 * np.sin(3.0 * t), -0.5]])

    def b_const(t):
        return np.array([[0.0], [1.0]])

    t_fin = 2.0
    errs = {}
    for name, a_of_t in [("linear", linear_in_time), ("curved", a_curved)]:
        b_of_t = b_linear if name == "linear" else b_const
        t_ref = np.arange(0, 21) * 0.1
        ref = riccati_reference(a_of_t, b_of_t, Q2, R1, t_fin, t_ref)
        out = []
        for dt in (0.02, 0.01):
            t, _, s = sweep(a_of_t, b_of_t, t_fin, dt)
            stride = int(round(0.1 / dt))
            out.append(np.abs(s[::stride] - ref).max())
        errs[name] = out
    # Halving dt divides the error by ~16 (RK4) and by ~4 (the dt²A''/8 midpoint
    # interpolation error of the module docs).
    ratio_lin = errs["linear"][0] / errs["linear"][1]
    ratio_curved = errs["curved"][0] / errs["curved"][1]
    assert 12.0 < ratio_lin < 20.0, errs
    assert 3.0 < ratio_curved < 5.0, errs


def test_tvlqr_long_horizon_reaches_the_closed_form_are_of_the_core_tests():
    # The core's `the_are_closed_form_solves_the_are`: A = [[0, 1], [−160, −4]], B = [0, 160]ᵀ,
    # Q = diag(1, 0), R = 3; S(0) of a 6 s sweep is the ARE solution (the closed loop's
    # eigenvalues are −4.05 ± 13.0j: the transient is exp(−2·4.05·6) ≈ 1e-21 at t = 0; RK4's
    # error at the steady state is rounding, measured 8.5e-15).
    a, c, b, r = 160.0, 4.0, 160.0, 3.0
    g = b * b / r
    s12 = (-a + np.sqrt(a * a + g)) / g
    s22 = (-c + np.sqrt(c * c + g * 2.0 * s12)) / g
    s11 = a * s22 + c * s12 + g * s12 * s22
    am = np.array([[0.0, 1.0], [-a, -c]])
    bm = np.array([[0.0], [b]])
    k, s = vsa.tvlqr(am, bm, np.diag([1.0, 0.0]), [[r]], dt_secs=1e-3, samples=6001)
    expected = np.array([[s11, s12], [s12, s22]])
    assert np.allclose(s[0], expected, rtol=1e-13, atol=0.0)
    care = scipy.linalg.solve_continuous_are(am, bm, np.diag([1.0, 0.0]), [[r]])
    assert np.allclose(s[0], care, rtol=1e-10, atol=0.0)
    k_lqr, _, _ = vsa.lqr(am, bm, np.diag([1.0, 0.0]), [[r]])
    assert np.allclose(k[0], k_lqr, rtol=1e-10, atol=0.0)


def test_tvlqr_constant_and_per_sample_arguments_agree():
    a = linear_in_time(0.0)
    b = b_linear(0.0)
    n = 500
    k1, s1 = vsa.tvlqr(a, b, Q2, R1, dt_secs=1e-3, samples=n)
    k2, s2 = vsa.tvlqr(
        np.repeat(a[None], n, 0), np.repeat(b[None], n, 0), np.repeat(Q2[None], n, 0),
        np.repeat(R1[None], n, 0), dt_secs=1e-3,
    )
    assert np.allclose(s1, s2, rtol=1e-14, atol=1e-300) and np.allclose(k1, k2, rtol=1e-14)
    # Lists are accepted.
    k3, _ = vsa.tvlqr(a.tolist(), b.tolist(), Q2.tolist(), [[0.7]], dt_secs=1e-3, samples=n)
    assert np.array_equal(k1, k3)


def test_tvlqr_bad_input_raises_config_errors_naming_the_argument():
    a, b = linear_in_time(0.0), b_linear(0.0)
    with pytest.raises(vsa.ConfigError, match="discrete_tvlqr") as e:
        vsa.tvlqr(np.eye(3), np.ones((3, 1)), np.eye(3), R1, dt_secs=1e-3, samples=10)
    assert e.value.field == "A"
    with pytest.raises(vsa.ConfigError, match="B") as e:
        vsa.tvlqr(a, np.ones((2, 2)), Q2, R1, dt_secs=1e-3, samples=10)
    assert e.value.field == "B"
    bad = a.copy()
    bad[1, 0] = np.nan
    with pytest.raises(vsa.ConfigError, match=r"A\[1, 0\] = NaN"):
        vsa.tvlqr(bad, b, Q2, R1, dt_secs=1e-3, samples=10)
    with pytest.raises(vsa.ConfigError, match="must agree") as e:
        vsa.tvlqr(np.repeat(a[None], 5, 0), np.repeat(b[None], 6, 0), Q2, R1, dt_secs=1e-3)
    with pytest.raises(vsa.ConfigError, match="samples") as e:
        vsa.tvlqr(a, b, Q2, R1, dt_secs=1e-3)
    assert e.value.field == "samples"
    with pytest.raises(vsa.ConfigError, match="dt_secs"):
        vsa.tvlqr(a, b, Q2, R1, dt_secs=0.0, samples=10)
    with pytest.raises(vsa.ConfigError, match="r") as e:
        vsa.tvlqr(a, b, Q2, [[-1.0]], dt_secs=1e-3, samples=10)
    assert e.value.field == "r"
    with pytest.raises(vsa.ConfigError, match="symmetric"):
        vsa.tvlqr(a, b, [[1.0, 0.5], [0.0, 1.0]], R1, dt_secs=1e-3, samples=10)


# ---------------------------------------------------------------------------------------------
# TVLQR (discrete)


def numpy_discrete_tvlqr(a, b, q, r, dt, qf, steps):
    """S_N = Qf, K_k = (R dt + BᵀS B)⁻¹BᵀS A, S_k = Q dt + AᵀS (A − B K)."""
    n, m = b.shape[-2:]
    at = lambda x, k: x[k] if x.ndim == 3 else x  # noqa: E731
    s = qf.copy()
    ss = [s]
    ks = []
    for k in reversed(range(steps)):
        ak, bk = at(a, k), at(b, k)
        kk = np.linalg.solve(r * dt + bk.T @ s @ bk, bk.T @ s @ ak)
        s = q * dt + ak.T @ s @ (ak - bk @ kk)
        s = 0.5 * (s + s.T)
        ss.append(s)
        ks.append(kk)
    return np.array(ks[::-1]), np.array(ss[::-1])


@pytest.mark.parametrize("n,m", [(1, 1), (2, 1), (4, 2), (8, 4)])
def test_discrete_tvlqr_matches_the_numpy_recursion_up_to_the_core_limit(n, m):
    rng = np.random.default_rng(10 * n + m)
    steps, dt = 60, 0.01
    a = np.eye(n) + dt * rng.uniform(-1, 1, (steps, n, n))
    b = dt * rng.uniform(-1, 1, (steps, n, m))
    c = rng.uniform(-1, 1, (n, n))
    q = c @ c.T + 0.1 * np.eye(n)
    mm = rng.uniform(-1, 1, (m, m))
    r = mm @ mm.T + 0.5 * np.eye(m)
    qf = 3.0 * q
    k, s = vsa.discrete_tvlqr(a, b, q, r, dt_secs=dt, Qf=qf)
    k_ref, s_ref = numpy_discrete_tvlqr(a, b, q, r, dt, qf, steps)
    assert k.shape == (steps, m, n) and s.shape == (steps + 1, n, n)
    assert np.abs(s - s_ref).max() <= 1e-12 * np.abs(s_ref).max()
    assert np.abs(k - k_ref).max() <= 1e-10 * np.abs(k_ref).max()
    assert np.array_equal(s[-1], 0.5 * (qf + qf.T)) or np.allclose(s[-1], qf, rtol=1e-15)


def test_discrete_tvlqr_tends_to_the_continuous_sweep_as_dt_shrinks():
    # Exact (zero-order-hold) discretization of the constant joint; K_k → K_on(t_k), O(dt).
    a = linear_in_time(0.0)
    b = b_linear(0.0)
    t_fin = 2.0
    gaps = []
    for dt in (0.004, 0.002):
        n = int(round(t_fin / dt))
        ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt)
        kd, _ = vsa.discrete_tvlqr(ad, bd, Q2, R1, dt_secs=dt, steps=n)
        kc, _ = vsa.tvlqr(a, b, Q2, R1, dt_secs=dt, samples=n + 1)
        gaps.append(np.abs(kd[: n // 2] - kc[: n // 2]).max() / np.abs(kc).max())
    assert gaps[1] < 5e-3
    assert 1.7 < gaps[0] / gaps[1] < 2.3, gaps


def test_discrete_tvlqr_refuses_sizes_beyond_8_by_4():
    with pytest.raises(vsa.ConfigError, match="1 to 8 states") as e:
        vsa.discrete_tvlqr(np.eye(9), np.ones((9, 1)), np.eye(9), [[1.0]], dt_secs=0.01, steps=3)
    assert e.value.field == "A"
    with pytest.raises(vsa.ConfigError, match="1 to 4 inputs") as e:
        vsa.discrete_tvlqr(np.eye(2), np.ones((2, 5)), np.eye(2), np.eye(5), dt_secs=0.01, steps=3)
    assert e.value.field == "B"
    with pytest.raises(vsa.ConfigError, match="Qf"):
        vsa.discrete_tvlqr(np.eye(2), np.ones((2, 1)), np.eye(2), [[1.0]], dt_secs=0.01, steps=3,
                           Qf=np.eye(3))
    with pytest.raises(vsa.ConfigError, match="steps"):
        vsa.discrete_tvlqr(np.eye(2), np.ones((2, 1)), np.eye(2), [[1.0]], dt_secs=0.01)
    with pytest.raises(vsa.ConfigError, match="positive definite"):
        vsa.discrete_tvlqr(np.eye(2), np.ones((2, 1)), np.eye(2), [[0.0]], dt_secs=0.01, steps=3)


# ---------------------------------------------------------------------------------------------
# ILC

# The joint of the core's ILC tests: σ/I = 160 (rad/s²)/rad, β/I = 4 1/s; the controller's
# model. The plant below has 20 % more inertia than the model (a mismatch ILC must learn).
SIGMA_OVER_I, BETA_OVER_I = 160.0, 4.0
DT = 5e-3  # 200 Hz, the experiments' rate


def model_a():
    return np.array([[0.0, 1.0], [-SIGMA_OVER_I, -BETA_OVER_I]])


def desired(n):
    t = np.arange(n) * DT
    return t, 0.5 * np.sin(2.0 * t), np.cos(2.0 * t)


class Plant:
    """The linear joint ẋ = A x + B r with r held over each period (exact discretization)."""

    def __init__(self, inertia_scale: float = 1.2):
        a = np.array([[0.0, 1.0], [-SIGMA_OVER_I / inertia_scale, -BETA_OVER_I / inertia_scale]])
        b = np.array([[0.0], [SIGMA_OVER_I / inertia_scale]])
        self.ad, self.bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), DT)

    def trial(self, learner: vsa.IlcLearner, q_d, qd_d):
        """One trial from the desired start: r = ff + K_on e each sample; returns (e, r)."""
        ff, k_on = learner.feedforward_rad, learner.k_on
        x = np.array([q_d[0], qd_d[0]])
        n = len(q_d)
        e = np.zeros((n, 2))
        r = np.zeros(n)
        for j in range(n):
            e[j] = [q_d[j] - x[0], qd_d[j] - x[1]]
            r[j] = ff[j] + k_on[j] @ e[j]
            x = self.ad @ x + self.bd[:, 0] * r[j]
        return e, r


def make_learner(n, **kw):
    _, q, qd = desired(n)
    args = dict(dt_secs=DT, q_weight=np.diag([1.0, 0.0]), r_weight=3.0)
    args.update(kw)
    return vsa.IlcLearner(q, qd, model_a(), SIGMA_OVER_I, **args), q, qd


def mean_abs_error(e):
    """D3.2.2 Fig. 34a's measure for one joint: (1/t_fin) ∫|e_q| dt."""
    return float(np.mean(np.abs(e[:, 0])))


def test_ilc_error_decreases_trial_by_trial():
    n = int(round(np.pi / DT))  # one period of the desired trajectory
    learner, q, qd = make_learner(n)
    plant = Plant()
    errors = []
    for _ in range(12):
        e, _ = plant.trial(learner, q, qd)
        errors.append(mean_abs_error(e))
        learner.update(e)
    print("error per trial (rad):", ["%.3g" % x for x in errors])
    assert learner.iteration == 12
    # Eq. (81)-(82): a convergence factor ε < 1, the error falls every trial; the paper
    # reports more than 60 % on each chain, docs/ilc.md 89-97 % in 20 iterations.
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.1 * errors[0], errors


def test_ilc_gains_follow_eq_83_85_86_and_converge_at_rate_epsilon():
    # The core's `offline_gains_follow_eq_83_85_86_and_converge_at_rate_epsilon`: the eq. (82)
    # factor |1 − K_off B| / |1 + R⁻¹BᵀSB| equals ε at every sample, to 1e-12.
    n = 400
    for eps in (0.0, 0.5, 0.9):
        learner, _, _ = make_learner(n, epsilon=eps)
        s, k_off, k_on = learner.s, learner.k_off, learner.k_on
        b, r = SIGMA_OVER_I, 3.0
        alpha = eps * (1.0 + b * b * s[:, 1, 1] / r)
        assert np.allclose(k_off[:, 1], (1.0 + alpha) / b, rtol=1e-14, atol=0.0)
        w = np.ones(n)
        w[[0, -1]] = 0.5
        ratio = np.sum(w * k_on[:, 0]) / np.sum(w * k_on[:, 1])
        assert learner.position_velocity_ratio_per_sec == pytest.approx(ratio, rel=1e-12)
        assert np.allclose(k_off[:, 0], ratio * k_off[:, 1], rtol=1e-12, atol=0.0)
        factor = np.abs(1.0 - k_off[:, 1] * b) / np.abs(1.0 + b * b * s[:, 1, 1] / r)
        assert np.abs(factor - eps).max() < 1e-12
        assert abs(learner.convergence_factor - eps) < 1e-12
        # K_on is the joint's TVLQR gain (vsa.tvlqr with B = [0, b]ᵀ).
        k_ref, s_ref = vsa.tvlqr(model_a(), [[0.0], [b]], np.diag([1.0, 0.0]), [[r]],
                                 dt_secs=DT, samples=n)
        assert np.array_equal(k_on, k_ref[:, 0, :]) and np.array_equal(s, s_ref)


def test_ilc_update_is_eq_69_71_and_applied_defaults_to_the_played_law():
    n = 300
    learner, q, qd = make_learner(n)
    rng = np.random.default_rng(3)
    e = rng.normal(0, 0.01, (n, 2))
    ff0 = learner.feedforward_rad
    r = ff0 + np.einsum("ij,ij->i", learner.k_on, e)
    twin = pickle.loads(pickle.dumps(learner))
    got = learner.update(e)
    assert np.allclose(got, r + np.einsum("ij,ij->i", learner.k_off, e), rtol=1e-15, atol=1e-17)
    # The same with r^k given explicitly (e.g. what a device recorded).
    assert np.array_equal(twin.update(e, applied_rad=r), got)
    assert np.array_equal(learner.feedforward_rad, got)


def test_ilc_q_filter_is_the_zero_phase_butterworth_of_scipy_signal():
    n = 600
    r0 = 0.1 * np.sin(np.arange(n) * DT)
    learner, q, qd = make_learner(n, q_filter_hz=1.0, feedforward_rad=r0)
    rng = np.random.default_rng(4)
    e = rng.normal(0, 0.01, (n, 2))
    raw = r0 + np.einsum("ij,ij->i", learner.k_on + learner.k_off, e)
    got = learner.update(e)
    # Forward then backward through the 2nd-order Butterworth (bilinear, pre-warped: scipy's
    # butter), each pass started in the steady state of its first sample (lfilter_zi).
    bb, aa = scipy.signal.butter(2, 1.0, fs=1.0 / DT)
    zi = scipy.signal.lfilter_zi(bb, aa)
    x = raw - r0
    y, _ = scipy.signal.lfilter(bb, aa, x, zi=zi * x[0])
    z, _ = scipy.signal.lfilter(bb, aa, y[::-1], zi=zi * y[-1])
    expected = z[::-1] + r0
    assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()


def test_ilc_learner_pickles_and_resumes_identically():
    n = int(round(np.pi / DT))
    learner, q, qd = make_learner(n, q_filter_hz=2.0)
    plant = Plant()
    for _ in range(3):
        e, _ = plant.trial(learner, q, qd)
        learner.update(e)
    copy = pickle.loads(pickle.dumps(learner))
    assert copy.iteration == 3 and repr(copy) == repr(learner)
    assert np.array_equal(copy.feedforward_rad, learner.feedforward_rad)
    for _ in range(3):
        e1, _ = plant.trial(learner, q, qd)
        e2, _ = plant.trial(copy, q, qd)
        assert np.array_equal(e1, e2)
        assert np.array_equal(learner.update(e1), copy.update(e2))
    assert copy.iteration == learner.iteration == 6


def test_ilc_bad_input_raises_config_errors_naming_the_argument():
    n = 50
    _, q, qd = desired(n)
    base = dict(dt_secs=DT, q_weight=np.diag([1.0, 0.0]), r_weight=3.0)
    cases = [
        ("epsilon", dict(epsilon=1.0)),
        ("epsilon", dict(epsilon=-0.1)),
        ("r_weight", dict(r_weight=0.0)),
        ("dt_secs", dict(dt_secs=-1.0)),
        ("q_filter_hz", dict(q_filter_hz=150.0)),
        ("q_weight", dict(q_weight=np.eye(3))),
        ("feedforward_rad", dict(feedforward_rad=np.zeros(n + 1))),
    ]
    for field, kw in cases:
        with pytest.raises(vsa.ConfigError) as e:
            vsa.IlcLearner(q, qd, model_a(), SIGMA_OVER_I, **{**base, **kw})
        assert e.value.field == field, (field, str(e.value))
    with pytest.raises(vsa.ConfigError) as e:
        vsa.IlcLearner(q, qd[:-1], model_a(), SIGMA_OVER_I, **base)
    assert e.value.field == "qd_rad_per_sec"
    with pytest.raises(vsa.ConfigError, match="nonzero") as e:
        vsa.IlcLearner(q, qd, model_a(), 0.0, **base)
    assert e.value.field == "b_rad_per_s2_per_rad"
    learner = vsa.IlcLearner(q, qd, model_a(), SIGMA_OVER_I, **base)
    with pytest.raises(vsa.ConfigError, match=r"\(50, 2\)") as e:
        learner.update(np.zeros((n, 3)))
    assert e.value.field == "error"
    bad = np.zeros((n, 2))
    bad[7, 1] = np.inf
    with pytest.raises(vsa.ConfigError, match=r"error\[7, 1\]"):
        learner.update(bad)
    with pytest.raises(vsa.ConfigError) as e:
        learner.update(np.zeros((n, 2)), applied_rad=np.zeros(3))
    assert e.value.field == "applied_rad"
    assert learner.iteration == 0


# ---------------------------------------------------------------------------------------------
# iLQR


def lq_problem(rng, n=4, m=2, dt=0.01):
    """As the core's `lq_data`: the Euler discretization of a random system, continuous weights
    Q_c, R_c and a terminal weight."""
    ac = 2.0 * rng.uniform(0, 1, (n, n))
    bc = rng.uniform(0, 1, (n, m))
    a = np.eye(n) + ac * dt
    b = bc * dt
    mm = rng.uniform(0, 1, (n, n))
    q = mm @ mm.T + np.eye(n)
    r = np.array([[1.0, 0.2], [0.2, 0.5]])[:m, :m]
    return a, b, q, r, 3.0 * q


def test_ilqr_on_an_lq_problem_is_the_tvlqr_in_one_iteration():
    # The core's `lq_problem_gives_the_tvlqr_gains_and_converges_in_one_iteration`: one
    # accepted step, two backward passes, stop on the gradient, gains to 1e-9, cost ½x0ᵀS0x0.
    rng = np.random.default_rng(0)
    a, b, q, r, qf = lq_problem(rng)
    dt, steps = 0.01, 80
    x0 = np.array([1.0, -0.5, 0.3, 0.8])
    k, s = vsa.discrete_tvlqr(a, b, q, r, dt_secs=dt, Qf=qf, steps=steps)
    out = vsa.ilqr(a, b, q * dt, r * dt, x0, horizon=steps, Qf=qf)
    assert out["stop"] == "converged_gradient" and out["converged"]
    assert out["iterations"] == 1 and out["backward_passes"] == 2 and out["active"] == 0
    assert np.abs(out["gains"] - k).max() <= 1e-9 * np.abs(k).max()
    x = x0.copy()
    u_ref = []
    for kk in k:
        u = -kk @ x
        u_ref.append(u)
        x = a @ x + b @ u
    u_ref = np.array(u_ref)
    assert np.abs(out["u"] - u_ref).max() <= 1e-9 * np.abs(u_ref).max()
    assert out["x"].shape == (steps + 1, 4) and np.allclose(out["x"][0], x0)
    assert out["cost"] == pytest.approx(0.5 * x0 @ s[0] @ x0, rel=1e-12)
    assert len(out["cost_per_iteration"]) >= 2
    assert out["cost_per_iteration"][0] == out["initial_cost"]


def box_cost(u_flat, a, b, q, r, qf, x0, steps, m):
    u = u_flat.reshape(steps, m)
    x = x0.copy()
    j = 0.0
    for k in range(steps):
        j += 0.5 * (x @ q @ x + u[k] @ r @ u[k])
        x = a @ x + b @ u[k]
    return j + 0.5 * x @ qf @ x


def test_ilqr_with_active_bounds_stays_in_the_box_and_matches_scipy_minimize():
    rng = np.random.default_rng(1)
    a, b, q, r, qf = lq_problem(rng, n=4, m=2)
    dt, steps = 0.01, 40
    x0 = np.array([3.0, -2.0, 1.0, 2.5])
    lo, hi = np.array([-2.0, -1.0]), np.array([1.5, 1.0])
    unbounded = vsa.ilqr(a, b, q * dt, r * dt, x0, horizon=steps, Qf=qf)
    assert (unbounded["u"] < lo).any() or (unbounded["u"] > hi).any(), "bounds must bite"
    out = vsa.ilqr(a, b, q * dt, r * dt, x0, horizon=steps, Qf=qf, u_lo=lo, u_hi=hi)
    assert out["converged"], out["stop_detail"]
    u = out["u"]
    assert (u >= lo).all() and (u <= hi).all()
    assert out["active"] > 0
    costs = out["cost_per_iteration"]
    assert np.all(np.diff(costs) <= 0.0), costs
    assert costs[-1] == out["cost"] < costs[0]
    # The same problem by L-BFGS-B over the controls (the optimum is unique: strictly convex).
    ref = scipy.optimize.minimize(
        box_cost, np.zeros(steps * 2), args=(a, b, q * dt, r * dt, qf, x0, steps, 2),
        method="L-BFGS-B", bounds=[(lo[i % 2], hi[i % 2]) for i in range(steps * 2)],
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000},
    )
    assert out["cost"] <= ref.fun * (1 + 1e-9)
    assert out["cost"] == pytest.approx(ref.fun, rel=1e-6)
    assert box_cost(u.ravel(), a, b, q * dt, r * dt, qf, x0, steps, 2) == pytest.approx(
        out["cost"], rel=1e-12
    )


def test_ilqr_per_step_bounds_references_and_the_8_by_4_limit():
    rng = np.random.default_rng(2)
    n, m, steps = 8, 4, 30
    a = np.eye(n) + 0.01 * rng.uniform(-1, 1, (steps, n, n))
    b = 0.01 * rng.uniform(-1, 1, (steps, n, m))
    lo = np.full((steps, m), -np.inf)
    hi = np.full((steps, m), np.inf)
    hi[:10] = 0.2
    x_ref = np.ones(n)
    out = vsa.ilqr(a, b, np.eye(n) * 0.01, np.eye(m) * 0.01, np.zeros(n), horizon=steps,
                   Qf=np.eye(n), u_lo=lo, u_hi=hi, x_ref=x_ref)
    assert out["converged"], out["stop_detail"]
    assert (out["u"][:10] <= 0.2).all() and out["active"] > 0
    assert out["gains"].shape == (steps, m, n)


def test_ilqr_bad_input_raises_config_errors_naming_the_argument():
    a, b = np.eye(2), np.ones((2, 1))
    q, r = np.eye(2), np.eye(1)
    with pytest.raises(vsa.ConfigError, match="1 to 8 states") as e:
        vsa.ilqr(np.eye(9), np.ones((9, 1)), np.eye(9), r, np.zeros(9), horizon=5)
    assert e.value.field == "A"
    with pytest.raises(vsa.ConfigError, match="1 to 4 inputs"):
        vsa.ilqr(a, np.ones((2, 5)), q, np.eye(5), np.zeros(2), horizon=5)
    with pytest.raises(vsa.ConfigError, match="empty") as e:
        vsa.ilqr(a, b, q, r, np.zeros(2), horizon=5, u_lo=[1.0], u_hi=[0.0])
    assert e.value.field == "u_lo"
    with pytest.raises(vsa.ConfigError) as e:
        vsa.ilqr(a, b, q, r, [np.nan, 0.0], horizon=5)
    assert e.value.field == "x0"
    with pytest.raises(vsa.ConfigError) as e:
        vsa.ilqr(a, b, q, r, np.zeros(2), horizon=0)
    assert e.value.field == "horizon"
    with pytest.raises(vsa.ConfigError, match="must agree"):
        vsa.ilqr(np.repeat(a[None], 4, 0), b, q, r, np.zeros(2), horizon=5)
    with pytest.raises(vsa.ConfigError) as e:
        vsa.ilqr(a, b, q, r, np.zeros(2), horizon=5, u_init=np.zeros((4, 1)))
    assert e.value.field == "u_init"
    with pytest.raises(vsa.ConfigError) as e:
        vsa.ilqr(a, b, q, r, np.zeros(2), horizon=5, max_iterations=0)
    assert e.value.field == "max_iterations"
    with pytest.raises(vsa.ConfigError) as e:
        vsa.ilqr(a, b, q, r, np.zeros(2), horizon=5, u_hi=[[np.nan]] * 5)
    assert e.value.field == "u_hi"
