//! The flexible arm's controller core (seed 001): the set-point schedule of the experiment
//! (§5.3) and the synthesised fixed linear controller, one sample per period, as the solver.

use crate::control::{Done, Job, Latest, NoPlan, Planning, Solve, SolverFactory, finish_solve};
use crate::{MpcError, Solution};
use stack_config::{ArmConfig, ArmControllerSection, ArmScenarioSection};
use stack_ipc::{ArmState, BmiCommand, MpcCounters, MpcPlan, PlantState, SampleError, SolveStatus};
use stack_synth::controller::{ControllerFile, FixedError, LoadError, Stepper};

/// The motor-angle set-point over time: r0 (the operating point) until `scenario.setpoint_at_s`,
/// then r0 + `scenario.setpoint_rad`. One rule for the graph and the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointSchedule {
    r0: [f64; 2],
    step: [f64; 2],
    at_s: f64,
}

impl SetpointSchedule {
    /// The schedule of `[scenario]` around the controller file's operating point `r0`.
    pub fn new(scenario: &ArmScenarioSection, r0: [f64; 2]) -> Self {
        Self {
            r0,
            step: scenario.setpoint_rad,
            at_s: scenario.setpoint_at_s,
        }
    }

    /// The set-point at scenario time `t`, s.
    pub fn at(&self, t: f64) -> [f64; 2] {
        if t >= self.at_s {
            [self.r0[0] + self.step[0], self.r0[1] + self.step[1]]
        } else {
            self.r0
        }
    }
}

/// Why the arm's controller file does not fit the graph; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ControllersError {
    /// The file `synth.controller_file` cannot be loaded.
    #[error("synth.controller_file {0}")]
    Load(#[source] LoadError),
    /// The file's sampling period is not the controller's.
    #[error("{file}: ts = {ts} s does not match controller.rate_hz = {rate_hz}")]
    Period {
        /// The file.
        file: String,
        /// The file's period, s.
        ts: f64,
        /// `controller.rate_hz`.
        rate_hz: f64,
    },
    /// The operating point is not the arm's (4 measurements, 2 set-points, 2 inputs).
    #[error("{file}: expected 4 measurements, 2 set-points, 2 inputs")]
    Dimensions {
        /// The file.
        file: String,
    },
    /// The file has no controller `controller.name`.
    #[error("{file}: {source}")]
    Controller {
        /// The file.
        file: String,
        /// The lookup's error (it lists the names the file has).
        #[source]
        source: FixedError,
    },
}

/// Loads the controller file of `cfg` and checks it fits the graph (period, dimensions, the
/// chosen controller); errors name the file.
pub fn load_controllers(cfg: &ArmConfig) -> Result<ControllerFile, ControllersError> {
    let path = &cfg.synth.controller_file;
    let file = ControllerFile::load(std::path::Path::new(path)).map_err(ControllersError::Load)?;
    if (file.ts * cfg.controller.rate_hz - 1.0).abs() > 1e-9 {
        return Err(ControllersError::Period {
            file: path.clone(),
            ts: file.ts,
            rate_hz: cfg.controller.rate_hz,
        });
    }
    if file.z0.len() != 4 || file.r0.len() != 2 || file.u0.len() != 2 {
        return Err(ControllersError::Dimensions { file: path.clone() });
    }
    file.controller(&cfg.controller.name)
        .map_err(|source| ControllersError::Controller {
            file: path.clone(),
            source,
        })?;
    Ok(file)
}

/// The fixed linear controller as a solver: one sample u(k) from z(k) and r(k).
pub struct FixedController {
    stepper: Stepper,
    u: [f64; 2],
}

impl FixedController {
    /// Controller `name` of `file`, at rest (u = u0).
    pub fn new(file: &ControllerFile, name: &str) -> Result<Self, MpcError> {
        let c = file
            .controller(name)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        let stepper = Stepper::new(file, c).map_err(|e| MpcError::Setup(e.to_string()))?;
        Ok(Self {
            stepper,
            u: [file.u0[0], file.u0[1]],
        })
    }

