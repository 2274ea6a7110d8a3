//! The wheelchair's MPC step as pure functions of its inputs: references from the path and the
//! BMI command ([`ReferenceStage`]), then the controller ([`ControllerImpl`]). The process and the
//! scenario runner use them through `crate::wheelchair::WheelchairPlanning` (references on the
//! loop thread, the solve on the worker); [`Planner`] ties both for one-shot use (`stack
//! mpc-step`, benchmarks).

use crate::minimax::Problem;
use crate::minimax::exact::{ExactPath, MinimaxExact};
use crate::minimax::rt::{MinimaxRt, Settings};
use crate::minimax::uncertainty::derive;
use crate::nominal::NominalMpc;
use crate::reference::{Pose, ReferenceGenerator};
use crate::{MpcError, Solution};
use nalgebra::DMatrix;
use stack_config::{Controller, MpcSection, ReferenceSection, WheelchairConfig};
use stack_model::linear::{DiscreteModel, wheelchair_zoh};
use stack_model::wheelchair;
use stack_model::wheelchair::WheelchairParams;

/// The BMI input of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BmiInput {
    /// Class 0 / 1 / -1.
    pub class: i8,
    /// Value in [0, 1].
    pub value: f64,
    /// The stream behind it is stale.
    pub no_signal: bool,
    /// Age of the command, s.
    pub age_s: f64,
    /// A new command (not one seen at an earlier step).
    pub fresh: bool,
    /// The command's own stamp (when the BMI decided), ns.
    pub stamp_ns: u64,
}

/// The reference side of the MPC: the generator plus the stop logic.
#[derive(Debug, Clone)]
pub struct ReferenceStage {
    /// The path and evasion state.
    pub generator: ReferenceGenerator,
    horizon: usize,
    period_s: f64,
    bmi_stale_s: f64,
    /// Steps planned as a stop because the BMI command was stale or flagged "no signal".
    pub stop_steps: u64,
    /// Stamp of the BMI command that started the last evasion, ns (0: none yet).
    pub evasion_bmi_stamp_ns: u64,
}

/// References of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReferences {
    /// x0 = (v, omega).
    pub x0: Vec<f64>,
    /// r_1 .. r_N.
    pub refs: Vec<Vec<f64>>,
    /// Planned as a stop (no usable BMI signal).
    pub stop: bool,
    /// An evasion started at this step.
    pub evasion_started: bool,
}

/// What the wheelchair's planner is built from: `[mpc]`, the nominal model (`[model]`), the
/// path (`[reference]`) and the pose the path starts from (`plant.initial_pose`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSpec {
    /// `[mpc]`.
    pub mpc: MpcSection,
    /// The nominal model the controller predicts with.
    pub model: WheelchairParams,
    /// `[reference]`.
    pub reference: ReferenceSection,
    /// Where the path starts (x, y, theta).
    pub start: Pose,
}

impl PlannerSpec {
    /// The sections of a graph config the planner reads (the wiring's one call).
    pub fn of(cfg: &WheelchairConfig) -> Self {
        Self {
            mpc: cfg.mpc.clone(),
            model: cfg.model,
            reference: cfg.reference,
            start: cfg.plant.initial_pose,
        }
    }
}

impl ReferenceStage {
    /// The reference stage of `[mpc]` (horizon, period, BMI staleness) along `reference` from
    /// `start`.
    pub fn new(mpc: &MpcSection, reference: ReferenceSection, start: Pose) -> Self {
        Self {
            generator: ReferenceGenerator::new(reference, start),
            horizon: mpc.horizon,
            period_s: mpc.period_s(),
            bmi_stale_s: mpc.bmi_stale_ms * 1e-3,
            stop_steps: 0,
            evasion_bmi_stamp_ns: 0,
        }
    }

    /// References for the plant state `state = [v, omega, x, y, theta]` and the BMI input.
    pub fn step(
        &mut self,
        state: &[f64; wheelchair::STATE_DIM],
        bmi: Option<BmiInput>,
    ) -> StepReferences {
        let pose: Pose = [
            state[wheelchair::X],
            state[wheelchair::Y],
            state[wheelchair::THETA],
        ];
        self.generator.update(&pose);
        let usable = bmi.filter(|b| !b.no_signal && b.age_s <= self.bmi_stale_s);
        let mut evasion_started = false;
        if let Some(b) = usable.filter(|b| b.fresh) {
            evasion_started = self.generator.on_bmi(b.class, b.value, &pose);
            if evasion_started {
                self.evasion_bmi_stamp_ns = b.stamp_ns;
            }
        }
        let stop = usable.is_none();
        if stop {
            self.stop_steps += 1;
        }
        let refs = self
            .generator
            .horizon(&pose, self.horizon, self.period_s, stop)
            .into_iter()
            .map(|r| r.to_vec())
            .collect();
        StepReferences {
            x0: vec![state[wheelchair::V], state[wheelchair::OMEGA]],
            refs,
            stop,
            evasion_started,
        }
    }
}

