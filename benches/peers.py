"""Side by side: the same jobs with numpy / scipy / python-control and with ``vsa`` (issue 16).

Run on demand (not in CI), in the venv that has ``vsa`` installed (``pip install crates/vsa-py``,
release build):

    .venv/bin/python benches/peers.py

Prints a table of times and ratios. Jobs not bound yet in ``vsa`` are listed as such.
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

# job: the kick (CasADi + Ipopt)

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

    # rows: the kick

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

    print(f"{'job':40} {'peer':28} {'peer time':>12} {'vsa':28} {'vsa time':>12} {'ratio':>8}")
    for job, peer, tp, ours, tv in rows:
        print(f"{job:40} {peer:28} {tp * 1e3:10.3f} ms {ours:28} {tv * 1e3:10.3f} ms {tp / tv:7.1f}x")
    print()
    print("Not bound in vsa yet (issue 16 is open): the 20,000-step Riccati sweep (TVLQR), the")
    print("200-interval VSA kick against CasADi + Ipopt, the 2-DoF qbmove arm step against MuJoCo.")
    print(time.strftime("measured %Y-%m-%d %H:%M"))


if __name__ == "__main__":
    main()
