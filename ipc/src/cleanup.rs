//! Removal of the iceoryx2 resources that a dead process left behind.
//!
//! A process killed with SIGKILL cannot release its node, ports and shared memory. iceoryx2 marks
//! such a node *dead* (its owner process is gone); the launcher calls [`remove_dead_nodes`] at
//! start-up and after every child's death, before it restarts anything, so stale resources from
//! a crash never break a new run.

use crate::names::GraphId;
use iceoryx2::prelude::*;

/// What a cleanup pass found.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct CleanupReport {
    /// Nodes still alive.
    pub alive: usize,
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Dead nodes whose removal failed (another process cleaning, or permissions).
    pub failed: usize,
}

/// Removes the stale resources of every dead node of `graph`.
pub fn remove_dead_nodes(graph: &GraphId) -> CleanupReport {
    let config = graph.iceoryx_config();
    let mut report = CleanupReport::default();
    let mut dead = Vec::new();
    let listed = Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive += 1,
            NodeState::Dead(view) => dead.push(view),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => report.failed += 1,
        }
        CallbackProgression::Continue
    });
    if listed.is_err() {
        // No node directory yet: nothing to clean.
        return report;
    }
    for view in dead {
        match view.try_remove_stale_resources() {
            Ok(()) => report.removed += 1,
            Err(_) => report.failed += 1,
        }
    }
    report
}

/// Files that belong to `graph`: shared memory in `/dev/shm` with its prefix and any file under its
/// root directory. Empty after a clean stop; tests assert that.
pub fn leftover_files(graph: &GraphId) -> Vec<String> {
    let mut found = Vec::new();
    let prefix = graph.file_prefix();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                found.push(format!("/dev/shm/{name}"));
            }
        }
    }
    collect_files(std::path::Path::new(&graph.root), &prefix, &mut found);
    found
}

fn collect_files(dir: &std::path::Path, prefix: &str, found: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        if path.is_dir() {
            collect_files(&path, prefix, found);
        } else if e.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path.display().to_string());
        }
    }
}

/// Takes the group and other permission bits off every file of `graph` (iceoryx2 creates its
/// global management segment readable and writable by everyone, by design; the graph's own
/// processes all run as this user). Returns how many files it changed.
pub fn restrict_permissions(graph: &GraphId) -> usize {
    use std::os::unix::fs::PermissionsExt;
    leftover_files(graph)
        .iter()
        .filter(|f| {
            std::fs::metadata(f).is_ok_and(|m| m.permissions().mode() & 0o077 != 0)
                && std::fs::metadata(f)
                    .map(|m| m.permissions().mode() & 0o700)
                    .and_then(|owner| {
                        std::fs::set_permissions(f, std::fs::Permissions::from_mode(owner))
                    })
                    .is_ok()
        })
        .count()
}

/// Files of `graph` that a user other than the owner may read or write.
pub fn shared_files(graph: &GraphId) -> Vec<String> {
    use std::os::unix::fs::PermissionsExt;
    leftover_files(graph)
        .into_iter()
        .filter(|f| std::fs::metadata(f).is_ok_and(|m| m.permissions().mode() & 0o077 != 0))
        .collect()
}

/// Removes the graph's persistent global management segment (iceoryx2's node counter, which
/// outlives its nodes by design) once no node of the graph is alive, so a stopped graph leaves no
/// shared memory behind. Returns false if live nodes remain (then nothing is removed).
pub fn remove_global_segment_if_idle(graph: &GraphId) -> bool {
    let report = remove_dead_nodes(graph);
    if report.alive > 0 {
        return false;
    }
    let config = graph.iceoryx_config();
    // SAFETY: no node of this graph instance (its own prefix and root) is alive, checked above.
    let _ = unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) };
    true
}

/// Deletes every file of `graph` (its /dev/shm segments and the files under its root) once no
/// node of it is alive; returns how many were deleted, or None if live nodes remain. This is the
/// last resort after [`remove_dead_nodes`]: a process killed in the middle of creating or
/// dropping its node can leave a node iceoryx2 reports as undefined, or dead without details,
/// whose files its own cleanup cannot remove. With no live node the instance is ours alone.
pub fn purge_if_idle(graph: &GraphId) -> Option<usize> {
    if remove_dead_nodes(graph).alive > 0 {
        return None;
    }
    let files = leftover_files(graph);
    Some(
        files
            .iter()
            .filter(|f| std::fs::remove_file(f).is_ok())
            .count(),
    )
}
