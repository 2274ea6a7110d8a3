//! The specialised interior-point solver of `minimax-exact`: a barrier Newton method on the one
//! LMI of [`super::exact`] (side 8N + 1), its robust input box and its second-order cones.
//!
//! Every decision variable enters the LMI Z(y) = Z0 + sum_i y_i A_i through a rank-two or a
//! diagonal pattern, which is what makes the Newton (Schur-complement) matrix
//! H_ij = tr(W A_i W A_j), W = Z^{-1}, cheap to form:
//!
//! - v_k enters the e(v) column: A = h_k e_s' + e_s h_k' (h_k = column k of H in the residual rows,
//!   e_s the scalar row);
//! - Mbar_ac enters F S: A = h_a g_c' + g_c h_a' (g_c = row c of Gz S in the disturbance rows);
//! - tau_b and gamma enter the diagonal (tau_b: -1 at the scalar, +1 on its block of two).
//!
//! With X = [h_k] and Y = [g_c, e_s], P = X'WX, Q = Y'WY and R = X'WY, the pair variables (a, c)
//! (c = 2N for v_a) have tr(W A W A') = 2 (R_ac' R_a'c + P_aa' Q_cc'), a diagonal pattern against a
//! pair 2 sum_p sigma_p (WX)_pa (WY)_pc, two diagonal patterns sum_pq sigma_p sigma'_q W_pq^2: one
//! Cholesky factorisation of Z and a few products of the LMI's side per Newton step. The robust
//! input box |v_a| + sum_b t_ab <= u_max with t_ab >= |S_b' (Mbar Gz)_a,b| (the exact worst case
//! over the product of ellipsoids) keeps its own barriers; its auxiliary t of each input row form
//! one small block of the Newton matrix, eliminated row by row (a Schur complement), so the system
//! factorised has only the LMI's variables (v, Mbar, tau, gamma). That block is diagonal plus
//! rank one (each cone's barrier is diagonal in t, the row's box barrier rank one), so it is
//! solved by the Sherman-Morrison formula (`RowBlock`), not factorised. The pair-by-pair
//! entries of the Newton matrix are written column by column on the factors' raw slices.
//!
//! The objective is gamma plus a tie-breaking term eps (|e(v)|^2 + |H Mbar Gz S|_F^2): the
//! nominal cost of the plan and the size of the feedback's effect on the residuals. Without it
//! the policy beyond v_0 is not unique; with it the minimiser is unique
//! (H has full column rank, Gz S full row rank), and gamma moves by at most eps (1 + 2) gamma*:
//! |e(v)|^2 <= gamma (d = 0 is admissible), |F S|_F^2 <= 2 sum tau <= 2 gamma (each block
//! tau_b I >= S_b F_b' F_b S_b). The default eps = 1e-6 moves gamma by less than 3e-6 of itself
//! (measured: ~1e-9 on the wheelchair), inside the golden tolerance of 1e-5. The loop's tie-break
//! ([`ExactIpm::solve_toward`]) is instead eps (|H (v - v_ref)|^2 + kappa |H Mbar Gz S|_F^2),
//! toward the fixed-gain controller's plan v_ref, with kappa = [`GUIDE_FEEDBACK_WEIGHT`]: the same
//! Hessian pattern, another linear term (the residual offset of [`Step`]).
//!
//! The barrier follows the central path (Boyd & Vandenberghe, *Convex Optimization*, §11.3):
//! minimise t f + phi by damped Newton steps until loosely centred (lambda <= 0.45,
//! `CENTRE_LOOSE`), t grows by `Settings::mu` (3), stop when the duality-gap bound of the
//! loosely centred point ([`gap_bound`], 3-7 % above nu / t) is below `Settings::rel_gap` of
//! gamma. Before each Newton
//! step gamma takes its exact coordinate minimum (it enters Z only at the scalar entry, whose
//! Schur slack is 1 / W_ss). After each increase of t a predictor moves along the path's
//! tangent dx/dt = -H^{-1} grad f, solved with the last Newton step's factorisation (as
//! minimax-rt does), so the next centring starts near the new centre: with it the mean Newton
//! steps along the default scenario's closed loop fell from ~200 to ~74 at N = 10 (a growth of
//! 10 per stage then took 167, adaptive growth up to 1e4 151 with a p99 of seconds; 3 is the
//! best of 2, 3, 5, 10 and 20 measured), ~62 with the loose centring (and the slowest solve
//! from 148 to 68). Every iterate is strictly feasible, so the gamma
//! returned is a certificate (Z(y) > 0).

use super::prediction::FeedbackPrediction;
use crate::dense;
use crate::dense::flops::product;
use crate::{MpcError, Solution};
use nalgebra::{DMatrix, DVector};

use stack_ipc::SolveStatus;
use std::time::Instant;

/// Solver tuning.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Stop when the gap bound ([`gap_bound`], ~nu / t) is below `rel_gap * max(1, gamma)`.
    pub rel_gap: f64,
    /// Growth of t per outer iteration.
    pub mu: f64,
    /// Newton steps allowed in total.
    pub max_newton: u32,
    /// The tie-breaking weight eps (relative to gamma's own scale, see the module doc).
    pub tie_break: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rel_gap: 1e-9,
            mu: 3.0,
            max_newton: 600,
            tie_break: 1e-6,
        }
    }
}

/// Centring stops at this lambda^2 / 2, i.e. lambda <= 0.45: near enough to the path for the
/// off-centre gap bound of [`gap_bound`], 3 % above nu / t at N = 10 (7 % at N = 4). Late on the path (t ~ 1e9, t f + phi ~ 1e12) the Newton direction is only
/// as accurate as the ill-conditioned Newton matrix allows and lambda^2 / 2 falls by ~3 % per
/// step near 1e-2: a stop at 1e-2, as before, spent up to 83 of a solve's 149 Newton steps
/// there (the one-shot solve from (l, c) = (0.8, 0.1)) for a gamma equal to 3e-13 and a u(k|k)
/// to 3e-8 N m (the closed loop's 200 steps at N = 10: max Newton steps 148 -> 68, p99
/// 133 -> 66, mean 73.4 -> 61.9).
const CENTRE_LOOSE: f64 = 0.1;

