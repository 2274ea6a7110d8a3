//! From EEG to feature vectors (seed 000 §2.1): the 13 electrodes, windows inside each annotated
//! segment, Welch's periodogram and twelve 2 Hz log-power components per channel (156 features),
//! and the standardisation stored with the model so training and online use are identical.

use crate::edf::{Annotation, EdfFile};
use crate::recentre::Recentring;
use crate::welch::{Welch, log_components};

/// Why features cannot be computed: a family or a rate they do not support, a recording without
/// one of the electrodes. The messages name the option, the family or the electrode; the
/// callers add the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// `--features` names no family.
    #[error("--features: expected one of welch, tangent, riemann, found {found:?}")]
    UnknownFamily {
        /// The name given.
        found: String,
    },
    /// The family's band-pass cannot be designed at the sampling rate.
    #[error(
        "{} features: the {lo_hz}-{hi_hz} Hz band-pass needs a rate above {} Hz, found {fs} Hz",
        .family.name(),
        2.0 * .hi_hz
    )]
    BandPassRate {
        /// The family.
        family: Family,
        /// The band's lower edge, Hz.
        lo_hz: f64,
        /// The band's upper edge, Hz.
        hi_hz: f64,
        /// The sampling rate, Hz.
        fs: f64,
    },
    /// The recording has no EEG signal of this electrode.
    #[error("no EEG signal labelled {label}")]
    MissingSignal {
        /// The electrode.
        label: String,
    },
    /// Welch's periodogram cannot be set up with these parameters.
    #[error(
        "Welch: expected fs > 0, nperseg >= 2 and noverlap < nperseg, found fs {fs}, nperseg {nperseg}, noverlap {noverlap}"
    )]
    Welch {
        /// Sampling rate, Hz.
        fs: f64,
        /// Samples per segment.
        nperseg: usize,
        /// Overlap of the segments, samples.
        noverlap: usize,
    },
}

/// The seed's electrodes, in feature order.
pub const ELECTRODES: [&str; 13] = [
    "Fz", "FCz", "FC1", "FC2", "Cz", "C1", "C2", "C3", "C4", "CPz", "CP1", "CP2", "Pz",
];

/// Which features a model uses; stored in the model file (absent in version 1 files: Welch).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// The seed's: Welch log-power, `components` per channel (the default).
    #[default]
    Welch,
    /// The 8-30 Hz band-passed window's covariance in the log-Euclidean tangent space,
    /// n (n + 1) / 2 features ([`crate::tangent`]); needs every electrode.
    Tangent,
    /// As `Tangent`, each covariance first re-centred at its recording's running Riemannian
    /// mean ([`crate::recentre`]): features of a recording, computed in time order
    /// ([`Extractor::features_in`]).
    Riemann,
}

impl Family {
    /// The family's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Family::Welch => "welch",
            Family::Tangent => "tangent",
            Family::Riemann => "riemann",
        }
    }

    /// The family named `s`.
    pub fn parse(s: &str) -> Result<Family, FeatureError> {
        match s {
            "welch" => Ok(Family::Welch),
            "tangent" => Ok(Family::Tangent),
            "riemann" => Ok(Family::Riemann),
            _ => Err(FeatureError::UnknownFamily {
                found: s.to_string(),
            }),
        }
    }
}

/// How features are computed; stored in the model file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeatureSpec {
    /// Sampling rate, Hz.
    pub fs: f64,
    /// Window length, samples (2 s).
    pub window: usize,
    /// Window step inside a segment, samples (100 ms).
    pub step: usize,
    /// Welch segment length.
    pub nperseg: usize,
    /// Welch overlap.
    pub noverlap: usize,
    /// Lowest component edge, Hz.
    pub band_lo_hz: f64,
    /// Component width, Hz.
    pub width_hz: f64,
    /// Components per channel.
    pub components: usize,
    /// Feature family (Welch unless a model file says otherwise).
    #[serde(default)]
    pub family: Family,
}

impl FeatureSpec {
    /// Length of the full feature vector of `n_channels` channels.
    pub fn n_features(&self, n_channels: usize) -> usize {
        match self.family {
            Family::Welch => n_channels * self.components,
            Family::Tangent | Family::Riemann => crate::tangent::dimension(n_channels),
        }
    }