/// The controller selected in the graph config.
pub enum ControllerImpl {
    /// Nominal QP.
    Nominal(NominalMpc),
    /// Minimax robust MPC, specialised solver.
    MinimaxRt(Box<MinimaxRt>),
    /// Minimax robust MPC with disturbance feedback, Clarabel's PSD cone.
    MinimaxExact(Box<MinimaxExact>),
}

/// P_e of the state-estimate ellipsoid (seed 000 §7), if `[mpc.minimax]` asks for one.
pub fn state_estimate_bound(mpc: &MpcSection) -> Option<DMatrix<f64>> {
    let se = mpc.minimax?.state_estimate?;
    Some(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(
        se.iter().map(|s| 1.0 / (s * s)).collect(),
    )))
}

/// The minimax controllers' disturbance and noise bounds (P_w, P_eta) from `[mpc.minimax]`
/// around the nominal `model`.
pub fn uncertainty(
    mpc: &MpcSection,
    model: &WheelchairParams,
) -> Result<(DMatrix<f64>, DMatrix<f64>), MpcError> {
    let mm = mpc.minimax.ok_or_else(|| {
        MpcError::Setup("mpc.minimax: required by the minimax controllers".into())
    })?;
    let b = derive(
        model,
        mm.half_track_range_m,
        mm.friction_range,
        mpc.period_s(),
        [mm.envelope_v_mps, mm.envelope_omega_radps],
        mpc.u_max_nm,
        mm.disturbance_scale,
    );
    let p_eta = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(
        mm.noise.iter().map(|s| 1.0 / (s * s)).collect(),
    ));
    Ok((b.p_w, p_eta))
}

impl ControllerImpl {
    /// Builds the controller `[mpc]` names on the nominal `model`, ZOH at the MPC period.
    pub fn new(mpc: &MpcSection, nominal: &WheelchairParams) -> Result<Self, MpcError> {
        let model = wheelchair_zoh(nominal, mpc.period_s());
        let q = matrix(&mpc.q);
        let r = matrix(&mpc.r);
        match mpc.controller {
            Controller::Nominal => Ok(Self::Nominal(NominalMpc::new(
                &model,
                &q,
                &r,
                mpc.horizon,
                mpc.u_max_nm,
                mpc.deadline_s(),
            )?)),
            Controller::MinimaxRt => {
                let (p_w, p_eta) = uncertainty(mpc, nominal)?;
                let problem = minimax_problem(mpc, &model, &q, &r, &p_w, &p_eta);
                let c = minimax_rt(mpc, &problem)?;
                Ok(Self::MinimaxRt(Box::new(c)))
            }
            Controller::MinimaxExact => {
                let (p_w, p_eta) = uncertainty(mpc, nominal)?;
                let problem = minimax_problem(mpc, &model, &q, &r, &p_w, &p_eta);
                let c = MinimaxExact::new(&problem, mpc.u_max_nm, 60.0)?
                    // The tie-break toward the fixed-gain plan: the predicted inputs the DAC
                    // interpolates (docs/studies/minimax.md).
                    .with_guide(minimax_rt(mpc, &problem)?);
                // The guide's weight: a tie-break by default, a trade-off when configured.
                let c = match mpc.minimax.and_then(|m| m.exact_guide_weight) {
                    Some(eps) => c.with_path(ExactPath::Barrier, eps),
                    None => c,
                };
                Ok(Self::MinimaxExact(Box::new(c)))
            }
        }
    }

    /// Solves one step.
    pub fn solve(&mut self, x0: &[f64], refs: &[Vec<f64>]) -> Result<Solution, MpcError> {
        match self {
            Self::Nominal(m) => m.solve(x0, refs),
            Self::MinimaxRt(m) => m.solve(x0, refs),
            Self::MinimaxExact(m) => m.solve(x0, refs),
        }
    }
}

/// The minimax problem of `[mpc]` over the discretised nominal model.
fn minimax_problem<'a>(
    mpc: &MpcSection,
    model: &'a DiscreteModel,
    q: &'a DMatrix<f64>,
    r: &'a DMatrix<f64>,
    p_w: &'a DMatrix<f64>,
    p_eta: &'a DMatrix<f64>,
) -> Problem<'a> {
    Problem::new(&model.a, &model.b, q, r, mpc.horizon, p_w, p_eta)
}

