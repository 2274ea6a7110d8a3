//! `stack fault`: the command's argument checks and output around [`crate::fault`].

use crate::fault::{self, FaultKind, Plan, RunOptions, matrix};
use stack_config::WheelchairConfig;
use std::path::PathBuf;

/// Arguments shared by one run and the matrix.
pub struct Common {
    pub config: Option<PathBuf>,
    pub duration: f64,
    pub seed: u64,
    pub for_s: f64,
    pub window: Option<String>,
    pub logs: Option<PathBuf>,
    pub instance: Option<String>,
    pub ipc_root: Option<String>,
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!(
            "{key}: expected a number in [{lo}, {hi}], found {v}"
        ))
    }
}

impl Common {
    fn window(&self, cfg: &WheelchairConfig) -> Result<(f64, f64), String> {
        let w = match &self.window {
            None => matrix::evasion_window(cfg),
            Some(s) => {
                let bad = || format!("--window {s}: expected A,B in scenario seconds, A <= B");
                let (a, b) = s.split_once(',').ok_or_else(bad)?;
                let a: f64 = a.trim().parse().map_err(|_| bad())?;
                let b: f64 = b.trim().parse().map_err(|_| bad())?;
                if !(a.is_finite() && b.is_finite() && 0.0 <= a && a <= b) {
                    return Err(bad());
                }
                (a, b)
            }
        };
        if w.1 >= self.duration {
            return Err(format!(
                "--window: the faults ({:.1}-{:.1} s) must fall inside the run (--duration {} s)",
                w.0, w.1, self.duration
            ));
        }
        Ok(w)
    }

    fn check(&self) -> Result<(), String> {
        in_range("--duration", self.duration, 1.0, 3600.0)?;
        in_range("--for", self.for_s, 0.0, 3600.0)?;
        Ok(())
    }

    fn logs(&self, instance: &str) -> PathBuf {
        self.logs
            .clone()
            .unwrap_or_else(|| std::env::temp_dir().join(format!("stack-fault-{instance}")))
    }
}

/// One run.
pub fn single(
    cfg: &WheelchairConfig,
    c: Common,
    process: Option<String>,
    fault_name: Option<String>,
    at: Option<f64>,
    summary_json: Option<PathBuf>,
) -> Result<i32, String> {
    c.check()?;
    let process = process.ok_or("--process: required without --matrix")?;
    let fault = FaultKind::parse(&fault_name.ok_or("--fault: required without --matrix")?)?;
    // The victim and the fault are checked before a time is drawn for them.
    fault::check_plan(
        cfg,
        &Plan {
            process: process.clone(),
            fault,
            at_s: 0.0,
            for_s: c.for_s,
        },
    )?;
    let at_s = match at {
        Some(a) => in_range("--at", a, 0.0, c.duration - 0.5)?,
        None => {
            let o = matrix_options(
                cfg,
                &c,
                1,
                1,
                vec![format!("{process}:{}", fault.name())],
                3000,
            )?;
            matrix::cells(cfg, &o)
                .first()
                .map(|p| p.at_s)
                .ok_or_else(|| format!("--fault {}: does not apply to {process}", fault.name()))?
        }
    };
    let plan = Plan {
        process,
        fault,
        at_s,
        for_s: c.for_s,
    };
    fault::check_plan(cfg, &plan)?;
    // A summary that cannot be written is reported now, not after the run.
    if let Some(p) = &summary_json {
        crate::output::check_writable("--summary-json", p)?;
    }
    let instance = c.instance.clone().unwrap_or_else(fault::instance_base);
    let logs = c.logs(&instance);
    std::fs::create_dir_all(&logs)
        .map_err(|e| format!("--logs {}: cannot create: {e}", logs.display()))?;
    let opts = RunOptions {
        config_path: c.config.clone(),
        duration_s: c.duration,
        root: fault::root_of(cfg, c.ipc_root.clone()),
        log: logs.join(format!("{instance}.log")),
        instance,
    };
    let outcome = fault::run_one(cfg, &plan, &opts)?;
    fault::print(&outcome);
    if let Some(p) = &summary_json {
        let json = serde_json::to_string_pretty(&outcome).map_err(|e| e.to_string())?;
        crate::output::write_atomic("--summary-json", p, json.as_bytes())?;
    }
    Ok(if outcome.verdict.safe { 0 } else { 1 })
}

fn matrix_options(
    cfg: &WheelchairConfig,
    c: &Common,
    seeds: u32,
    jobs: usize,
    only: Vec<String>,
    stop_ms: u64,
) -> Result<matrix::Options, String> {
    if !(1..=100).contains(&seeds) {
        return Err(format!("--seeds: expected 1 to 100, found {seeds}"));
    }
    if !(1..=16).contains(&jobs) {
        return Err(format!("--jobs: expected 1 to 16, found {jobs}"));
    }
    FaultKind::parse(&format!("stop:{stop_ms}")).map_err(|e| e.replace("--fault", "--stop-ms"))?;
    let instance = c.instance.clone().unwrap_or_else(fault::instance_base);
    Ok(matrix::Options {
        seeds,
        seed: c.seed,
        jobs,
        window: c.window(cfg)?,
        duration_s: c.duration,
        stop_ms,
        for_s: c.for_s,
        only,
        root: fault::root_of(cfg, c.ipc_root.clone()),
        logs: c.logs(&instance),
        instance,
        config_path: c.config.clone(),
    })
}

/// The matrix.
pub fn matrix(
    cfg: &WheelchairConfig,
    c: Common,
    seeds: u32,
    jobs: usize,
    only: Vec<String>,
    stop_ms: u64,
    json: Option<PathBuf>,
) -> Result<i32, String> {
    c.check()?;
    let o = matrix_options(cfg, &c, seeds, jobs, only, stop_ms)?;
    if let Some(p) = &json {
        crate::output::check_writable("--json", p)?;
    }
    let report = matrix::run(cfg, &o)?;
    println!("{}", report.markdown(cfg, stop_ms));
    let unsafe_runs = report.runs.iter().filter(|r| r.word() != "SAFE").count();
    println!(
        "\n{} runs, {} SAFE, {} not SAFE, {:.0} s; logs in {}",
        report.runs.len(),
        report.runs.len() - unsafe_runs,
        unsafe_runs,
        report.wall_s,
        o.logs.display()
    );
    if let Some(p) = &json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        crate::output::write_atomic("--json", p, text.as_bytes())?;
    }
    Ok(if report.all_safe() { 0 } else { 1 })
}
