//! The trained classifier as a file (serde JSON, versioned): feature specification, selected
//! features, standardisation and the SVM, so training and online use compute exactly the same
//! thing. Training: hyper-parameters by trial-grouped cross-validation, backward stepwise feature
//! selection (seed 000 §2.1) evaluated with nested cross-validation (selection inside the training
//! folds only).

use crate::adapt::{Adaptation, RunningStats, alpha, normalise_runs};
use crate::cv::{Report, Task, cross_validate_adapted};
use crate::edf::EdfFile;
use crate::features::{
    ELECTRODES, Extractor, Family, FeatureSpec, Standardizer, channels, windows,
};
use crate::kernel_table::KernelTable;
use crate::svm::{Svc, gamma_scale};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the model file format written (2: `spec.family`, the tangent features; version 1
/// files, Welch only, are still read).
pub const MODEL_VERSION: u32 = 2;

/// A trained 3-class model (0 rest, 1 left, -1 right).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Model {
    /// File format version.
    pub version: u32,
    /// How features are computed.
    pub spec: FeatureSpec,
    /// Electrodes, in feature order.
    pub electrodes: Vec<String>,
    /// Indices (into the full 156-feature vector) of the selected features.
    pub selected: Vec<usize>,
    /// Standardisation of the selected features.
    pub scaler: Standardizer,
    /// The SVM, with calibrated probabilities.
    pub svc: Svc,
    /// Files it was trained on.
    pub trained_on: Vec<String>,
    /// Standardisation that follows the recording (absent in older files: global).
    #[serde(default)]
    pub adaptation: Adaptation,
    /// Starting statistics of the selected features for [`Adaptation::PerRun`].
    #[serde(default)]
    pub adapt_init: Option<RunningStats>,
}

/// One recording's decision state: its adaptive standardisation (nothing for a global model)
/// and the machines' [`KernelTable`] with the last decision values.
#[derive(Debug, Clone)]
pub struct Session {
    stats: Option<(RunningStats, f64)>,
    last_start: Option<u64>,
    fs: f64,
    table: KernelTable,
    decisions: Vec<f64>,
}

impl Session {
    /// Standardises the selected-feature `row` of the window starting at sample `start` (in
    /// place): includes it in the running statistics first.
    pub fn prepare(&mut self, row: &mut [f64], start: u64) {
        if let Some((s, tau)) = &mut self.stats {
            let dt = self
                .last_start
                .map(|l| (start as f64 - l as f64) / self.fs)
                .unwrap_or(0.0);
            s.update_and_apply(row, alpha(dt, *tau));
            self.last_start = Some(start);
        }
    }
}

/// A labelled dataset of windows.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Full feature vectors.
    pub x: Vec<Vec<f64>>,
    /// Labels.
    pub y: Vec<i8>,
    /// Trial ids (unique across files).
    pub trial: Vec<usize>,
    /// Run (file) index of each window.
    pub run: Vec<usize>,
    /// First sample of each window in its run.
    pub start: Vec<usize>,
}

/// Windows and features of EDF files (trial ids numbered across files).
pub fn load(files: &[&Path], spec: &FeatureSpec) -> Result<Dataset, String> {
    let ex = Extractor::new(*spec)?;
    let mut d = Dataset {
        x: vec![],
        y: vec![],
        trial: vec![],
        run: vec![],
        start: vec![],
    };
    let mut base = 0;
    for (run, f) in files.iter().enumerate() {
        let edf = EdfFile::read(f).map_err(|e| e.to_string())?;
        let ch = channels(&edf).map_err(|e| format!("{}: {e}", f.display()))?;
        let ch = spec.prefiltered(&ch)?;
        if let Some(i) = edf.signal_index(ELECTRODES[0])
            && edf.sample_rate(i) != Some(spec.fs)
        {
            return Err(format!(
                "{}: sampling rate {:?} Hz, the model expects {} Hz",
                f.display(),
                edf.sample_rate(i),
                spec.fs
            ));
        }
        let ws = windows(&edf.annotations, spec, ch[0].len());
        let starts: Vec<usize> = ws.iter().map(|w| w.start).collect();
        d.x.extend(ex.recording_features(&ch, &starts).map_err(|s| {
            format!(
                "{}: window at sample {s}: no features (out of range, or a covariance not positive definite)",
                f.display()
            )
        })?);
        for w in ws {
            d.y.push(w.label);
            d.trial.push(base + w.trial);
            d.run.push(run);
            d.start.push(w.start);
        }
        base += edf.annotations.len();
    }
    if d.x.is_empty() {
        return Err("no labelled windows (T0/T1/T2 annotations) in the given files".into());
    }
    Ok(d)
}

