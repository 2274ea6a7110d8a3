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

/// What a process has used of the CPU since it started: the user and system time of all its
/// threads (those that ended included) and the context switches of the threads it has now.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CpuUse {
    /// User + system time, s (the kernel counts it in clock ticks, 10 ms here).
    pub cpu_s: f64,
    /// Voluntary context switches: the thread slept or waited (a loop's wake-ups).
    pub voluntary: u64,
    /// Involuntary context switches: the scheduler preempted the thread.
    pub involuntary: u64,
}

/// The CPU use of `pid`, while it is alive (None for a zombie or a process that is gone).
pub fn cpu_use(pid: i32) -> Option<CpuUse> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat[stat.rfind(')')? + 1..].split_whitespace().collect();
    if matches!(fields.first(), Some(&"Z") | Some(&"X") | None) {
        return None;
    }
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<u64>().ok());
    // After the comm: state, ppid, pgrp, session, tty_nr, tpgid, flags, minflt, cminflt,
    // majflt, cmajflt, utime, stime (proc(5)).
    let (utime, stime) = (ticks(11)?, ticks(12)?);
    // SAFETY: sysconf takes a constant and returns a number.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let mut cpu = CpuUse {
        cpu_s: (utime + stime) as f64 / hz,
        ..CpuUse::default()
    };
    if let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for t in tasks.flatten() {
            let Ok(status) = std::fs::read_to_string(t.path().join("status")) else {
                continue;
            };
            for line in status.lines() {
                let count = |key: &str| {
                    line.strip_prefix(key)
                        .and_then(|v| v.trim().parse::<u64>().ok())
                        .unwrap_or(0)
                };
                cpu.voluntary += count("voluntary_ctxt_switches:");
                cpu.involuntary += count("nonvoluntary_ctxt_switches:");
            }
        }
    }
    Some(cpu)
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

/// A signal [`signal`] could not send.
#[derive(Debug, thiserror::Error)]
#[error("signal {sig} to pid {pid}: {source}")]
pub struct SignalError {
    pub sig: i32,
    pub pid: i32,
    #[source]
    pub source: std::io::Error,
}

/// Sends `sig` to `pid`; the error names both.
pub fn signal(pid: i32, sig: i32) -> Result<(), SignalError> {
    // SAFETY: kill(2) takes plain integers; a wrong pid is an error return, not undefined
    // behaviour.
    if unsafe { libc::kill(pid, sig) } == 0 {
        Ok(())
    } else {
        Err(SignalError {
            sig,
            pid,
            source: std::io::Error::last_os_error(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_child_uses_cpu_and_a_sleeping_one_wakes_up() {
        let mut busy = std::process::Command::new("sh")
            .args(["-c", "while :; do :; done"])
            .spawn()
            .unwrap();
        let mut sleeper = std::process::Command::new("sh")
            .args(["-c", "while :; do sleep 0.01; done"])
            .spawn()
            .unwrap();
        let (b, s) = (busy.id() as i32, sleeper.id() as i32);
        let (b0, s0) = (cpu_use(b).unwrap(), cpu_use(s).unwrap());
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let (b1, s1) = (cpu_use(b).unwrap(), cpu_use(s).unwrap());
        for c in [&mut busy, &mut sleeper] {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        // The spinning shell used most of a core on a machine that may be busy; the sleeping
        // one almost none, but it woke up (its shell waits for each `sleep` child).
        assert!(b1.cpu_s - b0.cpu_s > 0.3, "{b0:?} {b1:?}");
        assert!(s1.cpu_s - s0.cpu_s < b1.cpu_s - b0.cpu_s, "{s0:?} {s1:?}");
        assert!(s1.voluntary > s0.voluntary, "{s0:?} {s1:?}");
        assert!(cpu_use(b).is_none(), "a reaped process has no CPU use");
    }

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
