//! Training: C by trial-grouped cross-validation, backward stepwise electrode selection
//! (seed 000 §2.1) inside nested cross-validation, and the fit of the final model.

use super::*;
use crate::svm::SvmError;

/// The windows a training step sees: features, labels, trials, runs and window starts.
pub(crate) struct Part {
    x: Vec<Vec<f64>>,
    y: Vec<i8>,
    trial: Vec<usize>,
    run: Vec<usize>,
    start: Vec<usize>,
    fs: f64,
    adaptation: Adaptation,
    grouping: Option<Grouping>,
}

impl Part {
    fn of(d: &Dataset, idx: &[usize], o: &TrainOptions) -> Self {
        let (fs, adaptation, grouping) = (o.spec.fs, o.adaptation, o.grouping);
        Part {
            grouping,
            x: idx.iter().map(|&i| d.x[i].clone()).collect(),
            y: idx.iter().map(|&i| d.y[i]).collect(),
            trial: idx.iter().map(|&i| d.trial[i]).collect(),
            run: idx.iter().map(|&i| d.run[i]).collect(),
            start: idx.iter().map(|&i| d.start[i]).collect(),
            fs,
            adaptation,
        }
    }

    /// The CV folds: as forced by the options, else by run when there are two runs or more.
    fn folds(&self, k: usize) -> (Vec<usize>, Grouping) {
        match self.grouping {
            Some(Grouping::Trials) => (grouped_folds(&self.trial, k), Grouping::Trials),
            _ => folds_of(&self.run, &self.trial, k),
        }
    }

    fn adapt(&self) -> Option<crate::cv::AdaptContext<'_>> {
        crate::cv::AdaptContext::of(self.adaptation, &self.run, &self.start, self.fs)
    }

    fn cv(
        &self,
        task: Task,
        cols: Option<&[usize]>,
        fold: &[usize],
        c: f64,
    ) -> Result<Report, SvmError> {
        match cols {
            Some(cols) => cross_validate_adapted(
                task,
                &columns(&self.x, cols),
                &self.y,
                fold,
                c,
                self.adapt(),
            ),
            None => cross_validate_adapted(task, &self.x, &self.y, fold, c, self.adapt()),
        }
    }
}

/// Backward stepwise selection over electrodes (groups of `per` features): starting from all,
/// repeatedly drop the electrode whose removal scores best, while the score does not drop (seed
/// 000 §2.1). The score is the 3-class CV accuracy over `folds` (leave-one-run-out with two runs
/// or more, else 3 trial-grouped folds). Returns the kept electrodes and their score.
pub(crate) fn backward_selection(
    p: &Part,
    per: usize,
    c: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<(Vec<usize>, f64), SvmError> {
    let groups = p.x.first().map(|r| r.len() / per).unwrap_or(0);
    let (folds, _) = p.folds(3);
    let score = |keep: &[usize]| -> Result<f64, SvmError> {
        Ok(
            p.cv(Task::ThreeClass, Some(&features_of(keep, per)), &folds, c)?
                .accuracy,
        )
    };
    let mut keep: Vec<usize> = (0..groups).collect();
    let mut best = score(&keep)?;
    while keep.len() > 1 {
        let mut candidate: Option<(usize, f64)> = None;
        for (i, _) in keep.iter().enumerate() {
            let trial_keep: Vec<usize> = keep
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, g)| *g)
                .collect();
            let s = score(&trial_keep)?;
            if candidate.is_none_or(|(_, cs)| s > cs) {
                candidate = Some((i, s));
            }
        }
        match candidate {
            Some((i, s)) if s >= best => {
                progress(&format!(
                    "  drop {} (score {:.4} -> {:.4})",
                    ELECTRODES.get(keep[i]).unwrap_or(&"?"),
                    best,
                    s
                ));
                keep.remove(i);
                best = s;
            }
            _ => break,
        }
    }
    Ok((keep, best))
}

/// The training report.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    /// Windows per class (0, 1, -1 sorted ascending: -1, 0, 1).
    pub class_counts: Vec<(i8, usize)>,
    /// How the CV folds were formed.
    pub grouping: Grouping,
    /// Chosen C.
    pub c: f64,
    /// CV on all features with the chosen C, per task.
    pub cv_all_features: Vec<Report>,
    /// Nested CV of the whole selection procedure (3-class accuracy per outer fold, pooled);
    /// None when not run.
    pub nested_cv_accuracy: Option<f64>,
    /// Electrodes kept by the final selection.
    pub selected_electrodes: Vec<String>,
}

