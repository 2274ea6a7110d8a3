//! The studies and one-shot checks on the scenario runner: `stack simulate`, `stack dac-study`,
//! `stack robust-study` and `stack mpc-step`.

use stack_config::{AnyConfig, Controller, WheelchairConfig};
use stack_mpc::planner::PlannerSpec;
use stack_scenario::robust_study;
use std::io::Write;
use std::path::Path;

fn duration_of(cfg: &WheelchairConfig, d: Option<f64>) -> Result<f64, String> {
    let d = d.or(cfg.graph.duration_s).unwrap_or(20.0);
    if d.is_finite() && d > 0.0 && d <= crate::cli::MAX_SECONDS {
        Ok(d)
    } else {
        Err(format!(
            "--duration: expected seconds in (0, {}], found {d}",
            crate::cli::MAX_SECONDS
        ))
    }
}

/// `stack simulate`'s report for a flexible-arm config (a wheelchair config reports
/// `stack_scenario::ScenarioReport`). Keys in alphabetical order, as the JSON has them.
#[derive(Debug, serde::Serialize)]
pub struct ArmSimulateReport {
    /// The controller of the controller file that ran (`controller.name`).
    pub controller: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// The plant's last state in the graph's view: `{q_m, qdd, truth}`.
    pub final_state: stack_ipc::ArmState,
    /// Overshoot per axis (pivot, C-arc), fraction of the step.
    pub overshoot: [f64; 2],
    /// Controller samples simulated.
    pub plans: usize,
    /// 10-90 % rise time per axis (pivot, C-arc), s (null if never reached).
    pub rise_s: [f64; 2],
    /// State bounded and the motor angles within 2 % of the step at the end.
    pub stable: bool,
}

/// `stack simulate`: the scenario on the runner (the graph's cores on a simulated clock), its
/// report as JSON; the keys it shares with `stack launch --summary-json` mean the same.
pub fn simulate(cfg: &AnyConfig, d: Option<f64>, trace: bool) -> Result<i32, String> {
    let d = d.or(cfg.common().graph.duration_s).unwrap_or(20.0);
    if !(d.is_finite() && d > 0.0 && d <= crate::cli::MAX_SECONDS) {
        return Err(format!(
            "--duration: expected seconds in (0, {}], found {d}",
            crate::cli::MAX_SECONDS
        ));
    }
    let started = std::time::Instant::now();
    let report = match cfg {
        AnyConfig::Wheelchair(c) => {
            let r = stack_scenario::run(c, d, trace).map_err(|e| e.to_string())?;
            serde_json::to_value(&r).map_err(|e| e.to_string())?
        }
        AnyConfig::FlexibleArm(c) => {
            let file = stack_mpc::arm::load_controllers(c).map_err(|e| e.to_string())?;
            let name = &c.controller.name;
            let r = stack_scenario::arm_study::simulate(c, &file, name, 1.0, 1.0, d)
                .map_err(|e| e.to_string())?;
            let report = ArmSimulateReport {
                controller: name.clone(),
                duration_s: d,
                final_state: r.final_state,
                overshoot: r.overshoot,
                plans: r.t.len(),
                rise_s: r.rise_s,
                stable: r.stable,
            };
            serde_json::to_value(&report).map_err(|e| e.to_string())?
        }
    };
    eprintln!(
        "stack: simulated {d} s in {:.3} s of wall time",
        started.elapsed().as_secs_f64()
    );
    println!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
    );
    Ok(0)
}

/// The rows of the robustness table: nominal and minimax-rt at the config's `horizon`; with an
/// `exact_horizon` (> 0) the three controllers there too, each (controller, N) once (minimax-exact
/// is the slow one: compared at a horizon of its own, with the others beside it).
fn robust_runs(horizon: usize, exact_horizon: usize) -> Vec<(Controller, usize)> {
    let mut runs = vec![
        (Controller::Nominal, horizon),
        (Controller::MinimaxRt, horizon),
    ];
    if exact_horizon > 0 {
        for ctl in [
            Controller::Nominal,
            Controller::MinimaxRt,
            Controller::MinimaxExact,
        ] {
            if !runs.contains(&(ctl, exact_horizon)) {
                runs.push((ctl, exact_horizon));
            }
        }
    }
    runs
}

