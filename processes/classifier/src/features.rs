//! From EEG to feature vectors (seed 000 §2.1): the 13 electrodes, windows inside each annotated
//! segment, Welch's periodogram and twelve 2 Hz log-power components per channel (156 features),
//! and the standardisation stored with the model so training and online use are identical.

use crate::edf::{Annotation, EdfFile};
use crate::welch::{Welch, log_components};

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
}

impl Family {
    /// The family's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Family::Welch => "welch",
            Family::Tangent => "tangent",
        }
    }

    /// The family named `s`.
    pub fn parse(s: &str) -> Result<Family, String> {
        match s {
            "welch" => Ok(Family::Welch),
            "tangent" => Ok(Family::Tangent),
            _ => Err(format!(
                "--features: expected one of welch, tangent, found {s:?}"
            )),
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
            Family::Tangent => crate::tangent::dimension(n_channels),
        }
    }

    /// The band-pass the family applies to the stream before windowing (None: raw samples).
    pub fn prefilter(&self) -> Result<Option<Vec<f64>>, String> {
        match self.family {
            Family::Welch => Ok(None),
            Family::Tangent => {
                let (lo, hi) = crate::bandpass::BAND_HZ;
                crate::bandpass::firwin_bandpass(crate::bandpass::TAPS, lo, hi, self.fs)
                    .map(Some)
                    .ok_or_else(|| {
                        format!(
                            "tangent features: the {lo}-{hi} Hz band-pass needs a rate above {} Hz, found {} Hz",
                            2.0 * hi,
                            self.fs
                        )
                    })
            }
        }
    }

    /// `channels` through the family's band-pass (a copy when there is none).
    pub fn prefiltered(&self, channels: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> {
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
pub fn channels(edf: &EdfFile) -> Result<Vec<Vec<f64>>, String> {
    ELECTRODES
        .iter()
        .map(|e| {
            edf.signal_index(e)
                .and_then(|i| edf.physical(i))
                .ok_or_else(|| format!("no EEG signal labelled {e}"))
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

/// The feature extractor: one Welch plan reused for every channel and window.
pub struct Extractor {
    spec: FeatureSpec,
    welch: Welch,
    freqs: Vec<f64>,
}

impl Extractor {
    /// An extractor for `spec`.
    pub fn new(spec: FeatureSpec) -> Result<Self, String> {
        let welch = Welch::new(spec.fs, spec.nperseg, spec.noverlap)?;
        let freqs = welch.frequencies();
        Ok(Self { spec, welch, freqs })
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
        if self.spec.family == Family::Tangent {
            return self.features(channels, start);
        }
        let mut out = Vec::with_capacity(channels.len() * self.spec.components);
        for (c, ch) in channels.iter().enumerate() {
            if !needed.get(c).copied().unwrap_or(true) {
                out.extend(std::iter::repeat_n(f64::NAN, self.spec.components));
                continue;
            }
            let seg = ch.get(start..start + self.spec.window)?;
            let psd = self.welch.psd(seg)?;
            out.extend(log_components(
                &self.freqs,
                &psd,
                self.spec.band_lo_hz,
                self.spec.width_hz,
                self.spec.components,
            )?);
        }
        Some(out)
    }

    /// Features of the window starting at `start` of `channels`: Welch: channel-major,
    /// `components` per channel; tangent: the tangent vector of the window of `channels`, which
    /// must be the band-passed stream ([`FeatureSpec::prefiltered`]).
    pub fn features(&self, channels: &[Vec<f64>], start: usize) -> Option<Vec<f64>> {
        if self.spec.family == Family::Tangent {
            return crate::tangent::features(channels, start, self.spec.window);
        }
        let mut out = Vec::with_capacity(channels.len() * self.spec.components);
        for ch in channels {
            let seg = ch.get(start..start + self.spec.window)?;
            let psd = self.welch.psd(seg)?;
            out.extend(log_components(
                &self.freqs,
                &psd,
                self.spec.band_lo_hz,
                self.spec.width_hz,
                self.spec.components,
            )?);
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
