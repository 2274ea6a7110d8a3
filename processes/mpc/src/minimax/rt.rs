//! `minimax-rt`: the S-procedure SDP of seed 000 §4 under a fixed pre-stabilising output feedback
//! u_j = -K y_j + v_j, solved by a barrier Newton method specialised to its single LMI.
//!
//! The worst-case cost over admissible d is certified by the LMI of seed 000 eq. (26) (S-procedure,
//! eqs. 13-25, then the Schur complement), here with the fixed gain K in place of the seed's F:
//!
//! ```text
//! [[ D(tau) - G'G,  -G'e(v)                ],
//!  [ -e(v)'G,        gamma - sum(tau) - s  ]]  >= 0,   s >= |e(v)|^2,   tau >= 0,
//! ```
//!
//! with D(tau) = blkdiag(tau_b P_b). Eliminating gamma and s through the Schur complement gives
//! the smooth convex problem: minimise over (tau, v) with S(tau) = D(tau) - G'G > 0
//!
//! ```text
//! f(tau, v) = sum(tau) + |e(v)|^2 + c' S(tau)^{-1} c,   c = G' e(v),
//! ```
//!
//! and gamma = f at the solution satisfies the LMI with equality in its Schur complement, so every
//! iterate is a valid certificate and the optimum is the SDP's. The robust input bound
//! |u_ji| <= u_max for every admissible d is exact as |unom_ji(v)| <= u_max - t_ji, with t_ji the
//! worst case of the disturbance's effect on u_ji computed offline.
//!
//! The solver works in the coordinates d_b = P_b^(-1/2) d~_b, where every block of D(tau) is
//! tau_b I (a congruence: the same f, the same certificate). Each Newton step costs one Cholesky
//! factorisation of the 4N x 4N matrix S, the inverse from that factor and dense products of the
//! same size, all on preallocated column-major buffers ([`crate::dense`]). The barrier stops
//! when its duality-gap bound is below `Settings::rel_gap` of gamma (1e-9: what the golden
//! agreement of 1e-5 needs, with margin); gamma is a valid certificate at every iterate.
//!
//! The barrier follows the central path with an adaptive growth of t (faster while each stage
//! centres in two Newton steps or fewer) and a predictor step along the path's tangent after
//! each increase, computed from the factorisation of the last Newton step and scaled for a path
//! that is affine in 1 / t; centring between two increases stops loosely, the last one runs to
//! rounding. Damped Newton steps start at twice the self-concordant step 1 / (1 + lambda).
//! The kernels accumulate register tiles of two or four vectors by four columns and run the widest
//! build the CPU has: AVX-512, AVX2 + FMA or portable ([`crate::dense`]). Loads and stores, not
//! arithmetic, bound 4 x 4 blocks and column axpys (an AVX2 form of the axpy kernels
//! gains nothing); the tiles halve the loads per multiply-add.
//!
//! Warm starts from the previous step's shifted (tau, v) are not used: along the default
//! scenario's closed loop they need as many Newton steps as a cold start (the shifted
//! point is far from the new problem's central path in the barrier's metric).

use super::Problem;
use super::dare::lqr;
use super::prediction::{FeedbackPrediction, inverse_sqrt_blocks, worst_case};
use crate::dense;
use crate::{MpcError, Solution};
use nalgebra::{DMatrix, DVector};
use stack_ipc::SolveStatus;

/// Solver tuning.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Stop when the barrier's duality-gap bound nu / t is below `rel_gap * max(1, f)`.
    pub rel_gap: f64,
    /// Barrier parameter growth per outer iteration.
    pub mu: f64,
    /// Newton iterations allowed in total.
    pub max_newton: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rel_gap: 1e-9,
            mu: 20.0,
            max_newton: 400,
        }
    }
}

