"""vsa.read_topic / vsa.read_log on logs the vsa binary writes, against Python's mcap reader."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader

import vsa

ROOT = pathlib.Path(__file__).parents[3]


def vsa_binary() -> pathlib.Path:
    exe = ROOT / "target" / "debug" / "vsa"
    if not exe.exists():
        if os.environ.get("CI"):
            pytest.fail(f"no {exe}: scripts/test.sh builds it (cargo test) before these tests")
        pytest.skip(f"no {exe}: build it with cargo build -p vsa-cli")
    return exe


@pytest.fixture(scope="module")
def damp_log(tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("log") / "damp.mcap"
    subprocess.run(
        [str(vsa_binary()), "-q", "damp", "--law", "switching", "--duration", "2", "--out", str(out)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


def mcap_messages(path: pathlib.Path, topic: str):
    with open(path, "rb") as f:
        return [(m.log_time, json.loads(m.data)) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def test_read_topic_gives_one_array_per_field(damp_log: pathlib.Path) -> None:
    topic = "/damp/switching/sim/joint_1/joint_states"
    t = vsa.read_topic(damp_log, topic)
    ref = mcap_messages(damp_log, topic)
    n = len(ref)
    assert n == 2001
    assert t["log_time_ns"].dtype == np.uint64 and t["log_time_ns"].shape == (n,)
    assert np.array_equal(t["log_time_ns"], [lt for lt, _ in ref])
    assert np.allclose(t["time_secs"], np.arange(n) * 1e-3, rtol=0, atol=1e-12)
    shaft = [next(j for j in m["joints"] if j["name"] == "shaft") for _, m in ref]
    assert np.array_equal(t["joints.shaft.position"], [j["position"] for j in shaft])
    assert np.array_equal(t["joints.shaft.velocity"], [j["velocity"] for j in shaft])
    assert t["joints.motor_1.position"].dtype == np.float64
    # The motors' velocity is not measured: it is left out of each message, so there is no
    # column for it.
    assert "joints.motor_1.velocity" not in t
    assert "timestamp.sec" not in t


def test_read_topic_types_and_gaps(damp_log: pathlib.Path) -> None:
    s = vsa.read_topic(damp_log, "/damp/switching/switches")
    ref = mcap_messages(damp_log, "/damp/switching/switches")
    assert len(s["time_secs"]) == len(ref) > 10
    for key, value in ref[0][1].items():
        if key == "timestamp":
            continue
        col = s[key]
        if isinstance(value, bool):
            assert col.dtype == np.bool_
        elif isinstance(value, (int, float)):
            assert col.dtype == np.float64
            assert np.array_equal(col, [m[key] for _, m in ref])
        else:
            assert col.dtype == object
            assert list(col) == [m[key] for _, m in ref]


def test_read_log_gives_topics_config_and_summary(damp_log: pathlib.Path) -> None:
    log = vsa.read_log(damp_log)
    assert log["topics"]["/damp/switching/sim/joint_1/joint_states"]["message_count"] == 2001
    assert log["topics"]["/damp/summary"]["schema"] == "vsa.DampSummary"
    assert log["config"]["config"]["law"] == "switching"
    assert log["config_toml"].startswith("#") or "experiment = \"damp\"" in log["config_toml"]
    assert log["summary_topic"] == "/damp/summary"
    assert [s["law"] for s in log["summaries"]] == ["switching"]
    assert log["summary"]["settling_time_secs"] == pytest.approx(0.894, abs=5e-4)
    assert log["truncated"] is None
    with open(damp_log, "rb") as f:
        counts = make_reader(f).get_summary().statistics.channel_message_counts
    assert log["message_count"] == sum(counts.values())


def test_bad_paths_and_topics(damp_log: pathlib.Path, tmp_path: pathlib.Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.mcap"):
        vsa.read_topic(tmp_path / "nope.mcap", "/x")
    with pytest.raises(vsa.ConfigError, match="no topic \"/x\"; the log has /damp/") as info:
        vsa.read_topic(damp_log, "/x")
    assert info.value.field == "topic"
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(vsa.VsaError):
        vsa.read_log(junk)