/// Trial-grouped folds: trials sorted by size (largest first) go to the fold with the fewest
/// windows so far (scikit-learn's GroupKFold rule). Returns the fold of every window.
pub fn grouped_folds(trial: &[usize], k: usize) -> Vec<usize> {
    let mut sizes: std::collections::BTreeMap<usize, usize> = Default::default();
    for &t in trial {
        *sizes.entry(t).or_default() += 1;
    }
    let mut order: Vec<(usize, usize)> = sizes.into_iter().collect();
    order.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut load = vec![0usize; k];
    let mut fold_of: std::collections::BTreeMap<usize, usize> = Default::default();
    for (t, n) in order {
        let f = (0..k).min_by_key(|&f| (load[f], f)).unwrap_or(0);
        load[f] += n;
        fold_of.insert(t, f);
    }
    trial.iter().map(|t| fold_of[t]).collect()
}

fn columns(x: &[Vec<f64>], cols: &[usize]) -> Vec<Vec<f64>> {
    x.iter()
        .map(|r| cols.iter().map(|&c| r[c]).collect())
        .collect()
}

fn features_of(groups: &[usize], per: usize) -> Vec<usize> {
    groups
        .iter()
        .flat_map(|&g| (g * per..(g + 1) * per).collect::<Vec<_>>())
        .collect()
}

/// How the folds of the cross-validations are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Grouping {
    /// Leave one run (file) out: the held-out fold is a whole recording, so C and the electrodes
    /// are chosen for what generalises to a run the model has not seen.
    Runs,
    /// Trial-grouped folds within the runs (one training run only).
    Trials,
}

/// The folds of `run` / `trial`: one per run when there are at least two runs, else `k`
/// trial-grouped folds.
pub fn folds_of(run: &[usize], trial: &[usize], k: usize) -> (Vec<usize>, Grouping) {
    let mut runs: Vec<usize> = run.to_vec();
    runs.sort_unstable();
    runs.dedup();
    if runs.len() >= 2 {
        let f = run
            .iter()
            .map(|r| runs.iter().position(|x| x == r).unwrap_or(0))
            .collect();
        (f, Grouping::Runs)
    } else {
        (grouped_folds(trial, k), Grouping::Trials)
    }
}

