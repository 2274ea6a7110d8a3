//! The contract between the plant process's one loop and a simulated robot: advance one step
//! under the latest actuator command (or none), report what happened, publish the state.

use stack_ipc::{CollisionEvent, PlantCounters, PlantState, RangeScan};

/// The latest actuator command and its age, s (None if none ever arrived).
pub type LatestCommand<'a> = Option<(&'a [f64; 2], f64)>;

/// What the plant process's loop needs of a simulated robot.
pub trait SimulatedPlant {
    /// Advances by `dt` s at scenario time `t` under the latest command and its age in s (None
    /// if none ever arrived; a command older than the watchdog limit brakes). Returns the
    /// collisions that began in this step (their stamps are the loop's).
    fn advance(&mut self, t: f64, dt: f64, command: LatestCommand) -> Vec<CollisionEvent>;
    /// The state sample to publish now (the loop stamps it).
    fn sample(&mut self) -> PlantState;
    /// Continues from the last state an earlier run published (a restarted plant resumes where
    /// the chair is, not at the initial pose); false if the sample does not fit this plant.
    fn resume(&mut self, last: &PlantState) -> bool;
    /// The range scan due at scenario time `t` (stamped `stamp_ns`), if one is due and not lost.
    fn sense(&mut self, t: f64, stamp_ns: u64) -> Option<RangeScan>;
    /// True once the robot stands still (the loop's shutdown brakes until then).
    fn at_rest(&self) -> bool;
    /// The process is ending: from now on the brakes are the shutdown's, not the watchdog's
    /// (they are not counted as watchdog brakes).
    fn shutdown(&mut self);
    /// The plant's counters.
    fn counters(&self) -> PlantCounters;
    /// One line for the exit report.
    fn exit_line(&self) -> String;
}
