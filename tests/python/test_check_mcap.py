#!/usr/bin/env python3
"""check_mcap.py must fail on what Foxglove's schema rejects: a `null` where a number belongs, a
missing required field; and pass a conforming file. The files are written here with Python's own
`mcap` writer (independent of ours), with the official schema of `foxglove.JointStates`.

Run: .venv/bin/python tests/python/test_check_mcap.py (stdlib unittest; exits non-zero on failure).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import unittest

from mcap.writer import Writer

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import check_mcap  # noqa: E402

SCHEMA = os.path.join(HERE, "..", "..", "crates", "vsa-log", "schemas", "foxglove", "JointStates.json")


def write(path: str, joints: list[dict]) -> None:
    with open(SCHEMA, "rb") as f:
        schema = f.read()
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("foxglove.JointStates", "jsonschema", schema)
        cid = w.register_channel("/sim/joint_1/joint_states", "json", sid)
        msg = {"timestamp": {"sec": 0, "nsec": 1000}, "joints": joints}
        w.add_message(cid, log_time=1000, data=json.dumps(msg).encode(), publish_time=1000)
        w.finish()


def check(path: str) -> int:
    expect = os.path.join(os.path.dirname(path), "expect.json")
    with open(expect, "w", encoding="utf-8") as f:
        json.dump({"topics": {"/sim/joint_1/joint_states": {"count": 1}}}, f)
    return check_mcap.main([path, "--expect", expect])


class CheckMcap(unittest.TestCase):
    def run_case(self, joints: list[dict]) -> int:
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "x.mcap")
            write(path, joints)
            return check(path)

    def test_a_conforming_file_passes(self) -> None:
        ok = [{"name": "shaft", "position": 0.1, "velocity": 2.0}, {"name": "motor_1", "position": 0.0}]
        self.assertEqual(self.run_case(ok), 0)

    def test_a_null_where_a_number_belongs_fails(self) -> None:
        self.assertEqual(self.run_case([{"name": "shaft", "position": 0.1, "velocity": None}]), 1)

    def test_a_missing_required_name_fails(self) -> None:
        self.assertEqual(self.run_case([{"position": 0.1}]), 1)

    def test_a_string_position_fails(self) -> None:
        self.assertEqual(self.run_case([{"name": "shaft", "position": "0.1"}]), 1)


if __name__ == "__main__":
    unittest.main()
