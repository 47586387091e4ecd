#!/usr/bin/env python3
"""Check an MCAP recording against expectations, with a reader independent of the Rust writer.

Usage:
    python tests/python/check_mcap.py FILE --expect EXPECT.json [--allow-extra]
    python tests/python/check_mcap.py FILE --dump

EXPECT.json:
    {"topics": {"/qbmove/1/joint_states": {"schema": "foxglove.JointStates",
                                           "schema_encoding": "jsonschema",
                                           "message_encoding": "json",
                                           "count": 5001},
                "/log": {"schema": "foxglove.Log", "count": {"min": 1}}},
     "metadata": ["config"]}

Every key of a topic is optional except that the topic must exist; "count" is an exact integer
or {"min": N}. The checker reads the summary section (it must exist: the recorder always writes
one), then reads the whole data section linearly with CRC validation, decoding every payload with
json.loads, and requires the per-channel counts of both to agree. foxglove.JointStates payloads
are validated structurally. Topics not listed are an error unless --allow-extra.

Exit status: 0 when everything matches, 1 on any mismatch or unreadable file, 2 on usage errors.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from typing import Any

from mcap.reader import NonSeekingReader, make_reader

MAGIC = b"\x89MCAP0\r\n"
JOINT_STATES = "foxglove.JointStates"
JOINT_FIELDS = ("position", "velocity", "effort")


class Mismatch(Exception):
    """A difference between the file and the expectations (or an unreadable file)."""


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number_or_null(v: Any) -> bool:
    # serde_json writes NaN/inf (Foxglove's "not available") as null.
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def check_joint_states(msg: Any) -> str | None:
    """Return why `msg` is not a structurally valid foxglove.JointStates, or None."""
    if not isinstance(msg, dict):
        return "payload is not a JSON object"
    ts = msg.get("timestamp")
    if not isinstance(ts, dict):
        return "missing timestamp object"
    for k in ("sec", "nsec"):
        if not _is_int(ts.get(k)) or ts[k] < 0:
            return f"timestamp.{k} is not a non-negative integer: {ts.get(k)!r}"
    if ts["nsec"] > 999_999_999:
        return f"timestamp.nsec out of range: {ts['nsec']}"
    joints = msg.get("joints")
    if not isinstance(joints, list):
        return "joints is not a list"
    for i, j in enumerate(joints):
        if not isinstance(j, dict):
            return f"joints[{i}] is not an object"
        if not isinstance(j.get("name"), str):
            return f"joints[{i}].name is not a string"
        for k in JOINT_FIELDS:
            if k not in j:
                return f"joints[{i}] ({j['name']}) has no {k}"
            if not _is_number_or_null(j[k]):
                return f"joints[{i}].{k} is not a number: {j[k]!r}"
        if "acceleration" in j and not _is_number_or_null(j["acceleration"]):
            return f"joints[{i}].acceleration is not a number: {j['acceleration']!r}"
    return None


def read_file(path: str) -> dict[str, Any]:
    """Read summary, metadata and every message; raise Mismatch if the file is not sound."""
    with open(path, "rb") as f:  # OSError (missing file, permissions) goes to the caller
        head = f.read(len(MAGIC))
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(0, size - len(MAGIC)))
        tail = f.read(len(MAGIC))
    if head != MAGIC:
        raise Mismatch("not an MCAP file (no MCAP magic at the start)")
    if tail != MAGIC or size < 2 * len(MAGIC):
        raise Mismatch(
            f"no MCAP magic at the end ({size} bytes): "
            "truncated, or the recording was not finalized"
        )
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise Mismatch("no summary section (the recording was not finalized)")
            metadata = [m.name for m in reader.iter_metadata()]
    except Mismatch:
        raise
    except Exception as e:  # the mcap reader raises several types on corrupt input
        raise Mismatch(f"cannot read summary/footer: {type(e).__name__}: {e}") from e

    channels = summary.channels
    schemas = summary.schemas
    topics: dict[str, dict[str, Any]] = {}
    for ch in channels.values():
        schema = schemas.get(ch.schema_id)
        if ch.topic in topics:
            raise Mismatch(f"topic {ch.topic} appears on several channels")
        topics[ch.topic] = {
            "schema": schema.name if schema else "",
            "schema_encoding": schema.encoding if schema else "",
            "message_encoding": ch.message_encoding,
            "count": 0,
        }

    counts: Counter[int] = Counter()
    bad_joint_states = 0
    first_bad = None
    try:
        with open(path, "rb") as f:
            stream = NonSeekingReader(f, validate_crcs=True)
            for schema, channel, message in stream.iter_messages(log_time_order=False):
                counts[channel.id] += 1
                try:
                    payload = json.loads(message.data)
                except ValueError as e:
                    raise Mismatch(
                        f"{channel.topic}: message seq {message.sequence} is not JSON: {e}"
                    ) from e
                if schema is not None and schema.name == JOINT_STATES:
                    why = check_joint_states(payload)
                    if why is not None:
                        bad_joint_states += 1
                        if first_bad is None:
                            first_bad = f"{channel.topic} seq {message.sequence}: {why}"
    except Mismatch:
        raise
    except Exception as e:
        raise Mismatch(f"cannot read data section: {type(e).__name__}: {e}") from e

    if bad_joint_states:
        raise Mismatch(f"{bad_joint_states} invalid {JOINT_STATES} message(s); first: {first_bad}")

    stats = summary.statistics
    for cid, ch in channels.items():
        topics[ch.topic]["count"] = counts.get(cid, 0)
        if stats is not None:
            indexed = stats.channel_message_counts.get(cid, 0)
            if indexed != counts.get(cid, 0):
                raise Mismatch(
                    f"{ch.topic}: summary statistics say {indexed} messages, "
                    f"data section has {counts.get(cid, 0)}"
                )
    unknown = set(counts) - set(channels)
    if unknown:
        raise Mismatch(f"messages on channels missing from the summary: {sorted(unknown)}")
    return {"topics": topics, "metadata": metadata, "message_count": sum(counts.values())}


def compare(found: dict[str, Any], expect: dict[str, Any], allow_extra: bool) -> list[str]:
    """Return the list of mismatches between what was read and the expectations."""
    problems: list[str] = []
    topics = found["topics"]
    expected_topics = expect.get("topics", {})
    for topic, want in expected_topics.items():
        have = topics.get(topic)
        if have is None:
            problems.append(f"missing topic {topic}")
            continue
        for key in ("schema", "schema_encoding", "message_encoding"):
            if key in want and want[key] != have[key]:
                problems.append(f"{topic}: {key} is {have[key]!r}, expected {want[key]!r}")
        if "count" in want:
            c, n = want["count"], have["count"]
            if isinstance(c, dict):
                if "min" in c and n < c["min"]:
                    problems.append(f"{topic}: {n} messages, expected at least {c['min']}")
                if "max" in c and n > c["max"]:
                    problems.append(f"{topic}: {n} messages, expected at most {c['max']}")
            elif n != c:
                problems.append(f"{topic}: {n} messages, expected {c}")
    if not allow_extra:
        for topic in sorted(set(topics) - set(expected_topics)):
            problems.append(f"unexpected topic {topic} ({topics[topic]['count']} messages)")
    for name in expect.get("metadata", []):
        if name not in found["metadata"]:
            problems.append(f"missing metadata record {name!r} (found {found['metadata']})")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("file", help="MCAP file to check")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--expect", metavar="EXPECT.json", help="expectations to check against")
    mode.add_argument(
        "--dump", action="store_true", help="print what the file holds as JSON (an EXPECT draft)"
    )
    parser.add_argument("--allow-extra", action="store_true", help="allow topics not listed")
    args = parser.parse_args(argv)

    expect = None
    if args.expect:
        try:
            with open(args.expect, encoding="utf-8") as f:
                expect = json.load(f)
        except (OSError, ValueError) as e:
            print(f"check_mcap: cannot read expectations {args.expect}: {e}", file=sys.stderr)
            return 2
        if not isinstance(expect, dict) or not isinstance(expect.get("topics", {}), dict):
            print(f"check_mcap: {args.expect}: expected {{\"topics\": {{...}}}}", file=sys.stderr)
            return 2

    try:
        found = read_file(args.file)
    except OSError as e:
        print(f"check_mcap: FAIL {args.file}: {e}", file=sys.stderr)
        return 1
    except Mismatch as e:
        print(f"check_mcap: FAIL {args.file}: {e}", file=sys.stderr)
        return 1

    if args.dump:
        print(json.dumps({"topics": found["topics"], "metadata": found["metadata"]}, indent=2))
        return 0

    assert expect is not None
    problems = compare(found, expect, args.allow_extra)
    if problems:
        print(f"check_mcap: FAIL {args.file}:", file=sys.stderr)
        for p in problems:
            print(f"  - {p}", file=sys.stderr)
        return 1
    summary = ", ".join(f"{t}={v['count']}" for t, v in sorted(found["topics"].items()))
    print(
        f"check_mcap: OK {args.file}: {found['message_count']} messages ({summary}); "
        f"metadata {found['metadata']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
