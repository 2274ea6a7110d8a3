//! `stack-plant`: the simulated plant as a process. Subscribes to `plant/actuator`, integrates
//! the robot (the wheelchair of seed 000 eqs. 1-2, or seed 001's flexible arm) with RK4 at
//! `plant.rate_hz` on absolute deadlines, publishes `plant/state` every tick, `sensor/range` at
//! the scanner's rate and `plant/collision` on contact. A restarted plant resumes from the state
//! the launcher retained; on SIGTERM it brakes to standstill before it ends.

use stack_config::AnyConfig;
use stack_ipc::{ActuatorCommand, CollisionEvent, PlantState, RangeScan, clock, signals};
use stack_plant::arm_sim::ArmSim;
use stack_plant::sim::PlantSim;
use stack_plant::simulated::SimulatedPlant;
use stack_shell::{Joined, Loop, join, newest_valid};

const BIN: &str = "stack-plant";

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => {
            let max_age = ms(c.plant.watchdog_ms);
            run(&j, PlantSim::from_config(c), c.plant.rate_hz, max_age)
        }
        AnyConfig::FlexibleArm(c) => {
            let max_age = ms(c.plant.watchdog_ms);
            run(&j, ArmSim::from_config(c), c.plant.rate_hz, max_age)
        }
    }
}

/// How long the plant brakes after a stop request before it ends regardless, ns.
const SHUTDOWN_BRAKING_NS: u64 = 1_500_000_000;

fn ms(v: f64) -> u64 {
    (v * 1e6) as u64
}

/// Runs the plant; an actuator command older than `command_max_age_ns` (the watchdog) or from
/// the future is refused and counted.
fn run<P: SimulatedPlant>(j: &Joined, mut plant: P, rate_hz: f64, command_max_age_ns: u64) {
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
    let period_ns = lp.period_ns();
    let dt = period_ns as f64 * 1e-9;
    let mut last_cmd: Option<([f64; 2], u64)> = None;
    let mut sim_ns: Option<u64> = None;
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
        if let Some(u) = newest_valid(&actuator, stats, check).filter(|_| stop_at.is_none()) {
            last_cmd = Some((u, tick.now_ns));
        }
        // Asked to stop: no more commands, the watchdog's brakes bring the robot to rest.
        if signals::stop_requested() && stop_at.is_none() {
            stop_at = Some(tick.now_ns);
            last_cmd = None;
            plant.shutdown();
        }
        // Integrate up to this deadline in steps of the nominal period (catches up after overruns).
        let from = *sim_ns.get_or_insert(tick.deadline_ns);
        let mut at = from;
        while at < tick.deadline_ns {
            let t = j.scenario_time(at);
            let age = last_cmd.map(|(u, rx)| (u, at.saturating_sub(rx) as f64 * 1e-9));
            let events = plant.advance(t, dt, age.as_ref().map(|(u, a)| (u, *a)));
            at += period_ns;
            for mut ev in events {
                ev.header.stamp_ns = at;
                eprintln!(
                    "{BIN}: collision #{} with obstacle {} at t = {:.2} s",
                    ev.count,
                    ev.obstacle,
                    j.scenario_time(at)
                );
                let _ = collision_out.publish(ev);
            }
        }
        sim_ns = Some(at);
        let mut s = plant.sample();
        s.header.stamp_ns = tick.now_ns;
        if let Err(e) = state_out.publish(s) {
            eprintln!("{BIN}: {e}");
        }
        if let Some(scan) = plant.sense(j.scenario_time(tick.now_ns), tick.now_ns)
            && let Err(e) = scans_out.publish(scan)
        {
            eprintln!("{BIN}: {e}");
        }
        let go_on = stop_at.is_none_or(|at| {
            !plant.at_rest() && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_BRAKING_NS
        });
        (plant.counters(), go_on)
    });
    eprintln!("{BIN}: {}; {report}", plant.exit_line());
}
