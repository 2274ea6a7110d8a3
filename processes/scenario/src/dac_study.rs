//! The adaptive DAC study (seed 000 §5's motivation, measured): the same manoeuvre with DAC order
//! sets [0], [0, 1], [0, 1, 2] (and the fixed orders [1], [2]), for each boundary rule; tracking
//! cost and input smoothness as a table, and figures of the sampling functions and of u(t).

use crate::svg::{Series, line_plot};
use crate::{ScenarioReport, run};
use stack_config::{Boundary, Controller, WheelchairConfig};
use stack_mpc::MpcError;

/// One row of the study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// Controller name.
    pub controller: String,
    /// Candidate orders.
    pub orders: Vec<u8>,
    /// Boundary rule.
    pub boundary: Boundary,
    /// The run's report.
    pub report: ScenarioReport,
}

/// The order sets compared.
pub const ORDER_SETS: [&[u8]; 5] = [&[0], &[0, 1], &[0, 1, 2], &[1], &[2]];

/// Runs the study on `cfg` for `duration_s`, for the nominal and the minimax-rt MPC (the latter
/// only when the config has its `[mpc.minimax]` table); the rows run in parallel on all cores.
pub fn study(cfg: &WheelchairConfig, duration_s: f64) -> Result<Vec<Row>, MpcError> {
    study_on(cfg, duration_s, crate::parallel::workers())
}

/// [`study`] on `workers` threads (the result does not depend on them).
pub fn study_on(
    cfg: &WheelchairConfig,
    duration_s: f64,
    workers: usize,
) -> Result<Vec<Row>, MpcError> {
    let controllers: &[Controller] = if cfg.mpc.minimax.is_some() {
        &[Controller::Nominal, Controller::MinimaxRt]
    } else {
        &[Controller::Nominal]
    };
    let mut cases = Vec::new();
    for &controller in controllers {
        for boundary in [Boundary::Continuous, Boundary::Fresh] {
            for orders in ORDER_SETS {
                cases.push((controller, boundary, orders));
            }
        }
    }
    crate::parallel::map(&cases, workers, |&(controller, boundary, orders)| {
        let mut c = cfg.clone();
        c.mpc.controller = controller;
        c.dac.orders = orders.to_vec();
        c.dac.boundary = boundary;
        let report = run(&c, duration_s, true)?;
        Ok(Row {
            controller: format!("{controller:?}"),
            orders: orders.to_vec(),
            boundary,
            report,
        })
    })
    .into_iter()
    .collect()
}

/// The study as a Markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| controller | boundary | orders | J (integral of \\|x-r\\|²_Q) | input total variation (N m) | peak \\|du/dt\\| (N m/s) | peak jerk (m/s³) | intervals m=0/1/2 | min clearance (m) | collisions |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let p = &r.report;
        s += &format!(
            "| {} | {:?} | {:?} | {:.2} | {:.1} | {:.0} | {:.1} | {}/{}/{} | {:.3} | {} |\n",
            r.controller,
            r.boundary,
            r.orders,
            p.tracking_cost_integral,
            p.input_total_variation_nm,
            p.peak_input_rate_nmps,
            p.peak_jerk_mps3,
            p.dac_order_counts[0],
            p.dac_order_counts[1],
            p.dac_order_counts[2],
            p.min_clearance_m.unwrap_or(f64::NAN),
            p.collisions
        );
    }
    s
}

const COLOURS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

/// Figure: the sampling functions psi_m(t), m = 0, 1, 2 (cf. seed Fig. 5).
pub fn sampling_functions_svg() -> String {
    let series: Vec<Series> = (0..3u8)
        .map(|m| Series {
            label: format!("m = {m}"),
            points: (0..=800)
                .map(|i| -2.0 + 4.0 * i as f64 / 800.0)
                .map(|t| (t, stack_dac::sampling::psi(m, t)))
                .collect(),
            colour: COLOURS[m as usize],
        })
        .collect();
    line_plot(
        "Sampling functions of the adaptive DAC",
        "t (sampling intervals)",
        "psi_m(t)",
        &series,
    )
}

/// Figure: u_r(t) over a few MPC intervals in closed loop for each row selected by `pick`
/// (cf. seed Fig. 6), between `t0` and `t1`.
pub fn input_waveform_svg(rows: &[&Row], t0: f64, t1: f64, title: &str) -> String {
    let series: Vec<Series> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| Series {
            label: format!("orders {:?} ({:?})", r.orders, r.boundary),
            points: r
                .report
                .output
                .iter()
                .filter(|(t, _, _)| (t0..=t1).contains(t))
                .map(|(t, u, _)| (*t, u[0]))
                .collect(),
            colour: COLOURS[i % COLOURS.len()],
        })
        .collect();
    line_plot(title, "t (s)", "u_r (N m)", &series)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn higher_orders_are_smoother_than_the_staircase() {
        let cfg = stack_config::default_wheelchair();
        let rows = study(&cfg, 8.0).unwrap();
        let find = |o: &[u8], b: Boundary| {
            rows.iter()
                .find(|r| r.orders == o && r.boundary == b)
                .unwrap()
        };
        let stair = &find(&[0], Boundary::Continuous).report;
        let hat = &find(&[1], Boundary::Continuous).report;
        // The staircase jumps by whole samples each interval; m = 1 with continuous boundaries ramps.
        assert!(
            hat.peak_input_rate_nmps < 0.2 * stair.peak_input_rate_nmps,
            "{} vs {}",
            hat.peak_input_rate_nmps,
            stair.peak_input_rate_nmps
        );
        assert!(hat.peak_jerk_mps3 < 0.2 * stair.peak_jerk_mps3);
        let adaptive = &find(&[0, 1, 2], Boundary::Continuous).report;
        assert_eq!(
            adaptive.dac_order_counts.iter().sum::<u64>(),
            80,
            "one selection per MPC interval"
        );
        let t = table(&rows);
        assert_eq!(t.lines().count(), 2 + rows.len());
        let svg = input_waveform_svg(&[&rows[0], &rows[3]], 2.9, 3.5, "u");
        assert!(svg.starts_with("<svg") && svg.contains("polyline"));
    }
}
