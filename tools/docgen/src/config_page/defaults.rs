//! The shipped configs as documents, and serde's defaults read back from them: a key removed
//! from a config that has it, the config deserialised into its schema and serialised again.

use crate::DocError;
use serde::Deserialize;
use stack_config::{AnyConfig, ArmConfig, WheelchairConfig};
use std::path::Path;
use toml::Value;

/// One shipped config, resolved (an overlay with its bases merged in).
pub(super) struct Shipped {
    /// File name in `config/`.
    pub name: String,
    /// A flexible-arm graph.
    pub arm: bool,
    /// The merged document.
    pub table: toml::Table,
    /// What its validation checked ([`stack_config::checked_ranges`]).
    pub checks: Vec<(String, String)>,
}

/// Every `config/*.toml`, sorted by name.
pub(super) fn shipped(root: &Path) -> Result<Vec<Shipped>, DocError> {
    configs(root, "config")
}

/// The probes: overlays of shipped configs that set the optional keys no shipped config sets
/// (`tools/docgen/probes/*.toml`), so that their checks run and record what they expect. They
/// count for the ranges only, never for defaults or shipped values.
pub(super) fn probes(root: &Path) -> Result<Vec<Shipped>, DocError> {
    configs(root, "tools/docgen/probes")
}

/// Every `*.toml` of `folder` (relative to `root`) but `Cargo.toml`, sorted by name, resolved
/// and validated with its checks recorded.
fn configs(root: &Path, folder: &str) -> Result<Vec<Shipped>, DocError> {
    let dir = root.join(folder);
    let read_err = |e: std::io::Error| DocError::Read {
        file: format!("{folder}/"),
        reason: e.to_string(),
    };
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .map_err(read_err)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| p.file_name().is_some_and(|n| n != "Cargo.toml"))
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for path in paths {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let file = path.display().to_string();
        let err = |e: stack_config::ConfigError| DocError::Config {
            file: format!("{folder}/{name}"),
            reason: e.to_string(),
        };
        let text = std::fs::read_to_string(&path).map_err(|e| DocError::Read {
            file: format!("{folder}/{name}"),
            reason: e.to_string(),
        })?;
        let arm = matches!(
            stack_config::parse_any(&text, &file).map_err(err)?,
            AnyConfig::FlexibleArm(_)
        );
        let checks = stack_config::checked_ranges(&text, &file).map_err(err)?;
        let table = stack_config::overlay::resolve_text(&text, &file)
            .map_err(err)?
            .table;
        out.push(Shipped {
            name,
            arm,
            table,
            checks,
        });
    }
    Ok(out)
}

/// One step of a concrete path into a document.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// The first concrete path to dotted `segs` in `v` (`NAME` matches any key of a table, an
/// array any of its elements); with `table`, the path must end on a table.
fn find(v: &Value, segs: &[&str], table: bool, at: Vec<Step>) -> Option<Vec<Step>> {
    let with = |s: Step| {
        let mut p = at.clone();
        p.push(s);
        p
    };
    match (v, segs.first()) {
        (Value::Array(a), _) if !segs.is_empty() || table => a
            .iter()
            .enumerate()
            .find_map(|(i, e)| find(e, segs, table, with(Step::Index(i)))),
        (_, None) => (!table || v.is_table()).then_some(at),
        (Value::Table(t), Some(&"NAME")) => t
            .iter()
            .find_map(|(k, e)| find(e, &segs[1..], table, with(Step::Key(k.clone())))),
        (Value::Table(t), Some(s)) => find(
            t.get(*s)?,
            &segs[1..],
            table,
            with(Step::Key(s.to_string())),
        ),
        _ => None,
    }
}

fn get<'a>(v: &'a Value, path: &[Step]) -> Option<&'a Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get(k.as_str()),
        Step::Index(i) => v.get(*i),
    })
}

fn get_mut<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get_mut(k.as_str()),
        Step::Index(i) => v.get_mut(*i),
    })
}

/// A value as TOML writes it on one line.
pub(super) fn inline(v: &Value) -> String {
    match v {
        Value::Array(a) => {
            let parts: Vec<String> = a.iter().map(inline).collect();
            format!("[{}]", parts.join(", "))
        }
        Value::Table(t) if t.is_empty() => "{}".into(),
        Value::Table(t) => {
            let parts: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect();
            format!("{{ {} }}", parts.join(", "))
        }
        other => other.to_string(),
    }
}

