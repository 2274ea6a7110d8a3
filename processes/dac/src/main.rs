//! `stack-dac`: the DA converter as a process, the shell around [`DacNode`]. At `dac.rate_hz`
//! on absolute deadlines it drains the newest checked `mpc/plan`, `plant/state` and
//! `sensor/range` into the node's inputs, steps it, and publishes its `plant/actuator` command
//! and guard events. Prints the loop's lateness at exit.

use stack_config::AnyConfig;
use stack_dac::converter::PlanContract;
use stack_dac::guarded::Guarded;
use stack_dac::hold::Hold;
use stack_dac::node::{DacInputs, DacNode};
use stack_dac::output::Converter;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{ActuatorCommand, GuardEvent, MpcPlan, PlantState, RangeScan};
use stack_shell::{Joined, Loop, join, newest_valid};

const BIN: &str = "stack-dac";

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => {
            let ages = MaxAges {
                // A plan past its horizon is of no use; the state and scans as the DAC and the
                // guard treat them.
                plan: (c.mpc.horizon as f64 / c.mpc.rate_hz * 1e9) as u64,
                state: ms(c.dac.state_stale_ms),
                scan: ms(c.guard.range_stale_ms),
            };
            let dac = Guarded::new(
                &c.dac,
                c.guard,
                &c.model,
                c.plant.chair_radius_m,
                &PlanContract::of(&c.mpc),
            );
            run(&j, dac, c.dac.rate_hz, ages)
        }
        AnyConfig::FlexibleArm(c) => {
            let ages = MaxAges {
                plan: ms(c.dac.plan_stale_ms),
                state: u64::MAX,
                scan: u64::MAX,
            };
            run(&j, Hold::new(&c.dac), c.dac.rate_hz, ages)
        }
    }
}

fn ms(v: f64) -> u64 {
    (v * 1e6) as u64
}

/// The oldest sample of each input the DAC takes (older ones, and ones from the future, are
/// refused and counted), ns.
struct MaxAges {
    plan: u64,
    state: u64,
    scan: u64,
}

fn run<C: Converter>(j: &Joined, dac: C, rate_hz: f64, ages: MaxAges) {
    let mut node = DacNode::new(dac);
    let plans = j.subscriber::<MpcPlan>();
    let states = C::READS_STATE.then(|| j.subscriber::<PlantState>());
    let scans = C::READS_SCAN.then(|| j.subscriber::<RangeScan>());
    let mut out = j.publisher::<ActuatorCommand>();
    let mut events = C::READS_SCAN.then(|| j.publisher::<GuardEvent>());
    let mut lp = Loop::new(j, rate_hz);
    let period_s = lp.period_ns() as f64 * 1e-9;
    let report = lp.run(|tick, stats| {
        let now = tick.now_ns;
        let inputs = DacInputs {
            plan: newest_valid(&plans, stats, |p| {
                p.header.check_stamp("MpcPlan", now, ages.plan).map(|_| *p)
            }),
            state: states.as_ref().and_then(|sub| {
                newest_valid(sub, stats, |s| {
                    s.header.check_stamp("PlantState", now, ages.state)?;
                    C::parse_state(s)
                })
            }),
            scan: scans.as_ref().and_then(|sub| {
                newest_valid(sub, stats, |s| {
                    s.check()?;
                    s.header
                        .check_stamp("RangeScan", now, ages.scan)
                        .map(|_| *s)
                })
            }),
        };
        let step = node.step(
            inputs,
            Tick {
                now_ns: now,
                deadline_ns: tick.deadline_ns,
                period_s,
            },
        );
        if let Some(e) = &step.refused {
            stats.reject(e);
        }
        if let Some(cmd) = step.command
            && let Err(e) = out.publish(cmd)
        {
            eprintln!("{BIN}: {e}");
        }
        if let (Some(e), Some(p)) = (step.event, events.as_mut()) {
            eprintln!(
                "{BIN}: guard stop #{} at t = {:.2} s (v {:.2} m/s, predicted clearance {:.2} m)",
                e.count,
                j.scenario_time(e.header.stamp_ns),
                e.v,
                e.clearance_m
            );
            let _ = p.publish(e);
        }
        node.counters()
    });
    let c = node.counters();
    eprintln!(
        "{BIN}: {report}; ticks normal/plan-tail/safe-stop/guard {}/{}/{}/{}; intervals m=0/1/2: {}/{}/{}",
        c.normal_ticks,
        c.plan_tail_ticks,
        c.safe_stop_ticks,
        c.guard_ticks,
        c.order_m0,
        c.order_m1,
        c.order_m2
    );
}
