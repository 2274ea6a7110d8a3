//! The arm driver's core, sans-IO: a CANopen master of the two drives (pivot, C-arc), the
//! newest actuator command with the driver's own watchdog (no fresh command: quick stop, which
//! the drives hold with their brakes; a fresh command again: enable operation, CiA 402
//! transition 16), retries after a drive fault (fault reset) or a failed bring-up, and the
//! measurement z = [q_m; q̈] from TPDO1-2.

use std::time::Duration;

use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::master::{AxisSetup, Master, Phase, Timing};

/// Retry a dropped axis (fault, disabled) after this long.
pub const RETRY_DROPPED: Duration = Duration::from_millis(100);
/// Retry a failed bring-up (no boot-up, SDO error, lost heartbeat) after this long.
pub const RETRY_FAILED: Duration = Duration::from_millis(500);
/// Feedback older than this is not published.
pub const FEEDBACK_MAX_AGE: Duration = Duration::from_millis(20);

/// The driver's parameters.
#[derive(Debug, Clone)]
pub struct DriverSetup {
    /// Node ids of the pivot's and the C-arc's drive.
    pub nodes: [NodeId; 2],
    /// Encoder increments per motor radian.
    pub counts_per_rad: f64,
    /// Torque limit, N m.
    pub torque_limit: f64,
    /// A command older than this stops the arm.
    pub watchdog: Duration,
    /// The bus timing.
    pub timing: Timing,
}

/// What the driver counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Frames sent.
    pub sent: u64,
    /// Frames received.
    pub received: u64,
    /// Ticks without a fresh command while running.
    pub watchdog_ticks: u64,
    /// Watchdog quick stops begun.
    pub watchdog_stops: u64,
    /// Times an axis reached Operation enabled.
    pub enables: u64,
    /// Times an axis left Running on its own (fault, disabled).
    pub drops: u64,
    /// Bring-ups that failed (the message is in `events`).
    pub failures: u64,
}

/// The measurement the driver publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// When the older of the two axes' TPDO1 arrived (driver time).
    pub at: Duration,
    /// Motor angles, rad.
    pub q_m: [f64; 2],
    /// Link accelerations, rad/s².
    pub qdd: [f64; 2],
    /// The watchdog's quick stop is on.
    pub braking: bool,
}

/// The core.
pub struct ArmDriver {
    master: Master,
    watchdog: Duration,
    command: Option<([f64; 2], Duration)>,
    retry_at: [Option<Duration>; 2],
    running: [bool; 2],
    ours: [bool; 2],
    braking: bool,
    shutting_down: bool,
    published: Option<Duration>,
    /// Counters.
    pub stats: LinkStats,
    events: Vec<String>,
}

impl ArmDriver {
    /// A driver whose bring-up starts at `now`.
    pub fn new(s: &DriverSetup, now: Duration) -> Self {
        let axis = |node| AxisSetup {
            node,
            counts_per_rad: s.counts_per_rad,
            torque_limit: s.torque_limit,
            link_acceleration: true,
        };
        Self {
            master: Master::new(vec![axis(s.nodes[0]), axis(s.nodes[1])], s.timing, now),
            watchdog: s.watchdog,
            command: None,
            retry_at: [None; 2],
            running: [false; 2],
            ours: [false; 2],
            braking: false,
            shutting_down: false,
            published: None,
            stats: LinkStats::default(),
            events: Vec::new(),
        }
    }

    /// A checked actuator command received at `now`.
    pub fn command(&mut self, u: [f64; 2], now: Duration) {
        self.command = Some((u, now));
    }

    /// The graph is stopping: quick stop both axes from now on (not counted as the watchdog).
    pub fn shutdown(&mut self) {
        self.shutting_down = true;
    }