/// The duality-gap bound at a point centred to the decrement lambda (`lambda2` = lambda^2) for
/// the barrier parameter t: (nu + (lambda + sqrt nu) lambda / (1 - lambda)) / t. On the path
/// f(x*(t)) - p* <= nu / t (Boyd & Vandenberghe §11.2.2); off it, with g = t f + phi
/// self-concordant and H its Hessian at x, f(x) - f(x*(t)) <= |t grad f(x)|*_H |x - x*(t)|_H / t,
/// where |t grad f|*_H <= lambda + |grad phi|*_(hess phi) <= lambda + sqrt nu (H >= hess phi)
/// and |x - x*(t)|_H <= lambda / (1 - lambda) (Nesterov's analysis of the path-following
/// scheme). Outside lambda < 1 (a centring that stopped because no decrease was representable
/// in floating point, far from the path) no bound of this form holds and it returns the
/// on-path nu / t, as the stop did before; a NaN lambda^2 counts as 0 there (`f64::max`). Where
/// the Newton matrix needed damping, lambda^2 is that of the damped matrix (a little low).
fn gap_bound(nu: f64, t: f64, lambda2: f64) -> f64 {
    let lambda = lambda2.max(0.0).sqrt();
    if lambda < 1.0 {
        (nu + (lambda + nu.sqrt()) * lambda / (1.0 - lambda)) / t
    } else {
        nu / t
    }
}

/// The constant data of the specialised solver.
#[derive(Debug, Clone)]
pub struct ExactIpm {
    n: usize,
    /// H = Ev (4N x 2N): v -> residuals.
    h: DMatrix<f64>,
    /// G0 S (4N x 4N).
    g0s: DMatrix<f64>,
    /// Gz S (2N x 4N).
    gzs: DMatrix<f64>,
    /// H'H (2N x 2N) and (Gz S)(Gz S)' (2N x 2N): the tie-break's Hessian factors.
    hth: DMatrix<f64>,
    ggt: DMatrix<f64>,
    /// Pair variables (a, c): c < 2N is Mbar_ac, c = 2N is v_a. The first 2N are v.
    pairs: Vec<(usize, usize)>,
    /// Per input row a >= 2 (one with feedback): the indices of its Mbar pairs in `pairs`.
    row_pairs: Vec<Vec<usize>>,
    u_max: f64,
    settings: Settings,
}

/// The data of one step: the LMI's e0 = e0(x0, r) and the tie-break's residual offset: the
/// tie-break term is eps (|o + H v|^2 + |H Mbar Gz S|^2) with o = e0 (the plan's nominal cost,
/// [`ExactIpm::solve`]) or o = -H v_ref (the distance to a guide plan, [`ExactIpm::solve_toward`]).
struct Step<'a> {
    e0: &'a DVector<f64>,
    offset: DVector<f64>,
    /// kappa, the weight of the feedback term |H Mbar Gz S|^2 against the plan's.
    kappa: f64,
}

/// kappa toward a guide plan: the plan is what the loop uses (u = v when d = 0), the feedback
/// term only keeps the minimiser unique, so it weighs little.
pub const GUIDE_FEEDBACK_WEIGHT: f64 = 1e-3;

/// A point of the solver: y = (pairs, tau, gamma), aux t (rows 2..2N, 2N each).
#[derive(Debug, Clone)]
struct Point {
    y: DVector<f64>,
    t: DVector<f64>,
}

/// The solver's result.
#[derive(Debug, Clone)]
pub struct IpmResult {
    /// v (2N).
    pub v: DVector<f64>,
    /// Mbar (2N x 2N, strictly block lower triangular).
    pub mbar: DMatrix<f64>,
    /// tau (2N).
    pub tau: DVector<f64>,
    /// gamma (a certificate: Z > 0 at this point).
    pub gamma: f64,
    /// Newton steps.
    pub newton: u32,
    /// The final barrier parameter.
    pub t: f64,
    /// The objective gamma + eps (|e(v)|^2 + |H Mbar Gz S|^2) at the end.
    pub objective: f64,
}

/// Values at a point: objective f, barrier phi, and intermediate products.
struct Eval {
    f: f64,
    phi: f64,
    /// W = Z^{-1}.
    w: DMatrix<f64>,
    /// The tie-break's residual o + H v (4N; [`Step`]).
    etb: DVector<f64>,
    /// The tie-break's feedback weight ([`Step`]).
    kappa: f64,
    /// Mbar Gz S (2N x 4N).
    mg: DMatrix<f64>,
    /// H Mbar Gz S (4N x 4N).
    hmg: DMatrix<f64>,
    /// Box slacks: u_max - v_a - sum t, u_max + v_a - sum t (2N each).
    sp: Vec<f64>,
    sm: Vec<f64>,
    /// SOC slacks t_ab^2 - |g_ab|^2 (per aux entry).
    soc: Vec<f64>,
}

/// One input row's block of the Newton matrix in its aux t, diag(d) + beta 1 1' (each cone's
/// barrier is diagonal in t, the row's box barrier rank one: every t enters its slacks with
/// coefficient -1), solved by the Sherman-Morrison formula: (D + beta 1 1')^{-1} b =
/// D^{-1} (b - 1 coef 1'D^{-1} b) with coef = beta / (1 + beta 1'D^{-1} 1). O(n) per right-hand
/// side where a Cholesky factorisation costs O(n^3) once and O(n^2) per side.
#[derive(Debug, Clone)]
struct RowBlock {
    dinv: DVector<f64>,
    coef: f64,
}

