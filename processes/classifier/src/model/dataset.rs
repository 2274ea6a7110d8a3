//! The training data: the windows' features of a set of recordings, their labels, runs and
//! trials (`Dataset`, `load`), and the folds that keep a trial (or a run) on one side.

use super::*;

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
pub fn load(files: &[&Path], spec: &FeatureSpec) -> Result<Dataset, TrainError> {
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
        let edf = EdfFile::read(f)?;
        let ch = channels(&edf).map_err(|source| TrainError::Recording {
            file: f.display().to_string(),
            source,
        })?;
        let ch = spec.prefiltered(&ch)?;
        if let Some(i) = edf.signal_index(ELECTRODES[0])
            && edf.sample_rate(i) != Some(spec.fs)
        {
            return Err(TrainError::SampleRate {
                file: f.display().to_string(),
                found: edf.sample_rate(i),
                expected: spec.fs,
            });
        }
        let ws = windows(&edf.annotations, spec, ch[0].len());
        let starts: Vec<usize> = ws.iter().map(|w| w.start).collect();
        d.x.extend(ex.recording_features(&ch, &starts).map_err(|sample| {
            TrainError::NoFeatures {
                file: f.display().to_string(),
                sample,
            }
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
        return Err(TrainError::NoWindows);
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

pub(crate) fn columns(x: &[Vec<f64>], cols: &[usize]) -> Vec<Vec<f64>> {
    x.iter()
        .map(|r| cols.iter().map(|&c| r[c]).collect())
        .collect()
}

pub(crate) fn features_of(groups: &[usize], per: usize) -> Vec<usize> {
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
