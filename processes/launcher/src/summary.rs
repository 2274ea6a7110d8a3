//! The run summary: printed at the end of `stack launch`, and written as JSON with
//! `--summary-json` so scripts can check a run.

use serde::Serialize;
use stack_ipc::{ArmState, WheelchairState};
use std::collections::BTreeMap;

/// An evasion the mpc started.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvasionStart {
    /// Scenario time, s.
    pub t_s: f64,
    /// +1 left, -1 right.
    pub side: i8,
}

/// The last plant state, in its scenario's view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum FinalState {
    /// `{v, omega, x, y, theta}`.
    Wheelchair(WheelchairState),
    /// `{q_m, qdd, truth}`.
    FlexibleArm(ArmState),
}

/// DAC ticks per mode.
#[derive(Debug, Default, Serialize)]
pub struct ModeTicks {
    /// Following a fresh plan.
    pub normal: u64,
    /// Following a plan's tail.
    pub plan_tail: u64,
    /// Safe stop.
    pub safe_stop: u64,
    /// The guard braking or holding.
    pub guard: u64,
}

/// What the BMI source published.
#[derive(Debug, Default, Serialize)]
pub struct BmiCounts {
    /// Commands.
    pub commands: u64,
    /// Commands carrying an evasion (class 1 / -1).
    pub evasions: u64,
    /// Commands flagged "no signal" (stale or filling EEG stream).
    pub no_signal: u64,
}

/// Intervals per chosen spline order.
#[derive(Debug, Default, Serialize)]
pub struct OrderCounts {
    /// m = 0.
    pub m0: u64,
    /// m = 1.
    pub m1: u64,
    /// m = 2.
    pub m2: u64,
}

/// What a process's loop thread got of its real-time settings (its newest run), as the
/// kernel reported it to the process.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RealtimeEntry {
    /// `fifo`, `rr`, `other` (or `another`).
    pub policy: String,
    /// Static priority (0 under `other`).
    pub priority: u8,
    /// CPUs the loop thread may run on (0..=63).
    pub cpus: Vec<u32>,
    /// The process's memory is locked (`mlockall`).
    pub locked: bool,
    /// Settings the system refused (`policy`, `cpus`, `mlockall`).
    pub refused: Vec<String>,
    /// The loop thread's id (for `chrt -p`, `taskset -p`).
    pub tid: u32,
}

impl RealtimeEntry {
    /// The entry of a stats sample; None when the process reported nothing yet.
    pub fn of(g: &stack_ipc::RealtimeGot) -> Option<Self> {
        Some(Self {
            policy: g.policy_name()?.to_string(),
            priority: g.priority,
            cpus: g.cpu_list(),
            locked: g.locked == 1,
            refused: g.refused_names().iter().map(|s| s.to_string()).collect(),
            tid: g.tid,
        })
    }
}

/// A drive driver's serial link over the run (summed over the process's runs).
#[derive(Debug, Default, Clone, Serialize)]
pub struct DriverLink {
    /// The cycle rate it ran at, Hz.
    pub rate_hz: f64,
    /// Line rate, baud.
    pub baud: u64,
    /// Bytes written.
    pub tx_bytes: u64,
    /// Bytes read.
    pub rx_bytes: u64,
    /// Lines written.
    pub tx_lines: u64,
    /// Lines read.
    pub rx_lines: u64,
    /// Lines that failed to parse.
    pub line_errors: u64,
    /// Cycles whose replies did not all arrive in time.
    pub timeouts: u64,
    /// Reopenings of the port after it dropped.
    pub reconnects: u64,
    /// Drive faults latched.
    pub faults: u64,
    /// The last latched fault's code (axis error bits; 2^32: a frozen encoder).
    pub fault_code: u64,
    /// Times the driver's command watchdog set the axes idle.
    pub command_watchdog_stops: u64,
    /// Times the drive's expired watchdog was cleared on recovery.
    pub drive_watchdog_recoveries: u64,
    /// Plant states published.
    pub states: u64,
}

