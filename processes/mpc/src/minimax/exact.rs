//! `minimax-exact`: the minimax MPC with a free causal affine disturbance-feedback policy
//! (Goulart, Kerrigan, Maciejowski 2006), on Clarabel's PSD cone.
//!
//! Policy: u_j = v_j + sum_{k=1..j} M_{j,k} zeta_k, where zeta_k = y_k - (A^k x0 + sum A^{k-1-i} B u_i)
//! is the open-loop output innovation, computable online from the measurements. zeta = Gz d, so
//! the residuals are e(v) + (G0 + H Mbar Gz) d, affine in the decision (v, Mbar): the problem is
//! exactly convex. The fixed-gain policy of `minimax-rt` lies inside this family. S-procedure and
//! Schur complement (seed 000 eqs. 13-25) give the LMI of eq. (26) with the policy in place of
//! the seed's feedback F:
//!
//! ```text
//! [[ I,      e(v),            F(Mbar) S ],
//!  [ e(v)',  gamma - sum tau, 0         ],
//!  [ S F',   0,               diag(tau_b I) ]]  >= 0,   F = G0 + H Mbar Gz,  S = blkdiag(P_b^{-1/2})
//! ```
//!
//! (side 8N + 1; the congruence with S keeps it well conditioned). The input bound holds for every
//! admissible d exactly: |v_a| + sum_b |P_b^{-1/2} h_ab| <= u_max with h_a the row of Mbar Gz, as
//! second-order cones. The problem data are built directly in Clarabel's sparse form.

use super::Problem as MinimaxProblem;
use super::exact_ipm::{self, ExactIpm, Settings as IpmSettings};
use super::prediction::{FeedbackPrediction, inverse_sqrt_blocks};
use super::rt::MinimaxRt;
use crate::{MpcError, Solution};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use stack_ipc::SolveStatus;
use stack_synth::conic::svec;
use std::time::Instant;

/// blkdiag of 2 x 2 blocks.
fn block_diagonal(blocks: &[DMatrix<f64>]) -> DMatrix<f64> {
    let mut s = DMatrix::zeros(2 * blocks.len(), 2 * blocks.len());
    for (bi, sb) in blocks.iter().enumerate() {
        s.view_mut((2 * bi, 2 * bi), (2, 2)).copy_from(sb);
    }
    s
}

/// The minimax-exact controller of one horizon.
pub struct MinimaxExact {
    pred: FeedbackPrediction,
    gz: DMatrix<f64>,
    s_blocks: Vec<DMatrix<f64>>,
    n: usize,
    u_max: f64,
    time_limit_s: f64,
    /// The conic problem without its x0/r-dependent column, built once.
    problem: Option<Problem>,
    /// The specialised interior-point solver.
    ipm: ExactIpm,
    /// Which solver [`MinimaxExact::solve`] uses.
    path: ExactPath,
    /// The fixed-gain controller whose plan the tie-break pulls toward, if any
    /// ([`MinimaxExact::with_guide`]).
    guide: Option<Box<MinimaxRt>>,
}

/// The solver of a minimax-exact step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExactPath {
    /// The specialised barrier method ([`super::exact_ipm`]), Clarabel its fallback.
    Barrier,
    /// Clarabel's PSD cone.
    Clarabel,
}

/// Where the variables sit, and the constant problem data.
struct Problem {
    a: CscMatrix<f64>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// b-entries of the LMI's e(v) column: (index in b, svec factor) per residual row.
    e_column: Vec<(usize, f64)>,
    layout: Layout,
}

/// Extra outputs.
#[derive(Debug, Clone)]
pub struct ExactDetail {
    /// v.
    pub v: DVector<f64>,
    /// Mbar (2N x 2N, block lower triangular, zero on and above the block diagonal).
    pub mbar: DMatrix<f64>,
    /// tau.
    pub tau: DVector<f64>,
}

/// Triplet collector for the constraint matrix.
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    /// No entries.
    fn new() -> Self {
        Self {
            rows: vec![],
            cols: vec![],
            vals: vec![],
        }
    }

    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
    }
}

