#!/usr/bin/env python3
"""Reads a stack-recorder MCAP file with the Python `mcap` package, independently of the Rust
writer, and checks it against the format in docs/operating/recording.md.

Strict mode (a recorder that stopped normally): the summary section, statistics and metadata are
present; every chunk CRC and the data-section CRC are valid; every schema is a valid JSON Schema
(draft 2020-12) of "type": "object" and every message validates against its channel's schema;
log times are monotone per channel, publish times per single-publisher channel; the per-topic
counts of the `stack.recorder` metadata equal the messages in the file, and its drop counts equal
the gaps this script finds in the sequence numbers.

--truncated (a recorder killed by SIGKILL): the file is read record by record with the stream
reader up to where it ends (a truncated last record is where reading stops); the same per-message
checks apply; there is no summary.

Prints one JSON object (per channel: count, rate over the receive-time span, gaps; the metadata)
and exits 1 with a one-line reason on the first failed check.
"""

import argparse
import io
import json
import sys

import jsonschema
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MULTI_PUBLISHER = {"/stats"}


def fail(msg):
    print(f"check_mcap: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def records(data, truncated):
    """Every record, chunks opened, CRCs validated; in truncated mode stop where the file ends."""
    reader = StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=False)
    try:
        for r in reader.records:
            yield r
    except (EndOfFile, ValueError) as e:
        if not truncated or "CRC" in type(e).__name__ or "crc" in str(e).lower():
            fail(f"reading records: {type(e).__name__}: {e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--truncated", action="store_true")
    ap.add_argument("--expect-topics", default="", help="comma-separated channel topics")
    ap.add_argument("--min-messages", default="", help="topic=N,... each channel at least N")
    args = ap.parse_args()
    data = open(args.file, "rb").read()

    schemas, channels, validators, metadata = {}, {}, {}, {}
    per = {}
    data_end = False
    for r in records(data, args.truncated):
        if isinstance(r, Schema):
            if r.id in schemas:
                continue
            if r.encoding != "jsonschema":
                fail(f"schema {r.name}: encoding {r.encoding!r}, expected 'jsonschema'")
            s = json.loads(r.data)
            try:
                jsonschema.Draft202012Validator.check_schema(s)
            except jsonschema.SchemaError as e:
                fail(f"schema {r.name}: not a valid JSON Schema: {e.message}")
            if s.get("type") != "object":
                fail(f"schema {r.name}: type {s.get('type')!r}, expected 'object'")
            schemas[r.id] = (r.name, s)
        elif isinstance(r, Channel):
            if r.message_encoding != "json":
                fail(f"channel {r.topic}: message encoding {r.message_encoding!r}")
            if r.schema_id not in schemas:
                fail(f"channel {r.topic}: unknown schema id {r.schema_id}")
            # The summary section repeats the channels: the first record counts.
            if r.id in channels:
                continue
            channels[r.id] = r
            validators[r.id] = jsonschema.Draft202012Validator(schemas[r.schema_id][1])
            per[r.topic] = {"count": 0, "first_log": None, "last_log": None,
                            "last_pub": None, "last_seq": None, "gaps": 0}
        elif isinstance(r, Message):
            ch = channels.get(r.channel_id)
            if ch is None:
                fail(f"message on unknown channel {r.channel_id}")
            msg = json.loads(r.data)
            err = next(iter(validators[r.channel_id].iter_errors(msg)), None)
            if err is not None:
                fail(f"{ch.topic} seq {r.sequence}: does not match its schema: {err.message}")
            if msg["header"]["stamp_ns"] != r.publish_time:
                fail(f"{ch.topic} seq {r.sequence}: publish_time is not header.stamp_ns")
            if msg["header"]["seq"] % 2**32 != r.sequence:
                fail(f"{ch.topic}: sequence is not header.seq")
            p = per[ch.topic]
            if p["last_log"] is not None and r.log_time < p["last_log"]:
                fail(f"{ch.topic}: log_time goes back at seq {r.sequence}")
            if ch.topic not in MULTI_PUBLISHER:
                if p["last_pub"] is not None and r.publish_time < p["last_pub"]:
                    fail(f"{ch.topic}: publish_time goes back at seq {r.sequence}")
                if p["last_seq"] is not None and msg["header"]["seq"] > p["last_seq"] + 1:
                    p["gaps"] += msg["header"]["seq"] - p["last_seq"] - 1
                p["last_seq"] = msg["header"]["seq"]
            p["last_pub"] = r.publish_time
            p["count"] += 1
            if p["first_log"] is None:
                p["first_log"] = r.log_time
            p["last_log"] = r.log_time
        elif isinstance(r, Metadata):
            metadata[r.name] = dict(r.metadata)
        elif isinstance(r, DataEnd):
            data_end = True

    if "stack.run" not in metadata:
        fail("no stack.run metadata")
    for t in filter(None, args.expect_topics.split(",")):
        if t not in per:
            fail(f"topic {t}: no channel")
    for item in filter(None, args.min_messages.split(",")):
        t, n = item.split("=")
        if per.get(t, {"count": 0})["count"] < int(n):
            fail(f"topic {t}: {per.get(t, {'count': 0})['count']} messages, expected at least {n}")

    out = {"truncated_mode": args.truncated, "data_end": data_end, "channels": {}, "metadata": metadata}
    for t, p in per.items():
        span = (p["last_log"] - p["first_log"]) * 1e-9 if p["count"] > 1 else 0.0
        out["channels"][t] = {
            "count": p["count"],
            "rate_hz": (p["count"] - 1) / span if span > 0 else None,
            "span_s": span,
            "first_log_ns": p["first_log"],
            "last_log_ns": p["last_log"],
            "gaps": p["gaps"] if t not in MULTI_PUBLISHER else None,
        }

    if not args.truncated:
        if not data_end:
            fail("no DataEnd record")
        with open(args.file, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                fail("no summary section with statistics")
            counts = summary.statistics.channel_message_counts
            for cid, ch in channels.items():
                if counts.get(cid, 0) != per[ch.topic]["count"]:
                    fail(f"{ch.topic}: summary counts {counts.get(cid, 0)}, file has {per[ch.topic]['count']}")
            # The indexed read (chunk indexes, CRCs) yields the same messages.
            n = sum(1 for _ in reader.iter_messages())
            if n != summary.statistics.message_count:
                fail(f"indexed read: {n} messages, statistics say {summary.statistics.message_count}")
        rec = metadata.get("stack.recorder")
        if rec is None:
            fail("no stack.recorder metadata")
        for t, p in per.items():
            name = t.lstrip("/")
            if int(rec.get(f"{name}.received", -1)) != p["count"]:
                fail(f"{t}: metadata received {rec.get(f'{name}.received')}, file has {p['count']}")
            if t not in MULTI_PUBLISHER and int(rec.get(f"{name}.dropped", -1)) != p["gaps"]:
                fail(f"{t}: metadata dropped {rec.get(f'{name}.dropped')}, sequence gaps {p['gaps']}")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
