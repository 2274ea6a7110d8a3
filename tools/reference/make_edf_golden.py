#!/usr/bin/env python3
"""Golden reference values for the EDF+ reader, from PhysioNet EEGMMIDB S001.

Output (relative to the repository root):
  tests/golden/eegmmidb_s001.json

Values are produced by pyedflib (an established EDF/EDF+ reader built on
EDFlib) and cross-checked against two further, independent paths:
  * MNE-Python (``mne.io.read_raw_edf``, ``mne.read_annotations`` and its
    header parser), and
  * a plain numpy/struct parse of the raw file written here (header fields,
    int16 data records, TAL bytes).
Nothing is read from the Rust code.  The EDF files are only read, never
copied.  The script is deterministic (byte-identical output on rerun with the
pinned versions) and self-checking: it stops with an AssertionError if any two
paths disagree.

Usage:
  python3 tools/reference/make_edf_golden.py [DATA_DIR] [--out FILE]
DATA_DIR defaults to data/eegmmidb of the repository
and must contain S001/S001R0{3,4,7,8}.edf.
"""

import hashlib
import math
import os
import sys

import numpy as np
import pyedflib
import mne

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402  (paths, SHA256SUMS, JSON writer)

SCHEMA_VERSION = 1

FILES = ["S001R03.edf", "S001R04.edf", "S001R07.edf", "S001R08.edf", "S001R11.edf", "S001R12.edf",
         "S001R06.edf", "S001R10.edf", "S001R14.edf", "S001R05.edf", "S001R09.edf", "S001R13.edf"]
SUBJECT_DIR = "S001"
# the 13 classifier electrodes, labels exactly as in the files
ELECTRODES = ["Fz..", "Fcz.", "Fc1.", "Fc2.", "Cz..", "C1..", "C2..", "C3..",
              "C4..", "Cpz.", "Cp1.", "Cp2.", "Pz.."]
# sample indices; "last" (= n_samples - 1) is appended per file
FIXED_INDICES = [0, 1, 2, 159, 160, 1600, 1601, 10000]
ANNOT_LABEL = "EDF Annotations"


# --------------------------------------------------------------------------
# 1) raw numpy/struct parse (cross-check path, and the only source for the
#    raw main-header strings and the annotation signal's header, which
#    pyedflib does not expose)
# --------------------------------------------------------------------------

def _s(b):
    return b.decode("ascii").rstrip(" ")


def raw_parse(path):
    with open(path, "rb") as fh:
        data = fh.read()
    h = {}
    h["version"] = _s(data[0:8])
    h["patient"] = _s(data[8:88])
    h["recording"] = _s(data[88:168])
    h["startdate"] = _s(data[168:176])
    h["starttime"] = _s(data[176:184])
    h["header_bytes"] = int(_s(data[184:192]))
    h["reserved"] = _s(data[192:236])
    h["n_records"] = int(_s(data[236:244]))
    h["record_duration_s"] = float(_s(data[244:252]))
    ns = int(_s(data[252:256]))
    h["n_signals"] = ns
    assert h["header_bytes"] == 256 * (ns + 1)

    fields = [("label", 16), ("transducer", 80), ("physical_dimension", 8),
              ("physical_min", 8), ("physical_max", 8), ("digital_min", 8),
              ("digital_max", 8), ("prefilter", 80), ("samples_per_record", 8),
              ("reserved", 32)]
    pos = 256
    cols = {}
    for name, width in fields:
        cols[name] = [_s(data[pos + i * width: pos + (i + 1) * width]) for i in range(ns)]
        pos += width * ns
    assert pos == h["header_bytes"]
    sigs = []
    for i in range(ns):
        sigs.append({
            "label": cols["label"][i],
            "transducer": cols["transducer"][i],
            "physical_dimension": cols["physical_dimension"][i],
            "physical_min": float(cols["physical_min"][i]),
            "physical_max": float(cols["physical_max"][i]),
            "digital_min": int(cols["digital_min"][i]),
            "digital_max": int(cols["digital_max"][i]),
            "prefilter": cols["prefilter"][i],
            "samples_per_record": int(cols["samples_per_record"][i]),
            "reserved": cols["reserved"][i],
        })
    spr = [s["samples_per_record"] for s in sigs]
    rec_len = sum(spr)
    nrec = h["n_records"]
    assert len(data) == h["header_bytes"] + nrec * rec_len * 2, "file size != header"
    recs = np.frombuffer(data, dtype="<i2", offset=h["header_bytes"]).reshape(nrec, rec_len)
    starts = np.concatenate([[0], np.cumsum(spr)])
    digital = [recs[:, starts[i]:starts[i + 1]].reshape(-1) for i in range(ns)]

    # TALs of the annotation signal(s), file order
    tk, ann = [], []
    for i in range(ns):
        if sigs[i]["label"] != ANNOT_LABEL:
            continue
        for r in range(nrec):
            blob = recs[r, starts[i]:starts[i + 1]].tobytes()
            first = True
            for tal in blob.split(b"\x14\x00"):
                tal = tal.lstrip(b"\x00")
                if not tal:
                    continue
                parts = tal.split(b"\x14")
                od = parts[0].split(b"\x15")
                onset = float(od[0].decode("ascii"))
                dur = float(od[1].decode("ascii")) if len(od) > 1 else None
                texts = [t.decode("utf-8") for t in parts[1:]]
                if first:
                    # the record's timekeeping TAL: "+t\x14\x14" (empty text)
                    assert texts == [""], texts
                    tk.append(onset)
                    first = False
                    continue
                for t in texts:
                    if t == "":
                        continue
                    ann.append((onset, dur, t))
    return h, sigs, digital, tk, ann, data


