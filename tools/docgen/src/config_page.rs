//! `config.md`: every key of both graphs' configs, one table per section. Types and doc
//! comments come from the schema's source (syn), ranges from the validation's own record
//! ([`stack_config::checked_ranges`]) over every shipped config, defaults from serde (a key
//! removed from a shipped config, the config deserialised and serialised again).

mod defaults;

use crate::source::{Field, Items, Kind, SerdeDefault, cell, head};
use crate::{DocError, header};
use defaults::Shipped;
use std::collections::BTreeMap;
use std::path::Path;

/// The schema's source files.
const SOURCES: &[&str] = &[
    "config/src/schema.rs",
    "config/src/arm.rs",
    "config/src/odrive.rs",
    "config/src/realtime.rs",
    "model/src/wheelchair.rs",
    "model/src/arm.rs",
];

/// Per key (indices dropped, `processes.NAME.`), what the checks expect: (index, expectation).
type Ranges = BTreeMap<String, Vec<(Option<String>, String)>>;

/// One graph's schema and shipped files.
struct Graph {
    title: &'static str,
    root: &'static str,
    base: &'static str,
    shipped: Vec<Shipped>,
    ranges: Ranges,
}

/// The page.
pub fn config_page(root: &Path) -> Result<String, DocError> {
    let items = Items::parse(root, SOURCES)?;
    let (wheelchair, arm) = graphs(root)?;
    let mut out = header(
        "Config reference",
        "the schema in `config/src/` and `model/src/` and the shipped `config/*.toml`",
    );
    out.push_str(
        "Every key of a graph config, one table per section. **Type**: the TOML value (a list \
         with its length when fixed). **Unit**: from the key's suffix or its doc comment. \
         **Range**: what the validation checks (recorded from `stack_config::checked_ranges` over \
         every shipped config and the probes of `tools/docgen/probes/`, which set the optional keys \
         no shipped config sets; a check across keys, such as `mpc.u_max_nm <= \
         plant.torque_limit_nm`, is not listed); \"any\" when no check covers the key. \
         **Default**: what serde fills in when the key is absent; \"required\" keys must be in \
         their table, shown with the value the base config ships.\n\n",
    );
    for g in [&wheelchair, &arm] {
        graph_section(&items, g, &mut out)?;
    }
    Ok(out)
}

/// The shipped configs of each graph, with their recorded ranges.
fn graphs(root: &Path) -> Result<(Graph, Graph), DocError> {
    let mut wheelchair = Graph {
        title: "Wheelchair graph (`[graph] scenario = \"wheelchair\"`)",
        root: "WheelchairConfig",
        base: "wheelchair.toml",
        shipped: Vec::new(),
        ranges: Ranges::new(),
    };
    let mut arm = Graph {
        title: "Flexible-arm graph (`[graph] scenario = \"flexible-arm\"`)",
        root: "ArmConfig",
        base: "flexible_arm.toml",
        shipped: Vec::new(),
        ranges: Ranges::new(),
    };
    let probes = defaults::probes(root)?;
    for (s, probe) in defaults::shipped(root)?
        .into_iter()
        .map(|s| (s, false))
        .chain(probes.into_iter().map(|s| (s, true)))
    {
        let g = if s.arm { &mut arm } else { &mut wheelchair };
        for (key, expected) in &s.checks {
            let (base, index) = normalise(key);
            let seen = g.ranges.entry(base).or_default();
            if !seen.contains(&(index.clone(), expected.clone())) {
                seen.push((index, expected.clone()));
            }
        }
        if !probe {
            g.shipped.push(s);
        }
    }
    // The base first: defaults and shipped values are read from it when it has the key.
    for g in [&mut wheelchair, &mut arm] {
        let base = g.base;
        g.shipped.sort_by_key(|s| (s.name != base, s.name.clone()));
    }
    Ok((wheelchair, arm))
}

/// A checked key as the tables name it: indices dropped (a trailing one kept apart), a
/// process's name replaced by `NAME`.
fn normalise(key: &str) -> (String, Option<String>) {
    let mut base = String::new();
    let mut index = None;
    let mut rest = key;
    while let Some(open) = rest.find('[') {
        base.push_str(&rest[..open]);
        let close = rest[open..].find(']').map_or(rest.len(), |c| open + c + 1);
        let idx = &rest[open..close];
        rest = &rest[close..];
        index = rest.is_empty().then(|| idx.to_string());
    }
    base.push_str(rest);
    let mut segs: Vec<&str> = base.split('.').collect();
    if segs.len() >= 3 && segs[0] == "processes" {
        segs[1] = "NAME";
    }
    (segs.join("."), index)
}

/// A table of the page: its TOML header and rows.
struct Section {
    header: String,
    doc: String,
    rows: Vec<[String; 6]>,
}

/// How a field nests (the struct's name for a table).
enum Nest {
    /// A value.
    Leaf,
    /// A table of type `name`.
    Table(String),
    /// An array of tables.
    Array(String),
    /// A table of tables by name.
    Map(String),
}

