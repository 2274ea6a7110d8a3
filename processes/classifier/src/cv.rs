//! Cross-validated evaluation of the classifier (seed 000 §2.1) with trial-grouped folds: every
//! window of a trial is in the same fold, so no test window shares a trial with training windows.
//! Reports accuracy, balanced accuracy, confusion and chance level per task.

use crate::features::Standardizer;
use crate::svm::{Svc, SvmError, gamma_scale};

/// The three tasks of the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Rest / left / right.
    ThreeClass,
    /// Left vs right (task windows only).
    LeftRight,
    /// Rest vs task (left or right).
    RestTask,
}

impl Task {
    /// The label of a window for this task, or None if the window is not part of it.
    pub fn relabel(&self, label: i8) -> Option<i8> {
        match self {
            Task::ThreeClass => Some(label),
            Task::LeftRight => (label != 0).then_some(label),
            Task::RestTask => Some((label != 0) as i8),
        }
    }
}

/// The outcome of one cross-validation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Report {
    /// Task.
    pub task: Task,
    /// Windows evaluated.
    pub n_windows: usize,
    /// Classes, ascending.
    pub classes: Vec<i8>,
    /// Windows per class.
    pub counts: Vec<usize>,
    /// Pooled accuracy.
    pub accuracy: f64,
    /// Pooled balanced accuracy (mean recall over classes).
    pub balanced_accuracy: f64,
    /// Majority-class share (the accuracy of always guessing it).
    pub chance: f64,
    /// confusion[true][predicted], pooled, in class order.
    pub confusion: Vec<Vec<usize>>,
    /// Accuracy per fold.
    pub fold_accuracy: Vec<f64>,
}

/// Cross-validates an RBF SVC (C, gamma = 'scale' on the standardised training fold) on `x` with
/// labels `y`; `fold[i]` is the fold of window i (trial-grouped by the caller).
pub fn cross_validate(
    task: Task,
    x: &[Vec<f64>],
    y: &[i8],
    fold: &[usize],
    c: f64,
) -> Result<Report, SvmError> {
    cross_validate_adapted(task, x, y, fold, c, None)
}

/// Where the windows of a per-run adaptive standardisation come from.
#[derive(Debug, Clone, Copy)]
pub struct AdaptContext<'a> {
    /// Run of each window.
    pub run: &'a [usize],
    /// First sample of each window.
    pub start: &'a [usize],
    /// Sampling rate, Hz.
    pub fs: f64,
    /// Time constant, s.
    pub tau_s: f64,
}

impl<'a> AdaptContext<'a> {
    /// The context of `adaptation` over windows of runs `run` starting at `start` (`None` for
    /// the global standardisation).
    pub fn of(
        adaptation: crate::adapt::Adaptation,
        run: &'a [usize],
        start: &'a [usize],
        fs: f64,
    ) -> Option<Self> {
        match adaptation {
            crate::adapt::Adaptation::Global => None,
            crate::adapt::Adaptation::PerRun { tau_s } => Some(AdaptContext {
                run,
                start,
                fs,
                tau_s,
            }),
        }
    }
}

/// [`cross_validate`], with each run standardised by its running statistics
/// ([`crate::adapt`]) started from the training fold's pooled statistics, when `adapt` is given.
pub fn cross_validate_adapted(
    task: Task,
    x: &[Vec<f64>],
    y: &[i8],
    fold: &[usize],
    c: f64,
    adapt: Option<AdaptContext>,
) -> Result<Report, SvmError> {
    let nf = fold.iter().copied().max().map(|m| m + 1).unwrap_or(0);
    evaluate_folds(task, x, y, fold, 0..nf, c, adapt)
}

/// One model trained for `task` alone (the task's windows, relabelled: left/right on the
/// task windows only, rest/task as 0 against not 0) on every window whose fold is not
/// `held_out`, scored on those whose fold is: a held-out run when the folds are the runs. The
/// same fit as one fold of [`cross_validate_adapted`].
pub fn held_out_task(
    task: Task,
    x: &[Vec<f64>],
    y: &[i8],
    fold: &[usize],
    held_out: usize,
    c: f64,
    adapt: Option<AdaptContext>,
) -> Result<Report, SvmError> {
    evaluate_folds(task, x, y, fold, held_out..held_out + 1, c, adapt)
}

