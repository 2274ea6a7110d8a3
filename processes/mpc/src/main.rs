//! `stack-mpc`: the controller as a process. Each period it hands the newest `plant/state` (and,
//! for the wheelchair, every `bmi/command`) to the robot's core, which builds the period's job on
//! the loop thread; the solve runs on a worker thread (crossbeam channel), so the process keeps
//! reading and stays responsive while a slow solve is in flight. A plan is published with its
//! stamp, solve time and status; a failed or late solve publishes nothing (the DAC keeps the
//! previous plan's tail) and is counted.

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, bounded};
use stack_config::AnyConfig;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{BmiCommand, Manoeuvre, MpcPlan, PlantState, Publisher, Subscriber, clock};
use stack_mpc::arm::{ArmPlanning, load_controllers};
use stack_mpc::control::{Done, Job, NoPlan, Planning, SolverFactory};
use stack_mpc::node::{MpcInputs, MpcNode};
use stack_mpc::planner::PlannerSpec;
use stack_mpc::wheelchair::WheelchairPlanning;
use stack_shell::{Joined, Loop, StatsReporter, for_each_valid, join, newest_valid};
use std::time::Duration;

const BIN: &str = "stack-mpc";

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => {
            let ages = (ms(c.mpc.state_stale_ms), ms(c.mpc.bmi_stale_ms));
            run(
                &j,
                WheelchairPlanning::new(&PlannerSpec::of(&c)),
                c.mpc.rate_hz,
                ages,
            )
        }
        AnyConfig::FlexibleArm(c) => {
            let file = load_controllers(c).unwrap_or_else(|e| j.fail(&e.to_string()));
            let ages = (ms(c.controller.state_stale_ms), 0);
            let core = ArmPlanning::new(&c.controller, &c.scenario, file, j.epoch_ns);
            run(&j, core, c.controller.rate_hz, ages)
        }
    }
}

