//! The Youla-Kučera robustification of seed 001 §4 (eqs. 16-22): an FIR parameter Q of degree
//! n_Q found by the exact convex form of the bounded real lemma (youla.md; Scherer 2000).
//!
//! Closed loop in coordinates x1 = (x_I, weight states), x2 = (ε = x_I − x̂_I, x_Q) with
//! ψ = [S e; x_Q] and Θ = [D_Q, C_Q]:
//! x1⁺ = A1 x1 + (A12 + B1 Θ C2) x2 + (Bw1 + B1 Θ D2) w, x2⁺ = A2 x2 + Bw2 w,
//! z = C1 x1 + (E + D1 Θ C2) x2 + (D0 + D1 Θ D2) w; with X1, S, Z the LMI is linear.

use crate::SynthError;
use crate::balance::balancing_transform;
use crate::closed_loop::{Transfer, Weight, closed_loop, weighted};
use crate::lmi::{Affine, Block, BlockLmi, Sdp, Variables};
use crate::lti::{Ss, hinf_norm};
use crate::model::{Linearized, NY, NZ};
use crate::predictive::{Mpc, NA, fir_q};
use nalgebra::DMatrix;
use stack_model::arm::NU;

/// One H∞ objective c · ‖W T‖∞ (T = T_ub or T_yb).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Objective {
    /// Which transfer (Ub or Yb).
    pub transfer: Transfer,
    /// Its weight.
    pub weight: Weight,
    /// Coefficient in the sum (seed eq. 22's c_0, c_CS).
    pub coefficient: f64,
    /// Unit factor on the output z (T_ub in motor-side units: 1 / n_g² for gear ratio n_g).
    pub scale: f64,
}

impl Objective {
    /// s · W T of a closed loop with controller `ctrl`: the system whose H∞ norm is γ.
    pub fn system(&self, lin: &Linearized, ctrl: &Ss) -> Ss {
        let mut g = weighted(&self.weight, &closed_loop(lin, ctrl, self.transfer));
        g.c *= self.scale;
        g.d *= self.scale;
        g
    }
}

/// The split closed-loop data of one objective (youla.md), before or after the state transform.
#[derive(Debug, Clone)]
pub struct Split {
    a1: DMatrix<f64>,
    a12: DMatrix<f64>,
    b1: DMatrix<f64>,
    bw1: DMatrix<f64>,
    a2: DMatrix<f64>,
    bw2: DMatrix<f64>,
    c1: DMatrix<f64>,
    e: DMatrix<f64>,
    d1: DMatrix<f64>,
    d0: DMatrix<f64>,
    c2: DMatrix<f64>,
    d2: DMatrix<f64>,
}

fn blockdiag(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols() + b.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut(a.shape(), b.shape()).copy_from(b);
    m
}

fn vstack(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((a.nrows(), 0), b.shape()).copy_from(b);
    m
}

fn hstack(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    vstack(&a.transpose(), &b.transpose()).transpose()
}

fn inverse(m: &DMatrix<f64>) -> Result<DMatrix<f64>, SynthError> {
    m.clone()
        .try_inverse()
        .ok_or_else(|| SynthError::Numerics("balancing transform is singular".into()))
}