    /// Number of controller states.
    pub fn order(&self) -> usize {
        self.stepper.order()
    }
}

impl Solve for FixedController {
    fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        let r = refs
            .first()
            .ok_or_else(|| MpcError::Dimension("no set-point".into()))?;
        self.stepper
            .step(x0, r, &mut self.u)
            .map_err(|e| MpcError::Dimension(e.to_string()))?;
        Ok(Solution {
            u: vec![self.u.to_vec()],
            x: vec![],
            cost: f64::NAN,
            gamma: f64::NAN,
            status: SolveStatus::Solved,
            iterations: 0,
            solve_time_s: 0.0,
        })
    }
}

/// The arm's planning core.
pub struct ArmPlanning {
    file: ControllerFile,
    name: String,
    schedule: SetpointSchedule,
    epoch_ns: u64,
    z: Latest<[f64; 4]>,
    period_ns: u64,
    counters: MpcCounters,
}

impl ArmPlanning {
    /// The core of `[controller]` with its controller file, on the set-point schedule of
    /// `[scenario]`; scenario time 0 is `epoch_ns`.
    pub fn new(
        controller: &ArmControllerSection,
        scenario: &ArmScenarioSection,
        file: ControllerFile,
        epoch_ns: u64,
    ) -> Self {
        let r0 = [file.r0[0], file.r0[1]];
        Self {
            name: controller.name.clone(),
            schedule: SetpointSchedule::new(scenario, r0),
            file,
            epoch_ns,
            z: Latest::new((controller.state_stale_ms * 1e6) as u64),
            period_ns: stack_ipc::clock::period_ns(controller.rate_hz),
            counters: MpcCounters::default(),
        }
    }

    /// The set-point schedule.
    pub fn schedule(&self) -> SetpointSchedule {
        self.schedule
    }
}

impl Planning for ArmPlanning {
    type State = ArmState;
    const USES_BMI: bool = false;

    fn parse_state(s: &PlantState) -> Result<ArmState, SampleError> {
        ArmState::from_sample(s)
    }

    fn observe(&mut self, state: ArmState, stamp_ns: u64) {
        self.z.set(state.z(), stamp_ns);
    }

    fn command(&mut self, _cmd: &BmiCommand, _at_ns: u64) {}

    fn job(&mut self, tick_ns: u64, now_ns: u64) -> Option<Job> {
        let Some(z) = self.z.fresh(now_ns) else {
            self.counters.stale_state_ticks += 1;
            return None;
        };
        let t = (tick_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9;
        Some(Job {
            x0: z.to_vec(),
            refs: vec![self.schedule.at(t).to_vec()],
            start_ns: tick_ns,
        })
    }

    fn finish(&mut self, done: Done) -> Result<MpcPlan, NoPlan> {
        // The fixed controller's step is sub-microsecond: its deadline is the period.
        finish_solve(done, self.period_ns, self.period_ns, &mut self.counters)
    }

    fn describe(&self) -> String {
        let states = self.file.controller(&self.name).map_or(0, |c| c.a.len());
        format!(
            "flexible arm: controller {} ({states} states) at {:.0} Hz",
            self.name,
            1e9 / self.period_ns as f64
        )
    }

    fn counters(&self) -> MpcCounters {
        self.counters
    }

    fn solver_factory(&self) -> SolverFactory {
        let (file, name) = (self.file.clone(), self.name.clone());
        Box::new(move || FixedController::new(&file, &name).map(|c| Box::new(c) as Box<dyn Solve>))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setpoint_steps_at_its_time() {
        let cfg = stack_config::parse_any(
            include_str!("../../../config/flexible_arm.toml"),
            "flexible_arm.toml",
        )
        .unwrap();
        let stack_config::AnyConfig::FlexibleArm(mut cfg) = cfg else {
            panic!("an arm config")
        };
        cfg.scenario.setpoint_at_s = 0.5;
        let s = SetpointSchedule::new(&cfg.scenario, [1.0, 2.0]);
        assert_eq!(s.at(0.49), [1.0, 2.0]);
        assert_eq!(s.at(0.5), [1.1, 1.85]);
    }
}
