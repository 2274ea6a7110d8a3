//! Config overlays: a file may say `extends = "base.toml"` and give only what differs.
//!
//! [`resolve`] reads a file and, when it has `extends`, its base (a path relative to the
//! overlay's own directory, or absolute), recursively, and merges them: tables merge key by key,
//! everything else (numbers, strings, arrays, arrays of tables) is replaced whole by the overlay.
//! An overlay's top-level `unset = ["processes.plant", "bmi.script"]` removes those dotted keys
//! of its base before the merge (a process the variant does not run, a list it replaces by
//! none). The result remembers, for every leaf key, the file that set it ([`Resolved::origin`]),
//! so `stack config show` can print it and an error found in the merged config names the file
//! that holds the key. A missing base, a cycle, an `unset` key the base lacks and a malformed
//! `extends` / `unset` are one-line [`ConfigError`]s naming the file and the key.

use crate::ConfigError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How deep `extends` may chain (a guard against runaway chains that are not cycles).
pub const MAX_DEPTH: usize = 16;

/// A config file with its bases merged in.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The merged document, without `extends` and `unset`.
    pub table: toml::Table,
    /// For every leaf (a value that is not a table), its dotted key and the file that set it.
    pub origin: BTreeMap<String, String>,
    /// The chain of files, the farthest base first, the file asked for last.
    pub files: Vec<String>,
    /// The dotted keys each overlay removed, with the overlay's name.
    pub unset: Vec<(String, String)>,
    texts: BTreeMap<String, String>,
}

/// Reads `path` and its bases.
pub fn resolve(path: &Path) -> Result<Resolved, ConfigError> {
    let (text, file) = read(path)?;
    resolve_text(&text, &file)
}

/// The text of the config at `path` and its name in errors.
pub(crate) fn read(path: &Path) -> Result<(String, String), ConfigError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, file)),
        Err(e) => Err(ConfigError::Io {
            file,
            reason: e.to_string(),
        }),
    }
}

/// Resolves `text`, read from the file named `file` (its bases are looked up beside it).
pub fn resolve_text(text: &str, file: &str) -> Result<Resolved, ConfigError> {
    let mut chain = Vec::new();
    resolve_in(text, file, &mut chain)
}

fn canonical(file: &str) -> PathBuf {
    std::fs::canonicalize(file).unwrap_or_else(|_| PathBuf::from(file))
}

fn resolve_in(text: &str, file: &str, chain: &mut Vec<PathBuf>) -> Result<Resolved, ConfigError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| syntax_error(file, text, &e))?;
    let extends = table.remove("extends");
    let unset = table.remove("unset");
    let Some(extends) = extends else {
        if unset.is_some() {
            return Err(ConfigError::invalid(
                file,
                "unset",
                "`unset` only in a file that has `extends` (it removes keys of the base)",
                "no `extends`",
            ));
        }
        let mut origin = BTreeMap::new();
        leaves(&table, "", file, &mut origin);
        return Ok(Resolved {
            table,
            origin,
            files: vec![file.to_string()],
            unset: Vec::new(),
            texts: BTreeMap::from([(file.to_string(), text.to_string())]),
        });
    };
    let toml::Value::String(base) = extends else {
        return Err(ConfigError::invalid(
            file,
            "extends",
            "a file name in quotes (the base config)",
            extends.type_str(),
        ));
    };
    let unset = unset_keys(file, unset)?;
    let here = canonical(file);
    chain.push(here);
    if chain.len() > MAX_DEPTH {
        return Err(ConfigError::invalid(
            file,
            "extends",
            format!("at most {MAX_DEPTH} files in a chain of bases"),
            chain.len(),
        ));
    }
    let (base_text, base_file) = read_base(file, &base, chain)?;
    let mut resolved = resolve_in(&base_text, &base_file, chain)?;
    chain.pop();
    for key in &unset {
        if !remove(&mut resolved.table, key) {
            return Err(ConfigError::invalid(
                file,
                "unset",
                format!("keys that {base_file} has"),
                format!("\"{key}\""),
            ));
        }
        let prefix = format!("{key}.");
        resolved.origin.retain(|k, _| {
            k != key && !k.starts_with(&prefix) && !k.starts_with(&format!("{key}["))
        });
        resolved.unset.push((key.clone(), file.to_string()));
    }
    merge(&mut resolved.table, table, "", file, &mut resolved.origin);
    resolved.files.push(file.to_string());
    resolved.texts.insert(file.to_string(), text.to_string());
    Ok(resolved)
}

