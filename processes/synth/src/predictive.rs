//! The unconstrained MPC of seed 001 §3.2: integral action on Δu (eq. 10), cost (11), Kalman
//! predictor (13)-(14) and the explicit law Δu = F_r x_sp − L_2 x̂_I (eq. 15); and the same
//! controller with a Youla-Kučera parameter Q on the motor-angle innovation (§4).

use crate::SynthError;
use crate::lqg::check_len;
use crate::lti::Ss;
use crate::model::{Linearized, NY, NZ};
use crate::riccati::dare;
use nalgebra::{DMatrix, DVector};
use stack_config::ArmMpcSection;
use stack_model::arm::{NU, NX};

/// Number of augmented states x_I = [x; u(k−1)].
pub const NA: usize = NX + NU;

/// Eq. (10): the Δu-augmented model.
#[derive(Debug, Clone)]
pub struct Augmented {
    /// A_dl.
    pub a: DMatrix<f64>,
    /// B_dl.
    pub b: DMatrix<f64>,
    /// C_dl = [C_z, 0].
    pub c: DMatrix<f64>,
}

impl Augmented {
    /// Builds eq. (10) from the ZOH model.
    pub fn new(lin: &Linearized) -> Self {
        let mut a = DMatrix::zeros(NA, NA);
        a.view_mut((0, 0), (NX, NX)).copy_from(&lin.ad);
        a.view_mut((0, NX), (NX, NU)).copy_from(&lin.bd);
        a.view_mut((NX, NX), (NU, NU)).fill_with_identity();
        let mut b = DMatrix::zeros(NA, NU);
        b.view_mut((0, 0), (NX, NU)).copy_from(&lin.bd);
        b.view_mut((NX, 0), (NU, NU)).fill_with_identity();
        let mut c = DMatrix::zeros(NZ, NA);
        c.view_mut((0, 0), (NZ, NX)).copy_from(&lin.cz);
        Self { a, b, c }
    }
}

/// The MPC's gains.
#[derive(Debug, Clone)]
pub struct Mpc {
    /// The model of eq. (10).
    pub aug: Augmented,
    /// L_2 (2 x 10).
    pub l2: DMatrix<f64>,
    /// F_r (2 x 8).
    pub f_r: DMatrix<f64>,
    /// K_2 (10 x 4), the predictor gain of eq. (13).
    pub k2: DMatrix<f64>,
    /// Σ_2 of eq. (14).
    pub sigma: DMatrix<f64>,
    /// Pole of the reference trajectory, exp(−T_s / τ) (0: none).
    pub reference_alpha: f64,
}

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

/// The first move of the minimiser of eq. (11) over Δu(k..k+N_u−1): (L_2, F_r).
pub fn receding_gains(
    aug: &Augmented,
    w: &ArmMpcSection,
) -> Result<(DMatrix<f64>, DMatrix<f64>), SynthError> {
    if !(1 <= w.n1 && w.n1 <= w.n2 && w.nu >= 1) {
        return Err(SynthError::Config(format!(
            "mpc horizons: expected 1 <= n1 <= n2 and nu >= 1, found n1 = {}, n2 = {}, nu = {}",
            w.n1, w.n2, w.nu
        )));
    }
    check_len("mpc.q", &w.q, NX)?;
    check_len("mpc.r", &w.r, NU)?;
    let (q, r) = (diag(&w.q), diag(&w.r));
    let m = w.nu * NU;
    let mut h = DMatrix::zeros(m, m);
    let mut gx = DMatrix::zeros(m, NA);
    let mut gr = DMatrix::zeros(m, NX);
    for j in 0..w.nu {
        h.view_mut((j * NU, j * NU), (NU, NU)).copy_from(&r);
    }
    // Row blocks x(k+i) = Cx (A^i x + Σ_j A^{i−1−j} B Δu_j), i = 1..N_2.
    let mut phi = DMatrix::<f64>::identity(NA, NA);
    let mut powers_b: Vec<DMatrix<f64>> = vec![aug.b.clone()]; // A^k B
    for i in 1..=w.n2 {
        phi = &aug.a * &phi;
        while powers_b.len() < i {
            let last = powers_b.last().cloned().unwrap_or_else(|| aug.b.clone());
            powers_b.push(&aug.a * last);
        }
        if i < w.n1 {
            continue;
        }
        let mut g = DMatrix::zeros(NX, m);
        for j in 0..i.min(w.nu) {
            g.view_mut((0, j * NU), (NX, NU))
                .copy_from(&powers_b[i - 1 - j].rows(0, NX));
        }
        let gt_q = g.transpose() * &q;
        h += &gt_q * &g;
        gx += &gt_q * phi.rows(0, NX);
        gr += &gt_q;
    }
    let chol = h
        .cholesky()
        .ok_or_else(|| SynthError::Numerics("MPC Hessian is not positive definite".into()))?;
    let l2 = chol.solve(&gx).rows(0, NU).into_owned();
    let f_r = chol.solve(&gr).rows(0, NU).into_owned();
    Ok((l2, f_r))
}

