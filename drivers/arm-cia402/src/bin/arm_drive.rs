//! `stack-arm-drive`: the flexible arm's driver over CANopen CiA 402, in the plant's place in
//! the graph (`[processes.plant] binary = "stack-arm-drive"`): subscribes to `plant/actuator`,
//! masters the two drives (node ids `--nodes`, default 1,2) on `--bus` (default: the graph's
//! datagram bus), publishes `plant/state` with z = [q_m; q̈] from their TPDOs (no true state:
//! this is a driver). Its own watchdog quick-stops the drives when commands stop.

use std::time::Duration;

use clap::Parser;
use stack_arm_cia402::driver::{ArmDriver, DriverSetup};
use stack_arm_cia402::say;
use stack_arm_cia402::transport::{DriveArgs, arm_link};
use stack_canopen::bus::{Bus, drain};
use stack_canopen::frame::NodeId;
use stack_canopen::master::Timing;
use stack_config::ArmConfig;
use stack_ipc::{
    ActuatorCommand, ArmState, CanDriverCounters, PlantState, Publisher, SampleError, clock,
    signals,
};
use stack_shell::{Joined, Loop, join_with, newest_valid};

const BIN: &str = "stack-arm-drive";

/// Bus reads per tick at the most (a 1 Mbit/s bus carries about 8 frames per ms).
const MAX_READS: usize = 4096;

/// How long the driver keeps quick-stopping after a stop request before it ends.
const SHUTDOWN: Duration = Duration::from_millis(50);

/// The flexible arm's driver over CANopen CiA 402, in the plant's place in the graph.
#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    drive: DriveArgs,
}

fn main() {
    let a = Args::parse().drive;
    let j = join_with(BIN, &a.process);
    let (cfg, bus_link) = arm_link(&j, &a.link);
    let setup = driver_setup(&j, cfg, bus_link.nodes, bus_link.counts_per_rad);
    let bus = bus_link
        .spec
        .open()
        .unwrap_or_else(|e| j.fail(&e.to_string()));
    let actuator = j.subscriber::<ActuatorCommand>();
    let state_out = j.publisher::<PlantState>();
    let mut lp = Loop::new(&j, cfg.plant.rate_hz);
    let start_ns = clock::monotonic_ns();
    let mut link = Link {
        bus,
        driver: ArmDriver::new(&setup, Duration::ZERO),
        state_out,
        start_ns,
        errors: BusErrors::default(),
        states: 0,
    };
    let watchdog_ns = setup.watchdog.as_nanos() as u64;
    let mut stop_at: Option<Duration> = None;
    let rate_mhz = (cfg.plant.rate_hz * 1e3).round() as u64;
    let report = lp.run_until(|tick, stats| {
        let now = Duration::from_nanos(tick.now_ns.saturating_sub(start_ns));
        let check = |c: &ActuatorCommand| {
            c.check(2)?;
            c.header
                .check_stamp("ActuatorCommand", tick.now_ns, watchdog_ns)?;
            Ok::<_, SampleError>([c.u[0], c.u[1]])
        };
        if let Some(u) = newest_valid(&actuator, stats, check) {
            link.driver.command(u, now);
        }
        if signals::stop_requested() && stop_at.is_none() {
            stop_at = Some(now);
            link.driver.shutdown();
        }
        link.exchange(now);
        link.publish_measurement(now);
        let go_on = stop_at.is_none_or(|at| now.saturating_sub(at) < SHUTDOWN);
        (link.counters(rate_mhz), go_on)
    });
    let (s, bus_errors) = (link.driver.stats, link.errors.count);
    say!(
        "{BIN}: bus {}: {} frames sent, {} received, {bus_errors} bus errors; {} enables, {} drops, {} failed bring-ups, {} watchdog stops; {report}",
        bus_link.spec,
        s.sent,
        s.received,
        s.enables,
        s.drops,
        s.failures,
        s.watchdog_stops
    );
}

