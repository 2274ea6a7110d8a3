//! Liveness: a process that is alive but stopped publishing heartbeats (its stats samples) for
//! longer than its `hang_timeout_ms` hangs (SIGSTOP, a deadlock, a livelock); before its first
//! heartbeat it has `startup_timeout_ms` from the spawn (loading a model, bringing up a bus).
//! Pure bookkeeping: the supervisor feeds it the heartbeats it saw and acts on what it reports.

use std::time::{Duration, Instant};

/// One process's liveness.
#[derive(Debug, Clone)]
pub struct Liveness {
    timeout: Duration,
    /// From the spawn to the first heartbeat.
    startup: Duration,
    /// When the current run was spawned or last seen alive.
    last: Option<Instant>,
    /// Since when it hangs.
    hung_since: Option<Instant>,
    /// Hangs detected so far.
    pub hangs: u32,
}

/// What changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// Nothing new.
    None,
    /// No heartbeat for longer than the timeout: a hang began.
    Hung,
    /// Heartbeats again after a hang of this long.
    Resumed(Duration),
}

impl Liveness {
    /// A process whose hang timeout is `timeout` and whose first heartbeat is due `startup`
    /// after its spawn.
    pub fn new(timeout: Duration, startup: Duration) -> Self {
        Self {
            timeout,
            startup,
            last: None,
            hung_since: None,
            hangs: 0,
        }
    }

    /// The liveness of a process with these settings.
    pub fn of(spec: &stack_config::ProcessSpec) -> Self {
        Self::new(
            Duration::from_secs_f64(spec.hang_timeout_ms * 1e-3),
            Duration::from_secs_f64(spec.startup_timeout_ms * 1e-3),
        )
    }

    /// A new run started at `at` (the start-up timeout counts from there until its first
    /// heartbeat).
    pub fn spawned(&mut self, at: Instant) {
        self.last = Some(at);
        self.hung_since = None;
    }

    /// The run ended (no more checks until it is spawned again).
    pub fn ended(&mut self) {
        self.last = None;
        self.hung_since = None;
    }

    /// The newest heartbeat of the current run was received at `seen` (None: none yet); the
    /// state at `now`.
    pub fn check(&mut self, seen: Option<Instant>, now: Instant) -> Change {
        let Some(spawned) = self.last else {
            return Change::None;
        };
        // A heartbeat older than the spawn is the previous run's.
        let (last, timeout) = match seen.filter(|&s| s >= spawned) {
            Some(s) => (s, self.timeout),
            None => (spawned, self.startup),
        };
        let silent = now.saturating_duration_since(last) > timeout;
        match (silent, self.hung_since) {
            (true, None) => {
                self.hung_since = Some(last);
                self.hangs += 1;
                Change::Hung
            }
            (false, Some(since)) => {
                self.hung_since = None;
                Change::Resumed(last.saturating_duration_since(since))
            }
            _ => Change::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silence_beyond_the_timeout_is_a_hang_and_heartbeats_end_it() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut l = Liveness::new(ms(1000), ms(1000));
        assert_eq!(
            l.check(None, t0),
            Change::None,
            "not spawned: nothing to watch"
        );
        l.spawned(t0);
        assert_eq!(l.check(None, t0 + ms(900)), Change::None, "starting up");
        assert_eq!(l.check(Some(t0 + ms(500)), t0 + ms(1400)), Change::None);
        assert_eq!(l.check(Some(t0 + ms(500)), t0 + ms(1600)), Change::Hung);
        assert_eq!(
            l.check(Some(t0 + ms(500)), t0 + ms(3000)),
            Change::None,
            "once"
        );
        assert_eq!(
            l.check(Some(t0 + ms(3500)), t0 + ms(3510)),
            Change::Resumed(ms(3000))
        );
        assert_eq!(l.hangs, 1);
        l.ended();
        assert_eq!(
            l.check(None, t0 + ms(9000)),
            Change::None,
            "ended: not watched"
        );
    }

    /// Before the first heartbeat the start-up timeout applies (a slow start is not a hang,
    /// a start that never heartbeats is); from the first heartbeat on, the hang timeout.
    #[test]
    fn the_first_heartbeat_has_the_start_up_timeout() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut l = Liveness::new(ms(1000), ms(5000));
        l.spawned(t0);
        assert_eq!(l.check(None, t0 + ms(3000)), Change::None, "still starting");
        assert_eq!(l.check(Some(t0 + ms(3500)), t0 + ms(4000)), Change::None);
        assert_eq!(
            l.check(Some(t0 + ms(3500)), t0 + ms(4600)),
            Change::Hung,
            "after the first heartbeat, 1 s of silence is a hang"
        );
        let mut l = Liveness::new(ms(1000), ms(5000));
        l.spawned(t0);
        assert_eq!(l.check(None, t0 + ms(4900)), Change::None);
        assert_eq!(
            l.check(None, t0 + ms(5100)),
            Change::Hung,
            "no first heartbeat within the start-up timeout"
        );
        // A restart starts the start-up timeout again; the old run's heartbeat does not count.
        l.spawned(t0 + ms(6000));
        assert_eq!(l.check(Some(t0 + ms(5500)), t0 + ms(9000)), Change::None);
        assert_eq!(l.check(Some(t0 + ms(5500)), t0 + ms(11_100)), Change::Hung);
    }
}
