//! The real-time settings of a process's loop thread (`[processes.NAME.realtime]`), applied by
//! [`crate::Loop::new`] on the thread that runs the loop, before its first tick: memory locking
//! for the whole process, then the thread's CPU affinity, then its scheduling policy and
//! priority. Threads the process started before (the mpc's solver) keep the defaults; threads
//! started after inherit the loop thread's settings. What the kernel then reports is read back
//! and published in every stats sample ([`stack_ipc::RealtimeGot`]).
//!
//! A setting the system refuses (EPERM without the privilege, EINVAL for a CPU that does not
//! exist, ENOMEM over `RLIMIT_MEMLOCK`) is a warning naming the setting, or, under
//! `required = true`, an error that ends the process at start (exit 2).

use stack_config::{RealtimeSpec, RtPolicy};
use stack_ipc::RealtimeGot;

/// The loop thread's name for process `name`: `NAME-loop`, the name cut to 10 bytes so that the
/// whole fits the kernel's 15 (what `top -H`, `ps -L` and `/proc/PID/task/TID/comm` show).
pub fn thread_name(name: &str) -> String {
    let mut cut = name.len().min(10);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    format!("{}-loop", &name[..cut])
}

/// Names the calling thread `name` (at most 15 bytes; longer names are cut). Naming the main
/// thread also renames the process (its `comm`).
pub fn name_this_thread(name: &str) {
    let mut bytes: Vec<u8> = name.bytes().filter(|&b| b != 0).take(15).collect();
    bytes.push(0);
    // SAFETY: `bytes` is NUL-terminated and at most 16 bytes; pthread_self() is this thread.
    unsafe {
        libc::pthread_setname_np(libc::pthread_self(), bytes.as_ptr().cast());
    }
}

/// The calling thread's id.
pub fn this_tid() -> u32 {
    // SAFETY: gettid has no arguments and cannot fail.
    unsafe { libc::syscall(libc::SYS_gettid) as u32 }
}

/// What applying a spec did: what the kernel reports now and the warnings for refused settings.
#[derive(Debug, Clone)]
pub struct Applied {
    /// The read-back.
    pub got: RealtimeGot,
    /// One line per refused setting, naming its key.
    pub warnings: Vec<String>,
}

/// A refused setting under `required = true`: the process does not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} (required = true in {key})", .refused.join("; "))]
pub struct RealtimeError {
    /// The spec's key, `processes.NAME.realtime`.
    pub key: String,
    /// One line per refused setting, naming its key (the warnings [`Applied`] would carry).
    pub refused: Vec<String>,
}

/// Applies `spec` (None: nothing asked, only the read-back) of process `name` to the calling
/// thread. Refused settings are warnings, or an error naming the first one when the spec
/// says `required = true`.
pub fn apply(spec: Option<&RealtimeSpec>, name: &str) -> Result<Applied, RealtimeError> {
    let key = format!("processes.{name}.realtime");
    let mut warnings = Vec::new();
    let mut refused = 0u8;
    let mut locked = false;
    if let Some(spec) = spec {
        // A loop thread wakes at its deadline, not up to 50 µs later (the default slack of a
        // SCHED_OTHER thread; real-time threads have none).
        // SAFETY: PR_SET_TIMERSLACK takes one integer argument.
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
        if spec.mlockall {
            // SAFETY: mlockall only takes flags.
            if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
                locked = true;
            } else {
                refused |= RealtimeGot::REFUSED_MLOCK;
                warnings.push(format!(
                    "{key}.mlockall: mlockall(MCL_CURRENT | MCL_FUTURE) refused: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
        if !spec.cpus.is_empty()
            && let Err(e) = set_affinity(&spec.cpus)
        {
            refused |= RealtimeGot::REFUSED_CPUS;
            warnings.push(format!("{key}.cpus: CPUs {:?} refused: {e}", spec.cpus));
        }
        let (policy, priority) = match spec.policy {
            RtPolicy::Other => (libc::SCHED_OTHER, 0),
            RtPolicy::Fifo => (libc::SCHED_FIFO, spec.priority as i32),
            RtPolicy::Rr => (libc::SCHED_RR, spec.priority as i32),
        };
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, policy, &param) } != 0 {
            refused |= RealtimeGot::REFUSED_POLICY;
            warnings.push(format!(
                "{key}.policy: {} priority {} refused: {}",
                spec.policy.sched_name(),
                spec.priority,
                std::io::Error::last_os_error()
            ));
        }
        if spec.required && !warnings.is_empty() {
            return Err(RealtimeError {
                key,
                refused: warnings,
            });
        }
    }
    Ok(Applied {
        got: read_back(locked, refused),
        warnings,
    })
}

fn set_affinity(cpus: &[u32]) -> Result<(), std::io::Error> {
    // SAFETY: an all-zero cpu_set_t is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        if c as usize >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
        }
        // SAFETY: c < CPU_SETSIZE (checked above).
        unsafe { libc::CPU_SET(c as usize, &mut set) };
    }
    // SAFETY: pid 0 is the calling thread; `set` is a valid cpu_set_t of the size given.
    let r = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The calling thread's scheduling and affinity as the kernel reports them.
