//! Drops from sequence numbers: every publisher numbers its samples from 1 (`Publisher::publish`
//! in `stack_ipc::ports`), so a gap between two samples of one publisher is samples the recorder
//! never saw (a full buffer overflowed: the oldest went).

use std::collections::HashMap;

/// Received, dropped and restarted counts of one topic, over all its publishers.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SeqAccount {
    last: HashMap<u128, u64>,
    /// Samples received.
    pub received: u64,
    /// Samples missing between two received samples of one publisher.
    pub dropped: u64,
    /// Times a publisher's number went back (not a drop: it began again).
    pub restarts: u64,
    /// Publishers seen.
    pub publishers: u64,
}

impl SeqAccount {
    /// Counts sample `seq` of publisher `origin`. The first sample of a publisher counts no drop:
    /// what it published before the recorder subscribed was never meant for the recorder.
    pub fn observe(&mut self, origin: u128, seq: u64) {
        self.received += 1;
        match self.last.insert(origin, seq) {
            None => self.publishers += 1,
            Some(prev) if seq > prev => self.dropped += seq - prev - 1,
            Some(_) => self.restarts += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_drops_per_publisher() {
        let mut a = SeqAccount::default();
        for s in [5, 6, 7, 10, 11] {
            a.observe(1, s);
        }
        // A second publisher interleaved: its own numbers, no false drops.
        for s in [1, 2, 3] {
            a.observe(2, s);
        }
        assert_eq!(a.received, 8);
        assert_eq!(a.dropped, 2);
        assert_eq!(a.publishers, 2);
        a.observe(1, 1);
        assert_eq!(a.restarts, 1);
        assert_eq!(a.dropped, 2);
    }
}
