"""Side by side: the same jobs with numpy / scipy / python-control and with ``vsa`` (issue 16).

Run on demand (not in CI), in the venv that has ``vsa`` installed (``pip install crates/vsa-py``,
release build):

    .venv/bin/python benches/peers.py

Prints a table of times and ratios; a peer that is not installed has its row left out, and says so.
"""

from __future__ import annotations

import time
import timeit

import numpy as np

import vsa


def best(f, number: int, repeat: int = 5) -> float:
    """Best time per call (s) over ``repeat`` rounds of ``number`` calls."""
    return min(timeit.repeat(f, number=number, repeat=repeat)) / number


def numpy_damping_batch(impulses: np.ndarray, dt: float = 1e-3, duration: float = 5.0) -> np.ndarray:
    """D3.2.2 §2.4.1 with eq. (23), RK4 at dt, over a batch with numpy (the peer).

    The same model as ``vsa.simulate_damping_batch``: ``I q̈ = −k q − b q̇``, k switched each step
    between 0.3 and 1.0 N m/rad by the sign of q·q̇, the impulse a velocity jump at 0.2 s; the
    settling time into |q| ≤ 0.05 rad from the impact.
    """
    inertia, b, kmin, kmax, band = 0.00326, 0.01, 0.3, 1.0, 0.05
    n = len(impulses)
    q = np.zeros(n)
    qd = np.zeros(n)
    steps = int(round(duration / dt))
    hit = int(round(0.2 / dt))
    last_out = np.full(n, np.nan)

    def f(q, qd, k):
        return qd, (-k * q - b * qd) / inertia

    for s in range(steps):
        if s == hit:
            qd = qd + impulses / inertia
        k = np.where(q * qd > 0.0, kmax, kmin)
        k1q, k1v = f(q, qd, k)
        k2q, k2v = f(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, k)
        k3q, k3v = f(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, k)
        k4q, k4v = f(q + dt * k3q, qd + dt * k3v, k)
        q = q + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out = np.abs(q) > band
        last_out = np.where(out, (s + 1) * dt, last_out)
    return last_out - 0.2


# job: models and simulation (the 2-DoF qbmove arm step)


def python_qbmove_arm(x0: list[float], u: list[float], dt: float, steps: int) -> list[float]:
    """The 2-DoF arm with two qbmove springs, RK4 at ``dt``, in pure Python (the peer).

    The same model as ``vsa.Arm(gravity_m_per_s2=9.81)``: a qbmove cube (0.6 kg, centre of mass
    0.05 m, 0.001 kg m², 0.1 m) then the §2.4.1 link (0.226 kg at 0.1 m, 0.001 kg m²), viscous
    friction 0.01 N m s/rad, D3.2.2 eq. (1) with the textbook two-link M, C, G, and in each joint
    the qbmove spring of eq. (87), ``τ_e = 2k cosh(a d) sinh(a (q − r)) + m (q − r)``; the inputs
    ``u = [r1, d1, r2, d2]`` held.
    """
    from math import cos, cosh, sin, sinh

    m1, c1, i1, l1 = 0.6, 0.05, 0.001, 0.1
    m2, c2, i2 = 0.226, 0.1, 0.001
    b, g = 0.01, 9.81
    a, k, m = 6.7328, 0.0222, 0.5
    r1, d1, r2, d2 = u
    k1, k2 = 2 * k * cosh(a * d1), 2 * k * cosh(a * d2)
    w11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2)
    w12 = i2 + m2 * c2 * c2
    w22 = i2 + m2 * c2 * c2
    hm = m2 * l1 * c2
    g1 = g * (m1 * c1 + m2 * l1)
    g2 = g * m2 * c2

    def f(q1: float, q2: float, v1: float, v2: float) -> tuple[float, float]:
        cq2, sq2 = cos(q2), sin(q2)
        a11 = w11 + 2 * hm * cq2
        a12 = w12 + hm * cq2
        h = hm * sq2
        c12 = cos(q1 + q2)
        p1, p2 = q1 - r1, q2 - r2
        t1 = -(k1 * sinh(a * p1) + m * p1) - b * v1 + h * (2 * v1 * v2 + v2 * v2) - g1 * cos(q1) - g2 * c12
        t2 = -(k2 * sinh(a * p2) + m * p2) - b * v2 - h * v1 * v1 - g2 * c12
        det = a11 * w22 - a12 * a12
        return (w22 * t1 - a12 * t2) / det, (a11 * t2 - a12 * t1) / det

    q1, q2, v1, v2 = x0
    h2, h6 = 0.5 * dt, dt / 6.0
    for _ in range(steps):
        a1, b1 = f(q1, q2, v1, v2)
        a2, b2 = f(q1 + h2 * v1, q2 + h2 * v2, v1 + h2 * a1, v2 + h2 * b1)
        qa, qb, va, vb = v1 + h2 * a1, v2 + h2 * b1, v1 + h2 * a2, v2 + h2 * b2
        a3, b3 = f(q1 + h2 * qa, q2 + h2 * qb, va, vb)
        qc, qd_, vc, vd = va, vb, v1 + dt * a3, v2 + dt * b3
        a4, b4 = f(q1 + dt * qc, q2 + dt * qd_, vc, vd)
        q1 += h6 * (v1 + 2 * qa + 2 * qc + vc)
        q2 += h6 * (v2 + 2 * qb + 2 * qd_ + vd)
        v1 += h6 * (a1 + 2 * a2 + 2 * a3 + a4)
        v2 += h6 * (b1 + 2 * b2 + 2 * b3 + b4)
    return [q1, q2, v1, v2]

