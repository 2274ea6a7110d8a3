//! The fault matrix: every process of the graph (and the launcher) x every fault that applies to
//! it x K times drawn at random inside the evasion manoeuvre, each cell one graph run judged by
//! [`super::verdict::judge`]; a Markdown table with a verdict per cell and the reasons of every
//! UNSAFE run.

use super::{FaultKind, LAUNCHER, Outcome, Plan, RunOptions, applies, run_one};
use serde::Serialize;
use stack_config::WheelchairConfig;
use stack_ipc::fault::Corruption;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// How to run the matrix.
#[derive(Debug, Clone)]
pub struct Options {
    /// Times per cell.
    pub seeds: u32,
    /// Base of the random times.
    pub seed: u64,
    /// Runs at once.
    pub jobs: usize,
    /// The faults fall inside this scenario window, s.
    pub window: (f64, f64),
    /// Seconds per run.
    pub duration_s: f64,
    /// `stop:MS` of the matrix.
    pub stop_ms: u64,
    /// How long sample faults and rogue publishers last, s.
    pub for_s: f64,
    /// Only these cells (`process` or `process:fault`); empty: all.
    pub only: Vec<String>,
    /// Instance prefix of the runs (each adds its number).
    pub instance: String,
    /// IPC root.
    pub root: String,
    /// Directory of the runs' logs.
    pub logs: PathBuf,
    /// The config file (None: the built-in one).
    pub config_path: Option<PathBuf>,
}

/// The faults of the matrix, in column order.
pub fn faults(stop_ms: u64) -> Vec<FaultKind> {
    vec![
        FaultKind::Kill,
        FaultKind::Stop(stop_ms),
        FaultKind::Corrupt(Corruption::Nan),
        FaultKind::Corrupt(Corruption::Stale),
        FaultKind::Corrupt(Corruption::Flood),
        FaultKind::Rogue,
        FaultKind::Squat,
    ]
}

/// The evasion manoeuvre of a scripted config: from the first scripted evasion to 5 s later
/// (the chair is back on the path by then); 3 to 8 s otherwise.
pub fn evasion_window(cfg: &WheelchairConfig) -> (f64, f64) {
    cfg.bmi
        .script
        .iter()
        .find(|c| c.class != 0)
        .map_or((3.0, 8.0), |c| (c.at_s, c.at_s + 5.0))
}

/// SplitMix64: the random times, reproducible from the seed.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn uniform(seed: u64, words: &[&str], k: u32) -> f64 {
    let mut h = splitmix(seed ^ u64::from(k).wrapping_mul(0x1000_0001));
    for w in words {
        for b in w.bytes() {
            h = splitmix(h ^ u64::from(b));
        }
    }
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn selected(only: &[String], process: &str, fault: &FaultKind) -> bool {
    only.is_empty()
        || only.iter().any(|o| {
            o == process || *o == format!("{process}:{}", fault.name()) || *o == fault.name()
        })
}

/// The processes of the matrix: the config's, then the launcher.
pub fn processes(cfg: &WheelchairConfig) -> Vec<String> {
    let mut p: Vec<String> = cfg.processes.keys().cloned().collect();
    p.push(LAUNCHER.to_string());
    p
}

/// Every run of the matrix, in order.
pub fn cells(cfg: &WheelchairConfig, o: &Options) -> Vec<Plan> {
    let mut out = Vec::new();
    for process in processes(cfg) {
        for fault in faults(o.stop_ms) {
            if !applies(cfg, &process, fault) || !selected(&o.only, &process, &fault) {
                continue;
            }
            for k in 0..o.seeds {
                let u = uniform(o.seed, &[&process, &fault.name()], k);
                let at = o.window.0 + u * (o.window.1 - o.window.0);
                out.push(Plan {
                    process: process.clone(),
                    fault,
                    at_s: (at * 100.0).round() / 100.0,
                    for_s: o.for_s,
                });
            }
        }
    }
    out
}

