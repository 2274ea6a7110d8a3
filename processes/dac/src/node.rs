//! The dac process's core as a [`Node`]: a robot's [`Converter`] (the wheelchair's behind the
//! guard, the arm's hold) stepped once per output tick, in one order: the newest plan offered,
//! the newest plant state observed, the newest range scan handed to the guard, then the tick's
//! command and the guard event it began. `stack-dac` runs it on iceoryx2 ports; the scenario
//! runner on a simulated clock.

use crate::output::Converter;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{ActuatorCommand, DacCounters, GuardEvent, MpcPlan, RangeScan, SampleError, Topic};

/// What the DAC reads in one tick: the newest checked sample of each input (None: none new).
#[derive(Debug, Clone, Copy)]
pub struct DacInputs<S> {
    /// `mpc/plan`.
    pub plan: Option<MpcPlan>,
    /// `plant/state`, in the converter's view (only when [`Converter::READS_STATE`]).
    pub state: Option<S>,
    /// `sensor/range` (only when [`Converter::READS_SCAN`]).
    pub scan: Option<RangeScan>,
}

impl<S> Default for DacInputs<S> {
    fn default() -> Self {
        Self {
            plan: None,
            state: None,
            scan: None,
        }
    }
}

/// What the DAC writes in one tick.
#[derive(Debug, Clone, Default)]
pub struct DacOutputs {
    /// `plant/actuator` (None: the converter commands nothing; the plant's watchdog acts).
    pub command: Option<ActuatorCommand>,
    /// `guard/event`: an intervention that began this tick.
    pub event: Option<GuardEvent>,
    /// Why the offered plan was refused (the shell counts it as rejected).
    pub refused: Option<SampleError>,
}

/// The DAC node around a converter.
#[derive(Debug, Clone)]
pub struct DacNode<C> {
    /// The converter (its counters, the guard's state, for reports).
    pub converter: C,
}

impl<C: Converter> DacNode<C> {
    /// The node of `converter`.
    pub fn new(converter: C) -> Self {
        Self { converter }
    }

    /// The converter's counters.
    pub fn counters(&self) -> DacCounters {
        self.converter.counters()
    }
}

impl<C: Converter> Node for DacNode<C> {
    type Inputs = DacInputs<C::State>;
    type Outputs = DacOutputs;
    const READS: &'static [&'static str] =
        &[MpcPlan::NAME, stack_ipc::PlantState::NAME, RangeScan::NAME];
    const WRITES: &'static [&'static str] = &[ActuatorCommand::NAME, GuardEvent::NAME];

    fn step(&mut self, inputs: Self::Inputs, tick: Tick) -> DacOutputs {
        let c = &mut self.converter;
        let refused = inputs.plan.and_then(|p| c.offer(&p).err());
        if let Some(s) = inputs.state {
            c.observe(s, tick.now_ns);
        }
        if let Some(scan) = inputs.scan {
            c.observe_scan(&scan);
        }
        let command = c.output(tick.deadline_ns, tick.period_s);
        DacOutputs {
            command,
            event: c.take_event(),
            refused,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hold::Hold;

    const MS: u64 = 1_000_000;

    /// A plan offered in a step is what that same step's command follows (offer before output),
    /// a refused plan is reported and the previous one kept, and a step without inputs keeps
    /// the converter's own course.
    #[test]
    fn one_step_offers_then_outputs() {
        let mut node = DacNode::new(Hold::new(&crate::hold::shipped_arm().dac));
        let none = node.step(DacInputs::default(), Tick::at_ms(0, 1e-3));
        assert!(none.command.is_none() && none.refused.is_none());
        let mut p = MpcPlan {
            horizon: 1,
            nu: 2,
            period_ns: 5 * MS,
            start_ns: 10 * MS,
            ..MpcPlan::default()
        };
        p.u[..2].copy_from_slice(&[100.0, -50.0]);
        let out = node.step(
            DacInputs {
                plan: Some(p),
                ..DacInputs::default()
            },
            Tick::at_ms(10, 1e-3),
        );
        assert_eq!(out.command.unwrap().inputs(), &[100.0, -50.0][..]);
        let mut bad = p;
        bad.u[0] = f64::NAN;
        let out = node.step(
            DacInputs {
                plan: Some(bad),
                ..DacInputs::default()
            },
            Tick::at_ms(11, 1e-3),
        );
        assert!(out.refused.is_some(), "a NaN plan is refused");
        assert_eq!(out.command.unwrap().inputs(), &[100.0, -50.0][..]);
        assert_eq!(node.counters().plans_adopted, 1);
    }

    #[test]
    fn the_ports_are_the_topics_the_dac_owns_and_reads() {
        type N = DacNode<Hold>;
        assert_eq!(N::READS, ["mpc/plan", "plant/state", "sensor/range"]);
        assert_eq!(N::WRITES, ["plant/actuator", "guard/event"]);
    }
}
