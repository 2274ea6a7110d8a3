//! `stack sweep`: the scenario runner over a grid of config keys (cases in parallel, a progress
//! bar on a terminal), writing `sweep.csv`, `sweep.md` and the figures; and `stack figures`,
//! seed 000 Figs. 7-10 on this model as four such sweeps.

use stack_config::{Controller, WheelchairConfig};
use stack_scenario::sweep::{self, Case, Plan};
use stack_scenario::{parallel, sweep_figures};
use std::path::Path;

/// `nominal`, `minimax-rt`, `minimax-exact` (comma-separated).
pub fn parse_controllers(list: &[String]) -> Result<Vec<Controller>, String> {
    list.iter()
        .map(|c| match c.trim() {
            "nominal" => Ok(Controller::Nominal),
            "minimax-rt" => Ok(Controller::MinimaxRt),
            "minimax-exact" => Ok(Controller::MinimaxExact),
            other => Err(format!(
                "--controller: expected nominal, minimax-rt or minimax-exact, found {other:?}"
            )),
        })
        .collect()
}

/// Runs a plan with a progress bar on stderr (drawn only on a terminal).
fn run_with_progress(plan: &Plan, what: &str, d: f64, jobs: usize) -> Result<Vec<Case>, String> {
    let total = plan.cases.len() * plan.controllers.len();
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(total as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{prefix} [{bar:30}] {pos}/{len} runs, {elapsed} elapsed, ~{eta} left",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(what.to_string());
    let started = std::time::Instant::now();
    let cases = plan.run(d, jobs, &|| bar.inc(1)).map_err(|e| e.to_string());
    bar.finish_and_clear();
    eprintln!(
        "stack: {what}: {total} runs of {d} s on {jobs} threads in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    cases
}

fn write(out: &Path, name: &str, text: &str) -> Result<(), String> {
    std::fs::write(out.join(name), text)
        .map_err(|e| format!("--out {}: cannot write: {e}", out.join(name).display()))
}

/// The options of one sweep.
pub struct Options {
    /// `--grid`.
    pub grid: String,
    /// `--set`.
    pub sets: Vec<String>,
    /// `--controller`.
    pub controllers: Vec<String>,
    /// Seconds per run.
    pub duration_s: f64,
    /// `--out`.
    pub out: std::path::PathBuf,
    /// `--jobs` (0: all cores).
    pub jobs: usize,
}

fn jobs_of(j: usize) -> usize {
    if j == 0 { parallel::workers() } else { j }
}

/// `stack sweep`.
pub fn run(cfg: &WheelchairConfig, file: &str, o: Options) -> Result<i32, String> {
    let axes = sweep::parse_grid(&o.grid).map_err(|e| e.to_string())?;
    let sets = o
        .sets
        .iter()
        .map(|s| sweep::parse_set(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let controllers = parse_controllers(&o.controllers)?;
    let plan = Plan::new(cfg, file, axes, &sets, controllers).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&o.out)
        .map_err(|e| format!("--out {}: cannot create: {e}", o.out.display()))?;
    let cases = run_with_progress(&plan, "sweep", o.duration_s, jobs_of(o.jobs))?;
    let summary = sweep::summary_table(&sweep::summarise(&plan.axes, &cases));
    let md = format!(
        "# stack sweep\n\nConfig `{file}`, grid `{}`{}, {} s per run.\n\n## Per controller and geometry\n\n{summary}\n## Every case\n\n{}",
        o.grid,
        if o.sets.is_empty() {
            String::new()
        } else {
            format!(", `--set {}`", o.sets.join(" --set "))
        },
        o.duration_s,
        sweep::cases_table(&plan.axes, &cases)
    );
    write(&o.out, "sweep.md", &md)?;
    write(&o.out, "sweep.csv", &sweep::csv(&plan.axes, &cases))?;
    sweep_figures::trajectories(
        "C.G. trajectories over the grid",
        &plan.axes,
        &cases,
        &plan.controllers,
    )
    .save(&o.out, "sweep_trajectories")
    .map_err(|e| e.to_string())?;
    sweep_figures::clearance(
        "minimum clearance over the grid",
        &plan.axes,
        &cases,
        &plan.controllers,
    )
    .save(&o.out, "sweep_clearance")
    .map_err(|e| e.to_string())?;
    print!("{summary}");
    eprintln!(
        "stack: wrote {0}/sweep.md, {0}/sweep.csv, {0}/sweep_trajectories.svg/.png, {0}/sweep_clearance.svg/.png",
        o.out.display()
    );
    Ok(0)
}

/// One geometry of `stack figures`: the seed's figure it stands for and the overrides that make it.
pub struct Geometry {
    /// File stem (`fig7`).
    pub stem: &'static str,
    /// What it is.
    pub title: &'static str,
    /// `--set` overrides on the config.
    pub sets: &'static [&'static str],
}

/// Seed 000 Figs. 7-10 on this model. The seed's system has no guard, so the guard is off in
/// all four (the comparison is of the controllers alone); the geometries are the ones the
/// sweep of obstacle size, lateral offset and decision time found (docs/studies/figures.md).
pub const GEOMETRIES: [Geometry; 4] = [
    Geometry {
        stem: "fig7",
        title: "Fig. 7: one obstacle, r = 0.4 m (the default scenario)",
        sets: &["guard.enabled=false"],
    },
    Geometry {
        stem: "fig8",
        title: "Fig. 8: one larger obstacle, r = 0.95 m",
        sets: &["guard.enabled=false", "world.obstacles.0.radius_m=0.95"],
    },
    Geometry {
        stem: "fig9",
        title: "Fig. 9: two obstacles, the second beside the return path",
        sets: &[
            "guard.enabled=false",
            "world.obstacles.1={x_m = 10.0, y_m = -1.0, radius_m = 0.5, appear_at_s = 2.5}",
        ],
    },
    Geometry {
        stem: "fig10",
        title: "Fig. 10: two obstacles, the first larger (r = 0.95 m)",
        sets: &[
            "guard.enabled=false",
            "world.obstacles.0.radius_m=0.95",
            "world.obstacles.1={x_m = 10.0, y_m = -1.0, radius_m = 0.5, appear_at_s = 2.5}",
        ],
    },
];

/// `stack figures`: the four geometries over the (l, c) box, nominal and minimax-rt side by side.
pub fn figures(
    cfg: &WheelchairConfig,
    file: &str,
    n: usize,
    d: f64,
    out: &Path,
    jobs: usize,
) -> Result<i32, String> {
    if !(2..=11).contains(&n) {
        return Err(format!(
            "--grid: expected 2..=11 points per axis, found {n}"
        ));
    }
    if !(d.is_finite() && d > 0.0) {
        return Err(format!("--duration: expected a number > 0, found {d}"));
    }
    let mm = cfg
        .mpc
        .minimax
        .ok_or("the config has no [mpc.minimax] table (the robust controllers need it)")?;
    let grid = format!(
        "l={}:{}:{n},c={}:{}:{n}",
        mm.half_track_range_m[0],
        mm.half_track_range_m[1],
        mm.friction_range[0],
        mm.friction_range[1]
    );
    std::fs::create_dir_all(out)
        .map_err(|e| format!("--out {}: cannot create: {e}", out.display()))?;
    let controllers = vec![Controller::Nominal, Controller::MinimaxRt];
    let mut table = String::from(
        "| figure | geometry | controller | cases | cases with a collision | min clearance (m) | worst J |\n|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::new();
    for g in &GEOMETRIES {
        let sets = g
            .sets
            .iter()
            .map(|s| sweep::parse_set(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let plan = Plan::new(
            cfg,
            file,
            sweep::parse_grid(&grid).map_err(|e| e.to_string())?,
            &sets,
            controllers.clone(),
        )
        .map_err(|e| e.to_string())?;
        let cases = run_with_progress(&plan, g.stem, d, jobs_of(jobs))?;
        sweep_figures::trajectories(g.title, &plan.axes, &cases, &controllers)
            .save(out, g.stem)
            .map_err(|e| e.to_string())?;
        for s in sweep::summarise(&plan.axes, &cases) {
            table += &format!(
                "| {} | {} | {:?} | {} | {} | {} | {:.2} |\n",
                g.stem,
                g.sets
                    .iter()
                    .filter(|s| !s.starts_with("guard"))
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("; "),
                s.controller,
                s.cases,
                s.colliding,
                if s.min_clearance_m.is_finite() {
                    format!("{:.3}", s.min_clearance_m)
                } else {
                    "-".into()
                },
                s.worst_tracking
            );
        }
        let c = sweep::csv(&plan.axes, &cases);
        if csv.is_empty() {
            csv = format!("figure,{}", c.lines().next().unwrap_or(""));
            csv.push('\n');
        }
        for line in c.lines().skip(1) {
            csv += &format!("{},{line}\n", g.stem);
        }
    }
    write(out, "figures.md", &table)?;
    write(out, "figures.csv", &csv)?;
    print!("{table}");
    eprintln!(
        "stack: wrote {0}/fig7..fig10 .svg/.png, {0}/figures.md, {0}/figures.csv",
        out.display()
    );
    Ok(0)
}
