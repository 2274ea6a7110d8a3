//! The trained classifier as a file (serde JSON, versioned): feature specification, selected
//! features, standardisation and the SVM, so training and online use compute exactly the same
//! thing. Training: hyper-parameters by trial-grouped cross-validation, backward stepwise feature
//! selection (seed 000 §2.1) evaluated with nested cross-validation (selection inside the training
//! folds only).

use crate::cv::{Report, Task, cross_validate};
use crate::edf::EdfFile;
use crate::features::{ELECTRODES, Extractor, FeatureSpec, Standardizer, channels, windows};
use crate::svm::{Svc, gamma_scale};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the model file format.
pub const MODEL_VERSION: u32 = 1;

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
}

/// A labelled dataset of windows.
pub struct Dataset {
    /// Full feature vectors.
    pub x: Vec<Vec<f64>>,
    /// Labels.
    pub y: Vec<i8>,
    /// Trial ids (unique across files).
    pub trial: Vec<usize>,
}

/// Windows and features of EDF files (trial ids numbered across files).
pub fn load(files: &[&Path], spec: &FeatureSpec) -> Result<Dataset, String> {
    let ex = Extractor::new(*spec)?;
    let mut d = Dataset {
        x: vec![],
        y: vec![],
        trial: vec![],
    };
    let mut base = 0;
    for f in files {
        let edf = EdfFile::read(f).map_err(|e| e.to_string())?;
        let ch = channels(&edf).map_err(|e| format!("{}: {e}", f.display()))?;
        if let Some(i) = edf.signal_index(ELECTRODES[0]) {
            if edf.sample_rate(i) != Some(spec.fs) {
                return Err(format!(
                    "{}: sampling rate {:?} Hz, the model expects {} Hz",
                    f.display(),
                    edf.sample_rate(i),
                    spec.fs
                ));
            }
        }
        for w in windows(&edf.annotations, spec, ch[0].len()) {
            d.x.push(ex.features(&ch, w.start).ok_or_else(|| {
                format!("{}: window at sample {} out of range", f.display(), w.start)
            })?);
            d.y.push(w.label);
            d.trial.push(base + w.trial);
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

/// Backward stepwise selection over electrodes (groups of `per` features): starting from all,
/// repeatedly drop the electrode whose removal scores best, while the score does not drop (seed
/// 000 §2.1). The score is the trial-grouped CV accuracy on `x` (3 folds). Returns the kept
/// electrodes and their score.
pub fn backward_selection(
    x: &[Vec<f64>],
    y: &[i8],
    trial: &[usize],
    per: usize,
    c: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<(Vec<usize>, f64), String> {
    let groups = x.first().map(|r| r.len() / per).unwrap_or(0);
    let folds = grouped_folds(trial, 3);
    let score = |keep: &[usize]| -> Result<f64, String> {
        Ok(cross_validate(
            Task::ThreeClass,
            &columns(x, &features_of(keep, per)),
            y,
            &folds,
            c,
        )?
        .accuracy)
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
    /// Chosen C.
    pub c: f64,
    /// CV on all features with the chosen C (trial-grouped, 5 folds), per task.
    pub cv_all_features: Vec<Report>,
    /// Nested CV of the whole selection procedure (3-class accuracy per outer fold, pooled).
    pub nested_cv_accuracy: f64,
    /// Electrodes kept by the final selection.
    pub selected_electrodes: Vec<String>,
}

/// Trains a model on `files` with the default features and C grid, reporting progress.
pub fn train(
    files: &[&Path],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), String> {
    train_with(
        files,
        FeatureSpec::default(),
        &[0.5, 1.0, 2.0, 4.0],
        progress,
    )
}

/// Trains with an explicit feature specification and grid of C.
pub fn train_with(
    files: &[&Path],
    spec: FeatureSpec,
    c_grid: &[f64],
    progress: &mut dyn FnMut(&str),
) -> Result<(Model, TrainReport), String> {
    progress(&format!(
        "reading {} file(s) and computing features",
        files.len()
    ));
    let d = load(files, &spec)?;
    let folds = grouped_folds(&d.trial, 5);
    // C by trial-grouped CV (gamma = 'scale' on each training fold).
    let mut best_c = (1.0, f64::NEG_INFINITY);
    for &c in c_grid {
        let r = cross_validate(Task::ThreeClass, &d.x, &d.y, &folds, c)?;
        progress(&format!("C = {c}: 3-class CV accuracy {:.4}", r.accuracy));
        if r.accuracy > best_c.1 {
            best_c = (c, r.accuracy);
        }
    }
    let c = best_c.0;
    let cv_all_features = [Task::ThreeClass, Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| cross_validate(t, &d.x, &d.y, &folds, c))
        .collect::<Result<Vec<_>, _>>()?;
    // Nested CV: the selection runs inside each outer training fold only.
    let per = spec.components;
    let (mut right, mut total) = (0usize, 0usize);
    for f in 0..5 {
        let tr: Vec<usize> = (0..d.x.len()).filter(|&i| folds[i] != f).collect();
        let te: Vec<usize> = (0..d.x.len()).filter(|&i| folds[i] == f).collect();
        progress(&format!(
            "nested CV, outer fold {}/5: selecting on {} windows",
            f + 1,
            tr.len()
        ));
        let sub = |idx: &[usize]| -> (Vec<Vec<f64>>, Vec<i8>, Vec<usize>) {
            (
                idx.iter().map(|&i| d.x[i].clone()).collect(),
                idx.iter().map(|&i| d.y[i]).collect(),
                idx.iter().map(|&i| d.trial[i]).collect(),
            )
        };
        let (xtr, ytr, ttr) = sub(&tr);
        let (keep, _) = backward_selection(&xtr, &ytr, &ttr, per, c, progress)?;
        let cols = features_of(&keep, per);
        let raw = columns(&xtr, &cols);
        let sc = Standardizer::fit(&raw);
        let xs: Vec<Vec<f64>> = raw.iter().map(|r| sc.apply(r)).collect();
        let svc = Svc::train(&xs, &ytr, c, gamma_scale(&xs))?;
        for &i in &te {
            let row: Vec<f64> = cols.iter().map(|&k| d.x[i][k]).collect();
            right += (svc.predict(&sc.apply(&row)) == d.y[i]) as usize;
            total += 1;
        }
    }
    progress("final selection on all windows");
    let (keep, _) = backward_selection(&d.x, &d.y, &d.trial, per, c, progress)?;
    let selected = features_of(&keep, per);
    let raw = columns(&d.x, &selected);
    let scaler = Standardizer::fit(&raw);
    let xs: Vec<Vec<f64>> = raw.iter().map(|r| scaler.apply(r)).collect();
    progress("training the final model with calibrated probabilities");
    let svc = Svc::train_with_probability(&xs, &d.y, c, gamma_scale(&xs))?;
    let mut counts: std::collections::BTreeMap<i8, usize> = Default::default();
    for &y in &d.y {
        *counts.entry(y).or_default() += 1;
    }
    let report = TrainReport {
        class_counts: counts.into_iter().collect(),
        c,
        cv_all_features,
        nested_cv_accuracy: right as f64 / total.max(1) as f64,
        selected_electrodes: keep.iter().map(|&g| ELECTRODES[g].to_string()).collect(),
    };
    let model = Model {
        version: MODEL_VERSION,
        spec,
        electrodes: ELECTRODES.iter().map(|e| e.to_string()).collect(),
        selected,
        scaler,
        svc,
        trained_on: files.iter().map(|f| f.display().to_string()).collect(),
    };
    Ok((model, report))
}

impl Model {
    /// Which electrodes the selected features need (in feature order).
    pub fn needed_channels(&self) -> Vec<bool> {
        let per = self.spec.components.max(1);
        (0..self.electrodes.len())
            .map(|c| self.selected.iter().any(|&k| k / per == c))
            .collect()
    }

    /// Class and class probabilities (in `svc.classes` order) for a full feature vector.
    pub fn classify(&self, features: &[f64]) -> Option<(i8, Vec<f64>)> {
        let row: Vec<f64> = self
            .selected
            .iter()
            .map(|&k| features.get(k).copied())
            .collect::<Option<_>>()?;
        let z = self.scaler.apply(&row);
        let d = self.svc.decisions(&z);
        Some((self.svc.vote(&d), self.svc.probabilities_from(&d)?))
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
        if m.version != MODEL_VERSION {
            return Err(format!(
                "{file}: model version {}, this build reads version {MODEL_VERSION}",
                m.version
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
        let n_features = self.electrodes.len() * sp.components;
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
        self.svc.validate(n)
    }
}

/// Evaluates `model` on `files`: the three tasks derived from the 3-class predictions (left/right
/// on the task windows, where a "rest" prediction counts as wrong; rest/task as class 0 vs not).
pub fn evaluate(model: &Model, files: &[&Path]) -> Result<Vec<Report>, String> {
    let d = load(files, &model.spec)?;
    let pred: Vec<i8> =
        d.x.iter()
            .map(|x| {
                model
                    .classify(x)
                    .map(|p| p.0)
                    .ok_or("model does not fit the features")
            })
            .collect::<Result<_, _>>()?;
    Ok([Task::ThreeClass, Task::LeftRight, Task::RestTask]
        .iter()
        .map(|&t| crate::cv::score(t, &d.y, &pred))
        .collect())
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
        assert!(report.nested_cv_accuracy >= 0.8, "{report:?}");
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
            "\"version\":1",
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
        // Issue 12, defect 5: a model whose fields are out of range is refused, naming the field.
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
}
