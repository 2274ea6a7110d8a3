//! Who may publish what a process reads: the origin binding.
//!
//! Each topic of the graph has one publisher slot ([`crate::Topic::MAX_PUBLISHERS`]), held by
//! the process that owns it. That slot alone does not keep a foreign process off a topic: when
//! the owner dies, any process of the same user may take the free slot before the launcher
//! restarts the owner, and everything it sends would be applied. So a process the launcher
//! started reads only samples sent by the graph: by the launcher itself or by another process
//! it started. The launcher names itself to its children in [`ENV`]; every subscriber of the
//! process checks the origin of every sample it receives (iceoryx2 stamps each with the node id
//! of its sender, and that id carries the sender's pid) and refuses and counts the others
//! ([`crate::Subscriber::foreign`]). A command from outside the graph is never applied; the
//! reader's own watchdog then stops the robot as for a silent source.
//!
//! This is a guard against accidents and careless tools in one trust domain, not against an
//! attacker with the graph's user id: such a process can write the shared memory directly or
//! trace the graph's processes. Keeping other users out is the deployment's job (its own
//! service user and a private IPC root: `stack deploy --systemd`).

/// The environment variable in which the launcher hands its pid to the processes it starts.
pub const ENV: &str = "STACK_LAUNCHER_PID";

/// Why [`ENV`] does not name a launcher.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrustError {
    /// The value is not text.
    #[error("{ENV}: expected the launcher's process id, found {0:?}")]
    NotText(std::ffi::OsString),
    /// The value is not a positive integer.
    #[error("{ENV}: expected the launcher's process id (a positive integer), found {0:?}")]
    NotAPid(String),
}

/// Whose samples a process accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trust {
    /// Any publisher's (a process started by hand, an observer such as `stack top`).
    Any,
    /// Only those of the launcher with this pid and of the processes it started.
    Launcher(i32),
}

impl Trust {
    /// The trust of this process: [`Trust::Launcher`] with the pid in [`ENV`] when it is set
    /// (a process the launcher started), [`Trust::Any`] when it is not. A value that is not a
    /// pid is an error naming the variable.
    pub fn from_env() -> Result<Self, TrustError> {
        Self::parse(std::env::var_os(ENV))
    }

    /// [`Trust::from_env`] of the variable's value (None: not set).
    pub fn parse(value: Option<std::ffi::OsString>) -> Result<Self, TrustError> {
        let Some(value) = value else {
            return Ok(Self::Any);
        };
        match value.into_string() {
            Err(v) => Err(TrustError::NotText(v)),
            Ok(v) => match v.trim().parse::<i32>() {
                Ok(pid) if pid > 0 => Ok(Self::Launcher(pid)),
                _ => Err(TrustError::NotAPid(v)),
            },
        }
    }

    /// Whether a sample sent by process `pid` is accepted.
    pub fn accepts(self, pid: i32) -> bool {
        match self {
            Self::Any => true,
            Self::Launcher(launcher) => {
                pid == launcher || crate::procs::parent(pid) == Some(launcher)
            }
        }
    }
}

/// The samples a subscriber refused for their origin.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Foreign {
    /// How many, since the subscriber was made.
    pub count: u64,
    /// The pid of the last refused sender (0: none yet or unknown).
    pub last_pid: i32,
}

/// The origin decisions a subscriber has made, by sender node id: a sender is looked up once,
/// not per sample (a node id is never reused, and a sender accepted while alive stays accepted
/// for the samples it left in the buffer when it died).
#[derive(Debug, Default)]
pub(crate) struct Decisions {
    seen: Vec<(u128, bool)>,
}

/// How many senders a subscriber remembers (the owner, its restarts, a few strangers).
const REMEMBERED: usize = 8;

impl Decisions {
    /// Whether the sender with node id `node` and pid `pid` is accepted under `trust`.
    pub(crate) fn accepts(&mut self, trust: Trust, node: u128, pid: Option<i32>) -> bool {
        if trust == Trust::Any {
            return true;
        }
        if let Some(&(_, ok)) = self.seen.iter().find(|(id, _)| *id == node) {
            return ok;
        }
        let ok = pid.is_some_and(|p| trust.accepts(p));
        if self.seen.len() == REMEMBERED {
            self.seen.remove(0);
        }
        self.seen.push((node, ok));
        ok
    }
}

/// One process outside the graph that holds a publisher slot of one of its topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// The topic ([`crate::Topic::NAME`]).
    pub topic: &'static str,
    /// The iceoryx2 node name of the holder.
    pub node: String,
    /// Its pid (0 when iceoryx2 cannot tell).
    pub pid: i32,
    /// Its command line, when it can be read.
    pub cmdline: Vec<String>,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: held by node `{}`", self.topic, self.node)?;
        if self.pid > 0 {
            write!(f, " (pid {}", self.pid)?;
            if !self.cmdline.is_empty() {
                write!(f, ": {}", self.cmdline.join(" "))?;
            }
            write!(f, ")")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_launcher_and_its_children_are_trusted() {
        let me = std::process::id() as i32;
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .unwrap();
        let child_pid = child.id() as i32;
        let parent = crate::procs::parent(me).expect("this test has a parent");
        let t = Trust::Launcher(me);
        assert!(t.accepts(me), "the launcher itself");
        assert!(t.accepts(child_pid), "a child");
        assert!(!t.accepts(parent), "its own parent is not its child");
        assert!(
            !Trust::Launcher(parent).accepts(child_pid),
            "a grandchild is not"
        );
        assert!(!t.accepts(i32::MAX), "no such process");
        assert!(Trust::Any.accepts(parent));
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(!t.accepts(child_pid), "a reaped child is gone");
    }

    #[test]
    fn a_decision_is_kept_per_sender() {
        let me = std::process::id() as i32;
        let t = Trust::Launcher(me);
        let mut d = Decisions::default();
        assert!(d.accepts(t, 1, Some(me)));
        // The same node id keeps its decision even when its pid no longer resolves (the samples
        // a dead owner left in the buffer).
        assert!(d.accepts(t, 1, None));
        assert!(!d.accepts(t, 2, Some(i32::MAX)));
        assert!(!d.accepts(t, 2, Some(me)), "a refused sender stays refused");
        assert!(!d.accepts(t, 3, None), "an unknown pid is refused");
        for id in 10..30 {
            d.accepts(t, id, None);
        }
        assert!(d.seen.len() <= REMEMBERED);
        assert!(Decisions::default().accepts(Trust::Any, 4, None));
    }

    #[test]
    fn the_environment_names_the_launcher_or_nothing() {
        assert_eq!(Trust::parse(None), Ok(Trust::Any));
        assert_eq!(Trust::parse(Some("1234".into())), Ok(Trust::Launcher(1234)));
        for bad in ["x", "-3", "0", "", "12 34"] {
            let e = Trust::parse(Some(bad.into())).unwrap_err().to_string();
            assert!(e.starts_with(ENV) && e.contains("process id"), "{e}");
        }
    }
}