/// A CANopen driver's bus over the run (summed over the process's runs).
#[derive(Debug, Default, Clone, Serialize)]
pub struct CanLink {
    /// The cycle rate it ran at, Hz.
    pub rate_hz: f64,
    /// Frames sent.
    pub frames_tx: u64,
    /// Frames received.
    pub frames_rx: u64,
    /// Frames the transport could not send or receive.
    pub bus_errors: u64,
    /// Times an axis reached Operation enabled.
    pub enables: u64,
    /// Times an axis left Operation enabled on its own.
    pub drops: u64,
    /// Bring-ups that failed.
    pub failed_bringups: u64,
    /// Quick stops begun by the driver's command watchdog.
    pub watchdog_stops: u64,
    /// Plant states published.
    pub states: u64,
}

/// What the recorder wrote (its final stats).
#[derive(Debug, Default, Serialize)]
pub struct RecorderCounts {
    /// The MCAP file.
    pub file: String,
    /// Samples written.
    pub samples: u64,
    /// Samples lost (gaps in the publishers' sequence numbers), all topics; per topic in the
    /// file's `stack.recorder` metadata.
    pub dropped: u64,
    /// Chunks written before the summary.
    pub chunks: u64,
}

/// Everything a run reports.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Graph instance prefix.
    pub instance: String,
    /// Wall-clock duration of the run until it was asked to end, s.
    pub duration_s: f64,
    /// Wall-clock duration of the shutdown (the plant brakes to standstill first), s.
    pub shutdown_s: f64,
    /// Why the run ended.
    pub exit_reason: String,
    /// Collisions (simulated plant).
    pub collisions: u32,
    /// Smallest clearance to a visible obstacle, m (null if none became visible).
    pub min_clearance_m: Option<f64>,
    /// Restarts per process.
    pub restarts: BTreeMap<String, u32>,
    /// Deadline misses per process (late ticks; late, failed or skipped solves for the mpc).
    pub deadline_misses: BTreeMap<String, u64>,
    /// Samples rejected by checks, per process.
    pub rejected_samples: BTreeMap<String, u64>,
    /// Samples refused per process because a process outside the graph sent them.
    pub foreign_samples: BTreeMap<String, u64>,
    /// The CPU bill: per process (and `launcher`), CPU seconds per second of operation and
    /// wake-ups per second, from `/proc`.
    pub cpu: BTreeMap<String, crate::cpu::CpuShare>,
    /// Processes outside the graph found holding a publisher slot of a process the launcher
    /// was to restart, one line each (topic, node, pid and command line).
    pub slot_holders: Vec<String>,
    /// Plans the mpc published.
    pub plans_published: u64,
    /// Actuator commands the DAC published.
    pub actuator_samples: u64,
    /// actuator_samples / duration_s.
    pub actuator_rate_hz: f64,
    /// Evasions the mpc started.
    pub evasions: u64,
    /// The BMI source: commands published, evasion commands, "no signal" commands.
    pub bmi: BmiCounts,
    /// DAC ticks per mode.
    pub dac_mode_ticks: ModeTicks,
    /// MPC intervals for which the DAC chose each spline order.
    pub dac_order_counts: OrderCounts,
    /// The DAC loop's lateness (p50, p99, max over its recent ticks), µs.
    pub dac_lateness_us: Option<[f64; 3]>,
    /// The DAC loop's longest body (one tick's work), µs.
    pub dac_max_body_us: Option<f64>,
    /// Last plant state: `{v, omega, x, y, theta}` (wheelchair) or `{q_m, qdd, truth}` (arm).
    pub final_state: Option<FinalState>,
    /// The plant state after the shutdown brought it to rest.
    pub stopped_state: Option<FinalState>,
    /// Largest y reached, m.
    pub max_y_m: Option<f64>,
    /// Smallest y reached, m.
    pub min_y_m: Option<f64>,
    /// How each process instance ended, per process (e.g. "exit 0", "signal 9").
    pub exits: BTreeMap<String, Vec<String>>,
    /// The recorder's counts, when the run was recorded.
    pub recorder: Option<RecorderCounts>,
    /// The evasions the mpc started or renewed: scenario time and side (+1 left, -1 right).
    pub evasion_starts: Vec<EvasionStart>,
    /// Guard interventions (stops that began).
    pub guard_stops: u64,
    /// Scenario time of the first guard intervention, s.
    pub guard_first_s: Option<f64>,
    /// Times the plant's watchdog began to brake (no fresh actuator command).
    pub watchdog_brakes: u64,
    /// Restarted mpc runs that continued the retained manoeuvre.
    pub manoeuvres_restored: u64,
    /// Restarted plant runs that resumed from the retained state.
    pub plant_resumed: u64,
    /// Hangs detected per process (no heartbeat for its `hang_timeout_ms`).
    pub hangs: BTreeMap<String, u32>,
    /// What each process's loop thread got of its real-time settings (newest run).
    pub realtime: BTreeMap<String, RealtimeEntry>,
    /// The graph failed (a process died under policy `never` or used up its restarts).
    pub failed: bool,
    /// Why the run ended degraded (a hang, the DAC in safe stop or the guard holding at the end).
    pub degraded: Vec<String>,
    /// Drive drivers by process name, with their link statistics.
    pub drivers: BTreeMap<String, DriverLink>,
    /// CANopen drive drivers by process name, with their bus statistics.
    pub can_drivers: BTreeMap<String, CanLink>,
    /// Simulated drives: times the drive's own watchdog expired.
    pub drive_watchdog_trips: u64,
    /// Simulated drives: the longest a torque stayed on without the host feeding it, ms.
    pub unfed_torque_max_ms: u64,
}