/// The minimax-rt controller of one horizon.
#[derive(Debug, Clone)]
pub struct MinimaxRt {
    pred: FeedbackPrediction,
    /// Pre-stabilising gain K (LQR of the nominal model).
    pub k: DMatrix<f64>,
    /// G~ = G blkdiag(P_b^(-1/2)): the disturbance map in normalised coordinates.
    g_norm: DMatrix<f64>,
    /// Number of multipliers (disturbance blocks of two).
    nb: usize,
    /// G~'G~ (4N x 4N), column-major.
    h: Vec<f64>,
    /// G~' Ev (4N x 2N), column-major.
    m: Vec<f64>,
    /// Its transpose Ev' G~ (2N x 4N).
    mt: Vec<f64>,
    /// Ev' Ev (2N x 2N).
    evtev: Vec<f64>,
    /// Ev (4N x 2N), column-major.
    ev: Vec<f64>,
    /// The input map of v, Uv (2N x 2N), column-major.
    uv: Vec<f64>,
    /// Its transpose.
    uvt: Vec<f64>,
    /// lambda_max(G~'G~): the cold start's multipliers are 2 lambda + 1.
    lambda_max: f64,
    /// Offline tightening t_ji of the input bound (stacked like u).
    pub tightening: DVector<f64>,
    u_max: f64,
    settings: Settings,
}

/// The extra outputs of a minimax-rt solve.
#[derive(Debug, Clone)]
pub struct RtDetail {
    /// S-procedure multipliers tau (N w blocks, then N eta blocks).
    pub tau: DVector<f64>,
    /// The feed-forward part v.
    pub v: DVector<f64>,
    /// Nominal cost |e(v)|^2.
    pub nominal_cost: f64,
    /// The barrier parameter t at the end (the duality-gap bound is nu / t).
    pub t: f64,
}

/// Centering between two increases of t stops below this Newton decrement (the last one runs to
/// rounding).
const CENTRE_LOOSE: f64 = 0.25;
/// The first damped Newton trial is `DAMPING / (1 + sqrt(decrement))` (capped at 1): the
/// self-concordant step 1 / (1 + lambda) lengthened twofold; starting at 1 and halving needed
/// about four evaluations of phi per Newton step far from the path.
const DAMPING: f64 = 2.0;
/// The cold start's t is this multiple of nu / f0 (fewer slow early stages where f still falls
/// steeply).
const T0_SCALE: f64 = 10.0;
/// The end of a barrier run.
struct Run {
    tau: DVector<f64>,
    v: DVector<f64>,
    t: f64,
    newton: u32,
}

/// Where a barrier run starts.
struct Start {
    tau: DVector<f64>,
    v: DVector<f64>,
    t: f64,
    budget: u32,
}

/// The data of one step that do not change during its solve.
struct StepData {
    e0: Vec<f64>,
    c0: Vec<f64>,
    u0nom: Vec<f64>,
    limit: Vec<f64>,
}

/// Preallocated buffers of one solve.
struct Work {
    /// S, then its Cholesky factor (m x m).
    s: Vec<f64>,
    /// S^{-1} (m x m).
    w: Vec<f64>,
    tmp: Vec<f64>,
    /// S^{-1} G~'Ev (m x nv).
    y: Vec<f64>,
    e: Vec<f64>,
    c: Vec<f64>,
    g: Vec<f64>,
    unom: Vec<f64>,
    sp: Vec<f64>,
    sm: Vec<f64>,
    grad: Vec<f64>,
    /// The gradient of f alone (grad = t gf + the barrier's).
    gf: Vec<f64>,
    /// The central path's tangent dx/dt = -H^{-1} gf.
    tangent: Vec<f64>,
    hess: Vec<f64>,
    factor: Vec<f64>,
    step: Vec<f64>,
    /// nv x nv scratch.
    vv: Vec<f64>,
    /// m scratch: the per-row terms of one column of the Hessian's tau block.
    pairs: Vec<f64>,
    /// 2N x nv scratch.
    du: Vec<f64>,
    /// Uv' diag(1/sp^2 + 1/sm^2) Uv (nv x nv).
    lin: Vec<f64>,
    nvec: Vec<f64>,
}

impl Work {
    fn new(m: usize, nv: usize, nres: usize, nz: usize) -> Self {
        Self {
            s: vec![0.0; m * m],
            w: vec![0.0; m * m],
            tmp: vec![0.0; m * m],
            y: vec![0.0; m * nv],
            e: vec![0.0; nres],
            c: vec![0.0; m],
            g: vec![0.0; m],
            unom: vec![0.0; nv],
            sp: vec![0.0; nv],
            sm: vec![0.0; nv],
            grad: vec![0.0; nz],
            gf: vec![0.0; nz],
            tangent: vec![0.0; nz],
            hess: vec![0.0; nz * nz],
            factor: vec![0.0; nz * nz],
            step: vec![0.0; nz],
            vv: vec![0.0; nv * nv],
            pairs: vec![0.0; m],
            du: vec![0.0; nv * nv],
            lin: vec![0.0; nv * nv],
            nvec: vec![0.0; nv],
        }
    }
}

