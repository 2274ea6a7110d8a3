//! The contract between the mpc process's one loop and a robot's controller core.
//!
//! Each period the loop hands the newest plant state and BMI commands to the core
//! ([`Planning::observe`], [`Planning::command`]), asks it for this period's [`Job`] (the
//! measured state and the references, cheap, on the loop thread), solves the job on a worker
//! thread with the core's [`Solve`] (the optimisation, possibly slow) and gives the finished
//! solve back ([`Planning::finish`]), which turns it into the plan sample ([`plan_sample`]) or
//! says why there is none. The scenario runner drives the same cores on a simulated clock.

use crate::{MpcError, Solution};
use stack_ipc::{
    BmiCommand, Header, Manoeuvre, MpcCounters, MpcPlan, PlantState, Retained, SampleError,
};

/// One period's work for the solver.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Measured state (wheelchair: (v, omega); arm: z = [q_m; q̈]).
    pub x0: Vec<f64>,
    /// References over the horizon (arm: the set-point, once).
    pub refs: Vec<Vec<f64>>,
    /// The tick the plan starts at, CLOCK_MONOTONIC ns.
    pub start_ns: u64,
}

/// A finished solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Done {
    /// The job it solved.
    pub job: Job,
    /// The solution, or why there is none.
    pub result: Result<Solution, MpcError>,
    /// Wall time of the solve, ns (the scenario runner passes 0: its clock is simulated).
    pub elapsed_ns: u64,
}

/// Why a finished solve publishes no plan (the DAC keeps following the previous plan's tail).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoPlan {
    /// The solver failed.
    #[error("{0}")]
    Failed(MpcError),
    /// The solve took longer than the deadline.
    #[error("late: {elapsed_ns} ns > deadline {deadline_ns} ns")]
    Late {
        /// Solve time, ns.
        elapsed_ns: u64,
        /// Deadline, ns.
        deadline_ns: u64,
    },
}

/// The solver side of a controller: runs on the mpc process's worker thread, where it is built
/// (Clarabel's solvers never cross threads).
pub trait Solve {
    /// Solves one step.
    fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError>;
}

/// Builds a robot's solver on the worker thread.
pub type SolverFactory = Box<dyn FnOnce() -> Result<Box<dyn Solve>, MpcError> + Send>;

/// The loop side of a controller: what the mpc process runs each period, per robot.
pub trait Planning {
    /// The checked view of a plant state this controller reads.
    type State: Copy;
    /// Whether this robot listens to the BMI (the loop subscribes `bmi/command` only then).
    const USES_BMI: bool;
    /// The view of a plant state sample, or why it is unusable.
    fn parse_state(s: &PlantState) -> Result<Self::State, SampleError>;
    /// The newest plant state, stamped `stamp_ns`.
    fn observe(&mut self, state: Self::State, stamp_ns: u64);
    /// A checked BMI command, received at `at_ns` (robots without a BMI ignore it).
    fn command(&mut self, cmd: &BmiCommand, at_ns: u64);
    /// This period's job for the tick at `tick_ns` (woken at `now_ns`); None when the state is
    /// stale (counted), so nothing is solved and the DAC's own fallbacks act.
    fn job(&mut self, tick_ns: u64, now_ns: u64) -> Option<Job>;
    /// The plan of a finished solve, or why there is none (counted).
    fn finish(&mut self, done: Done) -> Result<MpcPlan, NoPlan>;
    /// The manoeuvre in progress, to publish each period (robots without one: None).
    fn manoeuvre(&self) -> Option<Manoeuvre> {
        None
    }
    /// Continues what an earlier run of this process was doing, from the launcher's retained
    /// sample; true if it did.
    fn restore(&mut self, _retained: &Retained) -> bool {
        false
    }
    /// One line for the start-up message: which controller, at what rate.
    fn describe(&self) -> String;
    /// The controller's counters (the loop adds what it counts itself).
    fn counters(&self) -> MpcCounters;
    /// The solver, to be built on the worker thread.
    fn solver_factory(&self) -> SolverFactory;
}

/// The plan sample of a solution (seed 000 §5.1: the whole predicted input sequence, the DAC's
/// virtual future samples): u(k|k) .. u(k+N-1|k), the predicted states when the solution has
/// them, and the references they track. The one place a plan is built, for the graph and the
/// scenario runner alike. `None` if the solution does not fit the sample.
pub fn plan_sample(
    sol: &Solution,
    refs: &[Vec<f64>],
    start_ns: u64,
    period_ns: u64,
    solve_time_ns: u64,
    stamp_ns: u64,
) -> Option<MpcPlan> {
    use stack_ipc::{MAX_HORIZON, MAX_INPUT, MAX_STATE};
    let n = sol.u.len();
    let nu = sol.u.first().map_or(0, Vec::len);
    let nx = sol.x.first().map_or(0, Vec::len);
    let fits = (1..=MAX_HORIZON).contains(&n)
        && (1..=MAX_INPUT).contains(&nu)
        && nx <= MAX_STATE
        && sol.u.iter().all(|u| u.len() == nu)
        && (nx == 0 || (sol.x.len() == n && sol.x.iter().all(|x| x.len() == nx)))
        && (nx == 0 || (refs.len() == n && refs.iter().all(|r| r.len() == nx)));
    if !fits {
        return None;
    }
    let mut p = MpcPlan {
        header: Header { seq: 0, stamp_ns },
        start_ns,
        period_ns,
        solve_time_ns,
        horizon: n as u32,
        nu: nu as u32,
        nx: nx as u32,
        iterations: sol.iterations,
        status: sol.status as u8,
        cost: sol.cost,
        gamma: sol.gamma,
        ..MpcPlan::default()
    };
    for (k, u) in sol.u.iter().enumerate() {
        p.u[nu * k..nu * (k + 1)].copy_from_slice(u);
    }
    for (k, (x, r)) in sol.x.iter().zip(refs).enumerate() {
        p.x[nx * k..nx * (k + 1)].copy_from_slice(x);
        p.reference[nx * k..nx * (k + 1)].copy_from_slice(r);
    }
    Some(p)
}

