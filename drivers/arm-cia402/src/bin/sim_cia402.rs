//! `stack-sim-cia402`: the flexible arm's two CiA 402 drives, simulated, on `--bus` (default:
//! the graph's datagram bus): the arm of seed 001 (the config's model with `plant.k_factor`,
//! `plant.jm_factor`, at rest at the operating point, the scenario's load disturbance) behind
//! two CANopen nodes (`--nodes`, default 1,2) with holding brakes, quick stop option code 6,
//! an RPDO timeout (`--rpdo-timeout-ms`) and the link acceleration in TPDO2.

use std::time::Duration;

use clap::Parser;
use stack_arm_cia402::say;
use stack_arm_cia402::transport::{DriveArgs, arm_link};
use stack_canopen::bus::{Bus, drain};
use stack_canopen::cia402::QuickStopOption;
use stack_canopen::cia402::State;
use stack_canopen::drive::{AxisConfig, ERROR_RPDO_TIMEOUT, SimDrive};
use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::plant::{Arm, Plant};
use stack_config::ArmConfig;
use stack_ipc::PlantCounters;
use stack_shell::{Joined, Loop, Tick, join_with};

const BIN: &str = "stack-sim-cia402";

/// Bus reads per tick at the most (a 1 Mbit/s bus carries about 8 frames per ms).
const MAX_READS: usize = 4096;

/// The flexible arm's two CiA 402 drives, simulated, on the graph's bus.
#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    drive: DriveArgs,
    /// Fault when no RPDO arrives for this long in Operation enabled, ms.
    #[arg(long, default_value_t = 200.0)]
    rpdo_timeout_ms: f64,
    /// Motor rated torque 0x6076 (the unit of the torque set point is 1/1000 of it), N m.
    #[arg(long, default_value_t = 400.0)]
    rated_torque_nm: f64,
}

/// The arm with the scenario's load disturbance from `at_s` on.
struct Loaded {
    arm: Arm,
    t: f64,
    disturbance: [f64; 2],
    at_s: f64,
}

impl Plant for Loaded {
    fn axes(&self) -> usize {
        2
    }
    fn step(&mut self, torque: &[f64], dt: f64) {
        let mut u = [torque[0], torque[1]];
        if self.t >= self.at_s {
            u[0] += self.disturbance[0];
            u[1] += self.disturbance[1];
        }
        self.arm.step(&u, dt);
    }
    fn position(&self, axis: usize) -> f64 {
        self.arm.position(axis)
    }
    fn velocity(&self, axis: usize) -> f64 {
        self.arm.velocity(axis)
    }
    fn link_acceleration(&self, axis: usize) -> f64 {
        self.arm.link_acceleration(axis)
    }
    fn hold(&mut self, axis: usize, position: f64) {
        self.arm.hold(axis, position)
    }
}

fn main() {
    let a = Args::parse();
    let j = join_with(BIN, &a.drive.process);
    let (cfg, bus_link) = arm_link(&j, &a.drive.link);
    check_args(&j, &a);
    let drive = sim_drive(&j, cfg, &a, bus_link.nodes, bus_link.counts_per_rad);
    let bus = bus_link
        .spec
        .open()
        .unwrap_or_else(|e| j.fail(&e.to_string()));
    let mut lp = Loop::new(&j, cfg.plant.rate_hz);
    let mut sim = Sim {
        drive,
        bus,
        dt: lp.period_ns() as f64 * 1e-9,
        period_ns: lp.period_ns(),
        start_ns: None,
        sim_ns: None,
        bus_errors: 0,
        watch: Watch::new([bus_link.nodes[0], bus_link.nodes[1]]),
    };
    let report = lp.run(|tick, _| sim.tick(&j, tick));
    let (drive, watch) = (&sim.drive, &sim.watch);
    say!(
        "{BIN}: bus {}: states {:?} / {:?}, error codes {:#06x} / {:#06x}, {} bus errors; RPDO timeouts {}, longest unfed torque {} ms; {report}",
        bus_link.spec,
        drive.state(0).map(|s| s.name()),
        drive.state(1).map(|s| s.name()),
        drive.error_code(0).unwrap_or(0),
        drive.error_code(1).unwrap_or(0),
        sim.bus_errors,
        watch.trips,
        watch.unfed_max.as_millis(),
    );
}

/// Ends the process when `--rpdo-timeout-ms` or `--rated-torque-nm` is out of range.
fn check_args(j: &Joined, a: &Args) {
    if !(a.rpdo_timeout_ms.is_finite() && (1.0..=60_000.0).contains(&a.rpdo_timeout_ms)) {
        j.fail(&format!(
            "--rpdo-timeout-ms: expected 1..=60000, found {}",
            a.rpdo_timeout_ms
        ));
    }
    if !(a.rated_torque_nm.is_finite() && (0.001..=4.0e6).contains(&a.rated_torque_nm)) {
        j.fail(&format!(
            "--rated-torque-nm: expected 0.001..=4e6, found {}",
            a.rated_torque_nm
        ));
    }
}

