//! The MPC: reference generation and the controllers of the seeds, as pure cores.
//!
//! [`control`] is the contract between the mpc process's one loop and a robot's core (a period's
//! job, its solve on the worker thread, the plan sample built from a solution). The wheelchair's
//! core ([`wheelchair`]) is the BMI [`latch`], the reference stage of [`reference`] (the path,
//! the half-oval evasion, pure pursuit; seed 000 §6) and the controller of [`planner`]: the
//! nominal MPC ([`nominal`], cost 8 of seed 000, a box-constrained QP over the [`condensed`]
//! prediction by the warm-started active set of [`box_qp`], Clarabel its fallback) or the minimax robust MPC ([`minimax`], seed 000 §3-4). The flexible arm's core
//! ([`arm`], seed 001) is the set-point schedule and the fixed linear system `stack synth`
//! computes (observer + gain + Youla parameter), run from the controller file of
//! `stack_synth::controller`. The `stack-mpc` process and the scenario runner drive the same
//! cores.

pub mod arm;
pub mod box_qp;
pub mod condensed;
pub mod control;
pub mod dense;
pub mod latch;
pub mod minimax;
pub mod node;
pub mod nominal;
pub mod planner;
pub mod reference;
pub mod trajectory;
pub mod wheelchair;

/// Linking: clarabel's SDP support needs BLAS/LAPACK; Debian's OpenBLAS provides both.
extern crate blas_src as _;
extern crate lapack_src as _;
extern crate openblas_src as _;

use stack_ipc::SolveStatus;

/// One solved MPC step.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// u(k|k) .. u(k+N-1|k).
    pub u: Vec<Vec<f64>>,
    /// Predicted x(k+1|k) .. x(k+N|k) (nominal model).
    pub x: Vec<Vec<f64>>,
    /// Cost J of eq. (8) at the optimum.
    pub cost: f64,
    /// Certified worst-case cost (minimax controllers); NaN for nominal.
    pub gamma: f64,
    /// Solver status (only Solved / AlmostSolved reach a Solution).
    pub status: SolveStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solver time, s.
    pub solve_time_s: f64,
}

/// Why an MPC step produced no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpcError {
    /// Building the problem failed.
    #[error("MPC setup: {0}")]
    Setup(String),
    /// Inputs of the wrong size or not finite.
    #[error("MPC input: {0}")]
    Dimension(String),
    /// The solver did not reach a solution.
    #[error("solver: {0}")]
    Solver(String),
}
