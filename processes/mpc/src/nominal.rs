//! The nominal MPC: cost (8) of seed 000 on the nominal linear model, as a QP solved by Clarabel.
//!
//! minimise  sum_{j=1..N} |x(k+j|k) - r_j|_Q^2 + sum_{j=0..N-1} |u(k+j|k)|_R^2
//! s.t.      x(k+j+1|k) = A x(k+j|k) + B u(k+j|k),  |u_i| <= u_max.
//!
//! Condensed (X = Phi x0 + Gamma U), this is 1/2 U' P U + q' U with P = 2 (Gamma' Qb Gamma + Rb)
//! and q = 2 Gamma' Qb (Phi x0 - Rf). P and the constraint matrix never change, so the Clarabel
//! solver is built once (presolve off) and each step only updates q.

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
}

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
        })
    }

    /// The horizon N.
    pub fn horizon(&self) -> usize {
        self.prediction.horizon
    }

    /// Solves one step from state `x0` with references `refs` (`refs[j]` for x(k+j+1|k)).
    pub fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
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
        let u: Vec<Vec<f64>> = sol.x.chunks(self.nu).map(|c| c.to_vec()).collect();
        let uv = DVector::from_column_slice(&sol.x);
        let xs = &self.prediction.phi * &x0v + &self.prediction.input_map * &uv;
        let x: Vec<Vec<f64>> = xs.as_slice().chunks(self.nx).map(|c| c.to_vec()).collect();
        Ok(Solution {
            u,
            x,
            cost: sol.obj_val + constant,
            gamma: f64::NAN,
            status,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
        })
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
    use stack_golden::nominal_qp::Golden;

    /// Against cvxpy (Clarabel, cross-checked in the script with OSQP and an exact active-set
    /// solve): tests/golden/nominal_mpc_qp.json from tools/reference/make_golden.py.
    #[test]
    fn matches_independent_qp_solutions() {
        let golden: Golden = stack_golden::load("nominal_mpc_qp.json");
        let mut active = 0;
        for c in &golden.cases {
            let model = DiscreteModel {
                a: mat(&c.A),
                b: mat(&c.B),
                dt: 0.1,
            };
            let mut mpc =
                NominalMpc::new(&model, &mat(&c.Q), &mat(&c.R), c.N, c.umax, 1.0).unwrap();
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