/// `table` deserialised into the schema `root` and serialised again.
fn round_trip(root: &str, name: &str, table: toml::Table) -> Result<Value, DocError> {
    let err = |reason: String| DocError::Config {
        file: format!("config/{name}"),
        reason,
    };
    let doc = Value::Table(table);
    match root {
        "ArmConfig" => ArmConfig::deserialize(doc)
            .map_err(|e| err(e.to_string()))
            .and_then(|c| Value::try_from(&c).map_err(|e| err(e.to_string()))),
        _ => WheelchairConfig::deserialize(doc)
            .map_err(|e| err(e.to_string()))
            .and_then(|c| Value::try_from(&c).map_err(|e| err(e.to_string()))),
    }
}

/// serde's default of dotted `key` (of schema `root`): removed from the first shipped config
/// that has it, or read from the first that has its table without it.
pub(super) fn serde_default(
    root: &str,
    shipped: &[Shipped],
    key: &str,
) -> Result<String, DocError> {
    let segs: Vec<&str> = key.split('.').collect();
    let Some((last, parent)) = segs.split_last() else {
        return Ok(String::new());
    };
    for s in shipped {
        let mut doc = Value::Table(s.table.clone());
        let Some(mut path) = find(&doc, parent, true, Vec::new()) else {
            continue;
        };
        if let Some(Value::Table(t)) = get_mut(&mut doc, &path) {
            t.remove(*last);
        }
        let Value::Table(table) = doc else { continue };
        let back = round_trip(root, &s.name, table)?;
        path.push(Step::Key(last.to_string()));
        return Ok(match get(&back, &path) {
            Some(v) => format!("`{}`", inline(v)),
            None => "absent".into(),
        });
    }
    // No shipped config has the table: the base with the table empty (when its other keys
    // default too).
    if let Some(s) = shipped.first() {
        let mut table = s.table.clone();
        let mut at = &mut table;
        for seg in parent {
            let next = at
                .entry(seg.to_string())
                .or_insert_with(|| Value::Table(toml::Table::new()));
            let Value::Table(t) = next else { break };
            at = t;
        }
        if let Ok(back) = round_trip(root, &s.name, table) {
            let path: Vec<Step> = segs.iter().map(|k| Step::Key(k.to_string())).collect();
            return Ok(match get(&back, &path) {
                Some(v) => format!("`{}`", inline(v)),
                None => "absent".into(),
            });
        }
    }
    Ok("defaulted (no shipped config has its table)".into())
}

/// The value of dotted `key` in the first shipped config that has it, with that config's name.
pub(super) fn shipped_value(shipped: &[Shipped], key: &str) -> Option<(String, String)> {
    let segs: Vec<&str> = key.split('.').collect();
    shipped.iter().find_map(|s| {
        let doc = Value::Table(s.table.clone());
        let path = find(&doc, &segs, false, Vec::new())?;
        get(&doc, &path).map(|v| (s.name.clone(), inline(v)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_match_any_process_and_any_array_element() {
        let doc: toml::Table = toml::from_str(
            "[processes.a]\nbinary = \"x\"\n[processes.b.realtime]\npolicy = \"fifo\"\n\
             [[world.obstacles]]\nx_m = 1.0\n",
        )
        .unwrap();
        let doc = Value::Table(doc);
        let p = find(&doc, &["processes", "NAME", "realtime"], true, Vec::new()).unwrap();
        assert_eq!(inline(get(&doc, &p).unwrap()), "{ policy = \"fifo\" }");
        let p = find(&doc, &["world", "obstacles"], true, Vec::new()).unwrap();
        assert_eq!(inline(get(&doc, &p).unwrap()), "{ x_m = 1.0 }");
        let p = find(&doc, &["world", "obstacles", "x_m"], false, Vec::new()).unwrap();
        assert_eq!(inline(get(&doc, &p).unwrap()), "1.0");
        assert!(find(&doc, &["processes", "NAME", "args"], false, Vec::new()).is_none());
    }
}