/// Where the variables of the conic problem sit, v (2N) | Mbar free entries | tau (2N) | gamma |
/// t (robust input aux), and the blocks of its LMI (identity, scalar, diag(tau_b I)).
struct Layout {
    /// The horizon N.
    n: usize,
    /// Residual entries (4N): the side of the LMI's identity block.
    nr: usize,
    /// Disturbance entries (4N): the side of its diag(tau_b I) block.
    nd: usize,
    /// The LMI's side.
    side: usize,
    /// The LMI's scalar row (gamma - sum tau).
    scalar: usize,
    /// The first row of the LMI's diag(tau_b I) block.
    dblock: usize,
    /// (row a, col c) of Mbar of each free entry, in the order of the variables.
    mbar_index: Vec<(usize, usize)>,
    /// The first variable of v.
    iv: usize,
    /// The first free entry of Mbar.
    im: usize,
    /// The first multiplier tau.
    it: usize,
    /// gamma.
    ig: usize,
    /// The first aux variable t_ab.
    ia: usize,
    /// The input rows a with feedback (j >= 1), each with a t_ab per disturbance block b.
    aux_rows: Vec<usize>,
    /// The number of variables.
    nvar: usize,
}

impl Layout {
    /// The layout of horizon `n`.
    fn new(n: usize) -> Self {
        let nd = 4 * n; // disturbance entries
        let nr = 4 * n; // residual entries
        let side = nr + 1 + nd;
        let scalar = nr;
        let dblock = nr + 1;
        // Variables: v (2N) | Mbar free entries | tau (2N) | gamma | t (robust input aux).
        let mut mbar_index = Vec::new(); // (row a, col c)
        for j in 1..n {
            for i in 0..2 {
                for k in 1..=j {
                    for l in 0..2 {
                        mbar_index.push((2 * j + i, 2 * (k - 1) + l));
                    }
                }
            }
        }
        let iv = 0;
        let im = 2 * n;
        let it = im + mbar_index.len();
        let ig = it + 2 * n;
        let ia = ig + 1; // t_ab for rows a with j >= 1, blocks b
        let aux_rows: Vec<usize> = (2..2 * n).collect();
        let n_aux = aux_rows.len() * 2 * n;
        let nvar = ia + n_aux;
        Self {
            n,
            nr,
            nd,
            side,
            scalar,
            dblock,
            mbar_index,
            iv,
            im,
            it,
            ig,
            ia,
            aux_rows,
            nvar,
        }
    }

    /// The variable t_ab of input row `a` and disturbance block `bi`, if row a has feedback.
    fn aux_of(&self, a: usize, bi: usize) -> Option<usize> {
        self.aux_rows
            .iter()
            .position(|&x| x == a)
            .map(|p| self.ia + p * 2 * self.n + bi)
    }

    /// The PSD cone's rows, s = svec(Z0) - A x with A = -svec(Z_k): pushes A into `tri` and
    /// returns svec(Z0) with a zero e(v) column.
    fn psd_rows(
        &self,
        g0s: &DMatrix<f64>,
        gzs: &DMatrix<f64>,
        h: &DMatrix<f64>,
        tri: &mut Triplets,
    ) -> Vec<f64> {
        let (n, nr, nd, scalar, dblock) = (self.n, self.nr, self.nd, self.scalar, self.dblock);
        let (iv, im, it, ig) = (self.iv, self.im, self.it, self.ig);
        let e0 = DVector::<f64>::zeros(nr);
        let n_svec = self.side * (self.side + 1) / 2;
        let mut b_psd = vec![0.0; n_svec];
        for i in 0..nr {
            b_psd[svec(i, i).0] = 1.0;
            let (idx, f) = svec(i, scalar);
            b_psd[idx] = f * e0[i];
            for c in 0..nd {
                let (idx, f) = svec(i, dblock + c);
                b_psd[idx] = f * g0s[(i, c)];
            }
        }
        for k in 0..2 * n {
            for i in 0..nr {
                let (idx, f) = svec(i, scalar);
                tri.push(idx, iv + k, -f * h[(i, k)]);
            }
        }
        for (m, &(a, c)) in self.mbar_index.iter().enumerate() {
            // F S += H[:, a] (Gz S)[c, :]
            for i in 0..nr {
                let hi = h[(i, a)];
                if hi == 0.0 {
                    continue;
                }
                for col in 0..nd {
                    let g = gzs[(c, col)];
                    if g != 0.0 {
                        let (idx, f) = svec(i, dblock + col);
                        tri.push(idx, im + m, -f * hi * g);
                    }
                }
            }
        }
        for bi in 0..2 * n {
            for l in 0..2 {
                let d = dblock + 2 * bi + l;
                tri.push(svec(d, d).0, it + bi, -1.0);
            }
            tri.push(svec(scalar, scalar).0, it + bi, 1.0);
        }
        tri.push(svec(scalar, scalar).0, ig, -1.0);
        b_psd
    }

