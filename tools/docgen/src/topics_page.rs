//! `topics.md`: every topic of the wire contract ([`stack_ipc::topics`]) with its quality of
//! service, the nodes that read and write it ([`stack_scenario::wheelchair_wiring`]), and its
//! sample type's fields with their doc comments (syn over the IPC crate's sources).

use crate::source::Items;
use crate::types::{Vocabulary, anchor, type_sections};
use crate::{DocError, header};
use std::path::Path;

/// The IPC crate's sample sources.
const SOURCES: &[&str] = &[
    "ipc/src/samples.rs",
    "ipc/src/safety.rs",
    "ipc/src/stats.rs",
];

/// The page.
pub fn topics_page(root: &Path) -> Result<String, DocError> {
    let items = Items::parse(root, SOURCES)?;
    let topics = stack_ipc::topics();
    let wiring = stack_scenario::wheelchair_wiring();
    let mut out = header(
        "Topic reference",
        "`stack_ipc::topics()`, the nodes' `READS` / `WRITES` \
         (`stack_scenario::wheelchair_wiring()`) and `ipc/src/{samples,safety,stats}.rs`",
    );
    out.push_str(
        "Every topic of the graph: the service name after the instance prefix, its sample \
         type, the sample's size, the subscriber buffer of an ordinary reader and of the \
         recorder, the history a late subscriber gets, how many publishers may hold it, whether \
         `stack fault` may corrupt it, and which nodes of the wheelchair graph write and read \
         it (the processes outside the node contract, such as the launcher reading `stats`, \
         are not listed).\n\n",
    );
    out.push_str(
        "| Topic | Sample | Size (bytes) | Buffer | Record buffer | History | Max publishers \
         | Fault-injectable | Written by | Read by |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for t in &topics {
        let by = |f: fn(&stack_ipc::Wiring) -> &'static [&'static str]| {
            let names: Vec<&str> = wiring
                .iter()
                .filter(|w| f(w).contains(&t.name))
                .map(|w| w.name)
                .collect();
            if names.is_empty() {
                "—".to_string()
            } else {
                names.join(", ")
            }
        };
        out.push_str(&format!(
            "| `{}` | [`{}`](#{}) | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            t.name,
            t.sample,
            anchor(t.sample),
            t.size_bytes,
            t.buffer,
            t.record_buffer,
            t.history,
            t.max_publishers,
            if t.injectable { "yes" } else { "no" },
            by(|w| w.writes),
            by(|w| w.reads),
        ));
    }
    out.push_str("\n## Sample types\n\n");
    let roots: Vec<&str> = topics.iter().map(|t| t.sample).collect();
    for r in &roots {
        if items.fields(r).is_none() {
            return Err(DocError::Missing {
                file: SOURCES.join(", "),
                what: format!("struct {r}"),
            });
        }
    }
    out.push_str(&type_sections(&items, &roots, &[], Vocabulary::Rust, 3));
    Ok(out.trim_end().to_string() + "\n")
}
