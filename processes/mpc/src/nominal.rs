//! The nominal MPC: cost (8) of seed 000 on the nominal linear model, as a box-constrained QP.
//!
//! minimise  sum_{j=1..N} |x(k+j|k) - r_j|_Q^2 + sum_{j=0..N-1} |u(k+j|k)|_R^2
//! s.t.      x(k+j+1|k) = A x(k+j|k) + B u(k+j|k),  |u_i| <= u_max.
//!
//! Condensed (X = Phi x0 + Gamma U), this is 1/2 U' P U + q' U with P = 2 (Gamma' Qb Gamma + Rb)
//! and q = 2 Gamma' Qb (Phi x0 - Rf). P and the box never change. Each step is solved by the
//! active-set method of [`crate::box_qp`], warm-started from the previous step's solution shifted
//! by one period; if that fails it is solved cold, and if that fails too, by Clarabel (built once,
//! presolve off, each step only updates q). Clarabel is also the cross-check in the tests and the
//! baseline of the benchmark ([`NominalMpc::solve_clarabel`]).

use crate::box_qp::BoxQp;
use crate::condensed::{Condensed, block_diag};
use crate::{MpcError, Solution};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use stack_ipc::SolveStatus;
use stack_model::linear::DiscreteModel;
use stack_synth::conic::dense_to_csc;

/// The nominal MPC of one horizon, with its solver kept between steps.
pub struct NominalMpc {
    prediction: Condensed,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q_bar: DMatrix<f64>,
    /// 2 Gamma' Qb, so q = lin (Phi x0 - Rf).
    lin: DMatrix<f64>,
    nu: usize,
    nx: usize,
    solver: DefaultSolver<f64>,
    p_upper: CscMatrix<f64>,
    box_qp: BoxQp,
    u_max: f64,
    /// The previous step's U, the warm start of the next.
    last: Option<Vec<f64>>,
    /// Active-set iterations a step may take before the next path is tried.
    pub active_set_budget: u32,
    /// How the steps were solved.
    pub stats: QpStats,
}

/// Which path solved the nominal QP's steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QpStats {
    /// Active set from the shifted previous solution.
    pub warm: u64,
    /// Active set from U = 0 (first step, or the warm start failed).
    pub cold: u64,
    /// Clarabel (both active-set runs failed).
    pub clarabel: u64,
}

/// Active-set iterations a step may take before the next path is tried (default).
pub const ACTIVE_SET_BUDGET: u32 = 100;

/// Clarabel settings used by the MPC: quiet, presolve off (so data can be updated), bounded time.
pub fn settings(time_limit_s: f64) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(100)
        .time_limit(time_limit_s)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_ktratio(1e-8)
        .build()
        .unwrap_or_default()
}

impl NominalMpc {
    /// Builds the QP for `model`, weights `q` (on x) and `r` (on u), horizon and input bound.
    pub fn new(
        model: &DiscreteModel,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        horizon: usize,
        u_max: f64,
        time_limit_s: f64,
    ) -> Result<Self, MpcError> {
        let (nx, nu) = (model.a.nrows(), model.b.ncols());
        let prediction = Condensed::new(model, horizon);
        let q_bar = block_diag(q, horizon);
        let r_bar = block_diag(r, horizon);
        let g = &prediction.input_map;
        let p = (g.transpose() * &q_bar * g + r_bar) * 2.0;
        let p = (&p + p.transpose()) * 0.5;
        let lin = g.transpose() * &q_bar * 2.0;
        let nvar = nu * horizon;
        // Box: [I; -I] U + s = [u_max; u_max], s >= 0.
        let mut a_box = DMatrix::zeros(2 * nvar, nvar);
        for i in 0..nvar {
            a_box[(i, i)] = 1.0;
            a_box[(nvar + i, i)] = -1.0;
        }
        let b_box = vec![u_max; 2 * nvar];
        let box_qp = BoxQp::new(p.as_slice(), nvar);
        let p_upper = dense_to_csc(&p, true);
        let a_csc = dense_to_csc(&a_box, false);
        let cones = [SupportedConeT::NonnegativeConeT(2 * nvar)];
        let solver = DefaultSolver::new(
            &p_upper,
            &vec![0.0; nvar],
            &a_csc,
            &b_box,
            &cones,
            settings(time_limit_s),
        )
        .map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        Ok(Self {
            prediction,
            a: model.a.clone(),
            b: model.b.clone(),
            q_bar,
            lin,
            nu,
            nx,
            solver,
            p_upper,
            box_qp,
            u_max,
            last: None,
            active_set_budget: ACTIVE_SET_BUDGET,
            stats: QpStats::default(),
        })
    }