/// The fixed-gain minimax controller of `[mpc]` (also `minimax-exact`'s tie-break guide).
fn minimax_rt(mpc: &MpcSection, problem: &Problem<'_>) -> Result<MinimaxRt, MpcError> {
    MinimaxRt::new(
        problem,
        state_estimate_bound(mpc).as_ref(),
        mpc.u_max_nm,
        Settings::default(),
    )
}

/// A dense matrix from nested rows (config weights, golden files).
pub(crate) fn matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(
        rows.len(),
        rows.first().map(|r| r.len()).unwrap_or(0),
        |i, j| rows[i][j],
    )
}

/// References and controller in one place, for one-shot use (`stack mpc-step`, benchmarks).
pub struct Planner {
    /// Reference side.
    pub references: ReferenceStage,
    /// Controller.
    pub controller: ControllerImpl,
}

impl Planner {
    /// The planner of `spec`.
    pub fn new(spec: &PlannerSpec) -> Result<Self, MpcError> {
        Ok(Self {
            references: ReferenceStage::new(&spec.mpc, spec.reference, spec.start),
            controller: ControllerImpl::new(&spec.mpc, &spec.model)?,
        })
    }

    /// One MPC step.
    pub fn step(
        &mut self,
        state: &[f64; wheelchair::STATE_DIM],
        bmi: Option<BmiInput>,
    ) -> (StepReferences, Result<Solution, MpcError>) {
        let r = self.references.step(state, bmi);
        let s = self.controller.solve(&r.x0, &r.refs);
        (r, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bmi(class: i8, fresh: bool) -> Option<BmiInput> {
        Some(BmiInput {
            class,
            value: 0.5,
            no_signal: false,
            age_s: 0.0,
            fresh,
            stamp_ns: 0,
        })
    }

    /// `mpc.minimax.exact_guide_weight` reaches minimax-exact: at 1000 its u(k|k) in cruise is
    /// minimax-rt's (to 0.05 N m) and its gamma still below minimax-rt's; by default (the
    /// negative control) the exact problem's own plan, over 0.3 N m away
    /// (docs/studies/minimax.md).
    #[test]
    fn the_guide_weight_trades_the_exact_plan_for_the_fixed_gain_one() {
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.horizon = 10;
        cfg.mpc.controller = Controller::MinimaxRt;
        let steps = crate::trajectory::closed_loop(&cfg, (0.12, 0.03), 81).unwrap();
        let (s, rt) = &steps[80];
        cfg.mpc.controller = Controller::MinimaxExact;
        let solve = |cfg: &WheelchairConfig| {
            let ControllerImpl::MinimaxExact(mut c) =
                ControllerImpl::new(&cfg.mpc, &cfg.model).unwrap()
            else {
                unreachable!()
            };
            c.solve(&s.x0, &s.refs).unwrap()
        };
        let dist = |u: &[f64]| (u[0] - rt.u[0][0]).hypot(u[1] - rt.u[0][1]);
        let default = solve(&cfg);
        assert!(
            dist(&default.u[0]) > 0.3,
            "{:?} vs {:?}",
            default.u[0],
            rt.u[0]
        );
        let mut mm = cfg.mpc.minimax.unwrap();
        mm.exact_guide_weight = Some(1000.0);
        cfg.mpc.minimax = Some(mm);
        let guided = solve(&cfg);
        assert!(
            dist(&guided.u[0]) < 0.05,
            "{:?} vs {:?}",
            guided.u[0],
            rt.u[0]
        );
        assert!(guided.gamma < rt.gamma && default.gamma <= guided.gamma);
    }

    #[test]
    fn stale_or_missing_bmi_plans_a_stop() {
        let cfg = stack_config::default_wheelchair();
        let mut p = Planner::new(&PlannerSpec::of(&cfg)).unwrap();
        let state = [1.0, 0.0, 0.0, 0.0, 0.0];
        let (r, s) = p.step(&state, None);
        assert!(r.stop && r.refs.iter().all(|x| x == &vec![0.0, 0.0]));
        // Braking plan: the first input decelerates (negative torque sum).
        let s = s.unwrap();
        assert!(s.u[0][0] + s.u[0][1] < 0.0);
        let stale = Some(BmiInput {
            class: 0,
            value: 0.0,
            no_signal: false,
            age_s: 10.0,
            fresh: false,
            stamp_ns: 0,
        });
        assert!(p.step(&state, stale).0.stop);
        let flagged = Some(BmiInput {
            class: 1,
            value: 1.0,
            no_signal: true,
            age_s: 0.0,
            fresh: true,
            stamp_ns: 0,
        });
        let (r, _) = p.step(&state, flagged);
        assert!(
            r.stop && !r.evasion_started,
            "no-signal never starts an evasion"
        );
    }

    #[test]
    fn command_starts_evasion_once() {
        let cfg = stack_config::default_wheelchair();
        let mut p = Planner::new(&PlannerSpec::of(&cfg)).unwrap();
        let state = [1.0, 0.0, 2.0, 0.0, 0.0];
        assert!(!p.step(&state, bmi(0, true)).0.evasion_started);
        let (r, s) = p.step(&state, bmi(1, true));
        assert!(r.evasion_started && !r.stop);
        // Turning left: omega reference positive and the plan's torque difference u_r - u_l > 0.
        assert!(r.refs[0][1] > 0.0);
        let s = s.unwrap();
        assert!(s.u[0][0] > s.u[0][1]);
        assert!(!p.step(&state, bmi(1, false)).0.evasion_started);
    }

    /// The certificate against the true perturbed model: at the vertices of the (l, c) box (and
    /// interior points), the plan's policy u_j = -K y_j + v_j run on the true model realises a
    /// cost below gamma, with admissible measurement noise; the model error along the way stays
    /// inside the bound P_w the certificate assumed (checked, so the comparison is meaningful).
    #[test]
    fn certificate_holds_on_the_true_perturbed_models() {
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.controller = Controller::MinimaxRt;
        let (p_w, p_eta) = uncertainty(&cfg.mpc, &cfg.model).unwrap();
        let ControllerImpl::MinimaxRt(ctl) = ControllerImpl::new(&cfg.mpc, &cfg.model).unwrap()
        else {
            panic!()
        };
        let nominal = cfg.model;
        let a0 = wheelchair_zoh(&nominal, cfg.mpc_period_s());
        let qh = crate::minimax::prediction::sqrt_psd(&matrix(&cfg.mpc.q));
        let rh = crate::minimax::prediction::sqrt_psd(&matrix(&cfg.mpc.r));
        let n = cfg.mpc.horizon;
        let mut lcg = stack_prng::Lcg::new(99u64);
        let mut rnd = || lcg.symmetric();
        let mut checked = 0;
        for (x0, r) in [
            ([0.0, 0.0], [1.0, 0.0]),
            ([0.9, 0.2], [1.0, 0.6]),
            ([1.0, -0.3], [0.8, -0.5]),
        ] {
            let refs = vec![r.to_vec(); n];
            let (sol, detail) = ctl.solve_detailed(&x0, &refs).unwrap();
            for (l, c) in [
                (0.08, 0.03),
                (0.08, 0.07),
                (0.12, 0.03),
                (0.12, 0.07),
                (0.1, 0.05),
                (0.09, 0.06),
            ] {
                let true_model =
                    wheelchair_zoh(&nominal.with_perturbation(l, c), cfg.mpc_period_s());
                for trial in 0..50 {
                    // eta_1 .. eta_N, admissible (inside or on the noise ellipse); eta_0 = 0.
                    let noise = cfg.mpc.minimax.unwrap().noise;
                    let etas: Vec<nalgebra::DVector<f64>> = (0..=n)
                        .map(|j| {
                            if j == 0 || trial == 0 {
                                return nalgebra::DVector::zeros(2);
                            }
                            let z = nalgebra::DVector::from_vec(vec![rnd(), rnd()]);
                            let z = if trial % 2 == 0 {
                                &z / z.norm().max(1e-12)
                            } else {
                                &z / z.norm().max(1.0)
                            };
                            nalgebra::DVector::from_vec(vec![z[0] * noise[0], z[1] * noise[1]])
                        })
                        .collect();
                    let mut x = nalgebra::DVector::from_column_slice(&x0);
                    let mut cost = 0.0;
                    let mut admissible = true;
                    for j in 0..n {
                        let y = &x + &etas[j];
                        let u = -(&ctl.k * &y) + detail.v.rows(2 * j, 2);
                        cost += (&rh * &u).norm_squared();
                        let next = &true_model.a * &x + &true_model.b * &u;
                        let w = &next - (&a0.a * &x + &a0.b * &u);
                        admissible &= (w.transpose() * &p_w * &w)[(0, 0)] <= 1.0 + 1e-12;
                        admissible &= u.amax() <= cfg.mpc.u_max_nm + 1e-9;
                        x = next;
                        assert!(
                            (etas[j + 1].transpose() * &p_eta * &etas[j + 1])[(0, 0)]
                                <= 1.0 + 1e-12
                        );
                        let e = &x + &etas[j + 1] - nalgebra::DVector::from_column_slice(&r);
                        cost += (&qh * e).norm_squared();
                    }
                    assert!(
                        admissible,
                        "model error outside the certified bound at l = {l}, c = {c}"
                    );
                    assert!(
                        cost <= sol.gamma * (1.0 + 1e-9),
                        "l = {l}, c = {c}: realised {cost} > gamma {}",
                        sol.gamma
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 3 * 6 * 50);
    }
}