fn nest(items: &Items, ty: &syn::Type) -> Nest {
    let Some((name, args)) = head(ty) else {
        return Nest::Leaf;
    };
    let is_struct = |t: &syn::Type| -> Option<String> {
        let (n, _) = head(t)?;
        items.fields(&n).map(|_| n)
    };
    match (name.as_str(), args.as_slice()) {
        ("Option" | "Box", [t]) => nest(items, t),
        ("Vec", [t]) => is_struct(t).map_or(Nest::Leaf, Nest::Array),
        ("BTreeMap" | "HashMap", [_, t]) => is_struct(t).map_or(Nest::Leaf, Nest::Map),
        _ if items.fields(&name).is_some() => Nest::Table(name),
        _ => Nest::Leaf,
    }
}

/// One graph: its top-level tables, then each section depth first.
fn graph_section(items: &Items, g: &Graph, out: &mut String) -> Result<(), DocError> {
    let file = items
        .get(g.root)
        .map(|i| i.file.clone())
        .unwrap_or_default();
    let names: Vec<String> = g.shipped.iter().map(|s| format!("`{}`", s.name)).collect();
    out.push_str(&format!(
        "## {}\n\nRoot type `{}` (`{file}`); base config `config/{}`; ranges recorded over {}.\n\n",
        g.title,
        g.root,
        g.base,
        names.join(", ")
    ));
    let mut sections = Vec::new();
    walk(items, g, g.root, "", "Top-level tables", &mut sections)?;
    for s in sections.iter().filter(|s| !s.rows.is_empty()) {
        out.push_str(&format!("### {}\n\n", s.header));
        if !s.doc.is_empty() {
            out.push_str(&format!("{}\n\n", s.doc));
        }
        out.push_str("| Key | Type | Unit | Range | Default | Description |\n");
        out.push_str("|---|---|---|---|---|---|\n");
        for r in &s.rows {
            let cells: Vec<String> = r.iter().map(|c| cell(c)).collect();
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        out.push('\n');
    }
    Ok(())
}

/// Appends the section of struct `ty` at dotted `path` and, after it, its subsections.
fn walk(
    items: &Items,
    g: &Graph,
    ty: &str,
    path: &str,
    title: &str,
    out: &mut Vec<Section>,
) -> Result<(), DocError> {
    let fields = items.fields(ty).ok_or_else(|| DocError::Missing {
        file: SOURCES.join(", "),
        what: format!("struct {ty}"),
    })?;
    let doc = items.get(ty).map(|i| i.doc.clone()).unwrap_or_default();
    let at = out.len();
    out.push(Section {
        header: title.to_string(),
        doc,
        rows: Vec::new(),
    });
    let mut subs = Vec::new();
    rows(items, g, fields, path, &mut out[at].rows, &mut subs)?;
    for (sub, sub_path, sub_title) in subs {
        walk(items, g, &sub, &sub_path, &sub_title, out)?;
    }
    Ok(())
}

/// The rows of `fields` at `path`; the nested tables go to `subs` as (type, path, header).
fn rows(
    items: &Items,
    g: &Graph,
    fields: &[Field],
    path: &str,
    rows: &mut Vec<[String; 6]>,
    subs: &mut Vec<(String, String, String)>,
) -> Result<(), DocError> {
    for f in fields.iter().filter(|f| !f.skip) {
        let key = if path.is_empty() {
            f.key.clone()
        } else {
            format!("{path}.{}", f.key)
        };
        let kind = nest(items, &f.ty);
        if f.flatten
            && let Nest::Table(t) = &kind
            && let Some(inner) = items.fields(t)
        {
            self::rows(items, g, inner, path, rows, subs)?;
            continue;
        }
        let leaf = matches!(kind, Nest::Leaf);
        let ty = match kind {
            Nest::Leaf => toml_type(items, &f.ty),
            Nest::Table(t) => {
                subs.push((t, key.clone(), format!("`[{key}]`")));
                format!("table `[{key}]`")
            }
            Nest::Array(t) => {
                subs.push((t, key.clone(), format!("`[[{key}]]`")));
                format!("array of tables `[[{key}]]`")
            }
            Nest::Map(t) => {
                let p = format!("{key}.NAME");
                subs.push((t, p.clone(), format!("`[{p}]`")));
                format!("tables `[{p}]`")
            }
        };
        rows.push([
            format!("`{}`", f.key),
            ty,
            if leaf {
                unit(&f.key, &f.doc)
            } else {
                String::new()
            },
            if leaf {
                range(items, g, &key, &f.ty)
            } else {
                String::new()
            },
            default(g, &key, f, leaf)?,
            f.doc.clone(),
        ]);
    }
    Ok(())
}

/// The TOML type of a leaf.
fn toml_type(items: &Items, ty: &syn::Type) -> String {
    if let syn::Type::Array(a) = ty {
        return format!(
            "list of {} {}",
            crate::source::array_len(&a.len),
            toml_type(items, &a.elem)
        );
    }
    let Some((name, args)) = head(ty) else {
        return crate::source::rust_type(ty);
    };
    match (name.as_str(), args.as_slice()) {
        ("Option", [t]) => format!("{}, optional", toml_type(items, t)),
        ("Vec", [t]) => format!("list of {}", toml_type(items, t)),
        ("String" | "PathBuf", _) => "string".into(),
        _ => match items.get(&name).map(|i| &i.kind) {
            Some(Kind::Enum { .. }) => "enum (string)".into(),
            _ => name,
        },
    }
}

/// The enum variants of a leaf's type, as serde names them.
fn variants(items: &Items, ty: &syn::Type) -> Option<String> {
    let (name, args) = head(ty)?;
    if name == "Option" {
        return variants(items, args.first()?);
    }
    match &items.get(&name)?.kind {
        Kind::Enum { variants, .. } => Some(
            variants
                .iter()
                .map(|v| format!("`\"{}\"`", v.0))
                .collect::<Vec<_>>()
                .join(", "),
        ),
        Kind::Struct(_) => None,
    }
}

/// What the checks expect of `key`.
fn range(items: &Items, g: &Graph, key: &str, ty: &syn::Type) -> String {
    let Some(seen) = g.ranges.get(key) else {
        return variants(items, ty).unwrap_or_else(|| "any".into());
    };
    let mut parts: Vec<String> = seen
        .iter()
        .filter(|(i, _)| i.is_none())
        .map(|(_, e)| e.clone())
        .collect();
    let indexed: Vec<&(Option<String>, String)> =
        seen.iter().filter(|(i, _)| i.is_some()).collect();
    if let Some((_, first)) = indexed.first() {
        if indexed.iter().all(|(_, e)| e == first) {
            parts.push(format!("each: {first}"));
        } else {
            for (i, e) in &indexed {
                parts.push(format!("{}: {e}", i.as_deref().unwrap_or("")));
            }
        }
    }
    parts.join("; ")
}

/// The unit of a key: its suffix, else a ", unit" in its doc comment.
fn unit(key: &str, doc: &str) -> String {
    const SUFFIX: &[(&str, &str)] = &[
        ("_mps2", "m/s²"),
        ("_radps2", "rad/s²"),
        ("_radps", "rad/s"),
        ("_nmps", "N m/s"),
        ("_mps3", "m/s³"),
        ("_mps", "m/s"),
        ("_hz", "Hz"),
        ("_ms", "ms"),
        ("_us", "µs"),
        ("_s", "s"),
        ("_nm", "N m"),
        ("_deg", "deg"),
        ("_rad", "rad"),
        ("_kg", "kg"),
        ("_m", "m"),
    ];
    if let Some((_, u)) = SUFFIX.iter().find(|(s, _)| key.ends_with(s)) {
        return (*u).to_string();
    }
    const UNITS: &[&str] = &[
        "N m s^2/rad",
        "N m s/rad",
        "N m/rad",
        "N m",
        "m/s^2",
        "rad/s^2",
        "m/s",
        "rad/s",
        "Hz",
        "ms",
        "µs",
        "baud",
        "degrees",
        "bytes",
        "rad",
        "kg m²",
        "kg",
        "s",
        "m",
    ];
    for u in UNITS {
        let pat = format!(", {u}");
        for (i, _) in doc.match_indices(&pat) {
            let next = doc[i + pat.len()..].chars().next();
            if next.is_none_or(|c| ".;,( )".contains(c)) {
                return (*u).to_string();
            }
        }
    }
    String::new()
}

/// The default column: serde's default, or "required" with the shipped value.
fn default(g: &Graph, key: &str, f: &Field, leaf: bool) -> Result<String, DocError> {
    match f.default {
        SerdeDefault::Default => defaults::serde_default(g.root, &g.shipped, key),
        SerdeDefault::Required if !leaf => Ok("required".into()),
        SerdeDefault::Required => Ok(match defaults::shipped_value(&g.shipped, key) {
            Some((file, v)) if file == g.base => format!("required; shipped: `{v}`"),
            Some((file, v)) => format!("required; shipped in `{file}`: `{v}`"),
            None => "required".into(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checked_keys_drop_indices_and_process_names() {
        assert_eq!(normalise("plant.rate_hz"), ("plant.rate_hz".into(), None));
        assert_eq!(
            normalise("plant.initial_pose[2]"),
            ("plant.initial_pose".into(), Some("[2]".into()))
        );
        assert_eq!(
            normalise("world.obstacles[0].radius_m"),
            ("world.obstacles.radius_m".into(), None)
        );
        assert_eq!(
            normalise("processes.mpc.realtime.spin_us"),
            ("processes.NAME.realtime.spin_us".into(), None)
        );
    }

    #[test]
    fn units_come_from_the_suffix_or_the_doc() {
        assert_eq!(unit("rate_hz", ""), "Hz");
        assert_eq!(unit("decel_mps2", ""), "m/s²");
        assert_eq!(
            unit("brake_damping", "Brake torque, N m s/rad."),
            "N m s/rad"
        );
        assert_eq!(unit("baud", "Line rate, baud (8N1)."), "baud");
        assert_eq!(unit("source", "Where commands come from, scripted."), "");
    }
}
