//! Seed 001 §5 reproduced on this model: the frequency analysis (Fig. 6-8, 11), the nonlinear
//! step and disturbance responses (Fig. 9-10) and the structured-robustness table (Table 1),
//! from a controller file of `stack synth`. The closed loop here is the same cores the graph runs:
//! `ArmSim` at the plant rate, the fixed controller at 1 / T_s, its input held (the DAC's m = 0).

use crate::svg::{Series, line_plot};
use stack_config::ArmConfig;
use stack_dac::hold::Hold;
use stack_dac::node::{DacInputs, DacNode};
use stack_ipc::node::{Node, Tick};
use stack_ipc::{ArmState, SampleError};
use stack_mpc::MpcError;
use stack_mpc::arm::{ArmPlanning, FixedController};
use stack_mpc::control::{Done, NoPlan, Planning, Solve};
use stack_plant::arm_sim::ArmSim;
use stack_plant::simulated::SimulatedPlant;
use stack_synth::SynthError;
use stack_synth::closed_loop::{Transfer, closed_loop};
use stack_synth::controller::ControllerFile;
use stack_synth::design::{self, objectives};
use stack_synth::lqg::{Lqg, positions_only};
use stack_synth::lti::{Ss, log_grid};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why a run or the study failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The file's controller cannot be run.
    #[error(transparent)]
    Controller(MpcError),
    /// The plant's sample is not a usable arm state.
    #[error(transparent)]
    State(SampleError),
    /// The controller's step produced no plan.
    #[error(transparent)]
    Plan(NoPlan),
    /// The hold refused the plan.
    #[error(transparent)]
    Refused(SampleError),
    /// The hold has no plan to apply.
    #[error("the hold has no fresh plan")]
    NoFreshPlan,
    /// A linearisation, design or norm failed.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// The controller file has no `lqg` (Fig. 6 compares against it).
    #[error("no lqg in the file")]
    NoLqg,
    /// The output directory or a file in it cannot be written.
    #[error("{path}: {source}")]
    Io {
        /// The directory or file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

fn io_err(path: PathBuf) -> impl FnOnce(std::io::Error) -> StudyError {
    move |source| StudyError::Io { path, source }
}

const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#7f7f7f",
];

/// One nonlinear closed-loop run.
#[derive(Debug, Clone)]
pub struct ArmRun {
    /// Time, s (every controller sample).
    pub t: Vec<f64>,
    /// Motor angles minus the operating point, rad.
    pub qm: Vec<[f64; 2]>,
    /// Applied torques (with disturbance), N m.
    pub u: Vec<[f64; 2]>,
    /// State bounded and the motor angles within 2 % of the step at the end.
    pub stable: bool,
    /// 10-90 % rise time per axis, s (NaN if never reached).
    pub rise_s: [f64; 2],
    /// Overshoot per axis, fraction of the step.
    pub overshoot: [f64; 2],
    /// The plant's last state in the graph's view: z = [q_m; q̈] and the true state.
    pub final_state: stack_ipc::ArmState,
}

