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

    /// [`Tick::at`] `ms` milliseconds after the clock's zero (the scale tests and examples use).
    pub fn at_ms(ms: u64, period_s: f64) -> Self {
        Self::at(ms * 1_000_000, period_s)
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

/// One node of a graph as the wiring sees it: its name and the topics it reads and writes
/// ([`Node::READS`], [`Node::WRITES`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wiring {
    /// The node's name (its process).
    pub name: &'static str,
    /// [`Node::READS`].
    pub reads: &'static [&'static str],
    /// [`Node::WRITES`].
    pub writes: &'static [&'static str],
    /// Its step integrates over the period, so what it writes at `t` is for `t + period` (the
    /// plant): a reader at `t` sees the previous step's output, and no edge orders them.
    pub integrates: bool,
}

impl Wiring {
    /// The wiring of node type `N`.
    pub fn of<N: Node>(name: &'static str, integrates: bool) -> Self {
        Self {
            name,
            reads: N::READS,
            writes: N::WRITES,
            integrates,
        }
    }
}

/// A wiring whose nodes feed each other at one instant, with no integrating node among them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the wiring has a cycle among {} with no integrating node to break it", .nodes.join(", "))]
pub struct CycleError {
    /// The nodes left unordered.
    pub nodes: Vec<&'static str>,
}

/// The order in which a deterministic runner steps the nodes due at one instant, derived from
/// their topics: a node after every node that writes, at the same instant, a topic it reads
/// (the writes of an integrating node are for the next instant and order nothing); ties keep
/// the given order. Returns indices into `nodes`, or the nodes of a cycle.
pub fn schedule(nodes: &[Wiring]) -> Result<Vec<usize>, CycleError> {
    let feeds =
        |w: &Wiring, r: &Wiring| !w.integrates && w.writes.iter().any(|t| r.reads.contains(t));
    let mut placed = vec![false; nodes.len()];
    let mut order = Vec::with_capacity(nodes.len());
    while order.len() < nodes.len() {
        // The first unplaced node that no unplaced node feeds.
        let next = (0..nodes.len()).find(|&i| {
            !placed[i]
                && !(0..nodes.len()).any(|j| j != i && !placed[j] && feeds(&nodes[j], &nodes[i]))
        });
        match next {
            Some(i) => {
                placed[i] = true;
                order.push(i);
            }
            None => {
                return Err(CycleError {
                    nodes: (0..nodes.len())
                        .filter(|&i| !placed[i])
                        .map(|i| nodes[i].name)
                        .collect(),
                });
            }
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    const fn w(
        name: &'static str,
        reads: &'static [&'static str],
        writes: &'static [&'static str],
        integrates: bool,
    ) -> Wiring {
        Wiring {
            name,
            reads,
            writes,
            integrates,
        }
    }

    const BMI: Wiring = w("bmi", &[], &["bmi/command"], false);
    const MPC: Wiring = w("mpc", &["plant/state", "bmi/command"], &["mpc/plan"], false);
    const DAC: Wiring = w(
        "dac",
        &["mpc/plan", "plant/state"],
        &["plant/actuator"],
        false,
    );
    const PLANT: Wiring = w("plant", &["plant/actuator"], &["plant/state"], true);

    fn names(nodes: &[Wiring]) -> Vec<&'static str> {
        schedule(nodes)
            .unwrap()
            .into_iter()
            .map(|i| nodes[i].name)
            .collect()
    }

    #[test]
    fn the_order_follows_the_topics_not_the_listing() {
        let want = ["bmi", "mpc", "dac", "plant"];
        assert_eq!(names(&[BMI, MPC, DAC, PLANT]), want);
        assert_eq!(names(&[PLANT, DAC, MPC, BMI]), want);
        assert_eq!(names(&[DAC, PLANT, BMI, MPC]), want);
    }

    #[test]
    fn a_loop_without_an_integrating_node_is_refused() {
        // The negative control: the same graph with the plant's output for the same instant.
        let plant = Wiring {
            integrates: false,
            ..PLANT
        };
        let e = schedule(&[BMI, MPC, DAC, plant]).unwrap_err();
        assert_eq!(e.nodes, ["mpc", "dac", "plant"]);
        assert!(e.to_string().contains("cycle among mpc, dac, plant"), "{e}");
    }
}