/// The scales of `--disturbance-scale`, checked: each finite in 1e-6..=1e3, none twice; none
/// given, the config's own.
fn disturbance_scales(given: &[f64], config_scale: f64) -> Result<Vec<f64>, String> {
    if given.is_empty() {
        return Ok(vec![config_scale]);
    }
    for (i, &x) in given.iter().enumerate() {
        if !(x.is_finite() && (1e-6..=1e3).contains(&x)) {
            return Err(format!(
                "--disturbance-scale: expected each scale in 1e-6..=1e3, found {x}"
            ));
        }
        if given[..i].contains(&x) {
            return Err(format!("--disturbance-scale: {x} is given twice"));
        }
    }
    Ok(given.to_vec())
}

/// The rows in the order they run: with one scale those of [`robust_runs`]; with several the
/// nominal ones once, then for each disturbance scale the minimax ones (their bound is the only
/// thing the scale changes).
fn robust_rows(
    horizon: usize,
    exact_horizon: usize,
    scales: &[f64],
) -> Vec<(Controller, usize, Option<f64>)> {
    let runs = robust_runs(horizon, exact_horizon);
    if let [s] = scales {
        let scale = |c: Controller| (c != Controller::Nominal).then_some(*s);
        return runs.iter().map(|&(c, n)| (c, n, scale(c))).collect();
    }
    let nominal = runs.iter().filter(|(c, _)| *c == Controller::Nominal);
    let mut rows: Vec<_> = nominal.map(|&(c, n)| (c, n, None)).collect();
    for &s in scales {
        let minimax = runs.iter().filter(|(c, _)| *c != Controller::Nominal);
        rows.extend(minimax.map(|&(c, n)| (c, n, Some(s))));
    }
    rows
}

/// The robustness table over the (l, c) grid, for nominal and minimax-rt at the config's horizon
/// (and the three controllers at `exact_horizon`), the minimax rows at each of `scales`.
pub fn robust(
    cfg: &WheelchairConfig,
    d: Option<f64>,
    n: usize,
    exact_horizon: usize,
    scales: &[f64],
    out: &Path,
) -> Result<i32, String> {
    let d = duration_of(cfg, d)?;
    if !(2..=11).contains(&n) {
        return Err(format!(
            "--grid: expected 2..=11 points per axis, found {n}"
        ));
    }
    let mm = cfg
        .mpc
        .minimax
        .ok_or("the config has no [mpc.minimax] table (the robust controllers need it)")?;
    let shown = !scales.is_empty();
    let scales = disturbance_scales(scales, mm.disturbance_scale)?;
    let points = robust_study::grid(mm.half_track_range_m, mm.friction_range, n);
    // Each row's config, its controller built once first: a scale whose bound leaves no
    // feasible input is refused before any row runs, not after the others' minutes.
    let mut runs = Vec::new();
    for (ctl, horizon, scale) in robust_rows(cfg.mpc.horizon, exact_horizon, &scales) {
        let mut c = cfg.clone();
        c.mpc.controller = ctl;
        c.mpc.horizon = horizon;
        let mut what = String::new();
        if let (Some(s), Some(m)) = (scale, c.mpc.minimax.as_mut()) {
            m.disturbance_scale = s;
            if shown {
                what = format!(", disturbance scale {s}");
            }
        }
        stack_mpc::planner::ControllerImpl::new(&c.mpc, &c.model)
            .map_err(|e| format!("{ctl:?}, N = {horizon}{what}: {e}"))?;
        runs.push((c, ctl, horizon, what));
    }
    let mut rows = Vec::new();
    for (cfg, ctl, horizon, what) in &runs {
        let (ctl, horizon) = (*ctl, *horizon);
        eprintln!(
            "stack: robust study: {ctl:?}, N = {horizon}{what}, {} runs of {d} s",
            points.len()
        );
        let done = std::sync::atomic::AtomicUsize::new(0);
        let total = points.len();
        let progress = |l: f64, c: f64, r: &stack_scenario::ScenarioReport, wall_s: f64| {
            // stderr locked first, so the counts come out in order.
            let mut err = std::io::stderr().lock();
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            let _ = writeln!(
                err,
                "stack: robust study:   {k}/{total} (l, c) = ({l:.3}, {c:.3}): J {:.2}, {} guard stops, {:.1} s",
                r.tracking_cost_integral, r.guard_stops, wall_s
            );
        };
        rows.push(
            robust_study::study(cfg, ctl, horizon, &points, d, &progress)
                .map_err(|e| e.to_string())?,
        );
    }
    let table = robust_study::table(&rows, points.len(), shown);
    std::fs::create_dir_all(out).map_err(|e| format!("--out {}: {e}", out.display()))?;
    std::fs::write(out.join("robust_study.md"), &table).map_err(|e| format!("--out: {e}"))?;
    let per_point: Vec<serde_json::Value> = rows
        .iter()
        .flat_map(|r| r.cases.iter().map(move |(l, c, rep)| serde_json::json!({"controller": r.controller, "horizon": r.horizon, "disturbance_scale": r.disturbance_scale, "l": l, "c": c, "report": rep})))
        .collect();
    std::fs::write(
        out.join("robust_study.json"),
        serde_json::to_string_pretty(&per_point).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("--out: {e}"))?;
    print!("{table}");
    Ok(0)
}