# job: the kick (CasADi + Ipopt)


def casadi_kick_solver(t: float = 2.5, n: int = 200):
    """The VSA kick (Garabini et al. ICRA 2012, eqs. (1)-(3)) on the iLQR's 200-interval grid,
    by multiple shooting with CasADi + Ipopt: the same exact oscillator step (eq. (10)), cost
    ``−q̇_N + Σ ½εh‖(u − u_c)/s‖²`` (ε = 1e-6), ``q_N = 0``, the boxes ``|θ| ≤ π``,
    ``k ∈ [1, 6.25]``, and the iLQR's neutral start (θ = 0, k mid-range, the link at rest).
    Returns a function that solves once (the NLP is built once, outside the timing) and
    returns ``q̇_N``.
    """
    import casadi as ca

    m, th, kmin, kmax, eps = 1.0, np.pi, 1.0, 6.25, 1e-6
    h = t / n
    xs, us = ca.SX.sym("x", 2), ca.SX.sym("u", 2)
    w = ca.sqrt(us[1] / m)
    s, c, d = ca.sin(w * h), ca.cos(w * h), xs[0] - us[0]
    step = ca.Function("step", [xs, us], [ca.vertcat(us[0] + d * c + xs[1] * s / w, xs[1] * c - w * d * s)])
    u = ca.SX.sym("U", 2, n)
    x = ca.SX.sym("X", 2, n)
    prev = ca.horzcat(ca.SX.zeros(2, 1), x[:, :-1])
    uc = np.array([0.0, 0.5 * (kmin + kmax)])
    sc = np.array([th, 0.5 * (kmax - kmin)])
    cost = -x[1, n - 1] + 0.5 * eps * h * ca.sumsqr((u - uc) / sc)
    g = ca.vertcat(ca.vec(step.map(n)(prev, u) - x), x[0, n - 1])
    solver = ca.nlpsol(
        "kick",
        "ipopt",
        {"x": ca.vertcat(ca.vec(u), ca.vec(x)), "f": cost, "g": g},
        {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10},
    )
    lbz = np.concatenate([np.tile([-th, kmin], n), np.full(2 * n, -np.inf)])
    ubz = np.concatenate([np.tile([th, kmax], n), np.full(2 * n, np.inf)])
    z0 = np.concatenate([np.tile(uc, n), np.zeros(2 * n)])
    zero = np.zeros(2 * n + 1)

    def solve(start: np.ndarray | None = None) -> float:
        """One solve from the neutral start, or from ``start`` (``z``: controls, then states)."""
        r = solver(x0=z0 if start is None else start, lbx=lbz, ubx=ubz, lbg=zero, ubg=zero)
        return float(np.array(r["x"]).ravel()[-1])

    return solve


