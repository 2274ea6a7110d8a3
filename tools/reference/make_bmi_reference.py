#!/usr/bin/env python3
"""Reference run of the BMI classifier protocol on PhysioNet EEGMMIDB S001 (runs 4, 8).

Output (relative to the repository root):
  tests/golden/bmi_reference.json

Protocol (the Rust side reimplements it exactly):
  * trials: every EDF+ annotation (onset_s, duration_s, T0/T1/T2) of run 4, then
    run 8, in file order; trial id 0..n-1 globally; label T0 -> 0 (rest),
    T1 -> 1 (left fist imagery), T2 -> -1 (right fist imagery).
  * windows: 320 samples (2 s at 160 Hz), start s0 = round(onset_s*160) + 16k,
    k = 0, 1, ... while s0 + 320 <= round((onset_s + duration_s)*160) and
    s0 + 320 <= signal length.
  * features: for each of the 13 electrodes (fixed order) scipy.signal.welch
    (fs=160, hann, nperseg=80, noverlap=40, detrend='constant', density), then
    log10(Pxx[2 + b]) for b = 0..11 (4, 6, ..., 26 Hz); 156 features,
    index = 12*channel + b.
  * CV: GroupKFold(n_splits=5), groups = trial id; per fold StandardScaler fit on
    the training windows, SVC(kernel='rbf', C=1.0, gamma='scale').
  * tasks: three_class (all windows, labels -1/0/1), left_right (windows with
    label +-1), rest_task (all windows, 0 vs 1 for label != 0).

Everything is computed with numpy/scipy/pyedflib/scikit-learn; nothing is read
from the Rust code.  The EDF files are only read, never copied.  Deterministic
(byte-identical on rerun with the pinned versions) and self-checking
(AssertionError on any failed check).

Usage:
  python3 tools/reference/make_bmi_reference.py [DATA_DIR] [--out FILE]
DATA_DIR defaults to data/eegmmidb of the repository.
"""

import hashlib
import json
import os
import sys

import numpy as np
import pyedflib
import scipy
import scipy.signal
import sklearn
from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix
from sklearn.model_selection import GroupKFold
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402  (paths, SHA256SUMS, JSON writer)

SCHEMA_VERSION = 1

REPO_ROOT = common.REPO_ROOT   # also imported by held_out_runs.py

RUNS = [(4, "S001/S001R04.edf"), (8, "S001/S001R08.edf")]
ELECTRODES = ["Fz..", "Fcz.", "Fc1.", "Fc2.", "Cz..", "C1..", "C2..", "C3..",
              "C4..", "Cpz.", "Cp1.", "Cp2.", "Pz.."]
FS = 160
WIN = 320
STEP = 16
NPERSEG = 80
NOVERLAP = 40
N_BANDS = 12
BIN0 = 2                      # Pxx index of 4 Hz (2 Hz bins)
LABEL_OF = {"T0": 0, "T1": 1, "T2": -1}
N_SPLITS = 5
SVC_PARAMS = dict(kernel="rbf", C=1.0, gamma="scale")
N_DEC_RECORD = 40
FEATURE_ROWS = [0, 1, 2, 100]


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def round_checked(x):
    """Python round(); asserts x is not near a .5 tie (so round-half-even ==
    round-half-away-from-zero and the Rust f64::round gives the same)."""
    frac = x - np.floor(x)
    assert abs(frac - 0.5) > 1e-6, x
    return int(round(x))


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------

def read_run(path):
    f = pyedflib.EdfReader(path)
    try:
        labels = f.getSignalLabels()
        idx = [labels.index(e) for e in ELECTRODES]
        for i in idx:
            assert f.getSampleFrequency(i) == FS, (path, i)
        data = np.stack([np.asarray(f.readSignal(i, digital=False), dtype=np.float64) for i in idx])
        ann = []
        for onset_100ns, dur, text in f.read_annotation():
            dur = dur.decode("ascii") if isinstance(dur, bytes) else dur
            text = text.decode("utf-8") if isinstance(text, bytes) else text
            ann.append((int(onset_100ns) / 1e7, float(dur), text))
        return data, idx, ann
    finally:
        f.close()


