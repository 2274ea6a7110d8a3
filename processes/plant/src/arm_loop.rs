//! The flexible-arm plant loop (seed 001): subscribes to `plant/actuator`, integrates eq. (2) with
//! RK4 at `plant.rate_hz`, publishes `plant/state` with x = [z (4); true state (8)]: the first four
//! entries are the measurement z = [q_m; q̈] a real driver provides, the rest is simulation truth
//! for logging. Stats counters: [1] watchdog ticks, [2] samples with an unbounded state.

use stack_config::ArmGraphConfig;
use stack_ipc::{ActuatorCommand, Header, PlantState, clock, signals};
use stack_model::arm::{NU, NX};
use stack_plant::arm_sim::ArmSim;
use stack_shell::{Joined, StatsReporter, fail, newest_valid};

const BIN: &str = "stack-plant";

/// Runs until asked to stop.
pub fn run(j: &Joined, cfg: &ArmGraphConfig) {
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<ActuatorCommand>()?,
            j.node.publisher::<PlantState>()?,
        ))
    })();
    let (actuator, mut state_out) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(j);
    let mut sim = ArmSim::from_config(cfg);
    let period_ns = (1e9 / cfg.plant.rate_hz) as u64;
    let dt = period_ns as f64 * 1e-9;
    let start = clock::monotonic_ns();
    let mut ticker = clock::Ticker::new(period_ns, start, period_ns);
    let mut last_cmd: Option<([f64; NU], u64)> = None;
    let mut sim_ns = start;
    let mut unbounded = 0u64;
    while !signals::stop_requested() {
        let (deadline, now) = ticker.wait();
        if let Some(c) = newest_valid(BIN, &actuator, &mut stats, |c| c.check(NU)) {
            last_cmd = Some(([c.u[0], c.u[1]], now));
        }
        while sim_ns < deadline {
            let t = j.scenario_time(sim_ns);
            let age = last_cmd.map(|(u, at)| (u, sim_ns.saturating_sub(at) as f64 * 1e-9));
            sim.tick(t, dt, age.as_ref().map(|(u, a)| (u, *a)));
            sim_ns += period_ns;
        }
        if !sim.bounded() {
            unbounded += 1;
        }
        let mut s = PlantState {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            dim: (4 + NX) as u32,
            ..PlantState::default()
        };
        s.x[..4].copy_from_slice(&sim.measurement());
        s.x[4..4 + NX].copy_from_slice(&sim.state);
        s.watchdog_braking = sim.braking as u8;
        if let Err(e) = state_out.publish(s) {
            eprintln!("{BIN}: {e}");
        }
        stats.stats.counters[1] = sim.watchdog_ticks;
        stats.stats.counters[2] = unbounded;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
    let (xe, _) = sim.params.equilibrium(cfg.arm.operating_point_rad);
    eprintln!(
        "{BIN}: flexible arm: motor angles {:+.5} / {:+.5} rad from the operating point, watchdog ticks {}",
        sim.state[6] - xe[6],
        sim.state[7] - xe[7],
        sim.watchdog_ticks
    );
}