impl RowBlock {
    /// None unless every d > 0 and beta >= 0 (finite): then the block is positive definite.
    fn new(d: &DVector<f64>, beta: f64) -> Option<Self> {
        if !(beta >= 0.0 && beta.is_finite()) || !d.iter().all(|&x| x > 0.0 && x.is_finite()) {
            return None;
        }
        let dinv = d.map(|x| 1.0 / x);
        let coef = beta / (1.0 + beta * dinv.sum());
        Some(Self { dinv, coef })
    }

    /// The block's inverse times each column of `b`.
    fn solve<C: nalgebra::Dim, S: nalgebra::storage::Storage<f64, nalgebra::Dyn, C>>(
        &self,
        b: &nalgebra::Matrix<f64, nalgebra::Dyn, C, S>,
    ) -> nalgebra::OMatrix<f64, nalgebra::Dyn, C> {
        let mut x = b.clone_owned();
        for mut col in x.column_iter_mut() {
            let s = self.coef * self.dinv.dot(&col);
            for (xi, di) in col.iter_mut().zip(self.dinv.iter()) {
                *xi = di * (*xi - s);
            }
        }
        x
    }
}

/// One Newton step's factorised system (Jacobi-scaled reduced Newton matrix, and each input
/// row's aux factor), kept so that the central path's tangent is solved from it once per stage,
/// when the centring ends, not at every Newton step.
struct NewtonSystem {
    /// The reduced matrix's Cholesky factor (lower, ny x ny) and its Jacobi scaling.
    hs: Vec<f64>,
    scale: Vec<f64>,
    /// grad f alone (the objective's gradient in y; f has none in the aux t).
    fgrad: DVector<f64>,
    /// Per input row with aux t: (row a, its t block's solver, its local-t coupling).
    rows: Vec<(usize, RowBlock, DMatrix<f64>)>,
    t_len: usize,
}

impl NewtonSystem {
    /// -H^{-1} g in y for the reduced system.
    fn solve(&self, g: &DVector<f64>) -> DVector<f64> {
        let ny = self.scale.len();
        let mut d: Vec<f64> = (0..ny).map(|i| g[i] * self.scale[i]).collect();
        dense::solve_cholesky(&self.hs, ny, &mut d);
        -DVector::from_iterator(ny, d.iter().zip(&self.scale).map(|(d, s)| d * s))
    }

    /// The central path's tangent dx/dt = -H^{-1} grad f at the step's point (its aux part by
    /// the same back-substitution as the Newton step's, with no aux gradient).
    fn tangent(&self, ipm: &ExactIpm) -> Point {
        let n2 = 2 * ipm.n;
        let ty = self.solve(&self.fgrad);
        let mut tt = DVector::<f64>::zeros(self.t_len);
        for (a, chol, klt) in &self.rows {
            let rhs = klt.transpose() * ipm.local(*a, &ty);
            tt.rows_mut((a - 2) * n2, n2).copy_from(&-chol.solve(&rhs));
        }
        Point { y: ty, t: tt }
    }
}

impl ExactIpm {
    /// The solver for the maps of [`super::exact::MinimaxExact`]: prediction (K = 0), S =
    /// blkdiag(P_b^{-1/2}) as a 4N x 4N matrix, Gz (2N x 4N).
    pub fn new(
        pred: &FeedbackPrediction,
        s_mat: &DMatrix<f64>,
        gz: &DMatrix<f64>,
        u_max: f64,
        settings: Settings,
    ) -> Self {
        let n = pred.n;
        let h = pred.ev.clone();
        let g0s = &pred.g * s_mat;
        let gzs = gz * s_mat;
        let hth = h.transpose() * &h;
        let ggt = &gzs * gzs.transpose();
        let mut pairs: Vec<(usize, usize)> = (0..2 * n).map(|k| (k, 2 * n)).collect();
        let mut row_pairs = vec![Vec::new(); 2 * n];
        for (a, rp) in row_pairs.iter_mut().enumerate() {
            for c in 0..2 * (a / 2) {
                rp.push(pairs.len());
                pairs.push((a, c));
            }
        }
        Self {
            n,
            h,
            g0s,
            gzs,
            hth,
            ggt,
            pairs,
            row_pairs,
            u_max,
            settings,
        }
    }

    /// The tie-breaking weight eps.
    pub fn tie_break(&self) -> f64 {
        self.settings.tie_break
    }

    /// Sets the tie-breaking weight eps (0: none).
    pub fn set_tie_break(&mut self, eps: f64) {
        self.settings.tie_break = eps;
    }

    /// The pair variables, in the order of y ((a, 2N) = v_a, then Mbar_ac).
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    fn n_pairs(&self) -> usize {
        self.pairs.len()
    }

    fn n_y(&self) -> usize {
        self.n_pairs() + 2 * self.n + 1
    }

    /// Input rows with feedback (aux t): 2..2N.
    fn aux_rows(&self) -> std::ops::Range<usize> {
        2..2 * self.n
    }

    fn side(&self) -> usize {
        8 * self.n + 1
    }

    /// The barrier's parameter nu: the LMI's side, two per box row, two per second-order cone.
    fn nu(&self) -> f64 {
        let n = self.n;
        (self.side() + 4 * n + 2 * (2 * n - 2) * 2 * n) as f64
    }

    fn mbar(&self, y: &DVector<f64>) -> DMatrix<f64> {
        let n2 = 2 * self.n;
        let mut m = DMatrix::zeros(n2, n2);
        for (p, &(a, c)) in self.pairs.iter().enumerate().skip(n2) {
            m[(a, c)] = y[p];
        }
        m
    }

    /// Objective, barrier and products at `x`; None outside the barrier's domain.
    fn eval(&self, x: &Point, d: &Step) -> Option<Eval> {
        self.eval_with(x, d, true)
    }

