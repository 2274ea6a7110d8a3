//! Owning the children: spawn every process of the graph, see a death at once, apply the restart
//! policy (cleaning the dead node's iceoryx2 resources first), stop everything on Ctrl-C / SIGTERM
//! or at the end of the run (SIGTERM, then SIGKILL after the timeout), and report.

use crate::binaries;
use crate::monitor::Monitor;
use crate::summary::{BmiCounts, FinalState, ModeTicks, OrderCounts, Summary};
use stack_config::{AnyConfig, ProcessSpec, RestartPolicy};
use stack_ipc::{
    ClassifierCounters, DacCounters, GraphId, GraphNode, MpcCounters, cleanup, clock, signals,
};
use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// How `stack launch` was asked to run.
pub struct Options {
    /// The config file given (None: built-in default; children then use it too).
    pub config_path: Option<PathBuf>,
    /// The config's name for messages.
    pub file: String,
    /// Run length (None: until a signal).
    pub duration_s: Option<f64>,
    /// Write the summary here as JSON.
    pub summary_json: Option<PathBuf>,
    /// Instance override.
    pub instance: Option<String>,
    /// Root override.
    pub ipc_root: Option<String>,
}

struct Proc {
    name: String,
    spec: ProcessSpec,
    path: PathBuf,
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
    exits: Vec<String>,
}

