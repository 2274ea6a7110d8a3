//! `stack-dac`: the DA converter as a process. Follows the latest `mpc/plan` at `dac.rate_hz`
//! on absolute deadlines, reads `plant/state` for staleness and the safe-stop estimate, publishes
//! `plant/actuator`. Stats counters: [0] normal, [1] plan-tail, [2] safe-stop ticks, [3] plans
//! adopted, [4..7] intervals for which order m = 0, 1, 2 was chosen. Prints the loop's lateness
//! distribution at exit.

use stack_dac::converter::{Dac, Plan};
use stack_ipc::{ActuatorCommand, Header, MpcPlan, PlantState, clock, signals};
use stack_model::wheelchair::{INPUT_DIM, STATE_DIM};
use stack_shell::{StatsReporter, fail, join};

mod arm_loop;

const BIN: &str = "stack-dac";

fn main() {
    let j = join(BIN);
    if let stack_config::AnyConfig::FlexibleArm(arm) = &j.scenario {
        arm_loop::run(&j, arm);
        return;
    }
    let cfg = j.wheelchair(BIN);
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<MpcPlan>()?,
            j.node.subscriber::<PlantState>()?,
            j.node.publisher::<ActuatorCommand>()?,
        ))
    })();
    let (plans, states, mut out) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(&j);
    let mut dac = Dac::from_config(cfg);
    let period_ns = (1e9 / cfg.dac.rate_hz) as u64;
    let dt = period_ns as f64 * 1e-9;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    let mut state: Option<([f64; 2], u64)> = None;
    while !signals::stop_requested() {
        let (deadline, now) = ticker.wait();
        match plans.latest() {
            Ok(Some(p)) => match p.check(INPUT_DIM).map(|_| Plan::from_sample(&p)) {
                Ok(Some(plan)) => {
                    dac.offer_plan(plan);
                }
                Ok(None) => stats.reject(BIN, &"plan with unusable dimensions"),
                Err(e) => stats.reject(BIN, &e),
            },
            Ok(None) => {}
            Err(e) => eprintln!("{BIN}: {e}"),
        }
        match states.latest() {
            Ok(Some(s)) => match s.check(STATE_DIM) {
                Ok(()) => state = Some(([s.x[0], s.x[1]], now)),
                Err(e) => stats.reject(BIN, &e),
            },
            Ok(None) => {}
            Err(e) => eprintln!("{BIN}: {e}"),
        }
        let o = dac.tick(deadline, state, dt);
        let mut cmd = ActuatorCommand {
            header: Header {
                seq: 0,
                stamp_ns: deadline,
            },
            plan_seq: o.plan_seq,
            dim: INPUT_DIM as u32,
            mode: o.mode as u8,
            order: o.order,
            ..ActuatorCommand::default()
        };
        cmd.u[..2].copy_from_slice(&o.u);
        if let Err(e) = out.publish(cmd) {
            eprintln!("{BIN}: {e}");
        }
        let st = &mut stats.stats;
        st.counters[..3].copy_from_slice(&dac.mode_ticks);
        st.counters[3] = dac.plans_adopted;
        st.counters[4..7].copy_from_slice(&dac.order_counts);
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
    // The 1 kHz loop's lateness as the process measured it (the recent window of ticks).
    eprintln!(
        "stack-dac: {}; intervals m=0/1/2: {}/{}/{}",
        ticker.lateness_summary(),
        dac.order_counts[0],
        dac.order_counts[1],
        dac.order_counts[2]
    );
}
