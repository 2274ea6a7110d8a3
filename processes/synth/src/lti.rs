//! Discrete-time state-space systems: frequency response, maximal singular value and the H∞ norm
//! (the independent check of every γ the bounded-real-lemma LMI returns, seed 001 eq. 19).

use crate::SynthError;
use nalgebra::{Complex, DMatrix};

/// x⁺ = A x + B u, y = C x + D u, sampled every `dt` s.
#[derive(Debug, Clone, PartialEq)]
pub struct Ss {
    /// A.
    pub a: DMatrix<f64>,
    /// B.
    pub b: DMatrix<f64>,
    /// C.
    pub c: DMatrix<f64>,
    /// D.
    pub d: DMatrix<f64>,
    /// Sampling period, s.
    pub dt: f64,
}

fn complex(m: &DMatrix<f64>) -> DMatrix<Complex<f64>> {
    m.map(|v| Complex::new(v, 0.0))
}

impl Ss {
    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// G(e^{jωT}) = C (e^{jωT} I − A)⁻¹ B + D.
    pub fn response(&self, omega: f64) -> DMatrix<Complex<f64>> {
        let n = self.order();
        let z = Complex::from_polar(1.0, omega * self.dt);
        let mut m = complex(&(-&self.a));
        for i in 0..n {
            m[(i, i)] += z;
        }
        let x = m.lu().solve(&complex(&self.b)).unwrap_or_else(|| {
            DMatrix::from_element(n, self.b.ncols(), Complex::new(f64::INFINITY, 0.0))
        });
        complex(&self.c) * x + complex(&self.d)
    }

    /// σ_max(G(e^{jωT})).
    pub fn sigma_max(&self, omega: f64) -> f64 {
        let g = self.response(omega);
        g.svd(false, false).singular_values.max()
    }

    /// Spectral radius of A.
    pub fn spectral_radius(&self) -> f64 {
        if self.order() == 0 {
            return 0.0;
        }
        self.a
            .complex_eigenvalues()
            .iter()
            .map(|e| e.norm())
            .fold(0.0, f64::max)
    }

    /// The Nyquist frequency π / T, rad/s.
    pub fn nyquist(&self) -> f64 {
        std::f64::consts::PI / self.dt
    }
}

/// ‖G‖∞ and the frequency (rad/s) of the peak, for a Schur-stable G: a dense grid (log-spaced,
/// plus the angles of A's eigenvalues and their half-power neighbours) and golden-section
/// refinement of the highest local maxima.
pub fn hinf_norm(g: &Ss) -> Result<(f64, f64), SynthError> {
    let rho = g.spectral_radius();
    if !(rho < 1.0) {
        return Err(SynthError::Unstable(rho));
    }
    let wn = g.nyquist();
    let mut grid: Vec<f64> = (0..=1500)
        .map(|i| wn * 10f64.powf(-5.0 + 5.0 * i as f64 / 1500.0))
        .collect();
    grid.push(0.0);
    if g.order() > 0 {
        for e in g.a.complex_eigenvalues().iter() {
            let w = e.im.atan2(e.re).abs() / g.dt;
            let width = ((1.0 - e.norm()).max(1e-9)) / g.dt;
            for f in [-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0] {
                let wi = w + f * width;
                if (0.0..=wn).contains(&wi) {
                    grid.push(wi);
                }
            }
        }
    }
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    let vals: Vec<f64> = grid.iter().map(|&w| g.sigma_max(w)).collect();
    // Local maxima, best first.
    let mut peaks: Vec<usize> = (0..grid.len())
        .filter(|&i| {
            (i == 0 || vals[i] >= vals[i - 1]) && (i + 1 == grid.len() || vals[i] >= vals[i + 1])
        })
        .collect();
    peaks.sort_by(|&i, &j| vals[j].total_cmp(&vals[i]));
    let mut best = (vals[peaks[0]], grid[peaks[0]]);
    for &i in peaks.iter().take(8) {
        let lo = if i == 0 { grid[0] } else { grid[i - 1] };
        let hi = if i + 1 == grid.len() {
            grid[i]
        } else {
            grid[i + 1]
        };
        let (v, w) = golden_max(|w| g.sigma_max(w), lo, hi);
        if v > best.0 {
            best = (v, w);
        }
    }
    Ok(best)
}

fn golden_max(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if (hi - lo) <= 1e-12 * hi.max(1e-9) {
            break;
        }
        if f1 > f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    let (fl, fh) = (f(lo), f(hi));
    [(f1, x1), (f2, x2), (fl, lo), (fh, hi)]
        .into_iter()
        .fold(
            (f64::NEG_INFINITY, lo),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

/// Log-spaced frequencies from `lo` to the Nyquist frequency, rad/s.
pub fn log_grid(lo: f64, nyquist: f64, points: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), nyquist.ln());
    (0..points)
        .map(|i| (a + (b - a) * i as f64 / (points - 1) as f64).exp())
        .collect()
}