impl Split {
    /// The data for `obj` around MPC `mpc` with an FIR Q of degree `nq`; the perturbation b is
    /// added to the measured motor angles (B_w = 0, D_yw = [I; 0]).
    pub fn new(lin: &Linearized, mpc: &Mpc, nq: usize, obj: &Objective) -> Self {
        let (a, b, c) = (&mpc.aug.a, &mpc.aug.b, &mpc.aug.c);
        let (k, l) = (&mpc.l2, &mpc.k2);
        let s = lin.select_y();
        let mut dyw = DMatrix::zeros(NZ, NY);
        dyw.view_mut((0, 0), (NY, NY)).fill_with_identity();
        let cq = &s * c;
        let dq = &s * &dyw;
        let fir = fir_q(&DMatrix::zeros(NU, NY * (nq + 1)), nq, lin.ts);
        let nqs = nq * NY;
        // The raw output z = C_z x_I + D_zu Δu.
        let (cz, dzu) = match obj.transfer {
            Transfer::Ub => {
                let mut cz = DMatrix::zeros(NU, NA);
                cz.view_mut((0, NA - NU), (NU, NU)).fill_with_identity();
                (cz, DMatrix::identity(NU, NU))
            }
            _ => {
                let mut cz = DMatrix::zeros(NY, NA);
                cz.view_mut((0, 0), (NY, NA - NU)).copy_from(&lin.cy);
                (cz, DMatrix::zeros(NY, NU))
            }
        };
        let nzr = cz.nrows();
        let bw = DMatrix::zeros(NA, NY);
        let a1r = a - b * k;
        let a12r = hstack(&(b * k), &DMatrix::zeros(NA, nqs));
        let c1r = &cz - &dzu * k;
        let er = hstack(&(&dzu * k), &DMatrix::zeros(nzr, nqs));
        let d0r = DMatrix::zeros(nzr, NY);
        let a2 = {
            let mut m = blockdiag(&(a - l * c), &fir.a);
            m.view_mut((NA, 0), (nqs, NA)).copy_from(&(&fir.b * &cq));
            m
        };
        let bw2 = vstack(&(&bw - l * &dyw), &(&fir.b * &dq));
        let c2 = blockdiag(&cq, &DMatrix::identity(nqs, nqs));
        let d2 = vstack(&dq, &DMatrix::zeros(nqs, NY));
        // Weight W = (0, I, C_W, D_W) on z.
        let mut w = obj.weight.ss(nzr, lin.ts);
        w.c *= obj.scale;
        w.d *= obj.scale;
        let mut a1 = blockdiag(&a1r, &w.a);
        a1.view_mut((NA, 0), (nzr, NA)).copy_from(&(&w.b * &c1r));
        Self {
            a1,
            a12: vstack(&a12r, &(&w.b * &er)),
            b1: vstack(b, &(&w.b * &dzu)),
            bw1: vstack(&bw, &(&w.b * &d0r)),
            a2,
            bw2,
            c1: hstack(&(&w.d * &c1r), &w.c),
            e: &w.d * &er,
            d1: &w.d * &dzu,
            d0: &w.d * &d0r,
            c2,
            d2,
        }
    }

    /// Balances the x-block (on (A1, [B1 A12], C1)) and the ε-block (on (A − LC, L, [S C; L_2]))
    /// so that the interior-point solver sees a well-scaled problem; x_Q is left as is.
    pub fn balanced(&self, mpc: &Mpc, lin: &Linearized) -> Result<Self, SynthError> {
        let n2 = self.a2.nrows();
        let g1 = Ss {
            a: self.a1.clone(),
            b: hstack(&self.b1, &self.a12),
            c: self.c1.clone(),
            d: DMatrix::zeros(self.c1.nrows(), self.b1.ncols() + self.a12.ncols()),
            dt: lin.ts,
        };
        let (t1, _) = balancing_transform(&g1)?;
        let (a, c) = (&mpc.aug.a, &mpc.aug.c);
        let ge = Ss {
            a: a - &mpc.k2 * c,
            b: mpc.k2.clone(),
            c: vstack(&(lin.select_y() * c), &mpc.l2),
            d: DMatrix::zeros(NY + NU, NZ),
            dt: lin.ts,
        };
        let (te, _) = balancing_transform(&ge)?;
        let t2 = blockdiag(&te, &DMatrix::identity(n2 - NA, n2 - NA));
        self.transformed(&t1, &t2)
    }

    /// The same closed loop in coordinates x1 = T1 x1', x2 = T2 x2' (Θ is unchanged: ψ is the
    /// same signal).
    pub fn transformed(&self, t1: &DMatrix<f64>, t2: &DMatrix<f64>) -> Result<Self, SynthError> {
        let (t1i, t2i) = (inverse(t1)?, inverse(t2)?);
        Ok(Self {
            a1: &t1i * &self.a1 * t1,
            a12: &t1i * &self.a12 * t2,
            b1: &t1i * &self.b1,
            bw1: &t1i * &self.bw1,
            a2: &t2i * &self.a2 * t2,
            bw2: &t2i * &self.bw2,
            c1: &self.c1 * t1,
            e: &self.e * t2,
            d1: self.d1.clone(),
            d0: self.d0.clone(),
            c2: &self.c2 * t2,
            d2: self.d2.clone(),
        })
    }