    /// The robust input box's rows from `row` on: +-v_a + sum_b t_ab <= u_max (rows a = 0, 1
    /// have no feedback). Returns the next row.
    fn input_box_rows(
        &self,
        u_max: f64,
        tri: &mut Triplets,
        bvec: &mut Vec<f64>,
        mut row: usize,
    ) -> usize {
        let (n, iv) = (self.n, self.iv);
        for a in 0..2 * n {
            for sign in [1.0, -1.0] {
                tri.push(row, iv + a, sign);
                for bi in 0..2 * n {
                    if let Some(t) = self.aux_of(a, bi) {
                        tri.push(row, t, 1.0);
                    }
                }
                bvec.push(u_max);
                row += 1;
            }
        }
        row
    }

    /// The SOCs' rows from `row` on, (t_ab, S_b' (Gz row ...)) : t_ab >= |sum_c Mbar[a, c] (Gz
    /// S)[c, block b]|. Returns the next row and the number of cones.
    fn soc_rows(
        &self,
        gzs: &DMatrix<f64>,
        tri: &mut Triplets,
        bvec: &mut Vec<f64>,
        mut row: usize,
    ) -> (usize, usize) {
        let (n, im, ia) = (self.n, self.im, self.ia);
        let mut socs = 0;
        for &a in &self.aux_rows {
            for bi in 0..2 * n {
                let t = self.aux_of(a, bi).unwrap_or(ia);
                tri.push(row, t, -1.0);
                bvec.push(0.0);
                for l in 0..2 {
                    for (m, &(ma, c)) in self.mbar_index.iter().enumerate() {
                        if ma == a {
                            tri.push(row + 1 + l, im + m, -gzs[(c, 2 * bi + l)]);
                        }
                    }
                    bvec.push(0.0);
                }
                row += 3;
                socs += 1;
            }
        }
        (row, socs)
    }
}

impl MinimaxExact {
    /// Builds the controller of `problem` with the input bound and Clarabel's time limit.
    pub fn new(
        problem: &MinimaxProblem<'_>,
        u_max: f64,
        time_limit_s: f64,
    ) -> Result<Self, MpcError> {
        let n = problem.n;
        if n > stack_config::MAX_EXACT_HORIZON {
            return Err(MpcError::Setup(format!(
                "minimax-exact: horizon {n}: expected 1..={} (its Newton matrix has side about 2 N^2)",
                stack_config::MAX_EXACT_HORIZON
            )));
        }
        // Open loop (K = 0): u = v, so the residual maps are G0, H = Ev, and e0.
        let pred = problem.prediction(&DMatrix::zeros(2, 2), false);
        let mut gz = pred.xd.clone();
        for k in 0..n {
            for l in 0..2 {
                gz[(2 * k + l, 2 * n + 2 * k + l)] += 1.0;
            }
        }
        let s_blocks = inverse_sqrt_blocks(&problem.disturbance_blocks())?;
        let ipm = ExactIpm::new(
            &pred,
            &block_diagonal(&s_blocks),
            &gz,
            u_max,
            IpmSettings::default(),
        );
        Ok(Self {
            pred,
            gz,
            s_blocks,
            n,
            u_max,
            time_limit_s,
            problem: None,
            path: ExactPath::Barrier,
            ipm,
            guide: None,
        })
    }

