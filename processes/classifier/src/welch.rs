//! Welch's periodogram (seed 000 §2.1: the power spectral density of each channel) with the exact
//! conventions of `scipy.signal.welch`: periodic Hann window, segments at k (nperseg - noverlap),
//! each segment's mean removed (constant detrend), density scaling |rfft(w x)|^2 / (fs sum w^2),
//! one-sided (interior bins doubled, DC and Nyquist not), mean over segments.

use crate::features::FeatureError;
use realfft::RealFftPlanner;
use std::sync::Arc;

/// A Welch estimator for one segment length, with its FFT plan and window reused across calls.
pub struct Welch {
    fs: f64,
    nperseg: usize,
    step: usize,
    window: Vec<f64>,
    scale: f64,
    fft: Arc<dyn realfft::RealToComplex<f64>>,
}

impl Welch {
    /// An estimator at sampling rate `fs` with `nperseg` samples per segment and `noverlap` of
    /// overlap (0 <= noverlap < nperseg).
    pub fn new(fs: f64, nperseg: usize, noverlap: usize) -> Result<Self, FeatureError> {
        if nperseg < 2 || noverlap >= nperseg || !(fs.is_finite() && fs > 0.0) {
            return Err(FeatureError::Welch {
                fs,
                nperseg,
                noverlap,
            });
        }
        let window: Vec<f64> = (0..nperseg)
            .map(|n| 0.5 - 0.5 * (std::f64::consts::TAU * n as f64 / nperseg as f64).cos())
            .collect();
        let scale = 1.0 / (fs * window.iter().map(|w| w * w).sum::<f64>());
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nperseg);
        Ok(Self {
            fs,
            nperseg,
            step: nperseg - noverlap,
            window,
            scale,
            fft,
        })
    }

    /// The frequencies of the one-sided spectrum, Hz.
    pub fn frequencies(&self) -> Vec<f64> {
        (0..=self.nperseg / 2)
            .map(|k| k as f64 * self.fs / self.nperseg as f64)
            .collect()
    }

    /// Number of segments a signal of `len` samples gives.
    pub fn segments(&self, len: usize) -> usize {
        if len < self.nperseg {
            0
        } else {
            (len - self.nperseg) / self.step + 1
        }
    }

    /// The power spectral density of `x` (units^2 / Hz), one value per frequency; None when `x`
    /// is shorter than one segment.
    pub fn psd(&self, x: &[f64]) -> Option<Vec<f64>> {
        let nseg = self.segments(x.len());
        if nseg == 0 {
            return None;
        }
        let nbins = self.nperseg / 2 + 1;
        let mut acc = vec![0.0; nbins];
        let mut buf = self.fft.make_input_vec();
        let mut spec = self.fft.make_output_vec();
        for s in 0..nseg {
            let seg = &x[s * self.step..s * self.step + self.nperseg];
            let mean = seg.iter().sum::<f64>() / self.nperseg as f64;
            for ((b, &v), &w) in buf.iter_mut().zip(seg).zip(&self.window) {
                *b = (v - mean) * w;
            }
            // Lengths come from the plan itself, so the transform cannot fail.
            if self.fft.process(&mut buf, &mut spec).is_err() {
                return None;
            }
            for (a, c) in acc.iter_mut().zip(&spec) {
                *a += c.norm_sqr();
            }
        }
        let even = self.nperseg.is_multiple_of(2);
        for (k, a) in acc.iter_mut().enumerate() {
            let interior = k > 0 && !(even && k == nbins - 1);
            *a *= self.scale / nseg as f64 * if interior { 2.0 } else { 1.0 };
        }
        Some(acc)
    }
}

/// Seed 000 §2.1's spectral components: `count` components of `width_hz` from `f0_hz`, each the
/// log10 of the mean PSD over the bins whose frequency lies in [f0 + b w, f0 + (b + 1) w).
pub fn log_components(
    freqs: &[f64],
    psd: &[f64],
    f0_hz: f64,
    width_hz: f64,
    count: usize,
) -> Option<Vec<f64>> {
    (0..count)
        .map(|b| {
            let (lo, hi) = (
                f0_hz + b as f64 * width_hz,
                f0_hz + (b + 1) as f64 * width_hz,
            );
            let vals: Vec<f64> = freqs
                .iter()
                .zip(psd)
                .filter(|(f, _)| **f >= lo - 1e-9 && **f < hi - 1e-9)
                .map(|(_, p)| *p)
                .collect();
            (!vals.is_empty()).then(|| (vals.iter().sum::<f64>() / vals.len() as f64).log10())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_golden::welch::Golden;
    /// Against scipy.signal.welch on one real 13-channel window (tests/golden/welch_scipy.json),
    /// both segmentations, to 1e-9 relative; and the log components for both bands.
    #[test]
    fn matches_scipy_welch() {
        let g: Golden = stack_golden::load("welch_scipy.json");
        for e in &g.welch {
            let w = Welch::new(e.params.fs, e.params.nperseg, e.params.noverlap).unwrap();
            assert_eq!(w.segments(g.samples_uV[0].len()), e.n_segments);
            assert_eq!(w.frequencies(), e.freqs_hz);
            for (ch, want) in g.samples_uV.iter().zip(&e.pxx_uV2_per_Hz) {
                let got = w.psd(ch).unwrap();
                for (k, (a, b)) in got.iter().zip(want).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-9 * b.abs(),
                        "nperseg {} bin {k}: {a} vs {b}",
                        e.params.nperseg
                    );
                }
                for (band, comps) in &e.components_log10 {
                    let f0: f64 = band.split('-').next().unwrap().parse().unwrap();
                    let c = log_components(&w.frequencies(), &got, f0, 2.0, 12).unwrap();
                    let idx = g
                        .samples_uV
                        .iter()
                        .position(|x| std::ptr::eq(x, ch))
                        .unwrap();
                    for (a, b) in c.iter().zip(&comps[idx]) {
                        assert!(
                            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                            "band {band}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bad_parameters_and_short_signals_are_errors_not_panics() {
        assert!(Welch::new(160.0, 80, 80).is_err());
        assert!(Welch::new(0.0, 80, 40).is_err());
        let w = Welch::new(160.0, 80, 40).unwrap();
        assert!(w.psd(&[1.0; 79]).is_none());
        // A pure sinusoid puts its power at its frequency.
        let x: Vec<f64> = (0..320)
            .map(|n| (std::f64::consts::TAU * 10.0 * n as f64 / 160.0).sin())
            .collect();
        let p = w.psd(&x).unwrap();
        let peak = p
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert_eq!(w.frequencies()[peak], 10.0);
    }
}
