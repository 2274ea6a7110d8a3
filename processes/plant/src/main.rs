//! `stack-plant`: the simulated plant as a process. Subscribes to `plant/actuator`, integrates
//! the robot (the wheelchair of seed 000 eqs. 1-2, or seed 001's flexible arm) with RK4 at
//! `plant.rate_hz` on absolute deadlines, publishes `plant/state` every tick, `sensor/range` at
//! the scanner's rate and `plant/collision` on contact. A restarted plant resumes from the state
//! the launcher retained; on SIGTERM it brakes to standstill before it ends.

use stack_config::AnyConfig;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{ActuatorCommand, CollisionEvent, PlantState, RangeScan, clock, signals};
use stack_plant::arm_sim::ArmSim;
use stack_plant::node::{PlantInputs, PlantNode};
use stack_plant::sim::PlantSim;
use stack_plant::simulated::SimulatedPlant;
use stack_shell::{Joined, Loop, join, newest_valid};

const BIN: &str = "stack-plant";

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => run(
            &j,
            PlantSim::from_sections(&c.model, &c.plant, &c.world),
            c.plant.rate_hz,
            c.plant.watchdog_ms,
        ),
        AnyConfig::FlexibleArm(c) => run(
            &j,
            ArmSim::new(&c.arm, &c.plant, &c.scenario),
            c.plant.rate_hz,
            c.plant.watchdog_ms,
        ),
    }
}

/// How long the plant brakes after a stop request before it ends regardless, ns.
const SHUTDOWN_BRAKING_NS: u64 = 1_500_000_000;

fn lp_period_s(rate_hz: f64) -> f64 {
    clock::period_ns(rate_hz) as f64 * 1e-9
}

/// Runs the plant; an actuator command older than `watchdog_ms` or from the future is refused
/// and counted.
fn run<P: SimulatedPlant>(j: &Joined, mut plant: P, rate_hz: f64, watchdog_ms: f64) {
    let command_max_age_ns = (watchdog_ms * 1e6) as u64;
    if let Some(r) = j.retained(200).filter(|r| r.has_state == 1)
        && plant.resume(&r.state)
    {
        eprintln!(
            "{BIN}: resumed from the state retained at t = {:.2} s",
            j.scenario_time(r.state.header.stamp_ns)
        );
    }
    let actuator = j.subscriber::<ActuatorCommand>();
    let mut state_out = j.publisher::<PlantState>();
    let mut collision_out = j.publisher::<CollisionEvent>();
    let mut scans_out = j.publisher::<RangeScan>();
    let mut lp = Loop::new(j, rate_hz);
    let mut node = PlantNode::new(plant, lp.period_ns(), j.epoch_ns);
    let mut stop_at: Option<u64> = None;
    let report = lp.run_until(|tick, stats| {
        let check = |c: &ActuatorCommand| {
            c.check(2)?;
            c.header
                .check_stamp("ActuatorCommand", tick.now_ns, command_max_age_ns)?;
            Ok::<_, stack_ipc::SampleError>([c.u[0], c.u[1]])
        };
        // After a stop request no command is taken any more (one still in flight from a dying
        // DAC must not undo the braking, with or without the watchdog).
        let command = newest_valid(&actuator, stats, check)
            .filter(|_| stop_at.is_none())
            .map(|u| (u, tick.now_ns));
        // Asked to stop: no more commands, the watchdog's brakes bring the robot to rest.
        if signals::stop_requested() && stop_at.is_none() {
            stop_at = Some(tick.now_ns);
            node.stop();
        }
        let inputs = PlantInputs {
            command: command.filter(|_| stop_at.is_none()),
        };
        let tick = Tick {
            now_ns: tick.now_ns,
            deadline_ns: tick.deadline_ns,
            period_s: lp_period_s(rate_hz),
        };
        let out = node.step(inputs, tick);
        for ev in out.collisions {
            eprintln!(
                "{BIN}: collision #{} with obstacle {} at t = {:.2} s",
                ev.count,
                ev.obstacle,
                j.scenario_time(ev.header.stamp_ns)
            );
            let _ = collision_out.publish(ev);
        }
        if let Err(e) = state_out.publish(out.state) {
            eprintln!("{BIN}: {e}");
        }
        if let Some(scan) = out.scan
            && let Err(e) = scans_out.publish(scan)
        {
            eprintln!("{BIN}: {e}");
        }
        let go_on = stop_at.is_none_or(|at| {
            !node.plant.at_rest() && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_BRAKING_NS
        });
        (node.plant.counters(), go_on)
    });
    let plant = node.plant;
    eprintln!("{BIN}: {}; {report}", plant.exit_line());
}