/// The predictor gain K_2 of eq. (13) from the DARE (14).
pub fn kalman_predictor(
    aug: &Augmented,
    v: &DMatrix<f64>,
    w: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), SynthError> {
    let sigma = dare(&aug.a.transpose(), &aug.c.transpose(), v, w)?;
    let s = (&aug.c * &sigma * aug.c.transpose() + w)
        .try_inverse()
        .ok_or_else(|| SynthError::Numerics("Kalman: C Σ C' + W is singular".into()))?;
    Ok((&aug.a * &sigma * aug.c.transpose() * s, sigma))
}

/// V_2 of the weights.
pub fn process_noise(lin: &Linearized, w: &ArmMpcSection) -> DMatrix<f64> {
    let mut v = DMatrix::zeros(NA, NA);
    v.view_mut((0, 0), (NX, NX)).copy_from(
        &(&lin.bd * lin.bd.transpose() * w.v_alpha + DMatrix::identity(NX, NX) * w.v_eps),
    );
    v.view_mut((NX, NX), (NU, NU))
        .copy_from(&(DMatrix::identity(NU, NU) * w.v_input));
    v
}

impl Mpc {
    /// Eqs. (10)-(15).
    pub fn design(lin: &Linearized, w: &ArmMpcSection) -> Result<Self, SynthError> {
        check_len("mpc.w", &w.w, NZ)?;
        let aug = Augmented::new(lin);
        let (l2, f_r) = receding_gains(&aug, w)?;
        let (k2, sigma) = kalman_predictor(&aug, &process_noise(lin, w), &diag(&w.w))?;
        let tau = w.reference_time_constant_s;
        if !(tau >= 0.0 && tau.is_finite()) {
            return Err(SynthError::Config(format!(
                "mpc.reference_time_constant_s: expected >= 0, found {tau}"
            )));
        }
        let reference_alpha = if tau > 0.0 {
            (-lin.ts / tau).exp()
        } else {
            0.0
        };
        Ok(Self {
            aug,
            l2,
            f_r,
            k2,
            sigma,
            reference_alpha,
        })
    }