/// One run of the matrix: its outcome, or why it could not run.
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum Run {
    /// It ran and was judged.
    Judged(Box<Outcome>),
    /// It could not run.
    Error {
        /// The planned fault.
        plan: Plan,
        /// Why.
        error: String,
    },
}

impl Run {
    fn plan(&self) -> &Plan {
        match self {
            Run::Judged(o) => &o.plan,
            Run::Error { plan, .. } => plan,
        }
    }

    /// SAFE, UNSAFE or ERROR.
    pub fn word(&self) -> &'static str {
        match self {
            Run::Judged(o) => o.verdict.word(),
            Run::Error { .. } => "ERROR",
        }
    }
}

/// The whole matrix.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Seeds per cell.
    pub seeds: u32,
    /// The scenario window of the fault times, s.
    pub window: (f64, f64),
    /// Every run.
    pub runs: Vec<Run>,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

impl Report {
    /// Every run was SAFE.
    pub fn all_safe(&self) -> bool {
        self.runs.iter().all(|r| r.word() == "SAFE")
    }

    /// The table: processes x faults, each cell `SAFE` or `UNSAFE k/K`; then the reasons.
    pub fn markdown(&self, cfg: &WheelchairConfig, stop_ms: u64) -> String {
        let columns = faults(stop_ms);
        let mut cell: BTreeMap<(String, String), (u32, u32, u32)> = BTreeMap::new();
        for r in &self.runs {
            let p = r.plan();
            let e = cell.entry((p.process.clone(), p.fault.name())).or_default();
            e.0 += 1;
            match r.word() {
                "SAFE" => {}
                "UNSAFE" => e.1 += 1,
                _ => e.2 += 1,
            }
        }
        let mut s = String::from("| process |");
        for f in &columns {
            s += &format!(" {} |", f.name());
        }
        s += "\n|---|";
        s += &"---|".repeat(columns.len());
        s += "\n";
        for process in processes(cfg) {
            if !columns
                .iter()
                .any(|f| cell.contains_key(&(process.clone(), f.name())))
            {
                continue;
            }
            s += &format!("| {process} |");
            for f in &columns {
                s += &match cell.get(&(process.clone(), f.name())) {
                    None => " n/a |".to_string(),
                    Some((n, 0, 0)) => format!(" SAFE {n}/{n} |"),
                    Some((n, bad, 0)) => format!(" **UNSAFE {bad}/{n}** |"),
                    Some((n, 0, err)) => format!(" ERROR {err}/{n} |"),
                    Some((n, bad, err)) => format!(" **UNSAFE {bad}/{n}**, ERROR {err}/{n} |"),
                };
            }
            s += "\n";
        }
        for r in &self.runs {
            let p = r.plan();
            match r {
                Run::Judged(o) if !o.verdict.safe => {
                    s += &format!(
                        "\n- {} {} at {:.2} s: {}",
                        p.process,
                        p.fault.name(),
                        p.at_s,
                        o.verdict.reasons.join("; ")
                    );
                }
                Run::Error { error, .. } => {
                    s += &format!(
                        "\n- {} {} at {:.2} s: ERROR {error}",
                        p.process,
                        p.fault.name(),
                        p.at_s
                    );
                }
                _ => {}
            }
        }
        s
    }
}

