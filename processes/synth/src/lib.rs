//! Offline synthesis of seed 001's controllers for the flexible two-axis robot, as pure code.
//!
//! [`model`] linearises the robot of `stack_model::arm` (eq. 3) and discretises it (eq. 9);
//! [`riccati`] solves the Riccati and Lyapunov equations; [`lqg`] is §3.1 (eqs. 4-8),
//! [`predictive`] §3.2 (eqs. 10-15); [`youla`] robustifies the MPC with a Youla-Kučera parameter
//! (§4, eqs. 16-22) through [`lmi`] on Clarabel; [`lti`] computes frequency responses and the
//! independent H∞ norm that checks every γ; [`balance`] reduces Q by balanced truncation (§5.3);
//! [`closed_loop`] assembles the transfers T_ub, T_yb of §5.2. Every controller ends as one fixed
//! discrete linear system from [z; r] to u ([`controller`]: the file format and its online step),
//! which the mpc process runs. [`design`] runs all of it from a graph config and writes the
//! controller file. [`conic`] holds the Clarabel data helpers (CSC, PSD-triangle index map) that
//! the Youla LMI and the wheelchair's minimax-exact share.
//!
//! This crate depends on the model and the config only: no IPC, no process shell, no simulator.

pub mod balance;
pub mod closed_loop;
pub mod conic;
pub mod controller;
pub mod design;
pub mod lmi;
pub mod lqg;
pub mod lti;
pub mod model;
pub mod predictive;
pub mod riccati;
pub mod youla;

/// Linking: clarabel's SDP support needs BLAS/LAPACK; Debian's OpenBLAS provides both.
extern crate blas_src as _;
extern crate lapack_src as _;
extern crate openblas_src as _;

/// Why a synthesis step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SynthError {
    /// A tuning value is out of range or of the wrong size.
    #[error("config: {0}")]
    Config(String),
    /// A numerical step failed (no stabilising solution, singular matrix).
    #[error("numerics: {0}")]
    Numerics(String),
    /// A closed loop that must be stable is not (spectral radius given).
    #[error("unstable: spectral radius {0}")]
    Unstable(f64),
    /// The SDP solver failed.
    #[error("solver: {0}")]
    Solver(String),
}
