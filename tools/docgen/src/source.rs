//! The Rust side of a page: structs and enums read with `syn` from the crates' source files,
//! with their doc comments and the serde attributes that change what a document holds.

use crate::DocError;
use std::collections::BTreeMap;
use std::path::Path;

/// How a field gets its value when the document lacks it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SerdeDefault {
    /// No `#[serde(default)]`: the key is required.
    Required,
    /// `#[serde(default)]` or `#[serde(default = "fn")]`.
    Default,
}

/// One named field of a struct, as serde sees it.
#[derive(Clone)]
pub struct Field {
    /// The key in the document (after `rename` / `rename_all`).
    pub key: String,
    /// The Rust type.
    pub ty: syn::Type,
    /// The doc comment, lines joined.
    pub doc: String,
    /// Required or defaulted.
    pub default: SerdeDefault,
    /// `#[serde(skip)]`: never in the document.
    pub skip: bool,
    /// `#[serde(skip_serializing_if = ...)]`: left out when empty.
    pub skip_if: bool,
    /// `#[serde(flatten)]`: its keys sit in the parent's table.
    pub flatten: bool,
}

/// A struct or an enum.
#[derive(Clone)]
pub enum Kind {
    /// Named fields.
    Struct(Vec<Field>),
    /// Variants as serde names them, with their docs and (for a newtype variant) the type.
    Enum {
        /// (serde name, doc, newtype payload).
        variants: Vec<(String, String, Option<syn::Type>)>,
        /// `#[serde(untagged)]`.
        untagged: bool,
    },
}

/// A type of the parsed sources.
#[derive(Clone)]
pub struct Item {
    /// Its doc comment.
    pub doc: String,
    /// What it is.
    pub kind: Kind,
    /// The source file, relative to the workspace.
    pub file: String,
}

/// The types of some source files, by name (the last one wins on a clash: the callers parse
/// files whose type names are distinct).
#[derive(Default)]
pub struct Items(pub BTreeMap<String, Item>);

impl Items {
    /// Parses `files` (relative to `root`).
    pub fn parse(root: &Path, files: &[&str]) -> Result<Self, DocError> {
        let mut items = Items::default();
        for f in files {
            let text = std::fs::read_to_string(root.join(f)).map_err(|e| DocError::Read {
                file: f.to_string(),
                reason: e.to_string(),
            })?;
            let ast = syn::parse_file(&text).map_err(|e| DocError::Rust {
                file: f.to_string(),
                reason: e.to_string(),
            })?;
            for it in &ast.items {
                items.add(it, f)?;
            }
        }
        Ok(items)
    }

    fn add(&mut self, it: &syn::Item, file: &str) -> Result<(), DocError> {
        let err = |reason: syn::Error| DocError::Rust {
            file: file.to_string(),
            reason: reason.to_string(),
        };
        let (name, item) = match it {
            syn::Item::Struct(s) => {
                let all = SerdeAttrs::of(&s.attrs).map_err(err)?;
                let mut fields = Vec::new();
                for f in &s.fields {
                    let Some(ident) = &f.ident else { continue };
                    let a = SerdeAttrs::of(&f.attrs).map_err(err)?;
                    let raw = ident.to_string();
                    let raw = raw.strip_prefix("r#").unwrap_or(&raw);
                    let key = a
                        .rename
                        .clone()
                        .unwrap_or_else(|| rename(raw, all.rename_all.as_deref()));
                    fields.push(Field {
                        key,
                        ty: f.ty.clone(),
                        doc: doc_of(&f.attrs),
                        default: if a.default || all.default {
                            SerdeDefault::Default
                        } else {
                            SerdeDefault::Required
                        },
                        skip: a.skip,
                        skip_if: a.skip_if,
                        flatten: a.flatten,
                    });
                }
                (
                    s.ident.to_string(),
                    (doc_of(&s.attrs), Kind::Struct(fields)),
                )
            }
            syn::Item::Enum(e) => {
                let all = SerdeAttrs::of(&e.attrs).map_err(err)?;
                let mut variants = Vec::new();
                for v in &e.variants {
                    let a = SerdeAttrs::of(&v.attrs).map_err(err)?;
                    let name = a
                        .rename
                        .clone()
                        .unwrap_or_else(|| rename(&v.ident.to_string(), all.rename_all.as_deref()));
                    let payload = match &v.fields {
                        syn::Fields::Unnamed(u) if u.unnamed.len() == 1 => {
                            Some(u.unnamed[0].ty.clone())
                        }
                        _ => None,
                    };
                    variants.push((name, doc_of(&v.attrs), payload));
                }
                let kind = Kind::Enum {
                    variants,
                    untagged: all.untagged,
                };
                (e.ident.to_string(), (doc_of(&e.attrs), kind))
            }
            _ => return Ok(()),
        };
        let (doc, kind) = item;
        self.0.insert(
            name,
            Item {
                doc,
                kind,
                file: file.to_string(),
            },
        );
        Ok(())
    }

