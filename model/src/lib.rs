//! The robots' models, below every process: what the simulator integrates, what the controllers
//! and the DAC predict with, and what the offline synthesis linearises. One source of truth,
//! built from the `[model]` / `[arm]` sections of the graph config.
//!
//! - [`wheelchair`]: seed 000 §2.2, eq. (1) (torques to v, ω) and eq. (2) (kinematics), RK4,
//!   and the bounded braking law the plant's watchdog and the DAC's safe stop share.
//! - [`linear`]: the linear model of eq. (1) and its zero-order-hold discretisation (seed 000
//!   eq. 5 without uncertainty), and the general ZOH the arm's synthesis uses (seed 001 eq. 9).
//! - [`arm`]: seed 001 §2, eqs. (1)-(2) of the flexible two-axis robot with the analytic
//!   Jacobians of its linearisation (eq. 3), RK4 and the measurement z = [q_m; q̈].
//!
//! This crate depends on nothing of the stack but its config schema: no IPC, no process shell,
//! no solver. A real driver, the simulator and every controller use the same model.

pub mod arm;
pub mod linear;
pub mod wheelchair;
