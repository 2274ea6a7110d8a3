//! `[processes.NAME.realtime]`: the real-time settings a process applies to its loop thread at
//! start (scheduling policy and priority, CPU affinity, memory locking), and their ranges.

use crate::ConfigError;
use serde::{Deserialize, Serialize};

/// The scheduling policy of a process's loop thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RtPolicy {
    /// `SCHED_OTHER`: the default time-sharing scheduler (priority 0).
    #[default]
    Other,
    /// `SCHED_FIFO`: fixed priority, runs until it blocks or a higher priority preempts it.
    Fifo,
    /// `SCHED_RR`: fixed priority with round-robin among equal priorities.
    Rr,
}

impl RtPolicy {
    /// The kernel's name of the policy (`SCHED_FIFO`).
    pub fn sched_name(self) -> &'static str {
        match self {
            Self::Other => "SCHED_OTHER",
            Self::Fifo => "SCHED_FIFO",
            Self::Rr => "SCHED_RR",
        }
    }
}

/// `[processes.NAME.realtime]`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeSpec {
    /// Scheduling policy of the loop thread.
    #[serde(default)]
    pub policy: RtPolicy,
    /// Static priority: 1..=99 for `fifo` / `rr`, 0 (or absent) for `other`.
    #[serde(default)]
    pub priority: u32,
    /// CPUs the loop thread may run on (absent or empty: unchanged), indices 0..=1023.
    #[serde(default)]
    pub cpus: Vec<u32>,
    /// Lock every page of the process in memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    #[serde(default)]
    pub mlockall: bool,
    /// Wake this many µs before each deadline and spin on the clock up to it (0..=500, at
    /// most half the loop's period; 0: sleep to the deadline).
    #[serde(default)]
    pub spin_us: u32,
    /// A setting the system refuses ends the process at start (exit 2) instead of a warning.
    #[serde(default)]
    pub required: bool,
}

/// Largest CPU index accepted (`CPU_SETSIZE` - 1 of glibc).
pub const MAX_CPU: u32 = 1023;

impl RealtimeSpec {
    /// Checks the ranges; `key` is `processes.NAME.realtime`.
    pub fn validate(&self, file: &str, key: &str) -> Result<(), ConfigError> {
        let check = crate::validate::Checker { file };
        let priority = format!("{key}.priority");
        match self.policy {
            RtPolicy::Fifo | RtPolicy::Rr => check.require(
                &priority,
                (1..=99).contains(&self.priority),
                &format!(
                    "an integer in 1..=99 for policy \"{}\"",
                    policy_word(self.policy)
                ),
                self.priority,
            )?,
            RtPolicy::Other => check.require(
                &priority,
                self.priority == 0,
                "0 (or no priority) for policy \"other\"",
                self.priority,
            )?,
        }
        check.int_in_range(&format!("{key}.spin_us"), self.spin_us.into(), 0, 500)?;
        let cpus = format!("{key}.cpus");
        check.require(
            &cpus,
            self.cpus.len() <= 64,
            "at most 64 CPU indices",
            format!("{} indices", self.cpus.len()),
        )?;
        for (i, &c) in self.cpus.iter().enumerate() {
            check.require(
                &cpus,
                c <= MAX_CPU,
                &format!("CPU indices in 0..={MAX_CPU}"),
                c,
            )?;
            check.require(
                &cpus,
                !self.cpus[..i].contains(&c),
                "distinct CPU indices",
                format!("{c} twice"),
            )?;
        }
        Ok(())
    }
}

fn policy_word(p: RtPolicy) -> &'static str {
    match p {
        RtPolicy::Other => "other",
        RtPolicy::Fifo => "fifo",
        RtPolicy::Rr => "rr",
    }
}

#[cfg(test)]
mod tests {
    use crate::{DEFAULT_WHEELCHAIR, RtPolicy, parse};

    fn with_rt(section: &str) -> Result<crate::WheelchairConfig, crate::ConfigError> {
        let text = DEFAULT_WHEELCHAIR.replace(
            "[processes.dac]\nbinary = \"stack-dac\"\n",
            &format!("[processes.dac]\nbinary = \"stack-dac\"\nrealtime = {{ {section} }}\n"),
        );
        assert_ne!(text, DEFAULT_WHEELCHAIR, "the dac section moved");
        parse(&text, "rt.toml")
    }

    #[test]
    fn a_full_section_parses() {
        let c = with_rt(
            "policy = \"fifo\", priority = 80, cpus = [1], mlockall = true, required = false",
        )
        .unwrap();
        let rt = c.processes["dac"].realtime.clone().unwrap();
        assert_eq!(rt.policy, RtPolicy::Fifo);
        assert_eq!(rt.priority, 80);
        assert_eq!(rt.cpus, vec![1]);
        assert!(rt.mlockall && !rt.required);
        assert!(c.processes["plant"].realtime.is_none());
    }

    #[test]
    fn out_of_range_settings_name_their_key() {
        for (section, key, expected) in [
            (
                "policy = \"fifo\", priority = 0",
                "processes.dac.realtime.priority",
                "1..=99",
            ),
            (
                "policy = \"rr\", priority = 100",
                "processes.dac.realtime.priority",
                "1..=99",
            ),
            (
                "policy = \"other\", priority = 5",
                "processes.dac.realtime.priority",
                "0 (or no priority)",
            ),
            ("cpus = [1024]", "processes.dac.realtime.cpus", "0..=1023"),
            ("cpus = [1, 1]", "processes.dac.realtime.cpus", "distinct"),
            ("spin_us = 501", "processes.dac.realtime.spin_us", "0..=500"),
            ("policy = \"deadline\"", "processes.dac.realtime.policy", ""),
            ("nice = 3", "processes.dac.realtime", "unknown field"),
        ] {
            let e = with_rt(section).unwrap_err();
            let msg = e.to_string();
            assert!(e.key().starts_with(key), "{section}: {msg}");
            assert!(msg.contains(expected), "{section}: {msg}");
            assert!(msg.starts_with("rt.toml"), "{msg}");
            assert_eq!(msg.lines().count(), 1, "{msg}");
        }
        // Negative control: the same section in range is accepted.
        assert!(with_rt("policy = \"rr\", priority = 99, cpus = [0, 1023]").is_ok());
    }

    #[test]
    fn the_shipped_rt_config_asks_for_fifo_on_both_fast_loops() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("wheelchair-rt.toml");
        let c = crate::load(&path).unwrap_or_else(|e| panic!("{e}"));
        for (name, prio) in [("dac", 80), ("plant", 70)] {
            let rt = c.processes[name].realtime.clone().unwrap();
            assert_eq!((rt.policy, rt.priority), (RtPolicy::Fifo, prio), "{name}");
            assert!(rt.mlockall && !rt.required, "{name}");
        }
        assert!(c.processes["mpc"].realtime.is_none());
        // Apart from its settings, name and instance it is the default scenario.
        let mut plain = c.clone();
        for p in plain.processes.values_mut() {
            p.realtime = None;
        }
        plain.graph.name = "wheelchair".into();
        plain.ipc.instance = "wheelchair".into();
        assert_eq!(plain, crate::default_wheelchair());
    }
}
