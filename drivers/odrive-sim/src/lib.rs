//! The simulated ODrive: the protocol side of a two-axis drive ([`drive`]) on a pseudo-terminal
//! ([`pty`]), with protocol faults on its replies ([`faults`]), backed by the wheelchair
//! simulator of `stack-plant` (the true parameters, the world, the range scanner). The binary
//! `stack-odrive-sim` runs it in the HIL graph, where it also publishes what the world
//! simulation publishes in the simulated graph: `sensor/range` and `plant/collision`
//! (ARCHITECTURE.md says why); the plant state comes from the driver's odometry.

pub mod drive;
pub mod faults;
pub mod pty;
