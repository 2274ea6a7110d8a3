//! The second feature family (beyond the seed): the spatial covariance of each band-passed
//! window in the log-Euclidean tangent space. For a window `X` (channels × samples, 8-30 Hz, see
//! [`crate::bandpass`]) the sample covariance `C = (X - mean)(X - mean)ᵀ / n` (pyRiemann's
//! `covariance_scm`) is mapped to `upper(log C)`: the diagonal and √2 times the upper triangle,
//! row by row (pyRiemann's `upper`, i.e. `tangent_space(C, I, metric="riemann")`).
//!
//! The log-Euclidean tangent vector at a reference `R` is `upper(log C - log R)` (Arsigny et al.
//! 2007); with `R` the training runs' log-Euclidean mean that is a constant shift of every
//! feature, which the model's standardisation removes, so the reference is the identity here and
//! the training runs' mean enters through the scaler. Re-centring each run at its own mean
//! (Zanini et al. 2018, in the log-Euclidean metric: subtracting the run's mean of `log C`) is the
//! per-run running standardisation of [`crate::adapt`] applied to these features: causal, from
//! the windows seen so far.

use crate::lanes::{dot, sum};
use nalgebra::{DMatrix, SymmetricEigen};

/// Features of `n` channels: n (n + 1) / 2.
pub fn dimension(n: usize) -> usize {
    n * (n + 1) / 2
}

/// The sample covariance of the windows `x[c][start..start + len]` (centred, divided by `len`),
/// row-major n × n. None when a channel is too short or `len` is 0.
pub fn covariance(x: &[Vec<f64>], start: usize, len: usize) -> Option<Vec<f64>> {
    let n = x.len();
    if len == 0 {
        return None;
    }
    let mut centred: Vec<Vec<f64>> = Vec::with_capacity(n);
    for ch in x {
        let s = ch.get(start..start + len)?;
        let m = sum(s) / len as f64;
        centred.push(s.iter().map(|v| v - m).collect());
    }
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            let v = dot(&centred[i], &centred[j]) / len as f64;
            c[i * n + j] = v;
            c[j * n + i] = v;
        }
    }
    Some(c)
}

/// `upper(log C)` of the symmetric n × n `c` (row-major): None unless `c` is finite and positive
/// definite (every eigenvalue above 1e-12 times the largest).
pub fn log_upper(c: &[f64], n: usize) -> Option<Vec<f64>> {
    if c.len() != n * n || n == 0 {
        return None;
    }
    let e = spd_eigen(DMatrix::from_row_slice(n, n, c))?;
    let logs: Vec<f64> = e.eigenvalues.iter().map(|l| l.ln()).collect();
    Some(upper_of(&e.eigenvectors, &logs))
}

/// The eigendecomposition of the symmetric `m` when it is finite and positive definite (every
/// eigenvalue above 1e-12 times the largest), else None.
pub fn spd_eigen(m: DMatrix<f64>) -> Option<SymmetricEigen<f64, nalgebra::Dyn>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let e = SymmetricEigen::new(m);
    let top = e
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    if !(top > 0.0) || e.eigenvalues.iter().any(|&l| !(l > 1e-12 * top)) {
        return None;
    }
    Some(e)
}

/// `upper(V diag(d) V')` for the eigenvectors `v` (columns) and the values `d`: the diagonal
/// and √2 times the upper triangle, row by row.
pub fn upper_of(v: &DMatrix<f64>, d: &[f64]) -> Vec<f64> {
    let n = v.nrows();
    let mut out = Vec::with_capacity(dimension(n));
    for i in 0..n {
        for j in i..n {
            let s: f64 = (0..n).map(|k| v[(i, k)] * d[k] * v[(j, k)]).sum();
            out.push(if i == j {
                s
            } else {
                std::f64::consts::SQRT_2 * s
            });
        }
    }
    out
}

/// The tangent vector of the window `x[c][start..start + len]` (already band-passed).
pub fn features(x: &[Vec<f64>], start: usize, len: usize) -> Option<Vec<f64>> {
    log_upper(&covariance(x, start, len)?, x.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// log of a diagonal covariance is the log of its entries; a rotation mixes them with the
    /// √2 weight so that the Euclidean norm of the vector is the Frobenius norm of log C; a
    /// singular covariance (a copied channel) is refused.
    #[test]
    fn log_of_known_matrices() {
        let d = log_upper(&[4.0, 0.0, 0.0, 0.25], 2).unwrap();
        assert!((d[0] - 4f64.ln()).abs() < 1e-12);
        assert!(d[1].abs() < 1e-12);
        assert!((d[2] - 0.25f64.ln()).abs() < 1e-12);
        // C = R diag(e^1, e^-1) R^T with a 30° rotation: log C = R diag(1, -1) R^T.
        let (s, c) = (30f64.to_radians().sin(), 30f64.to_radians().cos());
        let (a, b) = (1f64.exp(), (-1f64).exp());
        let m = [
            c * c * a + s * s * b,
            c * s * (a - b),
            c * s * (a - b),
            s * s * a + c * c * b,
        ];
        let t = log_upper(&m, 2).unwrap();
        assert!((t[0] - (c * c - s * s)).abs() < 1e-12);
        assert!((t[1] - std::f64::consts::SQRT_2 * 2.0 * c * s).abs() < 1e-12);
        let norm2: f64 = t.iter().map(|v| v * v).sum();
        assert!((norm2 - 2.0).abs() < 1e-12);
        let x = vec![
            (0..50).map(|k| (k as f64 * 0.3).sin()).collect::<Vec<_>>(),
            (0..50).map(|k| (k as f64 * 0.3).sin()).collect::<Vec<_>>(),
        ];
        assert!(features(&x, 0, 50).is_none());
        assert!(features(&x, 10, 50).is_none(), "out of range");
        assert!(log_upper(&[1.0, f64::NAN, f64::NAN, 1.0], 2).is_none());
    }
}
