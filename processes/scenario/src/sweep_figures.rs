//! The sweep's figures, in the manner of seed 000 Figs. 7-10: per controller, the C.G.
//! trajectories of the case nearest to an obstacle (red) and furthest from it (blue) over the
//! grid, every other case in light grey, the obstacles, and a cross where a case collided
//! (at its closest approach); and the minimum clearance against the first grid axis.

use crate::sweep::{Axis, Case};
use stack_config::Controller;
use stack_plot::{Chart, Colour, Figure, Shape};

/// The nearest and the furthest case of `controller` (by minimum clearance).
pub fn extremes(cases: &[Case], controller: Controller) -> Option<(&Case, &Case)> {
    let mine = cases.iter().filter(|c| c.controller == controller);
    let nearest = mine
        .clone()
        .min_by(|a, b| a.clearance().total_cmp(&b.clearance()))?;
    let furthest = mine.max_by(|a, b| a.clearance().total_cmp(&b.clearance()))?;
    Some((nearest, furthest))
}

fn label(axes: &[Axis], c: &Case) -> String {
    let parts: Vec<String> = axes
        .iter()
        .zip(&c.values)
        .map(|(a, v)| {
            let k = crate::sweep::ALIASES
                .iter()
                .find(|(_, k)| *k == a.key)
                .map_or(a.key.rsplit('.').next().unwrap_or(&a.key), |(s, _)| s);
            format!("{k} = {v:.3}")
        })
        .collect();
    parts.join(", ")
}

fn path(c: &Case) -> Vec<(f64, f64)> {
    c.trace.iter().map(|s| (s.state[2], s.state[3])).collect()
}

/// One panel per controller: the trajectories over the grid with the nearest and furthest.
pub fn trajectories(
    title: &str,
    axes: &[Axis],
    cases: &[Case],
    controllers: &[Controller],
) -> Figure {
    let mut panels = Vec::new();
    for &ctl in controllers {
        let mine: Vec<&Case> = cases.iter().filter(|c| c.controller == ctl).collect();
        let colliding = mine.iter().filter(|c| c.report.collisions > 0).count();
        let mut chart = Chart::new(
            &format!(
                "{ctl:?}: {} cases, {colliding} with a collision",
                mine.len()
            ),
            "x (m)",
            "y (m)",
        );
        chart.equal_axes = true;
        if let Some(first) = mine.first() {
            for (i, &(x, y, r)) in first.obstacles.iter().enumerate() {
                let name = if i == 0 { "obstacle" } else { "" };
                chart = chart.circle(name, Colour::GREY, (x, y), r);
                // Where the C.G. may not go: the obstacle grown by the chair's radius.
                chart.circles.push(stack_plot::Circle {
                    label: if i == 0 {
                        format!(
                            "+ chair radius {:.2} m (C.G. inside = collision)",
                            first.chair_radius_m
                        )
                    } else {
                        String::new()
                    },
                    centre: (x, y),
                    radius: r + first.chair_radius_m,
                    colour: Colour::GREY,
                    filled: false,
                });
            }
        }
        for c in &mine {
            chart = chart.line("", Colour(210, 210, 210), path(c));
        }
        if let Some((near, far)) = extremes(cases, ctl) {
            chart = chart
                .line(
                    &format!(
                        "nearest ({}), clearance {:.2} m",
                        label(axes, near),
                        near.clearance()
                    ),
                    Colour::RED,
                    path(near),
                )
                .line(
                    &format!(
                        "furthest ({}), clearance {:.2} m",
                        label(axes, far),
                        far.clearance()
                    ),
                    Colour::BLUE,
                    path(far),
                );
        }
        let hits: Vec<(f64, f64)> = mine
            .iter()
            .filter(|c| c.report.collisions > 0)
            .filter_map(|c| c.closest_point())
            .collect();
        if !hits.is_empty() {
            chart = chart.markers("collision", Colour::BLACK, Shape::Cross, hits);
        }
        panels.push(chart);
    }
    let mut f = Figure::new(title, panels, controllers.len().max(1));
    f.panel_size = (720, 420);
    f
}

/// Minimum clearance against the first axis, one line per controller and value of the second.
pub fn clearance(title: &str, axes: &[Axis], cases: &[Case], controllers: &[Controller]) -> Figure {
    let first = axes.first().map_or("case".to_string(), |a| a.key.clone());
    let mut chart = Chart::new(title, &first, "min clearance (m)");
    let seconds: Vec<f64> = axes.get(1).map_or(vec![f64::NAN], Axis::values);
    let mut k = 0;
    for &ctl in controllers {
        for s in &seconds {
            let pts: Vec<(f64, f64)> = cases
                .iter()
                .filter(|c| c.controller == ctl)
                .filter(|c| s.is_nan() || c.values.get(1) == Some(s))
                .map(|c| (c.values[0], c.clearance()))
                .collect();
            let name = match axes.get(1) {
                Some(a) => format!(
                    "{ctl:?}, {} = {s:.3}",
                    a.key.rsplit('.').next().unwrap_or("")
                ),
                None => format!("{ctl:?}"),
            };
            chart = chart.line(&name, Colour::PALETTE[k % Colour::PALETTE.len()], pts);
            k += 1;
        }
    }
    chart = chart.line("contact", Colour::BLACK, {
        let a = axes.first();
        a.map_or(vec![], |a| vec![(a.lo, 0.0), (a.hi, 0.0)])
    });
    Figure::new("", vec![chart], 1)
}