    /// [`Self::eval`]; W only `with_inverse`.
    fn eval_with(&self, x: &Point, d: &Step, with_inverse: bool) -> Option<Eval> {
        let n = self.n;
        let (n2, nr, side) = (2 * n, 4 * n, self.side());
        let (s, dblock) = (nr, nr + 1);
        let np = self.n_pairs();
        let v = x.y.rows(0, n2);
        let tau = x.y.rows(np, n2);
        let gamma = x.y[np + n2];
        let hv = &self.h * v;
        let e = d.e0 + &hv;
        let etb = &d.offset + &hv;
        let mbar = self.mbar(&x.y);
        let mg = &mbar * &self.gzs;
        let hmg = &self.h * &mg;
        // These three products and the cones' loop below (the LMI's Cholesky and inverse
        // count themselves), for the benchmark's flop rate.
        dense::flops::add(
            dense::flops::Kernel::Other,
            product(nr, n2, 1)
                + product(n2, n2, nr)
                + product(nr, n2, nr)
                + (6 * (n2 - 2) * n2) as f64,
        );
        // Box and cones first (cheap rejections).
        let mut sp = vec![0.0; n2];
        let mut sm = vec![0.0; n2];
        let mut soc = vec![0.0; (n2 - 2) * n2];
        let mut phi = 0.0;
        for a in 0..n2 {
            let sum_t = if a >= 2 {
                x.t.rows((a - 2) * n2, n2).sum()
            } else {
                0.0
            };
            sp[a] = self.u_max - v[a] - sum_t;
            sm[a] = self.u_max + v[a] - sum_t;
            if !(sp[a] > 0.0 && sm[a] > 0.0) {
                return None;
            }
            phi -= sp[a].ln() + sm[a].ln();
        }
        for a in self.aux_rows() {
            for b in 0..n2 {
                let i = (a - 2) * n2 + b;
                let t = x.t[i];
                let g2 = mg[(a, 2 * b)].powi(2) + mg[(a, 2 * b + 1)].powi(2);
                let sl = t * t - g2;
                if !(t > 0.0 && sl > 0.0) {
                    return None;
                }
                soc[i] = sl;
                phi -= sl.ln();
            }
        }
        let mut z = DMatrix::<f64>::zeros(side, side);
        for i in 0..nr {
            z[(i, i)] = 1.0;
            z[(i, s)] = e[i];
            z[(s, i)] = e[i];
            for c in 0..nr {
                let fs = self.g0s[(i, c)] + hmg[(i, c)];
                z[(i, dblock + c)] = fs;
                z[(dblock + c, i)] = fs;
            }
        }
        z[(s, s)] = gamma - tau.sum();
        for b in 0..n2 {
            z[(dblock + 2 * b, dblock + 2 * b)] = tau[b];
            z[(dblock + 2 * b + 1, dblock + 2 * b + 1)] = tau[b];
        }
        let mut zs = z.as_slice().to_vec();
        if !dense::cholesky(&mut zs, side) {
            return None;
        }
        phi -= dense::logdet_cholesky(&zs, side);
        let mut w = DMatrix::<f64>::zeros(side, side);
        if with_inverse {
            let mut tmp = vec![0.0; side * side];
            dense::inverse_cholesky(&zs, side, &mut tmp, w.as_mut_slice());
        }
        let eps = self.settings.tie_break;
        let f = gamma + eps * (etb.norm_squared() + d.kappa * hmg.norm_squared());
        if !(phi.is_finite() && f.is_finite()) {
            return None;
        }
        Some(Eval {
            f,
            phi,
            w,
            etb,
            kappa: d.kappa,
            mg,
            hmg,
            sp,
            sm,
            soc,
        })
    }

    /// The merit t f + phi only (the line search), None outside the domain.
    /// The barrier phi alone at `x` (the line search), None outside the domain.
    fn barrier(&self, x: &Point, d: &Step) -> Option<f64> {
        self.eval_with(x, d, false).map(|ev| ev.phi)
    }

    #[cfg(test)]
    fn merit(&self, x: &Point, d: &Step, tb: f64) -> Option<f64> {
        self.eval(x, d).map(|ev| tb * ev.f + ev.phi)
    }

    /// f(x + alpha s) - f(x) = alpha lin + alpha^2 quad, exactly (f is quadratic): the line
    /// search differences f analytically, since t f reaches ~1e12 late on the path and the
    /// difference of two such values is lost to rounding.
    fn objective_change(&self, ev: &Eval, step: &Point) -> (f64, f64) {
        let n2 = 2 * self.n;
        let eps = self.settings.tie_break;
        let hdv = &self.h * step.y.rows(0, n2);
        let hdmg = &self.h * self.mbar(&step.y) * &self.gzs;
        dense::flops::add(
            dense::flops::Kernel::Other,
            product(2 * n2, n2, 1) + product(2 * n2, n2, n2) + product(2 * n2, n2, 2 * n2),
        );
        let lin = step.y[self.n_pairs() + n2]
            + eps * 2.0 * (ev.etb.dot(&hdv) + ev.kappa * ev.hmg.dot(&hdmg));
        let quad = eps * (hdv.norm_squared() + ev.kappa * hdmg.norm_squared());
        (lin, quad)
    }

