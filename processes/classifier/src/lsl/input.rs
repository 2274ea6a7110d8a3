//! The EEG source's LSL input between the reader thread and the `bmi/eeg` publisher: reader
//! events become chunks on sample indices (a reconnection leaves a gap as long as the stamps
//! say the stream was away), and the reader's lines are logged once each, not every retry.

use crate::lsl::chunker::Chunker;
use crate::lsl::clock::ClockMap;
use crate::lsl::reader::Event;
use stack_ipc::{EEG_CHANNELS, EegChunk};

/// Reader events in, chunks and log lines out.
#[derive(Debug, Clone)]
pub struct LslInput {
    chunker: Chunker,
    clock: ClockMap,
    fs: f64,
    last_stamp: Option<f64>,
    reconnected: bool,
    /// Lines logged since samples last flowed (a stream that keeps stalling and coming back
    /// logs its pair of lines once).
    recent: Vec<String>,
    /// Samples left out (dropped by the inlet, lost in a dropout, not finite).
    pub lost: u64,
    /// Connections made.
    pub connections: u64,
}

impl LslInput {
    /// The input of a stream at the model's rate `fs`, stamps mapped by `clock`.
    pub fn new(fs: f64, clock: ClockMap) -> Self {
        Self {
            chunker: Chunker::new(fs),
            clock,
            fs,
            last_stamp: None,
            reconnected: false,
            recent: Vec::new(),
            lost: 0,
            connections: 0,
        }
    }

    /// Handles one reader event: the chunks to publish, and a line to log (a line is given once
    /// until another replaces it).
    pub fn handle(&mut self, ev: Event, out: &mut Vec<EegChunk>) -> Option<String> {
        match ev {
            Event::Connected(line) => {
                self.connections += 1;
                self.line(line)
            }
            Event::Lost(line) | Event::Waiting(line) => {
                if !self.reconnected && self.last_stamp.is_some() {
                    out.extend(self.chunker.gap(0));
                    self.reconnected = true;
                }
                self.line(line)
            }
            Event::Samples { stamps, data, lost } => {
                let mut lost = lost;
                if self.reconnected
                    && let (Some(prev), Some(first)) = (self.last_stamp, stamps.first())
                {
                    // The samples the stream's clock says passed while it was away.
                    let away = ((first - prev) * self.fs).round() - 1.0;
                    lost = lost.max(away.clamp(1.0, 1e12) as u64);
                }
                self.reconnected = false;
                if !stamps.is_empty() {
                    self.recent.clear();
                }
                if lost > 0 {
                    self.lost += lost;
                    out.extend(self.chunker.gap(lost));
                }
                for (t, row) in stamps.iter().zip(data.chunks_exact(EEG_CHANNELS)) {
                    match self.clock.graph_ns(*t, None) {
                        Some(ns) => out.extend(self.chunker.push(row, ns)),
                        None => {
                            self.lost += 1;
                            out.extend(self.chunker.gap(1));
                        }
                    }
                    self.last_stamp = Some(*t);
                }
                None
            }
        }
    }

    fn line(&mut self, line: String) -> Option<String> {
        if self.recent.contains(&line) {
            return None;
        }
        if self.recent.len() >= 16 {
            self.recent.remove(0);
        }
        self.recent.push(line.clone());
        Some(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(first: f64, n: usize, fs: f64) -> Event {
        Event::Samples {
            stamps: (0..n).map(|k| first + k as f64 / fs).collect(),
            data: vec![1.0; n * EEG_CHANNELS],
            lost: 0,
        }
    }

    #[test]
    fn a_reconnection_leaves_the_gap_the_stamps_give() {
        let mut inp = LslInput::new(160.0, ClockMap::from_pair(0.0, 0));
        let mut out = vec![];
        assert!(
            inp.handle(Event::Connected("up".into()), &mut out)
                .is_some()
        );
        inp.handle(samples(10.0, 40, 160.0), &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!(out[1].header.stamp_ns, 10_193_750_000);
        // The stream goes away: the 8 waiting samples go out at once.
        out.clear();
        assert!(inp.handle(Event::Lost("gone".into()), &mut out).is_some());
        assert_eq!((out[0].first_sample, out[0].samples), (32, 8));
        // The same line again is not logged again.
        assert!(
            inp.handle(Event::Waiting("none".into()), &mut out)
                .is_some()
        );
        assert!(
            inp.handle(Event::Waiting("none".into()), &mut out)
                .is_none()
        );
        // A stream that stalls and comes back without samples logs its lines once.
        assert!(
            inp.handle(Event::Connected("up".into()), &mut out)
                .is_some()
        );
        assert!(inp.handle(Event::Lost("gone".into()), &mut out).is_none());
        assert!(
            inp.handle(Event::Connected("up".into()), &mut out)
                .is_none()
        );
        // Back 2 s after its last sample (stamp 10.24375): 319 samples were not sent.
        out.clear();
        inp.handle(samples(10.24375 + 2.0, 16, 160.0), &mut out);
        assert_eq!(inp.lost, 319);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].first_sample, 40 + 319);
        // Samples the inlet dropped count too.
        out.clear();
        inp.handle(
            Event::Samples {
                stamps: vec![20.0],
                data: vec![0.0; EEG_CHANNELS],
                lost: 5,
            },
            &mut out,
        );
        assert_eq!(inp.lost, 324);
        // Samples flowed: the lines are logged again.
        assert!(inp.handle(Event::Lost("gone".into()), &mut out).is_some());
    }
}