/// Runs controller `name` of `file` against the nonlinear plant of `cfg` with K and J_m scaled.
pub fn simulate(
    cfg: &ArmConfig,
    file: &ControllerFile,
    name: &str,
    k_factor: f64,
    jm_factor: f64,
    duration_s: f64,
) -> Result<ArmRun, StudyError> {
    let mut plant_cfg = cfg.clone();
    plant_cfg.plant.k_factor = k_factor;
    plant_cfg.plant.jm_factor = jm_factor;
    plant_cfg.controller.name = name.to_string();
    // The true plant starts at its own equilibrium (K changes the static deflection).
    let mut sim = ArmSim::new(&plant_cfg.arm, &plant_cfg.plant, &plant_cfg.scenario);
    // The mpc process's core and solver and the DAC's hold, on a simulated clock.
    let mut planning =
        ArmPlanning::new(&plant_cfg.controller, &plant_cfg.scenario, file.clone(), 0);
    let mut solver = FixedController::new(file, name).map_err(StudyError::Controller)?;
    let mut hold = DacNode::new(Hold::new(&plant_cfg.dac));
    let dt = 1.0 / cfg.plant.rate_hz;
    let plant_ns = stack_ipc::clock::period_ns(cfg.plant.rate_hz);
    let per = (file.ts / dt).round().max(1.0) as usize;
    let steps = (duration_s / dt).round() as usize;
    let sp = cfg.scenario.setpoint_rad;
    let x0 = [file.x0[6], file.x0[7]];
    let mut run = ArmRun {
        t: vec![],
        qm: vec![],
        u: vec![],
        stable: true,
        rise_s: [f64::NAN; 2],
        overshoot: [0.0; 2],
        final_state: stack_ipc::ArmState::default(),
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        let now = k as u64 * plant_ns;
        let mut inputs = DacInputs::default();
        if k % per == 0 {
            let state = ArmState::from_sample(&sim.sample()).map_err(StudyError::State)?;
            planning.observe(state, now);
            if let Some(job) = planning.job(now, now) {
                let result = solver.solve(&job.x0, &job.refs);
                let done = Done {
                    job,
                    result,
                    elapsed_ns: 0,
                };
                inputs.plan = Some(planning.finish(done).map_err(StudyError::Plan)?);
            }
            run.t.push(t);
            run.qm.push([sim.state[6] - x0[0], sim.state[7] - x0[1]]);
            run.u.push(sim.applied);
        }
        let step = hold.step(inputs, Tick::at(now, dt));
        if let Some(e) = step.refused {
            return Err(StudyError::Refused(e));
        }
        let u = step
            .command
            .map(|c| [c.u[0], c.u[1]])
            .ok_or(StudyError::NoFreshPlan)?;
        sim.tick(t, dt, Some((&u, 0.0)));
        if !sim.bounded() {
            run.stable = false;
            break;
        }
    }
    // A diverged run (not stable) has no finite final state: it stays at the default.
    run.final_state = ArmState::from_sample(&sim.sample()).unwrap_or_default();
    for a in 0..2 {
        let y: Vec<f64> = run.qm.iter().map(|q| q[a] / sp[a]).collect();
        let first = |lvl: f64| {
            run.t
                .iter()
                .zip(&y)
                .find(|(_, v)| **v >= lvl)
                .map(|(t, _)| *t)
        };
        let before = run
            .t
            .iter()
            .zip(&y)
            .filter(|(t, _)| **t < cfg.scenario.disturbance_at_s);
        run.overshoot[a] = before.map(|(_, v)| v - 1.0).fold(0.0, f64::max);
        if let (Some(a10), Some(a90)) = (first(0.1), first(0.9)) {
            run.rise_s[a] = a90 - a10;
        }
        let tail = y.iter().rev().take((0.5 / file.ts) as usize);
        if !run.stable || tail.clone().any(|v| (v - 1.0).abs() > 0.02) {
            run.stable = false;
        }
    }
    Ok(run)
}

fn sigma_series(g: &Ss, grid: &[f64], scale: f64) -> Vec<(f64, f64)> {
    grid.iter()
        .map(|&w| {
            (
                (w / (2.0 * std::f64::consts::PI)).log10(),
                20.0 * (scale * g.sigma_max(w)).log10(),
            )
        })
        .collect()
}

