//! The contract between the dac process's one loop and a robot's converter: the newest plan in,
//! the newest plant state in (when the converter reads it), one actuator command out per tick.

use stack_ipc::{
    ActuatorCommand, DacCounters, GuardEvent, MpcPlan, PlantState, RangeScan, SampleError,
};

/// What the dac process's loop needs of a converter.
pub trait Converter {
    /// The checked view of a plant state this converter reads.
    type State: Copy;
    /// Whether the converter reads `plant/state` (the loop subscribes only then).
    const READS_STATE: bool;
    /// Whether the converter reads `sensor/range` (a guarded converter does).
    const READS_SCAN: bool = false;
    /// The view of a plant state sample, or why it is unusable.
    fn parse_state(s: &PlantState) -> Result<Self::State, SampleError>;
    /// Offers the newest plan sample; an error says why it is refused (counted as rejected).
    fn offer(&mut self, plan: &MpcPlan) -> Result<(), SampleError>;
    /// The newest plant state, received at `at_ns`.
    fn observe(&mut self, state: Self::State, at_ns: u64);
    /// The command for the tick at `deadline_ns` (output period `dt` s); None means the
    /// converter commands nothing this tick (the plant's watchdog acts).
    fn output(&mut self, deadline_ns: u64, dt: f64) -> Option<ActuatorCommand>;
    /// The newest checked range scan (only called when [`Converter::READS_SCAN`]).
    fn observe_scan(&mut self, _scan: &RangeScan) {}
    /// A guard intervention that began in the last tick, to publish on `guard/event`.
    fn take_event(&mut self) -> Option<GuardEvent> {
        None
    }
    /// The converter's counters.
    fn counters(&self) -> DacCounters;
}
