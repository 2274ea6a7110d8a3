//! The causal band-pass in front of the covariance features: a linear-phase FIR designed by the
//! window method exactly as `scipy.signal.firwin(numtaps, [lo, hi], pass_zero=False, fs=fs)`
//! does it (ideal band-pass sinc, Hamming window, unit gain at the band centre), applied as
//! `scipy.signal.lfilter(h, 1, x)`: zero initial state, causal, so the offline evaluation (the
//! whole recording filtered from its first sample) and the online stream (each sample filtered
//! as it arrives) compute the same samples.

/// Taps of the band-pass (group delay (taps - 1) / 2 = 40 samples, 0.25 s at 160 Hz).
pub const TAPS: usize = 81;
/// The seed's mu and beta band, Hz (seed 000 §2.1: event-related desynchronisation 8-30 Hz).
pub const BAND_HZ: (f64, f64) = (8.0, 30.0);

fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        let px = std::f64::consts::PI * x;
        px.sin() / px
    }
}

/// The taps of a band-pass `lo_hz`..`hi_hz` at rate `fs` (`scipy.signal.firwin` with
/// `pass_zero=False`, Hamming window, `scale=True`). None unless 0 < lo < hi < fs / 2 and
/// `numtaps` is odd (an even band-pass has a zero at Nyquist) and at least 3.
pub fn firwin_bandpass(numtaps: usize, lo_hz: f64, hi_hz: f64, fs: f64) -> Option<Vec<f64>> {
    let nyq = fs / 2.0;
    if !(numtaps >= 3 && numtaps % 2 == 1 && lo_hz > 0.0 && lo_hz < hi_hz && hi_hz < nyq) {
        return None;
    }
    let (left, right) = (lo_hz / nyq, hi_hz / nyq);
    let alpha = 0.5 * (numtaps - 1) as f64;
    let m = |n: usize| n as f64 - alpha;
    let mut h: Vec<f64> = (0..numtaps)
        .map(|n| right * sinc(right * m(n)) - left * sinc(left * m(n)))
        .collect();
    let denom = (numtaps - 1) as f64;
    for (n, v) in h.iter_mut().enumerate() {
        *v *= 0.54 - 0.46 * (2.0 * std::f64::consts::PI * n as f64 / denom).cos();
    }
    // Unit gain at the centre of the pass band.
    let f0 = 0.5 * (left + right);
    let s: f64 = h
        .iter()
        .enumerate()
        .map(|(n, v)| v * (std::f64::consts::PI * m(n) * f0).cos())
        .sum();
    for v in &mut h {
        *v /= s;
    }
    Some(h)
}

/// The whole signal `x` filtered by `h` from a zero state (`scipy.signal.lfilter(h, 1, x)`).
pub fn filter(h: &[f64], x: &[f64]) -> Vec<f64> {
    let mut f = Fir::new(h.to_vec());
    x.iter().map(|&v| f.step(v)).collect()
}

/// A streaming FIR: the last `taps` inputs, newest first, twice over in a ring of 2 × taps so
/// that they are always one contiguous slice (one dot product per output, no wrap-around).
#[derive(Debug, Clone)]
pub struct Fir {
    h: Vec<f64>,
    ring: Vec<f64>,
    pos: usize,
}

impl Fir {
    /// A filter with taps `h`, zero initial state.
    pub fn new(h: Vec<f64>) -> Self {
        let n = h.len().max(1);
        Self {
            h,
            ring: vec![0.0; 2 * n],
            pos: 0,
        }
    }

    /// Filters one sample: `sum_k h[k] x[n - k]`, summed in four lanes ([`crate::lanes::dot`];
    /// a sequential sum, one chain of 81 dependent additions per sample, took ~1.4 times as
    /// long).
    /// The batch [`filter`] is this step, so stream and batch agree bit for bit.
    pub fn step(&mut self, x: f64) -> f64 {
        let n = self.ring.len() / 2;
        self.pos = (self.pos + n - 1) % n;
        self.ring[self.pos] = x;
        self.ring[self.pos + n] = x;
        // ring[pos + k] holds x[n - k].
        crate::lanes::dot(&self.ring[self.pos..self.pos + n], &self.h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit gain at 19 Hz, strong attenuation at 2 Hz and 50 Hz; the streaming filter is the
    /// convolution; bad designs are refused.
    #[test]
    fn passes_the_band_and_stops_the_rest() {
        let h = firwin_bandpass(TAPS, BAND_HZ.0, BAND_HZ.1, 160.0).unwrap();
        let gain = |f: f64| {
            let (mut re, mut im) = (0.0, 0.0);
            for (n, v) in h.iter().enumerate() {
                let w = 2.0 * std::f64::consts::PI * f / 160.0 * n as f64;
                re += v * w.cos();
                im -= v * w.sin();
            }
            (re * re + im * im).sqrt()
        };
        assert!((gain(19.0) - 1.0).abs() < 1e-9);
        assert!(gain(2.0) < 0.01, "{}", gain(2.0));
        assert!(gain(50.0) < 0.01, "{}", gain(50.0));
        assert!(gain(12.0) > 0.95 && gain(26.0) > 0.95);
        let x: Vec<f64> = (0..300).map(|k| ((k * 7919) % 101) as f64 - 50.0).collect();
        let y = filter(&h, &x);
        for n in [0, 5, 80, 299] {
            let direct: f64 = (0..=n.min(TAPS - 1)).map(|k| h[k] * x[n - k]).sum();
            assert!((y[n] - direct).abs() < 1e-9);
        }
        assert!(firwin_bandpass(80, 8.0, 30.0, 160.0).is_none());
        assert!(firwin_bandpass(81, 30.0, 8.0, 160.0).is_none());
        assert!(firwin_bandpass(81, 8.0, 80.0, 160.0).is_none());
    }
}
