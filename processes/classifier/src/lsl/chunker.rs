//! Samples of the model's electrodes cut into `bmi/eeg` chunks on sample indices: a chunk every
//! `round(0.1 fs)` samples (the classifier decides every 100 ms, and the offline replay cuts the
//! recording the same way, so the windows end on the same sample indices), stamped with the
//! graph time of its last sample. A dropout or samples the inlet dropped leave a gap in the
//! indices, which the classifier sees (`EegChunk::first_sample`) and refills its window after.

use stack_ipc::{EEG_CHANNELS, EEG_CHUNK, EegChunk, Header};

/// Builds chunks of `per_chunk` samples from single samples.
#[derive(Debug, Clone)]
pub struct Chunker {
    fs: f64,
    per_chunk: usize,
    chunk: EegChunk,
    next_index: u64,
}

impl Chunker {
    /// Chunks of 100 ms at `fs` Hz (1 to 32 samples).
    pub fn new(fs: f64) -> Self {
        let mut c = Self {
            fs,
            per_chunk: ((0.1 * fs).round() as usize).clamp(1, EEG_CHUNK),
            chunk: EegChunk::default(),
            next_index: 0,
        };
        c.reset_chunk();
        c
    }

    /// Samples per chunk.
    pub fn per_chunk(&self) -> usize {
        self.per_chunk
    }

    /// The stream index the next sample gets.
    pub fn next_index(&self) -> u64 {
        self.next_index
    }

    fn reset_chunk(&mut self) {
        self.chunk = EegChunk {
            fs: self.fs,
            first_sample: self.next_index,
            channels: EEG_CHANNELS as u32,
            ..EegChunk::default()
        };
    }

    /// Appends one sample (`electrodes`: the model's 13, in µV) whose graph time is `stamp_ns`;
    /// the chunk it completes, if any.
    pub fn push(&mut self, electrodes: &[f64], stamp_ns: u64) -> Option<EegChunk> {
        let k = self.chunk.samples as usize;
        for (ch, v) in electrodes.iter().take(EEG_CHANNELS).enumerate() {
            self.chunk.data[ch * EEG_CHUNK + k] = *v;
        }
        self.chunk.samples += 1;
        self.chunk.header = Header { seq: 0, stamp_ns };
        self.next_index += 1;
        if self.chunk.samples as usize == self.per_chunk {
            let out = self.chunk;
            self.reset_chunk();
            return Some(out);
        }
        None
    }

    /// `lost` samples are missing before the next one (a dropout, a reconnection, samples the
    /// inlet dropped): the partial chunk so far, if any, and the indices move on by `lost`.
    pub fn gap(&mut self, lost: u64) -> Option<EegChunk> {
        let partial = (self.chunk.samples > 0).then_some(self.chunk);
        self.next_index += lost;
        self.reset_chunk();
        partial
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_end_on_multiples_of_the_chunk_and_gaps_move_the_indices() {
        let mut c = Chunker::new(160.0);
        assert_eq!(c.per_chunk(), 16);
        let mut out = vec![];
        for k in 0..40u64 {
            let x: Vec<f64> = (0..13).map(|ch| (ch * 1000) as f64 + k as f64).collect();
            out.extend(c.push(&x, 1000 + k));
        }
        assert_eq!(out.len(), 2);
        assert_eq!((out[0].first_sample, out[0].samples), (0, 16));
        assert_eq!((out[1].first_sample, out[1].samples), (16, 16));
        // Channel 2, sample 5 of the second chunk is sample 21 of the stream.
        assert_eq!(out[1].data[2 * EEG_CHUNK + 5], 2021.0);
        // The stamp is the last sample's.
        assert_eq!(out[1].header.stamp_ns, 1031);
        assert!(out[0].check().is_ok());
        // 8 samples wait; 100 samples are lost: the partial chunk goes out, the next chunk
        // starts at 140.
        let p = c.gap(100).unwrap();
        assert_eq!((p.first_sample, p.samples), (32, 8));
        assert_eq!(c.next_index(), 140);
        let x = vec![0.0; 13];
        let mut next = None;
        for _ in 0..16 {
            next = next.or(c.push(&x, 5));
        }
        assert_eq!(next.unwrap().first_sample, 140);
        // No partial chunk: nothing goes out.
        assert!(c.gap(3).is_none());
        assert_eq!(c.next_index(), 159);
    }
}