/// The iterate of a barrier run: the point x = (tau, v), a trial buffer of its size, the barrier
/// parameter t, f and phi_t at x, and the Newton steps so far.
struct PathPoint {
    x: Vec<f64>,
    trial: Vec<f64>,
    t: f64,
    value: Value,
    newton: u32,
}

/// f and the barrier function at a point.
#[derive(Clone, Copy)]
struct Value {
    f: f64,
    phi: f64,
}

impl MinimaxRt {
    /// Builds the controller: LQR gain, prediction maps, Gram matrices, tightening; optionally
    /// with the state-estimate ellipsoid `p_e` of seed 000 §7: the measured x(k) is an estimate
    /// and the true state lies in x(k) + {e : e' P_e e <= 1}; e becomes one more disturbance
    /// block with its own multiplier.
    pub fn new(
        problem: &Problem<'_>,
        p_e: Option<&DMatrix<f64>>,
        u_max: f64,
        settings: Settings,
    ) -> Result<Self, MpcError> {
        let n = problem.n;
        let (_, k) = lqr(problem.a, problem.b, problem.q, problem.r).ok_or_else(|| {
            MpcError::Setup("LQR gain: Riccati iteration did not converge".into())
        })?;
        let pred = problem.prediction(&k, p_e.is_some());
        let mut blocks = problem.disturbance_blocks();
        if let Some(pe) = p_e {
            blocks.push(pe.clone());
        }
        if blocks.iter().any(|p| p.shape() != (2, 2)) {
            return Err(MpcError::Setup(
                "the disturbance bounds (P_w, P_eta, P_e) must be 2 x 2".into(),
            ));
        }
        let inv_sqrt = inverse_sqrt_blocks(&blocks)?;
        let tightening = DVector::from_iterator(
            2 * n,
            (0..2 * n).map(|row| worst_case(pred.ud.row(row).transpose().as_slice(), &inv_sqrt)),
        );
        if let Some(t) = tightening.iter().find(|&&t| t >= u_max) {
            return Err(MpcError::Setup(format!(
                "the disturbance bound alone needs {t:.3} N m of the {u_max} N m input bound: no robust input is feasible"
            )));
        }
        let nb = blocks.len();
        let mut g_norm = pred.g.clone();
        for (i, s) in inv_sqrt.iter().enumerate() {
            let cols = pred.g.columns(2 * i, 2) * s;
            g_norm.columns_mut(2 * i, 2).copy_from(&cols);
        }
        let h = g_norm.transpose() * &g_norm;
        let lambda_max = h.clone().symmetric_eigenvalues().max();
        let m = g_norm.transpose() * &pred.ev;
        let evtev = pred.ev.transpose() * &pred.ev;
        Ok(Self {
            k,
            nb,
            h: dense::from_nalgebra(&h),
            m: dense::from_nalgebra(&m),
            mt: dense::from_nalgebra(&m.transpose()),
            evtev: dense::from_nalgebra(&evtev),
            ev: dense::from_nalgebra(&pred.ev),
            uv: dense::from_nalgebra(&pred.uv),
            uvt: dense::from_nalgebra(&pred.uv.transpose()),
            g_norm,
            pred,
            lambda_max,
            tightening,
            u_max,
            settings,
        })
    }

    /// The prediction maps.
    pub fn prediction(&self) -> &FeedbackPrediction {
        &self.pred
    }

    /// The solver's settings.
    pub fn settings(&self) -> Settings {
        self.settings
    }

    fn step_data(&self, x0: &[f64], refs: &[Vec<f64>]) -> StepData {
        let e0 = self.pred.e0(x0, refs);
        let c0 = self.g_norm.transpose() * &e0;
        let u0nom = &self.pred.ux * DVector::from_column_slice(x0);
        StepData {
            e0: e0.as_slice().to_vec(),
            c0: c0.as_slice().to_vec(),
            u0nom: u0nom.as_slice().to_vec(),
            limit: self.tightening.iter().map(|t| self.u_max - t).collect(),
        }
    }

    fn nu_barrier(&self) -> f64 {
        // logdet of order 2 nb plus 4N linear constraints.
        (2 * self.nb + 2 * self.pred.uv.nrows()) as f64
    }

