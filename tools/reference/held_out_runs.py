#!/usr/bin/env python3
"""scikit-learn's plain SVC on held-out runs: the baseline of `stack bmi eval --held-out`.

For every run of the given EDF+ recordings (default: PhysioNet EEGMMIDB S001 runs 3, 4, 7, 8),
train on the other runs and test on it. Windows, features and labels are the protocol of
make_bmi_reference.py (imported from it: 2 s windows every 100 ms inside each annotation,
scipy.signal.welch, log10 of the twelve 2 Hz components 4..26 Hz of the 13 electrodes,
T0 -> 0, T1 -> 1, T2 -> -1); StandardScaler fitted on the training runs, then
SVC(kernel='rbf', C=1, gamma='scale') on all 156 features. Scores as the Rust `cv::score`:
3-class on every window; left/right on the task windows, a rest prediction counted wrong;
rest/task as 0 against not 0. Accuracy and balanced accuracy (mean recall). Per task
("per_task"), also scikit-learn's plain SVC trained for the task alone: StandardScaler and the
same SVC fitted on the task's training windows (left/right: the task windows, T1 against T2;
rest/task: every window, rest against either hand), scored on the held-out run's.

Nothing is read from the Rust code. Deterministic with the pinned versions
(tools/reference/requirements.txt).

Usage:
  python3 tools/reference/held_out_runs.py [EDF ...] [--json FILE]

tests/golden/held_out_runs.json (read by processes/classifier/tests/reference/reference_protocol.rs) is
  python3 tools/reference/held_out_runs.py data/eegmmidb/S001/S001R04.edf \
      data/eegmmidb/S001/S001R08.edf --json tests/golden/held_out_runs.json
and tests/golden/held_out_fists_feet.json (the imagined fists/feet runs, same test) is
  python3 tools/reference/held_out_runs.py data/eegmmidb/S001/S001R06.edf \
      data/eegmmidb/S001/S001R10.edf data/eegmmidb/S001/S001R14.edf \
      --json tests/golden/held_out_fists_feet.json
"""

import argparse
import json
import os
import sys

import numpy as np
import sklearn
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_bmi_reference import (FS, LABEL_OF, REPO_ROOT, STEP, WIN, features_scipy,  # noqa: E402
                                read_run, round_checked)

DEFAULT_RUNS = [os.path.join(REPO_ROOT, "data", "eegmmidb", "S001", f"S001R{r:02d}.edf")
                for r in (3, 4, 7, 8)]


def windows_of(path):
    data, _, ann = read_run(path)
    n = data.shape[1]
    X, y = [], []
    for onset, dur, text in ann:
        s0, s_end = round_checked(onset * FS), round_checked((onset + dur) * FS)
        while s0 + WIN <= s_end and s0 + WIN <= n:
            X.append(features_scipy(data[:, s0:s0 + WIN]))
            y.append(LABEL_OF[text])
            s0 += STEP
    return np.asarray(X), np.asarray(y, dtype=np.int64)


def score(task, t, p):
    if task == "left_right":
        keep = t != 0
        t, p = t[keep], p[keep]
    elif task == "rest_task":
        t, p = (t != 0).astype(int), (p != 0).astype(int)
    classes = np.unique(t)
    recalls = [np.mean(p[t == c] == c) for c in classes]
    return {"task": task, "n_windows": int(len(t)), "accuracy": float(np.mean(t == p)),
            "balanced_accuracy": float(np.mean(recalls)),
            "counts": [int(np.sum(t == c)) for c in classes]}


def relabel(task, y):
    """The windows a task is trained and scored on, and their labels: left/right the task
    windows (T1 1, T2 -1), rest/task every window as 0 against not 0."""
    if task == "left_right":
        keep = y != 0
        return keep, y[keep]
    return np.ones(len(y), dtype=bool), (y != 0).astype(np.int64)


def per_task_score(task, Xtr, ytr, Xte, yte):
    """scikit-learn's plain SVC trained for `task` alone: StandardScaler and
    SVC(kernel='rbf', C=1, gamma='scale') fitted on the task's training windows only."""
    ktr, ltr = relabel(task, ytr)
    kte, lte = relabel(task, yte)
    sc = StandardScaler().fit(Xtr[ktr])
    clf = SVC(kernel="rbf", C=1.0, gamma="scale").fit(sc.transform(Xtr[ktr]), ltr)
    pred = clf.predict(sc.transform(Xte[kte]))
    classes = np.unique(lte)
    return {"task": task, "n_windows": int(len(lte)), "accuracy": float(np.mean(pred == lte)),
            "balanced_accuracy": float(np.mean([np.mean(pred[lte == c] == c) for c in classes])),
            "counts": [int(np.sum(lte == c)) for c in classes]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("edf", nargs="*", default=DEFAULT_RUNS)
    ap.add_argument("--json", help="also write the splits as JSON to this file")
    args = ap.parse_args()
    runs = [windows_of(p) for p in args.edf]
    splits = []
    print("| held-out run | method | 3-class acc / bal | left/right acc / bal | rest/task acc / bal "
          "| left/right trained alone | rest/task trained alone |")
    print("|---|---|---|---|---|---|---|")
    for k, path in enumerate(args.edf):
        Xtr = np.concatenate([r[0] for i, r in enumerate(runs) if i != k])
        ytr = np.concatenate([r[1] for i, r in enumerate(runs) if i != k])
        Xte, yte = runs[k]
        sc = StandardScaler().fit(Xtr)
        clf = SVC(kernel="rbf", C=1.0, gamma="scale").fit(sc.transform(Xtr), ytr)
        pred = clf.predict(sc.transform(Xte))
        reports = [score(t, yte, pred) for t in ("three_class", "left_right", "rest_task")]
        per_task = [per_task_score(t, Xtr, ytr, Xte, yte) for t in ("left_right", "rest_task")]
        name = os.path.splitext(os.path.basename(path))[0]
        splits.append({"test": name,
                       "train": [os.path.splitext(os.path.basename(p))[0]
                                 for i, p in enumerate(args.edf) if i != k],
                       "n_train": int(len(ytr)), "reports": reports, "per_task": per_task})
        cells = " | ".join(f"{r['accuracy']:.3f} / {r['balanced_accuracy']:.3f}"
                           for r in reports + per_task)
        print(f"| {name} | scikit-learn SVC (C = 1, 156 features) | {cells} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"sklearn": sklearn.__version__, "numpy": np.__version__,
                       "svc": {"kernel": "rbf", "C": 1.0, "gamma": "scale"},
                       "splits": splits}, fh, indent=1)
            fh.write("\n")


if __name__ == "__main__":
    main()