    /// Gradient and Hessian of t f + phi in y with the aux t eliminated: returns the Newton
    /// step (dy, dt), the Newton decrement squared and the factorised system, from which
    /// [`NewtonSystem::tangent`] solves the central path's tangent when the centring ends.
    fn newton_step(&self, x: &Point, ev: &Eval, tb: f64) -> Option<(Point, f64, NewtonSystem)> {
        let n2 = 2 * self.n;
        let ny = self.n_y();
        let mut grad = DVector::<f64>::zeros(ny);
        let mut hess = DMatrix::<f64>::zeros(ny, ny);
        self.lmi_terms(ev, &mut grad, &mut hess);
        let fgrad = self.objective_terms(ev, tb, &mut grad, &mut hess);
        // Box rows without aux (a = 0, 1): barriers in v_a alone.
        for a in 0..n2 {
            let (sp, sm) = (ev.sp[a], ev.sm[a]);
            grad[a] += 1.0 / sp - 1.0 / sm;
            hess[(a, a)] += 1.0 / (sp * sp) + 1.0 / (sm * sm);
        }
        let (decrement_t, dt_data) = self.eliminate_aux(x, ev, &mut grad, &mut hess)?;
        let (hs, scale) = factor_scaled(&hess)?;
        let mut system = NewtonSystem {
            hs,
            scale,
            fgrad,
            rows: Vec::with_capacity(dt_data.len()),
            t_len: x.t.len(),
        };
        let dy = system.solve(&grad);
        let mut dtv = DVector::<f64>::zeros(x.t.len());
        for (a, chol, klt, gt) in dt_data {
            let rhs = gt + klt.transpose() * self.local(a, &dy);
            dtv.rows_mut((a - 2) * n2, n2).copy_from(&-chol.solve(&rhs));
            system.rows.push((a, chol, klt));
        }
        // Newton decrement^2 = -(gy' dy + gt' dt) = -(reduced gradient)' dy + sum gt' Ktt^-1 gt.
        let lambda2 = -grad.dot(&dy) + decrement_t;
        Some((Point { y: dy, t: dtv }, lambda2, system))
    }

    /// The LMI barrier's part of the gradient and Hessian in y (the lower triangle): the pairs
    /// through the products of W with H and [Gz S', e_s], and the diagonal variables tau_b and
    /// gamma through their sign patterns.
    fn lmi_terms(&self, ev: &Eval, grad: &mut DVector<f64>, hess: &mut DMatrix<f64>) {
        let n = self.n;
        let (n2, nr) = (2 * n, 4 * n);
        let (s, dblock) = (nr, nr + 1);
        let np = self.n_pairs();
        let ny = self.n_y();
        let w = &ev.w;
        // X = H in the residual rows, Y = [Gz S' in the disturbance rows, e_s].
        let wx = w.columns(0, nr) * &self.h; // side x 2N
        let mut wy = DMatrix::<f64>::zeros(w.nrows(), n2 + 1);
        wy.columns_mut(0, n2)
            .copy_from(&(w.columns(dblock, nr) * self.gzs.transpose()));
        wy.column_mut(n2).copy_from(&w.column(s));
        let p = self.h.transpose() * wx.rows(0, nr);
        let r = self.h.transpose() * wy.rows(0, nr);
        let mut q = DMatrix::<f64>::zeros(n2 + 1, n2 + 1);
        q.rows_mut(0, n2)
            .copy_from(&(&self.gzs * wy.rows(dblock, nr)));
        q.row_mut(n2).copy_from(&wy.row(s));
        // The five products above, the pairs' loop and the diagonal patterns' loop below.
        dense::flops::add(
            dense::flops::Kernel::Other,
            2.0 * product(w.nrows(), nr, n2)
                + product(n2, nr, n2)
                + 2.0 * product(n2, nr, n2 + 1)
                + (4 * np * (np + 1) / 2 + 4 * (3 * n2 + 1) * np) as f64,
        );

        // Pairs against pairs: the lower triangle column by column (column j of `hess` is
        // contiguous), on the column-major slices of R (n2 rows), P (n2) and Q (n2 + 1).
        let (rs, ps, qs) = (r.as_slice(), p.as_slice(), q.as_slice());
        let nq = n2 + 1;
        for (i, &(a, c)) in self.pairs.iter().enumerate() {
            grad[i] = -2.0 * rs[a + c * n2];
        }
        {
            let hs = hess.as_mut_slice();
            for (j, &(a2, c2)) in self.pairs.iter().enumerate() {
                let (r_c2, p_a2, q_c2) = (
                    &rs[c2 * n2..][..n2],
                    &ps[a2 * n2..][..n2],
                    &qs[c2 * nq..][..nq],
                );
                let col = &mut hs[j * ny..j * ny + np];
                for (i, &(a, c)) in self.pairs.iter().enumerate().skip(j) {
                    col[i] = 2.0 * (r_c2[a] * rs[a2 + c * n2] + p_a2[a] * q_c2[c]);
                }
            }
        }
        // Diagonal patterns: tau_b (-1 at s, +1 at its two rows), gamma (+1 at s).
        let pattern = |k: usize| -> Vec<(usize, f64)> {
            if k < n2 {
                vec![(s, -1.0), (dblock + 2 * k, 1.0), (dblock + 2 * k + 1, 1.0)]
            } else {
                vec![(s, 1.0)]
            }
        };
        let patterns: Vec<Vec<(usize, f64)>> = (0..=n2).map(pattern).collect();
        for (k, pk) in patterns.iter().enumerate() {
            let i = np + k;
            grad[i] = -pk.iter().map(|&(pt, sg)| sg * w[(pt, pt)]).sum::<f64>();
            for (l, pl) in patterns.iter().enumerate().take(k + 1) {
                let mut hv = 0.0;
                for &(p1, s1) in pk {
                    for &(p2, s2) in pl {
                        hv += s1 * s2 * w[(p1, p2)].powi(2);
                    }
                }
                hess[(i, np + l)] = hv;
            }
            for (j, &(a, c)) in self.pairs.iter().enumerate() {
                let hv: f64 = pk
                    .iter()
                    .map(|&(pt, sg)| 2.0 * sg * wx[(pt, a)] * wy[(pt, c)])
                    .sum();
                hess[(i, j)] = hv;
            }
        }
    }