    /// One cycle: watchdog, recovery, the master; the frames to send.
    pub fn step(&mut self, now: Duration, inbox: &[Frame]) -> Vec<Frame> {
        self.stats.received += inbox.len() as u64;
        if self.shutting_down {
            for i in 0..2 {
                self.master.set_torque(i, 0.0);
                self.master.quick_stop(i);
            }
            let out = self.master.step(now, inbox);
            self.stats.sent += out.len() as u64;
            return out;
        }
        let fresh = self
            .command
            .filter(|(_, at)| now.saturating_sub(*at) <= self.watchdog)
            .map(|(u, _)| u);
        for i in 0..2 {
            let phase = self.master.phase(i).cloned();
            match phase {
                Some(Phase::Running) => {
                    self.retry_at[i] = None;
                    if !self.running[i] {
                        self.running[i] = true;
                        self.stats.enables += 1;
                        if self.stats.enables <= 2 {
                            self.events.push(format!(
                                "axis {i}: device {:?}",
                                self.master.device_name(i).unwrap_or("(no 0x1008)")
                            ));
                        }
                    }
                    match fresh {
                        Some(u) => self.master.set_torque(i, u[i]),
                        None => {
                            self.master.set_torque(i, 0.0);
                            self.master.quick_stop(i);
                            self.ours[i] = true;
                        }
                    }
                }
                // Our watchdog's quick stop: resume (transition 16, or a fault reset if the
                // drive faulted meanwhile) when commands are fresh again.
                Some(Phase::Dropped(_)) if self.ours[i] && fresh.is_some() => {
                    self.ours[i] = false;
                    self.master.recover(i, now);
                }
                Some(Phase::Dropped(_)) if self.ours[i] => {}
                Some(Phase::Dropped(state)) => {
                    if self.running[i] {
                        self.running[i] = false;
                        self.stats.drops += 1;
                        self.events.push(format!(
                            "axis {i}: the drive left OPERATION ENABLED for {}",
                            state.name()
                        ));
                    }
                    self.retry(i, now, RETRY_DROPPED);
                }
                Some(Phase::Failed(e)) => {
                    if self.retry_at[i].is_none() {
                        self.stats.failures += 1;
                        self.events.push(format!("axis {i}: {e}"));
                    }
                    self.running[i] = false;
                    self.retry(i, now, RETRY_FAILED);
                }
                _ => {}
            }
        }
        let any_running = (0..2).any(|i| matches!(self.master.phase(i), Some(Phase::Running)));
        let stopping = fresh.is_none() && any_running;
        if stopping || (self.braking && fresh.is_none()) {
            self.stats.watchdog_ticks += 1;
            // Before the first command the drives wait braked too, but that is no watchdog
            // event (as the simulator counts only brakes of a moving robot).
            if !self.braking && self.command.is_some() {
                self.stats.watchdog_stops += 1;
                self.events.push(format!(
                    "watchdog: no actuator command for {:?} at {now:?}: quick stop",
                    self.watchdog
                ));
            }
            self.braking = true;
        } else if fresh.is_some() {
            if self.braking {
                self.events
                    .push(format!("watchdog: commands again at {now:?}: enabling"));
            }
            self.braking = false;
        }
        let out = self.master.step(now, inbox);
        self.stats.sent += out.len() as u64;
        out
    }

    fn retry(&mut self, i: usize, now: Duration, after: Duration) {
        match self.retry_at[i] {
            None => self.retry_at[i] = Some(now + after),
            Some(at) if now >= at => {
                self.retry_at[i] = None;
                self.master.recover(i, now);
            }
            Some(_) => {}
        }
    }

    /// The measurement of the newest TPDOs, once per SYNC answered: `None` if nothing new
    /// arrived since the last call or either axis is older than [`FEEDBACK_MAX_AGE`] (a
    /// frozen drive's old values are never published as new).
    pub fn measurement(&mut self, now: Duration) -> Option<Measurement> {
        let a = self.master.feedback(0)?;
        let b = self.master.feedback(1)?;
        if [a.at, b.at]
            .iter()
            .any(|at| now.saturating_sub(*at) > FEEDBACK_MAX_AGE)
        {
            return None;
        }
        let newest = a.at.max(b.at);
        if self.published.is_some_and(|p| p >= newest) {
            return None;
        }
        self.published = Some(newest);
        Some(Measurement {
            at: a.at.min(b.at),
            q_m: [a.position, b.position],
            qdd: [a.link_acceleration, b.link_acceleration],
            braking: self.braking || !self.master.all_running(),
        })
    }