fn describe(status: &ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

/// Runs the graph of `cfg` until the duration passes, a signal arrives or the restart policy
/// gives up. Returns the process exit code (0: clean run, 1: the graph failed).
pub fn launch(any: AnyConfig, opts: Options) -> Result<i32, String> {
    let cfg = any.common();
    signals::install();
    let instance = opts
        .instance
        .clone()
        .unwrap_or_else(|| cfg.ipc.instance.clone());
    let root = opts
        .ipc_root
        .clone()
        .unwrap_or_else(|| cfg.ipc.root.clone());
    let graph = GraphId::new(&instance, &root).map_err(|e| format!("{}: {e}", opts.file))?;
    if let Some(d) = opts.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration: expected a number > 0, found {d}"));
        }
    }
    let mut procs = Vec::new();
    for (name, spec) in cfg.processes {
        let path = binaries::resolve(&opts.file, name, spec)?;
        procs.push(Proc {
            name: name.clone(),
            spec: spec.clone(),
            path,
            child: None,
            restarts: 0,
            restart_at: None,
            exits: Vec::new(),
        });
    }
    std::fs::create_dir_all(&graph.root).map_err(|e| format!("ipc root {}: {e}", graph.root))?;
    // Stale resources of a crashed earlier run of this instance must not break this one.
    let stale = cleanup::remove_dead_nodes(&graph);
    if stale.removed > 0 {
        eprintln!(
            "stack: removed stale resources of {} dead node(s) from an earlier run",
            stale.removed
        );
    }
    if stale.alive == 0 {
        // Whatever a crash left that iceoryx2 could not clean goes too (nothing of ours runs).
        if let Some(n) = cleanup::purge_if_idle(&graph).filter(|&n| n > 0) {
            eprintln!(
                "stack: removed {n} stale file(s) of instance `{}`",
                graph.instance
            );
        }
    }
    if stale.alive > 0 {
        return Err(format!(
            "graph instance `{}` is already running ({} live nodes); stop it or pass --instance",
            graph.instance, stale.alive
        ));
    }
    let node = GraphNode::new(&graph, &format!("{}_launcher", graph.instance))
        .map_err(|e| e.to_string())?;
    let mut monitor = Monitor::new(&node, cfg.graph.scenario).map_err(|e| e.to_string())?;
    let epoch_ns = clock::monotonic_ns();
    let started = Instant::now();
    eprintln!(
        "stack: launching `{}` ({} processes, instance `{}`)",
        cfg.graph.name,
        procs.len(),
        graph.instance
    );
    for p in &mut procs {
        spawn(p, &opts, &graph, epoch_ns)?;
    }

    let status_every = Duration::from_secs_f64(cfg.launcher.status_interval_ms * 1e-3);
    let mut next_status = Instant::now() + status_every;
    let exit_reason;
    let mut failed = false;
    'run: loop {
        std::thread::sleep(Duration::from_millis(5));
        monitor.poll();
        if signals::stop_requested() {
            exit_reason = "stopped by signal".into();
            break;
        }
        if opts
            .duration_s
            .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
        {
            exit_reason = "duration reached".into();
            break;
        }
        for i in 0..procs.len() {
            let p = &mut procs[i];
            if let Some(at) = p.restart_at {
                if Instant::now() >= at {
                    p.restart_at = None;
                    cleanup::remove_dead_nodes(&graph);
                    if let Err(e) = spawn(p, &opts, &graph, epoch_ns) {
                        exit_reason = e;
                        failed = true;
                        break 'run;
                    }
                }
                continue;
            }
            let Some(child) = p.child.as_mut() else {
                continue;
            };
            let status = match child.try_wait() {
                Ok(Some(s)) => s,
                Ok(None) => continue,
                Err(e) => {
                    exit_reason = format!("process {}: cannot wait: {e}", p.name);
                    failed = true;
                    break 'run;
                }
            };
            p.child = None;
            let what = describe(&status);
            p.exits.push(what.clone());
            let t = started.elapsed().as_secs_f64();
            // Its resources (a SIGKILL leaves them) go before anything else starts.
            let removed = cleanup::remove_dead_nodes(&graph).removed;
            eprintln!(
                "stack: [{t:6.1}s] process {} died ({what}); cleaned {removed} dead node(s)",
                p.name
            );
            let wants_restart = p.spec.restart == RestartPolicy::OnFailure && !status.success();
            if wants_restart && p.restarts < p.spec.max_restarts {
                let backoff = p.spec.backoff_ms * 1e-3 * 2f64.powi(p.restarts as i32);
                p.restarts += 1;
                p.restart_at = Some(Instant::now() + Duration::from_secs_f64(backoff));
                eprintln!(
                    "stack: [{t:6.1}s] restarting {} in {:.0} ms (restart {}/{})",
                    p.name,
                    backoff * 1e3,
                    p.restarts,
                    p.spec.max_restarts
                );
            } else {
                exit_reason = if wants_restart {
                    format!(
                        "process {} failed ({what}) after {} restarts",
                        p.name, p.restarts
                    )
                } else {
                    format!(
                        "process {} ended ({what}); restart policy {:?}",
                        p.name, p.spec.restart
                    )
                };
                failed = true;
                break 'run;
            }
        }
        if Instant::now() >= next_status {
            next_status += status_every;
            status_line(&monitor, started);
        }
    }
    eprintln!("stack: stopping ({exit_reason})");
    stop_all(
        &mut procs,
        Duration::from_secs_f64(cfg.launcher.stop_timeout_ms * 1e-3),
        &mut monitor,
    );
    monitor.poll();
    let summary = summarize(
        &graph,
        &procs,
        &monitor,
        started.elapsed().as_secs_f64(),
        exit_reason,
    );
    drop(monitor);
    drop(node);
    if !cleanup::remove_global_segment_if_idle(&graph) || cleanup::purge_if_idle(&graph).is_none() {
        eprintln!(
            "stack: warning: nodes of instance `{}` are still alive; shared memory left in place",
            graph.instance
        );
    }
    summary.print();
    if let Some(path) = &opts.summary_json {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        std::fs::write(path, json)
            .map_err(|e| format!("--summary-json {}: {e}", path.display()))?;
    }
    Ok(if failed { 1 } else { 0 })
}

fn spawn(p: &mut Proc, opts: &Options, graph: &GraphId, epoch_ns: u64) -> Result<(), String> {
    let mut cmd = Command::new(&p.path);
    cmd.arg("--name")
        .arg(&p.name)
        .arg("--instance")
        .arg(&graph.instance)
        .arg("--ipc-root")
        .arg(&graph.root)
        .arg("--epoch-ns")
        .arg(epoch_ns.to_string());
    if let Some(c) = &opts.config_path {
        cmd.arg("--config").arg(c);
    }
    cmd.args(&p.spec.args);
    let child = cmd.spawn().map_err(|e| {
        format!(
            "{}: key `processes.{}.binary`: cannot start {}: {e}",
            opts.file,
            p.name,
            p.path.display()
        )
    })?;
    p.child = Some(child);
    Ok(())
}

