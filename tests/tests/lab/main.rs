//! The lab-command tests, one binary (`cargo test -p stack-tests --test lab`): `stack bmi`,
//! `stack sweep` and `stack plot` from outside, and the mutation fuzzing of every reader of
//! outside input.

mod bmi_cli;
mod bmi_tangent;
mod fuzz;
mod sweep_cli;