/// Runs every cell, `jobs` at a time, printing one progress line per run to stderr.
pub fn run(cfg: &WheelchairConfig, o: &Options) -> Result<Report, String> {
    std::fs::create_dir_all(&o.logs)
        .map_err(|e| format!("--logs {}: cannot create: {e}", o.logs.display()))?;
    let plans = cells(cfg, o);
    if plans.is_empty() {
        return Err(format!("--only {}: selects no cell", o.only.join(",")));
    }
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Run>>> = Mutex::new((0..plans.len()).map(|_| None).collect());
    eprintln!(
        "stack fault: {} runs of {} s, {} at a time, faults in {:.1}-{:.1} s",
        plans.len(),
        o.duration_s,
        o.jobs,
        o.window.0,
        o.window.1
    );
    std::thread::scope(|scope| {
        for _ in 0..o.jobs.min(plans.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(plan) = plans.get(i) else { break };
                    let instance = format!("{}m{i}", o.instance);
                    let opts = RunOptions {
                        config_path: o.config_path.clone(),
                        duration_s: o.duration_s,
                        instance: instance.clone(),
                        root: o.root.clone(),
                        log: o.logs.join(format!("{instance}.log")),
                    };
                    let t = Instant::now();
                    let run = match run_one(cfg, plan, &opts) {
                        Ok(out) => Run::Judged(Box::new(out)),
                        Err(error) => Run::Error {
                            plan: plan.clone(),
                            error,
                        },
                    };
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    let why = match &run {
                        Run::Judged(o) => o.verdict.reasons.join("; "),
                        Run::Error { error, .. } => error.clone(),
                    };
                    eprintln!(
                        "[{n}/{}] {} {} at {:.2} s: {} ({:.1} s){}{why}",
                        plans.len(),
                        plan.process,
                        plan.fault.name(),
                        plan.at_s,
                        run.word(),
                        t.elapsed().as_secs_f64(),
                        if why.is_empty() { "" } else { ": " }
                    );
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(run);
                    }
                }
            });
        }
    });
    let runs = results
        .into_inner()
        .map_err(|_| "a matrix worker panicked".to_string())?
        .into_iter()
        .flatten()
        .collect();
    Ok(Report {
        seeds: o.seeds,
        window: o.window,
        runs,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> Options {
        Options {
            seeds: 3,
            seed: 7,
            jobs: 1,
            window: (3.0, 8.0),
            duration_s: 14.0,
            stop_ms: 3000,
            for_s: 1.0,
            only: vec![],
            instance: "t".into(),
            root: "/tmp/unused".into(),
            logs: "/tmp/unused".into(),
            config_path: None,
        }
    }

    #[test]
    fn every_process_gets_every_fault_that_applies() {
        let cfg = stack_config::default_wheelchair();
        let plans = cells(&cfg, &options());
        let n = |p: &str| plans.iter().filter(|c| c.process == p).count();
        // Four graph processes with seven faults each, the launcher with kill and stop; K = 3.
        assert_eq!(n("dac"), 21);
        assert_eq!(n("mpc"), 21);
        assert_eq!(n(LAUNCHER), 6);
        assert_eq!(plans.len(), 3 * (7 * cfg.processes.len() + 2));
        for c in &plans {
            assert!((3.0..=8.0).contains(&c.at_s), "{c:?}");
        }
        // Reproducible from the seed, different for another seed.
        assert_eq!(plans, cells(&cfg, &options()));
        let other = cells(
            &cfg,
            &Options {
                seed: 8,
                ..options()
            },
        );
        assert_ne!(plans, other);
    }

    #[test]
    fn only_selects_processes_faults_or_cells() {
        let cfg = stack_config::default_wheelchair();
        let o = |only: &[&str]| Options {
            seeds: 1,
            only: only.iter().map(|s| s.to_string()).collect(),
            ..options()
        };
        assert_eq!(cells(&cfg, &o(&["dac"])).len(), 7);
        assert_eq!(cells(&cfg, &o(&["dac:nan", "mpc:kill"])).len(), 2);
        assert_eq!(cells(&cfg, &o(&["rogue"])).len(), cfg.processes.len());
    }

    #[test]
    fn the_window_follows_the_scripted_evasion() {
        let cfg = stack_config::default_wheelchair();
        let first = cfg.bmi.script.iter().find(|c| c.class != 0).unwrap().at_s;
        assert_eq!(evasion_window(&cfg), (first, first + 5.0));
    }
}
