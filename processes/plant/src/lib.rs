//! The simulated plant: the world the wheelchair drives in, and one simulated tick of each robot.
//!
//! The robots' equations live in `stack-model` (the wheelchair of seed 000 eqs. 1-2, the
//! flexible arm of seed 001 eqs. 1-3); this crate adds what only a simulator has: [`world`]
//! (circular obstacles, clearance, collisions), [`sensor`] (the range scanner that sees them),
//! [`sim`] (one wheelchair tick: watchdog,
//! saturation, RK4 with the *true* parameters, world update) and [`arm_sim`] (one arm tick with
//! brakes, saturation and the scheduled load disturbance); both implement
//! [`simulated::SimulatedPlant`]. The binary `stack-plant` is the thin
//! shell: it subscribes to `plant/actuator` and publishes `plant/state`.
//!
//! **Driver boundary.** The pair of topics (actuator in, state out) is the whole interface. A real
//! driver is another binary that serves the same two topics with the same sample types (see
//! `examples/`); swapping it in is a change of `processes.plant.binary` in the graph config.

pub mod arm_sim;
pub mod node;
pub mod sensor;
pub mod sim;
pub mod simulated;
pub mod world;
