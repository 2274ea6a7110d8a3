//! The processes of a running graph, seen from outside: the children of a launcher by their
//! `--name` and the graph's epoch from their command line ([`stack_shell::procs`] reads them).

use std::collections::BTreeMap;

pub use stack_shell::procs::{alive, signal};

/// A child of the launcher: its pid and command line.
#[derive(Debug, Clone)]
pub struct Child {
    /// Process id.
    pub pid: i32,
    /// `--name` (the process name of the graph config).
    pub name: String,
    /// `--epoch-ns`, if given.
    pub epoch_ns: Option<u64>,
}

/// The live children of `launcher` that carry a `--name`, by that name (every `stack fault`
/// run finds the graph's processes through it).
pub fn children(launcher: i32) -> BTreeMap<String, Child> {
    stack_shell::procs::list()
        .into_iter()
        .filter(|p| p.ppid == launcher)
        .filter_map(|p| {
            let name = p.value("--name")?.to_string();
            let epoch_ns = p.value("--epoch-ns").and_then(|v| v.parse().ok());
            Some((
                name.clone(),
                Child {
                    pid: p.pid,
                    name,
                    epoch_ns,
                },
            ))
        })
        .collect()
}