/// One MPC step from the initial pose with state (v, omega).
pub fn mpc_step(
    mut cfg: WheelchairConfig,
    state: Option<String>,
    controller: Option<String>,
    horizon: Option<usize>,
    json: bool,
) -> Result<i32, String> {
    if let Some(c) = controller {
        cfg.mpc.controller = match c.as_str() {
            "nominal" => Controller::Nominal,
            "minimax-rt" => Controller::MinimaxRt,
            "minimax-exact" => Controller::MinimaxExact,
            other => {
                return Err(format!(
                    "--controller: expected nominal, minimax-rt or minimax-exact, found {other:?}"
                ));
            }
        };
    }
    if let Some(n) = horizon {
        if !(1..=64).contains(&n) {
            return Err(format!("--horizon: expected 1..=64, found {n}"));
        }
        cfg.mpc.horizon = n;
    }
    let (v, w) = match state {
        None => (0.0, 0.0),
        Some(s) => {
            let parts: Vec<&str> = s.split(',').collect();
            // What a real chair can do, with room: |v| <= 10 m/s, |omega| <= 30 rad/s.
            let parse = |x: &str, max: f64| {
                x.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && v.abs() <= max)
            };
            match parts.as_slice() {
                [a, b] => parse(a, 10.0).zip(parse(b, 30.0)).ok_or_else(|| {
                    format!(
                        "--state: expected \"v,omega\" with |v| <= 10 m/s and |omega| <= 30 rad/s, found {s:?}"
                    )
                })?,
                _ => return Err(format!("--state: expected \"v,omega\", found {s:?}")),
            }
        }
    };
    let mut planner =
        stack_mpc::planner::Planner::new(&PlannerSpec::of(&cfg)).map_err(|e| e.to_string())?;
    let p = cfg.plant.initial_pose;
    let bmi = Some(stack_mpc::planner::BmiInput {
        class: 0,
        value: 0.0,
        no_signal: false,
        age_s: 0.0,
        fresh: true,
        stamp_ns: 0,
    });
    let (refs, sol) = planner.step(&[v, w, p[0], p[1], p[2]], bmi);
    let sol = sol.map_err(|e| e.to_string())?;
    let report = serde_json::json!({
        "controller": cfg.mpc.controller,
        "horizon": cfg.mpc.horizon,
        "state": [v, w],
        "gamma": if sol.gamma.is_finite() { serde_json::json!(sol.gamma) } else { serde_json::Value::Null },
        "cost": sol.cost,
        "status": format!("{:?}", sol.status),
        "iterations": sol.iterations,
        "solve_time_s": sol.solve_time_s,
        "u": sol.u,
        "x": sol.x,
        "references": refs.refs,
    });
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{:?} N = {}: status {:?}, gamma {}, cost {:.4}, {} iterations, {:.3} ms; u(k|k) = [{:.4}, {:.4}] N m",
            cfg.mpc.controller,
            cfg.mpc.horizon,
            sol.status,
            if sol.gamma.is_finite() {
                format!("{:.6}", sol.gamma)
            } else {
                "-".into()
            },
            sol.cost,
            sol.iterations,
            sol.solve_time_s * 1e3,
            sol.u[0][0],
            sol.u[0][1]
        );
    }
    Ok(0)
}

