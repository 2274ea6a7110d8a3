//! LQG of seed 001 §3.1: continuous LQR with integral action on the motor-angle error (eqs. 4-5),
//! steady-state Kalman filter (eqs. 6-8), and the controller discretised (ZOH of its inputs) to
//! run at T_s.

use crate::SynthError;
use crate::lti::Ss;
use crate::model::{Linearized, NY, NZ};
use crate::riccati::care;
use nalgebra::{DMatrix, DVector};
use stack_config::LqgSection;
use stack_model::arm::{NU, NX};
use stack_model::linear::zoh;

/// The continuous LQG gains.
#[derive(Debug, Clone)]
pub struct Lqg {
    /// L_1 (2 x 10): u = −L_1 x_I on (x − x_ss, ∫ε).
    pub l1: DMatrix<f64>,
    /// Stabilising CARE solution of eq. (4)-(5).
    pub p: DMatrix<f64>,
    /// K_1 (8 x 4), eq. (7).
    pub k1: DMatrix<f64>,
    /// Σ_1, eq. (8).
    pub sigma: DMatrix<f64>,
}

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

/// Eq. (5): the integrator-augmented (A, B).
pub fn augmented(lin: &Linearized) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(NX + NY, NX + NY);
    a.view_mut((0, 0), (NX, NX)).copy_from(&lin.ac);
    a.view_mut((NX, 0), (NY, NX)).copy_from(&lin.cy);
    let mut b = DMatrix::zeros(NX + NY, NU);
    b.view_mut((0, 0), (NX, NU)).copy_from(&lin.bc);
    (a, b)
}

/// The filter Riccati equation (8) and gain (7) for measurement matrix `c`, noise `v`, `w`.
pub fn kalman_continuous(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    v: &DMatrix<f64>,
    w: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), SynthError> {
    let sigma = care(&a.transpose(), &c.transpose(), v, w)?;
    let winv = w
        .clone()
        .try_inverse()
        .ok_or_else(|| SynthError::Numerics("Kalman: W is singular".into()))?;
    let k = &sigma * c.transpose() * winv;
    Ok((k, sigma))
}

impl Lqg {
    /// Eqs. (4)-(8) with measurements z = [q_m; q̈].
    pub fn design(lin: &Linearized, w: &LqgSection) -> Result<Self, SynthError> {
        check_len("lqg.q", &w.q, NX + NY)?;
        check_len("lqg.r", &w.r, NU)?;
        check_len("lqg.w", &w.w, NZ)?;
        let (a, b) = augmented(lin);
        let r = diag(&w.r);
        let p = care(&a, &b, &diag(&w.q), &r)?;
        let l1 = r.clone().try_inverse().unwrap_or(r) * b.transpose() * &p;
        let v = &lin.bc * lin.bc.transpose() * w.v_alpha + DMatrix::identity(NX, NX) * w.v_eps;
        let (k1, sigma) = kalman_continuous(&lin.ac, &lin.cz, &v, &diag(&w.w))?;
        Ok(Self { l1, p, k1, sigma })
    }

    /// The controller from [z; r] to u (deviations), discretised by ZOH of its inputs at T_s:
    /// x̂' = A x̂ + B u + K_1 (z − C_z x̂), ξ' = q_m − r, u = −L_1 [x̂; ξ] (eq. 5: the set-point
    /// enters through the integral only, which gives the seed's overshoot-free response).
    pub fn controller(&self, lin: &Linearized) -> Ss {
        let lx = self.l1.columns(0, NX).into_owned();
        let li = self.l1.columns(NX, NY).into_owned();
        let n = NX + NY;
        let mut ac = DMatrix::zeros(n, n);
        ac.view_mut((0, 0), (NX, NX))
            .copy_from(&(&lin.ac - &lin.bc * &lx - &self.k1 * &lin.cz));
        ac.view_mut((0, NX), (NX, NY))
            .copy_from(&(-(&lin.bc * &li)));
        let mut bc = DMatrix::zeros(n, NZ + NY);
        bc.view_mut((0, 0), (NX, NZ)).copy_from(&self.k1);
        bc.view_mut((NX, 0), (NY, NZ)).copy_from(&lin.select_y());
        bc.view_mut((NX, NZ), (NY, NY))
            .copy_from(&(-DMatrix::identity(NY, NY)));
        let mut cc = DMatrix::zeros(NU, n);
        cc.view_mut((0, 0), (NU, NX)).copy_from(&(-&lx));
        cc.view_mut((0, NX), (NU, NY)).copy_from(&(-&li));
        let dc = DMatrix::zeros(NU, NZ + NY);
        let d = zoh(&ac, &bc, lin.ts);
        Ss {
            a: d.a,
            b: d.b,
            c: cc,
            d: dc,
            dt: lin.ts,
        }
    }
}

/// LQG_p of seed 001 §5.2: the same LQR with a Kalman filter on the motor angles only
/// (W = the first two entries of W_1); the acceleration inputs of the controller are unused.
pub fn positions_only(lin: &Linearized, w: &LqgSection) -> Result<Lqg, SynthError> {
    let mut lqg = Lqg::design(lin, w)?;
    let v = &lin.bc * lin.bc.transpose() * w.v_alpha + DMatrix::identity(NX, NX) * w.v_eps;
    let (k, sigma) = kalman_continuous(&lin.ac, &lin.cy, &v, &diag(&w.w[..NY]))?;
    lqg.k1 = DMatrix::zeros(NX, NZ);
    lqg.k1.view_mut((0, 0), (NX, NY)).copy_from(&k);
    lqg.sigma = sigma;
    Ok(lqg)
}

pub(crate) fn check_len(key: &str, v: &[f64], n: usize) -> Result<(), SynthError> {
    if v.len() != n {
        return Err(SynthError::Config(format!(
            "{key}: expected {n} entries, found {}",
            v.len()
        )));
    }
    Ok(())
}
