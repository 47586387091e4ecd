"""vsa.run: the runner's experiment format as a path, a string or a dict; MCAP read back by mcap."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
from mcap.reader import make_reader

import vsa

EXAMPLES = pathlib.Path(__file__).parents[3] / "examples" / "experiments"


def test_a_file_a_string_and_a_dict_run_the_same_experiment(tmp_path: pathlib.Path) -> None:
    path = EXAMPLES / "damp.toml"
    a = vsa.run(path, out=tmp_path / "a.mcap")
    b = vsa.run(path.read_text(), out=tmp_path / "b.mcap", arrays=False)
    c = vsa.run({"experiment": "damp"}, out=tmp_path / "c.mcap", arrays=False)
    assert a["experiment"] == "damp"
    assert a["out"] == str(tmp_path / "a.mcap")
    for r in (a, b, c):
        laws = r["summary"]["laws"]
        assert laws["switching"]["settling_time_secs"] == pytest.approx(0.894, abs=5e-4)
        assert laws["kmin"]["settling_time_secs"] == pytest.approx(2.240, abs=5e-4)
    states = a["topics"]["/damp/switching/sim/joint_1/joint_states"]
    assert states["joints.shaft.position"].shape == (5001,)
    assert "/log" not in a["topics"]
    # The MCAP vsa.run wrote, read by Python's own mcap reader.
    with open(a["out"], "rb") as f:
        reader = make_reader(f)
        counts = reader.get_summary().statistics.channel_message_counts
        channels = reader.get_summary().channels
        by_topic = {channels[i].topic: n for i, n in counts.items()}
    assert by_topic["/damp/switching/sim/joint_1/joint_states"] == 5001
    with open(a["out"], "rb") as f:
        shaft = [
            next(j for j in json.loads(m.data)["joints"] if j["name"] == "shaft")["position"]
            for _, _, m in make_reader(f).iter_messages(topics=["/damp/switching/sim/joint_1/joint_states"])
        ]
    assert np.array_equal(states["joints.shaft.position"], shaft)


def test_other_experiments_run(tmp_path: pathlib.Path) -> None:
    k = vsa.run({"experiment": "kick", "one_switch": True}, out=tmp_path / "k.mcap")
    assert k["experiment"] == "kick"
    assert "/kick/loop_timing" in k["topics"]


@pytest.mark.parametrize(
    ("experiment", "key", "needle"),
    [
        ({"experiment": "damp", "plant": {"inertia": 1.0}}, "plant.inertia", "unknown field"),
        ({"experiment": "damp", "duration_secs": -1.0}, "duration_secs", "duration_secs = -1"),
        ({"experiment": "nope"}, "experiment", "nope"),
        ({"law": "switching"}, "experiment", "no \"experiment\" key"),
        ("experiment = \"damp\"\nlaw = 3\n", "law", "line 2"),
        ({"experiment": "kick", "device": {"kind": "serial", "port": "/dev/null"}}, "device.kind", "not supported"),
    ],
)
def test_bad_configurations_name_the_key(experiment, key: str, needle: str, tmp_path) -> None:
    with pytest.raises(vsa.ConfigError) as info:
        vsa.run(experiment, out=tmp_path / "x.mcap")
    assert info.value.field == key, str(info.value)
    assert needle in str(info.value), str(info.value)
    assert not (tmp_path / "x.mcap").exists()


def test_real_cubes_need_confirmation(tmp_path: pathlib.Path) -> None:
    with pytest.raises(vsa.UnsupportedError, match="confirm"):
        vsa.run(
            {"experiment": "damp", "device": {"kind": "serial", "port": "/dev/ttyUSB9"}},
            out=tmp_path / "x.mcap",
        )
    assert not (tmp_path / "x.mcap").exists()


def test_a_missing_file_is_file_not_found() -> None:
    with pytest.raises(FileNotFoundError):
        vsa.run("no/such/experiment.toml")
