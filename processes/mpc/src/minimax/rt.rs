//! `minimax-rt`: the S-procedure SDP of seed 000 §4 under a fixed pre-stabilising output feedback
//! u_j = -K y_j + v_j, solved by a barrier Newton method specialised to its single LMI.
//!
//! The worst-case cost over admissible d is certified by (Schur complement / S-procedure, eqs. 13-25)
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
//! worst case of the disturbance's effect on u_ji computed offline. Each Newton step costs a
//! Cholesky factorisation of the 4N x 4N matrix S and dense products of the same size.

use super::dare::lqr;
use super::prediction::{FeedbackPrediction, disturbance_blocks, inverse_sqrt_blocks, worst_case};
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
            rel_gap: 1e-10,
            mu: 12.0,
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
    blocks: Vec<DMatrix<f64>>,
    gtg: DMatrix<f64>,
    /// G' Ev.
    m: DMatrix<f64>,
    evtev: DMatrix<f64>,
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
}

impl MinimaxRt {
    /// Builds the controller: LQR gain, prediction maps, Gram matrices, tightening.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        n: usize,
        p_w: &DMatrix<f64>,
        p_eta: &DMatrix<f64>,
        u_max: f64,
        settings: Settings,
    ) -> Result<Self, MpcError> {
        Self::with_state_estimate(a, b, q, r, n, p_w, p_eta, None, u_max, settings)
    }

    /// As [`Self::new`], optionally with the state-estimate ellipsoid of seed 000 §7: the measured
    /// x(k) is an estimate and the true state lies in x(k) + {e : e' P_e e <= 1}; e becomes one
    /// more disturbance block with its own multiplier.
    #[allow(clippy::too_many_arguments)]
    pub fn with_state_estimate(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        n: usize,
        p_w: &DMatrix<f64>,
        p_eta: &DMatrix<f64>,
        p_e: Option<&DMatrix<f64>>,
        u_max: f64,
        settings: Settings,
    ) -> Result<Self, MpcError> {
        let (_, k) = lqr(a, b, q, r).ok_or_else(|| {
            MpcError::Setup("LQR gain: Riccati iteration did not converge".into())
        })?;
        let pred = FeedbackPrediction::with_state_error(a, b, &k, q, r, n, p_e.is_some());
        let mut blocks = disturbance_blocks(n, p_w, p_eta);
        if let Some(pe) = p_e {
            blocks.push(pe.clone());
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
        let gtg = pred.g.transpose() * &pred.g;
        let m = pred.g.transpose() * &pred.ev;
        let evtev = pred.ev.transpose() * &pred.ev;
        Ok(Self {
            pred,
            k,
            blocks,
            gtg,
            m,
            evtev,
            tightening,
            u_max,
            settings,
        })
    }

    /// The prediction maps.
    pub fn prediction(&self) -> &FeedbackPrediction {
        &self.pred
    }

    fn s_matrix(&self, tau: &DVector<f64>) -> DMatrix<f64> {
        let mut s = -self.gtg.clone();
        for (i, p) in self.blocks.iter().enumerate() {
            let mut v = s.view_mut((2 * i, 2 * i), (2, 2));
            v += p * tau[i];
        }
        s
    }

    /// Solves one step from the measured x0 with references `refs` (`refs[j]` for y_{j+1}).
    pub fn solve_detailed(
        &self,
        x0: &[f64],
        refs: &[Vec<f64>],
    ) -> Result<(Solution, RtDetail), MpcError> {
        let n = self.pred.n;
        super::check_step_inputs(x0, refs, n)?;
        let t_start = std::time::Instant::now();
        let e0 = self.pred.e0(x0, refs);
        let c0 = self.pred.g.transpose() * &e0;
        let u0nom = &self.pred.ux * DVector::from_column_slice(x0);
        let limit = self.tightening.map(|t| self.u_max - t);
        let nb = self.blocks.len(); // multipliers
        let nv = 2 * n; // feed-forward
        let nu_barrier = (2 * nb + 4 * n) as f64; // logdet of order 2 nb plus 4N linear constraints

        // Strictly feasible start: tau so that S > 0, v so that unom = 0.
        let mut tau = DVector::from_element(nb, 1.0);
        {
            // lambda_max of P^{-1/2} G'G P^{-1/2} bounds the tau needed.
            let lam = self.gtg.clone().symmetric_eigenvalues().max();
            let pmin = self
                .blocks
                .iter()
                .map(|p| p.clone().symmetric_eigenvalues().min())
                .fold(f64::INFINITY, f64::min);
            tau.fill(2.0 * lam / pmin + 1.0);
        }
        let mut v = self
            .pred
            .uv
            .clone()
            .lu()
            .solve(&(-&u0nom))
            .ok_or_else(|| MpcError::Setup("input map not invertible".into()))?;

        struct Eval {
            f: f64,
            phi: f64,
            grad: DVector<f64>,
            hess: DMatrix<f64>,
        }
        let eval =
            |tau: &DVector<f64>, v: &DVector<f64>, t: f64, need_derivs: bool| -> Option<Eval> {
                let s = self.s_matrix(tau);
                let chol = s.cholesky()?;
                let unom = &u0nom + &self.pred.uv * v;
                let sp = &limit - &unom;
                let sm = &limit + &unom;
                if sp.iter().chain(sm.iter()).any(|&x| x <= 0.0) {
                    return None;
                }
                let e = &e0 + &self.pred.ev * v;
                let c = &c0 + &self.m * v;
                let g = chol.solve(&c);
                let f = tau.sum() + e.norm_squared() + c.dot(&g);
                let logdet: f64 = chol.l_dirty().diagonal().iter().map(|d| 2.0 * d.ln()).sum();
                let phi = t * f - logdet - sp.iter().chain(sm.iter()).map(|x| x.ln()).sum::<f64>();
                if !need_derivs {
                    return Some(Eval {
                        f,
                        phi,
                        grad: DVector::zeros(0),
                        hess: DMatrix::zeros(0, 0),
                    });
                }
                let sinv = chol.inverse();
                let p: Vec<DVector<f64>> = (0..nb)
                    .map(|i| &self.blocks[i] * g.rows(2 * i, 2))
                    .collect();
                let mut grad = DVector::zeros(nb + nv);
                let mut hess = DMatrix::zeros(nb + nv, nb + nv);
                for i in 0..nb {
                    let gi = g.rows(2 * i, 2);
                    let sii = sinv.view((2 * i, 2 * i), (2, 2));
                    grad[i] = t * (1.0 - gi.dot(&p[i])) - (sii * &self.blocks[i]).trace();
                    for j in 0..=i {
                        let sij = sinv.view((2 * i, 2 * j), (2, 2));
                        let hf = 2.0 * p[i].dot(&(sij * &p[j]));
                        let hb =
                            (sij * &self.blocks[j] * sij.transpose() * &self.blocks[i]).trace();
                        hess[(i, j)] = t * hf + hb;
                        hess[(j, i)] = hess[(i, j)];
                    }
                }
                let gv = (self.pred.ev.transpose() * &e + self.m.transpose() * &g) * (2.0 * t);
                let wlin = sp.map(|x| 1.0 / x) - sm.map(|x| 1.0 / x);
                let gv = gv + self.pred.uv.transpose() * wlin;
                grad.rows_mut(nb, nv).copy_from(&gv);
                let sinv_m = &sinv * &self.m;
                let hvv = (&self.evtev + self.m.transpose() * &sinv_m) * (2.0 * t);
                let d2 = DVector::from_iterator(
                    2 * n,
                    sp.iter()
                        .zip(sm.iter())
                        .map(|(a, b)| 1.0 / (a * a) + 1.0 / (b * b)),
                );
                let hlin = self.pred.uv.transpose() * DMatrix::from_diagonal(&d2) * &self.pred.uv;
                hess.view_mut((nb, nb), (nv, nv)).copy_from(&(hvv + hlin));
                for j in 0..nb {
                    // -2 t M' S^{-1}[:, block j] p_j
                    let col = sinv_m.rows(2 * j, 2).transpose() * &p[j] * (-2.0 * t);
                    hess.view_mut((nb, j), (nv, 1)).copy_from(&col);
                    hess.view_mut((j, nb), (1, nv)).copy_from(&col.transpose());
                }
                Some(Eval { f, phi, grad, hess })
            };

        let mut t = {
            let f0 = eval(&tau, &v, 1.0, false)
                .ok_or_else(|| MpcError::Solver("no strictly feasible start".into()))?
                .f;
            nu_barrier / f0.abs().max(1.0)
        };
        let mut newton = 0u32;
        let mut f_last;
        loop {
            // Centering: damped Newton on phi_t.
            loop {
                let ev = eval(&tau, &v, t, true)
                    .ok_or_else(|| MpcError::Solver("left the feasible set".into()))?;
                f_last = ev.f;
                let step = match ev.hess.clone().cholesky() {
                    Some(ch) => ch.solve(&(-&ev.grad)),
                    None => ev
                        .hess
                        .clone()
                        .lu()
                        .solve(&(-&ev.grad))
                        .ok_or_else(|| MpcError::Solver("singular Newton system".into()))?,
                };
                let decrement = -ev.grad.dot(&step);
                newton += 1;
                // Below this the decrement is rounding noise of phi (of size t f 1e-16).
                let floor = 2e-10f64.max(1e-13 * t * ev.f.abs());
                if decrement < floor || newton >= self.settings.max_newton {
                    break;
                }
                let (dt, dv) = (
                    step.rows(0, nb).into_owned(),
                    step.rows(nb, nv).into_owned(),
                );
                let mut alpha = 1.0;
                loop {
                    let (nt, nvv) = (&tau + &dt * alpha, &v + &dv * alpha);
                    if let Some(trial) = eval(&nt, &nvv, t, false) {
                        if trial.phi <= ev.phi - 0.25 * alpha * decrement {
                            tau = nt;
                            v = nvv;
                            break;
                        }
                    }
                    alpha *= 0.5;
                    if alpha < 1e-6 {
                        break;
                    }
                }
                if alpha < 1e-6 {
                    // No progress possible at this t: numerically centred.
                    break;
                }
            }
            if nu_barrier / t <= self.settings.rel_gap * f_last.abs().max(1.0)
                || newton >= self.settings.max_newton
            {
                break;
            }
            t *= self.settings.mu;
        }
        let final_eval = eval(&tau, &v, t, false)
            .ok_or_else(|| MpcError::Solver("final point infeasible".into()))?;
        let gap_ok = nu_barrier / t <= 1e-6 * final_eval.f.abs().max(1.0);
        let status = if newton < self.settings.max_newton && gap_ok {
            SolveStatus::Solved
        } else if gap_ok {
            SolveStatus::AlmostSolved
        } else {
            return Err(MpcError::Solver(format!(
                "no convergence in {newton} Newton steps"
            )));
        };
        let unom = &u0nom + &self.pred.uv * &v;
        let xs = &self.pred.xx * DVector::from_column_slice(x0) + &self.pred.xv * &v;
        let e = &e0 + &self.pred.ev * &v;
        let sol = Solution {
            u: unom.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            x: xs.as_slice().chunks(2).map(|c| c.to_vec()).collect(),
            cost: e.norm_squared(),
            gamma: final_eval.f,
            status,
            iterations: newton,
            solve_time_s: t_start.elapsed().as_secs_f64(),
        };
        Ok((
            sol,
            RtDetail {
                tau,
                v,
                nominal_cost: e.norm_squared(),
            },
        ))
    }

    /// [`Self::solve_detailed`] without the extra outputs.
    pub fn solve(&self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        self.solve_detailed(x0, refs).map(|(s, _)| s)
    }
}

#[cfg(test)]
mod tests;
