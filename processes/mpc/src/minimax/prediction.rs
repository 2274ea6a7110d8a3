//! Affine prediction under the pre-stabilising output feedback u_j = -K y_j + v_j (y_0 = x_0):
//! seed 000 eq. (10) with F = K fixed, and the stacked predictions of eqs. (11)-(12),
//! X = Ã x(k) + B̃ U + L̃ W and Y = C X + Λ (here `xx` is Ã, `xv` is B̃ under the feedback, `xd`
//! is L̃ together with the noise's path through the feedback).
//!
//! With the disturbance vector d = (w_0 .. w_{N-1}, eta_1 .. eta_N), the scaled cost residuals
//! E = [Q^(1/2)(y_j - r_j), j = 1..N; R^(1/2) u_j, j = 0..N-1] are e(v) + G d with
//! e(v) = e0(x0, r) + Ev v, so J = |E|^2 (eq. 8), and the inputs are u = unom(v) + Hu d.

use nalgebra::{DMatrix, DVector};

/// The constant part of the prediction (everything but x0 and r).
#[derive(Debug, Clone)]
pub struct FeedbackPrediction {
    /// Horizon N.
    pub n: usize,
    /// d -> residuals (4N x 4N).
    pub g: DMatrix<f64>,
    /// v -> residuals (4N x 2N).
    pub ev: DMatrix<f64>,
    /// x0 -> residuals (4N x 2).
    pub ex: DMatrix<f64>,
    /// r (stacked) -> residuals (4N x 2N).
    pub er: DMatrix<f64>,
    /// v -> inputs (2N x 2N), x0 -> inputs (2N x 2), d -> inputs (2N x 4N).
    pub uv: DMatrix<f64>,
    /// x0 -> inputs.
    pub ux: DMatrix<f64>,
    /// d -> inputs.
    pub ud: DMatrix<f64>,
    /// v -> predicted states x_1..x_N (2N x 2N) and x0 -> states (2N x 2), disturbance-free.
    pub xv: DMatrix<f64>,
    /// x0 -> states.
    pub xx: DMatrix<f64>,
    /// d -> states x_1..x_N (2N x 4N).
    pub xd: DMatrix<f64>,
}

