#!/usr/bin/env python3
"""Read an LSL marker stream with pylsl (liblsl) and write each marker as a JSON line.

  read_markers.py NAME OUT.jsonl [--seconds T] [--idle T] [--resolve-timeout T]

Resolves the stream NAME (prints "resolved NAME: type T, format F" or exits 3 when it is not
found), opens an inlet with clock synchronisation and writes {"lsl_t": stamp + time correction,
"text": marker} per marker until --seconds passed, or --idle seconds passed without a marker
after the first; prints "read N markers".
"""
import argparse
import json
import sys
import time

import pylsl


def main():
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("out")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--idle", type=float, default=None)
    p.add_argument("--resolve-timeout", type=float, default=30.0)
    a = p.parse_args()
    found = pylsl.resolve_byprop("name", a.name, 1, a.resolve_timeout)
    if not found:
        print(f"stream {a.name} not found", flush=True)
        sys.exit(3)
    inlet = pylsl.StreamInlet(found[0], processing_flags=pylsl.proc_clocksync)
    info = inlet.info()
    fmt = {pylsl.cf_string: "string"}.get(info.channel_format(), str(info.channel_format()))
    print(f"resolved {a.name}: type {info.type()}, format {fmt}, rate {info.nominal_srate()}",
          flush=True)
    n = 0
    end = time.monotonic() + a.seconds
    last = None
    with open(a.out, "w") as f:
        while time.monotonic() < end:
            sample, ts = inlet.pull_sample(timeout=0.2)
            if sample is None:
                if a.idle is not None and last is not None and time.monotonic() - last > a.idle:
                    break
                continue
            last = time.monotonic()
            f.write(json.dumps({"lsl_t": ts, "text": sample[0]}) + "\n")
            f.flush()
            n += 1
    print(f"read {n} markers", flush=True)


if __name__ == "__main__":
    main()