# --------------------------------------------------------------------------
# 2) pyedflib (recorded values)
# --------------------------------------------------------------------------

def pyedflib_read(path):
    f = pyedflib.EdfReader(path)
    try:
        out = {"filetype": f.filetype,
               "n_signals_data": f.signals_in_file,
               "n_records": f.datarecords_in_file,
               "record_duration_s": float(f.datarecord_duration),
               "file_duration_s": float(f.getFileDuration()),
               "startdatetime": f.getStartdatetime(),
               "patientname": f.getPatientName(),
               "equipment": f.getEquipment()}
        sigs, phys, dig = [], {}, {}
        for i in range(f.signals_in_file):
            sh = f.getSignalHeader(i)
            sigs.append({
                "label": sh["label"],
                "transducer": sh["transducer"],
                "physical_dimension": sh["dimension"],
                "physical_min": float(sh["physical_min"]),
                "physical_max": float(sh["physical_max"]),
                "digital_min": int(sh["digital_min"]),
                "digital_max": int(sh["digital_max"]),
                "prefilter": sh["prefilter"],
                "samples_per_record": int(f.samples_in_datarecord(i)),
                "n_samples": int(f.getNSamples()[i]),
            })
            phys[sh["label"]] = np.asarray(f.readSignal(i, digital=False), dtype=np.float64)
            dig[sh["label"]] = np.asarray(f.readSignal(i, digital=True), dtype=np.int64)
        ann = []
        for onset_100ns, dur, text in f.read_annotation():
            dur = dur.decode("ascii") if isinstance(dur, bytes) else dur
            text = text.decode("utf-8") if isinstance(text, bytes) else text
            ann.append((int(onset_100ns) / 1e7, float(dur) if dur != "" else None, text))
        out["annotations"] = ann
        out["annotations_in_file"] = f.annotations_in_file
        return out, sigs, phys, dig
    finally:
        f.close()


# --------------------------------------------------------------------------
# 3) MNE (cross-check)
# --------------------------------------------------------------------------

def mne_read(path):
    raw = mne.io.read_raw_edf(path, preload=True, verbose="error", infer_types=False)
    data_uv = {ch: raw.get_data(picks=[ch])[0] * 1e6 for ch in ELECTRODES}
    annots = mne.read_annotations(path)
    ann = [(float(a["onset"]), float(a["duration"]), str(a["description"])) for a in annots]
    # MNE's own header parser keeps the annotation channel (all 65 signals)
    from mne.io.edf import edf as _edf
    info, _ = _edf._read_edf_header(path, (), False, _edf.FileType.EDF)
    return raw, data_uv, ann, info


def fsum_sq(x):
    return math.fsum(float(v) * float(v) for v in x)


