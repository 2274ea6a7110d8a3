//! The robustness study of seed 000 §6: each controller on the same manoeuvre with the plant's
//! true (l, c) over a 5 x 5 grid of the box (corners and centre included), measured in the
//! scenario runner. The seed claims the nominal MPC collides under perturbation and minimax does
//! not; this measures it.

use crate::{ScenarioReport, parallel, run};
use stack_config::{Controller, WheelchairConfig};
use stack_mpc::MpcError;

/// One controller's results over the grid.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ControllerRow {
    /// Controller.
    pub controller: Controller,
    /// Horizon used.
    pub horizon: usize,
    /// The minimax controllers' `mpc.minimax.disturbance_scale` (none for the nominal MPC, which
    /// has no disturbance bound).
    pub disturbance_scale: Option<f64>,
    /// Worst tracking cost (integral of |x - r|_Q^2) over the grid.
    pub worst_tracking_cost: f64,
    /// Mean tracking cost over the grid.
    pub mean_tracking_cost: f64,
    /// Smallest obstacle clearance over the grid, m.
    pub min_clearance_m: f64,
    /// Grid points with at least one collision.
    pub colliding_cases: usize,
    /// Largest |u_i| applied, N m.
    pub max_abs_input_nm: f64,
    /// Worst input cost sum |u|_R^2 over the grid.
    pub worst_input_cost: f64,
    /// Solves that failed, summed over the grid.
    pub solve_failures: u32,
    /// The (l, c, report) of every grid point.
    #[serde(skip)]
    pub cases: Vec<(f64, f64, ScenarioReport)>,
}

/// The (l, c) grid: `n` x `n` points over the box, corners and (for odd n) the centre included.
pub fn grid(l: [f64; 2], c: [f64; 2], n: usize) -> Vec<(f64, f64)> {
    let at = |r: [f64; 2], i: usize| r[0] + (r[1] - r[0]) * i as f64 / (n - 1).max(1) as f64;
    (0..n)
        .flat_map(|i| (0..n).map(move |j| (at(l, i), at(c, j))))
        .collect()
}

/// Runs `controller` (with `horizon`) over the grid, the grid points in parallel on all cores.
pub fn study(
    cfg: &WheelchairConfig,
    controller: Controller,
    horizon: usize,
    points: &[(f64, f64)],
    duration_s: f64,
    progress: Progress,
) -> Result<ControllerRow, MpcError> {
    study_on(
        cfg,
        controller,
        horizon,
        points,
        duration_s,
        parallel::workers(),
        progress,
    )
}

/// Called as each case ends (in any order): (l, c), its report, its wall time in s.
pub type Progress<'a> = &'a (dyn Fn(f64, f64, &ScenarioReport, f64) + Sync);

/// [`study`] on `workers` threads (the result does not depend on them).
pub fn study_on(
    cfg: &WheelchairConfig,
    controller: Controller,
    horizon: usize,
    points: &[(f64, f64)],
    duration_s: f64,
    workers: usize,
    progress: Progress,
) -> Result<ControllerRow, MpcError> {
    let mut base = cfg.clone();
    base.mpc.controller = controller;
    base.mpc.horizon = horizon;
    let cases = parallel::map(points, workers, |&(l, f)| {
        let mut c = base.clone();
        c.plant.true_half_track_m = l;
        c.plant.true_friction = f;
        let started = std::time::Instant::now();
        let r = run(&c, duration_s, false)?;
        progress(l, f, &r, started.elapsed().as_secs_f64());
        Ok((l, f, r))
    })
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    let fold = |f: &dyn Fn(&ScenarioReport) -> f64, init: f64, op: fn(f64, f64) -> f64| {
        cases.iter().map(|(_, _, r)| f(r)).fold(init, op)
    };
    Ok(ControllerRow {
        controller,
        horizon,
        disturbance_scale: match controller {
            Controller::Nominal => None,
            _ => cfg.mpc.minimax.map(|m| m.disturbance_scale),
        },
        worst_tracking_cost: fold(&|r| r.tracking_cost_integral, 0.0, f64::max),
        mean_tracking_cost: fold(&|r| r.tracking_cost_integral, 0.0, |a, b| a + b)
            / cases.len().max(1) as f64,
        min_clearance_m: fold(
            &|r| r.min_clearance_m.unwrap_or(f64::INFINITY),
            f64::INFINITY,
            f64::min,
        ),
        colliding_cases: cases.iter().filter(|(_, _, r)| r.collisions > 0).count(),
        max_abs_input_nm: fold(&|r| r.max_abs_input_nm, 0.0, f64::max),
        worst_input_cost: fold(&|r| r.input_cost, 0.0, f64::max),
        solve_failures: cases.iter().map(|(_, _, r)| r.solve_failures).sum(),
        cases,
    })
}