impl Summary {
    /// The exit code of `stack launch`: 0 clean, 1 the graph failed, 3 it ran but ended
    /// degraded.
    pub fn exit_code(&self) -> i32 {
        if self.failed {
            1
        } else if !self.degraded.is_empty() {
            3
        } else {
            0
        }
    }

    /// The human-readable block printed at the end of a run.
    pub fn print(&self) {
        self.print_run();
        self.print_final_state();
        self.print_drivers();
        self.print_processes();
        if let Some(r) = &self.recorder {
            println!(
                "recorder        {}: {} samples, {} dropped, {} chunks",
                r.file, r.samples, r.dropped, r.chunks
            );
        }
        if !self.degraded.is_empty() {
            println!("degraded        {}", self.degraded.join("; "));
        }
    }

    /// The block's head: the run, its safety counts, the plans and what the DAC did.
    fn print_run(&self) {
        let f = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
        println!("== stack summary ({}) ==", self.instance);
        println!(
            "duration        {:.2} s ({})",
            self.duration_s, self.exit_reason
        );
        println!("collisions      {}", self.collisions);
        println!("min clearance   {} m", f(self.min_clearance_m));
        println!("evasions        {}", self.evasions);
        println!("plans           {}", self.plans_published);
        println!(
            "actuator        {} samples, {:.0} Hz",
            self.actuator_samples, self.actuator_rate_hz
        );
        println!(
            "dac modes       normal {} / plan-tail {} / safe-stop {} / guard {}",
            self.dac_mode_ticks.normal,
            self.dac_mode_ticks.plan_tail,
            self.dac_mode_ticks.safe_stop,
            self.dac_mode_ticks.guard
        );
        println!(
            "guard           {} stops{}; watchdog brakes {}",
            self.guard_stops,
            self.guard_first_s
                .map(|t| format!(", first at {t:.2} s"))
                .unwrap_or_default(),
            self.watchdog_brakes
        );
        if self.manoeuvres_restored + self.plant_resumed > 0 {
            println!(
                "recovery        mpc continued the manoeuvre {}x, plant resumed {}x",
                self.manoeuvres_restored, self.plant_resumed
            );
        }
        println!(
            "dac orders      m=0 {} / m=1 {} / m=2 {} intervals",
            self.dac_order_counts.m0, self.dac_order_counts.m1, self.dac_order_counts.m2
        );
        if let Some([p50, p99, max]) = self.dac_lateness_us {
            println!(
                "dac lateness    p50 {p50:.1} us, p99 {p99:.1} us, max {max:.1} us; longest tick body {:.1} us",
                self.dac_max_body_us.unwrap_or(0.0)
            );
        }
    }