/// The study: figures (SVG) into `out`, and the report (markdown tables) returned.
pub fn study(
    cfg: &ArmConfig,
    file: &ControllerFile,
    out: &Path,
    duration_s: f64,
) -> Result<String, StudyError> {
    std::fs::create_dir_all(out).map_err(io_err(out.to_path_buf()))?;
    let lin = design::linearized(cfg)?;
    let mut systems: Vec<(String, Ss)> = Vec::new();
    for c in &file.controllers {
        systems.push((c.name.clone(), design::controller_ss(c, lin.ts)));
    }
    let grid = log_grid(
        2.0 * std::f64::consts::PI * 0.05,
        std::f64::consts::PI / lin.ts,
        400,
    );
    let objs = objectives(cfg);
    let mut st = Study {
        cfg,
        file,
        out,
        motor: objs[0].scale,
        objs,
        lin,
        systems,
        grid,
        report: String::new(),
    };
    let (lw, _) = design::weights(cfg);
    let lqg_p = positions_only(&st.lin, &lw).map(|l| Lqg::controller(&l, &st.lin))?;
    let lqg_a = st
        .systems
        .iter()
        .find(|s| s.0 == "lqg")
        .map(|s| s.1.clone())
        .ok_or(StudyError::NoLqg)?;
    st.frequency_figures(&lqg_p, &lqg_a)?;
    st.hinf_table(&lqg_p)?;
    st.hankel()?;
    let names: Vec<&str> = file.controllers.iter().map(|c| c.name.as_str()).collect();
    st.time_responses(&names, duration_s)?;
    st.perturbation_table(&names, &lqg_a, duration_s)?;
    std::fs::write(out.join("arm_study.md"), &st.report)
        .map_err(io_err(out.join("arm_study.md")))?;
    Ok(st.report)
}

/// What the parts of the arm study share: the config, the controllers as state-space systems
/// on the linearised robot, the frequency grid, and the report being written.
struct Study<'a> {
    cfg: &'a ArmConfig,
    file: &'a ControllerFile,
    out: &'a Path,
    lin: stack_synth::model::Linearized,
    objs: [stack_synth::youla::Objective; 2],
    /// The motor-side scale of T_ub.
    motor: f64,
    systems: Vec<(String, Ss)>,
    grid: Vec<f64>,
    report: String,
}