/// What a training does.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// How features are computed.
    pub spec: FeatureSpec,
    /// Candidates for C (chosen by CV); one value: no search.
    pub c_grid: Vec<f64>,
    /// Backward electrode selection (seed 000 §2.1); false keeps all 13.
    pub select: bool,
    /// Nested CV of the selection (costs one selection per outer fold).
    pub nested: bool,
    /// Feature standardisation.
    pub adaptation: Adaptation,
    /// CV folds; None: by run with two training runs or more, else by trial.
    pub grouping: Option<Grouping>,
}

impl Default for TrainOptions {
    /// The shipped training: C in {0.5, 1, 2, 4}, selection with nested CV, global scaler.
    fn default() -> Self {
        Self {
            spec: FeatureSpec::default(),
            c_grid: vec![0.5, 1.0, 2.0, 4.0],
            select: true,
            nested: true,
            adaptation: Adaptation::Global,
            grouping: None,
        }
    }
}

/// Trains a model on `files` with the default features and C grid, reporting progress.
pub fn train(
    files: &[&Path],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), TrainError> {
    train_opts(files, &TrainOptions::default(), progress)
}

/// Trains with an explicit feature specification and grid of C (selection, nested CV, global
/// scaler).
pub fn train_with(
    files: &[&Path],
    spec: FeatureSpec,
    c_grid: &[f64],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), TrainError> {
    let o = TrainOptions {
        spec,
        c_grid: c_grid.to_vec(),
        ..TrainOptions::default()
    };
    train_opts(files, &o, progress)
}

/// Trains on `files` as `o` says.
pub fn train_opts(
    files: &[&Path],
    o: &TrainOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), TrainError> {
    progress(&format!(
        "reading {} file(s) and computing features",
        files.len()
    ));
    let d = load(files, &o.spec)?;
    train_on(&d, o, files, progress)
}

/// 3-class predictions of `m` on every window of `d`, each run standardised in window order.
pub fn predict(m: &Model, d: &Dataset) -> Vec<i8> {
    let all: Vec<usize> = (0..d.x.len()).collect();
    predict_runs(m, d, &all)
}

/// Left/right and rest/task on the run `test` of `d`, each by an SVM trained for that task
/// alone on the other runs of `d` (left/right on the task windows only, rest/task as rest
/// against either hand), with the features, C and standardisation of `m`; the baseline the
/// 3-class decision's per-task scores are measured against (docs/studies/eeg.md).
pub fn held_out_tasks(
    d: &Dataset,
    m: &Model,
    c: f64,
    test: usize,
) -> Result<Vec<Report>, TrainError> {
    if !d.run.contains(&test) || d.run.iter().all(|&r| r == test) {
        return Err(TrainError::HeldOutRun { run: test });
    }
    let x = columns(&d.x, &m.selected);
    let fold: Vec<usize> = d.run.iter().map(|&r| (r != test) as usize).collect();
    let adapt = crate::cv::AdaptContext::of(m.adaptation, &d.run, &d.start, m.spec.fs);
    [Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| {
            crate::cv::held_out_task(t, &x, &d.y, &fold, 0, c, adapt)
                .map_err(|source| TrainError::TaskAlone { task: t, source })
        })
        .collect()
}