    /// The conic problem with a zero e(v) column (the only part that depends on x0 and r).
    fn build(&self) -> Problem {
        let n = self.n;
        let lay = Layout::new(n);
        // Scaled maps: G0 S and Gz S.
        let s_mat = block_diagonal(&self.s_blocks);
        let g0s = &self.pred.g * &s_mat;
        let gzs = &self.gz * &s_mat;
        let h = &self.pred.ev; // 4N x 2N

        let mut tri = Triplets::new();
        // The rows: the PSD cone, the robust input box, the SOCs.
        let mut bvec = lay.psd_rows(&g0s, &gzs, h, &mut tri);
        let row = bvec.len();
        let row = lay.input_box_rows(self.u_max, &mut tri, &mut bvec, row);
        let n_box = 4 * n;
        let (row, socs) = lay.soc_rows(&gzs, &mut tri, &mut bvec, row);
        let a_csc = CscMatrix::new_from_triplets(row, lay.nvar, tri.rows, tri.cols, tri.vals);
        let (p, q) = self.objective(&lay, h, &gzs);
        let mut cones = vec![
            SupportedConeT::PSDTriangleConeT(lay.side),
            SupportedConeT::NonnegativeConeT(n_box),
        ];
        cones.extend((0..socs).map(|_| SupportedConeT::SecondOrderConeT(3)));
        let e_column = (0..lay.nr).map(|i| svec(i, lay.scalar)).collect();
        Problem {
            a: a_csc,
            p,
            q,
            b: bvec,
            cones,
            e_column,
            layout: lay,
        }
    }

    /// The objective of the conic problem: gamma plus the tie-break, (P, q) with the tie-break's
    /// step-dependent linear part left zero.
    fn objective(
        &self,
        lay: &Layout,
        h: &DMatrix<f64>,
        gzs: &DMatrix<f64>,
    ) -> (CscMatrix<f64>, Vec<f64>) {
        let n = self.n;
        let (iv, im, ig, nvar) = (lay.iv, lay.im, lay.ig, lay.nvar);
        // The tie-break eps (|e(v)|^2 + |H Mbar Gz S|_F^2) of the specialised solver, the same
        // problem: 0.5 x'Px with P_vv = 2 eps H'H, P_MM = 2 eps (H'H)_aa' (GzS GzS')_cc' (upper
        // triangle); its linear part 2 eps H'e0 depends on the step (see `q_of`).
        let eps = self.ipm.tie_break();
        let kappa = if self.guide.is_some() {
            exact_ipm::GUIDE_FEEDBACK_WEIGHT
        } else {
            1.0
        };
        let hth = h.transpose() * h;
        let ggt = gzs * gzs.transpose();
        let mut pt = Triplets::new();
        for j in 0..2 * n {
            for i in 0..=j {
                pt.push(iv + i, iv + j, 2.0 * eps * hth[(i, j)]);
            }
        }
        for (m2, &(a2, c2)) in lay.mbar_index.iter().enumerate() {
            for (m1, &(a1, c1)) in lay.mbar_index.iter().enumerate().take(m2 + 1) {
                pt.push(
                    im + m1,
                    im + m2,
                    2.0 * eps * kappa * hth[(a1, a2)] * ggt[(c1, c2)],
                );
            }
        }
        let p = CscMatrix::new_from_triplets(nvar, nvar, pt.rows, pt.cols, pt.vals);
        let mut q = vec![0.0; nvar];
        q[ig] = 1.0;
        (p, q)
    }

    /// The solver of [`MinimaxExact::solve`] and the tie-breaking weight eps of both paths (0:
    /// none), set before the first step. The default, which the loop uses, is the barrier path
    /// with eps = 1e-6 (`exact_ipm::Settings`).
    pub fn with_path(mut self, path: ExactPath, tie_break: f64) -> Self {
        self.path = path;
        self.ipm.set_tie_break(tie_break);
        self.problem = None;
        self
    }

