//! The plant: seed 000's torque-driven wheelchair and the world it drives in, and seed 001's
//! flexible two-axis robot ([`arm`]: eqs. 1-3; [`arm_sim`]: one simulated tick).
//!
//! The pure core is [`wheelchair`] (eqs. 1-2, RK4, the braking law), [`linear`] (the linear model
//! of eq. 1 and its ZOH discretisation, the one source every controller and the DAC's internal
//! model take their model from), [`world`] (circular obstacles, clearance, collisions) and [`sim`]
//! (one plant tick: watchdog, integration, collision bookkeeping). The binary `stack-plant` is the
//! thin shell: it subscribes to `plant/actuator` and publishes `plant/state`.
//!
//! **Driver boundary.** The pair of topics (actuator in, state out) is the whole interface. A real
//! wheelchair driver is another binary that serves the same two topics with the same sample types;
//! swapping it in is a change of `processes.plant.binary` in the graph config.

pub mod arm;
pub mod arm_sim;
pub mod linear;
pub mod sim;
pub mod wheelchair;
pub mod world;
