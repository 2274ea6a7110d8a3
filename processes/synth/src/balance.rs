//! Gramians, Hankel singular values, balanced realisations and square-root balanced truncation
//! of discrete systems (seed 001 §5.3, Fig. 11: the Youla parameter from 20 to 4 states).

use crate::SynthError;
use crate::lti::Ss;
use crate::riccati::stein;
use nalgebra::{DMatrix, DVector};

/// A factor L with L L' = X for a symmetric positive semidefinite X.
fn sqrt_factor(x: &DMatrix<f64>) -> DMatrix<f64> {
    let e = x.clone().symmetric_eigen();
    let d = e.eigenvalues.map(|v| v.max(0.0).sqrt());
    &e.eigenvectors * DMatrix::from_diagonal(&d)
}

/// An SVD's singular values, U and V'.
type Svd = (DVector<f64>, DMatrix<f64>, DMatrix<f64>);

/// The SVD of L_Q' L_P.
fn balancing_svd(lp: &DMatrix<f64>, lq: &DMatrix<f64>) -> Result<Svd, SynthError> {
    let svd = (lq.transpose() * lp).svd(true, true);
    let (u, vt) = (
        svd.u
            .ok_or_else(|| SynthError::Numerics("balancing SVD".into()))?,
        svd.v_t
            .ok_or_else(|| SynthError::Numerics("balancing SVD".into()))?,
    );
    Ok((svd.singular_values, u, vt))
}

/// Reachability and observability gramians P = APA' + BB', Q = A'QA + C'C.
pub fn gramians(g: &Ss) -> Result<(DMatrix<f64>, DMatrix<f64>), SynthError> {
    let p = stein(&g.a, &(&g.b * g.b.transpose()))?;
    let q = stein(&g.a.transpose(), &(g.c.transpose() * &g.c))?;
    Ok((p, q))
}

/// Hankel singular values (descending) and the SVD factors of L_Q' L_P.
fn hankel(
    g: &Ss,
) -> Result<
    (
        DVector<f64>,
        DMatrix<f64>,
        DMatrix<f64>,
        DMatrix<f64>,
        DMatrix<f64>,
    ),
    SynthError,
> {
    let (p, q) = gramians(g)?;
    let (lp, lq) = (sqrt_factor(&p), sqrt_factor(&q));
    let (sv, u, vt) = balancing_svd(&lp, &lq)?;
    // nalgebra sorts singular values in descending order.
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    let s = DVector::from_iterator(order.len(), order.iter().map(|&i| sv[i]));
    let u = DMatrix::from_columns(
        &order
            .iter()
            .map(|&i| u.column(i).into_owned())
            .collect::<Vec<_>>(),
    );
    let v = DMatrix::from_columns(
        &order
            .iter()
            .map(|&i| vt.row(i).transpose())
            .collect::<Vec<_>>(),
    );
    Ok((s, u, v, lp, lq))
}

/// Hankel singular values, descending.
pub fn hankel_singular_values(g: &Ss) -> Result<Vec<f64>, SynthError> {
    Ok(hankel(g)?.0.as_slice().to_vec())
}

/// Square-root balanced truncation to `order` states (the method of slycot's ab09ad 'B').
pub fn balanced_truncation(g: &Ss, order: usize) -> Result<(Ss, Vec<f64>), SynthError> {
    let (s, u, v, lp, lq) = hankel(g)?;
    let r = order.min(s.iter().filter(|&&x| x > 1e-14 * s[0]).count());
    if r == 0 {
        return Err(SynthError::Numerics(
            "balanced truncation: zero Hankel singular values".into(),
        ));
    }
    let isq = DMatrix::from_diagonal(&DVector::from_iterator(
        r,
        s.iter().take(r).map(|x| 1.0 / x.sqrt()),
    ));
    let tr = &lp * v.columns(0, r) * &isq;
    let tl = &isq * u.columns(0, r).transpose() * lq.transpose();
    let red = Ss {
        a: &tl * &g.a * &tr,
        b: &tl * &g.b,
        c: &g.c * &tr,
        d: g.d.clone(),
        dt: g.dt,
    };
    Ok((red, s.as_slice().to_vec()))
}

/// A similarity T (with T⁻¹) that balances a stable realisation, regularised so that states of
/// negligible Hankel singular value keep a bounded scaling: the conditioning step before the LMI.
pub fn balancing_transform(g: &Ss) -> Result<(DMatrix<f64>, DMatrix<f64>), SynthError> {
    let (p, q) = gramians(g)?;
    let n = g.order();
    let reg =
        |x: &DMatrix<f64>| x + DMatrix::identity(n, n) * (1e-10 * x.trace() / n as f64).max(1e-300);
    let (lp, lq) = (sqrt_factor(&reg(&p)), sqrt_factor(&reg(&q)));
    let (sv, u, vt) = balancing_svd(&lp, &lq)?;
    let isq = DMatrix::from_diagonal(&sv.map(|x| 1.0 / x.sqrt()));
    let t = &lp * vt.transpose() * &isq;
    let tinv = &isq * u.transpose() * lq.transpose();
    Ok((t, tinv))
}
