//! `stack-mpc`: the MPC as a process. At `mpc.rate_hz` it reads the latest `plant/state` and
//! `bmi/command`, builds the references on the main thread and hands the solve to a worker thread
//! over a crossbeam channel, so the process keeps reading and stays responsive while a solve is in
//! flight. A plan is published with its stamp, solve time and status; a failed or late solve
//! publishes nothing (the DAC keeps the previous plan's tail) and is counted.
//!
//! Stats counters: [0] plans published, [1] solves failed, [2] solves late, [3] evasions started,
//! [4] ticks skipped for a stale state, [5] stop plans (no usable BMI signal), [6] ticks skipped
//! because a solve was still in flight, [7] last solve time in ns.

use crossbeam_channel::{Receiver, Sender, bounded};
use stack_ipc::{BmiCommand, Header, MpcPlan, PlantState, clock, signals};
use stack_mpc::planner::{BmiInput, ControllerImpl, ReferenceStage};
use stack_mpc::{MpcError, Solution};
use stack_model::wheelchair::STATE_DIM;
use stack_shell::{StatsReporter, fail, join};
use std::time::Duration;

mod arm_loop;

const BIN: &str = "stack-mpc";

struct Job {
    x0: Vec<f64>,
    /// Kept for the plan sample (the DAC's order selection evaluates J against it).
    refs: Vec<Vec<f64>>,
    start_ns: u64,
}

struct Done {
    start_ns: u64,
    refs: Vec<Vec<f64>>,
    result: Result<Solution, MpcError>,
    elapsed_ns: u64,
}

fn spawn_worker(cfg: stack_config::GraphConfig) -> Result<(Sender<Job>, Receiver<Done>), String> {
    let (job_tx, job_rx) = bounded::<Job>(1);
    let (done_tx, done_rx) = bounded::<Done>(1);
    let (ready_tx, ready_rx) = bounded::<Result<(), String>>(1);
    std::thread::Builder::new()
        .name("mpc-solver".into())
        .spawn(move || {
            // The solver is built on its own thread: it never crosses threads.
            let mut controller = match ControllerImpl::from_config(&cfg) {
                Ok(c) => {
                    let _ = ready_tx.send(Ok(()));
                    c
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            for job in job_rx {
                let t0 = clock::monotonic_ns();
                let result = controller.solve(&job.x0, &job.refs);
                let elapsed_ns = clock::monotonic_ns() - t0;
                if done_tx
                    .send(Done {
                        start_ns: job.start_ns,
                        refs: job.refs,
                        result,
                        elapsed_ns,
                    })
                    .is_err()
                {
                    return;
                }
            }
        })
        .map_err(|e| format!("cannot start the solver thread: {e}"))?;
    ready_rx
        .recv()
        .map_err(|_| "solver thread died during setup".to_string())??;
    Ok((job_tx, done_rx))
}

fn main() {
    let j = join(BIN);
    if let stack_config::AnyConfig::FlexibleArm(arm) = &j.scenario {
        arm_loop::run(&j, arm);
        return;
    }
    let cfg = j.wheelchair(BIN).clone();
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<PlantState>()?,
            j.node.subscriber::<BmiCommand>()?,
            j.node.publisher::<MpcPlan>()?,
        ))
    })();
    let (states, bmis, mut plans) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let (jobs, done) = match spawn_worker(cfg.clone()) {
        Ok(w) => w,
        Err(e) => fail(BIN, &e),
    };
    let mut stats = StatsReporter::new(&j);
    let mut refs = ReferenceStage::from_config(&cfg);
    let period_ns = (1e9 / cfg.mpc.rate_hz) as u64;
    let deadline_ns = (cfg.mpc_deadline_s() * 1e9) as u64;
    let state_stale_ns = (cfg.mpc.state_stale_ms * 1e6) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    let mut state: Option<(PlantState, u64)> = None;
    let mut bmi: Option<(BmiCommand, u64)> = None;
    let mut bmi_fresh = false;
    let mut in_flight = false;

    while !signals::stop_requested() {
        let (tick_ns, now) = ticker.wait();
        match states.latest() {
            Ok(Some(s)) => match s.check(STATE_DIM) {
                Ok(()) => state = Some((s, now)),
                Err(e) => stats.reject(BIN, &e),
            },
            Ok(None) => {}
            Err(e) => eprintln!("{BIN}: {e}"),
        }
        loop {
            match bmis.receive() {
                Ok(Some(b)) => match b.check() {
                    Ok(()) => {
                        // Keep an evasion command even if a later "none" arrived in the same period.
                        let keep_evasion =
                            bmi_fresh && bmi.is_some_and(|(old, _)| old.class != 0) && b.class == 0;
                        if !keep_evasion {
                            bmi = Some((b, now));
                        }
                        bmi_fresh = true;
                    }
                    Err(e) => stats.reject(BIN, &e),
                },
                Ok(None) => break,
                Err(e) => {
                    eprintln!("{BIN}: {e}");
                    break;
                }
            }
        }
        let Some((s, _)) = state.filter(|(_, at)| now.saturating_sub(*at) <= state_stale_ns) else {
            stats.stats.counters[4] += 1;
            stats.maybe_publish(now);
            continue;
        };
        if in_flight {
            // The previous solve overran a whole period; the DAC is on the plan tail.
            stats.stats.counters[6] += 1;
            stats.stats.deadline_misses += 1;
        } else {
            let input = bmi.map(|(b, at)| BmiInput {
                class: b.class,
                value: b.value,
                no_signal: b.no_signal(),
                age_s: now.saturating_sub(at) as f64 * 1e-9,
                fresh: bmi_fresh,
            });
            bmi_fresh = false;
            let x: [f64; STATE_DIM] = std::array::from_fn(|i| s.x[i]);
            let r = refs.step(&x, input);
            stats.stats.counters[3] += r.evasion_started as u64;
            if r.evasion_started {
                eprintln!(
                    "{BIN}: evasion started at t = {:.2} s",
                    j.scenario_time(now)
                );
            }
            stats.stats.counters[5] = refs.stop_steps;
            if jobs
                .send(Job {
                    x0: r.x0,
                    refs: r.refs,
                    start_ns: tick_ns,
                })
                .is_err()
            {
                fail(BIN, "solver thread died");
            }
            in_flight = true;
        }
        // Wait for the solve, but never past the next tick.
        let wait_until = tick_ns + period_ns;
        while in_flight && !signals::stop_requested() {
            let left = wait_until.saturating_sub(clock::monotonic_ns());
            match done.recv_timeout(Duration::from_nanos(left.min(5_000_000))) {
                Ok(d) => {
                    in_flight = false;
                    publish(&j, &mut plans, &mut stats, d, period_ns, deadline_ns);
                }
                Err(crossbeam_channel::RecvTimeoutError::Timeout) if left > 5_000_000 => continue,
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => break,
                Err(crossbeam_channel::RecvTimeoutError::Disconnected) => {
                    fail(BIN, "solver thread died")
                }
            }
        }
        stats.stats.loops = ticker.ticks;
        stats.maybe_publish(clock::monotonic_ns());
    }
    stats.publish_final();
}

