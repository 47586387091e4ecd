#!/usr/bin/env python3
"""Python's `mcap` package reads the logs of runs cut short, as `vsa report` does.

Usage:
    python tests/python/check_cut_logs.py --interrupted FILE --killed FILE [--killed-messages N]

The logs are those `crates/vsa-cli/tests/cli_report.rs` keeps in `target/ci/report/`: a
`vsa damp --device virtual` run stopped by SIGINT (the recorder finalizes the file: a summary
section, a footer) and one stopped by SIGKILL (no summary section, no footer, its last chunk
unfinished).

- interrupted: read with `mcap.reader.make_reader` (seeking, through the summary); the summary's
  message counts must equal the messages iterated, every payload decodes as JSON, and the one
  `/damp/summary` message says `"stop": "interrupted"`.
- killed: `make_reader` finds no summary; `mcap.stream_reader.StreamReader` reads the records
  linearly with CRC validation as far as they go (`mcap.reader.NonSeekingReader` orders by log
  time, so it raises at the truncated tail before yielding anything); the truncated tail (the
  unfinished chunk: `RecordLengthLimitExceeded`) ends the read, which is accepted; there must be
  messages before it, decoding as JSON, the `config` metadata record and no footer.

Prints one line per file; exit status 0 when both read as described, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader


def check_interrupted(path: str) -> str:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise AssertionError(f"{path}: no summary section: the recorder did not finalize it")
        counts: Counter[str] = Counter()
        stops = []
        for _schema, channel, message in reader.iter_messages():
            payload = json.loads(message.data)
            counts[channel.topic] += 1
            if channel.topic == "/damp/summary":
                stops.append(payload["stop"])
        by_id = {cid: ch.topic for cid, ch in summary.channels.items()}
        expected = {by_id[cid]: n for cid, n in summary.statistics.channel_message_counts.items() if n}
        if dict(counts) != expected:
            raise AssertionError(f"{path}: iterated {dict(counts)} != summary {expected}")
        if stops != ["interrupted"]:
            raise AssertionError(f"{path}: /damp/summary stops {stops}, expected ['interrupted']")
        names = [m.name for m in reader.iter_metadata()]
        if "config" not in names:
            raise AssertionError(f"{path}: no config metadata ({names})")
    return f"{path}: finalized, {sum(counts.values())} messages on {len(counts)} topics, stop = interrupted"


def check_killed(path: str, expected: int | None) -> str:
    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # noqa: BLE001 - a file without a footer may also fail to seek
            summary = None
        if summary is not None:
            raise AssertionError(f"{path}: has a summary section: it was not cut short")
    counts: Counter[str] = Counter()
    ended = "end of file"
    metadata, footer, topics = [], False, {}
    with open(path, "rb") as f:
        try:
            records = StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records
            for r in records:
                if isinstance(r, Metadata):
                    metadata.append(r.name)
                elif isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Message):
                    json.loads(r.data)
                    counts[topics[r.channel_id]] += 1
                footer = footer or isinstance(r, Footer)
        except Exception as e:  # noqa: BLE001 - the truncated tail ends the read
            ended = type(e).__name__
    if not counts:
        raise AssertionError(f"{path}: no message recovered (read ended with {ended})")
    if expected is not None and sum(counts.values()) != expected:
        raise AssertionError(
            f"{path}: recovered {sum(counts.values())} messages, vsa-log's reader {expected}"
        )
    if footer:
        raise AssertionError(f"{path}: has a footer: it was not cut short")
    if "config" not in metadata:
        raise AssertionError(f"{path}: the config record was lost ({metadata})")
    return (
        f"{path}: cut short, {sum(counts.values())} messages recovered on {len(counts)} topics "
        f"(read ended with {ended}), config record kept"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--interrupted", required=True, help="the SIGINT run's log")
    p.add_argument("--killed", required=True, help="the SIGKILL run's log")
    p.add_argument(
        "--killed-messages",
        type=int,
        help="the messages vsa-log's reader recovers from the killed log (must be the same)",
    )
    args = p.parse_args()
    ok = True
    checks = (
        lambda: check_interrupted(args.interrupted),
        lambda: check_killed(args.killed, args.killed_messages),
    )
    for check in checks:
        try:
            print(check())
        except (AssertionError, OSError) as e:
            print(f"check_cut_logs: {e}", file=sys.stderr)
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
