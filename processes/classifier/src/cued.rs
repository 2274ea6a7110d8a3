//! The cued EEG replay: a recording replayed as a user would produce it in the scenario. While
//! the path is clear the stream is rest EEG (the recording's T0 segments, one after another);
//! from the moment an obstacle appears it is an imagery segment of the side the user means to
//! evade to (T1 left, T2 right), taken from the recording, then rest again. The classifier sees
//! only the EEG, never the label. Which imagery segment and where in the rest background a run
//! starts is its `trial`, so trials see different EEG.

use crate::edf::EdfFile;
use crate::features::{channels, class_of};
use crate::source::SourceError;
use stack_ipc::{EEG_CHANNELS, EEG_CHUNK, EegChunk, Header};

/// One cue: from scenario time `at_s` the user imagines moving to side `class` (1 / -1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cue {
    /// Scenario time the obstacle appears, s.
    pub at_s: f64,
    /// The intended class: 1 left (T1), -1 right (T2).
    pub class: i8,
}

/// The replay.
#[derive(Debug, Clone)]
pub struct CuedReplay {
    data: Vec<Vec<f64>>,
    fs: f64,
    /// Sample indices of the rest background, in order.
    rest: Vec<usize>,
    /// For each cue, the (start, length) of its imagery segment in the recording.
    imagery: Vec<(Cue, usize, usize)>,
    rest_offset: usize,
    per_chunk: usize,
}

/// Sample ranges (start, length) of the recording's segments of class `class`.
fn segments(f: &EdfFile, fs: f64, n: usize, class: i8) -> Vec<(usize, usize)> {
    f.annotations
        .iter()
        .filter(|a| class_of(&a.text) == Some(class))
        .filter_map(|a| {
            let start = (a.onset_s * fs).round() as usize;
            let len = (a.duration_s.unwrap_or(0.0) * fs).round() as usize;
            (len > 0 && start + len <= n).then_some((start, len))
        })
        .collect()
}

impl CuedReplay {
    /// The replay of the EDF+ recording at `path` for `cues`, trial `trial`; errors name the
    /// file and say what is missing.
    pub fn from_edf(path: &std::path::Path, cues: &[Cue], trial: u32) -> Result<Self, SourceError> {
        let f = EdfFile::read(path)?;
        let file = || path.display().to_string();
        let data = channels(&f).map_err(|source| SourceError::Channels {
            file: file(),
            source,
        })?;
        let fs = f
            .signal_index("Fz")
            .and_then(|i| f.sample_rate(i))
            .ok_or_else(|| SourceError::NoRate { file: file() })?;
        let n = data[0].len();
        let rest: Vec<usize> = segments(&f, fs, n, 0)
            .into_iter()
            .flat_map(|(s, l)| s..s + l)
            .collect();
        if rest.len() < (2.0 * fs) as usize {
            return Err(SourceError::Rest {
                file: file(),
                found_s: rest.len() as f64 / fs,
            });
        }
        let mut imagery = Vec::new();
        for c in cues {
            let segs = segments(&f, fs, n, c.class);
            if segs.is_empty() {
                return Err(SourceError::NoImagery {
                    file: file(),
                    class: c.class,
                });
            }
            let (s, l) = segs[trial as usize % segs.len()];
            imagery.push((*c, s, l));
        }
        let rest_offset = (trial as usize * (7.0 * fs) as usize) % rest.len();
        Ok(Self {
            per_chunk: ((0.1 * fs).round() as usize).clamp(1, EEG_CHUNK),
            data,
            fs,
            rest,
            imagery,
            rest_offset,
        })
    }

    /// The sampling rate, Hz.
    pub fn fs(&self) -> f64 {
        self.fs
    }

    /// Samples per chunk (about 100 ms).
    pub fn per_chunk(&self) -> usize {
        self.per_chunk
    }

    /// The recording sample the stream plays at scenario-time sample index `k` (time k / fs),
    /// and whether it is imagery.
    pub fn source(&self, k: usize) -> (usize, bool) {
        let t = k as f64 / self.fs;
        for (c, start, len) in &self.imagery {
            let into = ((t - c.at_s) * self.fs).round();
            if into >= 0.0 && (into as usize) < *len {
                return (start + into as usize, true);
            }
        }
        (self.rest[(self.rest_offset + k) % self.rest.len()], false)
    }

    /// The chunk of the `per_chunk` samples that end at scenario-time sample index `end`
    /// (exclusive), stamped `stamp_ns`.
    pub fn chunk(&self, end: usize, stamp_ns: u64) -> EegChunk {
        let n = self.per_chunk;
        let first = end.saturating_sub(n);
        let mut c = EegChunk {
            header: Header { seq: 0, stamp_ns },
            fs: self.fs,
            first_sample: first as u64,
            samples: (end - first) as u32,
            channels: EEG_CHANNELS as u32,
            ..EegChunk::default()
        };
        for (i, k) in (first..end).enumerate() {
            let (src, _) = self.source(k);
            for (ch, x) in self.data.iter().enumerate() {
                c.data[ch * EEG_CHUNK + i] = x[src];
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Settings, generate, write_edf};

    #[test]
    fn rest_until_the_cue_then_the_intended_imagery_then_rest() {
        let dir = std::env::temp_dir().join(format!("stack-cued-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.edf");
        let rec = generate(&Settings {
            trials: 6,
            seed: 3,
            ..Settings::default()
        });
        write_edf(&rec, &p).unwrap();
        let cue = Cue {
            at_s: 2.5,
            class: -1,
        };
        let r = CuedReplay::from_edf(&p, &[cue], 1).unwrap();
        let f = EdfFile::read(&p).unwrap();
        let label_at = |src: usize| {
            let t = src as f64 / r.fs();
            f.annotations
                .iter()
                .find(|a| t >= a.onset_s && t < a.onset_s + a.duration_s.unwrap_or(0.0))
                .and_then(|a| class_of(&a.text))
        };
        let fs = r.fs();
        for k in 0..(10.0 * fs) as usize {
            let (src, imagery) = r.source(k);
            let t = k as f64 / fs;
            let want = if (2.5..2.5 + 4.0).contains(&t) {
                Some(-1)
            } else {
                Some(0)
            };
            if (t - 2.5).abs() > 0.02 && (t - 6.5).abs() > 0.2 {
                assert_eq!(label_at(src), want, "t = {t}");
                assert_eq!(imagery, want == Some(-1), "t = {t}");
            }
        }
        let c = r.chunk(400, 9);
        assert!(c.check().is_ok());
        assert_eq!((c.samples, c.first_sample), (16, 384));
        // Another trial takes another imagery segment and another rest background.
        let other = CuedReplay::from_edf(&p, &[cue], 2).unwrap();
        assert_ne!(r.source(0), other.source(0));
        assert_ne!(
            r.source((3.0 * fs) as usize),
            other.source((3.0 * fs) as usize)
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