    /// Breaks the tie toward the plan of `guide`, the fixed-gain minimax controller (`minimax-rt`)
    /// of the same problem: the tie-break becomes eps (|H (v - v_rt)|^2 + |H Mbar Gz S|_F^2), so
    /// among the minimax-optimal policies the one whose plan is nearest the fixed-gain plan. Where
    /// the fixed-gain policy is itself optimal (the input bound inactive: it lies inside the
    /// disturbance-feedback family), that is its plan; where the bound is active the plan departs
    /// from it only as far as the lower gamma needs. This is what makes the predicted inputs good
    /// virtual samples for the interpolating DAC (docs/studies/minimax.md): the
    /// nominal-cost tie-break's tails do not match the next step's first input. Without a guide
    /// the tie-break is the plan's nominal cost; when the guide fails (or does not fit the
    /// horizon), the plan's nominal cost with the guide's feedback weight, on both paths.
    pub fn with_guide(mut self, guide: MinimaxRt) -> Self {
        self.guide = Some(Box::new(guide));
        self.problem = None;
        self
    }

    /// The guide's plan (2N), if there is a guide and it solves.
    fn guide_plan(&self, x0: &[f64], refs: &[Vec<f64>]) -> Option<DVector<f64>> {
        let sol = self.guide.as_ref()?.solve(x0, refs).ok()?;
        let flat: Vec<f64> = sol.u.iter().flatten().copied().collect();
        (flat.len() == 2 * self.n).then(|| DVector::from_vec(flat))
    }

    /// Solves one step on the configured path; on [`ExactPath::Barrier`] with the specialised
    /// interior-point solver ([`super::exact_ipm`]) and, if it does not converge, on Clarabel
    /// (status `AlmostSolved` marks that fallback).
    pub fn solve_detailed(
        &mut self,
        x0: &[f64],
        refs: &[Vec<f64>],
    ) -> Result<(Solution, ExactDetail), MpcError> {
        match self.path {
            ExactPath::Clarabel => self.solve_clarabel_detailed(x0, refs),
            ExactPath::Barrier => self.solve_barrier_detailed(x0, refs),
        }
    }

    /// Solves one step with the specialised interior-point solver ([`super::exact_ipm`]); if it
    /// does not converge, on Clarabel (status `AlmostSolved` marks that fallback).
    pub fn solve_barrier_detailed(
        &mut self,
        x0: &[f64],
        refs: &[Vec<f64>],
    ) -> Result<(Solution, ExactDetail), MpcError> {
        let started = Instant::now();
        super::check_step_inputs(x0, refs, self.n)?;
        let e0 = self.pred.e0(x0, refs);
        let plan = self.guide_plan(x0, refs);
        let ipm_result = if self.guide.is_some() {
            self.ipm.solve_toward(&e0, plan.as_ref())
        } else {
            self.ipm.solve(&e0)
        };
        let r = match ipm_result {
            Ok(r) => r,
            // The IPM does not converge on every problem (an active input bound at N = 10 can
            // stall in its damped phase): the reference path answers, and says so in its status.
            Err(_) => {
                let (mut sol, det) = self.clarabel_step(x0, refs, plan.as_ref())?;
                sol.status = SolveStatus::AlmostSolved;
                sol.solve_time_s = started.elapsed().as_secs_f64();
                return Ok((sol, det));
            }
        };
        let sol = exact_ipm::solution(&self.pred, x0, &e0, &r, started);
        Ok((
            sol,
            ExactDetail {
                v: r.v,
                mbar: r.mbar,
                tau: r.tau,
            },
        ))
    }

    /// Solves one step on Clarabel's PSD cone (the reference path, the same problem with the same
    /// tie-break). The problem data are built at the first step; later steps only refill b and
    /// the tie-break's linear term (x0 and the references enter the LMI's e(v) column alone).
    pub fn solve_clarabel_detailed(
        &mut self,
        x0: &[f64],
        refs: &[Vec<f64>],
    ) -> Result<(Solution, ExactDetail), MpcError> {
        let plan = self.guide_plan(x0, refs);
        self.clarabel_step(x0, refs, plan.as_ref())
    }