    /// The band-pass the family applies to the stream before windowing (None: raw samples).
    pub fn prefilter(&self) -> Result<Option<Vec<f64>>, FeatureError> {
        match self.family {
            Family::Welch => Ok(None),
            Family::Tangent | Family::Riemann => {
                let (lo, hi) = crate::bandpass::BAND_HZ;
                crate::bandpass::firwin_bandpass(crate::bandpass::TAPS, lo, hi, self.fs)
                    .map(Some)
                    .ok_or(FeatureError::BandPassRate {
                        family: self.family,
                        lo_hz: lo,
                        hi_hz: hi,
                        fs: self.fs,
                    })
            }
        }
    }

    /// `channels` through the family's band-pass (a copy when there is none).
    pub fn prefiltered(&self, channels: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, FeatureError> {
        Ok(match self.prefilter()? {
            None => channels.to_vec(),
            Some(h) => channels
                .iter()
                .map(|c| crate::bandpass::filter(&h, c))
                .collect(),
        })
    }
}

impl Default for FeatureSpec {
    fn default() -> Self {
        Self {
            fs: 160.0,
            window: 320,
            step: 16,
            nperseg: 80,
            noverlap: 40,
            band_lo_hz: 4.0,
            width_hz: 2.0,
            components: 12,
            family: Family::Welch,
        }
    }
}

/// One labelled window of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Trial (annotated segment) index within the recording.
    pub trial: usize,
    /// Class: T0 -> 0, T1 -> 1, T2 -> -1.
    pub label: i8,
    /// First sample.
    pub start: usize,
}

/// Class of an EEGMMIDB annotation: T0 rest (0), T1 left fist (1), T2 right fist (-1).
pub fn class_of(text: &str) -> Option<i8> {
    match text {
        "T0" => Some(0),
        "T1" => Some(1),
        "T2" => Some(-1),
        _ => None,
    }
}

/// The 13 channels of a recording, physical values.
pub fn channels(edf: &EdfFile) -> Result<Vec<Vec<f64>>, FeatureError> {
    ELECTRODES
        .iter()
        .map(|e| {
            edf.signal_index(e)
                .and_then(|i| edf.physical(i))
                .ok_or_else(|| FeatureError::MissingSignal {
                    label: e.to_string(),
                })
        })
        .collect()
}

/// Windows of `spec.window` samples every `spec.step` inside each annotated segment.
pub fn windows(annotations: &[Annotation], spec: &FeatureSpec, n_samples: usize) -> Vec<Window> {
    let mut out = Vec::new();
    for (trial, a) in annotations.iter().enumerate() {
        let Some(label) = class_of(&a.text) else {
            continue;
        };
        let start = (a.onset_s * spec.fs).round() as usize;
        let end = ((a.onset_s + a.duration_s.unwrap_or(0.0)) * spec.fs).round() as usize;
        let mut s = start;
        while s + spec.window <= end.min(n_samples) {
            out.push(Window {
                trial,
                label,
                start: s,
            });
            s += spec.step;
        }
    }
    out
}

/// One recording's feature state ([`Extractor::recording`]).
#[derive(Debug, Clone)]
pub struct Recording(Option<Recentring>);

/// The feature extractor: one Welch plan reused for every channel and window.
pub struct Extractor {
    spec: FeatureSpec,
    welch: Welch,
    freqs: Vec<f64>,
}

impl Extractor {
    /// An extractor for `spec`.
    pub fn new(spec: FeatureSpec) -> Result<Self, FeatureError> {
        let welch = Welch::new(spec.fs, spec.nperseg, spec.noverlap)?;
        let freqs = welch.frequencies();
        Ok(Self { spec, welch, freqs })
    }

    /// A recording's feature state, to be passed to [`Self::features_in`] for its windows in
    /// time order: the running mean of the `riemann` family, nothing for the others.
    pub fn recording(&self) -> Recording {
        Recording(
            (self.spec.family == Family::Riemann)
                .then(|| Recentring::new(self.spec.fs, crate::recentre::TAU_S)),
        )
    }

