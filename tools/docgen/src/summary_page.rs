//! `summary-json.md`: the fields of `stack launch --summary-json`'s document and of `stack
//! simulate`'s output, with their JSON types and doc comments (syn over the structs that
//! serialise them).

use crate::source::Items;
use crate::types::{Vocabulary, type_sections};
use crate::{DocError, header};
use std::path::Path;

/// The structs' sources.
const SOURCES: &[&str] = &[
    "processes/launcher/src/summary.rs",
    "processes/launcher/src/studies.rs",
    "processes/scenario/src/lib.rs",
    "ipc/src/samples.rs",
];

/// The page.
pub fn summary_json_page(root: &Path) -> Result<String, DocError> {
    let items = Items::parse(root, SOURCES)?;
    for r in ["Summary", "ScenarioReport", "ArmSimulateReport"] {
        if items.fields(r).is_none() {
            return Err(DocError::Missing {
                file: SOURCES.join(", "),
                what: format!("struct {r}"),
            });
        }
    }
    let mut out = header(
        "JSON output reference",
        "`processes/launcher/src/summary.rs`, `processes/launcher/src/studies.rs` and \
         `processes/scenario/src/lib.rs`",
    );
    out.push_str(
        "## `stack launch --summary-json FILE`\n\nThe run summary, one JSON object (the \
         summary `stack launch` prints, for scripts). Its root is `Summary`.\n\n",
    );
    let launch = type_sections(&items, &["Summary"], &[], Vocabulary::Json, 3);
    out.push_str(&launch);
    out.push_str(
        "## `stack simulate`\n\nThe scenario on a simulated clock, printed as one JSON object \
         on stdout: `ScenarioReport` for a wheelchair config (the keys it shares with the \
         summary mean the same), `ArmSimulateReport` for a flexible-arm config. Types already \
         described above are linked, not repeated.\n\n",
    );
    let seen: Vec<String> = launch
        .lines()
        .filter_map(|l| l.strip_prefix("### `"))
        .filter_map(|l| l.strip_suffix('`'))
        .map(str::to_string)
        .collect();
    out.push_str(&type_sections(
        &items,
        &["ScenarioReport", "ArmSimulateReport"],
        &seen,
        Vocabulary::Json,
        3,
    ));
    Ok(out.trim_end().to_string() + "\n")
}
