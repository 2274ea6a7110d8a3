//! When the recorder closes a chunk: about once a second (so a killed recorder loses at most the
//! last second), or earlier when the chunk grows large.

/// The chunk policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkPolicy {
    /// Close a chunk this long after the last one, ns.
    pub every_ns: u64,
    /// ... or once it holds this many message bytes.
    pub max_bytes: u64,
}

impl Default for ChunkPolicy {
    fn default() -> Self {
        Self {
            every_ns: 1_000_000_000,
            max_bytes: 4 << 20,
        }
    }
}

impl ChunkPolicy {
    /// True when the open chunk (`bytes` of messages, last closed at `last_ns`) should close now.
    pub fn due(&self, now_ns: u64, last_ns: u64, bytes: u64) -> bool {
        bytes > 0 && (now_ns.saturating_sub(last_ns) >= self.every_ns || bytes >= self.max_bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closes_on_time_or_size_never_empty() {
        let p = ChunkPolicy::default();
        assert!(!p.due(5_000_000_000, 0, 0));
        assert!(!p.due(999_999_999, 0, 10));
        assert!(p.due(1_000_000_000, 0, 10));
        assert!(p.due(1, 0, 4 << 20));
    }
}
