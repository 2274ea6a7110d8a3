//! LSL time stamps onto the graph's clock.
//!
//! An LSL time stamp is in the sender's `lsl_local_clock()` (seconds; `std::chrono::steady_clock`
//! in liblsl, CLOCK_MONOTONIC on Linux). LSL's time correction (the offset its inlet measures
//! with NTP-like probes, `inlet.time_correction()`) moves it onto this machine's LSL clock:
//! `local = stamp + correction`. The graph's clock is CLOCK_MONOTONIC in ns; [`ClockMap`] holds
//! the offset between the two local clocks, measured back to back.

/// From this machine's LSL clock (s) to the graph's clock (ns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockMap {
    /// graph ns − LSL local s × 1e9, measured once.
    pub offset_ns: f64,
}

impl ClockMap {
    /// The map from a pair of readings taken together: `lsl_s` of LSL's clock and `graph_ns`
    /// of the graph's.
    pub fn from_pair(lsl_s: f64, graph_ns: u64) -> Self {
        Self {
            offset_ns: graph_ns as f64 - lsl_s * 1e9,
        }
    }

    /// The graph time (ns) of a sample stamped `stamp_s` by its sender, with the inlet's time
    /// correction `correction_s` (`None` before LSL measured one: taken as 0, the sender on this
    /// machine's clock). `None` for a stamp that is not finite or lies before the graph clock's
    /// origin.
    pub fn graph_ns(&self, stamp_s: f64, correction_s: Option<f64>) -> Option<u64> {
        let ns = (stamp_s + correction_s.unwrap_or(0.0)) * 1e9 + self.offset_ns;
        (ns.is_finite() && ns >= 0.0 && ns < u64::MAX as f64).then(|| ns.round() as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_move_by_the_correction_and_the_clock_offset() {
        // LSL's clock read 100 s when the graph's read 5 s.
        let m = ClockMap::from_pair(100.0, 5_000_000_000);
        assert_eq!(m.graph_ns(100.5, None), Some(5_500_000_000));
        // The sender's clock runs 2 s behind this machine's: correction +2 s.
        assert_eq!(m.graph_ns(98.5, Some(2.0)), Some(5_500_000_000));
        assert_eq!(m.graph_ns(f64::NAN, None), None);
        assert_eq!(m.graph_ns(10.0, None), None);
    }

    #[test]
    fn the_lsl_clock_is_the_graph_clock_on_linux() {
        // Both are CLOCK_MONOTONIC here: the measured offset is the time between the readings.
        let lsl = labstream::clock();
        let graph = stack_ipc::clock::monotonic_ns();
        let m = ClockMap::from_pair(lsl, graph);
        assert!(m.offset_ns.abs() < 50e6, "{}", m.offset_ns);
    }
}