fn stop_all(procs: &mut [Proc], timeout: Duration, monitor: &mut Monitor) {
    for p in procs.iter_mut() {
        p.restart_at = None;
        if let Some(c) = &p.child {
            // SAFETY: kill(2) on a child we own and have not reaped yet.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        }
    }
    let deadline = Instant::now() + timeout;
    loop {
        monitor.poll();
        let mut running = 0;
        for p in procs.iter_mut() {
            if let Some(c) = p.child.as_mut() {
                match c.try_wait() {
                    Ok(Some(s)) => {
                        p.exits.push(describe(&s));
                        p.child = None;
                    }
                    _ => running += 1,
                }
            }
        }
        if running == 0 {
            return;
        }
        if Instant::now() >= deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for p in procs.iter_mut() {
        if let Some(mut c) = p.child.take() {
            eprintln!("stack: {} did not stop within the timeout: SIGKILL", p.name);
            let _ = c.kill();
            if let Ok(s) = c.wait() {
                p.exits.push(describe(&s));
            }
        }
    }
}

fn status_line(m: &Monitor, started: Instant) {
    let t = started.elapsed().as_secs_f64();
    let state = match m.last_state {
        Some(FinalState::Wheelchair(s)) => format!("x {:6.2} y {:5.2} v {:4.2}", s.x, s.y, s.v),
        Some(FinalState::FlexibleArm(a)) => {
            format!("q_m {:+.4} / {:+.4} rad", a.q_m[0], a.q_m[1])
        }
        None => "no state yet".into(),
    };
    let mode = m
        .last_command
        .and_then(|c| c.dac_mode().ok())
        .map(|m| format!("{m:?}"))
        .unwrap_or_else(|| "-".into());
    let clearance = if m.min_clearance.is_finite() {
        format!("{:.2} m", m.min_clearance)
    } else {
        "-".into()
    };
    eprintln!(
        "stack: [{t:6.1}s] {state} | plans {} | dac {mode} | collisions {} | min clearance {clearance}",
        m.plans.total, m.collisions
    );
}

fn summarize(
    graph: &GraphId,
    procs: &[Proc],
    m: &Monitor,
    duration_s: f64,
    exit_reason: String,
) -> Summary {
    let per = |f: &dyn Fn(&stack_ipc::ProcessStats) -> u64| -> BTreeMap<String, u64> {
        procs
            .iter()
            .map(|p| (p.name.clone(), m.sum(&p.name, f)))
            .collect()
    };
    let dac = |f: fn(&DacCounters) -> u64| m.total::<DacCounters>(f);
    Summary {
        instance: graph.instance.clone(),
        duration_s,
        exit_reason,
        collisions: m.collisions,
        min_clearance_m: m.min_clearance.is_finite().then_some(m.min_clearance),
        restarts: procs.iter().map(|p| (p.name.clone(), p.restarts)).collect(),
        deadline_misses: per(&|s| s.deadline_misses),
        rejected_samples: per(&|s| s.rejected_samples),
        plans_published: m.plans.total,
        actuator_samples: m.actuator.total,
        actuator_rate_hz: m.actuator.total as f64 / duration_s.max(1e-9),
        evasions: m.total::<MpcCounters>(|c| c.evasions_started),
        bmi: BmiCounts {
            commands: m.total::<ClassifierCounters>(|c| c.commands),
            evasions: m.total::<ClassifierCounters>(|c| c.evasions),
            no_signal: m.total::<ClassifierCounters>(|c| c.no_signal),
        },
        dac_mode_ticks: ModeTicks {
            normal: dac(|c| c.normal_ticks),
            plan_tail: dac(|c| c.plan_tail_ticks),
            safe_stop: dac(|c| c.safe_stop_ticks),
        },
        dac_order_counts: OrderCounts {
            m0: dac(|c| c.order_m0),
            m1: dac(|c| c.order_m1),
            m2: dac(|c| c.order_m2),
        },
        dac_lateness_us: m
            .newest::<DacCounters>()
            .map(|s| s.lateness_ns.map(|x| x as f64 * 1e-3)),
        final_state: m.last_state,
        max_y_m: m.y_range.map(|r| r.1),
        min_y_m: m.y_range.map(|r| r.0),
        exits: procs
            .iter()
            .map(|p| (p.name.clone(), p.exits.clone()))
            .collect(),
    }
}
