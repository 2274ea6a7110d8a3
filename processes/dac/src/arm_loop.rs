//! The flexible-arm DAC loop (seed 001): holds the controller's u(k) (order m = 0, the zero-order
//! hold the design assumes) at `dac.rate_hz`. A plan older than `dac.plan_stale_ms` is not
//! followed: the DAC stops commanding and the plant's watchdog engages the brakes. Stats counters:
//! [0] normal ticks, [2] ticks without a fresh plan, [3] plans adopted.

use stack_config::ArmGraphConfig;
use stack_ipc::{ActuatorCommand, DacMode, Header, MpcPlan, clock, signals};
use stack_shell::{Joined, StatsReporter, fail};

const BIN: &str = "stack-dac";

/// Runs until asked to stop.
pub fn run(j: &Joined, cfg: &ArmGraphConfig) {
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<MpcPlan>()?,
            j.node.publisher::<ActuatorCommand>()?,
        ))
    })();
    let (plans, mut out) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(j);
    let period_ns = (1e9 / cfg.dac.rate_hz) as u64;
    let stale_ns = (cfg.dac.plan_stale_ms * 1e6) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    let mut held: Option<([f64; 2], u64, u64)> = None; // (u, plan start, plan seq)
    let (mut normal, mut stale, mut adopted) = (0u64, 0u64, 0u64);
    while !signals::stop_requested() {
        let (deadline, now) = ticker.wait();
        match plans.latest() {
            Ok(Some(p)) => match p.check(2) {
                Ok(()) => {
                    if held.is_none_or(|(_, _, seq)| seq != p.header.seq) {
                        adopted += 1;
                    }
                    held = Some(([p.u[0], p.u[1]], p.start_ns, p.header.seq));
                }
                Err(e) => stats.reject(BIN, &e),
            },
            Ok(None) => {}
            Err(e) => eprintln!("{BIN}: {e}"),
        }
        match held.filter(|(_, start, _)| deadline.saturating_sub(*start) <= stale_ns) {
            Some((u, _, seq)) => {
                normal += 1;
                let mut cmd = ActuatorCommand {
                    header: Header {
                        seq: 0,
                        stamp_ns: deadline,
                    },
                    plan_seq: seq,
                    dim: 2,
                    mode: DacMode::Normal as u8,
                    order: 0,
                    ..ActuatorCommand::default()
                };
                cmd.u[..2].copy_from_slice(&u);
                if let Err(e) = out.publish(cmd) {
                    eprintln!("{BIN}: {e}");
                }
            }
            None => stale += 1,
        }
        let st = &mut stats.stats;
        st.counters[0] = normal;
        st.counters[2] = stale;
        st.counters[3] = adopted;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
    eprintln!(
        "{BIN}: flexible arm: {}; {normal} held, {stale} without a fresh plan, {adopted} plans",
        ticker.lateness_summary()
    );
}
