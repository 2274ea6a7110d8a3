"""Pieces shared by the reference-vector scripts in this directory.

Nothing here computes a golden value on its own: paths, the JSON writer, the
SHA256SUMS reader and the wheelchair model / ZOH used by several scripts.
Imported as `import common` (the scripts' own directory is on sys.path).
"""

import argparse
import json
import os

import numpy as np
import scipy.signal

HERE = os.path.dirname(os.path.abspath(__file__))
REPO_ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
GOLDEN_DIR = os.path.join(REPO_ROOT, "tests", "golden")


def tolist(A):
    return np.asarray(A, dtype=float).tolist()


def out_dir_parser(doc, default_out=GOLDEN_DIR):
    """argparse parser with the scripts' common `--out DIR` option."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default=default_out)
    return ap


def write_json(path, obj, max_bytes=None):
    """Write obj as the golden files are written (indent 1, no NaN, final
    newline); check the size against max_bytes; return the size."""
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)
        f.write("\n")
    size = os.path.getsize(path)
    if max_bytes is not None:
        assert size < max_bytes, (path, size)
    return size


def read_sha256sums(data_dir):
    """{path as listed: sha256} from data_dir/SHA256SUMS ({} if absent)."""
    sums = {}
    sp = os.path.join(data_dir, "SHA256SUMS")
    if os.path.exists(sp):
        for line in open(sp):
            if line.strip():
                hsh, p = line.split()
                sums[p] = hsh
    return sums


def wheelchair_coeffs(M, Iw, Iv, r, l, c):
    """a1, a2, b1, b2 exactly as in the paper's formulas."""
    d1 = M * r**2 + 2.0 * Iw
    d2 = Iv * r**2 + 2.0 * Iw * l**2
    a1 = -2.0 * c / d1
    a2 = -2.0 * c * l**2 / d2
    b1 = r / d1
    b2 = r * l / d2
    return a1, a2, b1, b2


def wheelchair_continuous(M, Iw, Iv, r, l, c):
    a1, a2, b1, b2 = wheelchair_coeffs(M, Iw, Iv, r, l, c)
    Ac = np.array([[a1, 0.0], [0.0, a2]])
    Bc = np.array([[b1, b1], [b2, -b2]])
    return (a1, a2, b1, b2), Ac, Bc


def zoh(Ac, Bc, dt):
    """ZOH discretisation via scipy.signal.cont2discrete (the recorded value)."""
    n, m = Bc.shape
    Ad, Bd, _, _, _ = scipy.signal.cont2discrete(
        (Ac, Bc, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    return np.asarray(Ad, dtype=float), np.asarray(Bd, dtype=float)


def eeg_parser(doc, out_name):
    """argparse parser of the EEGMMIDB scripts: positional data_dir (default
    data/eegmmidb) and `--out FILE` (default tests/golden/out_name)."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("data_dir", nargs="?",
                    default=os.path.join(REPO_ROOT, "data", "eegmmidb"))
    ap.add_argument("--out", default=os.path.join(GOLDEN_DIR, out_name))
    return ap


def write_json_utf8(path, obj):
    """Write obj as UTF-8 JSON (indent 1, non-ASCII kept, no NaN, final
    newline), creating the folder; return the length of the text."""
    text = json.dumps(obj, indent=1, ensure_ascii=False, allow_nan=False) + "\n"
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return len(text)


def generator_info(script, *packages):
    """The JSON "generator" entry: script, Python, numpy and scipy versions,
    then each further package's __version__ ("unknown" if it has none)."""
    import importlib
    import sys
    info = {"script": script, "python": sys.version.split()[0],
            "numpy": np.__version__, "scipy": scipy.__version__}
    for name in packages:
        info[name] = getattr(importlib.import_module(name), "__version__", "unknown")
    return info
