//! The BMI command an MPC step sees (seed 000 §6: the BMI is read at constant intervals, every
//! 100 ms; a command starts an evasion once). One rule for the mpc process and the scenario
//! runner: an evasion command that no step has seen yet is kept when a later "none" arrives
//! before the next step, so a confirmed decision is never lost between two MPC periods; a
//! "no signal" command always replaces it (no evasion starts on a stale stream). A decision held
//! over several periods counts once: only its first sample is new.

use crate::planner::BmiInput;

/// A command as the latch keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    class: i8,
    value: f64,
    no_signal: bool,
    at_ns: u64,
    stamp_ns: u64,
}

/// The latest BMI command and whether a step has seen it.
#[derive(Debug, Clone, Default)]
pub struct BmiLatch {
    held: Option<Held>,
    fresh: bool,
    /// Commands stamped at or before this were acted upon by an earlier run (ns).
    acted_up_to_ns: Option<u64>,
    /// The class of the previous command (0 after "none" or "no signal").
    previous: i8,
}

impl BmiLatch {
    /// An empty latch: no command yet (the step plans a stop).
    pub fn new() -> Self {
        Self::default()
    }

    /// Commands stamped at or before `stamp_ns` were taken up already (by the run a restarted
    /// mpc continues): they are never taken up again.
    pub fn acted_up_to(&mut self, stamp_ns: u64) {
        self.acted_up_to_ns = Some(self.acted_up_to_ns.map_or(stamp_ns, |a| a.max(stamp_ns)));
    }

    /// A checked command (class in -1..=1, value in [0, 1]), stamped `stamp_ns` by the BMI,
    /// arrived at `at_ns`.
    pub fn offer(&mut self, class: i8, value: f64, no_signal: bool, at_ns: u64, stamp_ns: u64) {
        if class != 0 && self.acted_up_to_ns.is_some_and(|a| stamp_ns <= a) {
            return;
        }
        // A decision held over several periods (a scripted command's hold) is one decision:
        // only its first sample is new.
        let repeat = class != 0 && !no_signal && class == self.previous;
        self.previous = if no_signal { 0 } else { class };
        if repeat {
            return;
        }
        let pending_evasion = self.fresh && self.held.is_some_and(|h| h.class != 0 && !h.no_signal);
        // Only a plain "none" waits behind it; another evasion or "no signal" replaces it.
        if pending_evasion && class == 0 && !no_signal {
            // Keep the evasion; its age still grows from when it arrived.
            return;
        }
        self.held = Some(Held {
            class,
            value,
            no_signal,
            at_ns,
            stamp_ns,
        });
        self.fresh = true;
    }

    /// The input of the step at `now_ns` (None before any command); the command is seen from now.
    pub fn take(&mut self, now_ns: u64) -> Option<BmiInput> {
        let fresh = std::mem::replace(&mut self.fresh, false);
        self.held.map(|h| BmiInput {
            class: h.class,
            value: h.value,
            no_signal: h.no_signal,
            age_s: now_ns.saturating_sub(h.at_ns) as f64 * 1e-9,
            fresh,
            stamp_ns: h.stamp_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn an_unseen_evasion_survives_a_later_none() {
        let mut l = BmiLatch::new();
        assert!(l.take(0).is_none());
        l.offer(1, 0.7, false, 10 * MS, 10 * MS);
        l.offer(0, 0.0, false, 60 * MS, 60 * MS);
        let b = l.take(100 * MS).unwrap();
        assert_eq!((b.class, b.fresh), (1, true));
        assert!((b.age_s - 0.09).abs() < 1e-12);
        // Seen: the next "none" replaces it and the evasion is not fresh again.
        let again = l.take(200 * MS).unwrap();
        assert_eq!((again.class, again.fresh), (1, false));
        l.offer(0, 0.0, false, 210 * MS, 210 * MS);
        let b = l.take(300 * MS).unwrap();
        assert_eq!((b.class, b.fresh), (0, true));
    }

    #[test]
    fn a_held_decision_is_new_once() {
        let mut l = BmiLatch::new();
        l.offer(1, 0.7, false, 0, 0);
        assert!(l.take(MS).unwrap().fresh);
        l.offer(1, 0.7, false, 2 * MS, 2 * MS);
        assert!(!l.take(3 * MS).unwrap().fresh, "the same decision, held");
        l.offer(0, 0.0, false, 4 * MS, 4 * MS);
        l.offer(1, 0.7, false, 5 * MS, 5 * MS);
        assert!(l.take(6 * MS).unwrap().fresh, "a new decision after a none");
    }

    #[test]
    fn commands_acted_upon_before_a_restart_are_never_taken_up_again() {
        let mut l = BmiLatch::new();
        l.acted_up_to(50 * MS);
        l.offer(1, 0.7, false, 60 * MS, 50 * MS);
        let b = l.take(70 * MS);
        assert!(b.is_none(), "the old evasion is ignored: {b:?}");
        l.offer(0, 0.0, false, 80 * MS, 40 * MS);
        assert_eq!(l.take(90 * MS).unwrap().class, 0, "a none still passes");
        l.offer(-1, 0.7, false, 100 * MS, 95 * MS);
        assert_eq!(
            l.take(110 * MS).unwrap().class,
            -1,
            "a newer decision passes"
        );
    }

    #[test]
    fn no_signal_replaces_an_evasion_and_a_newer_evasion_wins() {
        let mut l = BmiLatch::new();
        l.offer(1, 0.7, false, 0, 0);
        l.offer(-1, 0.9, false, MS, MS);
        assert_eq!(l.take(2 * MS).unwrap().class, -1);
        l.offer(1, 0.5, false, 3 * MS, 3 * MS);
        l.offer(0, 0.0, true, 4 * MS, 4 * MS);
        let b = l.take(5 * MS).unwrap();
        assert_eq!((b.class, b.no_signal), (0, true), "no signal wins");
    }
}