# --------------------------------------------------------------------------
# features
# --------------------------------------------------------------------------

def features_scipy(seg):
    """seg: (13, 320) -> (156,)"""
    freqs, pxx = scipy.signal.welch(seg, fs=FS, window="hann", nperseg=NPERSEG, noverlap=NOVERLAP,
                                    detrend="constant", scaling="density", axis=-1)
    assert np.allclose(freqs[BIN0:BIN0 + N_BANDS], 4.0 + 2.0 * np.arange(N_BANDS))
    return np.log10(pxx[:, BIN0:BIN0 + N_BANDS]).reshape(-1)


def features_numpy(seg):
    """Independent plain-numpy Welch (cross-check)."""
    n = np.arange(NPERSEG)
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * n / NPERSEG)       # periodic Hann
    step = NPERSEG - NOVERLAP
    starts = range(0, WIN - NPERSEG + 1, step)
    acc = np.zeros((seg.shape[0], NPERSEG // 2 + 1))
    for s in starts:
        x = seg[:, s:s + NPERSEG]
        x = x - x.mean(axis=1, keepdims=True)
        acc += np.abs(np.fft.rfft(w * x, axis=1)) ** 2
    p = acc / len(starts) / (FS * np.sum(w * w))
    p[:, 1:-1] *= 2.0
    return np.log10(p[:, BIN0:BIN0 + N_BANDS]).reshape(-1)


# --------------------------------------------------------------------------
# SVC helpers
# --------------------------------------------------------------------------

def rbf_decision_ovo(clf, X):
    """Recompute the ovo decision values from support vectors / dual coefs
    (libsvm layout) -- checks our reading of sklearn's conventions."""
    K = np.exp(-clf._gamma * ((X[:, None, :] - clf.support_vectors_[None, :, :]) ** 2).sum(-1))
    nsv = clf.n_support_
    start = np.concatenate([[0], np.cumsum(nsv)])
    ncls = len(clf.classes_)
    out = []
    p = 0
    for i in range(ncls):
        for j in range(i + 1, ncls):
            si = slice(start[i], start[i + 1])
            sj = slice(start[j], start[j + 1])
            # dual_coef_[j-1] holds the (i,j) coefs of class-i SVs, dual_coef_[i] those of class-j SVs
            d = (K[:, si] @ clf.dual_coef_[j - 1, si] + K[:, sj] @ clf.dual_coef_[i, sj]
                 + clf.intercept_[p])
            out.append(d)
            p += 1
    return np.stack(out, axis=1)


def run_task(name, X, y, groups, win_idx, trial_labels_ok, record_fold0=False):
    gkf = GroupKFold(n_splits=N_SPLITS)
    n = len(y)
    pred = np.empty(n, dtype=np.int64)
    fold_of_window = np.full(n, -1, dtype=np.int64)
    folds = []
    fold0 = None
    classes = np.unique(y)
    for fi, (tr, te) in enumerate(gkf.split(X, y, groups)):
        assert len(np.intersect1d(groups[tr], groups[te])) == 0
        fold_of_window[te] = fi
        sc = StandardScaler().fit(X[tr])
        Xtr = sc.transform(X[tr])
        Xte = sc.transform(X[te])
        gamma = 1.0 / (Xtr.shape[1] * Xtr.var())
        clf = SVC(**SVC_PARAMS, decision_function_shape="ovo").fit(Xtr, y[tr])
        assert clf._gamma == gamma, (clf._gamma, gamma)
        assert np.array_equal(clf.classes_, classes)
        p = clf.predict(Xte)
        pred[te] = p
        folds.append({
            "n_train": int(len(tr)), "n_test": int(len(te)),
            "test_trials": sorted(int(g) for g in np.unique(groups[te])),
            "gamma": float(gamma),
            "n_support": [int(v) for v in clf.n_support_],
            "accuracy": float(accuracy_score(y[te], p)),
        })
        # self-check: scaler = plain mean / population std
        assert np.allclose(sc.mean_, X[tr].mean(0), rtol=0, atol=1e-12)
        assert np.allclose(sc.scale_, X[tr].std(0), rtol=1e-12, atol=0)
        # self-check: decision function reproduced from SVs / dual coefs / intercept_
        dec = clf.decision_function(Xte)
        if len(classes) == 2:
            dec = dec[:, None]
        mine = rbf_decision_ovo(clf, Xte)
        # binary case: sklearn's public dual_coef_/intercept_ are already sign-flipped
        # (positive decision -> classes_[1]), so the same formula applies unchanged
        assert np.allclose(dec, mine, rtol=0, atol=1e-9), np.abs(dec - mine).max()
        # self-check: predict == ovo voting on the decision values (ties -> lowest class index)
        if len(classes) > 2:
            votes = np.zeros((len(te), len(classes)), dtype=int)
            pi = 0
            for i in range(len(classes)):
                for j in range(i + 1, len(classes)):
                    votes[:, i] += dec[:, pi] > 0
                    votes[:, j] += dec[:, pi] <= 0
                    pi += 1
            assert np.array_equal(classes[np.argmax(votes, axis=1)], p)
        else:
            assert np.array_equal(np.where(dec[:, 0] > 0, classes[1], classes[0]), p)

        if record_fold0 and fi == 0:
            # accuracy of libsvm's solution: refit with a much tighter tolerance
            tight = SVC(**SVC_PARAMS, decision_function_shape="ovo", tol=1e-10).fit(Xtr, y[tr])
            dec_t = tight.decision_function(Xte)
            fold0 = {
                "train_windows": [int(win_idx[i]) for i in tr],
                "test_windows": [int(win_idx[i]) for i in te],
                "scaler_mean": [float(v) for v in sc.mean_],
                "scaler_scale": [float(v) for v in sc.scale_],
                "gamma": float(gamma),
                "classes": [int(c) for c in clf.classes_],
                "ovo_pairs": [[int(classes[i]), int(classes[j])]
                              for i in range(len(classes)) for j in range(i + 1, len(classes))],
                "intercept": [float(v) for v in clf.intercept_],
                "n_support": [int(v) for v in clf.n_support_],
                "support_train_pos": [int(v) for v in clf.support_],
                "dual_coef": [[float(v) for v in row] for row in clf.dual_coef_],
                "decision_ovo_first40": [[float(v) for v in row] for row in dec[:N_DEC_RECORD]],
                "predictions": [int(v) for v in p],
                "tight_tol_check": {
                    "tol": 1e-10,
                    "max_abs_decision_diff_all_test": float(np.abs(dec_t - dec).max()),
                    "max_abs_intercept_diff": float(np.abs(tight.intercept_ - clf.intercept_).max()),
                    "n_support": [int(v) for v in tight.n_support_],
                    "n_prediction_diffs": int(np.sum(tight.predict(Xte) != p)),
                },
            }
    assert np.all(fold_of_window >= 0)
    # every trial entirely in one fold
    fold_of_trial = {}
    for g, f_ in zip(groups, fold_of_window):
        assert fold_of_trial.setdefault(int(g), int(f_)) == int(f_)
    cm = confusion_matrix(y, pred, labels=classes)
    acc = float(accuracy_score(y, pred))
    assert acc == float(np.trace(cm)) / n
    bacc = float(balanced_accuracy_score(y, pred))
    assert abs(bacc - float(np.mean(np.diag(cm) / cm.sum(1)))) < 1e-12
    counts = [int(np.sum(y == c)) for c in classes]
    res = {
        "n_windows": int(n),
        "classes": [int(c) for c in classes],
        "class_counts": counts,
        "chance_level": max(counts) / n,
        "accuracy": acc,
        "balanced_accuracy": bacc,
        "confusion_matrix": cm.astype(int).tolist(),
        "fold_accuracy": [fd["accuracy"] for fd in folds],
        "windows": [int(v) for v in win_idx],
        "fold_of_window": [int(v) for v in fold_of_window],
        "fold_of_trial": [fold_of_trial.get(t, -1) for t in range(len(trial_labels_ok))],
        "predictions": [int(v) for v in pred],
        "folds": folds,
    }
    for t, ok in enumerate(trial_labels_ok):
        assert (res["fold_of_trial"][t] >= 0) == ok
    print(f"{name}: n={n} acc={acc:.4f} bacc={bacc:.4f} chance={res['chance_level']:.4f} "
          f"folds={[round(a, 4) for a in res['fold_accuracy']]}", file=sys.stderr)
    return res, fold0


def main():
    args = common.eeg_parser(__doc__, "bmi_reference.json").parse_args()

    sums = common.read_sha256sums(args.data_dir)

    trials = []
    win_run, win_trial, win_label, win_start = [], [], [], []
    feats = []
    files = []
    signal_idx = None
    for run, rel in RUNS:
        path = os.path.join(args.data_dir, rel)
        digest = sha256(path)
        if rel in sums:
            assert sums[rel] == digest, rel
        data, idx, ann = read_run(path)
        if signal_idx is None:
            signal_idx = idx
        assert idx == signal_idx
        n_samp = data.shape[1]
        files.append({"run": run, "file": rel, "sha256": digest, "n_samples": int(n_samp)})
        for ai, (onset, dur, text) in enumerate(ann):
            tid = len(trials)
            s_on = round_checked(onset * FS)
            s_end = round_checked((onset + dur) * FS)
            first = len(win_start)
            s0 = s_on
            while s0 + WIN <= s_end and s0 + WIN <= n_samp:
                seg = data[:, s0:s0 + WIN]
                fv = features_scipy(seg)
                assert np.allclose(fv, features_numpy(seg), rtol=0, atol=1e-12)
                feats.append(fv)
                win_run.append(run)
                win_trial.append(tid)
                win_label.append(LABEL_OF[text])
                win_start.append(s0)
                s0 += STEP
            trials.append({"run": run, "annotation_index": ai, "onset_s": onset, "duration_s": dur,
                           "text": text, "label": LABEL_OF[text], "start_sample": s_on,
                           "end_sample": s_end, "first_window": first,
                           "n_windows": len(win_start) - first})
    X = np.asarray(feats)
    y = np.asarray(win_label, dtype=np.int64)
    groups = np.asarray(win_trial, dtype=np.int64)
    assert np.all(np.isfinite(X))
    n_win = len(y)
    print(f"{len(trials)} trials, {n_win} windows, X {X.shape}", file=sys.stderr)

    # cross-check against the independent Welch golden (R04, samples 1600..1919)
    wg_path = os.path.join(args.data_dir, "..", "welch_golden.json")
    welch_check = None
    if os.path.exists(wg_path):
        wg = json.load(open(wg_path))
        assert wg["source"]["file"] == "S001/S001R04.edf"
        s = wg["source"]["start_sample"]
        k = [i for i in range(n_win) if win_run[i] == 4 and win_start[i] == s]
        assert len(k) == 1
        ent = [e for e in wg["welch"] if e["params"]["nperseg"] == NPERSEG][0]
        ref = np.asarray(ent["components_log10"]["4-28"]).reshape(-1)
        d = float(np.abs(X[k[0]] - ref).max())
        assert d < 1e-12, d
        seg_ref = np.asarray(wg["samples_uV"], dtype=np.float64)
        run4 = read_run(os.path.join(args.data_dir, RUNS[0][1]))[0]
        assert np.array_equal(seg_ref, run4[:, s:s + WIN])
        welch_check = {"window": k[0], "max_abs_diff": d}

    all_idx = np.arange(n_win)
    trial_all = [True] * len(trials)
    trial_lr = [t["label"] != 0 for t in trials]

    res_a, fold0 = run_task("three_class", X, y, groups, all_idx, trial_all, record_fold0=True)
    m = y != 0
    res_b, _ = run_task("left_right", X[m], y[m], groups[m], all_idx[m], trial_lr)
    res_c, _ = run_task("rest_task", X, (y != 0).astype(np.int64), groups, all_idx, trial_all)
    # GroupKFold does not look at y: rest_task uses the same folds as three_class
    assert res_a["fold_of_window"] == res_c["fold_of_window"]

    out = {
        "schema_version": SCHEMA_VERSION,
        "generator": "tools/reference/make_bmi_reference.py",
        "dataset": "PhysioNet EEG Motor Movement/Imagery Dataset v1.0.0 (doi:10.13026/C28G6P), ODC-By 1.0",
        "versions": {"python": sys.version.split()[0], "numpy": np.__version__, "scipy": scipy.__version__,
                     "pyedflib": pyedflib.__version__, "scikit-learn": sklearn.__version__},
        "files": files,
        "protocol": {
            "fs": FS, "window_samples": WIN, "step_samples": STEP,
            "window_rule": ("s0 = round(onset_s*fs) + step*k, k = 0,1,...; keep while "
                            "s0 + window_samples <= round((onset_s+duration_s)*fs) and "
                            "s0 + window_samples <= n_samples"),
            "label_map": {"T0": 0, "T1": 1, "T2": -1},
            "electrodes": ELECTRODES,
            "electrode_signal_index": signal_idx,
            "welch": {"window": "hann (periodic)", "nperseg": NPERSEG, "noverlap": NOVERLAP,
                      "detrend": "constant", "scaling": "density", "onesided": True, "average": "mean"},
            "feature": "log10(Pxx[2 + b]), b = 0..11 (4, 6, ..., 26 Hz); feature index = 12*channel + b",
            "n_features": int(X.shape[1]),
            "cv": "sklearn GroupKFold(n_splits=5), groups = trial id, no shuffle",
            "scaler": "StandardScaler fit on the training windows (mean, population std)",
            "svc": {"kernel": "rbf", "C": 1.0, "gamma": "scale = 1/(n_features*var(X_train_scaled))",
                    "tol": 1e-3, "shrinking": True, "decision_function_shape": "ovo"},
        },
        "trials": trials,
        "windows": {
            "n": n_win,
            "run": win_run,
            "trial": win_trial,
            "label": win_label,
            "start_sample": win_start,
        },
        "feature_rows": {str(i): [float(v) for v in X[i]] for i in FEATURE_ROWS},
        "welch_golden_check": welch_check,
        "tasks": {"three_class": res_a, "left_right": res_b, "rest_task": res_c},
        "three_class_fold0": fold0,
        "notes": [
            "window indices are 0-based positions in windows.* (all windows, run 4 then run 8, "
            "trial by trial, k ascending); trial ids are 0-based positions in trials.",
            "tasks.*.windows lists the window indices used by the task, in the order passed to "
            "GroupKFold; fold_of_window is aligned with it; fold_of_trial[t] = -1 if trial t is not used.",
            "rest_task labels: 0 = rest (T0), 1 = task (T1 or T2). confusion_matrix[i][j] = "
            "count(true = classes[i], predicted = classes[j]), pooled over folds.",
            "chance_level = majority class count / n_windows; balanced_accuracy = "
            "sklearn balanced_accuracy_score on the pooled predictions.",
            "three_class_fold0: train_windows/test_windows in GroupKFold order (ascending); scaler "
            "and SVC fitted on X[train_windows]; support_train_pos = positions (into train_windows) "
            "of the support vectors, grouped by class in classes order (n_support each); dual_coef "
            "is sklearn's/libsvm's (n_classes-1) x n_SV layout; intercept = sklearn intercept_ "
            "(= -rho) per ovo pair in ovo_pairs order; decision_ovo_first40[i][p] = decision "
            "value of the i-th test window for pair p, positive votes for ovo_pairs[p][0]; "
            "predict = majority vote, ties to the lowest class in classes order.",
            "decision value for pair (i,j): sum_{s in SV_i} dual_coef[j-1][s] K(s,x) + "
            "sum_{s in SV_j} dual_coef[i][s] K(s,x) + intercept[p], K = exp(-gamma ||s-x||^2) "
            "(verified in the generator against sklearn's decision_function).",
            "libsvm stops at tol=1e-3: tight_tol_check gives the change of the decision values / "
            "intercepts when refitting with tol=1e-10 -- use it as the tolerance for comparing "
            "an independent SVM solver.",
        ],
    }
    size = common.write_json_utf8(args.out, out)
    print(f"wrote {args.out} ({size} bytes)", file=sys.stderr)


if __name__ == "__main__":
    main()
