//! The `riemann` feature family's per-recording state: each window's covariance `C` (as in
//! [`crate::tangent`]) is re-centred at the recording's running affine-invariant (Riemannian)
//! mean `M` before the tangent map, `upper(log(M^-1/2 C M^-1/2))` (Zanini, Congedo, Jutten, Said,
//! Berthoumieu, "Transfer learning: a Riemannian geometry framework with applications to
//! brain-computer interfaces", IEEE Trans. Biomed. Eng. 65(5), 2018, made causal here). Each
//! recording's windows then scatter around the identity whatever the session's electrode
//! impedances or spatial gain: the shift between runs that the log-Euclidean `tangent-adaptive`
//! removes only to first order.
//!
//! The mean follows the windows in time order, without labels, and starts from the recording's
//! own first window (no training data enters it): window k, `dt` seconds after the previous one
//! included, moves it to the `a`-point of the geodesic from the mean to the window,
//! `M <- M^1/2 (M^-1/2 C M^-1/2)^a M^1/2`, with `a = max(min(dt / tau, 1), 1 / (k + 1))`: the
//! inductive (recursive) geodesic mean of the windows so far until `1 / (k + 1)` falls below
//! `dt / tau` (not the Karcher mean, which would need every window again), an exponential
//! forgetting with time constant `tau` after. At most one window per decision period
//! ([`PERIOD_S`]) is included, each at most once: a window starting less than a period after
//! the last one included (a decision repeated on a late chunk, a faster cadence) is re-centred
//! but does not move the mean. So the mean of a recording is that of its windows at starts 0,
//! P, 2P, ... (P the period in samples) whenever the stream is decided once per period on that
//! grid, as the replay and the graph's 10 Hz decisions on 100 ms chunks are, and the batch
//! evaluation ([`crate::features::Extractor::recording_features`]) computes the same.
//! A window's features use the mean *before* it (so the first window's are zero); one
//! eigendecomposition of `M^-1/2 C M^-1/2` gives both its log (the features) and its power `a`
//! (the update), one of the new `M` its square roots for the next window.

use crate::tangent::{dimension, spd_eigen, upper_of};
use nalgebra::{DMatrix, SymmetricEigen};

/// The time constant of the running mean, s (as the running standardisation's,
/// [`crate::held_out::ADAPT_TAU_S`]).
pub const TAU_S: f64 = 30.0;

/// The decision period (seed 000: a decision every 100 ms), s: the mean includes at most one
/// window per period.
pub const PERIOD_S: f64 = 0.1;

/// One recording's running mean.
#[derive(Debug, Clone)]
pub struct Recentring {
    n: usize,
    fs: f64,
    tau_s: f64,
    /// M^1/2 and M^-1/2 of the mean so far (None before the first window).
    roots: Option<(DMatrix<f64>, DMatrix<f64>)>,
    /// Windows included so far.
    seen: u64,
    /// First sample of the last window included.
    last_start: u64,
    /// The decision period in samples (at least 1).
    period: u64,
}

/// V diag(f(lambda)) V' of an eigendecomposition.
fn apply(e: &SymmetricEigen<f64, nalgebra::Dyn>, f: impl Fn(f64) -> f64) -> DMatrix<f64> {
    let v = &e.eigenvectors;
    let mut vd = v.clone();
    for (k, l) in e.eigenvalues.iter().enumerate() {
        vd.column_mut(k).scale_mut(f(*l));
    }
    vd * v.transpose()
}

/// M^1/2 and M^-1/2 from one eigendecomposition of M.
fn roots(e: &SymmetricEigen<f64, nalgebra::Dyn>) -> (DMatrix<f64>, DMatrix<f64>) {
    (apply(e, f64::sqrt), apply(e, |l| 1.0 / l.sqrt()))
}

/// A window's covariance, ready to be included: its own eigendecomposition (the first window,
/// with its side) or that of M^-1/2 C M^-1/2.
enum Whitened {
    First(SymmetricEigen<f64, nalgebra::Dyn>, usize),
    Next(SymmetricEigen<f64, nalgebra::Dyn>),
}

impl Whitened {
    /// The window's features: `upper(log(M^-1/2 C M^-1/2))`, zero for the first window.
    fn features(&self) -> Vec<f64> {
        match self {
            Whitened::First(_, n) => vec![0.0; dimension(*n)],
            Whitened::Next(p) => {
                let logs: Vec<f64> = p.eigenvalues.iter().map(|l| l.ln()).collect();
                upper_of(&p.eigenvectors, &logs)
            }
        }
    }
}

/// The symmetric part of `m`.
fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

impl Recentring {
    /// A recording at `fs` Hz, forgetting with time constant `tau_s`; its number of channels is
    /// the first window's.
    pub fn new(fs: f64, tau_s: f64) -> Self {
        Self {
            n: 0,
            fs,
            tau_s,
            roots: None,
            seen: 0,
            last_start: 0,
            period: (PERIOD_S * fs).round().max(1.0) as u64,
        }
    }