impl FeedbackPrediction {
    /// Builds the maps for model (A, B), gain K, weights Q, R (diagonal square roots are taken
    /// entry-wise from the Cholesky factor) and horizon N. With `state_error` the measured x0 is
    /// only an estimate (seed 000 §7): the true initial state is x0 + e with e one more
    /// disturbance block at the end of d, and the feedback at j = 0 acts on the estimate,
    /// u_0 = -K x0 + v_0.
    pub fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        k: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        n: usize,
        state_error: bool,
    ) -> Self {
        let qh = sqrt_psd(q);
        let rh = sqrt_psd(r);
        // Columns of the affine maps: variables z = [x0 (2), v (2N), d (4N [+ 2]), r (2N)].
        let nd = 4 * n + if state_error { 2 } else { 0 };
        let nz = 2 + 2 * n + nd + 2 * n;
        let (ix, iv, id, ir) = (0, 2, 2 + 2 * n, 2 + 2 * n + nd);
        let w_col = |j: usize| id + 2 * j; // w_j
        let eta_col = |j: usize| id + 2 * n + 2 * (j - 1); // eta_j, j >= 1
        let e_col = id + 4 * n; // the initial-state error e, if any
        let mut x = DMatrix::zeros(2, nz); // x_j as a map of z
        x.view_mut((0, ix), (2, 2)).fill_with_identity();
        if state_error {
            x.view_mut((0, e_col), (2, 2)).fill_with_identity();
        }
        let mut res = DMatrix::zeros(4 * n, nz);
        let mut u_all = DMatrix::zeros(2 * n, nz);
        let mut x_all = DMatrix::zeros(2 * n, nz);
        for j in 0..n {
            // y_j = x_j + eta_j (no noise at j = 0), u_j = -K y_j + v_j.
            let mut y = x.clone();
            if j == 0 && state_error {
                // y_0 is the estimate x0 = (x0 + e) - e.
                for i in 0..2 {
                    y[(i, e_col + i)] -= 1.0;
                }
            }
            if j >= 1 {
                for i in 0..2 {
                    y[(i, eta_col(j) + i)] += 1.0;
                }
            }
            let mut u = -(k * &y);
            for i in 0..2 {
                u[(i, iv + 2 * j + i)] += 1.0;
            }
            res.view_mut((2 * n + 2 * j, 0), (2, nz))
                .copy_from(&(&rh * &u));
            u_all.view_mut((2 * j, 0), (2, nz)).copy_from(&u);
            let mut next = a * &x + b * &u;
            for i in 0..2 {
                next[(i, w_col(j) + i)] += 1.0;
            }
            x = next;
            // Residual of y_{j+1} - r_{j+1}.
            let mut yr = x.clone();
            x_all.view_mut((2 * j, 0), (2, nz)).copy_from(&x);
            for i in 0..2 {
                yr[(i, eta_col(j + 1) + i)] += 1.0;
                yr[(i, ir + 2 * j + i)] -= 1.0;
            }
            res.view_mut((2 * j, 0), (2, nz)).copy_from(&(&qh * &yr));
        }
        let cols = |m: &DMatrix<f64>, at: usize, w: usize| m.columns(at, w).into_owned();
        Self {
            n,
            g: cols(&res, id, nd),
            ev: cols(&res, iv, 2 * n),
            ex: cols(&res, ix, 2),
            er: cols(&res, ir, 2 * n),
            uv: cols(&u_all, iv, 2 * n),
            ux: cols(&u_all, ix, 2),
            ud: cols(&u_all, id, nd),
            xv: cols(&x_all, iv, 2 * n),
            xx: cols(&x_all, ix, 2),
            xd: cols(&x_all, id, nd),
        }
    }

    /// e0(x0, r): the residuals at v = 0, d = 0.
    pub fn e0(&self, x0: &[f64], refs: &[Vec<f64>]) -> DVector<f64> {
        let r = DVector::from_iterator(2 * self.n, refs.iter().flatten().copied());
        &self.ex * DVector::from_column_slice(x0) + &self.er * r
    }
}

/// The symmetric square root of a positive semidefinite matrix (eigen-decomposition).
pub fn sqrt_psd(m: &DMatrix<f64>) -> DMatrix<f64> {
    let e = m.clone().symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

/// The ellipsoid matrices of the disturbance blocks in d's order: N times P_w, then N times P_eta.
pub fn disturbance_blocks(n: usize, p_w: &DMatrix<f64>, p_eta: &DMatrix<f64>) -> Vec<DMatrix<f64>> {
    (0..2 * n)
        .map(|i| if i < n { p_w.clone() } else { p_eta.clone() })
        .collect()
}

/// P_b^(-1/2) of every block (the scaling of the exact worst case and of the LMI's congruence).
pub fn inverse_sqrt_blocks(blocks: &[DMatrix<f64>]) -> Result<Vec<DMatrix<f64>>, crate::MpcError> {
    blocks
        .iter()
        .map(|p| p.clone().try_inverse().map(|pi| sqrt_psd(&pi)))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            crate::MpcError::Setup(
                "the disturbance bounds (P_w, P_eta, P_e) must be invertible".into(),
            )
        })
}

/// Exact worst case of h'd over the product of the ellipsoids d_b' P_b d_b <= 1:
/// sum_b |P_b^(-1/2) h_b|, used to tighten the input bound offline.
pub fn worst_case(h: &[f64], inv_sqrt: &[DMatrix<f64>]) -> f64 {
    inv_sqrt
        .iter()
        .enumerate()
        .map(|(b, s)| {
            let hb = DVector::from_column_slice(&h[2 * b..2 * b + 2]);
            (s * hb).norm()
        })
        .sum()
}
