//! The wheelchair's converter behind the guard: every command of the adaptive converter passes
//! `stack_guard::Guard` before it goes out, so the guard is the last link before the actuators.
//! The guard sees the range scan and the chair's (v, ω) only: the converter's plan is its input,
//! never its judge.

use crate::converter::{Dac, PlanContract};
use crate::output::Converter;
use stack_config::{DacSection, GuardSection};
use stack_guard::Guard;
use stack_ipc::{
    ActuatorCommand, DacCounters, DacMode, GuardEvent, MpcPlan, PlantState, RangeScan, SampleError,
};
use stack_model::wheelchair::WheelchairParams;

/// The adaptive converter and its guard.
#[derive(Debug, Clone)]
pub struct Guarded {
    /// The converter.
    pub dac: Dac,
    /// The guard.
    pub guard: Guard,
    state: Option<([f64; 2], u64)>,
    state_stale_ns: u64,
    event: Option<GuardEvent>,
}

impl Guarded {
    /// The converter of `[dac]` and the guard of `[guard]` for a chair of `chair_radius_m` (the
    /// guard brakes on the controller's nominal `model`, within the plans' input bound).
    pub fn new(
        dac: &DacSection,
        guard: GuardSection,
        model: &WheelchairParams,
        chair_radius_m: f64,
        plans: &PlanContract,
    ) -> Self {
        Self {
            dac: Dac::new(dac, model, plans),
            guard: Guard::new(guard, model.coefficients(), chair_radius_m, plans.u_max_nm),
            state: None,
            state_stale_ns: (dac.state_stale_ms * 1e6) as u64,
            event: None,
        }
    }
}

impl Converter for Guarded {
    type State = [f64; 2];
    const READS_STATE: bool = true;
    const READS_SCAN: bool = true;

    fn parse_state(s: &PlantState) -> Result<[f64; 2], SampleError> {
        Dac::parse_state(s)
    }

    fn offer(&mut self, plan: &MpcPlan) -> Result<(), SampleError> {
        self.dac.offer(plan)
    }

    fn observe(&mut self, state: [f64; 2], at_ns: u64) {
        self.state = Some((state, at_ns));
        self.dac.observe(state, at_ns);
    }

    fn observe_scan(&mut self, scan: &RangeScan) {
        self.guard.observe(scan);
    }

    fn output(&mut self, deadline_ns: u64, dt: f64) -> Option<ActuatorCommand> {
        let mut cmd = self.dac.output(deadline_ns, dt)?;
        // The measured motion when fresh, else the converter's own estimate.
        let [v, omega] = self
            .state
            .filter(|(_, at)| deadline_ns.saturating_sub(*at) <= self.state_stale_ns)
            .map(|(x, _)| x)
            .unwrap_or_else(|| self.dac.estimate());
        let wanted = [cmd.u[0], cmd.u[1]];
        let verdict = self.guard.check(deadline_ns, v, omega, wanted);
        if verdict.intervened {
            cmd.u[..2].copy_from_slice(&verdict.u);
            cmd.mode = DacMode::Guard as u8;
            cmd.order = 0;
            self.dac.overridden(&wanted, &verdict.u, dt);
        }
        if let Some(e) = verdict.event {
            self.event = Some(e);
        }
        Some(cmd)
    }

    fn take_event(&mut self) -> Option<GuardEvent> {
        self.event.take()
    }

    fn counters(&self) -> DacCounters {
        DacCounters {
            guard_ticks: self.guard.ticks,
            guard_stops: self.guard.stops,
            ..self.dac.counters()
        }
    }
}