/// The windows a training step sees: features, labels, trials, runs and window starts.
struct Part {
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
    ) -> Result<Report, String> {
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
fn backward_selection(
    p: &Part,
    per: usize,
    c: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<(Vec<usize>, f64), String> {
    let groups = p.x.first().map(|r| r.len() / per).unwrap_or(0);
    let (folds, _) = p.folds(3);
    let score = |keep: &[usize]| -> Result<f64, String> {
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
) -> Result<(Model, TrainReport), String> {
    train_opts(files, &TrainOptions::default(), progress)
}

/// Trains with an explicit feature specification and grid of C (selection, nested CV, global
/// scaler).
pub fn train_with(
    files: &[&Path],
    spec: FeatureSpec,
    c_grid: &[f64],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), String> {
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
) -> Result<(Model, TrainReport), String> {
    progress(&format!(
        "reading {} file(s) and computing features",
        files.len()
    ));
    let d = load(files, &o.spec)?;
    train_on(&d, o, files, progress)
}

/// The windows `idx` of `d` as a dataset of their own.
pub fn subset(d: &Dataset, idx: &[usize]) -> Dataset {
    Dataset {
        x: idx.iter().map(|&i| d.x[i].clone()).collect(),
        y: idx.iter().map(|&i| d.y[i]).collect(),
        trial: idx.iter().map(|&i| d.trial[i]).collect(),
        run: idx.iter().map(|&i| d.run[i]).collect(),
        start: idx.iter().map(|&i| d.start[i]).collect(),
    }
}

/// 3-class predictions of `m` on every window of `d`, each run standardised in window order.
pub fn predict(m: &Model, d: &Dataset) -> Vec<i8> {
    let all: Vec<usize> = (0..d.x.len()).collect();
    predict_runs(m, d, &all)
}

/// Left/right and rest/task on the run `test` of `d`, each by an SVM trained for that task
/// alone on the other runs of `d` (left/right on the task windows only, rest/task as rest
/// against either hand), with the features, C and standardisation of `m`; the baseline the
/// 3-class decision's per-task scores are measured against (README "Held-out runs").
pub fn held_out_tasks(d: &Dataset, m: &Model, c: f64, test: usize) -> Result<Vec<Report>, String> {
    if !d.run.contains(&test) || d.run.iter().all(|&r| r == test) {
        return Err(format!(
            "held-out run {test}: expected windows in it and in another run"
        ));
    }
    let x = columns(&d.x, &m.selected);
    let fold: Vec<usize> = d.run.iter().map(|&r| (r != test) as usize).collect();
    let adapt = crate::cv::AdaptContext::of(m.adaptation, &d.run, &d.start, m.spec.fs);
    [Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| {
            crate::cv::held_out_task(t, &x, &d.y, &fold, 0, c, adapt)
                .map_err(|e| format!("{t:?} trained alone: {e}"))
        })
        .collect()
}

/// Trains on the dataset `d` of `files`.
pub fn train_on(
    d: &Dataset,
    o: &TrainOptions,
    files: &[&Path],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), String> {
    let spec = o.spec;
    if o.c_grid.is_empty() || o.c_grid.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
        return Err(format!(
            "C grid: expected positive values, found {:?}",
            o.c_grid
        ));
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
fn fit(
    d: &Dataset,
    idx: &[usize],
    cols: &[usize],
    c: f64,
    adaptation: Adaptation,
    fs: f64,
    probability: bool,
) -> Result<Model, String> {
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
fn predict_runs(m: &Model, d: &Dataset, idx: &[usize]) -> Vec<i8> {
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

impl Model {
    /// Which electrodes the selected features need (in feature order).
    pub fn needed_channels(&self) -> Vec<bool> {
        if self.spec.family != Family::Welch {
            return vec![true; self.electrodes.len()];
        }
        let per = self.spec.components.max(1);
        (0..self.electrodes.len())
            .map(|c| self.selected.iter().any(|&k| k / per == c))
            .collect()
    }

    /// A recording's decision state (start it anew for every recording or stream): its
    /// standardisation and the machines' kernel table, built here once.
    pub fn session(&self) -> Session {
        Session {
            stats: match (self.adaptation, &self.adapt_init) {
                (Adaptation::PerRun { tau_s }, Some(init)) => Some((init.clone(), tau_s)),
                _ => None,
            },
            last_start: None,
            fs: self.spec.fs,
            table: KernelTable::new(&self.svc, self.selected.len()),
            decisions: Vec::with_capacity(self.svc.machines.len()),
        }
    }

    /// Class and class probabilities (in `svc.classes` order) for a full feature vector, with
    /// the model's fixed standardisation only (a per-run model: its starting statistics, not
    /// updated; see [`Self::classify_in`]). Builds a session each call: a stream keeps one and
    /// calls [`Self::classify_in`].
    pub fn classify(&self, features: &[f64]) -> Option<(i8, Vec<f64>)> {
        self.classify_in(&mut self.session(), features, 0)
    }

    /// Class and class probabilities for the full feature vector of the window starting at
    /// sample `start` of the recording whose standardisation state is `session`.
    pub fn classify_in(
        &self,
        session: &mut Session,
        features: &[f64],
        start: u64,
    ) -> Option<(i8, Vec<f64>)> {
        let mut row: Vec<f64> = self
            .selected
            .iter()
            .map(|&k| features.get(k).copied())
            .collect::<Option<_>>()?;
        session.prepare(&mut row, start);
        let z = self.scaler.apply(&row);
        let Session {
            table, decisions, ..
        } = session;
        table.decisions_into(&z, decisions)?;
        Some((
            self.svc.vote(decisions),
            self.svc.probabilities_from(decisions)?,
        ))
    }

    /// Writes the model as JSON.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string(self).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    }

    /// Reads a model, checking its version and every field.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses the text of model file `file`, checking its version and every field.
    pub fn parse(text: &str, file: &str) -> Result<Self, String> {
        let m: Model =
            serde_json::from_str(text).map_err(|e| format!("{file}: not a model file: {e}"))?;
        if !(1..=MODEL_VERSION).contains(&m.version) {
            return Err(format!(
                "{file}: model version {}, this build reads versions 1..={MODEL_VERSION}",
                m.version
            ));
        }
        if m.version == 1 && m.spec.family != Family::Welch {
            return Err(format!(
                "{file}: field `spec.family`: expected welch in a version 1 model, found {}",
                m.spec.family.name()
            ));
        }
        m.validate().map_err(|e| format!("{file}: {e}"))?;
        Ok(m)
    }

    /// Checks every field: the feature spec is one Welch can compute, the selection, the scaler
    /// and the machines fit together, every number is finite and in its range.
    pub fn validate(&self) -> Result<(), String> {
        let sp = &self.spec;
        let bad = |field: &str, expected: &str, found: String| {
            Err(format!(
                "field `{field}`: expected {expected}, found {found}"
            ))
        };
        if !(sp.fs.is_finite() && (1.0..=100_000.0).contains(&sp.fs)) {
            return bad("spec.fs", "1..=100000 Hz", sp.fs.to_string());
        }
        if !(2..=1_000_000).contains(&sp.window) || !(1..=sp.window).contains(&sp.step) {
            return bad(
                "spec.window",
                "2..=1000000 samples and a step in 1..=window",
                format!("window {}, step {}", sp.window, sp.step),
            );
        }
        if !(2..=sp.window).contains(&sp.nperseg) || sp.noverlap >= sp.nperseg {
            return bad(
                "spec.nperseg",
                "2..=window with noverlap < nperseg",
                format!("nperseg {}, noverlap {}", sp.nperseg, sp.noverlap),
            );
        }
        let top = sp.band_lo_hz + sp.width_hz * sp.components as f64;
        if !(sp.band_lo_hz.is_finite()
            && sp.band_lo_hz >= 0.0
            && sp.width_hz.is_finite()
            && sp.width_hz > 0.0
            && (1..=256).contains(&sp.components)
            && top <= sp.fs / 2.0)
        {
            return bad(
                "spec.components",
                "1..=256 components of a positive width from a band edge >= 0, below Nyquist",
                format!(
                    "{} x {} Hz from {} Hz",
                    sp.components, sp.width_hz, sp.band_lo_hz
                ),
            );
        }
        if self.electrodes.is_empty() || self.electrodes.len() > 64 {
            return bad(
                "electrodes",
                "1..=64 labels",
                self.electrodes.len().to_string(),
            );
        }
        if let Err(e) = sp.prefilter() {
            return bad("spec.family", "a family this rate supports", e);
        }
        let n_features = sp.n_features(self.electrodes.len());
        let sorted = self.selected.windows(2).all(|w| w[0] < w[1]);
        if self.selected.is_empty() || !sorted || self.selected.iter().any(|&k| k >= n_features) {
            return bad(
                "selected",
                &format!("ascending, distinct feature indices below {n_features}"),
                format!("{} indices", self.selected.len()),
            );
        }
        let n = self.selected.len();
        let sc = &self.scaler;
        if sc.mean.len() != n || sc.scale.len() != n {
            return bad(
                "scaler",
                &format!("{n} means and scales (one per selected feature)"),
                format!("{} and {}", sc.mean.len(), sc.scale.len()),
            );
        }
        if let Some(i) = sc.mean.iter().position(|v| !v.is_finite()) {
            return bad(
                "scaler.mean",
                "finite numbers",
                format!("entry {i}: {}", sc.mean[i]),
            );
        }
        if let Some(i) = sc.scale.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(
                "scaler.scale",
                "finite numbers > 0",
                format!("entry {i}: {}", sc.scale[i]),
            );
        }
        if let Adaptation::PerRun { tau_s } = self.adaptation {
            // The same range `stack bmi train --adapt-tau-s` accepts.
            if !(tau_s.is_finite() && (1.0..=3600.0).contains(&tau_s)) {
                return bad("adaptation.tau_s", "1..=3600 s", tau_s.to_string());
            }
            let Some(init) = &self.adapt_init else {
                return bad(
                    "adapt_init",
                    "the starting statistics of a per-run model",
                    "none".into(),
                );
            };
            if init.mean.len() != n || init.var.len() != n {
                return bad(
                    "adapt_init",
                    &format!("{n} means and variances (one per selected feature)"),
                    format!("{} and {}", init.mean.len(), init.var.len()),
                );
            }
            if init.mean.iter().any(|v| !v.is_finite())
                || init.var.iter().any(|v| !(v.is_finite() && *v > 0.0))
            {
                return bad(
                    "adapt_init",
                    "finite means and finite variances > 0",
                    "other values".into(),
                );
            }
        }
        self.svc.validate(n)
    }
}

/// Evaluates `model` on `files`: the three tasks derived from the 3-class predictions (left/right
/// on the task windows, where a "rest" prediction counts as wrong; rest/task as class 0 vs not).
pub fn evaluate(model: &Model, files: &[&Path]) -> Result<Vec<Report>, String> {
    let d = load(files, &model.spec)?;
    if model.selected.iter().any(|&k| k >= d.x[0].len()) {
        return Err("model does not fit the features".into());
    }
    let all: Vec<usize> = (0..d.x.len()).collect();
    let pred = predict_runs(model, &d, &all);
    Ok(scores(&d.y, &pred))
}

/// The three tasks' reports of 3-class predictions.
pub fn scores(y: &[i8], pred: &[i8]) -> Vec<Report> {
    [Task::ThreeClass, Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| crate::cv::score(t, y, pred))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Settings, generate, write_edf};

    /// Synthetic EEG written as EDF+ and read back trains a model through the whole procedure;
    /// the selection keeps motor electrodes, the nested CV is high, the model file round-trips
    /// and classifies a fresh recording of the same kind.
    #[test]
    fn trains_saves_loads_and_evaluates() {
        let dir = std::env::temp_dir().join(format!("stack-model-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (train_file, test_file, model_file) = (
            dir.join("train.edf"),
            dir.join("test.edf"),
            dir.join("model.json"),
        );
        write_edf(
            &generate(&Settings {
                trials: 20,
                seed: 21,
                ..Settings::default()
            }),
            &train_file,
        )
        .unwrap();
        write_edf(
            &generate(&Settings {
                trials: 6,
                seed: 22,
                ..Settings::default()
            }),
            &test_file,
        )
        .unwrap();
        let mut log = Vec::new();
        // Windows every 400 ms instead of 100 ms and one C keep this test fast; the procedure is
        // the same.
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let (model, report) = train_with(&[train_file.as_path()], spec, &[1.0], &mut |m| {
            log.push(m.to_string())
        })
        .unwrap();
        assert!(report.nested_cv_accuracy.unwrap() >= 0.8, "{report:?}");
        assert_eq!(
            report.grouping,
            Grouping::Trials,
            "one run: trial-grouped folds"
        );
        assert!(report.cv_all_features[0].accuracy >= 0.8, "{report:?}");
        let motor = ["C3", "C4", "C1", "C2", "FC1", "FC2", "CP1", "CP2"];
        assert!(
            report
                .selected_electrodes
                .iter()
                .any(|e| motor.contains(&e.as_str())),
            "{report:?}"
        );
        assert!(
            log.iter().any(|l| l.contains("nested CV")),
            "progress is reported"
        );
        model.save(&model_file).unwrap();
        let back = Model::load(&model_file).unwrap();
        assert_eq!(back.selected, model.selected);
        let r = evaluate(&back, &[test_file.as_path()]).unwrap();
        assert!(r[0].accuracy >= 0.8, "{:?}", r[0]);
        assert_eq!(r.len(), 3);
        // A model file from another version, or not a model at all, is a clear error.
        let text = std::fs::read_to_string(&model_file).unwrap().replacen(
            &format!("\"version\":{MODEL_VERSION}"),
            "\"version\":99",
            1,
        );
        std::fs::write(&model_file, text).unwrap();
        assert!(
            Model::load(&model_file)
                .unwrap_err()
                .contains("model version 99")
        );
        std::fs::write(&model_file, "{}").unwrap();
        assert!(
            Model::load(&model_file)
                .unwrap_err()
                .contains("not a model file")
        );
        // A model whose fields are out of range is refused, naming the field.
        let broken: [(&str, fn(&mut Model)); 5] = [
            ("scaler.scale", |m| m.scaler.scale[0] = 0.0),
            ("scaler.scale", |m| m.scaler.scale[1] = -2.0),
            ("svc.gamma", |m| m.svc.gamma = -1.0),
            ("spec.fs", |m| m.spec.fs = 1.6e302),
            ("svc.machines", |m| {
                m.svc.machines[0].2.support[0]
                    .pop()
                    .map(|_| ())
                    .unwrap_or(())
            }),
        ];
        for (field, breaks) in broken {
            let mut m = model.clone();
            breaks(&mut m);
            m.save(&model_file).unwrap();
            let e = Model::load(&model_file).unwrap_err();
            assert!(e.contains(field), "{field}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn grouped_folds_keep_trials_together_and_balance() {
        let trial: Vec<usize> = (0..100).map(|i| i / 7).collect();
        let f = grouped_folds(&trial, 5);
        for w in trial.windows(2).zip(f.windows(2)) {
            if w.0[0] == w.0[1] {
                assert_eq!(w.1[0], w.1[1]);
            }
        }
        let sizes: Vec<usize> = (0..5)
            .map(|k| f.iter().filter(|&&x| x == k).count())
            .collect();
        assert!(
            sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 7,
            "{sizes:?}"
        );
    }

    #[test]
    fn folds_are_by_run_with_two_runs_or_more() {
        let run = [3, 3, 7, 7, 7, 3];
        let trial = [0, 0, 1, 2, 2, 3];
        let (f, g) = folds_of(&run, &trial, 5);
        assert_eq!(g, Grouping::Runs);
        assert_eq!(f, vec![0, 0, 1, 1, 1, 0]);
        // One run: trial-grouped folds.
        let (f, g) = folds_of(&[0; 6], &trial, 2);
        assert_eq!(g, Grouping::Trials);
        assert_eq!(f[0], f[1]);
        assert_eq!(f[3], f[4]);
    }

    /// A per-run model: the offline prediction of a recording (each run standardised in window
    /// order) equals the online path's window by window, and the model file keeps the
    /// adaptation; a run whose EEG is scaled by a constant gain (log-power shifted) is
    /// classified as well as the unscaled one by the adaptive model, while the global one drops
    /// (negative control).
    #[test]
    fn per_run_standardisation_follows_a_shifted_run() {
        let files = crate::synthetic::write_runs("model-adapt", 2, 12, 40);
        let dir = files[0].parent().expect("the runs\' folder").to_path_buf();
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let d = load(&paths, &spec).unwrap();
        let o = |adaptation| TrainOptions {
            spec,
            c_grid: vec![1.0],
            select: false,
            nested: false,
            adaptation,
            grouping: None,
        };
        let train: Vec<usize> = (0..d.x.len()).filter(|&i| d.run[i] == 0).collect();
        let test: Vec<usize> = (0..d.x.len()).filter(|&i| d.run[i] == 1).collect();
        let (dtr, dte) = (subset(&d, &train), subset(&d, &test));
        let adaptive = Adaptation::PerRun { tau_s: 10.0 };
        let (m, _) = train_on(&dtr, &o(adaptive), &paths[..1], &mut |_| {}).unwrap();
        assert_eq!(m.adaptation, adaptive);
        let back = {
            let f = dir.join("m.json");
            m.save(&f).unwrap();
            Model::load(&f).unwrap()
        };
        let (a, b) = (
            back.adapt_init.as_ref().unwrap(),
            m.adapt_init.as_ref().unwrap(),
        );
        for (x, y) in a.mean.iter().chain(&a.var).zip(b.mean.iter().chain(&b.var)) {
            assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} {y}");
        }
        // Offline = the session fed window by window.
        let offline = predict(&back, &dte);
        let mut s = back.session();
        let online: Vec<i8> = (0..dte.x.len())
            .map(|i| {
                back.classify_in(&mut s, &dte.x[i], dte.start[i] as u64)
                    .unwrap()
                    .0
            })
            .collect();
        assert_eq!(offline, online);
        // A gain of 3 on every channel adds log10(9) to every log-power feature.
        let mut shifted = dte.clone();
        for r in &mut shifted.x {
            for v in r.iter_mut() {
                *v += 9f64.log10();
            }
        }
        // Scored after the running statistics have settled (three time constants).
        let acc = |m: &Model, d: &Dataset| {
            let p = predict(m, d);
            let late: Vec<usize> = (0..d.y.len())
                .filter(|&i| d.start[i] as f64 >= 3.0 * 10.0 * spec.fs)
                .collect();
            let (y, p): (Vec<i8>, Vec<i8>) = late.iter().map(|&i| (d.y[i], p[i])).unzip();
            scores(&y, &p)[0].accuracy
        };
        let (g, _) = train_on(&dtr, &o(Adaptation::Global), &paths[..1], &mut |_| {}).unwrap();
        let (a_plain, a_shift) = (acc(&back, &dte), acc(&back, &shifted));
        let (g_plain, g_shift) = (acc(&g, &dte), acc(&g, &shifted));
        assert!(a_plain >= 0.7 && g_plain >= 0.7, "{a_plain} {g_plain}");
        assert!(a_shift >= a_plain - 0.1, "adaptive: {a_plain} -> {a_shift}");
        assert!(g_shift < g_plain - 0.2, "global: {g_plain} -> {g_shift}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