def class_b_warm_start(t: float = 2.5, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Class (b)'s policy (``vsa.kick_search``) averaged over each period, as the core's
    ``KickStart::Policy``: the controls ``(n, 2)`` and the NLP's ``z`` (controls, then the
    states they give by the exact step)."""
    p = vsa.kick_search(terminal_time_secs=t)
    h = t / n

    def average(switches: np.ndarray, first: float, other: float) -> np.ndarray:
        edges = np.sort(np.concatenate([[0.0, t], switches]))
        out = np.zeros(n)
        for i in range(n):
            a, b = i * h, (i + 1) * h
            acc = 0.0
            for j in range(len(edges) - 1):
                lo, hi = max(a, edges[j]), min(b, edges[j + 1])
                if hi > lo:
                    acc += (hi - lo) * (first if j % 2 == 0 else other)
            out[i] = acc / h
        return out

    th0 = p["theta_start_rad"]
    k0 = p["stiffness_start_nm_per_rad"]
    theta = average(p["theta_switch_times_secs"], th0, -th0)
    k = average(p["stiffness_switch_times_secs"], k0, 1.0 if k0 == 6.25 else 6.25)
    u = np.column_stack([theta, k])
    x, xs = np.zeros(2), []
    for th, kk in u:
        w = np.sqrt(kk)
        sn, cs, d = np.sin(w * h), np.cos(w * h), x[0] - th
        x = np.array([th + d * cs + x[1] * sn / w, x[1] * cs - w * d * sn])
        xs.append(x)
    return u, np.concatenate([u.ravel(), np.ravel(xs)])

# job: energy and throw

# job: the Riccati sweep (TVLQR)
# D3.2.2 eq. (80) for one joint, 20,000 samples at 1 ms, backward RK4 from S(t_fin) = 0 with the
# data linearly interpolated at the half steps (the core's scheme; benches/lqr.rs's problem: a
# stiffness that varies along the trajectory, A = [[0, 1], [−w², −2]], B = [0, w²]ᵀ,
# w² = 250 + 100 sin(3t), Q = diag(1, 0), R = 3).
RICCATI_STEPS, RICCATI_DT = 20_000, 1e-3


def riccati_problem() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(RICCATI_STEPS) * RICCATI_DT
    w2 = 250.0 + 100.0 * np.sin(3.0 * t)
    a = np.zeros((RICCATI_STEPS, 2, 2))
    a[:, 0, 1] = 1.0
    a[:, 1, 0] = -w2
    a[:, 1, 1] = -2.0
    b = np.zeros((RICCATI_STEPS, 2, 1))
    b[:, 1, 0] = w2
    return a, b, np.diag([1.0, 0.0]), np.array([[3.0]])


def python_riccati_sweep(w2: list[float], q11: float, q12: float, q22: float, r: float, dt: float):
    """The sweep in pure-Python scalars: S = [[s0, s1], [s1, s2]], A = [[0, 1], [−a, −2]],
    B = [0, a]ᵀ with a = w²(t); dS/dτ = SA + AᵀS − SBR⁻¹BᵀS + Q in τ = t_fin − t."""
    n = len(w2)
    s_out = [(0.0, 0.0, 0.0)] * n
    s0 = s1 = s2 = 0.0
    c = -2.0
    ri = 1.0 / r

    def f(s0, s1, s2, a):
        # SA + AᵀS with A = [[0, 1], [−a, c]]; SBR⁻¹BᵀS with B = [0, a]: a²/r [s1², s1 s2, s2²].
        g = a * a * ri
        d0 = -2.0 * a * s1 - g * s1 * s1 + q11
        d1 = s0 + c * s1 - a * s2 - g * s1 * s2 + q12
        d2 = 2.0 * s1 + 2.0 * c * s2 - g * s2 * s2 + q22
        return d0, d1, d2

    h = dt
    for k in range(n - 2, -1, -1):
        a1, a0 = w2[k + 1], w2[k]
        am = 0.5 * (a0 + a1)
        k1 = f(s0, s1, s2, a1)
        k2 = f(s0 + 0.5 * h * k1[0], s1 + 0.5 * h * k1[1], s2 + 0.5 * h * k1[2], am)
        k3 = f(s0 + 0.5 * h * k2[0], s1 + 0.5 * h * k2[1], s2 + 0.5 * h * k2[2], am)
        k4 = f(s0 + h * k3[0], s1 + h * k3[1], s2 + h * k3[2], a0)
        s0 += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        s1 += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        s2 += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        s_out[k] = (s0, s1, s2)
    return s_out


def numpy_riccati_sweep(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, dt: float):
    """The same sweep with 2 × 2 numpy arrays per step (what a numpy user writes)."""
    n = len(a)
    rinv = np.linalg.inv(r)
    s = np.zeros((2, 2))
    s_out = np.zeros((n, 2, 2))

    def f(s, a, b):
        return s @ a + a.T @ s - s @ b @ rinv @ b.T @ s + q

    for k in range(n - 2, -1, -1):
        am, bm = 0.5 * (a[k] + a[k + 1]), 0.5 * (b[k] + b[k + 1])
        k1 = f(s, a[k + 1], b[k + 1])
        k2 = f(s + 0.5 * dt * k1, am, bm)
        k3 = f(s + 0.5 * dt * k2, am, bm)
        k4 = f(s + dt * k3, a[k], b[k])
        s = s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        s_out[k] = s
    return s_out


# job: devices (a Python controller in the Rust loop)


def python_controller_per_tick(out_dir: str) -> list[tuple[str, str, float, str, float]]:
    """µs per tick of the core's tick loop on the simulator (1 kHz, 5 s: 5001 ticks) with a
    trivial Python controller (``vsa.run_controller``) against the same loop with a built-in
    Rust law (``vsa.run`` of the damp experiment, law ``switching``, on the same simulator).

    Both include the plant's RK4 steps (1 ms each) and, where a log is written, the MCAP writer;
    the row with the log is the like-for-like one (``vsa.run`` always logs, and also computes
    its response metrics).
    """
    import os

    ticks = 5001
    rows = []

    def trivial(t_ns, states):
        return {"equilibrium_rad": 0.0, "stiffness_nm_per_rad": 0.3}

    def with_python(out=None):
        with vsa.Sim() as sim:
            vsa.run_controller(sim, trivial, rate_hz=1000.0, duration_secs=5.0, out=out)

    def with_rust():
        vsa.run(
            {
                "experiment": "damp",
                "law": "switching",
                "duration_secs": 5.0,
                "rate_hz": 1000.0,
                "device": {"kind": "sim"},
            },
            out=os.path.join(out_dir, "damp.mcap"),
            arrays=False,
        )

    t_rust = best(with_rust, number=1, repeat=5) / ticks
    t_py_log = best(lambda: with_python(os.path.join(out_dir, "py.mcap")), number=1, repeat=5) / ticks
    t_py = best(with_python, number=1, repeat=5) / ticks
    rows.append(("loop tick, 1 kHz sim, MCAP log", "vsa.run_controller (Python)", t_py_log, "vsa.run damp (Rust law)", t_rust))
    # The plant alone (the same 5000 RK4 steps in one call, no loop, no controller): what the
    # two loop rows share; the Python controller's cost per tick is the no-log row minus this.
    def plant_alone():
        with vsa.Sim() as sim:
            sim.activate()
            sim.command(equilibrium_rad=0.0, stiffness_nm_per_rad=0.3)
            sim.wait_until_ns(5_000_000_000)

    t_plant = best(plant_alone, number=1, repeat=5) / ticks
    rows.append(("loop tick, 1 kHz sim, no log", "vsa.run_controller (Python)", t_py, "the plant alone (RK4 step)", t_plant))
    # The controller call itself, on the wall clock (the loop's controller_wall_secs, median).
    with vsa.Sim() as sim:
        r = vsa.run_controller(sim, trivial, rate_hz=1000.0, duration_secs=5.0)
    c_py = float(np.median(r["timing"]["controller_wall_secs"][:-1]))
    rows.append(("controller call (median, wall clock)", "trivial Python controller", c_py, "the plant alone (RK4 step)", t_plant))
    return rows


def main() -> None:
    rows: list[tuple[str, str, float, str, float]] = []
    impulses = np.linspace(0.02, 0.2, 1000)
    t_np = best(lambda: numpy_damping_batch(impulses), number=1, repeat=3)
    t_vsa = best(lambda: vsa.simulate_damping_batch(impulses), number=3)
    rows.append(("damping, 1000 members x 5 s at 1 ms", "numpy batch", t_np, "vsa.simulate_damping_batch", t_vsa))

    try:
        import control

        a = np.array([[0.0, 1.0], [-2.0, -0.1]])
        bm = np.array([[0.0], [1.0]])
        q = np.eye(2)
        r = np.array([[1.0]])
        t_c = best(lambda: control.lqr(a, bm, q, r), number=200)
        t_v = best(lambda: vsa.lqr(a, bm, q, r), number=2000)
        rows.append(("2x2 continuous LQR", "control.lqr", t_c, "vsa.lqr", t_v))
    except ImportError:
        print("python-control is not installed: the LQR row is left out")

    # rows: models and simulation
    arm = vsa.Arm(gravity_m_per_s2=9.81)
    x0, u, dt = [0.2, -0.3, 0.0, 1.0], [0.0, 0.2, 0.1, 0.1], 1e-3
    # The peer against vsa on the same run (they agree to rounding), then per step.
    n_check = 2000
    want = vsa.simulate(arm, u, x0=x0, duration_secs=n_check * dt)["state"][-1]
    got = python_qbmove_arm(x0, u, dt, n_check)
    assert np.abs(np.array(got) - want).max() < 1e-9, (got, want)
    n_py, n_vsa = 20_000, 200_000
    t_py = best(lambda: python_qbmove_arm(x0, u, dt, n_py), number=1, repeat=3) / n_py
    t_vsa = best(lambda: vsa.simulate(arm, u, x0=x0, duration_secs=n_vsa * dt), number=1, repeat=5) / n_vsa
    # Per 1000 steps, so that the table's milliseconds read as microseconds per step.
    rows.append(("2-DoF qbmove arm, RK4 1 ms, 1000 steps", "pure Python", 1e3 * t_py, "vsa.simulate", 1e3 * t_vsa))
    xs = np.random.default_rng(0).uniform(-0.3, 0.3, (1000, 4))
    n_b = 5_000
    t_vb = best(lambda: vsa.simulate_batch(arm, u, x0=xs, duration_secs=n_b * dt), number=1, repeat=3) / (n_b * len(xs))
    rows.append(("qbmove arm, 1000 member-steps", "pure Python", 1e3 * t_py, "vsa.simulate_batch x1000", 1e3 * t_vb))
    print("MuJoCo is not installed: the arm's MuJoCo row (issue 16: about 12.6 us/step) is left out")

    # rows: the kick
    try:
        solve = casadi_kick_solver()
        v_ipopt = solve()
        v_vsa = vsa.kick_ilqr(terminal_time_secs=2.5, steps=200)["final_speed_rad_per_sec"]
        print(
            f"kick T = 2.5 s, 200 intervals, neutral start: Ipopt q̇(T) = {v_ipopt:.6f}, "
            f"vsa.kick_ilqr {v_vsa:.6f} rad/s (relative {abs(v_vsa - v_ipopt) / v_ipopt:.1e})"
        )
        t_ca = best(solve, number=1, repeat=7)
        t_kick = best(lambda: vsa.kick_ilqr(terminal_time_secs=2.5, steps=200), number=5, repeat=7)
        rows.append(("VSA kick T=2.5 s, 200 intervals", "CasADi + Ipopt", t_ca, "vsa.kick_ilqr", t_kick))
        u_b, z_b = class_b_warm_start()
        v_ipopt_b = solve(z_b)
        v_vsa_b = vsa.kick_ilqr(terminal_time_secs=2.5, start=u_b)["final_speed_rad_per_sec"]
        print(
            f"kick T = 2.5 s, warm from class (b): Ipopt q̇(T) = {v_ipopt_b:.6f}, "
            f"vsa.kick_ilqr {v_vsa_b:.6f} rad/s (relative {abs(v_vsa_b - v_ipopt_b) / v_ipopt_b:.1e})"
        )
        t_ca_b = best(lambda: solve(z_b), number=1, repeat=7)
        t_kick_b = best(lambda: vsa.kick_ilqr(terminal_time_secs=2.5, start=u_b), number=5, repeat=7)
        rows.append(("VSA kick T=2.5 s, warm from class (b)", "CasADi + Ipopt", t_ca_b, "vsa.kick_ilqr", t_kick_b))
    except ImportError:
        print("casadi is not installed: the kick row is left out")

    # rows: energy and throw

    # rows: the Riccati sweep
    ra, rb, rq, rr = riccati_problem()
    w2 = ra[:, 1, 0].__neg__().tolist()
    s_py = python_riccati_sweep(w2, 1.0, 0.0, 0.0, 3.0, RICCATI_DT)
    s_np = numpy_riccati_sweep(ra, rb, rq, rr, RICCATI_DT)
    _, s_vsa = vsa.tvlqr(ra, rb, rq, rr, dt_secs=RICCATI_DT)
    scale = np.abs(s_vsa).max()
    gap_py = max(abs(x[0] - y[0, 0]) + abs(x[1] - y[0, 1]) + abs(x[2] - y[1, 1]) for x, y in zip(s_py, s_vsa))
    gap_np = np.abs(s_np - s_vsa).max()
    print(f"Riccati sweep: max |S_python - S_vsa| / max |S| = {gap_py / scale:.1e}, numpy {gap_np / scale:.1e}")
    t_py = best(lambda: python_riccati_sweep(w2, 1.0, 0.0, 0.0, 3.0, RICCATI_DT), number=1, repeat=3)
    t_np = best(lambda: numpy_riccati_sweep(ra, rb, rq, rr, RICCATI_DT), number=1, repeat=3)
    t_v = best(lambda: vsa.tvlqr(ra, rb, rq, rr, dt_secs=RICCATI_DT), number=20)
    rows.append(("20,000-step Riccati sweep (RK4, 2x2)", "pure Python scalars", t_py, "vsa.tvlqr", t_v))
    rows.append(("20,000-step Riccati sweep (RK4, 2x2)", "numpy 2x2 arrays", t_np, "vsa.tvlqr", t_v))

    # rows: devices
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        rows += python_controller_per_tick(d)

    print(f"{'job':40} {'peer':28} {'peer time':>12} {'vsa':28} {'vsa time':>12} {'ratio':>8}")
    for job, peer, tp, ours, tv in rows:
        print(f"{job:40} {peer:28} {tp * 1e3:10.3f} ms {ours:28} {tv * 1e3:10.3f} ms {tp / tv:7.1f}x")
    print()
    print("Peers not installed here: MuJoCo (the arm step with the spring in a callback, about 12.6 us)")
    print("and crocoddyl (the kick with BoxFDDP); their rows are left out.")
    print(time.strftime("measured %Y-%m-%d %H:%M"))


if __name__ == "__main__":
    main()
