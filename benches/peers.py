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

    # rows: the kick

    # rows: energy and throw

    # rows: the Riccati sweep

    # rows: devices
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        rows += python_controller_per_tick(d)

    print(f"{'job':40} {'peer':28} {'peer time':>12} {'vsa':28} {'vsa time':>12} {'ratio':>8}")
    for job, peer, tp, ours, tv in rows:
        print(f"{job:40} {peer:28} {tp * 1e3:10.3f} ms {ours:28} {tv * 1e3:10.3f} ms {tp / tv:7.1f}x")
    print()
    print("Not bound in vsa yet (issue 16 is open): the 20,000-step Riccati sweep (TVLQR), the")
    print("200-interval VSA kick against CasADi + Ipopt, the 2-DoF qbmove arm step against MuJoCo.")
    print(time.strftime("measured %Y-%m-%d %H:%M"))


if __name__ == "__main__":
    main()
