//! The wheelchair's controller core (seed 000): the BMI latch, the reference stage (path,
//! half-oval evasion, stop when the BMI is unusable) and the chosen MPC as the solver.

use crate::control::{Done, Job, Latest, NoPlan, Planning, Solve, SolverFactory, finish_solve};
use crate::latch::BmiLatch;
use crate::planner::{ControllerImpl, PlannerSpec, ReferenceStage};
use crate::reference::Evasion;
use crate::{MpcError, Solution};
use stack_ipc::{
    BmiCommand, Header, Manoeuvre, MpcCounters, MpcPlan, PlantState, Retained, SampleError,
    WheelchairState,
};

/// The wheelchair's planning core.
pub struct WheelchairPlanning {
    spec: PlannerSpec,
    /// The reference side (path, evasion, stop logic).
    pub references: ReferenceStage,
    latch: BmiLatch,
    state: Latest<WheelchairState>,
    period_ns: u64,
    deadline_ns: u64,
    counters: MpcCounters,
}

impl WheelchairPlanning {
    /// The core of `spec`.
    pub fn new(spec: &PlannerSpec) -> Self {
        Self {
            spec: spec.clone(),
            references: ReferenceStage::new(&spec.mpc, spec.reference, spec.start),
            latch: BmiLatch::new(),
            state: Latest::new((spec.mpc.state_stale_ms * 1e6) as u64),
            period_ns: stack_ipc::clock::period_ns(spec.mpc.rate_hz),
            deadline_ns: (spec.mpc.deadline_s() * 1e9) as u64,
            counters: MpcCounters::default(),
        }
    }

    /// The plan period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

impl Solve for ControllerImpl {
    fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        ControllerImpl::solve(self, x0, refs)
    }
}

impl Planning for WheelchairPlanning {
    type State = WheelchairState;
    const USES_BMI: bool = true;

    fn parse_state(s: &PlantState) -> Result<WheelchairState, SampleError> {
        WheelchairState::from_sample(s)
    }

    fn observe(&mut self, state: WheelchairState, stamp_ns: u64) {
        self.state.set(state, stamp_ns);
    }

    fn command(&mut self, cmd: &BmiCommand, at_ns: u64) {
        self.latch.offer(
            cmd.class,
            cmd.value,
            cmd.no_signal(),
            at_ns,
            cmd.header.stamp_ns,
        );
    }

    fn job(&mut self, tick_ns: u64, now_ns: u64) -> Option<Job> {
        let Some(s) = self.state.fresh(now_ns) else {
            self.counters.stale_state_ticks += 1;
            return None;
        };
        let input = self.latch.take(now_ns);
        let r = self.references.step(&s.to_array(), input);
        self.counters.evasions_started += r.evasion_started as u64;
        self.counters.stop_plans = self.references.stop_steps;
        Some(Job {
            x0: r.x0,
            refs: r.refs,
            start_ns: tick_ns,
        })
    }

    fn finish(&mut self, done: Done) -> Result<MpcPlan, NoPlan> {
        finish_solve(done, self.period_ns, self.deadline_ns, &mut self.counters)
    }

    fn manoeuvre(&self) -> Option<Manoeuvre> {
        let g = &self.references.generator;
        let e = g.evasion;
        Some(Manoeuvre {
            header: Header::default(),
            active: e.is_some() as u8,
            side: e.map_or(0, |e| e.side as i8),
            evasions_started: g.evasions_started,
            s_start_m: e.map_or(0.0, |e| e.s_start),
            half_length_m: e.map_or(0.0, |e| e.half_length),
            radius_m: e.map_or(0.0, |e| e.radius),
            prior_start_m: e.map_or(0.0, |e| e.prior_start),
            prior_radius_m: e.map_or(0.0, |e| e.prior_radius),
            bmi_stamp_ns: self.references.evasion_bmi_stamp_ns,
            ..Manoeuvre::default()
        })
    }

    fn restore(&mut self, r: &Retained) -> bool {
        let m = r.manoeuvre;
        if r.has_manoeuvre != 1 || m.check().is_err() {
            return false;
        }
        let g = &mut self.references.generator;
        g.evasion = (m.active == 1).then_some(Evasion {
            prior_start: m.prior_start_m,
            prior_radius: m.prior_radius_m,
            ..Evasion::new(m.s_start_m, m.half_length_m, m.radius_m, m.side as f64)
        });
        g.evasions_started = m.evasions_started;
        self.references.evasion_bmi_stamp_ns = m.bmi_stamp_ns;
        self.latch.acted_up_to(m.bmi_stamp_ns);
        self.counters.restored = 1;
        true
    }

    fn describe(&self) -> String {
        format!(
            "wheelchair: {:?} MPC, horizon {} at {} Hz",
            self.spec.mpc.controller, self.spec.mpc.horizon, self.spec.mpc.rate_hz
        )
    }

    fn counters(&self) -> MpcCounters {
        self.counters
    }

    fn solver_factory(&self) -> SolverFactory {
        let (mpc, model) = (self.spec.mpc.clone(), self.spec.model);
        Box::new(move || ControllerImpl::new(&mpc, &model).map(|c| Box::new(c) as Box<dyn Solve>))
    }
}