/// The two drives of `nodes` over the loaded arm of the config, as the options set them up.
fn sim_drive(
    j: &Joined,
    cfg: &ArmConfig,
    a: &Args,
    nodes: [u8; 2],
    counts_per_rad: f64,
) -> SimDrive<Loaded> {
    let params = cfg.arm.scaled(cfg.plant.k_factor, cfg.plant.jm_factor);
    let plant = Loaded {
        arm: Arm::at_rest(params, cfg.arm.operating_point_rad),
        t: 0.0,
        disturbance: cfg.scenario.disturbance_nm,
        at_s: cfg.scenario.disturbance_at_s,
    };
    let axis = |id: u8| AxisConfig {
        counts_per_rad,
        rated_torque_mnm: (a.rated_torque_nm * 1000.0).round() as u32,
        max_velocity: 50.0,
        rpdo_timeout: Some(Duration::from_secs_f64(a.rpdo_timeout_ms * 1e-3)),
        quick_stop: QuickStopOption::Stay,
        brake_gain: cfg.plant.brake_damping,
        holding_brake: true,
        ..AxisConfig::new(NodeId::new(id).unwrap_or_else(|| j.fail("--nodes: expected 1..=127")))
    };
    SimDrive::new(plant, vec![axis(nodes[0]), axis(nodes[1])])
}

/// The drives on their bus, stepped on the loop's deadlines.
struct Sim {
    drive: SimDrive<Loaded>,
    bus: Box<dyn Bus>,
    /// The loop's period, s and ns.
    dt: f64,
    period_ns: u64,
    /// The first tick's deadline, ns: the drives' time zero.
    start_ns: Option<u64>,
    /// The deadline the next step simulates, ns.
    sim_ns: Option<u64>,
    bus_errors: u64,
    watch: Watch,
}

impl Sim {
    /// One tick of the loop: the frames that arrived, the steps up to `tick`'s deadline; the
    /// counters.
    fn tick(&mut self, j: &Joined, tick: Tick) -> PlantCounters {
        let inbox = self.receive();
        self.catch_up(j, tick.deadline_ns, &inbox);
        PlantCounters {
            unfed_torque_max_ms: self.watch.unfed_max.as_millis() as u64,
            drive_watchdog_trips: self.watch.trips,
            ..PlantCounters::default()
        }
    }

    /// The frames on the bus now; the first bus error is logged, all are counted.
    fn receive(&mut self) -> Vec<Frame> {
        let inbox = drain(&mut *self.bus, MAX_READS);
        if let Some(e) = inbox.errors.first()
            && self.bus_errors == 0
        {
            say!("{BIN}: {e}");
        }
        self.bus_errors += inbox.errors.len() as u64;
        inbox.frames
    }

    /// Steps the drives up to `deadline_ns` and sends their frames: one step per tick in
    /// nominal periods; after an overrun, catch up to this deadline first (with the torques
    /// held) and answer `inbox` at the last step, so a TPDO reports the newest state.
    fn catch_up(&mut self, j: &Joined, deadline_ns: u64, inbox: &[Frame]) {
        let start = *self.start_ns.get_or_insert(deadline_ns);
        let mut at = self.sim_ns.unwrap_or(start);
        loop {
            let last = at + self.period_ns > deadline_ns;
            self.drive.plant_mut().t = j.scenario_time(at);
            let now = Duration::from_nanos(at - start);
            let frames = self
                .drive
                .step(now, self.dt, if last { inbox } else { &[] });
            self.watch.observe(&self.drive, now);
            for f in frames {
                if self.bus.send(&f).is_err() {
                    self.bus_errors += 1;
                }
            }
            at += self.period_ns;
            if last {
                break;
            }
        }
        self.sim_ns = Some(at);
    }
}

/// What the drives did, seen from outside them: every state change as a log line, the RPDO
/// timeouts (the drive's watchdog on its host), and the longest a commanded torque stayed on
/// without an RPDO.
struct Watch {
    nodes: [u8; 2],
    state: [Option<State>; 2],
    trips: u64,
    unfed_max: Duration,
}

impl Watch {
    fn new(nodes: [u8; 2]) -> Self {
        Self {
            nodes,
            state: [None; 2],
            trips: 0,
            unfed_max: Duration::ZERO,
        }
    }

    fn observe<P: Plant>(&mut self, drive: &SimDrive<P>, now: Duration) {
        for i in 0..2 {
            let st = drive.state(i);
            if st != self.state[i] {
                let code = drive.error_code(i).unwrap_or(0);
                say!(
                    "{BIN}: node {}: {} -> {} at t = {:.3} s, error code {code:#06x}",
                    self.nodes[i],
                    self.state[i].map_or("-", |s| s.name()),
                    st.map_or("-", |s| s.name()),
                    now.as_secs_f64()
                );
                let faulted = matches!(st, Some(State::FaultReactionActive | State::Fault));
                if faulted
                    && self.state[i] == Some(State::OperationEnabled)
                    && code == ERROR_RPDO_TIMEOUT
                {
                    self.trips += 1;
                }
                self.state[i] = st;
            }
            if st == Some(State::OperationEnabled)
                && drive.torque(i).abs() > 1e-9
                && let Some(last) = drive.last_rpdo(i)
            {
                self.unfed_max = self.unfed_max.max(now.saturating_sub(last));
            }
        }
    }
}
