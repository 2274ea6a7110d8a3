//! `stack-dac`: the DA converter as a process. At `dac.rate_hz` on absolute deadlines it offers
//! the newest `mpc/plan` to the robot's converter, gives it the newest `plant/state` when it reads
//! one, and publishes its `plant/actuator` command. Prints the loop's lateness at exit.

use stack_config::AnyConfig;
use stack_dac::guarded::Guarded;
use stack_dac::hold::Hold;
use stack_dac::output::Converter;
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
            run(&j, Guarded::from_config(c), c.dac.rate_hz, ages)
        }
        AnyConfig::FlexibleArm(c) => {
            let ages = MaxAges {
                plan: ms(c.dac.plan_stale_ms),
                state: u64::MAX,
                scan: u64::MAX,
            };
            run(&j, Hold::new(c), c.dac.rate_hz, ages)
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

fn run<C: Converter>(j: &Joined, mut dac: C, rate_hz: f64, ages: MaxAges) {
    let plans = j.subscriber::<MpcPlan>();
    let states = C::READS_STATE.then(|| j.subscriber::<PlantState>());
    let scans = C::READS_SCAN.then(|| j.subscriber::<RangeScan>());
    let mut out = j.publisher::<ActuatorCommand>();
    let mut events = C::READS_SCAN.then(|| j.publisher::<GuardEvent>());
    let mut lp = Loop::new(j, rate_hz);
    let dt = lp.period_ns() as f64 * 1e-9;
    let report = lp.run(|tick, stats| {
        let now = tick.now_ns;
        if let Some(p) = newest_valid(&plans, stats, |p| {
            p.header.check_stamp("MpcPlan", now, ages.plan).map(|_| *p)
        }) && let Err(e) = dac.offer(&p)
        {
            stats.reject(&e);
        }
        if let Some(s) = states.as_ref().and_then(|sub| {
            newest_valid(sub, stats, |s| {
                s.header.check_stamp("PlantState", now, ages.state)?;
                C::parse_state(s)
            })
        }) {
            dac.observe(s, tick.now_ns);
        }
        if let Some(scan) = scans.as_ref().and_then(|sub| {
            newest_valid(sub, stats, |s| {
                s.check()?;
                s.header
                    .check_stamp("RangeScan", now, ages.scan)
                    .map(|_| *s)
            })
        }) {
            dac.observe_scan(&scan);
        }
        if let Some(cmd) = dac.output(tick.deadline_ns, dt)
            && let Err(e) = out.publish(cmd)
        {
            eprintln!("{BIN}: {e}");
        }
        if let (Some(e), Some(p)) = (dac.take_event(), events.as_mut()) {
            eprintln!(
                "{BIN}: guard stop #{} at t = {:.2} s (v {:.2} m/s, predicted clearance {:.2} m)",
                e.count,
                j.scenario_time(e.header.stamp_ns),
                e.v,
                e.clearance_m
            );
            let _ = p.publish(e);
        }
        dac.counters()
    });
    let c = dac.counters();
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