/// The adaptive-DAC study: the table and the figures into `out`.
pub fn dac(
    cfg: &WheelchairConfig,
    duration: Option<f64>,
    out: &std::path::Path,
) -> Result<i32, String> {
    use stack_scenario::dac_study;
    let d = duration_of(cfg, duration)?;
    eprintln!(
        "stack: dac study: {} runs of {d} s",
        2 * dac_study::ORDER_SETS.len()
    );
    let rows = dac_study::study(cfg, d).map_err(|e| e.to_string())?;
    let table = dac_study::table(&rows);
    std::fs::create_dir_all(out).map_err(|e| format!("--out {}: {e}", out.display()))?;
    let write = |name: &str, text: &str| {
        std::fs::write(out.join(name), text)
            .map_err(|e| format!("--out {}: {e}", out.join(name).display()))
    };
    write("dac_study.md", &table)?;
    write(
        "dac_sampling_functions.svg",
        &dac_study::sampling_functions_svg(),
    )?;
    // u_r(t) around the start of the evasion for the fixed orders and the adaptive set.
    let pick: Vec<&dac_study::Row> = rows
        .iter()
        .filter(|r| {
            r.controller == "Nominal"
                && r.boundary == stack_config::Boundary::Continuous
                && [&[0u8][..], &[1], &[2], &[0, 1, 2]].contains(&r.orders.as_slice())
        })
        .collect();
    let t0 = cfg.bmi.script.first().map(|s| s.at_s).unwrap_or(3.0);
    write(
        "dac_waveforms.svg",
        &dac_study::input_waveform_svg(
            &pick,
            t0 - 0.2,
            t0 + 0.6,
            "u_r(t) in closed loop, continuous boundaries",
        ),
    )?;
    let fresh: Vec<&dac_study::Row> = rows
        .iter()
        .filter(|r| {
            r.controller == "Nominal"
                && r.boundary == stack_config::Boundary::Fresh
                && [&[0u8][..], &[1], &[2]].contains(&r.orders.as_slice())
        })
        .collect();
    write(
        "dac_waveforms_fresh.svg",
        &dac_study::input_waveform_svg(
            &fresh,
            t0 - 0.2,
            t0 + 0.6,
            "u_r(t) in closed loop, fresh boundaries",
        ),
    )?;
    print!("{table}");
    eprintln!(
        "stack: wrote {}/dac_study.md and the figures dac_sampling_functions.svg, dac_waveforms.svg, dac_waveforms_fresh.svg",
        out.display()
    );
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each (controller, N) is one row: with `--exact-horizon` equal to the config's horizon the
    /// nominal and minimax-rt rows are not run twice (they were, before); at another horizon all
    /// five rows run.
    #[test]
    fn each_controller_and_horizon_runs_once() {
        use Controller::*;
        assert_eq!(
            robust_runs(10, 10),
            vec![(Nominal, 10), (MinimaxRt, 10), (MinimaxExact, 10)]
        );
        assert_eq!(
            robust_runs(10, 5),
            vec![
                (Nominal, 10),
                (MinimaxRt, 10),
                (Nominal, 5),
                (MinimaxRt, 5),
                (MinimaxExact, 5)
            ]
        );
        assert_eq!(robust_runs(10, 0), vec![(Nominal, 10), (MinimaxRt, 10)]);
    }

    /// Several scales: the nominal rows once, then the minimax rows scale by scale; one scale (or
    /// none given: the config's), the rows as before.
    #[test]
    fn minimax_rows_run_at_each_scale() {
        use Controller::*;
        assert_eq!(
            robust_rows(10, 10, &[1.0, 0.1]),
            vec![
                (Nominal, 10, None),
                (MinimaxRt, 10, Some(1.0)),
                (MinimaxExact, 10, Some(1.0)),
                (MinimaxRt, 10, Some(0.1)),
                (MinimaxExact, 10, Some(0.1)),
            ]
        );
        assert_eq!(
            robust_rows(10, 5, &[0.5]),
            vec![
                (Nominal, 10, None),
                (MinimaxRt, 10, Some(0.5)),
                (Nominal, 5, None),
                (MinimaxRt, 5, Some(0.5)),
                (MinimaxExact, 5, Some(0.5)),
            ],
            "one scale: the order of robust_runs"
        );
        assert_eq!(disturbance_scales(&[], 0.5), Ok(vec![0.5]));
        assert_eq!(disturbance_scales(&[1e-6, 1e3], 1.0), Ok(vec![1e-6, 1e3]));
        for bad in [vec![0.0], vec![1e3 + 1.0], vec![f64::NAN], vec![0.3, 0.3]] {
            assert!(disturbance_scales(&bad, 1.0).is_err(), "{bad:?}");
        }
    }
}
