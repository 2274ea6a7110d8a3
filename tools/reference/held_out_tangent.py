#!/usr/bin/env python3
"""pyRiemann's tangent-space features on held-out runs: the reference of the `tangent` and
`tangent-adaptive` methods of `stack bmi eval --held-out`.

The same windows and labels as held_out_runs.py (2 s windows every STEP inside each T0/T1/T2
annotation, the 13 electrodes of the seed). Each recording is band-passed causally as a whole
by scipy.signal.firwin(81, [8, 30], pass_zero=False, fs=160) and scipy.signal.lfilter (zero
initial state); each window's covariance is pyriemann.geometry.covariance.covariances(...,
estimator="scm"), mapped by pyriemann.geometry.tangentspace.tangent_space(C, I,
metric="riemann") = upper(log C). Methods, for every run held out and trained on the others:

  tangent           StandardScaler on the training runs, SVC(kernel='rbf', C=1, gamma='scale')
  tangent-adaptive  each run first standardised causally by its running mean and variance
                    (time constant 30 s, started from the training windows' pooled statistics,
                    updated with every window in time order, no labels), then as `tangent`
  riemann           each covariance C re-centred at its run's running Riemannian mean M,
                    tangent_space(M^-1/2 C M^-1/2, I, metric="riemann") (pyriemann.geometry.base
                    sqrtm / invsqrtm / powm), then as `tangent`
  riemann-adaptive  as `riemann`, then standardised per run as `tangent-adaptive`

Per task ("per_task"), each method's features (standardised per run as above for the adaptive
ones) also feed held_out_runs.py's SVC trained for left/right or rest/task alone.

The running Riemannian mean, from its definition (docs/studies/eeg.md): it follows every
window of the run on the decision period's grid (100 ms: starts 0, 16, 32, ... samples at
160 Hz, one per online decision, labelled or not, whatever --step-ms); grid window k (dt
seconds after the previous one) moves it along the geodesic, M <- M^1/2 (M^-1/2 C M^-1/2)^a
M^1/2 with a = max(min(dt / 30 s, 1), 1 / (k + 1)) (the first window: M = C); a labelled window
is re-centred at the mean of the grid windows that start before it.

The running statistics are written out here from their definition (docs/studies/eeg.md):
for a window dt seconds after the previous one of its run, a = min(dt / tau, 1),
d = x - m, m += a d, v = max((1 - a)(v + a d^2), 1e-12), z = (x - m) / sqrt(v).
Nothing is read from the Rust code. Versions pinned in tools/reference/requirements.txt.

Usage:
  python3 tools/reference/held_out_tangent.py [EDF ...] [--step-ms 100] [--json FILE]

tests/golden/tangent_s001.json (read by processes/classifier/tests/reference/tangent_reference.rs) is
  python3 tools/reference/held_out_tangent.py data/eegmmidb/S001/S001R04.edf \\
      data/eegmmidb/S001/S001R08.edf --step-ms 400 --json tests/golden/tangent_s001.json
and tests/golden/tangent_fists_feet.json (the imagined fists/feet runs, read by the held-out
test only) is
  python3 tools/reference/held_out_tangent.py data/eegmmidb/S001/S001R06.edf \\
      data/eegmmidb/S001/S001R10.edf data/eegmmidb/S001/S001R14.edf --step-ms 400 \\
      --json tests/golden/tangent_fists_feet.json
"""

import argparse
import json
import os
import sys

import numpy as np
import pyriemann
import scipy
import scipy.signal
import sklearn
from pyriemann.geometry.covariance import covariances
from pyriemann.geometry.base import invsqrtm, powm, sqrtm
from pyriemann.geometry.tangentspace import tangent_space
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from held_out_runs import DEFAULT_RUNS, per_task_score, score  # noqa: E402
from make_bmi_reference import FS, LABEL_OF, WIN, read_run, round_checked  # noqa: E402

TAPS = 81
BAND = [8.0, 30.0]
TAU_S = 30.0
H = scipy.signal.firwin(TAPS, BAND, pass_zero=False, fs=FS)


PERIOD = round_checked(0.1 * FS)


