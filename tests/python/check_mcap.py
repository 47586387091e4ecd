#!/usr/bin/env python3
"""Check an MCAP recording against expectations, with a reader independent of the Rust writer.

Usage:
    python tests/python/check_mcap.py FILE --expect EXPECT.json [--allow-extra] [--schemas DIR]
    python tests/python/check_mcap.py FILE --dump
    python tests/python/check_mcap.py FILE --recover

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
json.loads, and requires the per-channel counts of both to agree. Every payload is validated with
the `jsonschema` package: a `foxglove.*` message against Foxglove's official schema file
(crates/vsa-log/schemas/foxglove/, or --schemas DIR/foxglove/), any other message against the
schema recorded in the file, which for a `vsa.*` type must equal our own schema file
(DIR/vsa/<Name>.json) when there is one. A `null` where the schema says number fails. Topics not
listed are an error unless --allow-extra.

--recover reads a file that was cut short (a killed run: no summary, no footer) with the stream
reader, as far as it is readable, and prints one JSON object: messages per topic, the last log
time (ns) per topic and overall, and whether (and why) reading stopped early.

Exit status: 0 when everything matches, 1 on any mismatch or unreadable file, 2 on usage errors.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from typing import Any

import jsonschema
from mcap.reader import NonSeekingReader, make_reader

MAGIC = b"\x89MCAP0\r\n"
DEFAULT_SCHEMAS = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "..", "crates", "vsa-log", "schemas"
)


class Mismatch(Exception):
    """A difference between the file and the expectations (or an unreadable file)."""


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def load_schema_files(root: str) -> dict[str, Any]:
    """The schema files under root/foxglove and root/vsa, by their title (the schema name)."""
    found: dict[str, Any] = {}
    for sub in ("foxglove", "vsa"):
        d = os.path.join(root, sub)
        if not os.path.isdir(d):
            continue
        for name in sorted(os.listdir(d)):
            if not name.endswith(".json"):
                continue
            with open(os.path.join(d, name), encoding="utf-8") as f:
                schema = json.load(f)
            title = schema.get("title")
            if not isinstance(title, str):
                raise Mismatch(f"schema file {sub}/{name} has no title")
            found[title] = schema
    if not any(t.startswith("foxglove.") for t in found):
        raise Mismatch(f"no foxglove schema files under {root}")
    return found


class Validators:
    """One compiled validator per schema name, chosen as the module docs say."""

    def __init__(self, files: dict[str, Any]) -> None:
        self.files = files
        self.compiled: dict[tuple[int, str], Any] = {}

    def for_schema(self, schema: Any) -> Any:
        key = (schema.id, schema.name)
        v = self.compiled.get(key)
        if v is not None:
            return v
        name = schema.name
        if name.startswith("foxglove."):
            if name not in self.files:
                raise Mismatch(f"{name}: no official Foxglove schema file to validate against")
            target = self.files[name]
        else:
            try:
                target = json.loads(schema.data)
            except ValueError as e:
                raise Mismatch(f"{name}: the recorded schema is not JSON: {e}") from e
            own = self.files.get(name)
            if own is not None and own != target:
                raise Mismatch(f"{name}: the recorded schema differs from its schema file")
        cls = jsonschema.validators.validator_for(target)
        cls.check_schema(target)
        v = cls(target)
        self.compiled[key] = v
        return v


def read_file(path: str, validators: Validators) -> dict[str, Any]:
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
    invalid: Counter[str] = Counter()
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
                if schema is None:
                    raise Mismatch(f"{channel.topic}: a message without a schema")
                error = jsonschema.exceptions.best_match(
                    validators.for_schema(schema).iter_errors(payload)
                )
                if error is not None:
                    invalid[channel.topic] += 1
                    if first_bad is None:
                        where = "/".join(str(p) for p in error.absolute_path) or "(root)"
                        first_bad = (
                            f"{channel.topic} seq {message.sequence} ({schema.name}) at "
                            f"{where}: {error.message}"
                        )
    except Mismatch:
        raise
    except Exception as e:
        raise Mismatch(f"cannot read data section: {type(e).__name__}: {e}") from e

    if invalid:
        per_topic = ", ".join(f"{t}: {n}" for t, n in sorted(invalid.items()))
        raise Mismatch(
            f"{sum(invalid.values())} message(s) fail their schema ({per_topic}); first: {first_bad}"
        )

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


def recover(path: str) -> dict[str, Any]:
    """Read as many messages as the stream reader can from a file that may be cut short."""
    counts: Counter[str] = Counter()
    last: dict[str, int] = {}
    stopped = None
    with open(path, "rb") as f:
        try:
            stream = NonSeekingReader(f, validate_crcs=True)
            for _schema, channel, message in stream.iter_messages(log_time_order=False):
                counts[channel.topic] += 1
                last[channel.topic] = max(last.get(channel.topic, 0), message.log_time)
        except Exception as e:  # a cut-short file ends in an error: that is what we report
            stopped = f"{type(e).__name__}: {e}"
    return {
        "messages": dict(sorted(counts.items())),
        "total": sum(counts.values()),
        "last_log_time_ns": dict(sorted(last.items())),
        "last_log_time_ns_overall": max(last.values(), default=None),
        "stopped_early": stopped,
    }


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
    mode.add_argument(
        "--recover",
        action="store_true",
        help="read a file cut short (killed run) as far as possible; print counts as JSON",
    )
    parser.add_argument(
        "--schemas",
        default=DEFAULT_SCHEMAS,
        metavar="DIR",
        help="schema files (DIR/foxglove/*.json, DIR/vsa/*.json); default: the repo's",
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

    if args.recover:
        try:
            print(json.dumps(recover(args.file), indent=2))
        except OSError as e:
            print(f"check_mcap: FAIL {args.file}: {e}", file=sys.stderr)
            return 1
        return 0

    try:
        validators = Validators(load_schema_files(args.schemas))
    except (OSError, ValueError, Mismatch) as e:
        print(f"check_mcap: cannot load schema files from {args.schemas}: {e}", file=sys.stderr)
        return 2

    try:
        found = read_file(args.file, validators)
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
