//! The plant process's core as a [`Node`]: a [`SimulatedPlant`] stepped once per tick of the
//! plant's clock, in one order: the newest actuator command taken (with the time it arrived, which
//! the watchdog measures its age from), the robot integrated up to the tick's deadline in steps
//! of the plant's period (catching up after an overrun), then the state sample, the range scan
//! due now, and the collisions that began. `stack-plant` runs it on iceoryx2 ports; the scenario
//! runner on its simulated clock.

use crate::simulated::SimulatedPlant;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{ActuatorCommand, CollisionEvent, PlantState, RangeScan, Topic};

/// What the plant reads in one step.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlantInputs {
    /// The newest checked `plant/actuator` torques and when they arrived, ns (None: none new).
    pub command: Option<([f64; 2], u64)>,
}

/// What the plant writes in one step.
#[derive(Debug, Clone, Default)]
pub struct PlantOutputs {
    /// `plant/state`, stamped with the step's time.
    pub state: PlantState,
    /// `sensor/range`, when a scan is due and not lost.
    pub scan: Option<RangeScan>,
    /// `plant/collision`: the contacts that began, stamped with the end of their step.
    pub collisions: Vec<CollisionEvent>,
}

/// The plant node around a simulated robot.
#[derive(Debug, Clone)]
pub struct PlantNode<P> {
    /// The simulated robot (its state and world, for reports).
    pub plant: P,
    period_ns: u64,
    epoch_ns: u64,
    last_command: Option<([f64; 2], u64)>,
    simulated_to_ns: Option<u64>,
}

impl<P: SimulatedPlant> PlantNode<P> {
    /// The node of `plant` integrating in steps of `period_ns`; scenario time is counted from
    /// `epoch_ns`.
    pub fn new(plant: P, period_ns: u64, epoch_ns: u64) -> Self {
        Self {
            plant,
            period_ns,
            epoch_ns,
            last_command: None,
            simulated_to_ns: None,
        }
    }

    /// The process is stopping: the command is dropped and the brakes are the shutdown's.
    pub fn stop(&mut self) {
        self.last_command = None;
        self.plant.shutdown();
    }

    fn scenario_time(&self, ns: u64) -> f64 {
        (ns as i128 - self.epoch_ns as i128) as f64 * 1e-9
    }
}

impl<P: SimulatedPlant> Node for PlantNode<P> {
    type Inputs = PlantInputs;
    type Outputs = PlantOutputs;
    const READS: &'static [&'static str] = &[ActuatorCommand::NAME];
    const WRITES: &'static [&'static str] =
        &[PlantState::NAME, RangeScan::NAME, CollisionEvent::NAME];

    fn step(&mut self, inputs: PlantInputs, tick: Tick) -> PlantOutputs {
        if let Some(c) = inputs.command {
            self.last_command = Some(c);
        }
        let dt = self.period_ns as f64 * 1e-9;
        let mut at = *self.simulated_to_ns.get_or_insert(tick.deadline_ns);
        let mut collisions = Vec::new();
        while at < tick.deadline_ns {
            let t = self.scenario_time(at);
            let age = self
                .last_command
                .map(|(u, rx)| (u, at.saturating_sub(rx) as f64 * 1e-9));
            let events = self
                .plant
                .advance(t, dt, age.as_ref().map(|(u, a)| (u, *a)));
            at += self.period_ns;
            collisions.extend(events.into_iter().map(|mut e| {
                e.header.stamp_ns = at;
                e
            }));
        }
        self.simulated_to_ns = Some(at);
        let mut state = self.plant.sample();
        state.header.stamp_ns = tick.now_ns;
        let scan = self
            .plant
            .sense(self.scenario_time(tick.now_ns), tick.now_ns);
        PlantOutputs {
            state,
            scan,
            collisions,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::PlantSim;

    const MS: u64 = 1_000_000;

    fn node() -> PlantNode<PlantSim> {
        let cfg = stack_config::default_wheelchair();
        PlantNode::new(
            PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world),
            MS,
            0,
        )
    }

    /// The first step integrates nothing; a late step catches up in periods; a command drives
    /// the chair until its age passes the watchdog, measured from when it arrived.
    #[test]
    fn steps_integrate_to_the_deadline_under_the_newest_command() {
        let mut n = node();
        let start = n.plant.state;
        let out = n.step(PlantInputs::default(), Tick::at_ms(5, 1e-3));
        assert_eq!(n.plant.state, start, "the first step only samples");
        assert_eq!(out.state.header.stamp_ns, 5 * MS);
        assert!(out.scan.is_some(), "a scan is due at the start");
        let push = PlantInputs {
            command: Some(([5.0, 5.0], 5 * MS)),
        };
        n.step(push, Tick::at_ms(6, 1e-3));
        assert_eq!(n.plant.applied, [5.0, 5.0]);
        // 20 ms late: twenty periods, all under the same command (the watchdog is 100 ms).
        n.step(PlantInputs::default(), Tick::at_ms(26, 1e-3));
        assert!(n.plant.state[0] > 0.0, "driven forward");
        assert_eq!((n.plant.applied, n.plant.watchdog_ticks), ([5.0, 5.0], 0));
        // Past the watchdog's 100 ms from the command's arrival: the brakes.
        n.step(PlantInputs::default(), Tick::at_ms(120, 1e-3));
        assert!(n.plant.watchdog_ticks > 0 && n.plant.braking);
        // A stop drops the command for good.
        let mut m = node();
        m.step(PlantInputs::default(), Tick::at_ms(0, 1e-3));
        m.step(push, Tick::at_ms(1, 1e-3));
        m.stop();
        m.step(PlantInputs::default(), Tick::at_ms(2, 1e-3));
        assert!(m.plant.braking, "stopping brakes at once");
    }
}
