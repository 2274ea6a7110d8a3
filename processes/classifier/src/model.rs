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

mod dataset;
mod error;
mod train;

pub use dataset::*;
pub use error::*;
pub use train::*;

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

    /// Writes the model as JSON to `path`, making its folder if needed (the shipped EEG configs read
    /// `target/models/`), through a temporary file and a rename: never half a model.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let text = serde_json::to_string(self).map_err(ModelError::Serialize)?;
        let err = |source: std::io::Error| ModelError::Write {
            file: path.display().to_string(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(err)?;
        }
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let tmp = path.with_file_name(format!(
            ".{}.tmp-{}",
            name.unwrap_or_default(),
            std::process::id()
        ));
        std::fs::write(&tmp, text)
            .and_then(|_| std::fs::rename(&tmp, path))
            .map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                err(e)
            })
    }

    /// Reads a model, checking its version and every field.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            file: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses the text of model file `file`, checking its version and every field.
    pub fn parse(text: &str, file: &str) -> Result<Self, ModelError> {
        let m: Model = serde_json::from_str(text).map_err(|source| ModelError::NotAModel {
            file: file.to_string(),
            source,
        })?;
        if !(1..=MODEL_VERSION).contains(&m.version) {
            return Err(ModelError::Version {
                file: file.to_string(),
                version: m.version,
            });
        }
        if m.version == 1 && m.spec.family != Family::Welch {
            return Err(ModelError::Version1Family {
                file: file.to_string(),
                family: m.spec.family,
            });
        }
        m.validate().map_err(|source| ModelError::Invalid {
            file: file.to_string(),
            source,
        })?;
        Ok(m)
    }

    /// Checks every field: the feature spec is one Welch can compute, the selection, the scaler
    /// and the machines fit together, every number is finite and in its range.
    pub fn validate(&self) -> Result<(), FieldError> {
        let sp = &self.spec;
        validate_spec_shape(sp)?;
        if self.electrodes.is_empty() || self.electrodes.len() > 64 {
            return bad(
                "electrodes",
                "1..=64 labels",
                self.electrodes.len().to_string(),
            );
        }
        if let Err(e) = sp.prefilter() {
            return bad("spec.family", "a family this rate supports", e.to_string());
        }
        self.validate_selection(sp.n_features(self.electrodes.len()))?;
        let n = self.selected.len();
        self.validate_adaptation(n)?;
        self.svc.validate(n)
    }

    /// Checks the selection against the `n_features` the spec computes, and the scaler against
    /// the selection.
    fn validate_selection(&self, n_features: usize) -> Result<(), FieldError> {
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
        Ok(())
    }

    /// Checks a per-run model's time constant and starting statistics (for `n` selected
    /// features); a global model has none.
    fn validate_adaptation(&self, n: usize) -> Result<(), FieldError> {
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
        Ok(())
    }
}

/// The error of a field that is not as `expected`.
fn bad(field: &str, expected: &str, found: String) -> Result<(), FieldError> {
    Err(FieldError::new(field, expected, found))
}

/// Checks the spec's rate, window, Welch segments and frequency components (before the
/// electrodes and the family's filter).
fn validate_spec_shape(sp: &FeatureSpec) -> Result<(), FieldError> {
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
    Ok(())
}

/// Evaluates `model` on `files`: the three tasks derived from the 3-class predictions (left/right
/// on the task windows, where a "rest" prediction counts as wrong; rest/task as class 0 vs not).
pub fn evaluate(model: &Model, files: &[&Path]) -> Result<Vec<Report>, TrainError> {
    let d = load(files, &model.spec)?;
    if model.selected.iter().any(|&k| k >= d.x[0].len()) {
        return Err(TrainError::ModelMismatch);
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

#[cfg(test)]
mod tests;
