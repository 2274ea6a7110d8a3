//! The errors of the model file ([`ModelError`], [`FieldError`]) and of training and evaluation
//! ([`TrainError`]): one line each, naming the file, the field or the run and what was expected.

use crate::cv::Task;
use crate::edf::EdfError;
use crate::features::{Family, FeatureError};
use crate::svm::SvmError;

/// A field of a model that is out of range or does not fit the others (without the file: see
/// [`ModelError::Invalid`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: expected {expected}, found {found}")]
pub struct FieldError {
    /// Dotted field path (`spec.fs`, `svc.gamma`).
    pub field: String,
    /// What is acceptable.
    pub expected: String,
    /// What was there.
    pub found: String,
}

impl FieldError {
    /// Field `field` is not `expected`: it is `found`.
    pub fn new(
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> Self {
        Self {
            field: field.into(),
            expected: expected.into(),
            found: found.into(),
        }
    }
}

/// A model file that cannot be written, read or used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The model cannot be serialised as JSON.
    #[error(transparent)]
    Serialize(serde_json::Error),
    /// The file (or its folder) cannot be written.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// File.
        file: String,
        /// OS reason.
        source: std::io::Error,
    },
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// File.
        file: String,
        /// OS reason.
        source: std::io::Error,
    },
    /// The text is not the JSON of a model.
    #[error("{file}: not a model file: {source}")]
    NotAModel {
        /// File.
        file: String,
        /// What the JSON parser expected.
        source: serde_json::Error,
    },
    /// A file format version this build does not read.
    #[error(
        "{file}: model version {version}, this build reads versions 1..={max}",
        max = super::MODEL_VERSION
    )]
    Version {
        /// File.
        file: String,
        /// The file's version.
        version: u32,
    },
    /// A version 1 file with a feature family other than Welch (version 1 had no families).
    #[error(
        "{file}: field `spec.family`: expected welch in a version 1 model, found {}",
        .family.name()
    )]
    Version1Family {
        /// File.
        file: String,
        /// The family the file names.
        family: Family,
    },
    /// A field out of range or not fitting the others.
    #[error("{file}: {source}")]
    Invalid {
        /// File.
        file: String,
        /// The field.
        source: FieldError,
    },
}

/// Why a dataset cannot be built from recordings, a model not trained or evaluated on it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// A recording is not a usable EDF file.
    #[error(transparent)]
    Edf(#[from] EdfError),
    /// The features of the specification cannot be computed.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// A recording lacks what the features need (an electrode).
    #[error("{file}: {source}")]
    Recording {
        /// The recording.
        file: String,
        /// What it lacks.
        source: FeatureError,
    },
    /// A recording's sampling rate is not the specification's.
    #[error("{file}: sampling rate {found:?} Hz, the model expects {expected} Hz")]
    SampleRate {
        /// The recording.
        file: String,
        /// Its rate (None: none for the first electrode).
        found: Option<f64>,
        /// The specification's rate.
        expected: f64,
    },
    /// A labelled window of a recording has no features.
    #[error(
        "{file}: window at sample {sample}: no features (out of range, or a covariance not positive definite)"
    )]
    NoFeatures {
        /// The recording.
        file: String,
        /// The window's first sample.
        sample: usize,
    },
    /// No recording has a labelled window.
    #[error("no labelled windows (T0/T1/T2 annotations) in the given files")]
    NoWindows,
    /// A model selects features the dataset does not have.
    #[error("model does not fit the features")]
    ModelMismatch,
    /// The candidates for C are not all positive (or there are none).
    #[error("C grid: expected positive values, found {found:?}")]
    CGrid {
        /// The candidates.
        found: Vec<f64>,
    },
    /// An SVM cannot be trained on a training set.
    #[error(transparent)]
    Svm(#[from] SvmError),
    /// The run to hold out has no windows, or is the only run with windows.
    #[error("held-out run {run}: expected windows in it and in another run")]
    HeldOutRun {
        /// The run's index.
        run: usize,
    },
    /// The SVM trained for one task alone cannot be trained.
    #[error("{task:?} trained alone: {source}")]
    TaskAlone {
        /// The task.
        task: Task,
        /// Why.
        source: SvmError,
    },
}
