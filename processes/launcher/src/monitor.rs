//! The launcher's view of the running graph: it subscribes to the plant state, collisions, plans,
//! actuator commands and every process's stats, and accumulates what the summary reports.

use stack_ipc::{
    ActuatorCommand, CollisionEvent, GraphNode, IpcError, MpcPlan, PlantState, ProcessStats,
    Subscriber,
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
    state: Subscriber<PlantState>,
    collisions_in: Subscriber<CollisionEvent>,
    plans_in: Subscriber<MpcPlan>,
    actuator_in: Subscriber<ActuatorCommand>,
    stats_in: Subscriber<ProcessStats>,
    /// Latest plant state.
    pub last_state: Option<PlantState>,
    /// Smallest clearance seen.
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
    /// Largest and smallest y seen.
    pub y_range: (f64, f64),
}

impl Monitor {
    /// Subscribes on `node`.
    pub fn new(node: &GraphNode) -> Result<Self, IpcError> {
        Ok(Self {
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
            y_range: (f64::INFINITY, f64::NEG_INFINITY),
        })
    }

    /// Drains every subscription.
    pub fn poll(&mut self) {
        while let Ok(Some(s)) = self.state.receive() {
            // Wheelchair state (5) or flexible-arm [z (4); x (8)] (12).
            if s.check(5).is_ok() || s.check(12).is_ok() {
                self.min_clearance = self.min_clearance.min(s.min_clearance_m);
                self.y_range = (self.y_range.0.min(s.x[3]), self.y_range.1.max(s.x[3]));
                self.last_state = Some(s);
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

    /// Sum over all runs (pids) of process `name` of `f(stats)`.
    pub fn sum(&self, name: &str, f: impl Fn(&ProcessStats) -> u64) -> u64 {
        self.stats
            .iter()
            .filter(|((n, _), _)| n == name)
            .map(|(_, s)| f(s))
            .sum()
    }
}
