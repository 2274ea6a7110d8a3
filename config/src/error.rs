//! Config errors: always one line, always naming the file and the key.

/// A config that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File.
        file: String,
        /// OS reason.
        reason: String,
    },
    /// TOML syntax or type error, or an unknown key.
    #[error("{file}:{line}: key `{key}`: {message}")]
    Parse {
        /// File.
        file: String,
        /// 1-based line (0 when unknown).
        line: usize,
        /// Dotted key path.
        key: String,
        /// What the parser expected.
        message: String,
    },
    /// A value that parses but is not acceptable.
    #[error("{file}: key `{key}`: expected {expected}, found {found}")]
    Invalid {
        /// File.
        file: String,
        /// Dotted key path.
        key: String,
        /// What is acceptable.
        expected: String,
        /// What was there.
        found: String,
    },
}

impl ConfigError {
    /// An invalid value at `key`.
    pub fn invalid(
        file: &str,
        key: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Invalid {
            file: file.to_string(),
            key: key.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    /// The dotted key the error is about (empty for I/O errors).
    pub fn key(&self) -> &str {
        match self {
            Self::Io { .. } => "",
            Self::Parse { key, .. } | Self::Invalid { key, .. } => key,
        }
    }

    pub(crate) fn from_parse(
        file: &str,
        text: &str,
        e: serde_path_to_error::Error<toml::de::Error>,
    ) -> Self {
        let key = e.path().to_string();
        let inner = e.inner();
        let line = inner
            .span()
            .map(|s| {
                text.as_bytes()[..s.start.min(text.len())]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count()
                    + 1
            })
            .unwrap_or(0);
        // toml's message may span lines (snippet); keep the first meaningful one.
        let message = inner
            .message()
            .lines()
            .next()
            .unwrap_or("invalid")
            .trim()
            .to_string();
        // serde_path_to_error's path already ends with an unknown key's own name.
        let key = if key.is_empty() || key == "." {
            "<root>".to_string()
        } else {
            key
        };
        Self::Parse {
            file: file.to_string(),
            line,
            key,
            message,
        }
    }
}
