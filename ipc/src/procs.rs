//! The processes of this machine seen from outside through `/proc`: each one's pid, parent and
//! command line, read by the flags of the process argument contract (`stack_shell::ProcessArgs`), so a
//! launcher, a fault injector or a test can find a graph's processes by `--name` or
//! `--instance` without asking them, and a subscriber can tell who sent a sample
//! ([`crate::origin`]). A process that ends while it is read is left out.

/// One process: its id, its parent's and its command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Proc {
    /// Process id.
    pub pid: i32,
    /// Parent process id.
    pub ppid: i32,
    /// The command line, program first.
    pub args: Vec<String>,
}

impl Proc {
    /// The word after `flag` on the command line (`--name dac` gives `dac`).
    pub fn value(&self, flag: &str) -> Option<&str> {
        self.args
            .iter()
            .position(|a| a == flag)
            .and_then(|i| self.args.get(i + 1))
            .map(String::as_str)
    }

    /// Whether the program is `binary` (by its file name; a path or the bare name).
    pub fn is(&self, binary: &str) -> bool {
        self.args
            .first()
            .is_some_and(|a| a == binary || a.rsplit('/').next().is_some_and(|file| file == binary))
    }
}

/// The state letter and parent of `pid` from `/proc/PID/stat` (`pid (comm) state ppid ...`:
/// comm may hold spaces and parentheses, so the fields are read after the last `)`).
fn stat(pid: i32) -> Option<(String, i32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let mut rest = stat[stat.rfind(')')? + 1..].split_whitespace();
    let state = rest.next()?.to_string();
    let ppid = rest.next()?.parse().ok()?;
    Some((state, ppid))
}

/// The parent of `pid`, while it is alive.
pub fn parent(pid: i32) -> Option<i32> {
    stat(pid)
        .filter(|(state, _)| state != "Z" && state != "X")
        .map(|(_, ppid)| ppid)
}

/// The command line of `pid`, program first (empty when it cannot be read).
pub fn cmdline(pid: i32) -> Vec<String> {
    let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return Vec::new();
    };
    let mut args: Vec<String> = cmd
        .split(|&b| b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    if args.last().is_some_and(String::is_empty) {
        args.pop();
    }
    args
}

/// Every live process whose command line can be read (a zombie has none and is left out).
pub fn list() -> Vec<Proc> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Some((state, ppid)) = stat(pid) else {
            continue;
        };
        if state == "Z" || state == "X" {
            continue;
        }
        let args = cmdline(pid);
        if !args.is_empty() {
            out.push(Proc { pid, ppid, args });
        }
    }
    out
}

/// True while `pid` exists and is not a zombie.
pub fn alive(pid: i32) -> bool {
    stat(pid).is_some_and(|(state, _)| state != "Z" && state != "X")
}

/// Sends `sig` to `pid`; the error names both.
pub fn signal(pid: i32, sig: i32) -> Result<(), String> {
    // SAFETY: kill(2) takes plain integers; a wrong pid is an error return, not undefined
    // behaviour.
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
    fn a_child_is_listed_with_its_flags_until_it_ends() {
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
        let pid = child.id() as i32;
        let mut found = None;
        for _ in 0..500 {
            found = list().into_iter().find(|p| p.pid == pid);
            if found.as_ref().is_some_and(|p| p.value("--name").is_some()) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        let found = found.expect("the child is listed");
        assert_eq!(found.ppid, me);
        assert!(found.is("sh") || found.is("/bin/sh"), "{:?}", found.args);
        assert!(!found.is("s"), "a prefix of the name is not the name");
        assert_eq!(found.value("--name"), Some("probe"));
        assert_eq!(found.value("--epoch-ns"), Some("42"));
        assert_eq!(found.value("--instance"), None);
        assert!(alive(pid));
        signal(pid, libc::SIGKILL).unwrap();
        child.wait().unwrap();
        assert!(!alive(pid));
        assert!(
            list().iter().all(|p| p.pid != pid),
            "a reaped child is gone"
        );
        assert!(signal(pid, 0).is_err());
    }
}
