//! The mpc process's core as a [`Node`]: each period, the newest plant state and the BMI
//! commands that arrived go into the robot's [`Planning`] core (state first, then the commands
//! in order), which builds the period's job: the solve the wiring runs (on the process's worker
//! thread, or inline on the runner's simulated clock) and hands back to [`MpcNode::finish`] for
//! the plan sample. A period whose previous solve is still in flight builds no job. `stack-mpc`
//! runs it on iceoryx2 ports; the scenario runner on its simulated clock.

use crate::control::{Done, Job, NoPlan, Planning};
use stack_ipc::node::{Node, Tick};
use stack_ipc::{BmiCommand, Manoeuvre, MpcPlan, PlantState, Topic};

/// What the mpc reads in one period.
#[derive(Debug, Clone)]
pub struct MpcInputs<S> {
    /// The newest checked `plant/state` in the core's view, with its stamp.
    pub state: Option<(S, u64)>,
    /// Every checked `bmi/command` since the last period, oldest first (wheelchair only).
    pub commands: Vec<BmiCommand>,
    /// True while the previous period's solve is still in flight: no new job.
    pub busy: bool,
}

impl<S> Default for MpcInputs<S> {
    fn default() -> Self {
        Self {
            state: None,
            commands: Vec::new(),
            busy: false,
        }
    }
}

/// What the mpc writes in one period (the plan follows from [`MpcNode::finish`]).
#[derive(Debug, Clone)]
pub struct MpcOutputs {
    /// The solve to run (None: nothing to plan, or the previous one in flight).
    pub job: Option<Job>,
    /// `mpc/manoeuvre` with the job (the wheelchair's evasion state).
    pub manoeuvre: Option<Manoeuvre>,
    /// An evasion started with this job.
    pub evasion_started: bool,
}

/// The mpc node around a robot's planning core.
pub struct MpcNode<P> {
    /// The core (its references and counters, for reports).
    pub core: P,
}

impl<P: Planning> MpcNode<P> {
    /// The node of `core`.
    pub fn new(core: P) -> Self {
        Self { core }
    }

    /// The plan sample of a finished solve (or why there is none).
    pub fn finish(&mut self, done: Done) -> Result<MpcPlan, NoPlan> {
        self.core.finish(done)
    }
}

impl<P: Planning> Node for MpcNode<P> {
    type Inputs = MpcInputs<P::State>;
    type Outputs = MpcOutputs;
    const READS: &'static [&'static str] = &[PlantState::NAME, BmiCommand::NAME];
    const WRITES: &'static [&'static str] = &[MpcPlan::NAME, Manoeuvre::NAME];

    fn step(&mut self, inputs: Self::Inputs, tick: Tick) -> MpcOutputs {
        let c = &mut self.core;
        if let Some((s, stamp)) = inputs.state {
            c.observe(s, stamp);
        }
        for cmd in &inputs.commands {
            c.command(cmd, tick.now_ns);
        }
        if inputs.busy {
            return MpcOutputs {
                job: None,
                manoeuvre: None,
                evasion_started: false,
            };
        }
        let before = c.counters().evasions_started;
        let job = c.job(tick.deadline_ns, tick.now_ns);
        let evasion_started = c.counters().evasions_started > before;
        let manoeuvre = job.as_ref().and(c.manoeuvre()).map(|mut m| {
            m.header.stamp_ns = tick.now_ns;
            m
        });
        MpcOutputs {
            job,
            manoeuvre,
            evasion_started,
        }
    }
}
