//! The graph config: one TOML file describes the whole process graph.
//!
//! [`WheelchairConfig`] is the typed schema (serde, `deny_unknown_fields` everywhere), [`load`] /
//! [`parse`] read it and [`WheelchairConfig::validate`] checks what types cannot (dimensions, positive
//! rates, positive definite weights, consistent rates). Every error names the file, the key and
//! what was expected, on one line. The default scenario, `config/wheelchair.toml`, is compiled in
//! ([`DEFAULT_WHEELCHAIR`]) so `stack launch` runs without a file.

mod arm;
mod error;
mod odrive;
pub mod overlay;
mod realtime;
mod schema;
mod validate;

pub use arm::*;
pub use error::ConfigError;
pub use odrive::*;
pub use overlay::{Resolved, resolve};
pub use realtime::{MAX_CPU, RealtimeSpec, RtPolicy};
pub use schema::*;
pub use validate::RECORDER_PROCESS;

/// The default scenario (`config/wheelchair.toml`), compiled into the binary.
/// The longest horizon `mpc.controller = "minimax-exact"` takes. Its Newton matrix is over the
/// disturbance-feedback pairs, side about 2 N^2 (841 at N = 20), so a step costs about N^6: at
/// N = 20 one solve takes about 2 s and 25 MB (`cargo bench -p stack-mpc --bench scaling`); at
/// N = 30 one solve ran 45 s and then failed to allocate 549 MB under a 6 GB address-space limit,
/// and at N = 40 the solver filled a 24 GiB machine until the kernel killed it.
pub const MAX_EXACT_HORIZON: usize = 20;

pub const DEFAULT_WHEELCHAIR: &str = include_str!("../wheelchair.toml");
/// Name under which the compiled-in default is reported in errors.
pub const DEFAULT_NAME: &str = "<built-in config/wheelchair.toml>";

/// Reads, parses and validates the graph config at `path`.
pub fn load(path: &std::path::Path) -> Result<WheelchairConfig, ConfigError> {
    let (text, file) = overlay::read(path)?;
    parse(&text, &file)
}

/// Parses and validates `text`; `file` names it in errors (and, for an overlay, locates its
/// base: [`overlay`]).
pub fn parse(text: &str, file: &str) -> Result<WheelchairConfig, ConfigError> {
    let cfg: WheelchairConfig = deserialize(text, file)?;
    validate_in(file, text, |f| cfg.validate(f))?;
    Ok(cfg)
}

/// The resolved document of `text` when it is an overlay (None: a plain file, read as text so
/// that errors keep their line numbers).
fn overlay_of(text: &str, file: &str) -> Result<Option<Resolved>, ConfigError> {
    match overlay::resolve_text(text, file) {
        Ok(r) if r.is_overlay() => Ok(Some(r)),
        Ok(_) => Ok(None),
        // This file's own syntax error: the typed parse below names it as it always has.
        Err(ConfigError::Parse { file: f, .. }) if f == file => Ok(None),
        Err(e) => Err(e),
    }
}

/// `text` (with its bases) deserialised into `T`.
fn deserialize<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    match overlay_of(text, file)? {
        None => {
            let de = toml::Deserializer::new(text);
            serde_path_to_error::deserialize(de).map_err(|e| ConfigError::from_parse(file, text, e))
        }
        Some(r) => serde_path_to_error::deserialize(toml::Value::Table(r.table.clone()))
            .map_err(|e| r.attribute(ConfigError::from_parse(file, "", e))),
    }
}

/// Runs a validation named after `file`; an overlay's error names the file holding the key.
fn validate_in(
    file: &str,
    text: &str,
    check: impl FnOnce(&str) -> Result<(), ConfigError>,
) -> Result<(), ConfigError> {
    check(file).map_err(|e| match overlay_of(text, file) {
        Ok(Some(r)) => r.attribute(e),
        _ => e,
    })
}

/// A graph config of either scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyConfig {
    /// Seed 000.
    Wheelchair(Box<WheelchairConfig>),
    /// Seed 001.
    FlexibleArm(Box<ArmConfig>),
}

