//! The EEG source's core: a recording (or synthetic EEG) cut into `bmi/eeg` chunks of about
//! 100 ms as an amplifier would stream it: looped as it is ([`EegReplay`]), or cued by the
//! scenario ([`crate::cued`]); [`EegStream`] is either, from the graph config.

use crate::cued::{Cue, CuedReplay};
use crate::edf::{EdfError, EdfFile};
use crate::features::{FeatureError, channels};
use crate::synthetic::{Settings, generate};
use stack_ipc::{EEG_CHANNELS, EEG_CHUNK, EegChunk, Header};

/// Why a recording cannot be streamed (looped, cued or replayed through a model) or the
/// config's `[bmi.eeg]` names no stream: errors name the key and the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceError {
    /// The recording is not a usable EDF file.
    #[error(transparent)]
    Edf(#[from] EdfError),
    /// The recording lacks one of the electrodes.
    #[error("{file}: {source}")]
    Channels {
        /// The recording.
        file: String,
        /// The electrode it lacks.
        source: FeatureError,
    },
    /// The recording has no sampling rate for Fz.
    #[error("{file}: no sample rate for Fz")]
    NoRate {
        /// The recording.
        file: String,
    },
    /// Samples that are not the 13 channels of one length.
    #[error("expected {n} non-empty channels of equal length", n = EEG_CHANNELS)]
    Shape,
    /// A sampling rate out of range.
    #[error("sample rate: expected 1..=100000 Hz, found {fs}")]
    Rate {
        /// The rate, Hz.
        fs: f64,
    },
    /// A cued replay's recording with less than 2 s of rest.
    #[error("{file}: expected at least 2 s of rest (T0) annotations, found {found_s:.1} s")]
    Rest {
        /// The recording.
        file: String,
        /// Its rest, s.
        found_s: f64,
    },
    /// A cued replay's recording without an imagery segment of a cue's side.
    #[error(
        "{file}: no {} annotation for a cue to the {}",
        if *.class == 1 { "T1" } else { "T2" },
        if *.class == 1 { "left" } else { "right" }
    )]
    NoImagery {
        /// The recording.
        file: String,
        /// The cue's class: 1 left, -1 right.
        class: i8,
    },
    /// The config has no `[bmi.eeg]`.
    #[error("the graph config has no [bmi.eeg] table")]
    NoEegTable,
    /// A cued replay without `bmi.eeg.recording`.
    #[error("bmi.eeg.recording: a cued replay needs a recording")]
    NoRecording,
    /// The recording `bmi.eeg.recording` names cannot be streamed.
    #[error("bmi.eeg.recording: {0}")]
    Recording(#[source] Box<SourceError>),
    /// The model's features cannot be computed (the online core of a replay).
    #[error(transparent)]
    Features(#[from] FeatureError),
}

/// Samples of the 13 electrodes and their rate, replayed chunk by chunk.
#[derive(Debug, Clone)]
pub struct EegReplay {
    data: Vec<Vec<f64>>,
    fs: f64,
    per_chunk: usize,
    pos: usize,
    sample_index: u64,
}

impl EegReplay {
    /// The 13 electrodes of the EDF+ recording at `path`; errors name the file.
    pub fn from_edf(path: &std::path::Path) -> Result<Self, SourceError> {
        let f = EdfFile::read(path)?;
        let ch = channels(&f).map_err(|source| SourceError::Channels {
            file: path.display().to_string(),
            source,
        })?;
        let fs = f
            .signal_index("Fz")
            .and_then(|i| f.sample_rate(i))
            .ok_or_else(|| SourceError::NoRate {
                file: path.display().to_string(),
            })?;
        Self::new(ch, fs)
    }

    /// Synthetic EEG (the generator's defaults, 60 trials).
    pub fn synthetic() -> Result<Self, SourceError> {
        let r = generate(&Settings {
            trials: 60,
            ..Settings::default()
        });
        Self::new(r.channels, r.fs)
    }

    /// Replays `data` (13 channels of equal, non-zero length) sampled at `fs` Hz.
    pub fn new(data: Vec<Vec<f64>>, fs: f64) -> Result<Self, SourceError> {
        if data.len() != EEG_CHANNELS
            || data[0].is_empty()
            || data.iter().any(|c| c.len() != data[0].len())
        {
            return Err(SourceError::Shape);
        }
        if !(fs.is_finite() && (1.0..=100_000.0).contains(&fs)) {
            return Err(SourceError::Rate { fs });
        }
        Ok(Self {
            per_chunk: ((0.1 * fs).round() as usize).clamp(1, EEG_CHUNK),
            data,
            fs,
            pos: 0,
            sample_index: 0,
        })
    }

    /// The stream's period between chunks, ns.
    pub fn period_ns(&self) -> u64 {
        (self.per_chunk as f64 / self.fs * 1e9).round() as u64
    }

    /// The next chunk, stamped `stamp_ns` (the instant of its last sample).
    pub fn next_chunk(&mut self, stamp_ns: u64) -> EegChunk {
        let n = self.data[0].len();
        let mut c = EegChunk {
            header: Header { seq: 0, stamp_ns },
            fs: self.fs,
            first_sample: self.sample_index,
            samples: self.per_chunk as u32,
            channels: EEG_CHANNELS as u32,
            ..EegChunk::default()
        };
        for (ch, x) in self.data.iter().enumerate() {
            for k in 0..self.per_chunk {
                c.data[ch * EEG_CHUNK + k] = x[(self.pos + k) % n];
            }
        }
        self.pos = (self.pos + self.per_chunk) % n;
        self.sample_index += self.per_chunk as u64;
        c
    }
}

/// The EEG a graph config asks for: its `[bmi.eeg]` recording looped or cued by the obstacles
/// of `[world]`, or synthetic EEG without a recording.
#[derive(Debug, Clone)]
pub enum EegStream {
    /// Looped.
    Loop(EegReplay),
    /// Cued; `end` is the scenario-time sample index the next chunk ends at.
    Cued {
        /// The replay.
        replay: CuedReplay,
        /// Next chunk's end.
        end: usize,
    },
}

/// The cues of a scenario: each obstacle's appearance and the side the user means to evade.
pub fn cues(world: &stack_config::WorldSection) -> Vec<Cue> {
    world
        .obstacles
        .iter()
        .map(|o| Cue {
            at_s: o.appear_at_s,
            class: o.intent.class(),
        })
        .collect()
}

impl EegStream {
    /// The stream of `[bmi.eeg]` (`eeg`; None: the config has no such table), cued by the
    /// obstacles of `world` for a cued replay; errors name the key and the file.
    pub fn new(
        eeg: Option<&stack_config::EegSection>,
        world: &stack_config::WorldSection,
    ) -> Result<Self, SourceError> {
        let eeg = eeg.ok_or(SourceError::NoEegTable)?;
        let path = eeg.recording.as_ref().map(std::path::Path::new);
        let recording = |e| SourceError::Recording(Box::new(e));
        match (eeg.replay, path) {
            (stack_config::EegReplay::Cued, Some(p)) => Ok(Self::Cued {
                replay: CuedReplay::from_edf(p, &cues(world), eeg.trial).map_err(recording)?,
                end: 0,
            }),
            (stack_config::EegReplay::Cued, None) => Err(SourceError::NoRecording),
            (stack_config::EegReplay::Loop, Some(p)) => {
                EegReplay::from_edf(p).map(Self::Loop).map_err(recording)
            }
            (stack_config::EegReplay::Loop, None) => EegReplay::synthetic().map(Self::Loop),
        }
    }

    /// The period between chunks, ns.
    pub fn period_ns(&self) -> u64 {
        match self {
            Self::Loop(r) => r.period_ns(),
            Self::Cued { replay, .. } => {
                (replay.per_chunk() as f64 / replay.fs() * 1e9).round() as u64
            }
        }
    }

    /// The stream's first chunk ends at scenario time `t_s` (a cued stream is tied to the
    /// scenario's clock).
    pub fn start_at(&mut self, t_s: f64) {
        if let Self::Cued { replay, end } = self {
            *end = (t_s.max(0.0) * replay.fs()).round() as usize;
        }
    }

    /// The next chunk, stamped `stamp_ns`.
    pub fn next_chunk(&mut self, stamp_ns: u64) -> EegChunk {
        match self {
            Self::Loop(r) => r.next_chunk(stamp_ns),
            Self::Cued { replay, end } => {
                *end = (*end).max(replay.per_chunk());
                let c = replay.chunk(*end, stamp_ns);
                *end += replay.per_chunk();
                c
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_loop_over_the_recording() {
        let data: Vec<Vec<f64>> = (0..13)
            .map(|c| (0..40).map(|k| (c * 100 + k) as f64).collect())
            .collect();
        let mut r = EegReplay::new(data, 160.0).unwrap();
        assert_eq!(r.period_ns(), 100_000_000);
        let a = r.next_chunk(1);
        assert!(a.check().is_ok());
        assert_eq!((a.samples, a.first_sample), (16, 0));
        assert_eq!(a.data[EEG_CHUNK + 3], 103.0);
        r.next_chunk(2);
        let c = r.next_chunk(3);
        // Samples 32..48 wrap around the 40-sample recording.
        assert_eq!(c.data[7], 39.0);
        assert_eq!(c.data[8], 0.0);
        assert_eq!(c.first_sample, 32);
        assert!(EegReplay::new(vec![vec![1.0]; 12], 160.0).is_err());
        assert!(EegReplay::new(vec![vec![1.0]; 13], f64::NAN).is_err());
    }
}