/// Starts the solver thread; the solver is built there (it never crosses threads).
fn spawn_worker(factory: SolverFactory) -> Result<(Sender<Job>, Receiver<Done>), String> {
    let (job_tx, job_rx) = bounded::<Job>(1);
    let (done_tx, done_rx) = bounded::<Done>(1);
    let (ready_tx, ready_rx) = bounded::<Result<(), String>>(1);
    std::thread::Builder::new()
        .name("mpc-solver".into())
        .spawn(move || {
            let mut solver = match factory() {
                Ok(s) => {
                    let _ = ready_tx.send(Ok(()));
                    s
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            for job in job_rx {
                let t0 = clock::monotonic_ns();
                let result = solver.solve(&job.x0, &job.refs);
                let elapsed_ns = clock::monotonic_ns() - t0;
                let done = Done {
                    job,
                    result,
                    elapsed_ns,
                };
                if done_tx.send(done).is_err() {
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

fn ms(v: f64) -> u64 {
    (v * 1e6) as u64
}

/// Runs the controller; plant states older than `max_ages.0` and BMI commands older than
/// `max_ages.1` (or from the future) are refused and counted.
fn run<P: Planning>(j: &Joined, mut core: P, rate_hz: f64, max_ages: (u64, u64)) {
    restore_retained(j, &mut core);
    let states = j.subscriber::<PlantState>();
    let bmis = P::USES_BMI.then(|| j.subscriber::<BmiCommand>());
    let mut plans = j.publisher::<MpcPlan>();
    let mut manoeuvres = core.manoeuvre().map(|_| j.publisher::<Manoeuvre>());
    let (jobs, done) = spawn_worker(core.solver_factory()).unwrap_or_else(|e| j.fail(&e));
    eprintln!("{BIN}: {}", core.describe());
    let mut lp = Loop::new(j, rate_hz);
    let period_s = lp.period_ns() as f64 * 1e-9;
    let mut node = MpcNode::new(core);
    let mut in_flight = false;
    let mut overruns = 0u64;
    let report = lp.run(|tick, stats| {
        let now = tick.now_ns;
        let inputs = read_inputs::<P>(&states, bmis.as_ref(), stats, now, max_ages, in_flight);
        let node_tick = Tick {
            now_ns: now,
            deadline_ns: tick.deadline_ns,
            period_s,
        };
        let out = node.step(inputs, node_tick);
        if in_flight {
            // The previous solve overran a whole period; the DAC is on the plan tail.
            overruns += 1;
            stats.miss();
        }
        if out.evasion_started {
            eprintln!(
                "{BIN}: evasion started at t = {:.2} s",
                j.scenario_time(tick.now_ns)
            );
        }
        if let Some(job) = out.job {
            if jobs.send(job).is_err() {
                j.fail("solver thread died");
            }
            in_flight = true;
        }
        if let (Some(p), Some(m)) = (manoeuvres.as_mut(), out.manoeuvre) {
            let _ = p.publish(m);
        }
        // Wait for the solve, but never past the next tick.
        let waiting = Waiting {
            done: &done,
            plans: &mut plans,
            next_ns: tick.next_ns,
        };
        await_solve(j, &mut node, waiting, stats, &mut in_flight);
        let mut c = node.core.counters();
        c.overrun_ticks = overruns;
        c
    });
    let c = node.core.counters();
    eprintln!(
        "{BIN}: {} plans, {} failed, {} late, {} periods without a fresh state, {overruns} overruns; {report}",
        c.plans, c.solves_failed, c.solves_late, c.stale_state_ticks
    );
}

/// Continues the manoeuvre the launcher retained from a predecessor, if any (a restarted mpc).
fn restore_retained<P: Planning>(j: &Joined, core: &mut P) {
    if let Some(r) = j.retained(200)
        && core.restore(&r)
    {
        let m = r.manoeuvre;
        eprintln!(
            "{BIN}: continues the retained manoeuvre (evasion {}, {} started so far)",
            if m.active == 1 { "in progress" } else { "none" },
            m.evasions_started
        );
    }
}

/// The period's inputs at `now`: the newest valid plant state and every valid BMI command (if
/// the robot uses them), too old ones (see [`run`]) refused and counted in `stats`.
fn read_inputs<P: Planning>(
    states: &Subscriber<PlantState>,
    bmis: Option<&Subscriber<BmiCommand>>,
    stats: &mut StatsReporter,
    now: u64,
    max_ages: (u64, u64),
    in_flight: bool,
) -> MpcInputs<P::State> {
    let mut inputs = MpcInputs {
        state: newest_valid(states, stats, |s| {
            s.header.check_stamp("PlantState", now, max_ages.0)?;
            P::parse_state(s).map(|v| (v, s.header.stamp_ns))
        }),
        commands: Vec::new(),
        busy: in_flight,
    };
    if let Some(b) = bmis {
        for_each_valid(
            b,
            stats,
            |c| {
                c.check()?;
                c.header
                    .check_stamp("BmiCommand", now, max_ages.1)
                    .map(|_| *c)
            },
            |c| inputs.commands.push(c),
        );
    }
    inputs
}

/// Where [`await_solve`] waits for the solve, where it publishes the plan and until when.
struct Waiting<'a> {
    done: &'a Receiver<Done>,
    plans: &'a mut Publisher<MpcPlan>,
    /// The next tick, ns: the wait never goes past it.
    next_ns: u64,
}

/// While a solve is in flight, waits for it (in slices of at most 5 ms, until the next tick or
/// a stop request) and publishes its plan, stamped now; a failed or late solve publishes
/// nothing and is counted as a miss.
fn await_solve<P: Planning>(
    j: &Joined,
    node: &mut MpcNode<P>,
    waiting: Waiting,
    stats: &mut StatsReporter,
    in_flight: &mut bool,
) {
    let Waiting {
        done,
        plans,
        next_ns,
    } = waiting;
    while *in_flight && !stack_ipc::signals::stop_requested() {
        let left = next_ns.saturating_sub(clock::monotonic_ns());
        match done.recv_timeout(Duration::from_nanos(left.min(5_000_000))) {
            Ok(d) => {
                *in_flight = false;
                let start = d.job.start_ns;
                match node.finish(d) {
                    Ok(mut plan) => {
                        plan.header.stamp_ns = clock::monotonic_ns();
                        if let Err(e) = plans.publish(plan) {
                            eprintln!("{BIN}: {e}");
                        }
                    }
                    Err(NoPlan::Failed(e)) => {
                        stats.miss();
                        eprintln!(
                            "{BIN}: solve failed at t = {:.2} s: {e}",
                            j.scenario_time(start)
                        );
                    }
                    Err(NoPlan::Late { .. }) => stats.miss(),
                }
            }
            Err(RecvTimeoutError::Timeout) if left > 5_000_000 => continue,
            Err(RecvTimeoutError::Timeout) => break,
            Err(RecvTimeoutError::Disconnected) => j.fail("solver thread died"),
        }
    }
}