/// The dotted keys of an overlay's `unset` (none without one).
fn unset_keys(file: &str, unset: Option<toml::Value>) -> Result<Vec<String>, ConfigError> {
    match unset {
        None => Ok(Vec::new()),
        Some(toml::Value::Array(a)) => a
            .into_iter()
            .enumerate()
            .map(|(i, v)| match v {
                toml::Value::String(s) if !s.is_empty() => Ok(s),
                other => Err(ConfigError::invalid(
                    file,
                    format!("unset[{i}]"),
                    "a dotted key in quotes",
                    other,
                )),
            })
            .collect(),
        Some(other) => Err(ConfigError::invalid(
            file,
            "unset",
            "an array of dotted keys",
            other.type_str(),
        )),
    }
}

/// The text and name of the base `base` that `file` extends (beside it, or absolute); an
/// error when it cannot be read or is already in the `chain` (a cycle).
fn read_base(file: &str, base: &str, chain: &[PathBuf]) -> Result<(String, String), ConfigError> {
    let base_path = match Path::new(file).parent() {
        Some(dir) if Path::new(base).is_relative() => dir.join(base),
        _ => PathBuf::from(base),
    };
    let base_file = base_path.display().to_string();
    let text = std::fs::read_to_string(&base_path).map_err(|e| {
        ConfigError::invalid(
            file,
            "extends",
            "a readable base config",
            format!("\"{base}\" ({base_file}: {e})"),
        )
    })?;
    if chain.contains(&canonical(&base_file)) {
        return Err(ConfigError::invalid(
            file,
            "extends",
            "a base that does not lead back to this file",
            format!("a cycle through \"{base}\""),
        ));
    }
    Ok((text, base_file))
}

/// Removes the dotted `key`; false when it is not there.
fn remove(table: &mut toml::Table, key: &str) -> bool {
    match key.split_once('.') {
        None => table.remove(key).is_some(),
        Some((head, rest)) => match table.get_mut(head) {
            Some(toml::Value::Table(t)) => remove(t, rest),
            _ => false,
        },
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Every leaf of `t` as set by `file`.
fn leaves(t: &toml::Table, prefix: &str, file: &str, origin: &mut BTreeMap<String, String>) {
    for (k, v) in t {
        let key = join(prefix, k);
        match v {
            toml::Value::Table(sub) => leaves(sub, &key, file, origin),
            _ => {
                origin.insert(key, file.to_string());
            }
        }
    }
}

/// `over` merged into `base`: tables key by key, the rest replaced.
fn merge(
    base: &mut toml::Table,
    over: toml::Table,
    prefix: &str,
    file: &str,
    origin: &mut BTreeMap<String, String>,
) {
    for (k, v) in over {
        let key = join(prefix, &k);
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o, &key, file, origin),
            (_, v) => {
                // Whatever the base had at this key (a table's leaves too) is replaced.
                let sub = format!("{key}.");
                origin.retain(|o, _| o != &key && !o.starts_with(&sub));
                match &v {
                    toml::Value::Table(t) => leaves(t, &key, file, origin),
                    _ => {
                        origin.insert(key, file.to_string());
                    }
                }
                base.insert(k, v);
            }
        }
    }
}