    /// f and phi_t at (tau, v), leaving S's Cholesky factor, e, c, g = S^{-1} c and the slacks in
    /// `w`; None outside the strictly feasible set.
    fn value(&self, k: &StepData, w: &mut Work, tau: &[f64], v: &[f64], t: f64) -> Option<Value> {
        let m = 2 * self.nb;
        let nv = v.len();
        let nres = k.e0.len();
        for (x, h) in w.s.iter_mut().zip(&self.h) {
            *x = -h;
        }
        for (i, ti) in tau.iter().enumerate() {
            if !(*ti > 0.0) {
                return None;
            }
            w.s[2 * i + 2 * i * m] += ti;
            w.s[2 * i + 1 + (2 * i + 1) * m] += ti;
        }
        if !dense::cholesky(&mut w.s, m) {
            return None;
        }
        dense::gemv(&self.uv, nv, nv, v, &mut w.unom);
        let mut barrier_lin = 0.0;
        for i in 0..nv {
            let u = w.unom[i] + k.u0nom[i];
            w.unom[i] = u;
            w.sp[i] = k.limit[i] - u;
            w.sm[i] = k.limit[i] + u;
            if !(w.sp[i] > 0.0 && w.sm[i] > 0.0) {
                return None;
            }
            barrier_lin += w.sp[i].ln() + w.sm[i].ln();
        }
        dense::gemv(&self.ev, nres, nv, v, &mut w.e);
        dense::axpy(1.0, &k.e0, &mut w.e);
        dense::gemv(&self.m, m, nv, v, &mut w.c);
        dense::axpy(1.0, &k.c0, &mut w.c);
        w.g.copy_from_slice(&w.c);
        dense::solve_cholesky(&w.s, m, &mut w.g);
        let f = tau.iter().sum::<f64>() + dense::dot(&w.e, &w.e) + dense::dot(&w.c, &w.g);
        let phi = t * f - dense::logdet_cholesky(&w.s, m) - barrier_lin;
        (f.is_finite() && phi.is_finite()).then_some(Value { f, phi })
    }

    /// Gradient and Hessian of phi_t at the point of the last [`Self::value`] call.
    fn derivatives(&self, w: &mut Work, nv: usize, t: f64) {
        let nb = self.nb;
        let m = 2 * nb;
        let nz = nb + nv;
        let nres = w.e.len();
        dense::inverse_cholesky(&w.s, m, &mut w.tmp, &mut w.w);
        let (sinv, g) = (&w.w, &w.g);
        for i in 0..nb {
            let (a, b) = (2 * i, 2 * i + 1);
            w.gf[i] = 1.0 - g[a] * g[a] - g[b] * g[b];
            w.grad[i] = t * w.gf[i] - sinv[a + a * m] - sinv[b + b * m];
        }
        // Column j of the tau block: H_ij = 2t g_i' W_ij g_j + |W_ij|_F^2 over the 2 x 2 blocks
        // W_ij of S^{-1}, from one pass down the block's two columns of S^{-1} (u_r for each row
        // r, then the sum of each block's pair).
        for j in 0..nb {
            let (c, d) = (2 * j, 2 * j + 1);
            let (wc, wd) = (&sinv[c * m..c * m + m], &sinv[d * m..d * m + m]);
            let (gc, gd) = (g[c], g[d]);
            for (r, u) in w.pairs.iter_mut().enumerate() {
                let (x, y) = (wc[r], wd[r]);
                *u = 2.0 * t * g[r] * (x * gc + y * gd) + x * x + y * y;
            }
            for (i, h) in w.hess[j * nz..j * nz + nb].iter_mut().enumerate() {
                *h = w.pairs[2 * i] + w.pairs[2 * i + 1];
            }
        }
        // Y = S^{-1} G~'Ev.
        dense::gemm(&w.w, m, m, &self.m, nv, &mut w.y);
        // Gradient in v: 2t (Ev'e + M'g) + Uv' (1/sp - 1/sm).
        dense::gemv_t(&self.ev, nres, nv, &w.e, &mut w.nvec);
        for i in 0..nv {
            let mg = dense::dot(&self.m[i * m..(i + 1) * m], &w.g);
            w.gf[nb + i] = 2.0 * (w.nvec[i] + mg);
            w.grad[nb + i] = t * w.gf[nb + i];
        }
        for i in 0..nv {
            w.nvec[i] = 1.0 / w.sp[i] - 1.0 / w.sm[i];
        }
        for i in 0..nv {
            w.grad[nb + i] += dense::dot(&self.uv[i * nv..(i + 1) * nv], &w.nvec);
        }
        // Hessian in v: 2t (Ev'Ev + M'S^{-1}M) + Uv' diag(1/sp^2 + 1/sm^2) Uv.
        dense::gemm_symmetric(&self.mt, nv, m, &w.y, &mut w.vv);
        for i in 0..nv {
            w.nvec[i] = 1.0 / (w.sp[i] * w.sp[i]) + 1.0 / (w.sm[i] * w.sm[i]);
        }
        for j in 0..nv {
            for i in 0..nv {
                w.du[i + j * nv] = self.uv[i + j * nv] * w.nvec[i];
            }
        }
        dense::gemm_symmetric(&self.uvt, nv, nv, &w.du, &mut w.lin);
        for j in 0..nv {
            for i in 0..=j {
                let lin = w.lin[i + j * nv];
                let hv = 2.0 * t * (self.evtev[i + j * nv] + w.vv[i + j * nv]) + lin;
                w.hess[(nb + i) + (nb + j) * nz] = hv;
                w.hess[(nb + j) + (nb + i) * nz] = hv;
            }
        }
        // Cross terms: -2t M' S^{-1}[:, block j] g_j = -2t (Y rows of block j)' g_j.
        // This function's own loops (the tau block, Uv' diag Uv's scaling, the v block, the
        // cross terms), for the benchmark's flop rate.
        dense::flops::add(
            dense::flops::Kernel::Other,
            (9 * nb * m + nv * nv + 2 * nv * (nv + 1) + 5 * nv * nb) as f64,
        );
        for i in 0..nv {
            let yi = &w.y[i * m..(i + 1) * m];
            for j in 0..nb {
                let (a, b) = (2 * j, 2 * j + 1);
                let hvt = -2.0 * t * (yi[a] * g[a] + yi[b] * g[b]);
                w.hess[(nb + i) + j * nz] = hvt;
                w.hess[j + (nb + i) * nz] = hvt;
            }
        }
    }