    /// The last plant state's line.
    fn print_final_state(&self) {
        match &self.final_state {
            Some(FinalState::Wheelchair(s)) => println!(
                "final state     v {:.2} m/s, omega {:.2} rad/s, x {:.2} m, y {:.2} m, theta {:.2} rad",
                s.v, s.omega, s.x, s.y, s.theta
            ),
            Some(FinalState::FlexibleArm(a)) => println!(
                "final state     q_m {:+.5} / {:+.5} rad, link accelerations {:+.3} / {:+.3} rad/s^2",
                a.q_m[0], a.q_m[1], a.qdd[0], a.qdd[1]
            ),
            None => println!("final state     -"),
        }
    }

    /// A line per drive driver (serial, then CANopen) and the drive watchdog's line.
    fn print_drivers(&self) {
        for (name, d) in &self.drivers {
            println!(
                "driver {name:<12} {:.0} Hz at {} baud: out {} lines / {} bytes, in {} lines / {} bytes; \
                 {} line errors, {} timeouts, {} reconnects, {} faults{}",
                d.rate_hz,
                d.baud,
                d.tx_lines,
                d.tx_bytes,
                d.rx_lines,
                d.rx_bytes,
                d.line_errors,
                d.timeouts,
                d.reconnects,
                d.faults,
                if d.fault_code != 0 {
                    format!(" (code 0x{:x})", d.fault_code)
                } else {
                    String::new()
                }
            );
        }
        for (name, d) in &self.can_drivers {
            println!(
                "driver {name:<12} CANopen {:.0} Hz: out {} frames, in {} frames, {} bus errors; \
                 {} enables, {} drops, {} failed bring-ups, {} watchdog stops",
                d.rate_hz,
                d.frames_tx,
                d.frames_rx,
                d.bus_errors,
                d.enables,
                d.drops,
                d.failed_bringups,
                d.watchdog_stops
            );
        }
        if self.drive_watchdog_trips > 0 || !self.drivers.is_empty() || !self.can_drivers.is_empty()
        {
            println!(
                "drive watchdog  {} trips; longest unfed torque {} ms",
                self.drive_watchdog_trips, self.unfed_torque_max_ms
            );
        }
    }

    /// A line per process (restarts, hangs, deadline misses, rejections, exits), then one per
    /// process's real-time settings.
    fn print_processes(&self) {
        for (name, r) in &self.restarts {
            println!(
                "process {name:<11} restarts {r}, hangs {}, deadline misses {}, rejected {}, foreign {}, exits [{}]",
                self.hangs.get(name).copied().unwrap_or(0),
                self.deadline_misses.get(name).copied().unwrap_or(0),
                self.rejected_samples.get(name).copied().unwrap_or(0),
                self.foreign_samples.get(name).copied().unwrap_or(0),
                self.exits
                    .get(name)
                    .map(|e| e.join(", "))
                    .unwrap_or_default()
            );
        }
        let mut total = 0.0;
        for (name, c) in &self.cpu {
            total += c.cpu_per_s;
            println!(
                "cpu {name:<11} {:5.1} % of one core, {:6.0} wake-ups/s, {:5.0} preemptions/s",
                c.cpu_per_s * 100.0,
                c.wakeups_per_s,
                c.preemptions_per_s
            );
        }
        if !self.cpu.is_empty() {
            println!("cpu total       {:5.1} % of one core", total * 100.0);
        }
        for (name, r) in &self.realtime {
            println!(
                "realtime {name:<10} {} {}, cpus {:?}, {}{}",
                r.policy,
                r.priority,
                r.cpus,
                if r.locked {
                    "memory locked"
                } else {
                    "not locked"
                },
                if r.refused.is_empty() {
                    String::new()
                } else {
                    format!("; refused: {}", r.refused.join(", "))
                }
            );
        }
    }
}