fn line_at(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn syntax_error(file: &str, text: &str, e: &toml::de::Error) -> ConfigError {
    ConfigError::Parse {
        file: file.to_string(),
        line: e.span().map(|s| line_at(text, s.start)).unwrap_or(0),
        key: "<root>".to_string(),
        message: e
            .message()
            .lines()
            .next()
            .unwrap_or("invalid")
            .trim()
            .to_string(),
    }
}

impl Resolved {
    /// Whether any base was merged in (the file has `extends`).
    pub fn is_overlay(&self) -> bool {
        self.files.len() > 1
    }

    /// The file asked for.
    pub fn file(&self) -> &str {
        self.files.last().map(String::as_str).unwrap_or("")
    }

    /// The file that set `key` (a dotted key as the errors name it, `a.b[2].c` included), or
    /// the one asked for when no file did.
    pub fn origin_of(&self, key: &str) -> &str {
        let mut k = key;
        loop {
            if let Some(f) = self.origin.get(k) {
                return f;
            }
            match k.rfind(['.', '[']) {
                Some(i) => k = &k[..i],
                None => return self.file(),
            }
        }
    }

    /// The merged document as TOML text, without comments or provenance.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).unwrap_or_default()
    }

    /// `err` (found in the merged config, named after [`Resolved::file`]) naming the file that
    /// holds its key, with that file's line where the key stands.
    pub fn attribute(&self, err: ConfigError) -> ConfigError {
        if !self.is_overlay() {
            return err;
        }
        match err {
            ConfigError::Invalid {
                key,
                expected,
                found,
                ..
            } => ConfigError::Invalid {
                file: self.origin_of(&key).to_string(),
                key,
                expected,
                found,
            },
            ConfigError::Parse { key, message, .. } => {
                let file = self.origin_of(&key).to_string();
                let line = self
                    .texts
                    .get(&file)
                    .map(|t| line_of_key(t, &key))
                    .unwrap_or(0);
                ConfigError::Parse {
                    file,
                    line,
                    key,
                    message,
                }
            }
            e => e,
        }
    }

    /// The resolved config, one `key = value` a line under its table, each with the file that
    /// set it (`stack config show`). Valid TOML: the provenance is in comments.
    pub fn show(&self) -> String {
        let mut out = String::new();
        out.push_str(&format!("# {}\n", self.file()));
        if self.is_overlay() {
            out.push_str(&format!(
                "# chain (base first): {}\n",
                self.files.join(" <- ")
            ));
        }
        for (k, f) in &self.unset {
            out.push_str(&format!("# unset {k} (by {f})\n"));
        }
        self.show_table(&self.table, "", &mut out);
        out
    }

    fn show_table(&self, t: &toml::Table, prefix: &str, out: &mut String) {
        let plain: Vec<_> = t.iter().filter(|(_, v)| !v.is_table()).collect();
        if !plain.is_empty() || prefix.is_empty() {
            if !prefix.is_empty() {
                out.push_str(&format!("\n[{prefix}]\n"));
            }
            let width = plain
                .iter()
                .map(|(k, v)| k.len() + inline(v).len())
                .max()
                .unwrap_or(0);
            for (k, v) in plain {
                let line = format!("{} = {}", toml_key(k), inline(v));
                let from = self.origin_of(&join(prefix, k));
                out.push_str(&format!("{line:<w$}  # {from}\n", w = width + 3));
            }
        }
        for (k, v) in t {
            if let toml::Value::Table(sub) = v {
                self.show_table(sub, &join(prefix, &toml_key(k)), out);
            }
        }
    }
}

/// A key as TOML writes it (bare when it can be).
fn toml_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

/// A value on one line (inline tables for tables inside arrays).
fn inline(v: &toml::Value) -> String {
    v.to_string()
}

/// The line of `key`'s last segment in `text` under its table header (0 when not found).
fn line_of_key(text: &str, key: &str) -> usize {
    let plain: String = key
        .split('.')
        .map(|s| s.split('[').next().unwrap_or(s))
        .collect::<Vec<_>>()
        .join(".");
    let (table, leaf) = match plain.rsplit_once('.') {
        Some((t, l)) => (t.to_string(), l.to_string()),
        None => (String::new(), plain.clone()),
    };
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if let Some(h) = l.strip_prefix("[[").and_then(|h| h.strip_suffix("]]")) {
            current = h.trim().to_string();
        } else if let Some(h) = l.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            current = h.trim().to_string();
        } else if let Some((k, _)) = l.split_once('=') {
            let k = k.trim();
            if (current == table && k == leaf) || (current.is_empty() && k == plain) {
                return i + 1;
            }
        }
        if current == plain {
            return i + 1;
        }
    }
    0
}