    /// The decision period in samples: windows this far apart are each included.
    pub fn period(&self) -> u64 {
        self.period
    }

    /// Whether a window starting at `start` would be included: the first, or one at least a
    /// period after the last included.
    fn takes(&self, start: u64) -> bool {
        self.roots.is_none() || start >= self.last_start.saturating_add(self.period)
    }

    /// The features of the window starting at stream sample `start` whose covariance is `c`
    /// (row-major n × n), then `c` included in the mean if it is a period after the last one
    /// included: the online classifier's step. None (and the mean unchanged) unless `c` is
    /// finite and positive definite.
    pub fn step(&mut self, c: &[f64], start: u64) -> Option<Vec<f64>> {
        let p = self.whitened(c)?;
        let features = p.features();
        if self.takes(start) {
            // A new mean that is not positive definite (rounding far beyond these data) leaves
            // the mean as it was; the window's features stand, as the batch path's do.
            let _ = self.include_whitened(p, start);
        }
        Some(features)
    }

    /// The features of the covariance `c` at the mean as it is (not updated).
    pub fn features(&self, c: &[f64]) -> Option<Vec<f64>> {
        self.whitened(c).map(|p| p.features())
    }

    /// Includes the window starting at `start` with covariance `c` in the mean; false (the mean
    /// unchanged) unless `c` is finite and positive definite and the window a period after the
    /// last one included.
    pub fn include(&mut self, c: &[f64], start: u64) -> bool {
        if !self.takes(start) {
            return false;
        }
        // The mean's step needs the decomposition only, not the window's features.
        match self.whitened(c) {
            Some(p) => self.include_whitened(p, start).is_some(),
            None => false,
        }
    }

    /// The eigendecomposition of M^-1/2 C M^-1/2 (of C itself before the first window).
    fn whitened(&self, c: &[f64]) -> Option<Whitened> {
        let n = if self.roots.is_some() {
            self.n
        } else {
            c.len().isqrt()
        };
        if c.len() != n * n || n == 0 {
            return None;
        }
        let c = symmetric(DMatrix::from_row_slice(n, n, c));
        match &self.roots {
            None => Some(Whitened::First(spd_eigen(c)?, n)),
            Some((_, inv_root)) => Some(Whitened::Next(spd_eigen(symmetric(
                inv_root * &c * inv_root,
            ))?)),
        }
    }

    fn include_whitened(&mut self, p: Whitened, start: u64) -> Option<()> {
        let m = match (p, &self.roots) {
            (Whitened::First(e, n), _) => {
                self.n = n;
                e
            }
            (Whitened::Next(p), Some((root, _))) => {
                let dt = start.saturating_sub(self.last_start) as f64 / self.fs;
                let a = crate::adapt::alpha(dt, self.tau_s).max(1.0 / (self.seen + 1) as f64);
                spd_eigen(symmetric(root * apply(&p, |l| l.powf(a)) * root))?
            }
            (Whitened::Next(_), None) => return None,
        };
        self.roots = Some(roots(&m));
        self.seen += 1;
        self.last_start = start;
        Some(())
    }

