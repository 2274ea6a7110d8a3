//! The launcher's view of the running graph: it subscribes to the plant state, collisions, plans,
//! actuator commands and every process's stats, and accumulates what the summary reports. The
//! plant state is read through the scenario's typed view; process counters through their role's.

use crate::summary::FinalState;
use stack_config::Scenario;
use stack_ipc::{
    ActuatorCommand, ArmState, CollisionEvent, Counters, GraphNode, IpcError, MpcPlan, PlantState,
    ProcessStats, Subscriber, WheelchairState,
};
use std::collections::BTreeMap;

/// Counts samples across publisher restarts from their sequence numbers.
#[derive(Debug, Default, Clone, Copy)]
pub struct SeqCounter {
    last: u64,
    /// Samples published since the launcher started watching.
    pub total: u64,
}

impl SeqCounter {
    fn see(&mut self, seq: u64) {
        if seq > self.last {
            self.total += seq - self.last;
        } else if seq < self.last {
            // A restarted publisher counts from 1 again.
            self.total += seq;
        }
        self.last = seq;
    }
}

/// Accumulated observations.
pub struct Monitor {
    scenario: Scenario,
    state: Subscriber<PlantState>,
    collisions_in: Subscriber<CollisionEvent>,
    plans_in: Subscriber<MpcPlan>,
    actuator_in: Subscriber<ActuatorCommand>,
    stats_in: Subscriber<ProcessStats>,
    /// Latest plant state, in the scenario's view.
    pub last_state: Option<FinalState>,
    /// Smallest clearance seen (wheelchair).
    pub min_clearance: f64,
    /// Collision events received.
    pub collisions: u32,
    /// Plans published.
    pub plans: SeqCounter,
    /// Actuator commands published.
    pub actuator: SeqCounter,
    /// Latest actuator command.
    pub last_command: Option<ActuatorCommand>,
    /// Latest stats per (process, pid).
    pub stats: BTreeMap<(String, u32), ProcessStats>,
    /// Smallest and largest y seen (wheelchair).
    pub y_range: Option<(f64, f64)>,
}

impl Monitor {
    /// Subscribes on `node` for a graph of `scenario`.
    pub fn new(node: &GraphNode, scenario: Scenario) -> Result<Self, IpcError> {
        Ok(Self {
            scenario,
            state: node.subscriber()?,
            collisions_in: node.subscriber()?,
            plans_in: node.subscriber()?,
            actuator_in: node.subscriber()?,
            stats_in: node.subscriber()?,
            last_state: None,
            min_clearance: f64::INFINITY,
            collisions: 0,
            plans: SeqCounter::default(),
            actuator: SeqCounter::default(),
            last_command: None,
            stats: BTreeMap::new(),
            y_range: None,
        })
    }

    /// Drains every subscription.
    pub fn poll(&mut self) {
        while let Ok(Some(s)) = self.state.receive() {
            match self.scenario {
                Scenario::Wheelchair => {
                    if let Ok(w) = WheelchairState::from_sample(&s) {
                        self.min_clearance = self.min_clearance.min(s.min_clearance_m);
                        let (lo, hi) = self.y_range.unwrap_or((w.y, w.y));
                        self.y_range = Some((lo.min(w.y), hi.max(w.y)));
                        self.last_state = Some(FinalState::Wheelchair(w));
                    }
                }
                Scenario::FlexibleArm => {
                    if let Ok(a) = ArmState::from_sample(&s) {
                        self.last_state = Some(FinalState::FlexibleArm(a));
                    }
                }
            }
        }
        while let Ok(Some(_)) = self.collisions_in.receive() {
            self.collisions += 1;
        }
        while let Ok(Some(p)) = self.plans_in.receive() {
            self.plans.see(p.header.seq);
        }
        while let Ok(Some(c)) = self.actuator_in.receive() {
            self.actuator.see(c.header.seq);
            self.last_command = Some(c);
        }
        while let Ok(Some(s)) = self.stats_in.receive() {
            self.stats.insert((s.process_name(), s.pid), s);
        }
    }

    /// Sum over every run (pid) of every process of `C`'s role of `f(counters)`.
    pub fn total<C: Counters>(&self, f: impl Fn(&C) -> u64) -> u64 {
        self.stats
            .values()
            .filter_map(|s| s.counters::<C>())
            .map(|c| f(&c))
            .sum()
    }

    /// Sum over all runs (pids) of process `name` of `f(stats)`.
    pub fn sum(&self, name: &str, f: impl Fn(&ProcessStats) -> u64) -> u64 {
        self.stats
            .iter()
            .filter(|((n, _), _)| n == name)
            .map(|(_, s)| f(s))
            .sum()
    }

    /// The newest stats sample of `C`'s role (the loop lateness of the current run).
    pub fn newest<C: Counters>(&self) -> Option<&ProcessStats> {
        self.stats
            .values()
            .filter(|s| s.counters::<C>().is_some())
            .max_by_key(|s| s.header.stamp_ns)
    }
}