    /// The closed loop for a given Θ, assembled from the split data (for tests).
    pub fn closed_loop(&self, theta: &DMatrix<f64>, dt: f64) -> Ss {
        let (n1, n2) = (self.a1.nrows(), self.a2.nrows());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a1);
        a.view_mut((0, n1), (n1, n2))
            .copy_from(&(&self.a12 + &self.b1 * theta * &self.c2));
        a.view_mut((n1, n1), (n2, n2)).copy_from(&self.a2);
        Ss {
            a,
            b: vstack(&(&self.bw1 + &self.b1 * theta * &self.d2), &self.bw2),
            c: hstack(&self.c1, &(&self.e + &self.d1 * theta * &self.c2)),
            d: &self.d0 + &self.d1 * theta * &self.d2,
            dt,
        }
    }
}

/// What the synthesis found.
#[derive(Debug, Clone)]
pub struct YoulaResult {
    /// Θ = [Q_0, Q_1, …, Q_{n_Q}].
    pub theta: DMatrix<f64>,
    /// The FIR Q.
    pub q: Ss,
    /// γ of each objective from the LMI.
    pub gamma: Vec<f64>,
    /// ‖W T‖∞ of each objective, computed independently on the assembled closed loop.
    pub verified: Vec<f64>,
    /// Smallest eigenvalue of the LMIs at the solution, relative to their largest.
    pub lmi_min_eig: f64,
    /// Number of scalar decision variables.
    pub variables: usize,
    /// LMI sides.
    pub lmi_sides: Vec<usize>,
    /// Clarabel's status, iterations and time.
    pub status: String,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solver time, s.
    pub solve_time_s: f64,
}

/// The LMI variables of one objective.
#[derive(Debug, Clone, Copy)]
struct Unknowns {
    x1: Block,
    s: Block,
    gamma: Block,
}

/// How the bounded real lemma is posed as cones (both are exact: the same feasible set of
/// (X1, S, Z, Θ, γ) for strict inequalities, so the same optimal γ).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formulation {
    /// The LMI of youla.md as written: one PSD cone of side 2 n1 + 2 n2 + n_w + n_z per
    /// objective (88 at n_Q = 10; svec length 3916, a dense 3916² block in Clarabel's KKT).
    Full,
    /// The Schur complements on youla.md's third (x1⁺: X1, X1 C1ᵀ) and second (x2: S, S A2,
    /// S Bw2) block rows taken first. Both are linear (A1 X1 X1⁻¹ X1 A1ᵀ = A1 X1 A1ᵀ, and
    /// likewise for S), so the LMI is, exactly, X1 ≻ 0, S ≻ 0 and
    /// ```text
    /// [[X1 − A1 X1 A1ᵀ, Ã12,          B̃1,             −A1 X1 C1ᵀ     ],
    ///  [*,              S − A2ᵀ S A2, −A2ᵀ S Bw2,      C̃2ᵀ            ],
    ///  [*,              *,            γI − Bw2ᵀ S Bw2, D̃ᵀ             ],
    ///  [*,              *,            *,               γI − C1 X1 C1ᵀ ]] ≻ 0,
    /// ```
    /// side n1 + n2 + n_w + n_z (46 at n_Q = 10; svec 1081) plus cones of side n1 and n2.
    Reduced,
}

/// The blocks of one objective's LMI that are affine in Θ and Z: Ã12, B̃1, C̃2 and D̃ of
/// youla.md.
struct ThetaBlocks {
    a12t: Affine,
    b1t: Affine,
    c2t: Affine,
    dt: Affine,
}

impl ThetaBlocks {
    /// The blocks for split data `sp`, Θ as `th` and Z as `ze`.
    fn new(sp: &Split, th: &Affine, ze: &Affine) -> Self {
        let b1_th = th.left(&sp.b1);
        let d1_th = th.left(&sp.d1);
        let a12t = ze
            .left(&sp.a1)
            .scaled(-1.0)
            .plus(&ze.right(&sp.a2))
            .plus(&Affine::constant(&sp.a12))
            .plus(&b1_th.right(&sp.c2));
        let b1t = Affine::constant(&sp.bw1)
            .plus(&b1_th.right(&sp.d2))
            .plus(&ze.right(&sp.bw2));
        let c2t = Affine::constant(&sp.e)
            .plus(&d1_th.right(&sp.c2))
            .minus(&ze.left(&sp.c1));
        let dt = Affine::constant(&sp.d0).plus(&d1_th.right(&sp.d2));
        Self { a12t, b1t, c2t, dt }
    }
}