    /// The running mean M (row-major), None before the first window.
    pub fn mean(&self) -> Option<Vec<f64>> {
        self.roots.as_ref().map(|(r, _)| {
            let m = r * r;
            (0..self.n)
                .flat_map(|i| (0..self.n).map(move |j| (i, j)))
                .map(|(i, j)| m[(i, j)])
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat(m: &DMatrix<f64>) -> Vec<f64> {
        let n = m.nrows();
        (0..n * n).map(|k| m[(k / n, k % n)]).collect()
    }

    /// Two recordings, one of covariances C_k and one of B C_k B' (another session's spatial
    /// gain B): the means follow the congruence (the mean of B C B' is B M B'), so each
    /// window's re-centred matrix is the same up to an orthogonal U = (B M B')^-1/2 B M^1/2:
    /// the same distance to the identity (the features' Euclidean norm, the Frobenius norm of
    /// the log) for any B, the same features for a global gain B = s I. The log-Euclidean
    /// tangent vectors of the two recordings differ (the negative control).
    #[test]
    fn a_spatial_gain_is_removed() {
        let n = 3;
        // Deterministic entries in [-1, 1] that do not repeat over the 400 windows.
        let mut k_entry = 0u32;
        let mut rnd = || {
            k_entry += 1;
            (f64::from(k_entry) * 0.754_877_666).sin()
        };
        let norm = |f: &[f64]| f.iter().map(|v| v * v).sum::<f64>().sqrt();
        let gains = [
            DMatrix::from_row_slice(3, 3, &[1.5, 0.3, 0.0, -0.2, 0.8, 0.4, 0.1, 0.0, 2.0]),
            DMatrix::identity(3, 3) * 3.0,
        ];
        for (g, b) in gains.iter().enumerate() {
            let mut r1 = Recentring::new(160.0, 30.0);
            let mut r2 = Recentring::new(160.0, 30.0);
            let (mut norms, mut same, mut control) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..400u64 {
                let x = DMatrix::from_fn(3, 3, |_, _| rnd());
                let c = &x * x.transpose() + DMatrix::identity(3, 3) * 0.5;
                let bc = b * &c * b.transpose();
                let f1 = r1.step(&mat(&c), 16 * k).unwrap();
                let f2 = r2.step(&mat(&bc), 16 * k).unwrap();
                norms = norms.max((norm(&f1) - norm(&f2)).abs());
                same = same.max(
                    f1.iter()
                        .zip(&f2)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max),
                );
                let l1 = crate::tangent::log_upper(&mat(&c), n).unwrap();
                let l2 = crate::tangent::log_upper(&mat(&bc), n).unwrap();
                control = control.max(
                    l1.iter()
                        .zip(&l2)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max),
                );
            }
            assert!(norms < 1e-9, "gain {g}: distances to I differ by {norms}");
            if g == 1 {
                assert!(same < 1e-9, "global gain: features differ by {same}");
            } else {
                assert!(same > 1e-3, "a general gain rotates the features: {same}");
            }
            assert!(
                control > 0.5,
                "gain {g}: log-Euclidean features differ by only {control}"
            );
        }
    }

    /// Each window moves the mean at most once and only a period after the last one included:
    /// a repeated decision on the same window, or one 8 samples (half the period at 160 Hz)
    /// later, is re-centred at the mean as it is and leaves it; the next window on the period
    /// grid moves it (the negative control).
    #[test]
    fn a_window_moves_the_mean_once_per_period() {
        let mut r = Recentring::new(160.0, 30.0);
        assert_eq!(r.period(), 16);
        r.step(&[4.0, 0.0, 0.0, 1.0], 0).unwrap();
        r.step(&[1.0, 0.5, 0.5, 2.0], 16).unwrap();
        let m = r.mean().unwrap();
        let again = r.step(&[1.0, 0.5, 0.5, 2.0], 16).unwrap();
        assert_eq!(r.mean().unwrap(), m, "a repeated decision moved the mean");
        assert_eq!(again, r.features(&[1.0, 0.5, 0.5, 2.0]).unwrap());
        r.step(&[9.0, 0.0, 0.0, 9.0], 24).unwrap();
        assert_eq!(
            r.mean().unwrap(),
            m,
            "a window half a period later moved the mean"
        );
        assert!(!r.include(&[9.0, 0.0, 0.0, 9.0], 31));
        r.step(&[9.0, 0.0, 0.0, 9.0], 32).unwrap();
        assert_ne!(
            r.mean().unwrap(),
            m,
            "the next period's window did not move the mean"
        );
    }

    /// The first window's features are zero and the mean is that window; with windows far
    /// apart (a = 1) the mean jumps to each window; the running mean of two windows at the
    /// start (a = 1/2) is the geodesic midpoint, for commuting (diagonal) matrices the
    /// geometric mean; a singular covariance is refused and leaves the mean as it was.
    #[test]
    fn the_mean_follows_its_definition() {
        let mut r = Recentring::new(160.0, 30.0);
        assert!(r.mean().is_none());
        let f0 = r.step(&[4.0, 0.0, 0.0, 1.0], 0).unwrap();
        assert!(f0.iter().all(|v| *v == 0.0));
        let f1 = r.step(&[1.0, 0.0, 0.0, 4.0], 16).unwrap();
        // log(M^-1/2 C M^-1/2) with M = diag(4, 1), C = diag(1, 4): diag(log 1/4, log 4).
        assert!((f1[0] - 0.25f64.ln()).abs() < 1e-12 && (f1[2] - 4f64.ln()).abs() < 1e-12);
        let m = r.mean().unwrap();
        assert!((m[0] - 2.0).abs() < 1e-12 && (m[3] - 2.0).abs() < 1e-12 && m[1].abs() < 1e-12);
        assert!(r.step(&[1.0, 1.0, 1.0, 1.0], 32).is_none());
        assert_eq!(r.mean().unwrap(), m);
        // 60 s later (a = 1): the mean is the new window.
        r.step(&[9.0, 0.0, 0.0, 1.0], 32 + 60 * 160).unwrap();
        let m = r.mean().unwrap();
        assert!((m[0] - 9.0).abs() < 1e-9 && (m[3] - 1.0).abs() < 1e-9);
        assert!(r.step(&[f64::NAN, 0.0, 0.0, 1.0], 40_000).is_none());
        assert!(r.step(&[1.0, 0.0, 0.0], 40_000).is_none());
    }
}
