//! The graph config: one TOML file describes the whole process graph.
//!
//! [`GraphConfig`] is the typed schema (serde, `deny_unknown_fields` everywhere), [`load`] /
//! [`parse`] read it and [`GraphConfig::validate`] checks what types cannot (dimensions, positive
//! rates, positive definite weights, consistent rates). Every error names the file, the key and
//! what was expected, on one line. The default scenario, `config/wheelchair.toml`, is compiled in
//! ([`DEFAULT_WHEELCHAIR`]) so `stack launch` runs without a file.

mod error;
mod schema;
mod validate;

pub use error::ConfigError;
pub use schema::*;

/// The default scenario (`config/wheelchair.toml`), compiled into the binary.
pub const DEFAULT_WHEELCHAIR: &str = include_str!("../wheelchair.toml");
/// Name under which the compiled-in default is reported in errors.
pub const DEFAULT_NAME: &str = "<built-in config/wheelchair.toml>";

/// Reads, parses and validates the graph config at `path`.
pub fn load(path: &std::path::Path) -> Result<GraphConfig, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    parse(&text, &file)
}

/// Parses and validates `text`; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<GraphConfig, ConfigError> {
    let de = toml::Deserializer::new(text);
    let cfg: GraphConfig =
        serde_path_to_error::deserialize(de).map_err(|e| ConfigError::from_parse(file, text, e))?;
    cfg.validate(file)?;
    Ok(cfg)
}

/// The compiled-in default scenario, parsed and validated.
pub fn default_wheelchair() -> GraphConfig {
    match parse(DEFAULT_WHEELCHAIR, DEFAULT_NAME) {
        Ok(c) => c,
        // The shipped file is checked by a unit test; this cannot happen in a released binary.
        Err(e) => unreachable!("compiled-in default config is invalid: {e}"),
    }
}

#[cfg(test)]
mod tests;