    /// The objective's part at barrier weight `tb`: gamma, and the tie-break eps (|e|^2 +
    /// |H Mbar Gz S|^2) with its Hessian; returns the objective's gradient alone (for the
    /// tangent).
    fn objective_terms(
        &self,
        ev: &Eval,
        tb: f64,
        grad: &mut DVector<f64>,
        hess: &mut DMatrix<f64>,
    ) -> DVector<f64> {
        let n2 = 2 * self.n;
        let np = self.n_pairs();
        let ny = self.n_y();
        let eps = self.settings.tie_break;
        // The objective: gamma, and the tie-break eps (|e|^2 + |H Mbar Gz S|^2); its gradient
        // alone (for the tangent) in fgrad.
        let mut fgrad = DVector::<f64>::zeros(ny);
        fgrad[np + n2] = 1.0;
        grad[np + n2] += tb;
        let hte = self.h.transpose() * &ev.etb;
        let hthmg = self.h.transpose() * &ev.hmg * self.gzs.transpose(); // H'H Mbar GG'
        let nr = 2 * n2;
        // The three products above and the Hessian's pairs' loop below.
        dense::flops::add(
            dense::flops::Kernel::Other,
            product(n2, nr, 1)
                + product(n2, nr, nr)
                + product(n2, nr, n2)
                + (3 * np * (np + 1) / 2) as f64,
        );
        for (i, &(a, c)) in self.pairs.iter().enumerate() {
            let gi = if c == n2 {
                hte[a]
            } else {
                ev.kappa * hthmg[(a, c)]
            };
            grad[i] += tb * eps * 2.0 * gi;
            fgrad[i] = eps * 2.0 * gi;
        }
        // Its Hessian: H'H between two v (c = c2 = n2), kappa H'H (x) GG' between two Mbar,
        // nothing across; the lower triangle column by column as above.
        {
            let (hth, ggt) = (self.hth.as_slice(), self.ggt.as_slice());
            let w2 = tb * eps * 2.0;
            let hs = hess.as_mut_slice();
            for (j, &(a2, c2)) in self.pairs.iter().enumerate() {
                let hth_a2 = &hth[a2 * n2..][..n2];
                let col = &mut hs[j * ny..j * ny + np];
                for (i, &(a, c)) in self.pairs.iter().enumerate().skip(j) {
                    let hv = match (c == n2, c2 == n2) {
                        (true, true) => hth_a2[a],
                        (false, false) => ev.kappa * hth_a2[a] * ggt[c + c2 * n2],
                        _ => 0.0,
                    };
                    col[i] += w2 * hv;
                }
            }
        }
        fgrad
    }

    /// The aux rows' barriers (box and second-order cones over each row's t), added to the
    /// gradient and Hessian in y with t eliminated by its Schur complement; returns the t part
    /// of the Newton decrement and, per row, what the back-substitution for dt needs.
    #[allow(clippy::type_complexity)]
    fn eliminate_aux(
        &self,
        x: &Point,
        ev: &Eval,
        grad: &mut DVector<f64>,
        hess: &mut DMatrix<f64>,
    ) -> Option<(f64, Vec<(usize, RowBlock, DMatrix<f64>, DVector<f64>)>)> {
        let n2 = 2 * self.n;
        // Aux rows: local variables [v_a, Mbar row a pairs] against the row's t; the SOC barriers'
        // Mbar-Mbar part goes straight into hess.
        let mut decrement_t = 0.0;
        let mut dt_data = Vec::new(); // (row a, ktt^-1 as a RowBlock, klt, gt) for the back-substitution
        for a in self.aux_rows() {
            let rp = &self.row_pairs[a];
            let nl = 1 + rp.len();
            let local = |k: usize| if k == 0 { a } else { rp[k - 1] };
            // The row's t block: diag(ktt_diag) + bsum 1 1' (`RowBlock`).
            let mut ktt_diag = DVector::<f64>::zeros(n2);
            let mut klt = DMatrix::<f64>::zeros(nl, n2);
            let mut gt = DVector::<f64>::zeros(n2);
            let (sp, sm) = (ev.sp[a], ev.sm[a]);
            // Box: s+ = u - v_a - sum t, s- = u + v_a - sum t; -log s: grad = -ds / s,
            // hess = ds ds' / s^2.
            // d s+/d v = -1, d s+/d t = -1; d s-/d v = +1, d s-/d t = -1.
            let bsum = 1.0 / (sp * sp) + 1.0 / (sm * sm);
            for b in 0..n2 {
                gt[b] += 1.0 / sp + 1.0 / sm;
                klt[(0, b)] = 1.0 / (sp * sp) - 1.0 / (sm * sm);
            }
            // Cones: s = t^2 - |g|^2, g_l = sum_c Mbar_ac GzS_{c, 2b+l}, with ds/dt = 2t and
            // ds/dMbar_ac = -2 sum_l g_l GzS_{c,2b+l}. The row's pairs are c = 0..nc in order
            // (`row_pairs`), so their Hessian block sum_b [ds ds' / s^2 + 2 J'J / s] (the
            // Hessian of -log s, d2s/dMdM = -2 J'J) is D D' + E E' with D[c, b] = ds_b/dM_c / s_b
            // and E[c, 2b + l] = GzS_{c, 2b+l} sqrt(2 / s_b): two products instead of a loop
            // over (c, c2, b).
            let nc = rp.len();
            let mut dmat = DMatrix::<f64>::zeros(nc, n2);
            let mut emat = DMatrix::<f64>::zeros(nc, 2 * n2);
            for b in 0..n2 {
                let i = (a - 2) * n2 + b;
                let t = x.t[i];
                let sl = ev.soc[i];
                let g = [ev.mg[(a, 2 * b)], ev.mg[(a, 2 * b + 1)]];
                let dst = 2.0 * t;
                gt[b] += -dst / sl;
                // d2/dt2 of -log(t^2 - |g|^2): (2t)^2 / s^2 - 2 / s = 2 (t^2 + |g|^2) / s^2 > 0.
                ktt_diag[b] = 2.0 * (t * t + g[0] * g[0] + g[1] * g[1]) / (sl * sl);
                let root = (2.0 / sl).sqrt();
                for c in 0..nc {
                    let (g0, g1) = (self.gzs[(c, 2 * b)], self.gzs[(c, 2 * b + 1)]);
                    let d = -2.0 * (g[0] * g0 + g[1] * g1) / sl;
                    dmat[(c, b)] = d;
                    emat[(c, 2 * b)] = g0 * root;
                    emat[(c, 2 * b + 1)] = g1 * root;
                    klt[(1 + c, b)] += d * dst / sl;
                }
            }
            let block = &dmat * dmat.transpose() + &emat * emat.transpose();
            // The cones' loop above, these two products, and the elimination below.
            dense::flops::add(
                dense::flops::Kernel::Other,
                (12 * n2 * nc) as f64
                    + product(nc, n2, nc)
                    + product(nc, 2 * n2, nc)
                    + (4 * n2 * (nc + 2)) as f64
                    + product(nc + 1, n2, nc + 1)
                    + product(nc + 1, n2, 1),
            );
            for (k, &pi) in rp.iter().enumerate() {
                grad[pi] -= dmat.row(k).sum();
                for (k2, &pj) in rp.iter().enumerate().take(k + 1) {
                    hess[(pi, pj)] += block[(k, k2)];
                }
            }
            // Eliminate t: hess_ll -= klt ktt^-1 klt', grad_l -= klt ktt^-1 gt.
            let chol = RowBlock::new(&ktt_diag, bsum)?;
            let x_lt = chol.solve(&klt.transpose()); // n2 x nl
            let x_gt = chol.solve(&gt);
            let schur = &klt * &x_lt;
            let gcorr = &klt * &x_gt;
            decrement_t += gt.dot(&x_gt);
            for k in 0..nl {
                let i = local(k);
                grad[i] -= gcorr[k];
                for k2 in 0..nl {
                    let j = local(k2);
                    if i >= j {
                        hess[(i, j)] -= schur[(k, k2)];
                    }
                }
            }
            dt_data.push((a, chol, klt, gt));
        }
        Some((decrement_t, dt_data))
    }