/// The LMI of youla.md as written ([`Formulation::Full`]) for split data `sp`.
fn full_lmi(sp: &Split, u: &Unknowns, tb: ThetaBlocks) -> BlockLmi {
    let (n1, n2, nw, nz) = (sp.a1.nrows(), sp.a2.nrows(), sp.bw2.ncols(), sp.c1.nrows());
    let (x1e, se, gamma) = (u.x1.expr(), u.s.expr(), u.gamma);
    let ThetaBlocks { a12t, b1t, c2t, dt } = tb;
    let mut m = BlockLmi::new(vec![n1, n2, n1, n2, nw, nz]);
    m.set(0, 0, x1e.clone());
    m.set(0, 2, x1e.left(&sp.a1));
    m.set(0, 3, a12t);
    m.set(0, 4, b1t);
    m.set(1, 1, se.clone());
    m.set(1, 3, se.right(&sp.a2));
    m.set(1, 4, se.right(&sp.bw2));
    m.set(2, 2, x1e.clone());
    m.set(2, 5, x1e.right(&sp.c1.transpose()));
    m.set(3, 3, se);
    m.set(3, 5, c2t.transpose());
    m.set(4, 4, gamma.times_identity(nw));
    m.set(4, 5, dt.transpose());
    m.set(5, 5, gamma.times_identity(nz));
    m
}

/// The LMIs of [`Formulation::Reduced`] for split data `sp`: the Schur-reduced LMI, X1 ≻ 0 and
/// S ≻ 0.
fn reduced_lmis(sp: &Split, u: &Unknowns, tb: ThetaBlocks) -> [BlockLmi; 3] {
    let (n1, n2, nw, nz) = (sp.a1.nrows(), sp.a2.nrows(), sp.bw2.ncols(), sp.c1.nrows());
    let (x1e, se, gamma) = (u.x1.expr(), u.s.expr(), u.gamma);
    let ThetaBlocks { a12t, b1t, c2t, dt } = tb;
    let a1x1 = x1e.left(&sp.a1);
    let a2s = se.left(&sp.a2.transpose());
    let mut m = BlockLmi::new(vec![n1, n2, nw, nz]);
    m.set(0, 0, x1e.minus(&a1x1.right(&sp.a1.transpose())));
    m.set(0, 1, a12t);
    m.set(0, 2, b1t);
    m.set(0, 3, a1x1.right(&sp.c1.transpose()).scaled(-1.0));
    m.set(1, 1, se.minus(&a2s.right(&sp.a2)));
    m.set(1, 2, a2s.right(&sp.bw2).scaled(-1.0));
    m.set(1, 3, c2t.transpose());
    m.set(
        2,
        2,
        gamma
            .times_identity(nw)
            .minus(&se.left(&sp.bw2.transpose()).right(&sp.bw2)),
    );
    m.set(2, 3, dt.transpose());
    m.set(
        3,
        3,
        gamma
            .times_identity(nz)
            .minus(&x1e.left(&sp.c1).right(&sp.c1.transpose())),
    );
    let mut mx = BlockLmi::new(vec![n1]);
    mx.set(0, 0, x1e);
    let mut ms = BlockLmi::new(vec![n2]);
    ms.set(0, 0, se);
    [m, mx, ms]
}

