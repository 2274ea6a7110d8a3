//! The common time base: CLOCK_MONOTONIC in nanoseconds, and absolute-deadline sleeping.

/// Nanoseconds of CLOCK_MONOTONIC, the stamp of every sample header.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The period of a loop at `rate_hz`, ns (rounded, at least 1): the one conversion every loop
/// and the scenario runner use.
pub fn period_ns(rate_hz: f64) -> u64 {
    ((1e9 / rate_hz).round() as u64).max(1)
}

/// Sleeps until the absolute CLOCK_MONOTONIC instant `deadline_ns` (no drift accumulates across
/// periods, unlike a relative sleep). Returns early only on a signal; callers re-check their stop
/// flag and the clock.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: valid timespec, no remainder pointer needed for TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// A periodic schedule on absolute deadlines; counts wake-ups that came later than a threshold.
#[derive(Debug, Clone)]
pub struct Ticker {
    period_ns: u64,
    next_ns: u64,
    late_threshold_ns: u64,
    /// Ticks whose wake-up was later than the threshold.
    pub deadline_misses: u64,
    /// Ticks executed.
    pub ticks: u64,
    /// Lateness samples of the last ticks in ns (bounded ring), for p50/p99 reports.
    lateness: Vec<u64>,
    lateness_pos: usize,
    /// Largest lateness seen, ns.
    pub max_late_ns: u64,
    /// Wake this long before each deadline and spin on the clock up to it (0: sleep only).
    spin_ns: u64,
}

const LATENESS_WINDOW: usize = 8192;

impl Ticker {
    /// A ticker of `period_ns` starting at `start_ns`; a wake-up later than `late_threshold_ns`
    /// counts as a deadline miss.
    pub fn new(period_ns: u64, start_ns: u64, late_threshold_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            next_ns: start_ns,
            late_threshold_ns,
            deadline_misses: 0,
            ticks: 0,
            lateness: Vec::with_capacity(LATENESS_WINDOW),
            lateness_pos: 0,
            max_late_ns: 0,
            spin_ns: 0,
        }
    }

    /// Wakes `spin_ns` (at most half a period) before each deadline and spins on the clock
    /// until it: the wake-up latency of the sleep is then hidden, for `spin_ns` of CPU per
    /// period. 0 (the default) sleeps to the deadline itself.
    pub fn set_spin_ns(&mut self, spin_ns: u64) {
        self.spin_ns = spin_ns.min(self.period_ns / 2);
    }

    /// Sleeps to the next deadline and returns (deadline, now). When the loop overran several
    /// periods, the schedule skips ahead instead of bursting to catch up.
    pub fn wait(&mut self) -> (u64, u64) {
        if self.spin_ns > 0 {
            sleep_until_ns(self.next_ns.saturating_sub(self.spin_ns));
            while monotonic_ns() < self.next_ns {
                std::hint::spin_loop();
            }
        } else {
            sleep_until_ns(self.next_ns);
        }
        let now = monotonic_ns();
        let deadline = self.next_ns;
        let late = now.saturating_sub(deadline);
        self.record(late);
        self.next_ns += self.period_ns;
        if now > self.next_ns + self.period_ns {
            let behind = (now - self.next_ns) / self.period_ns;
            self.next_ns += behind * self.period_ns;
        }
        (deadline, now)
    }

    fn record(&mut self, late: u64) {
        self.ticks += 1;
        if late > self.late_threshold_ns {
            self.deadline_misses += 1;
        }
        self.max_late_ns = self.max_late_ns.max(late);
        if self.lateness.len() < LATENESS_WINDOW {
            self.lateness.push(late);
        } else {
            self.lateness[self.lateness_pos] = late;
            self.lateness_pos = (self.lateness_pos + 1) % LATENESS_WINDOW;
        }
    }

    /// The `q`-quantile (0..=1) of the recent lateness samples, ns.
    pub fn lateness_quantile(&self, q: f64) -> u64 {
        quantile(&self.lateness, q)
    }

    /// One line for a process's exit report: ticks, lateness p50 / p99 / max, deadline misses.
    pub fn lateness_summary(&self) -> String {
        format!(
            "{} ticks, lateness p50 {:.1} us, p99 {:.1} us, max {:.1} us; deadline misses {}",
            self.ticks,
            self.lateness_quantile(0.5) as f64 * 1e-3,
            self.lateness_quantile(0.99) as f64 * 1e-3,
            self.max_late_ns as f64 * 1e-3,
            self.deadline_misses
        )
    }
}

/// The `q`-quantile (nearest rank) of `samples`; 0 for an empty slice.
pub fn quantile(samples: &[u64], q: f64) -> u64 {
    if samples.is_empty() {
        return 0;
    }
    let mut v = samples.to_vec();
    v.sort_unstable();
    let rank = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_does_not_go_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let s: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile(&s, 0.5), 50);
        assert_eq!(quantile(&s, 0.99), 99);
        assert_eq!(quantile(&s, 1.0), 100);
        assert_eq!(quantile(&[], 0.5), 0);
    }

    #[test]
    fn ticker_waits_until_deadlines() {
        let start = monotonic_ns();
        let mut t = Ticker::new(2_000_000, start, 1_000_000_000);
        for _ in 0..3 {
            let (deadline, now) = t.wait();
            assert!(now >= deadline);
        }
        assert!(monotonic_ns() >= start + 4_000_000);
        assert_eq!(t.ticks, 3);
    }

    #[test]
    fn a_spinning_ticker_never_wakes_before_its_deadline() {
        let start = monotonic_ns();
        let mut t = Ticker::new(1_000_000, start + 1_000_000, 1_000_000_000);
        t.set_spin_ns(5_000_000);
        assert_eq!(t.spin_ns, 500_000, "capped at half a period");
        for _ in 0..5 {
            let (deadline, now) = t.wait();
            assert!(now >= deadline);
        }
        assert!(monotonic_ns() >= start + 5_000_000);
    }
}
