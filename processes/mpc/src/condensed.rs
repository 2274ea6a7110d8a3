//! Condensed prediction of a linear model over the horizon: X = Φ x0 + Γ U with
//! X = [x(k+1|k); ..; x(k+N|k)], U = [u(k|k); ..; u(k+N-1|k)] (seed 000 §4, the recursion of
//! eqs. 5-7 without disturbances: eq. (11) with W = 0, Φ = Ã, Γ = B̃).

use nalgebra::DMatrix;
use stack_model::linear::DiscreteModel;

/// Φ (nN x n) and Γ (nN x mN, block lower triangular with blocks A^(i-j) B).
#[derive(Debug, Clone)]
pub struct Condensed {
    /// Φ: the free response to x0.
    pub phi: DMatrix<f64>,
    /// Γ: the response to the input sequence (not the certified cost bound γ of the minimax MPC).
    pub input_map: DMatrix<f64>,
    /// Horizon N.
    pub horizon: usize,
}

impl Condensed {
    /// Builds Φ and Γ of `model` over `horizon` steps.
    pub fn new(model: &DiscreteModel, horizon: usize) -> Self {
        let (n, m) = (model.a.nrows(), model.b.ncols());
        let mut phi = DMatrix::zeros(n * horizon, n);
        let mut input_map = DMatrix::zeros(n * horizon, m * horizon);
        let mut a_pow = DMatrix::identity(n, n);
        // powers[i] = A^i B
        let mut powers = Vec::with_capacity(horizon);
        for i in 0..horizon {
            powers.push(&a_pow * &model.b);
            a_pow = &model.a * &a_pow;
            phi.view_mut((i * n, 0), (n, n)).copy_from(&a_pow);
        }
        for i in 0..horizon {
            for j in 0..=i {
                input_map
                    .view_mut((i * n, j * m), (n, m))
                    .copy_from(&powers[i - j]);
            }
        }
        Self {
            phi,
            input_map,
            horizon,
        }
    }
}

/// Block-diagonal repetition of `w` (N blocks).
pub fn block_diag(w: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    let k = w.nrows();
    let mut out = DMatrix::zeros(k * n, k * n);
    for i in 0..n {
        out.view_mut((i * k, i * k), (k, k)).copy_from(w);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn condensed_prediction_equals_recursion() {
        let a = DMatrix::from_row_slice(2, 2, &[0.9, 0.1, -0.2, 0.8]);
        let b = DMatrix::from_row_slice(2, 2, &[0.1, 0.0, 0.05, 0.2]);
        let model = DiscreteModel {
            a: a.clone(),
            b: b.clone(),
            dt: 0.1,
        };
        let p = Condensed::new(&model, 4);
        let x0 = nalgebra::DVector::from_vec(vec![1.0, -0.5]);
        let u = nalgebra::DVector::from_vec(vec![0.3, -0.1, 0.2, 0.4, -0.3, 0.0, 0.1, 0.1]);
        let stacked = &p.phi * &x0 + &p.input_map * &u;
        let mut x = x0.clone();
        for j in 0..4 {
            x = &a * &x + &b * u.rows(2 * j, 2);
            assert!((stacked.rows(2 * j, 2) - &x).amax() < 1e-14);
        }
    }
}