/// The SDP of youla.md for these split data (Θ' = Θ / s_u with B1, D1 scaled by s_u).
fn program(
    splits: &[Split],
    nq: usize,
    objectives: &[Objective],
    margin: f64,
    direct_solver: &'static str,
    formulation: Formulation,
) -> (Sdp, Block, Vec<Unknowns>) {
    let mut vars = Variables::default();
    let theta = vars.full(NU, NY * (nq + 1));
    let th = theta.expr();
    let mut lmis = Vec::new();
    let mut unknowns = Vec::new();
    for sp in splits {
        let (n1, n2) = (sp.a1.nrows(), sp.a2.nrows());
        let (x1, s, z, gamma) = (
            vars.symmetric(n1),
            vars.symmetric(n2),
            vars.full(n1, n2),
            vars.full(1, 1),
        );
        let u = Unknowns { x1, s, gamma };
        let tb = ThetaBlocks::new(sp, &th, &z.expr());
        match formulation {
            Formulation::Full => lmis.push(full_lmi(sp, &u, tb)),
            Formulation::Reduced => lmis.extend(reduced_lmis(sp, &u, tb)),
        }
        unknowns.push(u);
    }
    let mut cost = vec![0.0; vars.count()];
    for (u, obj) in unknowns.iter().zip(objectives) {
        cost[u.gamma.value_index()] = obj.coefficient;
    }
    (
        Sdp {
            nvar: vars.count(),
            cost,
            lmis,
            margin,
            direct_solver,
        },
        theta,
        unknowns,
    )
}

/// The re-centring transforms' eigenvalue floor, relative to the largest: X^{1/2} then has a
/// condition number of at most 1e4. At 1e-12, RMPC1's stalled second iterate of the reduced LMI
/// gave coordinates Clarabel could not start from (dual residual 7e7 at iteration 0); at 1e-8
/// its second solve ends `Solved` (RMPC0's floor does not bind).
const EIGEN_FLOOR: f64 = 1e-8;

/// X^{1/2} and X^{-1/2} of a symmetric positive definite X (eigenvalues floored at
/// [`EIGEN_FLOOR`]).
fn sqrt_pair(x: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let e = x.clone().symmetric_eigen();
    let top = e.eigenvalues.amax();
    let d = e.eigenvalues.map(|v| v.max(EIGEN_FLOOR * top).sqrt());
    let v = &e.eigenvectors;
    (
        v * DMatrix::from_diagonal(&d) * v.transpose(),
        v * DMatrix::from_diagonal(&d.map(|x| 1.0 / x)) * v.transpose(),
    )
}

/// The re-centring congruence of the ε-block and x_Q of X2 = S^{-1}: S^{-1/2} on the first `n_eps`
/// states (the estimation error ε, where the conditioning is) and 1 / sqrt(S_ii) on the rest (x_Q,
/// the FIR delay line). Block-diagonal, it keeps A2's shift structure (a dense S^{-1/2} over all
/// of x2 made every LMI entry depend on every S variable: RMPC1's second solve had 574 014
/// nonzeros in A instead of 51 604 and took 30 s instead of 8); a diagonal one over all of x2
/// left that solve ending `NumericalError`.
fn recentring_s(s: &DMatrix<f64>, n_eps: usize) -> DMatrix<f64> {
    let n2 = s.nrows();
    let mut t = DMatrix::zeros(n2, n2);
    let (_, eps_inv_half) = sqrt_pair(&s.view((0, 0), (n_eps, n_eps)).into_owned());
    t.view_mut((0, 0), (n_eps, n_eps)).copy_from(&eps_inv_half);
    for i in n_eps..n2 {
        t[(i, i)] = 1.0 / s[(i, i)].max(f64::MIN_POSITIVE).sqrt();
    }
    t
}

/// The balanced split data of each objective, with B1 and D1 scaled by s_u (returned) so that
/// the solver sees Θ' = Θ / s_u: Θ maps rad to N m.
fn prepared(
    lin: &Linearized,
    mpc: &Mpc,
    nq: usize,
    objectives: &[Objective],
) -> Result<(Vec<Split>, f64), SynthError> {
    if objectives.is_empty() {
        return Err(SynthError::Config("youla: no objective".into()));
    }
    let mut splits = objectives
        .iter()
        .map(|o| Split::new(lin, mpc, nq, o).balanced(mpc, lin))
        .collect::<Result<Vec<_>, _>>()?;
    let u_scale = 1.0 / splits[0].b1.amax().max(splits[0].d1.amax()).max(1e-300);
    for sp in &mut splits {
        sp.b1 *= u_scale;
        sp.d1 *= u_scale;
    }
    Ok((splits, u_scale))
}

