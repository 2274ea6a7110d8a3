//! The errors of the model file ([`ModelError`], [`FieldError`]): one line each, naming the file
//! and the field and what was expected.

use crate::features::Family;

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
