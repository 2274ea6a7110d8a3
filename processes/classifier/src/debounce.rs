//! Decision smoothing for the BMI command (seed 000 §6: the signal is read every 100 ms): an
//! evasion is emitted only when the classifier's decision has been the same evasion class for a
//! configurable time and its probability passed a threshold all along; after an evasion a
//! refractory time passes before the next. Everything else is class 0.

/// Debouncer settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DebounceSettings {
    /// The decision must be stable this long, s.
    pub hold_s: f64,
    /// And its probability at least this, at every decision in the hold time.
    pub threshold: f64,
    /// No new evasion within this time after one, s.
    pub refractory_s: f64,
}

impl Default for DebounceSettings {
    fn default() -> Self {
        Self {
            hold_s: 0.5,
            threshold: 0.6,
            refractory_s: 3.0,
        }
    }
}

/// The debouncer state.
#[derive(Debug, Clone)]
pub struct Debouncer {
    s: DebounceSettings,
    candidate: Option<(i8, f64)>,
    last_emit: Option<f64>,
}

impl Debouncer {
    /// A debouncer with settings `s`.
    pub fn new(s: DebounceSettings) -> Self {
        Self {
            s,
            candidate: None,
            last_emit: None,
        }
    }

    /// Feeds the decision at time `t` (class and its probability); returns the class to publish
    /// (1 / -1 only at the moment an evasion is confirmed, else 0).
    pub fn step(&mut self, t: f64, class: i8, probability: f64) -> i8 {
        if class == 0 || probability < self.s.threshold {
            self.candidate = None;
            return 0;
        }
        let since = match self.candidate {
            Some((c, since)) if c == class => since,
            _ => {
                self.candidate = Some((class, t));
                t
            }
        };
        let refractory = self.last_emit.is_some_and(|e| t - e < self.s.refractory_s);
        if t - since >= self.s.hold_s - 1e-9 && !refractory {
            self.last_emit = Some(t);
            self.candidate = None;
            return class;
        }
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emits_only_stable_confident_evasions_with_refractory_time() {
        let mut d = Debouncer::new(DebounceSettings {
            hold_s: 0.3,
            threshold: 0.6,
            refractory_s: 2.0,
        });
        // Flickering or unsure decisions never emit.
        for (k, (c, p)) in [(1, 0.9), (-1, 0.9), (1, 0.9), (1, 0.5), (1, 0.9), (0, 0.9)]
            .iter()
            .enumerate()
        {
            assert_eq!(d.step(k as f64 * 0.1, *c, *p), 0);
        }
        // Stable for 0.3 s at 0.8: emitted once, at the fourth decision.
        let out: Vec<i8> = (0..6)
            .map(|k| d.step(1.0 + k as f64 * 0.1, 1, 0.8))
            .collect();
        assert_eq!(out, vec![0, 0, 0, 1, 0, 0]);
        // Within the refractory time nothing more, after it again.
        assert!((0..10).all(|k| d.step(1.6 + k as f64 * 0.1, -1, 0.9) == 0));
        let later: Vec<i8> = (0..5)
            .map(|k| d.step(3.4 + k as f64 * 0.1, -1, 0.9))
            .collect();
        assert!(later.contains(&-1));
    }
}
