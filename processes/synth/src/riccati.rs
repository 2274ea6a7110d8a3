//! Riccati and Lyapunov equations: the continuous ARE by the matrix sign function polished with
//! Newton-Kleinman steps, the discrete ARE by the structured doubling algorithm, and Lyapunov /
//! Stein equations (gramians).

use crate::SynthError;
use nalgebra::DMatrix;

fn sym(x: &DMatrix<f64>) -> DMatrix<f64> {
    (x + x.transpose()) * 0.5
}

fn inverse(m: &DMatrix<f64>, what: &str) -> Result<DMatrix<f64>, SynthError> {
    m.clone()
        .try_inverse()
        .ok_or_else(|| SynthError::Numerics(format!("{what}: singular matrix")))
}

/// The solution `x` of the Riccati equation `what` if its relative residual `res` is below 1e-8.
fn converged(what: &str, res: f64, x: DMatrix<f64>) -> Result<DMatrix<f64>, SynthError> {
    if !(res < 1e-8) {
        return Err(SynthError::Numerics(format!(
            "{what}: relative residual {res:e}"
        )));
    }
    Ok(x)
}

/// X solving the continuous ARE A'X + XA − XBR⁻¹B'X + Q = 0 with A − BR⁻¹B'X stable
/// (seed 001 eq. 4 for the LQR; eq. 8 for the Kalman filter through its dual).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, SynthError> {
    let n = a.nrows();
    let rinv = inverse(r, "CARE: R")?;
    let g = b * &rinv * b.transpose();
    // Hamiltonian H = [[A, −G], [−Q, −A']]; its stable invariant subspace is range [I; X].
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    // Matrix sign function with determinant scaling (Byers).
    let mut w = h;
    for _ in 0..100 {
        let lu = w.clone().lu();
        let det = lu.determinant().abs();
        let winv = lu.try_inverse().ok_or_else(|| {
            SynthError::Numerics("CARE: Hamiltonian has imaginary-axis eigenvalues".into())
        })?;
        let c = if det.is_finite() && det > 0.0 {
            det.powf(1.0 / (2.0 * n as f64))
        } else {
            1.0
        };
        let next = (&w / c + &winv * c) * 0.5;
        let diff = (&next - &w).norm() / next.norm();
        w = next;
        if diff < 1e-13 {
            break;
        }
    }
    // [W12; W22 + I] X = −[W11 + I; W21] in least squares.
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + DMatrix::identity(n, n)));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + DMatrix::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-w.view((n, 0), (n, n))));
    let x = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| SynthError::Numerics(format!("CARE: {e}")))?;
    let mut x = sym(&x);
    // Newton-Kleinman: (A − BK)'X + X(A − BK) + Q + K'RK = 0, K = R⁻¹B'X_k.
    for _ in 0..20 {
        let k = &rinv * b.transpose() * &x;
        let ak = a - b * &k;
        let next = sym(&lyap(&ak, &(q + k.transpose() * r * &k))?);
        let diff = (&next - &x).norm() / next.norm().max(1e-300);
        x = next;
        if diff < 1e-14 {
            break;
        }
    }
    let res = care_residual(a, &g, q, &x);
    converged("CARE", res, x)
}

/// ‖A'X + XA − XGX + Q‖ / max(‖X‖, ‖Q‖).
pub fn care_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let r = a.transpose() * x + x * a - x * g * x + q;
    r.norm() / x.norm().max(q.norm()).max(1e-300)
}

/// X solving the discrete ARE X = A'XA − A'XB(R + B'XB)⁻¹B'XA + Q, stabilising, by the
/// structured doubling algorithm (seed 001 eq. 14 through its dual).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, SynthError> {
    let n = a.nrows();
    let i = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * inverse(r, "DARE: R")? * b.transpose();
    let mut hk = q.clone();
    for _ in 0..200 {
        let w = inverse(&(&i + &gk * &hk), "DARE: doubling step")?;
        let a_next = &ak * &w * &ak;
        let g_next = sym(&(&gk + &ak * &w * &gk * ak.transpose()));
        let h_next = sym(&(&hk + ak.transpose() * &hk * &w * &ak));
        let diff = (&h_next - &hk).norm() / h_next.norm().max(1e-300);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if diff < 1e-15 {
            break;
        }
    }
    let res = dare_residual(a, b, q, r, &hk)?;
    converged("DARE", res, hk)
}

/// The DARE's relative residual.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> Result<f64, SynthError> {
    let s = inverse(&(r + b.transpose() * x * b), "DARE residual")?;
    let res = a.transpose() * x * a - a.transpose() * x * b * s * b.transpose() * x * a + q - x;
    Ok(res.norm() / x.norm().max(q.norm()).max(1e-300))
}

/// X solving the continuous Lyapunov equation A'X + XA + Q = 0 (Kronecker form; n ≤ ~20).
pub fn lyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, SynthError> {
    let n = a.nrows();
    let at = a.transpose();
    // vec(A'X + XA) = (I ⊗ A' + A' ⊗ I) vec(X), column-major vec.
    let mut m = DMatrix::zeros(n * n, n * n);
    for j in 0..n {
        for i in 0..n {
            let row = j * n + i;
            for k in 0..n {
                m[(row, j * n + k)] += at[(i, k)];
                m[(row, k * n + i)] += at[(j, k)];
            }
        }
    }
    let rhs = DMatrix::from_column_slice(n * n, 1, (-q).as_slice());
    let v = m
        .lu()
        .solve(&rhs)
        .ok_or_else(|| SynthError::Numerics("Lyapunov: A and -A' share an eigenvalue".into()))?;
    Ok(DMatrix::from_column_slice(n, n, v.as_slice()))
}

/// X solving the Stein equation X = A X A' + Q for a Schur-stable A, by doubling:
/// X = Σ_k A^k Q A'^k (the reachability gramian for Q = BB').
pub fn stein(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, SynthError> {
    let mut x = q.clone();
    let mut ak = a.clone();
    for _ in 0..64 {
        let add = &ak * &x * ak.transpose();
        x += &add;
        ak = &ak * &ak;
        if add.norm() <= 1e-16 * x.norm() || ak.amax() == 0.0 {
            return Ok(sym(&x));
        }
        if !ak.amax().is_finite() {
            break;
        }
    }
    Err(SynthError::Numerics(
        "Stein equation: A is not Schur stable".into(),
    ))
}
