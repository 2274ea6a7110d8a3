//! `stack-plant`: the simulated wheelchair as a process. Subscribes to `plant/actuator`, integrates
//! eqs. (1)-(2) with RK4 at `plant.rate_hz` on absolute deadlines, publishes `plant/state` every
//! tick and `plant/collision` on contact. Stats counters: [0] collisions, [1] watchdog ticks.
//! With a flexible-arm graph it runs seed 001's robot instead (`arm_loop`).

use stack_ipc::{ActuatorCommand, CollisionEvent, Header, PlantState, clock, signals};
use stack_plant::sim::PlantSim;
use stack_model::wheelchair::{INPUT_DIM, STATE_DIM};
use stack_shell::{StatsReporter, fail, join, newest_valid};

mod arm_loop;

const BIN: &str = "stack-plant";

fn main() {
    let j = join(BIN);
    if let stack_config::AnyConfig::FlexibleArm(arm) = &j.scenario {
        arm_loop::run(&j, arm);
        return;
    }
    let cfg = j.wheelchair(BIN);
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<ActuatorCommand>()?,
            j.node.publisher::<PlantState>()?,
            j.node.publisher::<CollisionEvent>()?,
        ))
    })();
    let (actuator, mut state_out, mut collision_out) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(&j);
    let mut plant = PlantSim::from_config(cfg);
    let period_ns = (1e9 / cfg.plant.rate_hz) as u64;
    let dt = period_ns as f64 * 1e-9;
    let start = clock::monotonic_ns();
    let mut ticker = clock::Ticker::new(period_ns, start, period_ns);
    let mut last_cmd: Option<([f64; 2], u64)> = None;
    let mut sim_ns = start;
    let mut clearance = f64::INFINITY;

    while !signals::stop_requested() {
        let (deadline, now) = ticker.wait();
        if let Some(c) = newest_valid(BIN, &actuator, &mut stats, |c| c.check(INPUT_DIM)) {
            last_cmd = Some(([c.u[0], c.u[1]], now));
        }
        // Integrate up to this deadline in steps of the nominal period (catches up after overruns).
        while sim_ns < deadline {
            let t = j.scenario_time(sim_ns);
            let age = last_cmd.map(|(u, at)| (u, sim_ns.saturating_sub(at) as f64 * 1e-9));
            let out = plant.tick(t, dt, age.as_ref().map(|(u, a)| (u, *a)));
            sim_ns += period_ns;
            clearance = out.clearance;
            for c in out.contacts {
                let s = plant.state;
                let ev = CollisionEvent {
                    header: Header {
                        seq: 0,
                        stamp_ns: sim_ns,
                    },
                    obstacle: c.obstacle as u32,
                    count: plant.world.collisions,
                    position: [s[2], s[3]],
                    penetration_m: c.penetration,
                };
                eprintln!(
                    "{BIN}: collision #{} with obstacle {} at t = {:.2} s",
                    plant.world.collisions,
                    c.obstacle,
                    j.scenario_time(sim_ns)
                );
                let _ = collision_out.publish(ev);
            }
        }
        let mut s = PlantState {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            dim: STATE_DIM as u32,
            collisions: plant.world.collisions,
            ..PlantState::default()
        };
        s.x[..STATE_DIM].copy_from_slice(&plant.state);
        s.min_clearance_m = plant.world.min_clearance;
        s.clearance_m = clearance;
        s.watchdog_braking = plant.braking as u8;
        s.in_collision = plant.world.in_contact() as u8;
        if let Err(e) = state_out.publish(s) {
            eprintln!("{BIN}: {e}");
        }
        let st = &mut stats.stats;
        st.counters[0] = plant.world.collisions as u64;
        st.counters[1] = plant.watchdog_ticks;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
}
