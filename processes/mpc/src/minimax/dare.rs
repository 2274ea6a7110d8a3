//! The discrete algebraic Riccati equation by fixed-point iteration of the Riccati difference
//! equation (converges for a stabilisable, detectable pair), and the LQR gain.

use nalgebra::DMatrix;

/// P solving P = Q + A'PA - A'PB (R + B'PB)^{-1} B'PA, and K = (R + B'PB)^{-1} B'PA.
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let mut p = q.clone();
    for _ in 0..100_000 {
        let bp = b.transpose() * &p;
        let s = r + &bp * b;
        let k = s.clone().cholesky()?.solve(&(&bp * a));
        let next = q + a.transpose() * &p * a - a.transpose() * &p * b * &k;
        let next = (&next + next.transpose()) * 0.5;
        let diff = (&next - &p).amax();
        p = next;
        if diff <= 1e-13 * p.amax().max(1.0) {
            let bp = b.transpose() * &p;
            let k = (r + &bp * b).cholesky()?.solve(&(&bp * a));
            return Some((p, k));
        }
    }
    None
}
