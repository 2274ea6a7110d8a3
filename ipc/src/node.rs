//! The node contract: a process core is a [`Node`], one `step(inputs, tick) -> outputs` over
//! its typed ports, with no I/O of its own.
//!
//! Two wirings run the same node. A process main (the shell) drains each input topic of
//! [`Node::READS`] over iceoryx2 into [`Node::Inputs`] (the newest checked sample, None when
//! none arrived), calls `step` at the tick its absolute-deadline clock gives, and publishes
//! [`Node::Outputs`] on the topics of [`Node::WRITES`]. The scenario runner holds the newest
//! sample of each topic the way a latest-value subscriber does, and calls the same `step` on a
//! simulated clock. So the order in which a core sees its inputs, and what it does with them,
//! is written once, in `step`; the wirings only move samples. `tests/tests/quick/agreement.rs` checks
//! the property this gives: the runner and the graph drive a node through the same calls.

/// The clock of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// When the step runs (the wake-up, or the simulated time), CLOCK_MONOTONIC ns.
    pub now_ns: u64,
    /// The deadline the step's output is for, ns.
    pub deadline_ns: u64,
    /// The node's period, s.
    pub period_s: f64,
}

impl Tick {
    /// A step at `ns` whose output is for `ns` too (the simulated clock: no lateness).
    pub fn at(ns: u64, period_s: f64) -> Self {
        Self {
            now_ns: ns,
            deadline_ns: ns,
            period_s,
        }
    }
}

/// A process core: its ports and its step.
pub trait Node {
    /// What the node reads in one step.
    type Inputs;
    /// What it writes in one step.
    type Outputs;
    /// The topics it reads ([`crate::Topic::NAME`]), as [`Node::Inputs`] holds them.
    const READS: &'static [&'static str];
    /// The topics it writes, as [`Node::Outputs`] holds them.
    const WRITES: &'static [&'static str];
    /// One step: the inputs that arrived since the last one, at `tick`.
    fn step(&mut self, inputs: Self::Inputs, tick: Tick) -> Self::Outputs;
}
