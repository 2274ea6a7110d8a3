//! The processes of a running graph, seen from outside through `/proc`: the children of a
//! launcher by their `--name`, the graph's epoch from their command line, and signals to them.

use std::collections::BTreeMap;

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

fn value_after(args: &[String], flag: &str) -> Option<String> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

fn parent_of(pid: i32) -> Option<i32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // `pid (comm) state ppid ...`: comm may hold spaces, so read after the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

/// The live children of `launcher`, by process name (a zombie is not live).
pub fn children(launcher: i32) -> BTreeMap<String, Child> {
    let mut out = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        if parent_of(pid) != Some(launcher) || !alive(pid) {
            continue;
        }
        let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if let Some(name) = value_after(&args, "--name") {
            let epoch_ns = value_after(&args, "--epoch-ns").and_then(|v| v.parse().ok());
            out.insert(
                name.clone(),
                Child {
                    pid,
                    name,
                    epoch_ns,
                },
            );
        }
    }
    out
}

/// True while `pid` exists and is not a zombie.
pub fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat
            .rfind(')')
            .and_then(|i| stat[i + 1..].split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

/// Sends `sig` to `pid`.
pub fn signal(pid: i32, sig: i32) -> Result<(), String> {
    // SAFETY: kill(2) on a pid this tool found as a child of the graph it launched.
    if unsafe { libc::kill(pid, sig) } == 0 {
        Ok(())
    } else {
        Err(format!(
            "signal {sig} to pid {pid}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_its_own_children_by_name() {
        // `sh -c CMD ARG0 ARGS...`: the extra arguments only appear on its command line.
        let mut child = std::process::Command::new("sh")
            .args([
                "-c",
                "sleep 5; true",
                "sh",
                "--name",
                "probe",
                "--epoch-ns",
                "42",
            ])
            .spawn()
            .unwrap();
        let me = std::process::id() as i32;
        let mut found = None;
        for _ in 0..200 {
            found = children(me).remove("probe");
            if found.is_some() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        let found = found.expect("the child is listed");
        assert_eq!(found.pid, child.id() as i32);
        assert_eq!(found.epoch_ns, Some(42));
        assert!(alive(found.pid));
        signal(found.pid, libc::SIGKILL).unwrap();
        child.wait().unwrap();
        assert!(!alive(found.pid));
        assert!(signal(found.pid, 0).is_err());
    }
}