impl Study<'_> {
    /// Writes figure `name` into the output folder.
    fn write_svg(&self, name: &str, svg: String) -> Result<(), StudyError> {
        std::fs::write(self.out.join(name), svg).map_err(io_err(self.out.join(name)))
    }

    /// Figs. 6-8: the largest singular values of T_ub (LQG with positions only against with
    /// accelerations, then every controller) and of T_yb.
    fn frequency_figures(&mut self, lqg_p: &Ss, lqg_a: &Ss) -> Result<(), StudyError> {
        let (lin, grid, motor) = (&self.lin, &self.grid, self.motor);
        // Fig. 6: LQG with positions only vs with accelerations.
        let fig6 = [
            ("LQG_p (q_m only)", lqg_p),
            ("LQG_a (q_m and link accelerations)", lqg_a),
        ]
        .iter()
        .enumerate()
        .map(|(i, (l, c))| Series {
            label: l.to_string(),
            points: sigma_series(&closed_loop(lin, c, Transfer::Ub), grid, motor),
            colour: COLOURS[i],
        })
        .collect::<Vec<_>>();
        self.write_svg(
            "fig6_tub_lqg.svg",
            line_plot(
                "Fig. 6: max singular value of T_ub (motor units)",
                "log10 f (Hz)",
                "dB",
                &fig6,
            ),
        )?;
        for (fig, t, title, scale) in [
            (
                "fig7_tub.svg",
                Transfer::Ub,
                "Fig. 7: max singular value of T_ub (motor units)",
                motor,
            ),
            (
                "fig8_tyb.svg",
                Transfer::Yb,
                "Fig. 8: max singular value of T_yb (complementary sensitivity)",
                1.0,
            ),
        ] {
            let series: Vec<Series> = self
                .systems
                .iter()
                .enumerate()
                .map(|(i, (n, c))| Series {
                    label: n.clone(),
                    points: sigma_series(&closed_loop(&self.lin, c, t), &self.grid, scale),
                    colour: COLOURS[i % 6],
                })
                .collect();
            self.write_svg(fig, line_plot(title, "log10 f (Hz)", "dB", &series))?;
        }
        Ok(())
    }

    /// The H∞ table: each controller's weighted and unweighted norms, and LQG_p's ‖T_ub‖∞.
    fn hinf_table(&mut self, lqg_p: &Ss) -> Result<(), StudyError> {
        let report = &mut self.report;
        let (lin, motor) = (&self.lin, self.motor);
        writeln!(
            report,
            "| controller | states | ‖W_u T_ub‖∞ | ‖T_ub‖∞ (motor units) | ‖W_y T_yb‖∞ | ‖T_yb‖∞ |"
        )
        .ok();
        writeln!(report, "|---|---|---|---|---|---|").ok();
        let lp_norm = stack_synth::lti::hinf_norm(&{
            let mut g = closed_loop(lin, lqg_p, Transfer::Ub);
            g.c *= motor;
            g.d *= motor;
            g
        })?
        .0;
        for (n, c) in &self.systems {
            let d = design::norms(lin, &self.objs, c)?;
            writeln!(
                report,
                "| {n} | {} | {:.4} | {:.4} | {:.4} | {:.4} |",
                c.order(),
                d[0],
                d[1],
                d[2],
                d[3]
            )
            .ok();
        }
        writeln!(
            report,
            "\nLQG_p (positions only): ‖T_ub‖∞ = {lp_norm:.4} (motor units)."
        )
        .ok();
        Ok(())
    }

    /// Fig. 11 and the Hankel singular values of the Youla parameter, from the file's report.
    fn hankel(&mut self) -> Result<(), StudyError> {
        let file = self.file;
        let hsv: Vec<f64> =
            serde_json::from_value(file.report["hsv_q_rmpc1"].clone()).unwrap_or_default();
        let hsv_r: Vec<f64> =
            serde_json::from_value(file.report["hsv_q_rmpc1r"].clone()).unwrap_or_default();
        let fig11 = vec![
            Series {
                label: format!("Q of RMPC1 ({} states)", hsv.len()),
                points: hsv
                    .iter()
                    .enumerate()
                    .map(|(i, v)| ((i + 1) as f64, 20.0 * v.log10()))
                    .collect(),
                colour: COLOURS[0],
            },
            Series {
                label: format!("reduced Q of RMPC1r ({} states)", hsv_r.len()),
                points: hsv_r
                    .iter()
                    .enumerate()
                    .map(|(i, v)| ((i + 1) as f64, 20.0 * v.log10()))
                    .collect(),
                colour: COLOURS[1],
            },
        ];
        self.write_svg(
            "fig11_hankel.svg",
            line_plot(
                "Fig. 11: Hankel singular values of the Youla parameter",
                "index",
                "dB",
                &fig11,
            ),
        )?;
        writeln!(
            self.report,
            "\nHankel singular values of RMPC1's Q: {}",
            fmt_list(&hsv)
        )
        .ok();
        writeln!(self.report, "Reduced Q (RMPC1r): {}", fmt_list(&hsv_r)).ok();
        Ok(())
    }

    /// Figs. 9-10 on the nominal nonlinear plant, with the step-response table.
    fn time_responses(&mut self, names: &[&str], duration_s: f64) -> Result<(), StudyError> {
        let (cfg, file) = (self.cfg, self.file);
        let mut runs = Vec::new();
        for n in names {
            runs.push((n.to_string(), simulate(cfg, file, n, 1.0, 1.0, duration_s)?));
        }
        for (axis, label) in [(0, "pivot"), (1, "C-arc")] {
            let q: Vec<Series> = runs
                .iter()
                .enumerate()
                .map(|(i, (n, r))| Series {
                    label: n.clone(),
                    points: r.t.iter().zip(&r.qm).map(|(t, q)| (*t, q[axis])).collect(),
                    colour: COLOURS[i % 6],
                })
                .collect();
            self.write_svg(
                &format!("fig9_qm_{}.svg", axis),
                line_plot(
                    &format!("Fig. 9: motor angle q_m, {label} (rad, from the operating point)"),
                    "t (s)",
                    "rad",
                    &q,
                ),
            )?;
            let u: Vec<Series> = runs
                .iter()
                .enumerate()
                .map(|(i, (n, r))| Series {
                    label: n.clone(),
                    points: r.t.iter().zip(&r.u).map(|(t, u)| (*t, u[axis])).collect(),
                    colour: COLOURS[i % 6],
                })
                .collect();
            self.write_svg(
                &format!("fig10_u_{}.svg", axis),
                line_plot(
                    &format!(
                        "Fig. 10: motor torque, {label} (N m, link side, with the disturbance)"
                    ),
                    "t (s)",
                    "N m",
                    &u,
                ),
            )?;
        }
        writeln!(self.report, "\n| controller | rise pivot (s) | rise C-arc (s) | overshoot pivot | overshoot C-arc | peak deviation after the disturbance, pivot / C-arc (rad) |").ok();
        writeln!(self.report, "|---|---|---|---|---|---|").ok();
        for (n, r) in &runs {
            let after = |a: usize| {
                r.t.iter()
                    .zip(&r.qm)
                    .filter(|(t, _)| **t >= cfg.scenario.disturbance_at_s)
                    .map(|(_, q)| (q[a] - cfg.scenario.setpoint_rad[a]).abs())
                    .fold(0.0, f64::max)
            };
            writeln!(
                self.report,
                "| {n} | {:.3} | {:.3} | {:.2} % | {:.2} % | {:.4} / {:.4} |",
                r.rise_s[0],
                r.rise_s[1],
                100.0 * r.overshoot[0],
                100.0 * r.overshoot[1],
                after(0),
                after(1)
            )
            .ok();
        }
        Ok(())
    }

    /// Table 1: each controller under seed 001's structured perturbations of K and J_m, in the
    /// nonlinear run and by the perturbed linear loop's spectral radius.
    fn perturbation_table(
        &mut self,
        names: &[&str],
        lqg_a: &Ss,
        duration_s: f64,
    ) -> Result<(), StudyError> {
        let (cfg, file) = (self.cfg, self.file);
        writeln!(self.report, "\n| case | {} |", names.join(" | ")).ok();
        writeln!(self.report, "|---|{}", "---|".repeat(names.len())).ok();
        for (case, kf, jf) in [
            ("1: K -20 %", 0.8, 1.0),
            ("2: K +20 %", 1.2, 1.0),
            ("3: J_m -20 %", 1.0, 0.8),
            ("4: J_m +20 %", 1.0, 1.2),
        ] {
            let mut row = format!("| {case} |");
            for n in names {
                let r = simulate(cfg, file, n, kf, jf, duration_s)?;
                let lin_rho = perturbed_radius(
                    cfg,
                    &self
                        .systems
                        .iter()
                        .find(|s| s.0 == *n)
                        .map(|s| s.1.clone())
                        .unwrap_or_else(|| lqg_a.clone()),
                    kf,
                    jf,
                )?;
                write!(
                    row,
                    " {} (ρ = {:.4}) |",
                    if r.stable { "stable" } else { "UNSTABLE" },
                    lin_rho
                )
                .ok();
            }
            writeln!(self.report, "{row}").ok();
        }
        writeln!(self.report, "\nstable: the nonlinear run stays bounded and ends within 2 % of the set-point. ρ: spectral radius of the closed loop with the perturbed plant linearised (< 1: stable), without the set-point filter's pole.").ok();
        Ok(())
    }
}

fn fmt_list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn perturbed_radius(cfg: &ArmConfig, c: &Ss, kf: f64, jf: f64) -> Result<f64, StudyError> {
    let mut p = cfg.clone();
    p.arm.k = p.arm.k.map(|v| v * kf);
    p.arm.jm = p.arm.jm.map(|v| v * jf);
    // The perturbed plant linearised at its own equilibrium, in closed loop with the controller
    // designed on the nominal one.
    let lin = design::linearized(&p)?;
    // The set-point filter's pole (outside the feedback loop) is left out.
    let tau = cfg.synth.mpc.reference_time_constant_s;
    let alpha = if tau > 0.0 {
        (-cfg.synth.ts_s / tau).exp()
    } else {
        f64::NAN
    };
    let g = closed_loop(&lin, c, Transfer::Ub);
    Ok(g.a
        .complex_eigenvalues()
        .iter()
        .filter(|e| (e.re - alpha).abs() > 1e-9 || e.im.abs() > 1e-9)
        .map(|e| e.norm())
        .fold(0.0, f64::max))
}

#[cfg(test)]
mod tests;
