//! The MPC: reference generation and the controllers of the seeds, as pure cores.
//!
//! [`reference`] turns the path, the BMI command and the pose into (v, omega) references over the
//! horizon (seed 000 §6); [`nominal`] is the nominal MPC (cost 8 of seed 000, a QP on Clarabel);
//! [`planner`] ties them into one deterministic `plan(inputs) -> plan` step used alike by the
//! `stack-mpc` process (solver on a worker thread) and by the in-process scenario runner.
//!
//! Seed 001's online controller is the fixed linear system `stack synth` computes (observer +
//! gain + Youla parameter), run from the controller file of `stack_synth::controller`.

pub mod condensed;
pub mod minimax;
pub mod nominal;
pub mod planner;
pub mod reference;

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