    /// The horizon N.
    pub fn horizon(&self) -> usize {
        self.prediction.horizon
    }

    /// Checks one step's inputs and returns (q, constant) of the QP.
    fn step_data(&self, x0: &[f64], refs: &[Vec<f64>]) -> Result<(DVector<f64>, f64), MpcError> {
        let n = self.prediction.horizon;
        if x0.len() != self.nx || refs.len() != n || refs.iter().any(|r| r.len() != self.nx) {
            return Err(MpcError::Dimension(format!(
                "x0 {} (want {}), {} references (want {n} of {})",
                x0.len(),
                self.nx,
                refs.len(),
                self.nx
            )));
        }
        if x0
            .iter()
            .chain(refs.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(MpcError::Dimension("non-finite state or reference".into()));
        }
        let x0v = DVector::from_column_slice(x0);
        let rf = DVector::from_iterator(n * self.nx, refs.iter().flatten().copied());
        let free = &self.prediction.phi * &x0v - &rf;
        let q = &self.lin * &free;
        let constant = (free.transpose() * &self.q_bar * &free)[(0, 0)];
        let nf = free.len();
        crate::dense::flops::add(
            crate::dense::flops::Kernel::Other,
            crate::dense::flops::product(nf, self.nx, 1)
                + crate::dense::flops::product(q.len(), nf, 1)
                + crate::dense::flops::product(1, nf, nf)
                + 2.0 * nf as f64,
        );
        Ok((q, constant))
    }

    fn solution(
        &self,
        x0: &[f64],
        u: &[f64],
        cost: f64,
        status: SolveStatus,
        it: u32,
        time_s: f64,
    ) -> Solution {
        let uv = DVector::from_column_slice(u);
        let xs = &self.prediction.phi * DVector::from_column_slice(x0)
            + &self.prediction.input_map * &uv;
        Solution {
            u: u.chunks(self.nu).map(|c| c.to_vec()).collect(),
            x: xs.as_slice().chunks(self.nx).map(|c| c.to_vec()).collect(),
            cost,
            gamma: f64::NAN,
            status,
            iterations: it,
            solve_time_s: time_s,
        }
    }

