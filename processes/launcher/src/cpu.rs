//! The graph's CPU bill: for each process, the CPU seconds it used per second of operation and
//! how often its threads woke up, read from `/proc` by the launcher while the graph runs
//! ([`stack_ipc::procs::cpu_use`]). A process is billed from the launcher's first look at it
//! (one second into the run, or just after a restart) to the moment the run was asked to end,
//! so neither the start-up nor the shutdown's braking counts. A restarted process's lives add up.

use serde::Serialize;
use stack_ipc::procs::{CpuUse, cpu_use};
use std::collections::BTreeMap;
use std::time::Instant;

/// One process's share of the machine over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CpuShare {
    /// CPU seconds per second of operation (1.0: one core busy all the time).
    pub cpu_per_s: f64,
    /// Voluntary context switches per second: its threads' wake-ups.
    pub wakeups_per_s: f64,
    /// Involuntary context switches per second: its threads preempted.
    pub preemptions_per_s: f64,
    /// How long it was billed, s.
    pub measured_s: f64,
}

/// The first and the last look at one life of a process.
#[derive(Debug, Clone, Copy)]
struct Life {
    first: (Instant, CpuUse),
    last: (Instant, CpuUse),
}

/// The lives of the graph's processes, by name and pid.
#[derive(Debug, Default)]
pub struct Bill {
    lives: BTreeMap<(String, i32), Life>,
}

impl Bill {
    /// Looks at `pid`, a life of process `name`, at `now` (nothing when it is gone).
    pub fn look(&mut self, name: &str, pid: i32, now: Instant) {
        let Some(cpu) = cpu_use(pid) else {
            return;
        };
        self.lives
            .entry((name.to_string(), pid))
            .and_modify(|l| l.last = (now, cpu))
            .or_insert(Life {
                first: (now, cpu),
                last: (now, cpu),
            });
    }

    /// Each process's share, over all its lives.
    pub fn shares(&self) -> BTreeMap<String, CpuShare> {
        let mut sums: BTreeMap<String, (f64, f64, f64, f64)> = BTreeMap::new();
        for ((name, _), l) in &self.lives {
            let dt = l.last.0.duration_since(l.first.0).as_secs_f64();
            let s = sums.entry(name.clone()).or_default();
            s.0 += dt;
            s.1 += l.last.1.cpu_s - l.first.1.cpu_s;
            s.2 += l.last.1.voluntary.saturating_sub(l.first.1.voluntary) as f64;
            s.3 += l.last.1.involuntary.saturating_sub(l.first.1.involuntary) as f64;
        }
        sums.into_iter()
            .filter(|(_, s)| s.0 > 0.0)
            .map(|(name, (dt, cpu, vol, inv))| {
                let share = CpuShare {
                    cpu_per_s: cpu / dt,
                    wakeups_per_s: vol / dt,
                    preemptions_per_s: inv / dt,
                    measured_s: dt,
                };
                (name, share)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_process_is_billed_for_what_it_used_between_two_looks() {
        let mut busy = std::process::Command::new("sh")
            .args(["-c", "while :; do :; done"])
            .spawn()
            .unwrap();
        let pid = busy.id() as i32;
        let mut bill = Bill::default();
        let t0 = Instant::now();
        bill.look("busy", pid, t0);
        bill.look("gone", i32::MAX, t0);
        assert!(bill.shares().is_empty(), "one look bills nothing");
        std::thread::sleep(Duration::from_millis(1200));
        bill.look("busy", pid, Instant::now());
        busy.kill().unwrap();
        busy.wait().unwrap();
        bill.look("busy", pid, Instant::now() + Duration::from_secs(5));
        let s = bill.shares();
        let b = s["busy"];
        // A spinning shell: most of a core (the machine may be loaded), never more than one.
        assert!(b.cpu_per_s > 0.25 && b.cpu_per_s < 1.05, "{b:?}");
        assert!(
            (1.1..2.0).contains(&b.measured_s),
            "a look after it ended changes nothing: {b:?}"
        );
        assert!(!s.contains_key("gone"));
    }
}