    /// The Newton step -H^{-1} grad into `w.step`, and the decrement grad' H^{-1} grad.
    fn newton_step(w: &mut Work, nz: usize) -> Option<f64> {
        let scale = (0..nz)
            .map(|i| w.hess[i + i * nz].abs())
            .fold(0.0, f64::max);
        let mut shift = 0.0;
        for _ in 0..4 {
            w.factor.copy_from_slice(&w.hess);
            for i in 0..nz {
                w.factor[i + i * nz] += shift;
            }
            if dense::cholesky(&mut w.factor, nz) {
                for i in 0..nz {
                    w.step[i] = -w.grad[i];
                }
                dense::solve_cholesky(&w.factor, nz, &mut w.step);
                let dec = -dense::dot(&w.grad, &w.step);
                return dec.is_finite().then_some(dec);
            }
            // Rounding made H indefinite: regularise slightly.
            shift = if shift == 0.0 {
                1e-12 * scale
            } else {
                shift * 1e3
            };
        }
        None
    }

    /// The barrier method from `start`, or None if the start is infeasible or the run does not
    /// meet the gap within its budget.
    ///
    /// Path following: at each t, damped Newton centres phi_t loosely (decrement below
    /// `CENTRE_LOOSE`), and tightly (to rounding) once nu / t meets the gap; then t grows by `mu`
    /// and the point moves along the central path's tangent dx/dt = -H^{-1} grad f (from the
    /// factorisation of the last Newton step) as far as it stays feasible and lowers phi at the
    /// new t.
    fn barrier(&self, k: &StepData, w: &mut Work, start: Start) -> Option<Run> {
        let nb = self.nb;
        let nv = start.v.len();
        let nu = self.nu_barrier();
        let x: Vec<f64> = start.tau.iter().chain(start.v.iter()).copied().collect();
        let trial = x.clone();
        let t = start.t;
        let value = self.value(k, w, &x[..nb], &x[nb..], t)?;
        let mut p = PathPoint {
            x,
            trial,
            t,
            value,
            newton: 0,
        };
        let mut tight = false;
        let mut mu = self.settings.mu;
        let mut stage_start = 0u32;
        loop {
            self.centre(k, w, &mut p, nv, tight, start.budget)?;
            if nu / p.t <= self.settings.rel_gap * p.value.f.abs().max(1.0) {
                if tight {
                    break;
                }
                tight = true;
                continue;
            }
            // Adaptive growth: a stage that centred in two Newton steps or fewer lets t grow
            // faster; a slow one slows it down again.
            let stage = p.newton - stage_start;
            stage_start = p.newton;
            if stage <= 2 {
                mu = (mu * 4.0).min(1e4);
            } else if stage >= 6 {
                mu = (mu / 4.0).max(self.settings.mu.min(4.0));
            }
            self.predict(k, w, &mut p, nv, mu)?;
        }
        Some(Run {
            tau: DVector::from_column_slice(&p.x[..nb]),
            v: DVector::from_column_slice(&p.x[nb..]),
            t: p.t,
            newton: p.newton,
        })
    }