    /// [`Self::solve_clarabel_detailed`] with the guide's plan of this step already solved.
    fn clarabel_step(
        &mut self,
        x0: &[f64],
        refs: &[Vec<f64>],
        plan: Option<&DVector<f64>>,
    ) -> Result<(Solution, ExactDetail), MpcError> {
        let n = self.n;
        super::check_step_inputs(x0, refs, n)?;
        if self.problem.is_none() {
            self.problem = Some(self.build());
        }
        let Some(pr) = self.problem.as_ref() else {
            unreachable!()
        };
        let e0 = self.pred.e0(x0, refs);
        let mut b = pr.b.clone();
        for (i, &(idx, f)) in pr.e_column.iter().enumerate() {
            b[idx] = f * e0[i];
        }
        // Chordal decomposition (it exploits the LMI's identity block, and is what keeps Clarabel
        // fast here) rules out Clarabel's in-place data updates, so each step builds the solver
        // from the cached problem data.
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .time_limit(self.time_limit_s)
            .tol_gap_abs(1e-9)
            .tol_gap_rel(1e-9)
            .tol_feas(1e-9)
            .max_iter(200)
            .build()
            .map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        let mut q = pr.q.clone();
        let hte = self.pred.ev.transpose() * self.ipm.tie_offset(&e0, plan);
        for k in 0..2 * n {
            q[pr.layout.iv + k] = 2.0 * self.ipm.tie_break() * hte[k];
        }
        let mut solver = DefaultSolver::new(&pr.p, &q, &pr.a, &b, &pr.cones, settings)
            .map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        solver.solve();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            other => return Err(MpcError::Solver(format!("{other:?}"))),
        };
        let lay = &pr.layout;
        let (iv, im, it, ig) = (lay.iv, lay.im, lay.it, lay.ig);
        let h = &self.pred.ev;
        let x = &sol.x;
        let v = DVector::from_column_slice(&x[iv..iv + 2 * n]);
        let mut mbar = DMatrix::zeros(2 * n, 2 * n);
        for (m, &(a, c)) in lay.mbar_index.iter().enumerate() {
            mbar[(a, c)] = x[im + m];
        }
        let tau = DVector::from_column_slice(&x[it..it + 2 * n]);
        let gamma = x[ig];
        let xs = &self.pred.xx * DVector::from_column_slice(x0) + &self.pred.xv * &v;
        let e = &e0 + h * &v;
        let solution = Solution {
            u: v.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            x: xs.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            cost: e.norm_squared(),
            gamma,
            status,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
        };
        Ok((solution, ExactDetail { v, mbar, tau }))
    }

    /// [`Self::solve_detailed`] without the extras.
    pub fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        self.solve_detailed(x0, refs).map(|(s, _)| s)
    }

    /// [`Self::solve_barrier_detailed`] without the extras.
    pub fn solve_barrier(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        self.solve_barrier_detailed(x0, refs).map(|(s, _)| s)
    }

    /// [`Self::solve_clarabel_detailed`] without the extras.
    pub fn solve_clarabel(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        self.solve_clarabel_detailed(x0, refs).map(|(s, _)| s)
    }

    /// The prediction maps (open loop).
    pub fn prediction(&self) -> &FeedbackPrediction {
        &self.pred
    }

    /// P_b^(-1/2) of every disturbance block.
    pub fn inverse_sqrt_blocks(&self) -> &[DMatrix<f64>] {
        &self.s_blocks
    }

    /// S = blkdiag(P_b^(-1/2)).
    pub fn s_matrix(&self) -> DMatrix<f64> {
        block_diagonal(&self.s_blocks)
    }

    /// d -> residuals with u = v (G0), v -> residuals (H), d -> innovations (Gz).
    pub fn maps(&self) -> (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>) {
        (&self.pred.g, &self.pred.ev, &self.gz)
    }
}

