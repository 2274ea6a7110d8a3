//! The simulated drive's protocol faults on its replies: every n-th reply garbled or cut short,
//! every reply delayed.

/// Reply faults of `[odrive.sim]`.
#[derive(Debug, Clone)]
pub struct ReplyFaults {
    garble_every: u32,
    partial_every: u32,
    delay_s: f64,
    count: u64,
    queue: std::collections::VecDeque<(f64, Vec<u8>)>,
    /// Replies garbled so far.
    pub garbled: u64,
    /// Replies cut short so far.
    pub partial: u64,
}

impl ReplyFaults {
    /// From the section's keys.
    pub fn new(garble_every: u32, partial_every: u32, delay_ms: f64) -> Self {
        Self {
            garble_every,
            partial_every,
            delay_s: delay_ms * 1e-3,
            count: 0,
            queue: Default::default(),
            garbled: 0,
            partial: 0,
        }
    }

    /// Queues `reply` (a whole line with its `\r\n`) made at `now`, s.
    pub fn push(&mut self, reply: String, now: f64) {
        self.count += 1;
        let mut bytes = reply.into_bytes();
        let every = |n: u32| n > 0 && self.count.is_multiple_of(n as u64);
        if every(self.garble_every) {
            // Flip bits in the middle of the line: still a line, but not a valid reply.
            let mid = bytes.len() / 2;
            for b in bytes.iter_mut().take(mid + 2).skip(mid.saturating_sub(2)) {
                if *b != b'\r' && *b != b'\n' {
                    *b ^= 0x5a;
                }
            }
            self.garbled += 1;
        } else if every(self.partial_every) {
            // The first half only: the rest of the line (and its end) is lost on the wire.
            bytes.truncate(bytes.len() / 2);
            self.partial += 1;
        }
        self.queue.push_back((now + self.delay_s, bytes));
    }

    /// The bytes due at `now`.
    pub fn due(&mut self, now: f64) -> Vec<u8> {
        let mut out = Vec::new();
        while self.queue.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, b)) = self.queue.pop_front() {
                out.extend_from_slice(&b);
            }
        }
        out
    }

    /// Drops what is queued (the port went away).
    pub fn clear(&mut self) {
        self.queue.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_odrive::codec::{LineSplitter, parse_feedback, unframe};

    #[test]
    fn garbled_and_partial_replies_fail_the_drivers_codec() {
        let mut f = ReplyFaults::new(3, 4, 10.0);
        for _ in 0..12 {
            f.push("1.000000 2.000000\r\n".into(), 0.0);
        }
        assert!(f.due(0.009).is_empty(), "held back 10 ms");
        let bytes = f.due(0.010);
        let mut s = LineSplitter::default();
        let ok = s
            .push(&bytes)
            .into_iter()
            .filter(|l| {
                l.as_ref()
                    .ok()
                    .and_then(|l| unframe(l, false).ok())
                    .and_then(|b| parse_feedback(b).ok())
                    .is_some()
            })
            .count();
        assert_eq!((f.garbled, f.partial), (4, 2), "3,6,9,12 garbled; 4,8 cut");
        // A cut reply merges with the next one into one bad line: 5 is lost with 4 (9, lost
        // with 8, is garbled anyway): 1, 2, 7, 10, 11 remain.
        assert_eq!(ok, 5);
    }
}