    /// Centres `p` at its t by damped Newton on phi_t: to a decrement below `CENTRE_LOOSE`, or
    /// to rounding if `tight`. None if the Newton `budget` runs out first, a step stalls far
    /// from the central path, or a factorisation fails.
    fn centre(
        &self,
        k: &StepData,
        w: &mut Work,
        p: &mut PathPoint,
        nv: usize,
        tight: bool,
        budget: u32,
    ) -> Option<()> {
        let nb = self.nb;
        let nz = nb + nv;
        let t = p.t;
        loop {
            self.derivatives(w, nv, t);
            let decrement = Self::newton_step(w, nz)?;
            p.newton += 1;
            // Below this the decrement is rounding noise of phi (of size t f 1e-16).
            let floor = 2e-10f64.max(1e-13 * t * p.value.f.abs());
            if decrement
                < if tight {
                    floor
                } else {
                    CENTRE_LOOSE.max(floor)
                }
            {
                break;
            }
            if p.newton >= budget {
                // Not centred: the gap bound nu / t would say nothing.
                return None;
            }
            match self.line_search(k, w, p, decrement) {
                Some(tv) => {
                    std::mem::swap(&mut p.x, &mut p.trial);
                    p.value = tv;
                }
                None if decrement > CENTRE_LOOSE.max(floor) => {
                    // A stall far from the central path (a start far off it): nu / t
                    // bounds the gap only near the path, so this run has no certificate
                    // of optimality.
                    return None;
                }
                None => {
                    // No progress possible at this t: numerically centred. Restore the
                    // factorisation of the current point for the next derivatives.
                    p.value = self.value(k, w, &p.x[..nb], &p.x[nb..], t)?;
                    self.derivatives(w, nv, t);
                    Self::newton_step(w, nz)?;
                    break;
                }
            }
        }
        Some(())
    }

    /// The damped Newton step's backtracking search from `p.x` along `w.step` with Newton
    /// decrement `decrement`: f and phi_t at the first trial point (left in `p.trial`) where
    /// phi_t falls enough, or None once the step is below 1e-6.
    fn line_search(
        &self,
        k: &StepData,
        w: &mut Work,
        p: &mut PathPoint,
        decrement: f64,
    ) -> Option<Value> {
        let nb = self.nb;
        let nz = p.x.len();
        let PathPoint {
            x, trial, t, value, ..
        } = p;
        let (t, value) = (*t, *value);
        let mut alpha = (DAMPING / (1.0 + decrement.sqrt())).min(1.0);
        loop {
            for i in 0..nz {
                trial[i] = x[i] + alpha * w.step[i];
            }
            if let Some(tv) = self.value(k, w, &trial[..nb], &trial[nb..], t)
                && tv.phi <= value.phi - 0.25 * alpha * decrement
            {
                break Some(tv);
            }
            alpha *= 0.5;
            if alpha < 1e-6 {
                break None;
            }
        }
    }