    /// Solves one step from state `x0` with references `refs` (`refs[j]` for x(k+j+1|k)): the
    /// active-set method warm-started from the previous step's U shifted by one period, cold
    /// (from U = 0) if that fails, Clarabel if that fails too. Keeps U for the next step.
    pub fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        let t_start = std::time::Instant::now();
        let (q, constant) = self.step_data(x0, refs)?;
        let nvar = q.len();
        let (lo, hi) = (vec![-self.u_max; nvar], vec![self.u_max; nvar]);
        // U shifted by one period, its last input repeated (a start of the wrong size is no
        // start: the cold path takes over).
        let warm = self
            .last
            .take()
            .filter(|prev| prev.len() == nvar)
            .map(|prev| {
                let mut shifted = prev[self.nu..].to_vec();
                shifted.extend_from_slice(&prev[nvar - self.nu..]);
                shifted
            });
        let mut found = warm.as_deref().and_then(|start| {
            self.box_qp
                .solve(q.as_slice(), &lo, &hi, Some(start), self.active_set_budget)
        });
        if found.is_some() {
            self.stats.warm += 1;
        } else {
            found = self
                .box_qp
                .solve(q.as_slice(), &lo, &hi, None, self.active_set_budget);
            self.stats.cold += found.is_some() as u64;
        }
        let sol = match found {
            Some(s) => self.solution(
                x0,
                &s.x,
                s.objective + constant,
                SolveStatus::Solved,
                s.iterations,
                t_start.elapsed().as_secs_f64(),
            ),
            None => {
                self.stats.clarabel += 1;
                self.solve_clarabel(x0, refs)?
            }
        };
        self.last = Some(sol.u.iter().flatten().copied().collect());
        Ok(sol)
    }

    /// Solves one step by Clarabel's interior-point method (the cross-check and the fallback);
    /// leaves the warm start alone.
    pub fn solve_clarabel(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        let (q, constant) = self.step_data(x0, refs)?;
        self.solver
            .update_q(&q.as_slice().to_vec())
            .map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        self.solver.solve();
        let sol = &self.solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            other => return Err(MpcError::Solver(format!("{other:?}"))),
        };
        let (x, cost, it, time) = (
            sol.x.clone(),
            sol.obj_val + constant,
            sol.iterations,
            sol.solve_time,
        );
        Ok(self.solution(x0, &x, cost, status, it, time))
    }

    /// Forgets the previous step: the next [`Self::solve`] starts cold.
    pub fn reset_warm_start(&mut self) {
        self.last = None;
    }

    /// Sets the U the next [`Self::solve`] shifts for its warm start (tests).
    pub fn set_warm_start(&mut self, u: Vec<f64>) {
        self.last = Some(u);
    }

    /// The model (A, B) the controller predicts with.
    pub fn model(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.a, &self.b)
    }

    /// Number of non-zeros of P's upper triangle (for reports).
    pub fn p_nnz(&self) -> usize {
        self.p_upper.nnz()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_golden::matrix as mat;
    use stack_golden::nominal_qp::{Case, Golden};

    /// The controller of one golden case (dt = 0.1 s, a 1 s time limit).
    fn golden_mpc(c: &Case) -> NominalMpc {
        let model = DiscreteModel {
            a: mat(&c.A),
            b: mat(&c.B),
            dt: 0.1,
        };
        NominalMpc::new(&model, &mat(&c.Q), &mat(&c.R), c.N, c.umax, 1.0).unwrap()
    }

    /// Against cvxpy (Clarabel, cross-checked in the script with OSQP and an exact active-set
    /// solve): tests/golden/nominal_mpc_qp.json from tools/reference/make_golden.py.
    #[test]
    fn matches_independent_qp_solutions() {
        let golden: Golden = stack_golden::load("nominal_mpc_qp.json");
        let mut active = 0;
        for c in &golden.cases {
            let mut mpc = golden_mpc(c);
            let s = mpc.solve(&c.x0, &c.r).unwrap();
            let scale = c.U.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
            for (j, (got, want)) in s.u.iter().zip(&c.U).enumerate() {
                for i in 0..2 {
                    assert!(
                        (got[i] - want[i]).abs() < 1e-6 * scale,
                        "{} u[{j}][{i}]: {} vs {}",
                        c.label,
                        got[i],
                        want[i]
                    );
                }
            }
            assert!(
                (s.cost - c.cost).abs() < 1e-6 * c.cost.abs().max(1.0),
                "{}: cost {} vs {}",
                c.label,
                s.cost,
                c.cost
            );
            active += c.any_active as usize;
        }
        assert!(active >= 5, "the golden set exercises active bounds");
    }

    /// Unconstrained case against the closed form U* = -P^{-1} q (no solver involved).
    #[test]
    fn inactive_bounds_equal_closed_form() {
        let a = DMatrix::from_row_slice(2, 2, &[0.99, 0.0, 0.0, 0.98]);
        let b = DMatrix::from_row_slice(2, 2, &[0.05, 0.05, 0.04, -0.04]);
        let model = DiscreteModel { a, b, dt: 0.1 };
        let q = DMatrix::from_row_slice(2, 2, &[125.0, 0.0, 0.0, 15.0]);
        let r = DMatrix::from_row_slice(2, 2, &[0.55, 0.0, 0.0, 0.15]);
        let mut mpc = NominalMpc::new(&model, &q, &r, 6, 1e6, 1.0).unwrap();
        let refs = vec![vec![0.5, 0.1]; 6];
        let s = mpc.solve(&[0.0, 0.0], &refs).unwrap();
        let p = Condensed::new(&model, 6);
        let qb = block_diag(&q, 6);
        let h = p.input_map.transpose() * &qb * &p.input_map + block_diag(&r, 6);
        let rf = DVector::from_iterator(12, refs.iter().flatten().copied());
        let g = p.input_map.transpose() * &qb * (-rf);
        let u = h.lu().solve(&(-g)).unwrap();
        for (j, uj) in s.u.iter().enumerate() {
            for i in 0..2 {
                assert!((uj[i] - u[2 * j + i]).abs() < 1e-6 * u.amax(), "{j},{i}");
            }
        }
    }

    fn same_plan(a: &Solution, b: &Solution, what: &str) {
        let scale = b.u.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
        for (got, want) in a.u.iter().flatten().zip(b.u.iter().flatten()) {
            assert!((got - want).abs() < 1e-6 * scale, "{what}: {got} vs {want}");
        }
        assert!(
            (a.cost - b.cost).abs() < 1e-6 * b.cost.abs().max(1.0),
            "{what}: cost"
        );
    }

    /// Along the closed loop (cruise, evasion), every warm-started active-set step gives
    /// Clarabel's plan to 1e-6; the warm path is the one that ran.
    #[test]
    fn warm_steps_match_clarabel_along_a_closed_loop() {
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.controller = stack_config::Controller::Nominal;
        let steps = crate::trajectory::closed_loop(&cfg, (0.12, 0.03), 60).unwrap();
        let crate::planner::ControllerImpl::Nominal(mut reference) =
            crate::planner::ControllerImpl::new(&cfg.mpc, &cfg.model).unwrap()
        else {
            panic!()
        };
        let crate::planner::ControllerImpl::Nominal(mut mpc) =
            crate::planner::ControllerImpl::new(&cfg.mpc, &cfg.model).unwrap()
        else {
            panic!()
        };
        for (k, (step, _)) in steps.iter().enumerate() {
            let s = mpc.solve(&step.x0, &step.refs).unwrap();
            let c = reference.solve_clarabel(&step.x0, &step.refs).unwrap();
            same_plan(&s, &c, &format!("step {k}"));
        }
        assert_eq!(mpc.stats.warm, 59, "{:?}", mpc.stats);
        assert_eq!(mpc.stats.cold, 1);
    }

    /// Warm starts on the golden cases (active bounds included): a neighbouring problem first,
    /// then the golden one from its shifted solution; the answer is still cvxpy's.
    #[test]
    fn warm_start_on_golden_cases_keeps_the_answer() {
        let golden: Golden = stack_golden::load("nominal_mpc_qp.json");
        for c in &golden.cases {
            let mut mpc = golden_mpc(c);
            let x_near: Vec<f64> = c.x0.iter().map(|v| 0.9 * v + 0.05).collect();
            mpc.solve(&x_near, &c.r).unwrap();
            let s = mpc.solve(&c.x0, &c.r).unwrap();
            assert_eq!(mpc.stats.warm, 1, "{}", c.label);
            let scale = c.U.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
            for (got, want) in s.u.iter().flatten().zip(c.U.iter().flatten()) {
                assert!(
                    (got - want).abs() < 1e-6 * scale,
                    "{}: {got} vs {want}",
                    c.label
                );
            }
        }
    }

    /// A warm start that cannot be used (not finite, wrong length) falls back to the cold
    /// active set; with no active-set budget at all, to Clarabel; the answer is the same.
    #[test]
    fn failed_warm_starts_fall_back() {
        let cfg = {
            let mut c = stack_config::default_wheelchair();
            c.mpc.controller = stack_config::Controller::Nominal;
            c
        };
        let crate::planner::ControllerImpl::Nominal(mut mpc) =
            crate::planner::ControllerImpl::new(&cfg.mpc, &cfg.model).unwrap()
        else {
            panic!()
        };
        let n = mpc.horizon();
        let refs = vec![vec![1.0, 0.3]; n];
        let x0 = [0.4, -0.1];
        let want = mpc.solve_clarabel(&x0, &refs).unwrap();
        mpc.set_warm_start(vec![f64::NAN; 2 * n]);
        same_plan(&mpc.solve(&x0, &refs).unwrap(), &want, "NaN start");
        mpc.set_warm_start(vec![0.0; 3]);
        same_plan(&mpc.solve(&x0, &refs).unwrap(), &want, "short start");
        assert_eq!(
            mpc.stats,
            QpStats {
                warm: 0,
                cold: 2,
                clarabel: 0
            }
        );
        mpc.active_set_budget = 0;
        same_plan(&mpc.solve(&x0, &refs).unwrap(), &want, "Clarabel");
        assert_eq!(mpc.stats.clarabel, 1);
    }

    #[test]
    fn bad_dimensions_are_errors() {
        let model = DiscreteModel {
            a: DMatrix::identity(2, 2),
            b: DMatrix::identity(2, 2),
            dt: 0.1,
        };
        let mut mpc = NominalMpc::new(
            &model,
            &DMatrix::identity(2, 2),
            &DMatrix::identity(2, 2),
            3,
            1.0,
            1.0,
        )
        .unwrap();
        assert!(mpc.solve(&[0.0], &vec![vec![0.0, 0.0]; 3]).is_err());
        assert!(
            mpc.solve(&[0.0, f64::NAN], &vec![vec![0.0, 0.0]; 3])
                .is_err()
        );
    }
}