    /// True when both axes are in Operation enabled.
    pub fn running(&self) -> bool {
        self.master.all_running()
    }

    /// Messages for the log since the last call.
    pub fn events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_canopen::bus::LoopbackBus;
    use stack_canopen::cia402::{QuickStopOption, State};
    use stack_canopen::drive::{AxisConfig, SimDrive};
    use stack_canopen::plant::{Arm, Plant};
    use stack_model::arm::ArmParams;

    fn rig() -> (ArmDriver, SimDrive<Arm>) {
        let n = |i| NodeId::new(i).unwrap();
        let cfg = |i| AxisConfig {
            rated_torque_mnm: 400_000,
            quick_stop: QuickStopOption::Stay,
            holding_brake: true,
            brake_gain: 2000.0,
            max_velocity: 1e3,
            ..AxisConfig::new(n(i))
        };
        let setup = DriverSetup {
            nodes: [n(1), n(2)],
            counts_per_rad: AxisConfig::new(n(1)).counts_per_rad,
            torque_limit: 4000.0,
            watchdog: Duration::from_millis(50),
            timing: Timing::default(),
        };
        let drive = SimDrive::new(
            Arm::at_rest(ArmParams::ASSUMED, [0.0, 0.0]),
            vec![cfg(1), cfg(2)],
        );
        (ArmDriver::new(&setup, Duration::ZERO), drive)
    }

    #[test]
    fn commands_hold_the_arm_the_watchdog_stops_it_and_fresh_commands_resume() {
        let (mut d, mut drive) = rig();
        let bus = LoopbackBus::new();
        let (mut de, mut se) = (bus.endpoint(), bus.endpoint());
        use stack_canopen::bus::Bus;
        let g = ArmParams::ASSUMED.equilibrium([0.0, 0.0]).1;
        let mut inbox = Vec::new();
        let mut run =
            |d: &mut ArmDriver, drive: &mut SimDrive<Arm>, from: u64, to: u64, cmd: bool| {
                for t in from..to {
                    let now = Duration::from_millis(t);
                    if cmd {
                        d.command(g, now);
                    }
                    for f in d.step(now, &inbox) {
                        de.send(&f).unwrap();
                    }
                    drive.step_on(&mut se, now, 0.001).unwrap();
                    inbox.clear();
                    while let Some(f) = de.recv(Duration::ZERO).unwrap() {
                        inbox.push(f);
                    }
                }
            };
        run(&mut d, &mut drive, 0, 500, true);
        assert!(d.running(), "{:?}", d.events());
        let m = d.measurement(Duration::from_millis(500)).unwrap();
        assert!((m.q_m[1] - drive.plant().position(1)).abs() < 1e-4);
        assert!(!m.braking);
        // Commands stop: after the 50 ms watchdog the drives quick-stop and hold.
        run(&mut d, &mut drive, 500, 700, false);
        assert_eq!(d.stats.watchdog_stops, 1);
        assert_eq!(drive.state(1), Some(State::QuickStopActive));
        assert!(d.measurement(Duration::from_millis(700)).unwrap().braking);
        let held = drive.plant().position(1);
        run(&mut d, &mut drive, 700, 900, false);
        assert!(
            (drive.plant().position(1) - held).abs() < 1e-6,
            "held by the brake"
        );
        // Fresh commands: transition 16 back to Operation enabled.
        run(&mut d, &mut drive, 900, 1000, true);
        assert!(d.running());
        assert_eq!(drive.state(1), Some(State::OperationEnabled));
        // A drive fault: the axis drops, is reset and comes back.
        drive.inject(0).unwrap().fault = true;
        run(&mut d, &mut drive, 1000, 1020, true);
        assert!(!d.running(), "{:?} {:?}", drive.state(0), d.master.phase(0));
        run(&mut d, &mut drive, 1020, 2500, true);
        assert!(d.running(), "{:?}", d.events());
        assert_eq!(d.stats.drops, 1);
        let ev = d.events().join("\n");
        assert!(
            ev.contains("axis 0: the drive left OPERATION ENABLED"),
            "{ev}"
        );
    }
}