    /// The local variables of input row a (v_a, then its Mbar pairs) taken from y.
    fn local(&self, a: usize, y: &DVector<f64>) -> DVector<f64> {
        let rp = &self.row_pairs[a];
        DVector::from_iterator(
            1 + rp.len(),
            std::iter::once(y[a]).chain(rp.iter().map(|&pi| y[pi])),
        )
    }

    /// Damped Newton steps on t f + phi until the decrement lambda^2 / 2 is below `tol`;
    /// returns the values at the centred point, the central path's tangent there and lambda^2.
    fn centre(
        &self,
        x: &mut Point,
        d: &Step,
        tb: f64,
        tol: f64,
        newton: &mut u32,
    ) -> Result<(Eval, Point, f64), MpcError> {
        let domain = || MpcError::Solver("minimax-exact IPM: left the domain".into());
        let ig = self.n_pairs() + 2 * self.n;
        loop {
            let mut ev = self.eval(x, d).ok_or_else(domain)?;
            // gamma enters Z only at (s, s), so det Z = det(Z without s) * sigma with the
            // slack sigma = 1 / W_ss, affine in gamma with slope 1: t gamma - log sigma is
            // minimised exactly at sigma = 1 / t. Taking that coordinate step first keeps gamma
            // on its part of the central path (without it the damped Newton phase crawls).
            let sigma = 1.0 / ev.w[(4 * self.n, 4 * self.n)];
            if (sigma * tb - 1.0).abs() > 0.1 {
                x.y[ig] += 1.0 / tb - sigma;
                ev = self.eval(x, d).ok_or_else(domain)?;
            }
            let Some((step, lambda2, system)) = self.newton_step(x, &ev, tb) else {
                return Err(MpcError::Solver(
                    "minimax-exact IPM: Newton matrix not positive definite".into(),
                ));
            };
            if !(lambda2 / 2.0 >= tol) {
                return Ok((ev, system.tangent(self), lambda2));
            }
            *newton += 1;
            if *newton > self.settings.max_newton {
                return Err(MpcError::Solver(format!(
                    "minimax-exact IPM: no convergence in {} Newton steps",
                    self.settings.max_newton
                )));
            }
            // Backtracking line search (Armijo 0.25, halving), inside the domain.
            let (lin, quad) = self.objective_change(&ev, &step);
            let mut alpha = 1.0;
            let mut moved = false;
            for _ in 0..60 {
                let cand = Point {
                    y: &x.y + alpha * &step.y,
                    t: &x.t + alpha * &step.t,
                };
                if let Some(phi) = self.barrier(&cand, d)
                    && tb * (alpha * lin + alpha * alpha * quad) + (phi - ev.phi)
                        <= -0.25 * alpha * lambda2
                {
                    *x = cand;
                    moved = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !moved {
                // No decrease representable in floating point: centred as far as rounding allows.
                return Ok((ev, system.tangent(self), lambda2));
            }
        }
    }

    /// The predictor after t grows from `tb` to `t_next`: x moves along the central path's
    /// tangent, as far as the path's step t (1 - 1 / mu) (the path is x* + C / t near its end,
    /// so t_next - t would overshoot by about mu), halved until the point stays in the domain
    /// and lowers t_next f + phi (differenced analytically in f, as the line search does); x
    /// stays where it is if no trial does. `ev` holds the values at x.
    fn predict(&self, x: &mut Point, d: &Step, ev: &Eval, tangent: &Point, tb: f64, t_next: f64) {
        let mut s = tb * (1.0 - tb / t_next);
        for _ in 0..8 {
            let step = Point {
                y: s * &tangent.y,
                t: s * &tangent.t,
            };
            let cand = Point {
                y: &x.y + &step.y,
                t: &x.t + &step.t,
            };
            if let Some(phi) = self.barrier(&cand, d) {
                let (lin, quad) = self.objective_change(ev, &step);
                if t_next * (lin + quad) + (phi - ev.phi) < 0.0 {
                    *x = cand;
                    return;
                }
            }
            s *= 0.5;
        }
    }

    /// Solves one step for e0 = e0(x0, r), the tie-break the plan's nominal cost |e(v)|^2.
    pub fn solve(&self, e0: &DVector<f64>) -> Result<IpmResult, MpcError> {
        self.solve_step(&Step {
            e0,
            offset: e0.clone(),
            kappa: 1.0,
        })
    }

    /// Solves one step for e0 = e0(x0, r), the tie-break the distance |H (v - v_ref)|^2 to a
    /// guide plan v_ref (2N): among the minimax-optimal policies the one whose plan is nearest
    /// v_ref (`MinimaxExact::with_guide`). Without a plan (the guide failed) the plan's nominal
    /// cost, with the same feedback weight.
    pub fn solve_toward(
        &self,
        e0: &DVector<f64>,
        v_ref: Option<&DVector<f64>>,
    ) -> Result<IpmResult, MpcError> {
        self.solve_step(&Step {
            e0,
            offset: self.tie_offset(e0, v_ref),
            kappa: GUIDE_FEEDBACK_WEIGHT,
        })
    }

    /// The tie-break's residual offset o ([`Step`]): -H v_ref toward a guide plan, else e0.
    pub(crate) fn tie_offset(
        &self,
        e0: &DVector<f64>,
        v_ref: Option<&DVector<f64>>,
    ) -> DVector<f64> {
        v_ref.map_or_else(|| e0.clone(), |v| -(&self.h * v))
    }

    fn solve_step(&self, d: &Step) -> Result<IpmResult, MpcError> {
        let e0 = d.e0;
        let n = self.n;
        let n2 = 2 * n;
        let np = self.n_pairs();
        // Cold start: v = 0, Mbar = 0, tau_b = 2 lambda_max(S G0' G0 S) + 1, gamma above the
        // Schur complement's need, t_ab = u_max / (4N) (box slack u_max / 2).
        let lam = (self.g0s.transpose() * &self.g0s)
            .symmetric_eigenvalues()
            .max()
            .max(0.0);
        let mut y = DVector::<f64>::zeros(self.n_y());
        for b in 0..n2 {
            y[np + b] = 2.0 * lam + 1.0;
        }
        y[np + n2] = n2 as f64 * (2.0 * lam + 1.0) + 2.0 * e0.norm_squared() + 1.0;
        let mut x = Point {
            y,
            t: DVector::from_element((n2 - 2) * n2, self.u_max / (4.0 * n as f64)),
        };
        let nu = self.nu();
        let mut tb = nu / x.y[np + n2].max(1.0);
        let mut newton = 0u32;
        loop {
            let (ev, tangent, lambda2) = self.centre(&mut x, d, tb, CENTRE_LOOSE, &mut newton)?;
            if gap_bound(nu, tb, lambda2) <= self.settings.rel_gap * x.y[np + n2].max(1.0) {
                break;
            }
            let t_next = tb * self.settings.mu;
            self.predict(&mut x, d, &ev, &tangent, tb, t_next);
            tb = t_next;
        }
        let v = DVector::from_iterator(n2, x.y.rows(0, n2).iter().copied());
        let objective = self.eval_with(&x, d, false).map_or(f64::NAN, |ev| ev.f);
        Ok(IpmResult {
            objective,
            v,
            mbar: self.mbar(&x.y),
            tau: DVector::from_iterator(n2, x.y.rows(np, n2).iter().copied()),
            gamma: x.y[np + n2],
            newton,
            t: tb,
        })
    }
}

/// The Newton matrix's factorisation: the lower triangle of the symmetric `hess` Jacobi-scaled
/// (`S hess S`, `S = diag(hess_ii)^-1/2`: the variables' scales differ by orders of magnitude late
/// on the path) and Cholesky-factorised in place ([`dense::cholesky`], column-major); if rounding
/// still leaves a pivot non-positive, of `S hess S + delta I` with `delta` = 1e-12, 1e-10, ...,
/// 1e-4 in turn (a damped Newton step). The scaled matrix is rebuilt from `hess` for each `delta`
/// tried, so no copy of it is kept for the rare retry. Returns the factor and `S`'s diagonal;
/// None when even `delta` = 1e-4 leaves it indefinite.
fn factor_scaled(hess: &DMatrix<f64>) -> Option<(Vec<f64>, Vec<f64>)> {
    let ny = hess.nrows();
    let scale: Vec<f64> = (0..ny)
        .map(|i| 1.0 / hess[(i, i)].max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let scaled = |hs: &mut [f64], damping: f64| {
        for (j, (col, src)) in hs
            .chunks_exact_mut(ny)
            .zip(hess.as_slice().chunks_exact(ny))
            .enumerate()
        {
            let sj = scale[j];
            for ((h, &v), &si) in col[j..].iter_mut().zip(&src[j..]).zip(&scale[j..]) {
                *h = v * si * sj;
            }
            col[j] += damping;
        }
    };
    let mut hs = vec![0.0; ny * ny];
    scaled(&mut hs, 0.0);
    let mut damping = 0.0;
    while !dense::cholesky(&mut hs, ny) {
        damping = if damping == 0.0 {
            1e-12
        } else {
            damping * 100.0
        };
        if damping > 1e-4 {
            return None;
        }
        scaled(&mut hs, damping);
    }
    Some((hs, scale))
}

/// Builds a [`Solution`] from the solver's result (u = v, the disturbance-free prediction).
pub(crate) fn solution(
    pred: &FeedbackPrediction,
    x0: &[f64],
    e0: &DVector<f64>,
    r: &IpmResult,
    started: Instant,
) -> Solution {
    let xs = &pred.xx * DVector::from_column_slice(x0) + &pred.xv * &r.v;
    let e = e0 + &pred.ev * &r.v;
    Solution {
        u: r.v.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
        x: xs.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
        cost: e.norm_squared(),
        gamma: r.gamma,
        status: SolveStatus::Solved,
        iterations: r.newton,
        solve_time_s: started.elapsed().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests;