    /// The controller from [z; r] to u with Youla parameter `q` (None: MPC0), state
    /// [x̂_I (10); u(k−1) (2); x_Q; r_f (if a reference trajectory is set)]:
    /// e = z − C x̂_I, Δu = F_r N_x r − L_2 x̂_I + C_Q x_Q + D_Q S e, u = u(k−1) + Δu,
    /// x̂_I⁺ = A x̂_I + B Δu + K_2 e, x_Q⁺ = A_Q x_Q + B_Q S e.
    pub fn controller(&self, lin: &Linearized, q: Option<&Ss>) -> Ss {
        let nq = q.map_or(0, Ss::order);
        let nf = if self.reference_alpha > 0.0 { NY } else { 0 };
        let s = lin.select_y();
        let (a, b, c) = (&self.aug.a, &self.aug.b, &self.aug.c);
        let (dq, cq) = match q {
            Some(q) => (q.d.clone(), q.c.clone()),
            None => (DMatrix::zeros(NU, NY), DMatrix::zeros(NU, 0)),
        };
        let gx = -&self.l2 - &dq * &s * c;
        let gz = &dq * &s;
        let gr = &self.f_r * &lin.nx;
        let n = NA + NU + nq + nf;
        let of = NA + NU + nq;
        let nin = NZ + NY;
        let mut ac = DMatrix::zeros(n, n);
        let mut bc = DMatrix::zeros(n, nin);
        // x̂_I rows.
        ac.view_mut((0, 0), (NA, NA))
            .copy_from(&(a - &self.k2 * c + b * &gx));
        ac.view_mut((0, NA + NU), (NA, nq)).copy_from(&(b * &cq));
        bc.view_mut((0, 0), (NA, NZ))
            .copy_from(&(&self.k2 + b * &gz));
        // The set-point enters directly, or through the reference-trajectory filter r_f.
        let (r_cols, r_in) = if nf > 0 { (of, false) } else { (0, true) };
        if r_in {
            bc.view_mut((0, NZ), (NA, NY)).copy_from(&(b * &gr));
        } else {
            ac.view_mut((0, r_cols), (NA, NY)).copy_from(&(b * &gr));
        }
        // u(k−1) rows: u(k).
        ac.view_mut((NA, 0), (NU, NA)).copy_from(&gx);
        ac.view_mut((NA, NA), (NU, NU)).fill_with_identity();
        ac.view_mut((NA, NA + NU), (NU, nq)).copy_from(&cq);
        bc.view_mut((NA, 0), (NU, NZ)).copy_from(&gz);
        if r_in {
            bc.view_mut((NA, NZ), (NU, NY)).copy_from(&gr);
        } else {
            ac.view_mut((NA, r_cols), (NU, NY)).copy_from(&gr);
            let al = self.reference_alpha;
            ac.view_mut((of, of), (NY, NY))
                .copy_from(&(DMatrix::identity(NY, NY) * al));
            bc.view_mut((of, NZ), (NY, NY))
                .copy_from(&(DMatrix::identity(NY, NY) * (1.0 - al)));
        }
        if let Some(q) = q {
            let o = NA + NU;
            ac.view_mut((o, 0), (nq, NA)).copy_from(&(-(&q.b * &s * c)));
            ac.view_mut((o, o), (nq, nq)).copy_from(&q.a);
            bc.view_mut((o, 0), (nq, NZ)).copy_from(&(&q.b * &s));
        }
        let cc = ac.rows(NA, NU).into_owned();
        let dc = bc.rows(NA, NU).into_owned();
        Ss {
            a: ac,
            b: bc,
            c: cc,
            d: dc,
            dt: lin.ts,
        }
    }
}

/// The FIR Youla parameter of degree n_Q from Θ = [Q_0, Q_1, …, Q_{n_Q}] (each NU x NY):
/// x_Q = [e(k−1); …; e(k−n_Q)], A_Q the block down-shift, B_Q = [I; 0; …].
pub fn fir_q(theta: &DMatrix<f64>, nq: usize, dt: f64) -> Ss {
    let n = nq * NY;
    let mut a = DMatrix::zeros(n, n);
    for i in 1..nq {
        a.view_mut((i * NY, (i - 1) * NY), (NY, NY))
            .fill_with_identity();
    }
    let mut b = DMatrix::zeros(n, NY);
    if nq > 0 {
        b.view_mut((0, 0), (NY, NY)).fill_with_identity();
    }
    Ss {
        a,
        b,
        c: theta.columns(NY, n).into_owned(),
        d: theta.columns(0, NY).into_owned(),
        dt,
    }
}
