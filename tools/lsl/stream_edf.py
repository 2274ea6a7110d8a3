#!/usr/bin/env python3
"""Stream an EDF+ recording as a Lab Streaming Layer outlet, as an amplifier's LSL app would.

The outlet (pylsl, i.e. liblsl) declares the recording's EEG channels with their real labels
(dots of the EEGMMIDB labels stripped: "Fc5." is "Fc5") and units in desc/channels, its nominal
rate, type "EEG", float64 values in the EDF's physical unit (µV). Samples go out in real time
in chunks of --chunk samples, each stamped with the LSL clock time of its last sample
(start + index / rate), from sample --start on.

  stream_edf.py FILE [--name N] [--source-id ID] [--start S] [--seconds T] [--chunk K]
                     [--wait-consumer] [--pause-at S --pause-for S] [--rate-hz R]

--wait-consumer waits for the first inlet before the first sample, so that the reader receives
sample --start first (an LSL inlet gets the samples pushed after it connected). --pause-at /
--pause-for stop pushing for a while (the outlet stays up: a stalled stream). --rate-hz declares
another nominal rate than the recording's (a negative control: the reader must refuse it).
Prints one line "streaming NAME: N channels at R Hz" when the outlet is up and "done N samples"
at the end.
"""
import argparse
import sys
import time

import pyedflib
import pylsl


def main():
    p = argparse.ArgumentParser()
    p.add_argument("edf")
    p.add_argument("--name", default="stack-edf")
    p.add_argument("--source-id", default=None)
    p.add_argument("--start", type=int, default=0)
    p.add_argument("--seconds", type=float, default=None)
    p.add_argument("--chunk", type=int, default=4)
    p.add_argument("--wait-consumer", action="store_true")
    p.add_argument("--pause-at", type=float, default=None)
    p.add_argument("--pause-for", type=float, default=0.0)
    p.add_argument("--rate-hz", type=float, default=None)
    a = p.parse_args()

    f = pyedflib.EdfReader(a.edf)
    labels = f.getSignalLabels()
    eeg = [i for i, l in enumerate(labels) if l != "EDF Annotations"]
    fs = f.getSampleFrequency(eeg[0])
    if any(f.getSampleFrequency(i) != fs for i in eeg):
        sys.exit(f"{a.edf}: signals at different rates")
    data = [f.readSignal(i) for i in eeg]  # physical values
    units = [f.getPhysicalDimension(i) for i in eeg]
    n = len(data[0])
    f.close()

    rate = a.rate_hz if a.rate_hz is not None else fs
    info = pylsl.StreamInfo(a.name, "EEG", len(eeg), rate, pylsl.cf_double64,
                            a.source_id or f"stream_edf-{a.name}")
    chans = info.desc().append_child("channels")
    for i, u in zip(eeg, units):
        c = chans.append_child("channel")
        c.append_child_value("label", labels[i].strip().rstrip("."))
        c.append_child_value("unit", "microvolts" if u.strip() in ("uV", "µV") else u.strip())
        c.append_child_value("type", "EEG")
    info.desc().append_child("acquisition").append_child_value("manufacturer", "stream_edf.py")
    outlet = pylsl.StreamOutlet(info, chunk_size=a.chunk)
    print(f"streaming {a.name}: {len(eeg)} channels at {rate} Hz", flush=True)
    if a.wait_consumer:
        while not outlet.wait_for_consumers(1.0):
            pass

    end = n if a.seconds is None else min(n, a.start + int(round(a.seconds * fs)))
    t0 = pylsl.local_clock()
    paused = 0.0
    k = a.start
    sent = 0
    while k < end:
        m = min(a.chunk, end - k)
        last = k + m - 1
        if a.pause_at is not None and paused == 0.0 and (last - a.start) / fs >= a.pause_at:
            time.sleep(a.pause_for)
            paused = a.pause_for
        t_last = t0 + paused + (last - a.start) / fs
        wait = t_last - pylsl.local_clock()
        if wait > 0:
            time.sleep(wait)
        chunk = [[data[c][j] for c in range(len(eeg))] for j in range(k, k + m)]
        outlet.push_chunk(chunk, t_last)
        k += m
        sent += m
    print(f"done {sent} samples", flush=True)
    time.sleep(0.5)


if __name__ == "__main__":
    main()
