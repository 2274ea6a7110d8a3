//! The book's commands use the shipped configs as a reader would, so their graphs take the
//! configs' fixed iceoryx2 instance names (`wheelchair`, `flexarm`, ...) in the default root. No
//! other test of the suite uses those names (every graph test has its own `t<tag>_<pid>`
//! instance, [`stack_tests::TestGraph`]), and cargo runs the test binaries one after another; what
//! can still collide is a second run of this harness (another checkout on the same machine) or a
//! graph someone launched by hand. The first waits on a lock of this user's; the second is found
//! before anything runs and named.

use std::os::unix::io::AsRawFd;
use std::path::Path;

/// A held lock on `<tmp>/stack-doc-examples-<uid>.lock`, released when dropped (with the file).
pub struct MachineLock {
    _file: std::fs::File,
}

/// Takes the lock, waiting (with a note) while another run of the harness holds it.
pub fn lock() -> std::io::Result<MachineLock> {
    // SAFETY: getuid(2) has no failure mode.
    let uid = unsafe { libc::getuid() };
    let path = std::env::temp_dir().join(format!("stack-doc-examples-{uid}.lock"));
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)?;
    let fd = file.as_raw_fd();
    // SAFETY: flock(2) on a file this function opened and keeps open.
    if unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        crate::harness::note(&format!(
            "waiting for {}: another run of the doc examples holds it",
            path.display()
        ));
        // SAFETY: as above, blocking this time.
        if unsafe { libc::flock(fd, libc::LOCK_EX) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(MachineLock { _file: file })
}

/// The `[ipc] instance` of every shipped config under `config/`.
pub fn shipped_instances(root: &Path) -> Vec<String> {
    let mut names = Vec::new();
    let Ok(entries) = std::fs::read_dir(root.join("config")) else {
        return names;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&p) else {
            continue;
        };
        let Ok(value) = text.parse::<toml::Table>() else {
            continue;
        };
        let inst = value.get("ipc").and_then(|i| i.get("instance"));
        if let Some(name) = inst.and_then(|v| v.as_str()) {
            names.push(name.to_string());
        }
    }
    names.sort();
    names.dedup();
    names
}

/// One line per shipped instance that has live nodes in the default root (a graph running now,
/// which the examples would collide with); dead nodes' leftovers are cleaned as `stack launch`
/// does.
pub fn running_graphs(root: &Path) -> Vec<String> {
    let default_root = stack_ipc::GraphId::default_root();
    let mut found = Vec::new();
    for name in shipped_instances(root) {
        let Ok(id) = stack_ipc::GraphId::new(&name, &default_root) else {
            continue;
        };
        let alive = stack_ipc::cleanup::remove_dead_nodes(&id).alive;
        if alive > 0 {
            found.push(format!(
                "instance `{name}` (root {default_root}) has {alive} live nodes: a graph is \
                 running that the examples would collide with; stop it (or wait) and run again"
            ));
        }
    }
    found
}