    /// The item `name`.
    pub fn get(&self, name: &str) -> Option<&Item> {
        self.0.get(name)
    }

    /// The fields of struct `name`.
    pub fn fields(&self, name: &str) -> Option<&[Field]> {
        match &self.get(name)?.kind {
            Kind::Struct(f) => Some(f),
            Kind::Enum { .. } => None,
        }
    }
}

/// The serde attributes the pages care about.
#[derive(Debug, Default)]
struct SerdeAttrs {
    rename: Option<String>,
    rename_all: Option<String>,
    default: bool,
    skip: bool,
    skip_if: bool,
    flatten: bool,
    untagged: bool,
}

impl SerdeAttrs {
    fn of(attrs: &[syn::Attribute]) -> syn::Result<Self> {
        let mut a = SerdeAttrs::default();
        for attr in attrs.iter().filter(|x| x.path().is_ident("serde")) {
            attr.parse_nested_meta(|meta| {
                let word = meta
                    .path
                    .get_ident()
                    .map(|i| i.to_string())
                    .unwrap_or_default();
                let value = if meta.input.peek(syn::Token![=]) {
                    let lit: syn::Lit = meta.value()?.parse()?;
                    match lit {
                        syn::Lit::Str(s) => Some(s.value()),
                        _ => None,
                    }
                } else {
                    None
                };
                match word.as_str() {
                    "rename" => a.rename = value,
                    "rename_all" => a.rename_all = value,
                    "default" => a.default = true,
                    "skip" | "skip_serializing" => a.skip = true,
                    "skip_serializing_if" => a.skip_if = true,
                    "flatten" => a.flatten = true,
                    "untagged" => a.untagged = true,
                    _ => {}
                }
                Ok(())
            })?;
        }
        Ok(a)
    }
}

/// `name` (a field in snake_case or a variant in CamelCase) under serde's `rename_all` rule.
fn rename(name: &str, rule: Option<&str>) -> String {
    let words = || -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for part in name.split('_').filter(|p| !p.is_empty()) {
            let mut cur = String::new();
            for ch in part.chars() {
                if ch.is_uppercase() && !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                cur.extend(ch.to_lowercase());
            }
            out.push(cur);
        }
        out
    };
    match rule {
        Some("kebab-case") => words().join("-"),
        Some("snake_case") => words().join("_"),
        Some("lowercase") => name.to_lowercase(),
        Some("UPPERCASE") => name.to_uppercase(),
        Some("SCREAMING_SNAKE_CASE") => words().join("_").to_uppercase(),
        _ => name.to_string(),
    }
}

