//! The ODrive driver's core: the ASCII protocol's lines ([`codec`]), an axis's registers and
//! their mapping to a fault ([`axis`]), odometry from the two wheel encoders ([`odometry`]), the
//! command watchdog and torque limits ([`command`]), the serial port ([`port`]), one connection's
//! protocol session without I/O ([`session`]). The link budget
//! is checked by the config at load (`stack_config::link_budget`). The binary
//! `stack-odrive-driver` serves the plant topics (actuator in, state out) over a real or
//! simulated ODrive (firmware 0.5.x, two wheel axes in torque mode).

pub mod axis;
pub mod codec;
pub mod command;
pub mod odometry;
pub mod port;
pub mod session;

pub use stack_config::{LinkBudget, link_budget};
