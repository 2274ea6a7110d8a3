//! A closed-loop sequence of MPC steps on the simulated chair, the workload the warm starts are
//! for: the wheelchair config's manoeuvre (cruise, then a left evasion commanded at 2.5 s) with
//! the controller of the config, its first input held over each period (zero-order hold) on
//! the chair of eq. (1)-(2) at the given true (l, c). The warm-start tests and the benchmarks
//! replay its steps, so a solver is timed on the states and references the loop gives it.

use crate::planner::{BmiInput, Planner, PlannerSpec};
use crate::{MpcError, Solution};
use stack_config::WheelchairConfig;
use stack_model::wheelchair;

/// One MPC step of the sequence: the measured state and the references.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// x0 = (v, omega).
    pub x0: Vec<f64>,
    /// r_1 .. r_N.
    pub refs: Vec<Vec<f64>>,
}

/// `steps` MPC steps of the closed loop of `cfg` with the plant at the true (l, c) = `truth`,
/// each solved by `cfg`'s controller (its solution drives the chair), with the BMI commanding a
/// left evasion at 2.5 s. Returns the steps and their solutions.
pub fn closed_loop(
    cfg: &WheelchairConfig,
    truth: (f64, f64),
    steps: usize,
) -> Result<Vec<(Step, Solution)>, MpcError> {
    let mut planner = Planner::new(&PlannerSpec::of(cfg))?;
    let coeffs = cfg.model.with_perturbation(truth.0, truth.1).coefficients();
    let period = cfg.mpc_period_s();
    let p = cfg.plant.initial_pose;
    let mut state: wheelchair::State = [0.0, 0.0, p[0], p[1], p[2]];
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * period;
        let evade = (t - 2.5).abs() < 0.5 * period;
        let bmi = Some(BmiInput {
            class: if evade { 1 } else { 0 },
            value: 0.5,
            no_signal: false,
            age_s: 0.0,
            fresh: evade,
            stamp_ns: k as u64,
        });
        let (r, sol) = planner.step(&state, bmi);
        let sol = sol?;
        let u = [sol.u[0][0], sol.u[0][1]];
        // 10 RK4 sub-steps per period.
        for _ in 0..10 {
            state = wheelchair::rk4_step(&coeffs, &state, &u, period / 10.0);
        }
        out.push((
            Step {
                x0: r.x0,
                refs: r.refs,
            },
            sol,
        ));
    }
    Ok(out)
}
