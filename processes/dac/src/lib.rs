//! The DA converter (seed 000 §5): turns the MPC's plan into a fast actuator signal.
//!
//! The pure core is [`converter::Dac`]: each output tick it picks the plan interval that `now`
//! falls in and evaluates the interpolant of order m ([`sampling`]); with no fresh plan it follows
//! the plan's tail (the predicted future inputs), and when the plan is exhausted or the state is
//! stale it switches to a bounded safe-stop law ([`safe_stop`]). Every output carries the mode and
//! the order. For the flexible arm (seed 001) the converter is a zero-order [`hold`] of the
//! controller's u(k). The wheelchair's converter runs behind the guard ([`guarded`]: the last
//! link before the actuators). Both implement [`output::Converter`]; the `stack-dac` binary is the thin
//! shell (one 1 kHz loop on absolute deadlines) around either.

pub mod converter;
pub mod guarded;
pub mod hold;
pub mod node;
pub mod output;
pub mod safe_stop;
pub mod sampling;
pub mod selection;
