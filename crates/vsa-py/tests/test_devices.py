"""Devices and the Python controller: the simulator and the qbmove bus behind one interface,
the virtual qbmove server on a real pty, and a Python controller run by the Rust tick loop.

No mocks: the bus tests talk to virtual cubes over a pseudo-terminal (``VirtualQbmoveServer``)
or through the in-process virtual bus in virtual time (``QbmoveBus.virtual``). Speed is never
asserted; real-time runs are short, slow (100 Hz) and tolerate a loaded machine.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import vsa

STATE_FIELDS = {
    "shaft_rad",
    "shaft_rad_per_sec",
    "motor_1_rad",
    "motor_2_rad",
    "equilibrium_rad",
    "preset_rad",
    "deflection_rad",
    "stiffness_nm_per_rad",
    "currents_a",
    "stamp_ns",
}


@pytest.fixture
def server():
    with vsa.VirtualQbmoveServer(ids=[1]) as s:
        yield s


def motors_on(server: vsa.VirtualQbmoveServer, expect: bool) -> list[bool]:
    """The cubes' motors as the server sees them, once its snapshot (refreshed every
    millisecond of its loop) shows ``expect`` or after 5 s, whichever comes first."""
    import time

    deadline = time.monotonic() + 5.0
    while True:
        on = server.motors_on()
        if all(m == expect for m in on) or time.monotonic() > deadline:
            return on
        time.sleep(0.005)


def pty_bus(server: vsa.VirtualQbmoveServer) -> vsa.QbmoveBus:
    # A generous deadline: the machine running the tests may be loaded.
    return vsa.QbmoveBus(server.path, ids=[1], timeout_secs=0.05, retries=2)


def devices(server):
    return [vsa.Sim(), pty_bus(server), vsa.QbmoveBus.virtual(ids=[1])]


def test_one_interface_on_the_simulator_and_the_buses(server):
    for dev in devices(server):
        with dev:
            assert isinstance(dev, vsa.Device)
            assert dev.joints == 1
            s = dev.read()
            assert set(s) == STATE_FIELDS
            for f in STATE_FIELDS - {"currents_a", "stamp_ns"}:
                assert s[f].dtype == np.float64 and s[f].shape == (1,), f
            assert s["currents_a"].shape == (1, 2)
            assert s["stamp_ns"].dtype == np.uint64
            np.testing.assert_allclose(
                s["equilibrium_rad"], 0.5 * (s["motor_1_rad"] + s["motor_2_rad"])
            )
            lim = dev.limits()
            assert lim["equilibrium_rad"].shape == (1, 2)
            assert lim["stiffness_nm_per_rad"][0, 0] < lim["stiffness_nm_per_rad"][0, 1]
            assert not dev.is_enabled
            dev.activate()
            assert dev.is_enabled
            k = float(lim["stiffness_nm_per_rad"][0].mean())
            dev.command(equilibrium_rad=[0.1], stiffness_nm_per_rad=k)
            dev.deactivate()
            assert not dev.is_enabled
        assert dev.closed


def test_the_simulator_follows_a_command_in_its_stepped_time():
    with vsa.Sim() as sim:
        sim.activate()
        sim.command(equilibrium_rad=0.3, stiffness_nm_per_rad=1.0)
        sim.wait_until_ns(3_000_000_000)
        assert sim.now_ns == 3_000_000_000
        s = sim.read()
        # I = 0.00326, k = 1, b = 0.01: damped, 3 s ≈ 4.6 time constants 2I/b.
        assert abs(s["shaft_rad"][0] - 0.3) < 0.05
        assert s["stamp_ns"][0] == 3_000_000_000


def test_a_command_with_the_motors_off_moves_nothing():
    with vsa.Sim(shaft_rad=0.2) as sim:
        sim.command(equilibrium_rad=-0.4, stiffness_nm_per_rad=1.0)
        sim.wait_until_ns(1_000_000_000)
        assert sim.read()["shaft_rad"][0] == pytest.approx(0.2, abs=1e-9)


def test_the_context_manager_switches_the_cubes_off(server):
    with pty_bus(server) as bus:
        bus.activate()
        assert motors_on(server, True) == [True]
    assert bus.closed
    assert motors_on(server, False) == [False]


def test_the_context_manager_switches_off_when_the_block_raises(server):
    with pytest.raises(RuntimeError, match="boom"):
        with pty_bus(server) as bus:
            bus.activate()
            assert motors_on(server, True) == [True]
            raise RuntimeError("boom")
    assert motors_on(server, False) == [False]


def test_a_closed_device_raises_disconnected(server):
    for dev in devices(server):
        dev.close()
        dev.close()  # again: nothing
        for call in (
            dev.read,
            dev.activate,
            dev.deactivate,
            dev.limits,
            lambda: dev.command(equilibrium_rad=0.0, stiffness_nm_per_rad=0.5),
            lambda: dev.wait_until_ns(1),
            lambda: dev.joints,
            lambda: vsa.run_controller(dev, lambda t, s: {}, rate_hz=100, duration_secs=0.1),
        ):
            with pytest.raises(vsa.DisconnectedError, match="closed"):
                call()


def test_a_stopped_server_raises_and_its_bus_disconnects():
    srv = vsa.VirtualQbmoveServer(ids=[3])
    assert srv.ids == [3] and srv.is_running
    bus = vsa.QbmoveBus(srv.path, ids=[3], timeout_secs=0.05)
    srv.stop()
    assert not srv.is_running
    with pytest.raises(vsa.DisconnectedError):
        srv.path
    with pytest.raises(vsa.VsaError):
        bus.read()
    # Switching off cannot reach the cube: close says so, and the bus is closed all the same.
    with pytest.raises(vsa.VsaError):
        bus.close()
    assert bus.closed
    bus.close()


def test_out_of_range_commands_raise_limit_error_naming_the_field_and_send_nothing(server):
    for dev in devices(server):
        with dev:
            lim = dev.limits()
            dev.activate()
            k_hi = lim["stiffness_nm_per_rad"][0, 1]
            r_hi = lim["equilibrium_rad"][0, 1]
            with pytest.raises(vsa.LimitError) as e:
                dev.command(equilibrium_rad=0.0, stiffness_nm_per_rad=k_hi * 2 + 1)
            assert e.value.field == "stiffness_nm_per_rad"
            m = re.search(r"stiffness_nm_per_rad\[0\] = (\S+) is out of range", str(e.value))
            assert m and float(m.group(1)) == k_hi * 2 + 1, str(e.value)
            with pytest.raises(vsa.LimitError) as e:
                dev.command(equilibrium_rad=r_hi + 1.0, stiffness_nm_per_rad=k_hi)
            assert e.value.field == "equilibrium_rad"
            with pytest.raises(vsa.ConfigError) as e:
                dev.command(equilibrium_rad=float("nan"), stiffness_nm_per_rad=k_hi)
            assert e.value.field == "equilibrium_rad"
            with pytest.raises(vsa.ConfigError) as e:
                dev.command(equilibrium_rad=[0.0, 0.0], stiffness_nm_per_rad=k_hi)
            assert e.value.field == "equilibrium_rad" and "(1,)" in str(e.value)
            with pytest.raises(vsa.ConfigError) as e:
                dev.command(equilibrium_rad=0.0)
            assert e.value.field == "commands"


def test_a_refused_command_leaves_the_simulator_where_it_was():
    with vsa.Sim() as sim:
        sim.activate()
        sim.command(equilibrium_rad=0.2, stiffness_nm_per_rad=1.0)
        with pytest.raises(vsa.LimitError):
            sim.command(equilibrium_rad=-0.2, stiffness_nm_per_rad=5.0)
        sim.wait_until_ns(3_000_000_000)
        # Still the first command: the refused one changed nothing.
        assert abs(sim.read()["shaft_rad"][0] - 0.2) < 0.05


def test_bad_constructor_arguments_raise_config_error():
    cases = [
        (lambda: vsa.Sim(inertia_kg_m2=-1.0), "inertia_kg_m2"),
        (lambda: vsa.Sim(spring="rubber"), "spring"),
        (lambda: vsa.Sim(dt_secs=float("nan")), "dt_secs"),
        (lambda: vsa.Sim(k_min_nm_per_rad=2.0, k_max_nm_per_rad=1.0), None),
        (lambda: vsa.QbmoveBus.virtual(ids=[0]), "ids"),
        (lambda: vsa.QbmoveBus.virtual(ids=[300]), "ids"),
        (lambda: vsa.QbmoveBus.virtual(ids=[1, 1]), "ids"),
        (lambda: vsa.QbmoveBus.virtual(baud=9600), "baud"),
        (lambda: vsa.QbmoveBus.virtual(timeout_secs=0.0), "timeout_secs"),
        (lambda: vsa.QbmoveBus.virtual(clock="wall"), "clock"),
        (lambda: vsa.VirtualQbmoveServer(ids=[], baud=2000000), "ids"),
        (lambda: vsa.VirtualQbmoveServer(baud=1), "baud"),
    ]
    for make, field in cases:
        with pytest.raises(vsa.ConfigError) as e:
            make()
        if field is not None:
            assert e.value.field == field, (field, e.value)


def test_a_missing_port_raises_a_vsa_error():
    with pytest.raises(vsa.VsaError):
        vsa.QbmoveBus("/nonexistent/tty", ids=[1])


class PD:
    """A PD law on the equilibrium: r = target + kp (target − q) − kd q̇, stiff."""

    def __init__(self, target: float, kp: float = 0.5, kd: float = 0.02, k: float | None = None):
        self.target, self.kp, self.kd, self.k = target, kp, kd, k
        self.calls = 0

    def step(self, t_ns, states):
        self.calls += 1
        q, qd = states["shaft_rad"], states["shaft_rad_per_sec"]
        r = self.target + self.kp * (self.target - q) - self.kd * qd
        return {"equilibrium_rad": r, "stiffness_nm_per_rad": self.k}


def test_a_python_pd_controller_in_the_rust_loop_reaches_the_target_on_the_simulator(tmp_path):
    out = tmp_path / "pd.mcap"
    law = PD(0.5, k=1.0)
    with vsa.Sim() as sim:
        r = vsa.run_controller(sim, law, rate_hz=500, duration_secs=4.0, out=out)
        assert not sim.is_enabled
    assert r["stop"] == "completed"
    assert r["ticks"] == 2001 and law.calls == 2000
    assert r["t_ns"].shape == (2001,) and r["t_ns"][-1] == 4_000_000_000
    q = r["states"]["shaft_rad"]
    assert q.shape == (2001, 1)
    assert q[0, 0] == 0.0
    assert abs(q[-1, 0] - 0.5) < 0.02
    cmd = r["commands"]
    assert np.isnan(cmd["equilibrium_rad"][-1, 0])
    np.testing.assert_allclose(cmd["stiffness_nm_per_rad"][:-1], 1.0)
    # The commands are what the law computed from the observed states.
    np.testing.assert_allclose(
        cmd["equilibrium_rad"][:-1, 0],
        0.5 + 0.5 * (0.5 - q[:-1, 0]) - 0.02 * r["states"]["shaft_rad_per_sec"][:-1, 0],
    )
    for k in ("read_secs", "control_secs", "write_secs", "late_secs", "started_secs"):
        assert r["timing"][k].shape == (2001,)
    assert r["timing"]["overrun"].dtype == bool
    wall = r["timing"]["controller_wall_secs"]
    assert np.isnan(wall[-1]) and np.all(wall[:-1] > 0.0)
    # The log, read back through vsa's reader and the independent mcap package.
    js = vsa.read_topic(out, "/python/sim/joint_1/joint_states")
    np.testing.assert_array_equal(js["joints.shaft.position"], q[:, 0])
    lt = vsa.read_topic(out, "/python/loop_timing")
    assert len(lt["log_time_ns"]) == 2001
    from mcap.reader import make_reader

    with open(out, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert "/python/sim/joint_1/stiffness" in topics


def test_a_plain_callable_controller_and_the_qbmove_spring():
    with vsa.Sim(spring="qbmove", inertia_kg_m2=0.01) as sim:
        k = float(sim.limits()["stiffness_nm_per_rad"][0].mean())
        r = vsa.run_controller(
            sim,
            lambda t_ns, s: {"equilibrium_rad": 0.3, "stiffness_nm_per_rad": k},
            rate_hz=200,
            duration_secs=1.0,
        )
    assert r["ticks"] == 201 and r["out"] is None
    assert r["commands"]["equilibrium_rad"][0, 0] == 0.3


def test_the_same_controller_on_the_virtual_bus_in_virtual_time(tmp_path):
    out = tmp_path / "bus.mcap"
    with vsa.QbmoveBus.virtual(ids=[1]) as bus:
        lim = bus.limits()
        k = float(lim["stiffness_nm_per_rad"][0].mean())
        # The bus's velocity is a finite difference of the encoder: no derivative term here.
        law = PD(0.5, kp=0.1, kd=0.0, k=k)
        r = vsa.run_controller(bus, law, rate_hz=100, duration_secs=4.0, out=out)
        assert not bus.is_enabled
    assert r["stop"] == "completed" and r["ticks"] == 401
    q = r["states"]["shaft_rad"][:, 0]
    # The last second, around the target (the cube's link is lightly damped).
    assert abs(q[-100:].mean() - 0.5) < 0.02, q[-100:].mean()
    js = vsa.read_topic(out, "/python/qbmove/1/joint_states")
    assert len(js["log_time_ns"]) == r["ticks"]


def test_the_same_controller_on_the_virtual_server_over_a_pty(server):
    with pty_bus(server) as bus:
        k = float(bus.limits()["stiffness_nm_per_rad"][0].mean())
        r = vsa.run_controller(bus, PD(0.4, kp=0.1, kd=0.0, k=k), rate_hz=100, duration_secs=4.0)
        assert motors_on(server, False) == [False]
    assert r["stop"] == "completed"
    assert r["ticks"] + r["missed"] == 401
    q = r["states"]["shaft_rad"][:, 0]
    assert abs(q[-50:].mean() - 0.4) < 0.05, q[-50:].mean()
    # The cube itself (the server's view) is where the driver read it.
    assert abs(server.snapshot()[0]["shaft_rad"] - 0.4) < 0.1


class Boom(Exception):
    pass


def test_an_exception_in_the_controller_propagates_after_motors_off_and_the_log_finalized(
    tmp_path, server
):
    out = tmp_path / "boom.mcap"

    k = 0.5

    def law(t_ns, s):
        if t_ns >= 50_000_000:
            raise Boom(f"at {t_ns}")
        return {"equilibrium_rad": 0.1, "stiffness_nm_per_rad": k}

    with vsa.Sim() as sim:
        with pytest.raises(Boom, match="at 50000000"):
            vsa.run_controller(sim, law, rate_hz=1000, duration_secs=1.0, out=out)
        assert not sim.is_enabled
        # The device is given back: usable after the failed run.
        assert sim.read()["shaft_rad"].shape == (1,)
    log = vsa.read_log(out)
    # Finalized: not cut short, with every topic in its summary.
    assert log["truncated"] is None
    assert "/python/loop_timing" in log["topics"] and "/log" in log["topics"]
    js = vsa.read_topic(out, "/python/sim/joint_1/joint_states")
    assert len(js["log_time_ns"]) == 50
    lines = vsa.read_topic(out, "/log")
    assert len(lines["log_time_ns"]) == 1
    from mcap.reader import make_reader

    with open(out, "rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages(topics=["/python/loop_timing"]))
    assert n == 50

    with pty_bus(server) as bus:
        k = float(bus.limits()["stiffness_nm_per_rad"][0].mean())
        with pytest.raises(Boom):
            vsa.run_controller(bus, law, rate_hz=100, duration_secs=1.0)
        assert motors_on(server, False) == [False]


@pytest.mark.parametrize(
    "ret, exc, field",
    [
        ([0.0, 0.5], vsa.ConfigError, "commands"),
        ({"equilibrium_rad": 0.0}, vsa.ConfigError, "commands"),
        ({"equilibrium_rad": 0.0, "stiff": 0.5}, vsa.ConfigError, "commands"),
        ({"equilibrium_rad": [0.0, 0.0], "stiffness_nm_per_rad": 0.5}, vsa.ConfigError, "equilibrium_rad"),
        ({"equilibrium_rad": np.nan, "stiffness_nm_per_rad": 0.5}, vsa.ConfigError, "equilibrium_rad"),
        ({"equilibrium_rad": 0.0, "stiffness_nm_per_rad": "soft"}, vsa.ConfigError, "stiffness_nm_per_rad"),
        ({"equilibrium_rad": 0.0, "stiffness_nm_per_rad": 7.0}, vsa.LimitError, "stiffness_nm_per_rad"),
        ({"equilibrium_rad": 100.0, "stiffness_nm_per_rad": 0.5}, vsa.LimitError, "equilibrium_rad"),
    ],
)
def test_bad_controller_returns_raise_naming_the_field(ret, exc, field):
    with vsa.Sim() as sim:
        with pytest.raises(exc) as e:
            vsa.run_controller(sim, lambda t, s: ret, rate_hz=100, duration_secs=0.1)
        assert e.value.field == field
        assert not sim.is_enabled


def test_bad_run_arguments():
    with vsa.Sim() as sim:
        for kw, field in [
            ({"rate_hz": 0.0, "duration_secs": 1.0}, "rate_hz"),
            ({"rate_hz": float("nan"), "duration_secs": 1.0}, "rate_hz"),
            ({"rate_hz": 100.0, "duration_secs": -1.0}, "duration_secs"),
        ]:
            with pytest.raises(vsa.ConfigError) as e:
                vsa.run_controller(sim, lambda t, s: {}, **kw)
            assert e.value.field == field
        with pytest.raises(vsa.ConfigError) as e:
            vsa.run_controller(sim, 42, rate_hz=100, duration_secs=1.0)
        assert e.value.field == "controller"


def test_a_controller_calling_its_own_device_gets_an_error_not_a_deadlock():
    with vsa.Sim() as sim:

        def law(t, s):
            sim.read()
            return {}

        with pytest.raises(vsa.VsaError, match="in use by run_controller"):
            vsa.run_controller(sim, law, rate_hz=100, duration_secs=0.1)
        assert sim.read()["shaft_rad"].shape == (1,)


def test_threads_sharing_a_device_take_turns(server):
    import threading

    errors: list[BaseException] = []
    with pty_bus(server) as bus:

        def reader():
            try:
                for _ in range(20):
                    assert bus.read()["shaft_rad"].shape == (1,)
                    repr(bus)
                    bus.closed
            except BaseException as e:  # noqa: BLE001 - reported below
                errors.append(e)

        threads = [threading.Thread(target=reader) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert not any(t.is_alive() for t in threads)
    # A read may time out on a loaded machine; anything else is a failure.
    assert all(isinstance(e, (vsa.TimeoutError, vsa.ProtocolError)) for e in errors), errors


def test_preset_and_motor_commands():
    with vsa.Sim() as lin:
        # The linear spring takes its stiffness directly: no preset.
        with pytest.raises(vsa.UnsupportedError, match="equilibrium_preset"):
            lin.command(equilibrium_rad=0.0, preset_rad=0.0)
    with vsa.Sim(spring="qbmove") as q:
        q.activate()
        q.command(equilibrium_rad=0.2, preset_rad=0.3)
        q.wait_until_ns(2_000_000_000)
        s = q.read()
        # m1 = r + d, m2 = r − d (the qbmove's convention), held exactly by the ideal motors.
        assert s["motor_1_rad"][0] == pytest.approx(0.5)
        assert s["motor_2_rad"][0] == pytest.approx(-0.1)
        q.command(motor_1_rad=0.1, motor_2_rad=-0.1)
        q.wait_until_ns(4_000_000_000)
        s = q.read()
        assert s["equilibrium_rad"][0] == pytest.approx(0.0, abs=1e-12)
        assert s["preset_rad"][0] == pytest.approx(0.1)
        assert abs(s["shaft_rad"][0]) < 0.05


def test_devices_do_not_pickle():
    import pickle

    with vsa.Sim() as sim:
        with pytest.raises(TypeError):
            pickle.dumps(sim)