/// The newest value of an input and when it was stamped; stale after `stale_ns`.
#[derive(Debug, Clone, Copy)]
pub struct Latest<T: Copy> {
    value: Option<(T, u64)>,
    stale_ns: u64,
}

impl<T: Copy> Latest<T> {
    /// Nothing yet; values older than `stale_ns` are stale.
    pub fn new(stale_ns: u64) -> Self {
        Self {
            value: None,
            stale_ns,
        }
    }

    /// A new value stamped `stamp_ns`.
    pub fn set(&mut self, value: T, stamp_ns: u64) {
        self.value = Some((value, stamp_ns));
    }

    /// The value if it is fresh at `now_ns`.
    pub fn fresh(&self, now_ns: u64) -> Option<T> {
        self.value
            .filter(|(_, at)| now_ns.saturating_sub(*at) <= self.stale_ns)
            .map(|(v, _)| v)
    }
}

/// The outcome of a finished solve under `deadline_ns`: the plan (stamped when the solve ended,
/// counted in `counters.plans`), or why there is none (counted too).
pub fn finish_solve(
    done: Done,
    period_ns: u64,
    deadline_ns: u64,
    counters: &mut MpcCounters,
) -> Result<MpcPlan, NoPlan> {
    let stamp_ns = done.job.start_ns + done.elapsed_ns;
    counters.last_solve_ns = done.elapsed_ns;
    let sol = match done.result {
        Ok(s) => s,
        Err(e) => {
            counters.solves_failed += 1;
            return Err(NoPlan::Failed(e));
        }
    };
    if done.elapsed_ns > deadline_ns {
        counters.solves_late += 1;
        return Err(NoPlan::Late {
            elapsed_ns: done.elapsed_ns,
            deadline_ns,
        });
    }
    let plan = plan_sample(
        &sol,
        &done.job.refs,
        done.job.start_ns,
        period_ns,
        done.elapsed_ns,
        stamp_ns,
    )
    .ok_or_else(|| {
        counters.solves_failed += 1;
        NoPlan::Failed(MpcError::Dimension(
            "the solution does not fit a plan sample".into(),
        ))
    })?;
    counters.plans += 1;
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_ipc::SolveStatus;

    fn solution(n: usize, nx: usize) -> Solution {
        Solution {
            u: (0..n).map(|k| vec![k as f64, -(k as f64)]).collect(),
            x: (0..if nx > 0 { n } else { 0 })
                .map(|k| vec![0.1 * k as f64; nx])
                .collect(),
            cost: 1.5,
            gamma: 2.5,
            status: SolveStatus::Solved,
            iterations: 7,
            solve_time_s: 1e-3,
        }
    }

    #[test]
    fn plan_sample_carries_inputs_states_and_references() {
        let refs: Vec<Vec<f64>> = (0..3).map(|k| vec![1.0, k as f64]).collect();
        let p = plan_sample(&solution(3, 2), &refs, 100, 10, 5, 120).unwrap();
        assert!(p.check(2).is_ok());
        assert_eq!((p.horizon, p.nu, p.nx), (3, 2, 2));
        assert_eq!(p.input(2), Some(&[2.0, -2.0][..]));
        assert_eq!(p.reference(1), Some(&[1.0, 1.0][..]));
        assert_eq!((p.start_ns, p.period_ns, p.header.stamp_ns), (100, 10, 120));
        // Without predicted states (the arm's fixed controller) no references are written.
        let p = plan_sample(&solution(1, 0), &[vec![0.1, 0.2]], 0, 5, 0, 0).unwrap();
        assert_eq!((p.horizon, p.nx), (1, 0));
        // A solution that does not fit: refs of the wrong length, or too long a horizon.
        assert!(plan_sample(&solution(3, 2), &refs[..2], 0, 1, 0, 0).is_none());
        assert!(plan_sample(&solution(65, 0), &[], 0, 1, 0, 0).is_none());
    }

    #[test]
    fn late_and_failed_solves_publish_nothing_and_are_counted() {
        let job = Job {
            x0: vec![0.0, 0.0],
            refs: vec![vec![1.0, 0.0]; 2],
            start_ns: 0,
        };
        let mut c = MpcCounters::default();
        let ok = Done {
            job: job.clone(),
            result: Ok(solution(2, 2)),
            elapsed_ns: 50,
        };
        assert!(finish_solve(ok.clone(), 100, 100, &mut c).is_ok());
        let late = Done {
            elapsed_ns: 150,
            ..ok
        };
        assert!(matches!(
            finish_solve(late, 100, 100, &mut c),
            Err(NoPlan::Late { .. })
        ));
        let failed = Done {
            job,
            result: Err(MpcError::Solver("x".into())),
            elapsed_ns: 1,
        };
        assert!(matches!(
            finish_solve(failed, 100, 100, &mut c),
            Err(NoPlan::Failed(_))
        ));
        assert_eq!(
            (c.plans, c.solves_late, c.solves_failed, c.last_solve_ns),
            (1, 1, 1, 1)
        );
    }
}