/// Trains on the dataset `d` of `files`.
pub fn train_on(
    d: &Dataset,
    o: &TrainOptions,
    files: &[&Path],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), TrainError> {
    let spec = o.spec;
    if o.c_grid.is_empty() || o.c_grid.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
        return Err(TrainError::CGrid {
            found: o.c_grid.clone(),
        });
    }
    let all: Vec<usize> = (0..d.x.len()).collect();
    let p = Part::of(d, &all, o);
    let (folds, grouping) = p.folds(5);
    // C by grouped CV (gamma = 'scale' on each training fold).
    let mut best_c = (o.c_grid[0], f64::NEG_INFINITY);
    if o.c_grid.len() > 1 {
        for &c in &o.c_grid {
            let r = p.cv(Task::ThreeClass, None, &folds, c)?;
            progress(&format!(
                "C = {c}: 3-class CV accuracy {:.4} ({grouping:?})",
                r.accuracy
            ));
            if r.accuracy > best_c.1 {
                best_c = (c, r.accuracy);
            }
        }
    }
    let c = best_c.0;
    let cv_all_features = [Task::ThreeClass, Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| p.cv(t, None, &folds, c))
        .collect::<Result<Vec<_>, _>>()?;
    let per = spec.components;
    // The covariance features need every electrode: no electrode selection for them.
    let select = o.select && spec.family == Family::Welch;
    if o.select && !select {
        progress(&format!(
            "{} features: every electrode is kept (no backward selection)",
            spec.family.name()
        ));
    }
    let nested_cv_accuracy = if select && o.nested {
        // Nested CV: the selection runs inside each outer training fold only.
        let nf = folds.iter().copied().max().map_or(0, |m| m + 1);
        let (mut right, mut total) = (0usize, 0usize);
        for f in 0..nf {
            let tr: Vec<usize> = (0..d.x.len()).filter(|&i| folds[i] != f).collect();
            let te: Vec<usize> = (0..d.x.len()).filter(|&i| folds[i] == f).collect();
            progress(&format!(
                "nested CV, outer fold {}/{nf}: selecting on {} windows",
                f + 1,
                tr.len()
            ));
            let inner = Part::of(d, &tr, o);
            let (keep, _) = backward_selection(&inner, per, c, progress)?;
            let cols = features_of(&keep, per);
            let m = fit(d, &tr, &cols, c, o.adaptation, spec.fs, false)?;
            let pred = predict_runs(&m, d, &te);
            right += te
                .iter()
                .zip(&pred)
                .filter(|(i, p)| d.y[**i] == **p)
                .count();
            total += te.len();
        }
        Some(right as f64 / total.max(1) as f64)
    } else {
        None
    };
    let keep: Vec<usize> = if select {
        progress("final selection on all windows");
        backward_selection(&p, per, c, progress)?.0
    } else {
        (0..ELECTRODES.len()).collect()
    };
    let selected = match spec.family {
        Family::Welch => features_of(&keep, per),
        Family::Tangent | Family::Riemann => (0..spec.n_features(ELECTRODES.len())).collect(),
    };
    progress("training the final model with calibrated probabilities");
    let mut model = fit(d, &all, &selected, c, o.adaptation, spec.fs, true)?;
    model.trained_on = files.iter().map(|f| f.display().to_string()).collect();
    model.spec = spec;
    let mut counts: std::collections::BTreeMap<i8, usize> = Default::default();
    for &y in &d.y {
        *counts.entry(y).or_default() += 1;
    }
    let report = TrainReport {
        class_counts: counts.into_iter().collect(),
        grouping,
        c,
        cv_all_features,
        nested_cv_accuracy,
        selected_electrodes: keep.iter().map(|&g| ELECTRODES[g].to_string()).collect(),
    };
    Ok((model, report))
}

/// A model on the windows `idx` of `d` with features `cols`: adaptive statistics (if any) from
/// those windows, the scaler on the standardised rows, the SVM (with probabilities if asked).
pub(crate) fn fit(
    d: &Dataset,
    idx: &[usize],
    cols: &[usize],
    c: f64,
    adaptation: Adaptation,
    fs: f64,
    probability: bool,
) -> Result<Model, SvmError> {
    let raw: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| cols.iter().map(|&k| d.x[i][k]).collect())
        .collect();
    let (rows, adapt_init) = match adaptation {
        Adaptation::Global => (raw, None),
        Adaptation::PerRun { tau_s } => {
            let refs: Vec<&[f64]> = raw.iter().map(|r| r.as_slice()).collect();
            let init = RunningStats::pooled(&refs);
            let run: Vec<usize> = idx.iter().map(|&i| d.run[i]).collect();
            let start: Vec<usize> = idx.iter().map(|&i| d.start[i]).collect();
            (
                normalise_runs(&raw, &run, &start, fs, &init, tau_s),
                Some(init),
            )
        }
    };
    let scaler = Standardizer::fit(&rows);
    let xs: Vec<Vec<f64>> = rows.iter().map(|r| scaler.apply(r)).collect();
    let y: Vec<i8> = idx.iter().map(|&i| d.y[i]).collect();
    let svc = if probability {
        Svc::train_with_probability(&xs, &y, c, gamma_scale(&xs))?
    } else {
        Svc::train(&xs, &y, c, gamma_scale(&xs))?
    };
    Ok(Model {
        version: MODEL_VERSION,
        spec: FeatureSpec {
            fs,
            ..FeatureSpec::default()
        },
        electrodes: ELECTRODES.iter().map(|e| e.to_string()).collect(),
        selected: cols.to_vec(),
        scaler,
        svc,
        trained_on: vec![],
        adaptation,
        adapt_init,
    })
}

/// 3-class predictions of `m` for the windows `idx` of `d`, each run standardised in window
/// order by its own session.
pub(crate) fn predict_runs(m: &Model, d: &Dataset, idx: &[usize]) -> Vec<i8> {
    let mut sessions: std::collections::BTreeMap<usize, Session> = Default::default();
    idx.iter()
        .map(|&i| {
            let s = sessions.entry(d.run[i]).or_insert_with(|| m.session());
            let mut row: Vec<f64> = m.selected.iter().map(|&k| d.x[i][k]).collect();
            s.prepare(&mut row, d.start[i] as u64);
            m.svc.predict(&m.scaler.apply(&row))
        })
        .collect()
}
