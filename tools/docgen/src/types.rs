//! Field tables of structs and the types they contain, for the pages that document data (the
//! topics' samples, the JSON documents).

use crate::source::{Items, Kind, cell, head, rust_type};

/// How a page names a field's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Vocabulary {
    /// As Rust writes it (`[f64; MAX_STATE]`).
    Rust,
    /// As JSON holds it (`array of 3 number`).
    Json,
}

/// A field's type in `vocab`.
pub(crate) fn type_text(items: &Items, ty: &syn::Type, vocab: Vocabulary) -> String {
    if vocab == Vocabulary::Rust {
        return format!("`{}`", rust_type(ty));
    }
    if let syn::Type::Array(a) = ty {
        let n = crate::source::array_len(&a.len);
        return format!("array of {n} {}", type_text(items, &a.elem, vocab));
    }
    if let syn::Type::Tuple(t) = ty {
        let parts: Vec<String> = t.elems.iter().map(|e| type_text(items, e, vocab)).collect();
        return format!("array [{}]", parts.join(", "));
    }
    let Some((name, args)) = head(ty) else {
        return rust_type(ty);
    };
    match (name.as_str(), args.as_slice()) {
        ("Option", [t]) => format!("{} or null", type_text(items, t, vocab)),
        ("Vec", [t]) => format!("array of {}", type_text(items, t, vocab)),
        ("BTreeMap" | "HashMap", [_, t]) => {
            format!("object: name → {}", type_text(items, t, vocab))
        }
        ("f64" | "f32", _) => "number".into(),
        ("u8" | "u16" | "u32" | "u64" | "usize" | "i8" | "i16" | "i32" | "i64", _) => {
            "integer".into()
        }
        ("bool", _) => "boolean".into(),
        ("String", _) => "string".into(),
        _ => match items.get(&name).map(|i| &i.kind) {
            Some(Kind::Struct(_)) => format!("object [`{name}`](#{})", anchor(&name)),
            Some(Kind::Enum {
                variants,
                untagged: true,
            }) => {
                let parts: Vec<String> = variants
                    .iter()
                    .filter_map(|v| v.2.as_ref().map(|t| type_text(items, t, vocab)))
                    .collect();
                parts.join(" or ")
            }
            Some(Kind::Enum { variants, .. }) => {
                let parts: Vec<String> =
                    variants.iter().map(|v| format!("`\"{}\"`", v.0)).collect();
                format!("string: {}", parts.join(", "))
            }
            None => format!("`{name}`"),
        },
    }
}

/// The Markdown anchor of a type's heading (`### \`Name\``).
pub(crate) fn anchor(name: &str) -> String {
    name.to_lowercase()
}

/// The struct types a field type names (through Option, Vec, arrays, maps, untagged enums).
fn named(items: &Items, ty: &syn::Type, out: &mut Vec<String>) {
    if let syn::Type::Array(a) = ty {
        return named(items, &a.elem, out);
    }
    let Some((name, args)) = head(ty) else { return };
    for a in args {
        named(items, a, out);
    }
    match items.get(&name).map(|i| &i.kind) {
        Some(Kind::Struct(_)) => out.push(name),
        Some(Kind::Enum { variants, .. }) => {
            for t in variants.iter().filter_map(|v| v.2.as_ref()) {
                named(items, t, out);
            }
        }
        None => {}
    }
}

/// A section per struct of `roots` and, after them, per struct they contain (each once, not
/// those in `skip`), at heading `level`.
pub(crate) fn type_sections(
    items: &Items,
    roots: &[&str],
    skip: &[String],
    vocab: Vocabulary,
    level: usize,
) -> String {
    let mut todo: Vec<String> = roots.iter().map(|r| r.to_string()).collect();
    let mut done: Vec<String> = skip.to_vec();
    let mut out = String::new();
    let mut i = 0;
    while i < todo.len() {
        let name = todo[i].clone();
        i += 1;
        if done.contains(&name) {
            continue;
        }
        done.push(name.clone());
        let Some(item) = items.get(&name) else {
            continue;
        };
        let Kind::Struct(fields) = &item.kind else {
            continue;
        };
        out.push_str(&format!(
            "{} `{name}`\n\n{}\n\n*Source: `{}`.*\n\n",
            "#".repeat(level),
            item.doc,
            item.file
        ));
        out.push_str("| Field | Type | Description |\n|---|---|---|\n");
        for f in fields.iter().filter(|f| !f.skip) {
            let mut doc = f.doc.clone();
            if f.skip_if {
                doc.push_str(" (Left out when empty.)");
            }
            out.push_str(&format!(
                "| `{}` | {} | {} |\n",
                f.key,
                cell(&type_text(items, &f.ty, vocab)),
                cell(doc.trim())
            ));
            named(items, &f.ty, &mut todo);
        }
        out.push('\n');
    }
    out
}