/// The sections every graph has.
#[derive(Debug, Clone, Copy)]
pub struct Common<'a> {
    /// `[graph]`.
    pub graph: &'a GraphSection,
    /// `[ipc]`.
    pub ipc: &'a IpcSection,
    /// `[launcher]`.
    pub launcher: &'a LauncherSection,
    /// `[recorder]`.
    pub recorder: &'a RecorderSection,
    /// `[processes]`.
    pub processes: &'a std::collections::BTreeMap<String, ProcessSpec>,
}

/// Builds the [`Common`] view of a scenario's config.
macro_rules! common_sections {
    ($($t:ty),*) => {$(
        impl $t {
            /// The sections every scenario has.
            pub fn common(&self) -> Common<'_> {
                Common {
                    graph: &self.graph,
                    ipc: &self.ipc,
                    launcher: &self.launcher,
                    recorder: &self.recorder,
                    processes: &self.processes,
                }
            }
        }
    )*};
}
common_sections!(WheelchairConfig, ArmConfig);

impl AnyConfig {
    /// The sections shared by both scenarios.
    pub fn common(&self) -> Common<'_> {
        match self {
            Self::Wheelchair(c) => c.common(),
            Self::FlexibleArm(c) => c.common(),
        }
    }

    /// Combinations that load but are known to work badly ([`WheelchairConfig::advisories`]).
    pub fn advisories(&self) -> Vec<String> {
        match self {
            Self::Wheelchair(c) => c.advisories(),
            Self::FlexibleArm(_) => Vec::new(),
        }
    }
}

/// Only `[graph] scenario`, to pick the schema.
#[derive(serde::Deserialize)]
struct ScenarioProbe {
    graph: ProbeGraph,
}
#[derive(serde::Deserialize)]
struct ProbeGraph {
    scenario: Scenario,
}

/// Reads, parses and validates a graph config of either scenario (by `[graph] scenario`).
pub fn load_any(path: &std::path::Path) -> Result<AnyConfig, ConfigError> {
    let (text, file) = overlay::read(path)?;
    parse_any(&text, &file)
}

/// Parses and validates `text` of either scenario.
pub fn parse_any(text: &str, file: &str) -> Result<AnyConfig, ConfigError> {
    let scenario = match overlay_of(text, file)? {
        Some(r) => {
            <ScenarioProbe as serde::Deserialize>::deserialize(toml::Value::Table(r.table)).ok()
        }
        None => toml::from_str::<ScenarioProbe>(text).ok(),
    };
    match scenario.map(|p| p.graph.scenario) {
        Some(Scenario::FlexibleArm) => {
            let cfg: ArmConfig = deserialize(text, file)?;
            validate_in(file, text, |f| cfg.validate(f))?;
            Ok(AnyConfig::FlexibleArm(Box::new(cfg)))
        }
        // A wheelchair file, or one whose [graph] is broken: the wheelchair parser names the key.
        _ => parse(text, file).map(|c| AnyConfig::Wheelchair(Box::new(c))),
    }
}

/// What validating `text` (either scenario, an overlay resolved as [`parse_any`] does) checks:
/// for every key a range check covers, in check order, the key as errors name it
/// (`plant.rate_hz`, `plant.initial_pose[0]`, `processes.mpc.backoff_ms`) and what the check
/// expects ("a number in [1, 10000]"). The reference pages are generated from it, so a range is
/// written once, in the check. An invalid `text` gives its error.
pub fn checked_ranges(text: &str, file: &str) -> Result<Vec<(String, String)>, ConfigError> {
    validate::recording(|| parse_any(text, file).map(|_| ()))
}

/// The compiled-in default scenario, parsed and validated.
pub fn default_wheelchair() -> WheelchairConfig {
    match parse(DEFAULT_WHEELCHAIR, DEFAULT_NAME) {
        Ok(c) => c,
        // The shipped file is checked by a unit test; this cannot happen in a released binary.
        Err(e) => unreachable!("compiled-in default config is invalid: {e}"),
    }
}

#[cfg(test)]
mod tests;
