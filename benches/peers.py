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

# job: energy and throw

# job: the Riccati sweep (TVLQR)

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

    # rows: energy and throw

    # rows: the Riccati sweep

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