fn publish(
    j: &stack_shell::Joined,
    plans: &mut stack_ipc::Publisher<MpcPlan>,
    stats: &mut StatsReporter,
    d: Done,
    period_ns: u64,
    deadline_ns: u64,
) {
    let st = &mut stats.stats;
    st.counters[7] = d.elapsed_ns;
    let sol = match d.result {
        Ok(s) => s,
        Err(e) => {
            st.counters[1] += 1;
            st.deadline_misses += 1;
            eprintln!(
                "{BIN}: solve failed at t = {:.2} s: {e}",
                j.scenario_time(d.start_ns)
            );
            return;
        }
    };
    if d.elapsed_ns > deadline_ns {
        st.counters[2] += 1;
        st.deadline_misses += 1;
        return;
    }
    let mut p = MpcPlan {
        header: Header {
            seq: 0,
            stamp_ns: clock::monotonic_ns(),
        },
        start_ns: d.start_ns,
        period_ns,
        solve_time_ns: d.elapsed_ns,
        horizon: sol.u.len() as u32,
        nu: 2,
        nx: 2,
        iterations: sol.iterations,
        status: sol.status as u8,
        cost: sol.cost,
        gamma: sol.gamma,
        ..MpcPlan::default()
    };
    for (k, u) in sol.u.iter().enumerate() {
        p.u[2 * k..2 * k + 2].copy_from_slice(u);
    }
    for (k, x) in sol.x.iter().enumerate() {
        p.x[2 * k..2 * k + 2].copy_from_slice(x);
    }
    for (k, r) in d.refs.iter().enumerate() {
        p.reference[2 * k..2 * k + 2].copy_from_slice(r);
    }
    match plans.publish(p) {
        Ok(_) => st.counters[0] += 1,
        Err(e) => eprintln!("{BIN}: {e}"),
    }
}