def recentred(filtered, C, starts):
    """The riemann features of the windows (covariances C, ascending starts) of one run."""
    M, seen, last, grid = None, 0, 0, 0
    out = []
    n = filtered.shape[1]
    for c, s in zip(C, starts):
        while grid < s and grid + WIN <= n:
            g = covariances(filtered[None, :, grid:grid + WIN], estimator="scm")[0]
            if M is None:
                M = g
            else:
                a = max(min(max(grid - last, 0) / FS / TAU_S, 1.0), 1.0 / (seen + 1))
                r, ir = sqrtm(M), invsqrtm(M)
                M = r @ powm(ir @ g @ ir, a) @ r
            seen, last = seen + 1, grid
            grid += PERIOD
        if M is None:
            out.append(np.zeros(c.shape[0] * (c.shape[0] + 1) // 2))
        else:
            ir = invsqrtm(M)
            out.append(tangent_space((ir @ c @ ir)[None], np.eye(c.shape[0]), metric="riemann")[0])
    return np.asarray(out)


def tangent_windows(path, step):
    data, _, ann = read_run(path)
    filtered = scipy.signal.lfilter(H, 1.0, data, axis=1)
    segs, y, starts = [], [], []
    for onset, dur, text in ann:
        s0, s_end = round_checked(onset * FS), round_checked((onset + dur) * FS)
        while s0 + WIN <= s_end and s0 + WIN <= data.shape[1]:
            segs.append(filtered[:, s0:s0 + WIN])
            y.append(LABEL_OF[text])
            starts.append(s0)
            s0 += step
    C = covariances(np.asarray(segs), estimator="scm")
    T = tangent_space(C, np.eye(C.shape[-1]), metric="riemann")
    R = recentred(filtered, C, starts)
    return T, np.asarray(y, dtype=np.int64), np.asarray(starts), R


def running_standardised(X, starts, m0, v0):
    m, v = m0.copy(), v0.copy()
    out = np.empty_like(X)
    last = starts[0]
    for i in range(len(X)):
        a = min(max((starts[i] - last) / FS, 0.0) / TAU_S, 1.0)
        d = X[i] - m
        m = m + a * d
        v = np.maximum((1.0 - a) * (v + a * d * d), 1e-12)
        out[i] = (X[i] - m) / np.sqrt(v)
        last = starts[i]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("edf", nargs="*", default=DEFAULT_RUNS)
    ap.add_argument("--step-ms", type=int, default=100)
    ap.add_argument("--json", help="also write the splits (and a few windows' features) here")
    args = ap.parse_args()
    step = round_checked(args.step_ms * FS / 1000)
    runs = [tangent_windows(p, step) for p in args.edf]
    stem = [os.path.splitext(os.path.basename(p))[0] for p in args.edf]
    splits = []
    print("| held-out run | method | 3-class acc / bal | left/right acc / bal | rest/task acc / bal "
          "| left/right trained alone | rest/task trained alone |")
    print("|---|---|---|---|---|---|---|")
    for k in range(len(args.edf)):
        tr = [r for i, r in enumerate(runs) if i != k]
        ytr = np.concatenate([r[1] for r in tr])
        _, yte, ste, _ = runs[k]
        for method in ("tangent", "tangent-adaptive", "riemann", "riemann-adaptive"):
            f = 3 if method.startswith("riemann") else 0
            Xtr = np.concatenate([r[f] for r in tr])
            Xte = runs[k][f]
            if not method.endswith("adaptive"):
                a, b = Xtr, Xte
            else:
                m0, v0 = Xtr.mean(axis=0), np.maximum(Xtr.var(axis=0), 1e-12)
                a = np.concatenate([running_standardised(r[f], r[2], m0, v0) for r in tr])
                b = running_standardised(Xte, ste, m0, v0)
            sc = StandardScaler().fit(a)
            clf = SVC(kernel="rbf", C=1.0, gamma="scale").fit(sc.transform(a), ytr)
            pred = clf.predict(sc.transform(b))
            reports = [score(t, yte, pred) for t in ("three_class", "left_right", "rest_task")]
            per_task = [per_task_score(t, a, ytr, b, yte) for t in ("left_right", "rest_task")]
            splits.append({"method": method, "test": stem[k],
                           "train": [s for i, s in enumerate(stem) if i != k],
                           "n_train": int(len(ytr)), "reports": reports, "per_task": per_task})
            cells = " | ".join(f"{r['accuracy']:.3f} / {r['balanced_accuracy']:.3f}"
                               for r in reports + per_task)
            print(f"| {stem[k]} | pyRiemann + scikit-learn {method} | {cells} |", flush=True)
    if args.json:
        # A few windows of the first run: start sample and tangent vector.
        T, y, starts, R = runs[0]
        pick = sorted({0, 1, len(T) // 3, len(T) // 2, len(T) - 1})
        with open(args.json, "w") as fh:
            json.dump({"pyriemann": pyriemann.__version__, "scipy": scipy.__version__,
                       "sklearn": sklearn.__version__, "numpy": np.__version__,
                       "step": int(step), "taps": H.tolist(), "band_hz": BAND,
                       "windows": {"run": stem[0],
                                   "starts": [int(starts[i]) for i in pick],
                                   "labels": [int(y[i]) for i in pick],
                                   "features": [T[i].tolist() for i in pick],
                                   "riemann_features": [R[i].tolist() for i in pick]},
                       "splits": splits}, fh, indent=1)
            fh.write("\n")


if __name__ == "__main__":
    main()