fn read_back(locked: bool, refused: u8) -> RealtimeGot {
    // SAFETY: pid 0 is the calling thread.
    let policy = unsafe { libc::sched_getscheduler(0) };
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `param` is writable.
    unsafe { libc::sched_getparam(0, &mut param) };
    // SAFETY: an all-zero cpu_set_t is a valid buffer.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: pid 0 is the calling thread; `set` is writable and of the size given.
    let ok =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    let mut cpus = 0u64;
    if ok == 0 {
        for i in 0..64 {
            // SAFETY: i < CPU_SETSIZE.
            if unsafe { libc::CPU_ISSET(i, &set) } {
                cpus |= 1 << i;
            }
        }
    }
    RealtimeGot {
        policy: RealtimeGot::policy_code(policy),
        priority: param.sched_priority.clamp(0, 255) as u8,
        locked: locked as u8,
        refused,
        tid: this_tid(),
        cpus,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    fn spec(policy: RtPolicy, priority: u32, cpus: Vec<u32>, required: bool) -> RealtimeSpec {
        RealtimeSpec {
            policy,
            priority,
            cpus,
            mlockall: false,
            spin_us: 0,
            required,
        }
    }

    /// `chrt -p TID` / `taskset -p TID` (util-linux), the read-back from outside the process.
    fn tool(cmd: &str, tid: u32) -> Option<String> {
        let out = Command::new(cmd).arg("-p").arg(tid.to_string()).output();
        match out {
            Ok(o) if o.status.success() => Some(String::from_utf8_lossy(&o.stdout).into_owned()),
            _ => {
                eprintln!("skipped the `{cmd} -p` read-back: {cmd} not usable here");
                None
            }
        }
    }

    #[test]
    fn names_fit_the_kernel_limit() {
        assert_eq!(thread_name("dac"), "dac-loop");
        assert_eq!(thread_name("classifier"), "classifier-loop");
        assert_eq!(thread_name("a_very_long_process_name"), "a_very_lon-loop");
        assert!(thread_name("a_very_long_process_name").len() <= 15);
    }

    #[test]
    fn fifo_priority_cpu_and_name_read_back_from_outside() {
        let got = std::thread::spawn(|| {
            name_this_thread(&thread_name("rtdac"));
            let mut s = spec(RtPolicy::Fifo, 17, vec![0], false);
            s.mlockall = true;
            let a = apply(Some(&s), "rtdac").expect("not required");
            let tid = a.got.tid;
            let comm =
                std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).unwrap_or_default();
            let chrt = tool("chrt", tid);
            let taskset = tool("taskset", tid);
            let vmlck = std::fs::read_to_string("/proc/self/status")
                .unwrap_or_default()
                .lines()
                .find(|l| l.starts_with("VmLck:"))
                .map(|l| l.to_string())
                .unwrap_or_default();
            // SAFETY: undoes this test's mlockall for the other tests of the binary.
            unsafe { libc::munlockall() };
            (a, comm, chrt, taskset, vmlck)
        })
        .join()
        .unwrap();
        let (a, comm, chrt, taskset, vmlck) = got;
        assert_eq!(comm.trim(), "rtdac-loop");
        if a.got.refused & RealtimeGot::REFUSED_POLICY == 0 {
            assert_eq!(a.got.policy_name(), Some("fifo"), "{a:?}");
            assert_eq!(a.got.priority, 17);
            if let Some(c) = chrt {
                assert!(c.contains("SCHED_FIFO"), "{c}");
                assert!(c.contains("priority: 17"), "{c}");
            }
        } else {
            // Without the privilege: the warning names the setting and the thread kept
            // SCHED_OTHER, as the kernel says too.
            eprintln!("SCHED_FIFO refused here: {:?}", a.warnings);
            assert!(a.warnings[0].starts_with("processes.rtdac.realtime.policy: SCHED_FIFO"));
            assert_eq!(a.got.policy_name(), Some("other"));
            if let Some(c) = chrt {
                assert!(c.contains("SCHED_OTHER"), "{c}");
            }
        }
        assert_eq!(a.got.cpu_list(), vec![0], "{a:?}");
        if let Some(t) = taskset {
            assert!(t.trim_end().ends_with(": 1"), "{t}");
        }
        if a.got.locked == 1 {
            let kb: u64 = vmlck
                .split_whitespace()
                .nth(1)
                .and_then(|v| v.parse().ok())
                .unwrap_or(0);
            assert!(kb > 0, "mlockall succeeded but {vmlck}");
        }
    }

    #[test]
    fn a_cpu_that_does_not_exist_is_a_warning_or_a_start_up_error() {
        // SAFETY: sysconf only reads.
        let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
        assert!(online < 1000, "this test needs fewer than 1000 CPUs");
        std::thread::spawn(|| {
            let before = read_back(false, 0).cpus;
            let a = apply(Some(&spec(RtPolicy::Other, 0, vec![1000], false)), "dac").unwrap();
            assert_eq!(a.warnings.len(), 1, "{:?}", a.warnings);
            assert!(
                a.warnings[0].starts_with("processes.dac.realtime.cpus: CPUs [1000] refused: "),
                "{}",
                a.warnings[0]
            );
            assert_eq!(a.got.refused_names(), vec!["cpus"]);
            assert_eq!(a.got.cpus, before, "a refused affinity leaves the old one");
            let e = apply(Some(&spec(RtPolicy::Other, 0, vec![1000], true)), "dac")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("processes.dac.realtime.cpus: "), "{e}");
            assert!(
                e.ends_with("(required = true in processes.dac.realtime)"),
                "{e}"
            );
            // Negative control: CPU 0 exists, nothing is refused, required or not.
            let ok = apply(Some(&spec(RtPolicy::Other, 0, vec![0], true)), "dac").unwrap();
            assert!(ok.warnings.is_empty(), "{:?}", ok.warnings);
            assert_eq!(ok.got.cpu_list(), vec![0]);
            assert_eq!(ok.got.refused, 0);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn nothing_asked_changes_nothing() {
        std::thread::spawn(|| {
            let before = read_back(false, 0);
            let a = apply(None, "dac").unwrap();
            assert!(a.warnings.is_empty());
            assert_eq!(a.got, before);
        })
        .join()
        .unwrap();
    }
}