/// Rows as a Markdown table.
/// With `scale_column`, a column of each row's disturbance scale (`stack robust-study
/// --disturbance-scale`).
pub fn table(rows: &[ControllerRow], points: usize, scale_column: bool) -> String {
    let (head, rule, scale) = if scale_column {
        (" disturbance scale |", "---|", true)
    } else {
        ("", "", false)
    };
    let mut s = format!(
        "| controller | N |{head} worst J over {points} (l, c) | mean J | min clearance (m) | cases with a collision | max \\|u\\| (N m) | worst input cost | failed solves |\n|---|---|{rule}---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let cell = match (scale, r.disturbance_scale) {
            (false, _) => String::new(),
            (true, Some(x)) => format!(" {x} |"),
            (true, None) => " - |".to_string(),
        };
        s += &format!(
            "| {:?} | {} |{cell} {:.2} | {:.2} | {:.3} | {} | {:.1} | {:.1} | {} |\n",
            r.controller,
            r.horizon,
            r.worst_tracking_cost,
            r.mean_tracking_cost,
            r.min_clearance_m,
            r.colliding_cases,
            r.max_abs_input_nm,
            r.worst_input_cost,
            r.solve_failures
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_has_corners_and_centre() {
        let g = grid([0.08, 0.12], [0.03, 0.07], 5);
        assert_eq!(g.len(), 25);
        for p in [
            (0.08, 0.03),
            (0.12, 0.07),
            (0.08, 0.07),
            (0.12, 0.03),
            (0.10, 0.05),
        ] {
            assert!(
                g.iter()
                    .any(|q| (q.0 - p.0).abs() < 1e-12 && (q.1 - p.1).abs() < 1e-12),
                "{p:?}"
            );
        }
    }

    /// The grid points in parallel give the serial run's reports exactly, in the grid's order.
    #[test]
    fn parallel_cases_equal_serial_ones() {
        let cfg = stack_config::default_wheelchair();
        let pts = grid([0.08, 0.12], [0.03, 0.07], 2);
        let seen = std::sync::atomic::AtomicUsize::new(0);
        let count = |_: f64, _: f64, _: &ScenarioReport, _: f64| {
            seen.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let serial = study_on(&cfg, Controller::Nominal, 10, &pts, 4.0, 1, &count).unwrap();
        let parallel = study_on(&cfg, Controller::Nominal, 10, &pts, 4.0, 3, &count).unwrap();
        assert_eq!(
            seen.into_inner(),
            2 * pts.len(),
            "one progress call per case"
        );
        assert_eq!(serial.cases, parallel.cases);
        let order: Vec<(f64, f64)> = parallel.cases.iter().map(|(l, c, _)| (*l, *c)).collect();
        assert_eq!(order, pts);
    }

    #[test]
    fn both_controllers_run_over_the_corners() {
        let cfg = stack_config::default_wheelchair();
        let pts = grid([0.08, 0.12], [0.03, 0.07], 2);
        for ctl in [Controller::Nominal, Controller::MinimaxRt] {
            let row = study(&cfg, ctl, 10, &pts, 10.0, &|_, _, _, _| {}).unwrap();
            assert_eq!(row.cases.len(), 4);
            assert_eq!(row.solve_failures, 0, "{ctl:?}");
            assert!(row.max_abs_input_nm <= cfg.mpc.u_max_nm + 1e-9);
            assert!(row.worst_tracking_cost.is_finite() && row.worst_tracking_cost > 0.0);
        }
    }
}