def process(path, name):
    rh, rsigs, rdig, rtk, rann, blob = raw_parse(path)
    pinfo, psigs, pphys, pdig = pyedflib_read(path)
    raw, mdata, mann, minfo = mne_read(path)

    ns = rh["n_signals"]
    annot_idx = [i for i, s in enumerate(rsigs) if s["label"] == ANNOT_LABEL]
    data_idx = [i for i in range(ns) if i not in annot_idx]

    # ---- header cross-checks
    assert rh["reserved"].startswith("EDF+"), rh["reserved"]
    assert pinfo["filetype"] == pyedflib.FILETYPE_EDFPLUS
    assert pinfo["n_signals_data"] == len(data_idx)
    assert pinfo["n_records"] == rh["n_records"] == minfo["n_records"]
    assert pinfo["record_duration_s"] == rh["record_duration_s"]
    assert float(minfo["record_length"][0]) == rh["record_duration_s"]
    assert pinfo["file_duration_s"] == rh["n_records"] * rh["record_duration_s"]
    assert minfo["data_offset"] == rh["header_bytes"]
    assert minfo["nchan"] == ns
    assert list(minfo["tal_idx"]) == annot_idx
    dd, mm, yy = (int(v) for v in rh["startdate"].split("."))
    hh, mi, ss = (int(v) for v in rh["starttime"].split("."))
    sd = pinfo["startdatetime"]
    assert (sd.day, sd.month, sd.year % 100, sd.hour, sd.minute, sd.second) == (dd, mm, yy, hh, mi, ss)
    md = minfo["meas_date"]
    assert (md.day, md.month, md.year, md.hour, md.minute, md.second) == \
        (sd.day, sd.month, sd.year, sd.hour, sd.minute, sd.second)
    # EDF+ subfields of the patient / recording fields
    assert rh["patient"].split(" ")[3] == pinfo["patientname"] == minfo["subject_info"]["name"]
    assert rh["recording"].split(" ")[4] == pinfo["equipment"]

    # ---- signal headers: raw == pyedflib (data signals), raw == mne (all 65)
    for k, i in enumerate(data_idx):
        for key, val in psigs[k].items():
            if key == "n_samples":
                assert val == rsigs[i]["samples_per_record"] * rh["n_records"]
            else:
                assert val == rsigs[i][key], (name, i, key, val, rsigs[i][key])
    # (mne's parser drops the annotation signal from its per-channel arrays
    #  except n_samps/highpass/lowpass, which cover all signals)
    assert list(minfo["ch_names"]) == [rsigs[i]["label"] for i in data_idx]
    for k, i in enumerate(data_idx):
        s = rsigs[i]
        assert float(minfo["physical_min"][k]) == s["physical_min"]
        assert float(minfo["physical_max"][k]) == s["physical_max"]
        assert float(minfo["digital_min"][k]) == s["digital_min"]
        assert float(minfo["digital_max"][k]) == s["digital_max"]
        assert minfo["units"][k] == 1e-6 and s["physical_dimension"] == "uV"
    assert [int(v) for v in minfo["n_samps"]] == [s["samples_per_record"] for s in rsigs]

    # ---- samples
    samples = {}
    for ch in ELECTRODES:
        i = [s["label"] for s in rsigs].index(ch)
        s = rsigs[i]
        x = pphys[ch]
        n = len(x)
        assert n == s["samples_per_record"] * rh["n_records"] == len(rdig[i])
        # raw int16 path, same linear map as the EDF spec
        gain = (s["physical_max"] - s["physical_min"]) / (s["digital_max"] - s["digital_min"])
        offset = s["physical_max"] - gain * s["digital_max"]
        xr = rdig[i].astype(np.float64) * gain + offset
        assert np.array_equal(pdig[ch], rdig[i].astype(np.int64))
        assert np.max(np.abs(xr - x)) <= 1e-9, (name, ch)
        # mne (volts -> uV)
        assert len(mdata[ch]) == n
        assert np.max(np.abs(mdata[ch] - x)) <= 1e-6, (name, ch, np.max(np.abs(mdata[ch] - x)))
        idx = FIXED_INDICES + [n - 1]
        tot = math.fsum(x)
        tot2 = fsum_sq(x)
        if gain == 1.0 and offset == 0.0:
            # integer-valued: sums must be exact integers
            di = rdig[i].astype(np.int64)
            assert tot == float(int(di.sum())) and tot2 == float(int((di * di).sum()))
        assert abs(tot - float(np.sum(mdata[ch]))) <= 1e-6 * max(1.0, abs(tot))
        assert abs(tot2 - float(np.sum(mdata[ch] ** 2))) <= 1e-9 * max(1.0, tot2)
        # the last record is zero-padded in these files (tail after 124.5 s),
        # so the value at "last" is 0.0; record the last non-zero sample too
        nz = np.nonzero(x)[0]
        assert np.array_equal(nz, np.nonzero(rdig[i])[0])
        samples[ch] = {
            "signal_index": i,
            "n_samples": n,
            "values": [float(x[j]) for j in idx],
            "last_nonzero": {"index": int(nz[-1]), "value": float(x[nz[-1]])},
            "sum": tot,
            "sum_sq": tot2,
        }

    # ---- annotations: pyedflib == raw TAL parse == mne
    pann = pinfo["annotations"]
    assert pann == rann, (name, pann[:3], rann[:3])
    assert pinfo["annotations_in_file"] == len(pann)
    assert len(mann) == len(pann)
    for (po, pd, pt), (mo, md_, mt) in zip(pann, mann):
        assert abs(po - mo) <= 1e-9 and pt == mt
        assert (pd is None and (md_ == 0.0 or math.isnan(md_))) or abs(pd - md_) <= 1e-9
    # timekeeping TAL of record k is at k * record_duration
    assert len(rtk) == rh["n_records"]
    assert rtk == [k * rh["record_duration_s"] for k in range(rh["n_records"])]

    header = {k: rh[k] for k in ["version", "patient", "recording", "startdate", "starttime",
                                 "header_bytes", "n_records", "record_duration_s",
                                 "n_signals", "reserved"]}
    signals = []
    for i, s in enumerate(rsigs):
        if i in data_idx:
            p = psigs[data_idx.index(i)]
            d = {k: p[k] for k in ["label", "transducer", "physical_dimension",
                                   "physical_min", "physical_max", "digital_min",
                                   "digital_max", "prefilter", "samples_per_record"]}
        else:
            d = {k: s[k] for k in ["label", "transducer", "physical_dimension",
                                   "physical_min", "physical_max", "digital_min",
                                   "digital_max", "prefilter", "samples_per_record"]}
        signals.append(d)
    header["signals"] = signals

    return {
        "file_bytes": len(blob),
        "sha256": hashlib.sha256(blob).hexdigest(),
        "header": header,
        "sample_indices": FIXED_INDICES + [samples[ELECTRODES[0]]["n_samples"] - 1],
        "samples": samples,
        "timekeeping": {"count": len(rtk), "first_onset_s": rtk[0], "last_onset_s": rtk[-1]},
        "annotations": [{"onset_s": o, "duration_s": d, "text": t} for (o, d, t) in pann],
    }