/// The drives' setup from the config: `nodes` checked, its torque limit and watchdog, and
/// timeouts for a loaded machine.
fn driver_setup(j: &Joined, cfg: &ArmConfig, nodes: [u8; 2], counts_per_rad: f64) -> DriverSetup {
    let node = |id| NodeId::new(id).unwrap_or_else(|| j.fail("--nodes: expected 1..=127"));
    DriverSetup {
        nodes: [node(nodes[0]), node(nodes[1])],
        counts_per_rad,
        torque_limit: cfg.plant.torque_limit_nm,
        watchdog: Duration::from_secs_f64(cfg.plant.watchdog_ms * 1e-3),
        // Process scheduling on a loaded machine: a heartbeat consumer of 300 ms, SDO
        // responses within 200 ms, a boot-up wait of 2 s (the drives may start later).
        timing: Timing {
            heartbeat_timeout: Duration::from_millis(300),
            sdo_timeout: Duration::from_millis(200),
            boot_timeout: Duration::from_secs(2),
            ..Timing::default()
        },
    }
}

/// The bus's errors: counted, and each logged unless it repeats the one before.
#[derive(Debug, Default)]
struct BusErrors {
    count: u64,
    last: Option<String>,
}

impl BusErrors {
    /// Counts `e` and logs it unless it is the same as the last one.
    fn note(&mut self, e: impl std::fmt::Display) {
        self.count += 1;
        let e = e.to_string();
        if self.last.as_ref() != Some(&e) {
            say!("{BIN}: {e}");
            self.last = Some(e);
        }
    }
}

/// The driver on its bus, and what it publishes: the drives' measurements as `plant/state`.
struct Link {
    bus: Box<dyn Bus>,
    driver: ArmDriver,
    state_out: Publisher<PlantState>,
    /// When the driver's clock started, CLOCK_MONOTONIC ns.
    start_ns: u64,
    errors: BusErrors,
    /// The states published.
    states: u64,
}

impl Link {
    /// At `now`: drains the bus, steps the driver on what arrived, sends its frames and logs
    /// its events.
    fn exchange(&mut self, now: Duration) {
        let inbox = drain(&mut *self.bus, MAX_READS);
        for e in inbox.errors {
            self.errors.note(e);
        }
        for f in self.driver.step(now, &inbox.frames) {
            if let Err(e) = self.bus.send(&f) {
                self.errors.note(e);
            }
        }
        for e in self.driver.events() {
            say!("{BIN}: {e}");
        }
    }

    /// Publishes the drives' newest measurement at `now`, if there is one, as `plant/state`.
    fn publish_measurement(&mut self, now: Duration) {
        let Some(m) = self.driver.measurement(now) else {
            return;
        };
        let mut s = PlantState {
            watchdog_braking: m.braking as u8,
            ..PlantState::default()
        };
        ArmState {
            q_m: m.q_m,
            qdd: m.qdd,
            truth: None,
        }
        .write(&mut s);
        // Stamped when the TPDO arrived: the controllers see the measurement's true age.
        s.header.stamp_ns = self.start_ns + m.at.as_nanos() as u64;
        match self.state_out.publish(s) {
            Ok(_) => self.states += 1,
            Err(e) => say!("{BIN}: {e}"),
        }
    }

    /// The driver's counters, at a loop rate of `rate_mhz` mHz.
    fn counters(&self, rate_mhz: u64) -> CanDriverCounters {
        let d = self.driver.stats;
        CanDriverCounters {
            frames_tx: d.sent,
            frames_rx: d.received,
            bus_errors: self.errors.count,
            enables: d.enables,
            drops: d.drops,
            failed_bringups: d.failures,
            watchdog_stops: d.watchdog_stops,
            watchdog_ticks: d.watchdog_ticks,
            states: self.states,
            rate_mhz,
        }
    }
}