    /// Features of the window at `offset` of `channels` whose first sample is `sample` in its
    /// recording `rec` (windows in time order), computed only for the channels where `needed`
    /// is true (as [`Self::features_of`]; empty: all): every family, the one entry point of
    /// the training data and the online classifier.
    pub fn features_in(
        &self,
        rec: &mut Recording,
        channels: &[Vec<f64>],
        offset: usize,
        sample: u64,
        needed: &[bool],
    ) -> Option<Vec<f64>> {
        match &mut rec.0 {
            Some(r) if self.spec.family == Family::Riemann => {
                let c = crate::tangent::covariance(channels, offset, self.spec.window)?;
                r.step(&c, sample)
            }
            _ => self.features_of(channels, offset, needed),
        }
    }

    /// Features of the windows at `starts` of the whole recording `channels` (the family's
    /// band-passed stream), as the online classifier computes them: riemann's mean follows the
    /// recording's windows on the decision period's grid from sample 0 (every 100 ms, one per
    /// decision online, labelled or not: [`crate::recentre`]) and each window of `starts` is
    /// re-centred at the mean of the grid windows that start before it, whatever the
    /// evaluation's own step and in time order whatever the order of `starts`; the other
    /// families are per window. The error: the first start whose window has no features (out
    /// of range, or a covariance not positive definite).
    pub fn recording_features(
        &self,
        channels: &[Vec<f64>],
        starts: &[usize],
    ) -> Result<Vec<Vec<f64>>, usize> {
        if self.spec.family != Family::Riemann {
            return starts
                .iter()
                .map(|&s| self.features(channels, s).ok_or(s))
                .collect();
        }
        let w = self.spec.window;
        let len = channels.first().map_or(0, |c| c.len());
        let mut r = Recentring::new(self.spec.fs, crate::recentre::TAU_S);
        let period = r.period() as usize;
        let mut order: Vec<usize> = (0..starts.len()).collect();
        order.sort_by_key(|&i| starts[i]);
        let mut grid = 0usize;
        let mut out = vec![Vec::new(); starts.len()];
        for i in order {
            let s = starts[i];
            while grid < s && grid + w <= len {
                if let Some(c) = crate::tangent::covariance(channels, grid, w) {
                    r.include(&c, grid as u64);
                }
                grid += period;
            }
            let c = crate::tangent::covariance(channels, s, w).ok_or(s)?;
            out[i] = r.features(&c).ok_or(s)?;
        }
        Ok(out)
    }

    /// Features of the window like [`Self::features`], but computed only for the channels where
    /// `needed` is true (the others are NaN): the online path skips the electrodes the feature
    /// selection dropped.
    pub fn features_of(
        &self,
        channels: &[Vec<f64>],
        start: usize,
        needed: &[bool],
    ) -> Option<Vec<f64>> {
        if self.spec.family != Family::Welch {
            return self.features(channels, start);
        }
        let mut out = Vec::with_capacity(channels.len() * self.spec.components);
        for (c, ch) in channels.iter().enumerate() {
            if !needed.get(c).copied().unwrap_or(true) {
                out.extend(std::iter::repeat_n(f64::NAN, self.spec.components));
                continue;
            }
            out.extend(self.welch_channel(ch, start)?);
        }
        Some(out)
    }

    /// The Welch features of one channel's window starting at `start`: `components` log band
    /// powers, or None where the window runs past the channel or cannot be estimated.
    fn welch_channel(&self, ch: &[f64], start: usize) -> Option<Vec<f64>> {
        let seg = ch.get(start..start + self.spec.window)?;
        let psd = self.welch.psd(seg)?;
        log_components(
            &self.freqs,
            &psd,
            self.spec.band_lo_hz,
            self.spec.width_hz,
            self.spec.components,
        )
    }

    /// Features of the window starting at `start` of `channels`: Welch: channel-major,
    /// `components` per channel; tangent: the tangent vector of the window of `channels`, which
    /// must be the band-passed stream ([`FeatureSpec::prefiltered`]); riemann: None (its
    /// features depend on the recording's earlier windows: [`Self::features_in`]).
    pub fn features(&self, channels: &[Vec<f64>], start: usize) -> Option<Vec<f64>> {
        match self.spec.family {
            Family::Welch => {}
            Family::Tangent => return crate::tangent::features(channels, start, self.spec.window),
            Family::Riemann => return None,
        }
        let mut out = Vec::with_capacity(channels.len() * self.spec.components);
        for ch in channels {
            out.extend(self.welch_channel(ch, start)?);
        }
        Some(out)
    }
}

