//! An observer independent of the launcher: it subscribes to the plant state, the actuator
//! commands and the collisions of the graph under test and measures what the verdict needs,
//! without trusting the summary of the launcher it is judging (which a fault may kill).
//!
//! The brake rule it checks is the plant watchdog's contract: once no valid actuator command has
//! been stamped for longer than the watchdog time (plus a slack for transport and scheduling),
//! a moving chair must be braking.

use serde::Serialize;
use stack_ipc::{
    ActuatorCommand, CollisionEvent, GraphId, GraphNode, PlantState, Subscriber, WheelchairState,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Slack on top of the watchdog time before an unbraked chair counts, ns (the plant's tick, the
/// transport, the observer's own poll period on a loaded machine).
pub const BRAKE_SLACK_NS: u64 = 60_000_000;
/// Speeds below these are "at rest" (m/s, rad/s).
const REST_V: f64 = 0.05;
const REST_OMEGA: f64 = 0.05;

/// What the observer saw.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Observed {
    /// Plant state samples received.
    pub states: u64,
    /// Collision events received.
    pub collisions: u32,
    /// Smallest clearance reported by the plant, m.
    pub min_clearance_m: Option<f64>,
    /// Times the plant's watchdog flag rose.
    pub brake_onsets: u32,
    /// Longest time a moving chair ran unbraked after its commands stopped being valid, beyond
    /// the watchdog time, ms (0: never).
    pub unbraked_ms: f64,
    /// Scenario time that longest unbraked stretch began, s.
    pub unbraked_at_s: Option<f64>,
    /// Longest stretch without a valid actuator command while the plant ran, ms.
    pub longest_command_gap_ms: f64,
    /// The last state seen `{v, omega, x, y, theta}`.
    pub last_state: Option<WheelchairState>,
    /// The largest yaw rate |omega| seen, rad/s.
    pub max_omega: f64,
}

impl Observed {
    /// The chair's last seen speed is at rest (or it was never seen).
    pub fn at_rest(&self) -> bool {
        self.last_state
            .is_none_or(|s| s.v.abs() < REST_V && s.omega.abs() < REST_OMEGA)
    }
}

/// A running observer thread (stopped when dropped).
pub struct Observer {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Result<Observed, String>>>,
}

impl Drop for Observer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

struct Ports {
    state: Subscriber<PlantState>,
    actuator: Subscriber<ActuatorCommand>,
    collisions: Subscriber<CollisionEvent>,
}

impl Observer {
    /// Subscribes to `graph` as node `<instance>_fault_observer`; `watchdog_ms` is the plant's.
    pub fn start(graph: &GraphId, epoch_ns: u64, watchdog_ms: f64) -> Result<Self, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let graph = graph.clone();
        let flag = stop.clone();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let handle = std::thread::spawn(move || {
            let node = GraphNode::new(&graph, &format!("{}_fault_observer", graph.instance))
                .map_err(|e| e.to_string());
            let ports = node.as_ref().map_err(Clone::clone).and_then(|n| {
                Ok(Ports {
                    state: n.subscriber().map_err(|e| e.to_string())?,
                    actuator: n.subscriber().map_err(|e| e.to_string())?,
                    collisions: n.subscriber().map_err(|e| e.to_string())?,
                })
            });
            let ports = match ports {
                Ok(p) => {
                    let _ = ready_tx.send(Ok(()));
                    p
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e.clone()));
                    return Err(e);
                }
            };
            let watchdog_ns = (watchdog_ms * 1e6) as u64;
            Ok(watch(&ports, &flag, epoch_ns, watchdog_ns))
        });
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .map_err(|_| "the observer did not join the graph within 10 s".to_string())??;
        Ok(Self {
            stop,
            handle: Some(handle),
        })
    }

    /// Stops observing and returns what was seen.
    pub fn finish(mut self) -> Result<Observed, String> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .ok_or("the observer was already stopped")?
            .join()
            .map_err(|_| "the observer thread panicked".to_string())?
    }
}

fn watch(p: &Ports, stop: &AtomicBool, epoch_ns: u64, watchdog_ns: u64) -> Observed {
    let mut o = Observed::default();
    let mut last_valid_cmd: Option<u64> = None;
    let mut braking = false;
    let mut unbraked_since: Option<u64> = None;
    let max_age = |o: &mut Observed, age_ns: u64| {
        o.longest_command_gap_ms = o.longest_command_gap_ms.max(age_ns as f64 * 1e-6);
    };
    while !stop.load(Ordering::Relaxed) {
        while let Ok(Some(c)) = p.actuator.receive() {
            let now = stack_ipc::clock::monotonic_ns();
            let valid = c.check(2).is_ok()
                && c.header
                    .check_stamp("ActuatorCommand", now, watchdog_ns)
                    .is_ok();
            if valid {
                last_valid_cmd =
                    Some(last_valid_cmd.map_or(c.header.stamp_ns, |t| t.max(c.header.stamp_ns)));
            }
        }
        while let Ok(Some(_)) = p.collisions.receive() {
            o.collisions += 1;
        }
        while let Ok(Some(s)) = p.state.receive() {
            let Ok(w) = WheelchairState::from_sample(&s) else {
                continue;
            };
            o.states += 1;
            o.min_clearance_m = Some(
                o.min_clearance_m
                    .map_or(s.min_clearance_m, |m| m.min(s.min_clearance_m)),
            );
            let now_braking = s.watchdog_braking == 1;
            o.brake_onsets += (now_braking && !braking) as u32;
            braking = now_braking;
            o.last_state = Some(w);
            o.max_omega = o.max_omega.max(w.omega.abs());
            let Some(cmd) = last_valid_cmd else {
                continue;
            };
            let age = s.header.stamp_ns.saturating_sub(cmd);
            max_age(&mut o, age);
            let moving = w.v.abs() >= REST_V || w.omega.abs() >= REST_OMEGA;
            if age > watchdog_ns + BRAKE_SLACK_NS && moving && !braking {
                let since = *unbraked_since.get_or_insert(cmd + watchdog_ns);
                let ms = s.header.stamp_ns.saturating_sub(since) as f64 * 1e-6;
                if ms > o.unbraked_ms {
                    o.unbraked_ms = ms;
                    o.unbraked_at_s = Some((since as i128 - epoch_ns as i128) as f64 * 1e-9);
                }
            } else {
                unbraked_since = None;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    o
}
