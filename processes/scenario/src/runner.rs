//! The wheelchair graph on a simulated clock: the nodes the processes run, stepped in the
//! order their topics give ([`stack_ipc::node::schedule`] over each node's `READS` / `WRITES`),
//! with latest-value buffers between them, as the graph's subscribers hold samples.

use crate::{BmiFeed, EvasionStart, NS, Phases, ScenarioReport, Stopwatch, TraceSample, quad};
use stack_classifier::node::{ClassifierNode, EegSourceNode};
use stack_config::WheelchairConfig;
use stack_dac::converter::PlanContract;
use stack_dac::guarded::Guarded;
use stack_dac::node::{DacInputs, DacNode};
use stack_ipc::WheelchairState;
use stack_ipc::clock::period_ns;
use stack_ipc::node::{Node, Tick, Wiring, schedule};
use stack_model::wheelchair::{OMEGA, V, Y};
use stack_mpc::MpcError;
use stack_mpc::control::{Done, Planning, Solve};
use stack_mpc::node::{MpcInputs, MpcNode};
use stack_mpc::planner::PlannerSpec;
use stack_mpc::wheelchair::WheelchairPlanning;
use stack_plant::node::{PlantInputs, PlantNode};
use stack_plant::sim::PlantSim;

/// A node of the runner's graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stage {
    /// The BMI feed: the EEG source's and the classifier's nodes (or the script).
    Bmi,
    /// The mpc's node with its solver.
    Mpc,
    /// The DAC's node behind the guard.
    Dac,
    /// The simulated plant's node.
    Plant,
}

/// The runner's nodes with their wiring.
fn runner_nodes() -> [(Stage, Wiring); 4] {
    [
        (
            Stage::Bmi,
            Wiring::of::<ClassifierNode>("classifier", false),
        ),
        (
            Stage::Mpc,
            Wiring::of::<MpcNode<WheelchairPlanning>>("mpc", false),
        ),
        (Stage::Dac, Wiring::of::<DacNode<Guarded>>("dac", false)),
        (
            Stage::Plant,
            Wiring::of::<PlantNode<PlantSim>>("plant", true),
        ),
    ]
}

/// The wheelchair graph's nodes as the wiring sees them, named after their processes: the
/// runner's four and the EEG source that feeds the classifier when the BMI reads EEG (the
/// runner holds it inside its BMI feed). The topics' reference page lists who reads and
/// writes what from it.
pub fn wheelchair_wiring() -> Vec<Wiring> {
    let mut w: Vec<Wiring> = runner_nodes().iter().map(|n| n.1).collect();
    w.insert(0, Wiring::of::<EegSourceNode>("eeg_source", false));
    w
}

/// The runner's nodes in the order the wiring gives.
pub(crate) fn stages() -> Vec<Stage> {
    let nodes = runner_nodes();
    let wiring: Vec<Wiring> = nodes.iter().map(|n| n.1).collect();
    // The wiring is the nodes' own constants: a cycle is a bug of this crate, not an input.
    let order = schedule(&wiring).expect("the wheelchair graph's wiring orders its nodes");
    order.into_iter().map(|i| nodes[i].0).collect()
}

/// The simulated-clock periods of the nodes, ns.
struct Periods {
    plant: u64,
    dac: u64,
    mpc: u64,
    bmi: u64,
}

/// The per-tick metrics' memory: the last torques applied and the last two speeds.
#[derive(Default)]
struct Metrics {
    prev_applied: Option<[f64; 2]>,
    v_hist: [Option<f64>; 2],
}

/// One run of the wheelchair graph on the simulated clock.
pub(crate) struct Runner<'a> {
    cfg: &'a WheelchairConfig,
    feed: BmiFeed,
    plant: PlantNode<PlantSim>,
    plant_inputs: PlantInputs,
    mpc: MpcNode<WheelchairPlanning>,
    solver: Box<dyn Solve>,
    // The BMI commands since the mpc's last period, as its subscriber holds them.
    mpc_inputs: MpcInputs<WheelchairState>,
    dac: DacNode<Guarded>,
    // What the DAC's latest-value subscribers hold between its ticks: the newest plan and scan.
    dac_inputs: DacInputs<[f64; 2]>,
    periods: Periods,
    end_ns: u64,
    keep_trace: bool,
    report: ScenarioReport,
    // The torques the DAC last sent, and the reference of the current MPC step.
    u: [f64; 2],
    current_ref: [f64; 2],
    metrics: Metrics,
    ph: Phases,
    clock: Stopwatch,
}