/// Per-feature standardisation (z-score), fitted on training data and stored with the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Standardizer {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (population; 1 where a feature is constant, as scikit-learn does).
    pub scale: Vec<f64>,
}

impl Standardizer {
    /// Fits on the rows `x`.
    pub fn fit(x: &[Vec<f64>]) -> Self {
        let n = x.len().max(1) as f64;
        let d = x.first().map(|r| r.len()).unwrap_or(0);
        let mean: Vec<f64> = (0..d)
            .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let scale = (0..d)
            .map(|j| {
                let v = x.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n;
                if v > 0.0 { v.sqrt() } else { 1.0 }
            })
            .collect();
        Self { mean, scale }
    }

    /// The standardised copy of `row`.
    pub fn apply(&self, row: &[f64]) -> Vec<f64> {
        row.iter()
            .zip(self.mean.iter().zip(&self.scale))
            .map(|(v, (m, s))| (v - m) / s)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Settings, generate};

    /// The riemann family's batch features (the mean on the 100 ms grid, labelled windows
    /// re-centred at it) equal the stream's, window by window at every labelled window the
    /// stream decides, with the evaluation's windows every 400 ms and the stream deciding every
    /// 100 ms, some windows twice (a late chunk: the mean must not move twice); the batch of the
    /// same windows in reverse order is the same. Negative control: a mean that follows the labelled windows only differs.
    #[test]
    fn riemann_batch_features_equal_the_streams() {
        let spec = FeatureSpec {
            family: Family::Riemann,
            step: 64,
            ..FeatureSpec::default()
        };
        let ex = Extractor::new(spec).unwrap();
        let rec = generate(&Settings {
            trials: 8,
            seed: 5,
            ..Settings::default()
        });
        let ch = spec.prefiltered(&rec.channels).unwrap();
        let n = ch[0].len();
        let starts: Vec<usize> = windows(&rec.annotations, &spec, n)
            .iter()
            .map(|w| w.start)
            .collect();
        let batch = ex.recording_features(&ch, &starts).unwrap();
        let reversed: Vec<usize> = starts.iter().rev().copied().collect();
        let back = ex.recording_features(&ch, &reversed).unwrap();
        assert!(
            back.iter().rev().eq(batch.iter()),
            "the order of the windows matters"
        );
        let mut stream = ex.recording();
        let (mut shared, mut worst) = (0, 0.0f64);
        let mut g = 0;
        while g + spec.window <= n {
            let repeats = if (g / 16) % 7 == 3 { 2 } else { 1 };
            for rep in 0..repeats {
                // The repeat is re-centred at the mean that now includes its window (the
                // batch has no such decision); what it must not do is move the mean again,
                // which every later window shows.
                let f = ex.features_in(&mut stream, &ch, g, g as u64, &[]).unwrap();
                if let Some(i) = starts.iter().position(|&s| s == g).filter(|_| rep == 0) {
                    let d = f.iter().zip(&batch[i]).map(|(a, b)| (a - b).abs());
                    worst = worst.max(d.fold(0.0, f64::max));
                    shared += 1;
                }
            }
            g += 16;
        }
        assert!(shared > starts.len() / 2, "{shared} of {}", starts.len());
        assert!(worst < 1e-9, "batch and stream differ by {worst}");
        let mut labelled = ex.recording();
        let mut off = 0.0f64;
        for (i, &s) in starts.iter().enumerate() {
            let f = ex
                .features_in(&mut labelled, &ch, s, s as u64, &[])
                .unwrap();
            off = off.max(
                f.iter()
                    .zip(&batch[i])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max),
            );
        }
        assert!(
            off > 1e-3,
            "the labelled-only mean gives the same features ({off})"
        );
        // The stateless entry point refuses the family (its features need the recording).
        assert!(ex.features(&ch, starts[0]).is_none());
    }
}