/// The doc comment of `attrs`, its lines joined by spaces (a blank line too: a table cell
/// holds one paragraph).
pub fn doc_of(attrs: &[syn::Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs {
        if let syn::Meta::NameValue(nv) = &a.meta
            && nv.path.is_ident("doc")
            && let syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) = &nv.value
        {
            let line = s.value();
            let line = line.trim();
            if !line.is_empty() {
                lines.push(line.to_string());
            }
        }
    }
    lines.join(" ")
}

/// The last path segment of a type and its generic arguments (`Option<Vec<f64>>` gives
/// ("Option", [Vec<f64>])).
pub fn head(ty: &syn::Type) -> Option<(String, Vec<&syn::Type>)> {
    let syn::Type::Path(p) = ty else { return None };
    let seg = p.path.segments.last()?;
    let args = match &seg.arguments {
        syn::PathArguments::AngleBracketed(a) => a
            .args
            .iter()
            .filter_map(|g| match g {
                syn::GenericArgument::Type(t) => Some(t),
                _ => None,
            })
            .collect(),
        _ => Vec::new(),
    };
    Some((seg.ident.to_string(), args))
}

/// The length of an array type as written (`3`, `MAX_STATE`, `EEG_CHANNELS * EEG_CHUNK`).
pub fn array_len(len: &syn::Expr) -> String {
    match len {
        syn::Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Int(i),
            ..
        }) => i.base10_digits().to_string(),
        syn::Expr::Path(p) => p
            .path
            .segments
            .last()
            .map(|s| s.ident.to_string())
            .unwrap_or_default(),
        syn::Expr::Binary(b) => {
            let op = match b.op {
                syn::BinOp::Mul(_) => "*",
                syn::BinOp::Add(_) => "+",
                _ => "?",
            };
            format!("{} {op} {}", array_len(&b.left), array_len(&b.right))
        }
        _ => "N".to_string(),
    }
}

/// A Rust type as it is written, without module paths (`[f64; MAX_STATE]`, `Option<u64>`).
pub fn rust_type(ty: &syn::Type) -> String {
    match ty {
        syn::Type::Array(a) => format!("[{}; {}]", rust_type(&a.elem), array_len(&a.len)),
        syn::Type::Tuple(t) => {
            let parts: Vec<String> = t.elems.iter().map(rust_type).collect();
            format!("({})", parts.join(", "))
        }
        syn::Type::Reference(r) => format!("&{}", rust_type(&r.elem)),
        _ => match head(ty) {
            Some((name, args)) if args.is_empty() => name,
            Some((name, args)) => {
                let parts: Vec<String> = args.into_iter().map(rust_type).collect();
                format!("{name}<{}>", parts.join(", "))
            }
            None => "?".to_string(),
        },
    }
}

/// `text` safe in a Markdown table cell.
pub fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_names_follow_rename_all() {
        assert_eq!(rename("MinimaxRt", Some("kebab-case")), "minimax-rt");
        assert_eq!(rename("OnFailure", Some("snake_case")), "on_failure");
        assert_eq!(rename("half_track", None), "half_track");
    }

    #[test]
    fn fields_carry_docs_renames_and_defaults() {
        let src = r#"
            /// A section.
            #[serde(deny_unknown_fields)]
            pub struct S {
                /// Mass, kg.
                #[serde(rename = "mass_kg")]
                pub mass: f64,
                /// Optional.
                #[serde(default = "one")]
                pub n: Option<[f64; 2]>,
            }
        "#;
        let file: syn::File = syn::parse_str(src).unwrap();
        let mut items = Items::default();
        for it in &file.items {
            items.add(it, "x.rs").unwrap();
        }
        let f = items.fields("S").unwrap();
        assert_eq!(f[0].key, "mass_kg");
        assert_eq!(f[0].doc, "Mass, kg.");
        assert_eq!(f[0].default, SerdeDefault::Required);
        assert_eq!(f[1].default, SerdeDefault::Default);
        assert_eq!(rust_type(&f[1].ty), "Option<[f64; 2]>");
        assert_eq!(items.get("S").unwrap().doc, "A section.");
    }
}