impl<'a> Runner<'a> {
    /// The nodes of `cfg` at t = 0, for `duration_s` of simulated time.
    pub(crate) fn new(
        cfg: &'a WheelchairConfig,
        feed: BmiFeed,
        duration_s: f64,
        keep_trace: bool,
        profile: bool,
    ) -> Result<Self, MpcError> {
        let periods = Periods {
            plant: period_ns(cfg.plant.rate_hz),
            dac: period_ns(cfg.dac.rate_hz),
            mpc: period_ns(cfg.mpc.rate_hz),
            bmi: period_ns(cfg.bmi.rate_hz),
        };
        let plant = PlantNode::new(
            PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world),
            periods.plant,
            0,
        );
        let mpc = MpcNode::new(WheelchairPlanning::new(&PlannerSpec::of(cfg)));
        let solver = (mpc.core.solver_factory())()?;
        let dac = DacNode::new(Guarded::new(
            &cfg.dac,
            cfg.guard,
            &cfg.model,
            cfg.plant.chair_radius_m,
            &PlanContract::of(&cfg.mpc),
        ));
        let report = ScenarioReport::start(duration_s, &plant.plant.state);
        Ok(Self {
            cfg,
            feed,
            plant,
            plant_inputs: PlantInputs::default(),
            mpc,
            solver,
            mpc_inputs: MpcInputs::default(),
            dac,
            dac_inputs: DacInputs::default(),
            end_ns: (duration_s * NS as f64) as u64,
            periods,
            keep_trace,
            report,
            u: [0.0; 2],
            current_ref: [0.0; 2],
            metrics: Metrics::default(),
            ph: Phases::default(),
            clock: Stopwatch(profile.then(std::time::Instant::now)),
        })
    }

    /// Runs to the end: at each plant tick, every node that is due, in the wiring's order.
    pub(crate) fn run(mut self, phases: Option<&mut Phases>) -> Result<ScenarioReport, MpcError> {
        let order = stages();
        let dt = self.dt();
        // The plant node's first step integrates nothing: the state and the scan at t = 0.
        self.dac_inputs.scan = self
            .plant
            .step(PlantInputs::default(), Tick::at(0, dt))
            .scan;
        let (mut next_dac, mut next_mpc, mut next_bmi) = (0u64, 0u64, 0u64);
        let mut now = 0u64;
        while now < self.end_ns {
            for &stage in &order {
                match stage {
                    Stage::Bmi if now >= next_bmi => {
                        self.bmi(now);
                        next_bmi += self.periods.bmi;
                        self.ph.bmi += self.clock.lap();
                    }
                    Stage::Mpc if now >= next_mpc => {
                        self.mpc(now);
                        next_mpc += self.periods.mpc;
                        self.ph.mpc_core += self.clock.lap();
                    }
                    Stage::Dac => {
                        self.ph.scan += self.clock.lap();
                        if now >= next_dac {
                            self.dac(now)?;
                            next_dac += self.periods.dac;
                            self.ph.dac += self.clock.lap();
                        }
                    }
                    Stage::Plant => self.plant(now + self.periods.plant),
                    Stage::Bmi | Stage::Mpc => {}
                }
            }
            now += self.periods.plant;
        }
        if let Some(p) = phases {
            *p = self.ph;
        }
        Ok(self.finish())
    }

    /// The plant's period, s.
    fn dt(&self) -> f64 {
        self.periods.plant as f64 / NS as f64
    }

    /// The BMI feed's command at `now`, into the mpc's input queue.
    fn bmi(&mut self, now: u64) {
        let cmd = self.feed.command(now, self.periods.bmi as f64 / NS as f64);
        if cmd.class != 0 {
            self.report.bmi_evasions.push(EvasionStart {
                t_s: now as f64 / NS as f64,
                side: cmd.class,
            });
        }
        self.mpc_inputs.commands.push(cmd);
    }

    /// The mpc's step at `now` on the newest plant state; its job solved inline (a solve takes
    /// no simulated time) and the plan handed to the DAC's buffer.
    fn mpc(&mut self, now: u64) {
        let state = self.plant.plant.state;
        self.mpc_inputs.state = Some((WheelchairState::from_array(&state), now));
        let tick = Tick::at(now, self.periods.mpc as f64 / NS as f64);
        let out = self.mpc.step(std::mem::take(&mut self.mpc_inputs), tick);
        let Some(job) = out.job else {
            return;
        };
        if out.evasion_started {
            let side = self
                .mpc
                .core
                .references
                .generator
                .evasion
                .map_or(0, |e| e.side as i8);
            self.report.evasion_starts.push(EvasionStart {
                t_s: now as f64 / NS as f64,
                side,
            });
        }
        let e = [state[V] - job.refs[0][0], state[OMEGA] - job.refs[0][1]];
        self.report.tracking_cost += quad(&self.cfg.mpc.q, &e);
        self.current_ref = [job.refs[0][0], job.refs[0][1]];
        self.report.input_cost += quad(&self.cfg.mpc.r, &self.u);
        if self.keep_trace {
            self.report.trace.push(TraceSample {
                t: now as f64 / NS as f64,
                state,
                u: self.u,
                reference: self.current_ref,
            });
        }
        self.ph.mpc_core += self.clock.lap();
        let result = self.solver.solve(&job.x0, &job.refs);
        self.ph.solve += self.clock.lap();
        // The simulated clock: a solve takes no time, so none is ever late.
        let done = Done {
            job,
            result,
            elapsed_ns: 0,
        };
        match self.mpc.finish(done) {
            Ok(mut plan) => {
                plan.header.seq = self.mpc.core.counters().plans;
                self.dac_inputs.plan = Some(plan);
            }
            Err(_) => self.report.solve_failures += 1,
        }
    }

    /// The DAC's step at `now` on the newest plan, state and scan; its command into the plant's
    /// buffer.
    fn dac(&mut self, now: u64) -> Result<(), MpcError> {
        // The plant state is published every plant tick: the DAC reads the newest.
        let state = self.plant.plant.state;
        self.dac_inputs.state = Some([state[V], state[OMEGA]]);
        let tick = Tick::at(now, self.periods.dac as f64 / NS as f64);
        let step = self.dac.step(std::mem::take(&mut self.dac_inputs), tick);
        if let Some(e) = step.refused {
            return Err(MpcError::Dimension(e.to_string()));
        }
        if let Some(o) = step.command {
            self.u = [o.u[0], o.u[1]];
            self.plant_inputs.command = Some((self.u, now));
            self.report.dac_mode_ticks[o.mode as usize] += 1;
            if self.keep_trace {
                self.report
                    .output
                    .push((now as f64 / NS as f64, self.u, o.order));
            }
        }
        if let Some(e) = step.event {
            self.report
                .guard_first_s
                .get_or_insert(e.header.stamp_ns as f64 / NS as f64);
        }
        Ok(())
    }

    /// One plant step up to `next` (the next tick): the state there and the scan due then,
    /// which the DAC takes at that tick (the runner's latest-value buffers); then the metrics.
    fn plant(&mut self, next: u64) {
        let dt = self.dt();
        let step = self
            .plant
            .step(std::mem::take(&mut self.plant_inputs), Tick::at(next, dt));
        if step.scan.is_some() {
            self.dac_inputs.scan = step.scan;
        }
        self.ph.plant += self.clock.lap();
        self.measure(dt);
        self.ph.metrics += self.clock.lap();
    }

    /// The per-tick metrics after a plant step of `dt`: input size, variation and rate, jerk,
    /// the tracking integral and the y range.
    fn measure(&mut self, dt: f64) {
        let r = &mut self.report;
        let m = &mut self.metrics;
        let applied = self.plant.plant.applied;
        let state = self.plant.plant.state;
        r.max_abs_input_nm = r
            .max_abs_input_nm
            .max(applied[0].abs())
            .max(applied[1].abs());
        if let Some(p) = m.prev_applied {
            for i in 0..2 {
                let du = (applied[i] - p[i]).abs();
                r.input_total_variation_nm += du;
                r.peak_input_rate_nmps = r.peak_input_rate_nmps.max(du / dt);
            }
        }
        m.prev_applied = Some(applied);
        let v = state[V];
        if let [Some(v1), Some(v2)] = m.v_hist {
            r.peak_jerk_mps3 = r
                .peak_jerk_mps3
                .max(((v - 2.0 * v1 + v2) / (dt * dt)).abs());
        }
        m.v_hist = [Some(v), m.v_hist[0]];
        let e = [
            state[V] - self.current_ref[0],
            state[OMEGA] - self.current_ref[1],
        ];
        r.tracking_cost_integral += quad(&self.cfg.mpc.q, &e) * dt;
        r.max_y_m = r.max_y_m.max(state[Y]);
        r.min_y_m = r.min_y_m.min(state[Y]);
    }

    /// The report with the nodes' final counters.
    fn finish(self) -> ScenarioReport {
        let mut report = self.report;
        let plant = &self.plant.plant;
        report.evasions = self.mpc.core.counters().evasions_started as u32;
        report.collisions = plant.world.collisions;
        report.min_clearance_m = plant
            .world
            .min_clearance
            .is_finite()
            .then_some(plant.world.min_clearance);
        report.final_state = WheelchairState::from_array(&plant.state);
        let c = self.dac.counters();
        report.dac_order_counts = [c.order_m0, c.order_m1, c.order_m2];
        report.guard_stops = c.guard_stops;
        report.watchdog_brakes = plant.watchdog_brakes;
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The runner steps its nodes in the order their topics give: the BMI before the mpc that
    /// reads its command, the mpc before the DAC that reads its plan, the DAC before the plant
    /// that applies its command.
    #[test]
    fn the_runner_steps_the_nodes_in_the_wirings_order() {
        assert_eq!(stages(), [Stage::Bmi, Stage::Mpc, Stage::Dac, Stage::Plant]);
    }
}