def main():
    args = common.eeg_parser(__doc__, "eegmmidb_s001.json").parse_args()

    sums = {os.path.basename(p): hsh
            for p, hsh in common.read_sha256sums(args.data_dir).items()}

    files = {}
    for fn in FILES:
        path = os.path.join(args.data_dir, SUBJECT_DIR, fn)
        files[fn] = process(path, fn)
        if fn in sums:
            assert files[fn]["sha256"] == sums[fn], fn
        print(f"{fn}: ok ({len(files[fn]['annotations'])} annotations)", file=sys.stderr)

    out = {
        "schema_version": SCHEMA_VERSION,
        "generator": "tools/reference/make_edf_golden.py",
        "dataset": "PhysioNet EEG Motor Movement/Imagery Dataset v1.0.0 (doi:10.13026/C28G6P), ODC-By 1.0",
        "readers": {"recorded": f"pyedflib {pyedflib.__version__}",
                    "cross_checks": [f"mne {mne.__version__}", f"numpy {np.__version__} raw int16/TAL parse"]},
        "notes": ("Per file: header fields are the raw ASCII fields with trailing spaces stripped "
                  "(numbers parsed); header.signals lists all n_signals signals in file order, incl. "
                  "'EDF Annotations' (EEG signal headers from pyedflib, annotation signal header from "
                  "the raw parse; EEG headers raw == pyedflib == mne, annotation signal samples_per_record "
                  "raw == mne). samples[label].values[k] is the physical "
                  "value (uV) of 0-based sample sample_indices[k] of the channel concatenated over all "
                  "records (last index = n_samples-1; the final 0.5 s of each file is zero padding, "
                  "last_nonzero gives the last non-zero sample); sum/sum_sq are exact (math.fsum) float64 sums "
                  "over the whole channel. annotations: EDF+ TAL entries in file order, excluding each "
                  "record's timekeeping TAL (empty text); onset_s relative to file start, duration_s "
                  "null if absent."),
        "electrodes": ELECTRODES,
        "files": files,
    }
    size = common.write_json_utf8(args.out, out)
    print(f"wrote {args.out} ({size} bytes)", file=sys.stderr)


if __name__ == "__main__":
    main()