    /// Raises t to t `mu` and moves `p` along the central path's tangent as far as it stays
    /// feasible and lowers phi at the new t (`w.factor` holds H at `p` from the last Newton
    /// step). None if phi is undefined at `p` for the new t.
    fn predict(
        &self,
        k: &StepData,
        w: &mut Work,
        p: &mut PathPoint,
        nv: usize,
        mu: f64,
    ) -> Option<()> {
        let nb = self.nb;
        let nz = nb + nv;
        let PathPoint {
            x, trial, t, value, ..
        } = p;
        let t_next = *t * mu;
        // Predictor along the tangent; w.factor holds H at x from the last Newton step.
        let mut moved = false;
        for i in 0..nz {
            w.tangent[i] = -w.gf[i];
        }
        dense::solve_cholesky(&w.factor, nz, &mut w.tangent);
        // phi_t is linear in t: its value at x for t_next needs no new factorisation.
        let phi_here = value.phi + (t_next - *t) * value.f;
        // Along the path x(t) ~ x* + C / t, so the tangent's step to t_next is
        // t (1 - 1 / mu), not t_next - t (which overshoots by a factor of about mu).
        let mut s = *t * (1.0 - 1.0 / mu);
        for _ in 0..8 {
            for i in 0..nz {
                trial[i] = x[i] + s * w.tangent[i];
            }
            if let Some(tv) = self.value(k, w, &trial[..nb], &trial[nb..], t_next)
                && tv.phi < phi_here
            {
                std::mem::swap(x, trial);
                *value = tv;
                moved = true;
                break;
            }
            s *= 0.5;
        }
        *t = t_next;
        if !moved {
            *value = self.value(k, w, &x[..nb], &x[nb..], *t)?;
        }
        Some(())
    }

    /// The cold start: multipliers 2 lambda_max(G~'G~) + 1 (S > (lambda + 1) I), v with
    /// unom(v) = 0.
    fn cold_start(&self, k: &StepData, w: &mut Work) -> Result<Start, MpcError> {
        let tau = DVector::from_element(self.nb, 2.0 * self.lambda_max + 1.0);
        let v = self
            .pred
            .uv
            .clone()
            .lu()
            .solve(&(-DVector::from_column_slice(&k.u0nom)))
            .ok_or_else(|| MpcError::Setup("input map not invertible".into()))?;
        let f0 = self
            .value(k, w, tau.as_slice(), v.as_slice(), 1.0)
            .ok_or_else(|| MpcError::Solver("no strictly feasible start".into()))?
            .f;
        Ok(Start {
            tau,
            v,
            t: T0_SCALE * self.nu_barrier() / f0.abs().max(1.0),
            budget: self.settings.max_newton,
        })
    }

    fn run(&self, x0: &[f64], refs: &[Vec<f64>]) -> Result<(Solution, RtDetail), MpcError> {
        let n = self.pred.n;
        super::check_step_inputs(x0, refs, n)?;
        let t_start = std::time::Instant::now();
        let k = self.step_data(x0, refs);
        let nv = 2 * n;
        let mut w = Work::new(2 * self.nb, nv, k.e0.len(), self.nb + nv);
        let cold = self.cold_start(&k, &mut w)?;
        let run = self.barrier(&k, &mut w, cold).ok_or_else(|| {
            MpcError::Solver(format!(
                "no convergence in {} Newton steps",
                self.settings.max_newton
            ))
        })?;
        let (tau, v, t, newton) = (run.tau, run.v, run.t, run.newton);
        // The certificate at the returned point, evaluated once more from scratch.
        let gamma = self
            .value(&k, &mut w, tau.as_slice(), v.as_slice(), t)
            .ok_or_else(|| MpcError::Solver("final point infeasible".into()))?
            .f;
        let gap_ok = self.nu_barrier() / t <= 1e-6 * gamma.abs().max(1.0);
        if !gap_ok {
            return Err(MpcError::Solver(format!(
                "no convergence in {newton} Newton steps"
            )));
        }
        let unom = &self.pred.ux * DVector::from_column_slice(x0) + &self.pred.uv * &v;
        let xs = &self.pred.xx * DVector::from_column_slice(x0) + &self.pred.xv * &v;
        let e = DVector::from_column_slice(&k.e0) + &self.pred.ev * &v;
        let sol = Solution {
            u: unom.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            x: xs.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            cost: e.norm_squared(),
            gamma,
            status: SolveStatus::Solved,
            iterations: newton,
            solve_time_s: t_start.elapsed().as_secs_f64(),
        };
        Ok((
            sol,
            RtDetail {
                tau,
                v,
                nominal_cost: e.norm_squared(),
                t,
            },
        ))
    }

    /// Solves one step from the measured x0 with references `refs` (`refs[j]` for y_{j+1}).
    pub fn solve_detailed(
        &self,
        x0: &[f64],
        refs: &[Vec<f64>],
    ) -> Result<(Solution, RtDetail), MpcError> {
        self.run(x0, refs)
    }

    /// [`Self::solve_detailed`] without the extra outputs.
    pub fn solve(&self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        self.solve_detailed(x0, refs).map(|(s, _)| s)
    }
}

#[cfg(test)]
mod tests;
