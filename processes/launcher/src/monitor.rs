//! The launcher's view of the running graph: it subscribes to the plant state, collisions, plans,
//! actuator commands and every process's stats, and accumulates what the summary reports. The
//! plant state is read through the scenario's typed view; process counters through their role's.

use crate::summary::FinalState;
use stack_config::Scenario;
use stack_ipc::{
    ActuatorCommand, ArmState, CollisionEvent, Counters, GraphNode, GuardEvent, IpcError,
    Manoeuvre, MpcPlan, PlantState, ProcessStats, Subscriber, WheelchairState,
};
use std::collections::BTreeMap;
use std::time::Instant;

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

/// The graph as it was when the run ended (before the shutdown brakes the plant).
#[derive(Debug, Clone, Copy)]
pub struct AtStop {
    /// The plant state.
    pub state: Option<FinalState>,
    /// The plant's watchdog was braking.
    pub watchdog_braking: bool,
    /// The DAC's mode.
    pub dac_mode: Option<stack_ipc::DacMode>,
    /// Actuator commands published until then.
    pub actuator_samples: u64,
}

/// Accumulated observations.
pub struct Monitor {
    scenario: Scenario,
    state: Subscriber<PlantState>,
    collisions_in: Subscriber<CollisionEvent>,
    plans_in: Subscriber<MpcPlan>,
    actuator_in: Subscriber<ActuatorCommand>,
    stats_in: Subscriber<ProcessStats>,
    guard_in: Subscriber<GuardEvent>,
    manoeuvre_in: Subscriber<Manoeuvre>,
    /// Latest checked plant state sample (retained for a restarted plant).
    pub last_sample: Option<PlantState>,
    /// Latest checked manoeuvre (retained for a restarted mpc).
    pub last_manoeuvre: Option<Manoeuvre>,
    /// The evasions the mpc started: (stamp ns, side), from its manoeuvre samples.
    pub evasion_starts: Vec<(u64, i8)>,
    /// Guard interventions received.
    pub guard_events: u64,
    /// Stamp of the first guard intervention, ns.
    pub guard_first_ns: Option<u64>,
    /// When a stats sample of each pid last arrived (heartbeats).
    pub heartbeats: BTreeMap<u32, Instant>,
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
            guard_in: node.subscriber()?,
            manoeuvre_in: node.subscriber()?,
            last_sample: None,
            last_manoeuvre: None,
            evasion_starts: Vec::new(),
            guard_events: 0,
            guard_first_ns: None,
            heartbeats: BTreeMap::new(),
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
                        self.last_sample = Some(s);
                        self.min_clearance = self.min_clearance.min(s.min_clearance_m);
                        let (lo, hi) = self.y_range.unwrap_or((w.y, w.y));
                        self.y_range = Some((lo.min(w.y), hi.max(w.y)));
                        self.last_state = Some(FinalState::Wheelchair(w));
                    }
                }
                Scenario::FlexibleArm => {
                    if let Ok(a) = ArmState::from_sample(&s) {
                        self.last_sample = Some(s);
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
            self.heartbeats.insert(s.pid, Instant::now());
            self.stats.insert((s.process_name(), s.pid), s);
        }
        while let Ok(Some(e)) = self.guard_in.receive() {
            self.guard_events += 1;
            self.guard_first_ns.get_or_insert(e.header.stamp_ns);
        }
        while let Ok(Some(m)) = self.manoeuvre_in.receive() {
            if m.check().is_ok() {
                // A restarted mpc continues the count, so a rise is a new (or renewed) evasion.
                let before = self.last_manoeuvre.map_or(0, |p| p.evasions_started);
                if m.evasions_started > before {
                    self.evasion_starts.push((m.header.stamp_ns, m.side));
                }
                self.last_manoeuvre = Some(m);
            }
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

    /// What the graph looks like now, for the end of the run.
    pub fn at_stop(&self) -> AtStop {
        AtStop {
            state: self.last_state,
            watchdog_braking: self.last_sample.is_some_and(|s| s.watchdog_braking == 1),
            dac_mode: self.last_command.and_then(|c| c.dac_mode().ok()),
            actuator_samples: self.actuator.total,
        }
    }

    /// The newest stats sample of `C`'s role (the loop lateness of the current run).
    pub fn newest<C: Counters>(&self) -> Option<&ProcessStats> {
        self.stats
            .values()
            .filter(|s| s.counters::<C>().is_some())
            .max_by_key(|s| s.header.stamp_ns)
    }

    /// The newest stats sample of process `name` (its current or last run).
    pub fn newest_of(&self, name: &str) -> Option<&ProcessStats> {
        self.stats
            .iter()
            .filter(|((n, _), _)| n == name)
            .map(|(_, s)| s)
            .max_by_key(|s| s.header.stamp_ns)
    }
}