/// The default wheelchair's model (ZOH at 0.1 s), weights and bounds: (A, B, Q, R, P_w, P_eta),
/// for the tests of both solver paths.
#[cfg(test)]
pub(crate) fn default_problem() -> [DMatrix<f64>; 6] {
    let cfg = stack_config::default_wheelchair();
    let model = stack_model::linear::wheelchair_zoh(&cfg.model, 0.1);
    let (p_w, p_eta) = crate::planner::uncertainty(&cfg.mpc, &cfg.model).unwrap();
    let q = DMatrix::from_fn(2, 2, |i, j| cfg.mpc.q[i][j]);
    let r = DMatrix::from_fn(2, 2, |i, j| cfg.mpc.r[i][j]);
    [model.a, model.b, q, r, p_w, p_eta]
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_golden::matrix as mat;
    use stack_golden::minimax::Exact as Golden;

    /// gamma and u(k|k) against cvxpy (Clarabel, SCS, CVXOPT) on every case; the problem maps
    /// against the script's. (v beyond v_0 and Mbar are not unique, so they are not compared.)
    #[test]
    fn matches_cvxpy() {
        let g: Golden = stack_golden::load("minimax_exact.json");
        let (mut small, mut active, mut ipm_converged) = (0, 0, 0);
        for c in &g.cases {
            let (a, b, q, r) = (
                mat(&g.model.A),
                mat(&g.model.B),
                mat(&g.model.Q),
                mat(&g.model.R),
            );
            let (p_w, p_eta) = (mat(&c.Pw), mat(&c.Peta));
            let problem = MinimaxProblem::new(&a, &b, &q, &r, c.N, &p_w, &p_eta);
            let mut ctl = MinimaxExact::new(&problem, c.umax, 120.0).unwrap();
            let (g0, h, gz) = ctl.maps();
            assert!(
                (g0 - mat(&c.G0)).amax() < 1e-9 * mat(&c.G0).amax(),
                "{}: G0",
                c.label
            );
            assert!(
                (h - mat(&c.H)).amax() < 1e-9 * mat(&c.H).amax(),
                "{}: H",
                c.label
            );
            assert!((gz - mat(&c.Gzeta)).amax() < 1e-9, "{}: Gzeta", c.label);
            // Both paths: the specialised IPM (the default) and Clarabel (the reference).
            let e0 = ctl.prediction().e0(&c.x0, &c.r);
            ipm_converged += ctl.ipm.solve(&e0).is_ok() as usize;
            let ipm = ctl.solve(&c.x0, &c.r).unwrap();
            let clarabel = ctl.solve_clarabel(&c.x0, &c.r).unwrap();
            for (path, s) in [("ipm", &ipm), ("clarabel", &clarabel)] {
                assert!(
                    (s.gamma - c.gamma).abs() <= 1e-5 * c.gamma,
                    "{} {path}: gamma {} vs {}",
                    c.label,
                    s.gamma,
                    c.gamma
                );
                let scale = c.u0.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for i in 0..2 {
                    // u0 and gamma are unique without the tie-break (the script pins u0 across its
                    // solvers to ~4e-4; these solves agree with the recorded one to 1e-5).
                    assert!(
                        (s.u[0][i] - c.u0[i]).abs() <= 1e-5 * scale,
                        "{} {path}: u0[{i}] {} vs {}",
                        c.label,
                        s.u[0][i],
                        c.u0[i]
                    );
                }
            }
            small += (c.N <= 5) as usize;
            active += c.any_active as usize;
        }
        assert!(small >= 5 && active >= 2);
        // The IPM itself converges on all but the N = 10 active case (which falls back).
        assert!(
            ipm_converged >= g.cases.len() - 1,
            "IPM converged on {ipm_converged}"
        );
    }

    /// Reusing the cached problem across steps (only b refilled) gives the same answers as fresh
    /// controllers.
    #[test]
    fn reused_solver_equals_fresh_solves() {
        let [a, b, q, r, p_w, p_eta] = default_problem();
        let problem = MinimaxProblem::new(&a, &b, &q, &r, 4, &p_w, &p_eta);
        let make = || MinimaxExact::new(&problem, 30.0, 60.0).unwrap();
        let mut reused = make();
        for (x0, rf) in [
            ([0.0, 0.0], [1.0, 0.0]),
            ([0.7, 0.2], [1.0, -0.4]),
            ([1.0, 0.0], [0.5, 0.9]),
        ] {
            let refs = vec![rf.to_vec(); 4];
            let a = reused.solve_clarabel(&x0, &refs).unwrap();
            let b = make().solve_clarabel(&x0, &refs).unwrap();
            assert!(
                (a.gamma - b.gamma).abs() <= 1e-7 * b.gamma,
                "{} vs {}",
                a.gamma,
                b.gamma
            );
        }
        assert!(reused.problem.is_some(), "the problem data are cached");
    }
}