/// Minimises Σ c_i γ_i over Θ subject to one BRL LMI per objective (youla.md).
///
/// Conditioning: the data are balanced first; then each solve's X1 and S define coordinates in
/// which both are near the identity (x1 = X1^{1/2} x1', x2 = S^{-1/2} x2') for the next, until a
/// solve after the first ends `Solved` (at most four). Its Θ is then checked by an independent H∞
/// norm.
pub fn synthesize(
    lin: &Linearized,
    mpc: &Mpc,
    nq: usize,
    objectives: &[Objective],
    verbose: bool,
) -> Result<YoulaResult, SynthError> {
    synthesize_with(
        lin,
        mpc,
        nq,
        objectives,
        verbose,
        "faer",
        Formulation::Reduced,
    )
}

/// [`synthesize`] with Clarabel's direct solver ("faer" or "qdldl") and the formulation chosen
/// (for benchmarks and the cross-check of the two formulations).
pub fn synthesize_with(
    lin: &Linearized,
    mpc: &Mpc,
    nq: usize,
    objectives: &[Objective],
    verbose: bool,
    direct_solver: &'static str,
    formulation: Formulation,
) -> Result<YoulaResult, SynthError> {
    let (mut splits, u_scale) = prepared(lin, mpc, nq, objectives)?;
    // The strictness margin δ (M ⪰ δ I). The reduced form has X1 and S in cones of their own, so
    // its δ only keeps them invertible: 1e-9 in coordinates where both are near I. At 1e-7 the
    // margin on the Schur complement (whose S − A2ᵀ S A2 block is small where A2's poles are slow)
    // cost RMPC1 3e-5 of its objective at n_Q = 2.
    let margin = match formulation {
        Formulation::Full => 1e-7,
        Formulation::Reduced => 1e-9,
    };
    let mut total_time = 0.0;
    let mut total_iter = 0;
    // Up to four solves: each re-centres the data on the previous solve's X1 (X1^{1/2}) and S
    // ([`recentring_s`]), until one ends `Solved` (the first never does: it only finds the
    // coordinates).
    let mut statuses = Vec::new();
    let mut pass = 0;
    let (sdp, theta, unknowns, sol) = loop {
        let (sdp, theta, unknowns) =
            program(&splits, nq, objectives, margin, direct_solver, formulation);
        let sol = sdp.solve(verbose)?;
        total_time += sol.solve_time_s;
        total_iter += sol.iterations;
        statuses.push(sol.status.clone());
        pass += 1;
        if (pass >= 2 && sol.status == "Solved") || pass == 4 {
            break (sdp, theta, unknowns, sol);
        }
        for (sp, u) in splits.iter_mut().zip(&unknowns) {
            let (x1_half, _) = sqrt_pair(&u.x1.value(&sol.x));
            let s_value = u.s.value(&sol.x);
            let s_inv_half = match formulation {
                Formulation::Reduced => recentring_s(&s_value, NA),
                // The full LMI (side 88) needs the dense S^{-1/2}: with the block-diagonal one
                // its RMPC1 ended four solves without `Solved` (γ 1.29 against an H∞ norm of
                // 5.55).
                Formulation::Full => sqrt_pair(&s_value).1,
            };
            *sp = sp.transformed(&x1_half, &s_inv_half)?;
        }
    };
    let lmi_min_eig = sdp
        .lmis
        .iter()
        .map(|m| {
            let e = m.value(&sol.x).symmetric_eigen().eigenvalues;
            e.min() / e.amax()
        })
        .fold(f64::INFINITY, f64::min);
    let theta_v = theta.value(&sol.x) * u_scale;
    let q = fir_q(&theta_v, nq, lin.ts);
    let ctrl = mpc.controller(lin, Some(&q));
    let verified = objectives
        .iter()
        .map(|o| Ok(hinf_norm(&o.system(lin, &ctrl))?.0))
        .collect::<Result<Vec<_>, SynthError>>()?;
    Ok(YoulaResult {
        theta: theta_v,
        q,
        gamma: unknowns
            .iter()
            .map(|u| u.gamma.value(&sol.x)[(0, 0)])
            .collect(),
        verified,
        variables: sdp.nvar,
        lmi_min_eig,
        lmi_sides: sdp.lmis.iter().map(BlockLmi::side).collect(),
        status: statuses.join(" then "),
        iterations: total_iter,
        solve_time_s: total_time,
    })
}

#[cfg(test)]
mod tests;