/// Trains on the other folds and tests on each fold of `tested`, pooling the confusion.
fn evaluate_folds(
    task: Task,
    x: &[Vec<f64>],
    y: &[i8],
    fold: &[usize],
    tested: std::ops::Range<usize>,
    c: f64,
    adapt: Option<AdaptContext>,
) -> Result<Report, SvmError> {
    let keep: Vec<usize> = (0..x.len())
        .filter(|&i| task.relabel(y[i]).is_some())
        .collect();
    let yy: Vec<i8> = keep.iter().filter_map(|&i| task.relabel(y[i])).collect();
    let mut classes = yy.clone();
    classes.sort_unstable();
    classes.dedup();
    let mut confusion = vec![vec![0usize; classes.len()]; classes.len()];
    let mut fold_accuracy = Vec::new();
    for f in tested {
        let train: Vec<usize> = (0..keep.len()).filter(|&k| fold[keep[k]] != f).collect();
        let test: Vec<usize> = (0..keep.len()).filter(|&k| fold[keep[k]] == f).collect();
        if test.is_empty() {
            continue;
        }
        // The adaptive statistics run over every window of a run (labels unused), started from
        // the training fold's windows.
        let adapted = adapt.map(|a| {
            let tr: Vec<&[f64]> = (0..x.len())
                .filter(|&i| fold[i] != f)
                .map(|i| x[i].as_slice())
                .collect();
            let init = crate::adapt::RunningStats::pooled(&tr);
            crate::adapt::normalise_runs(x, a.run, a.start, a.fs, &init, a.tau_s)
        });
        let x = adapted.as_deref().unwrap_or(x);
        let raw: Vec<Vec<f64>> = train.iter().map(|&k| x[keep[k]].clone()).collect();
        let scaler = Standardizer::fit(&raw);
        let xt: Vec<Vec<f64>> = raw.iter().map(|r| scaler.apply(r)).collect();
        let yt: Vec<i8> = train.iter().map(|&k| yy[k]).collect();
        let svc = Svc::train(&xt, &yt, c, gamma_scale(&xt))?;
        let mut right = 0;
        for &k in &test {
            let p = svc.predict(&scaler.apply(&x[keep[k]]));
            let (ti, pi) = (
                classes.iter().position(|&c| c == yy[k]),
                classes.iter().position(|&c| c == p),
            );
            if let (Some(ti), Some(pi)) = (ti, pi) {
                confusion[ti][pi] += 1;
            }
            right += (p == yy[k]) as usize;
        }
        fold_accuracy.push(right as f64 / test.len() as f64);
    }
    let counts: Vec<usize> = confusion.iter().map(|r| r.iter().sum()).collect();
    let n: usize = counts.iter().sum();
    let correct: usize = (0..classes.len()).map(|i| confusion[i][i]).sum();
    let recalls: Vec<f64> = (0..classes.len())
        .filter(|&i| counts[i] > 0)
        .map(|i| confusion[i][i] as f64 / counts[i] as f64)
        .collect();
    Ok(Report {
        task,
        n_windows: n,
        classes,
        chance: counts.iter().copied().max().unwrap_or(0) as f64 / n.max(1) as f64,
        counts,
        accuracy: correct as f64 / n.max(1) as f64,
        balanced_accuracy: recalls.iter().sum::<f64>() / recalls.len().max(1) as f64,
        confusion,
        fold_accuracy,
    })
}

/// Scores predictions `pred` (3-class) against `truth` for `task`: left/right uses the task
/// windows only (a rest prediction there is an error), rest/task compares class 0 against not.
pub fn score(task: Task, truth: &[i8], pred: &[i8]) -> Report {
    let pairs: Vec<(i8, i8)> = truth
        .iter()
        .zip(pred)
        .filter_map(|(&t, &p)| match task {
            Task::ThreeClass => Some((t, p)),
            Task::LeftRight => (t != 0).then_some((t, p)),
            Task::RestTask => Some(((t != 0) as i8, (p != 0) as i8)),
        })
        .collect();
    let mut classes: Vec<i8> = pairs.iter().map(|p| p.0).collect();
    classes.sort_unstable();
    classes.dedup();
    let mut confusion = vec![vec![0usize; classes.len()]; classes.len()];
    let mut right = 0;
    for (t, p) in &pairs {
        right += (t == p) as usize;
        if let (Some(ti), Some(pi)) = (
            classes.iter().position(|c| c == t),
            classes.iter().position(|c| c == p),
        ) {
            confusion[ti][pi] += 1;
        }
    }
    let counts: Vec<usize> = classes
        .iter()
        .map(|c| pairs.iter().filter(|p| p.0 == *c).count())
        .collect();
    let recalls: Vec<f64> = (0..classes.len())
        .filter(|&i| counts[i] > 0)
        .map(|i| confusion[i][i] as f64 / counts[i] as f64)
        .collect();
    let n = pairs.len().max(1);
    Report {
        task,
        n_windows: pairs.len(),
        chance: counts.iter().copied().max().unwrap_or(0) as f64 / n as f64,
        classes,
        counts,
        accuracy: right as f64 / n as f64,
        balanced_accuracy: recalls.iter().sum::<f64>() / recalls.len().max(1) as f64,
        confusion,
        fold_accuracy: vec![],
    }
}
