//! Owning the children: spawn every process of the graph, see a death at once, apply the restart
//! policy (cleaning the dead node's iceoryx2 resources first), stop everything on Ctrl-C / SIGTERM
//! or at the end of the run (SIGTERM, then SIGKILL after the timeout), and report.

use crate::binaries;
use crate::liveness::{Change, Liveness};
use crate::monitor::Monitor;
use crate::summary::{BmiCounts, FinalState, ModeTicks, OrderCounts, Summary};
use stack_config::{AnyConfig, Common, HangPolicy, ProcessSpec, RestartPolicy};
use stack_ipc::origin::Trust;
use stack_ipc::{
    ClassifierCounters, DacCounters, DacMode, GraphId, GraphNode, Header, MpcCounters,
    PlantCounters, RecorderCounters, Retained, Role, cleanup, clock, signals,
};
use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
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
    /// Record the run to this MCAP file (over `[recorder] path`).
    pub record: Option<PathBuf>,
}

struct Proc {
    name: String,
    spec: ProcessSpec,
    path: PathBuf,
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
    exits: Vec<String>,
    liveness: Liveness,
    /// Who outside the graph held its publisher slots when it was to restart (each once).
    held_by: Vec<String>,
    /// Its restart waits for a foreign holder to leave.
    waiting_for_slot: bool,
}

impl Proc {
    /// A process of the graph, not started yet.
    fn new(name: String, spec: ProcessSpec, path: PathBuf) -> Self {
        Self {
            name,
            liveness: Liveness::of(&spec),
            spec,
            path,
            child: None,
            restarts: 0,
            restart_at: None,
            exits: Vec::new(),
            held_by: Vec::new(),
            waiting_for_slot: false,
        }
    }

    /// Books the death of this process's child with `status`, removes the dead nodes' resources
    /// and applies the restart policy. Err: the run must end as failed, and why.
    fn died(
        &mut self,
        status: ExitStatus,
        graph: &GraphId,
        started: Instant,
    ) -> Result<(), String> {
        self.child = None;
        self.liveness.ended();
        let what = describe(&status);
        self.exits.push(what.clone());
        let t = started.elapsed().as_secs_f64();
        // Its resources (a SIGKILL leaves them) go before anything else starts.
        let removed = cleanup::remove_dead_nodes(graph).removed;
        eprintln!(
            "stack: [{t:6.1}s] process {} died ({what}); cleaned {removed} dead node(s)",
            self.name
        );
        let wants_restart = self.spec.restart == RestartPolicy::OnFailure && !status.success();
        if wants_restart && self.restarts < self.spec.max_restarts {
            // Doubling, but never beyond a minute.
            let backoff =
                (self.spec.backoff_ms * 1e-3 * 2f64.powi(self.restarts.min(30) as i32)).min(60.0);
            self.restarts += 1;
            self.restart_at = Some(Instant::now() + secs(backoff));
            eprintln!(
                "stack: [{t:6.1}s] restarting {} in {:.0} ms (restart {}/{})",
                self.name,
                backoff * 1e3,
                self.restarts,
                self.spec.max_restarts
            );
            Ok(())
        } else if wants_restart {
            Err(format!(
                "process {} failed ({what}) after {} restarts",
                self.name, self.restarts
            ))
        } else {
            Err(format!(
                "process {} ended ({what}); restart policy {:?}",
                self.name, self.spec.restart
            ))
        }
    }
}

fn describe(status: &ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

/// A running launch: the children and what watching and stopping them share.
struct Run<'o> {
    /// How the launch was asked to run.
    opts: &'o Options,
    /// The graph's instance and root.
    graph: GraphId,
    /// Publishes what a restarted process continues from.
    retained: stack_ipc::Publisher<Retained>,
    /// Reads the graph's topics and stats.
    monitor: Monitor,
    /// The processes, in start order.
    procs: Vec<Proc>,
    /// When `retained` is published next.
    next_retained: Instant,
    /// The graph's scenario epoch, ns on the monotonic clock.
    epoch_ns: u64,
    /// When the run started.
    started: Instant,
    /// `[launcher] bind_origins`: the children accept only the graph's samples.
    bind_origins: bool,
    /// The processes' CPU use, looked at every [`CPU_LOOK_MS`].
    cpu: crate::cpu::Bill,
    /// When the CPU use is looked at next.
    next_cpu_look: Instant,
}

/// Runs the graph of `cfg` until the duration passes, a signal arrives or the restart policy
/// gives up. Returns the process exit code (0: clean run, 1: the graph failed).
pub fn launch(any: AnyConfig, opts: Options) -> Result<i32, String> {
    let cfg = any.common();
    signals::install();
    let graph = GraphId::resolve(
        opts.instance.as_deref(),
        &cfg.ipc.instance,
        opts.ipc_root.as_deref(),
        cfg.ipc.root.as_deref(),
    )
    .map_err(|e| format!("{}: {e}", opts.file))?;
    check_options(&opts)?;
    let record = record_path(&cfg, &opts);
    let procs = processes(&cfg, &opts, record.as_deref())?;
    claim_instance(&graph)?;
    let mut node = GraphNode::new(&graph, &format!("{}_launcher", graph.instance))
        .map_err(|e| e.to_string())?;
    // With origins bound, the launcher reads only its own children and hands its pid to them
    // (see `spawn`).
    let bind_origins = cfg.launcher.bind_origins;
    node.set_trust(if bind_origins {
        Trust::Launcher(std::process::id() as i32)
    } else {
        Trust::Any
    });
    // The node created the instance's global management segment, world-writable by iceoryx2's
    // design: the graph runs as one user, so it is made private before any child starts.
    cleanup::restrict_permissions(&graph);
    let monitor = Monitor::new(&node, cfg.graph.scenario).map_err(|e| e.to_string())?;
    // What a restarted process continues from: published from the start, so a process that
    // waits for it at start-up learns at once whether there is anything to continue.
    let retained = node.publisher::<Retained>().map_err(|e| e.to_string())?;
    let next_retained = Instant::now();
    let epoch_ns = clock::monotonic_ns();
    let started = Instant::now();
    let mut run = Run {
        opts: &opts,
        graph,
        retained,
        monitor,
        procs,
        next_retained,
        epoch_ns,
        started,
        bind_origins,
        cpu: crate::cpu::Bill::default(),
        // Not in the first second: the processes' start-up is not what the graph costs to run.
        next_cpu_look: started + Duration::from_secs(1),
    };
    eprintln!(
        "stack: launching `{}` ({} processes, instance `{}`)",
        cfg.graph.name,
        run.procs.len(),
        run.graph.instance
    );
    run.spawn_all()?;
    let (exit_reason, failed) = run.supervise(&node, secs(cfg.launcher.status_interval_ms * 1e-3));
    let stop_timeout = secs(cfg.launcher.stop_timeout_ms * 1e-3);
    let summary = run.stop(stop_timeout, exit_reason, failed, record);
    run.release(node);
    summary.print();
    if let Some(path) = &opts.summary_json {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        crate::output::write_atomic("--summary-json", path, json.as_bytes())?;
    }
    Ok(summary.exit_code())
}

/// Checks the options that need no graph: the duration's range and that the summary can be
/// written.
fn check_options(opts: &Options) -> Result<(), String> {
    if let Some(d) = opts.duration_s
        && !(d.is_finite() && d > 0.0 && d <= 86_400.0)
    {
        return Err(format!(
            "--duration: expected a number in (0, 86400] s, found {d}"
        ));
    }
    // A summary that cannot be written is reported now, not after the whole run.
    if let Some(path) = &opts.summary_json {
        crate::output::check_writable("--summary-json", path)?;
    }
    Ok(())
}

/// Where the run is recorded: `--record`, else `[recorder] path` when the recorder is enabled.
fn record_path(cfg: &Common, opts: &Options) -> Option<PathBuf> {
    opts.record.clone().or_else(|| {
        cfg.recorder
            .enabled
            .then(|| cfg.recorder.path.clone().map(PathBuf::from))
            .flatten()
    })
}

/// The processes to run with their executables, in start order: the recorder first when the
/// run is recorded (so it subscribes before the others publish), then the config's.
fn processes(cfg: &Common, opts: &Options, record: Option<&Path>) -> Result<Vec<Proc>, String> {
    let mut procs = Vec::new();
    if let Some(out) = record {
        procs.push(recorder(cfg, opts, out)?);
    }
    for (name, spec) in cfg.processes {
        let path = binaries::resolve(&opts.file, name, spec)?;
        procs.push(Proc::new(name.clone(), spec.clone(), path));
    }
    Ok(procs)
}

/// The recorder the launcher adds to record the run to `out`.
fn recorder(cfg: &Common, opts: &Options, out: &Path) -> Result<Proc, String> {
    if cfg.processes.contains_key(stack_config::RECORDER_PROCESS) {
        return Err(format!(
            "{}: key `processes.{}`: expected no process of that name with --record (the launcher adds it), found one",
            opts.file,
            stack_config::RECORDER_PROCESS
        ));
    }
    crate::output::check_writable("--record", out)?;
    let spec = ProcessSpec {
        binary: "stack-recorder".into(),
        args: vec!["--out".into(), out.display().to_string()],
        // A restart would overwrite the file: a dead recorder ends the run.
        restart: RestartPolicy::Never,
        max_restarts: 0,
        backoff_ms: 100.0,
        hang_timeout_ms: 2000.0,
        startup_timeout_ms: 10_000.0,
        on_hang: HangPolicy::Wait,
        realtime: None,
    };
    let path = binaries::resolve(&opts.file, stack_config::RECORDER_PROCESS, &spec)?;
    Ok(Proc::new(stack_config::RECORDER_PROCESS.into(), spec, path))
}

/// Makes the instance this launch's: a private file mode, the root prepared, what a crashed
/// earlier run left removed; an error when the instance is already running.
fn claim_instance(graph: &GraphId) -> Result<(), String> {
    // SAFETY: umask(2) only sets the file mode creation mask (children inherit it).
    unsafe { libc::umask(0o077) };
    graph.prepare_root().map_err(|e| e.to_string())?;
    let alive = clean_up_after_a_crash(graph);
    if alive > 0 {
        return Err(format!(
            "graph instance `{}` is already running ({alive} live nodes); stop it or pass --instance",
            graph.instance
        ));
    }
    Ok(())
}

impl Run<'_> {
    /// Starts every process, in order.
    fn spawn_all(&mut self) -> Result<(), String> {
        for p in &mut self.procs {
            spawn(p, self.opts, &self.graph, self.epoch_ns, self.bind_origins)?;
        }
        Ok(())
    }

    /// Watches the graph until a signal, the duration or a failure ends the run, printing a
    /// status line every `status_every`. Returns why it ended and whether the graph failed.
    fn supervise(&mut self, node: &GraphNode, status_every: Duration) -> (String, bool) {
        let mut next_status = Instant::now() + status_every;
        loop {
            std::thread::sleep(Duration::from_millis(5));
            self.monitor.poll();
            if Instant::now() >= self.next_retained {
                self.next_retained += Duration::from_millis(RETAINED_EVERY_MS);
                publish_retained(&mut self.retained, &self.monitor);
            }
            watch_heartbeats(&mut self.procs, &self.monitor, self.started);
            if Instant::now() >= self.next_cpu_look {
                self.next_cpu_look += Duration::from_millis(CPU_LOOK_MS);
                self.look_at_cpu();
            }
            if signals::stop_requested() {
                return ("stopped by signal".into(), false);
            }
            if self
                .opts
                .duration_s
                .is_some_and(|d| self.started.elapsed().as_secs_f64() >= d)
            {
                return ("duration reached".into(), false);
            }
            if let Err(reason) = self.tend_children(node) {
                return (reason, true);
            }
            if Instant::now() >= next_status {
                next_status += status_every;
                status_line(&self.monitor, self.started);
            }
        }
    }

    /// Looks at the CPU use of every running process and of the launcher itself.
    fn look_at_cpu(&mut self) {
        let now = Instant::now();
        for p in &self.procs {
            if let Some(c) = &p.child {
                self.cpu.look(&p.name, c.id() as i32, now);
            }
        }
        self.cpu.look("launcher", std::process::id() as i32, now);
    }

    /// One pass over the processes: restarts those whose backoff is over (unless a process
    /// outside the graph holds one of their publisher slots: then the restart waits for it to
    /// leave, named once) and books those whose child ended. Err: the run must end as failed,
    /// and why.
    fn tend_children(&mut self, node: &GraphNode) -> Result<(), String> {
        for p in &mut self.procs {
            if let Some(at) = p.restart_at {
                if Instant::now() >= at {
                    cleanup::remove_dead_nodes(&self.graph);
                    let t = self.started.elapsed().as_secs_f64();
                    let role = self
                        .monitor
                        .newest_of(&p.name)
                        .map_or(Role::Unknown, |s| Role::from_u8(s.role));
                    let holders: Vec<String> = role
                        .writes()
                        .iter()
                        .flat_map(|topic| node.foreign_publishers(topic))
                        .map(|h| h.to_string())
                        .collect();
                    if !holders.is_empty() {
                        if !p.waiting_for_slot {
                            eprintln!(
                                "stack: [{t:6.1}s] not restarting {}: {}, outside the graph; restarting when it leaves",
                                p.name,
                                holders.join("; ")
                            );
                            p.waiting_for_slot = true;
                        }
                        for h in holders {
                            if !p.held_by.contains(&h) {
                                p.held_by.push(h);
                            }
                        }
                        p.restart_at = Some(Instant::now() + Duration::from_millis(SLOT_POLL_MS));
                        continue;
                    }
                    if std::mem::take(&mut p.waiting_for_slot) {
                        eprintln!(
                            "stack: [{t:6.1}s] {}'s slots are free: restarting it",
                            p.name
                        );
                    }
                    p.restart_at = None;
                    spawn(p, self.opts, &self.graph, self.epoch_ns, self.bind_origins)?;
                }
                continue;
            }
            let Some(child) = p.child.as_mut() else {
                continue;
            };
            let status = match child.try_wait() {
                Ok(Some(s)) => s,
                Ok(None) => continue,
                Err(e) => return Err(format!("process {}: cannot wait: {e}", p.name)),
            };
            p.died(status, &self.graph, self.started)?;
        }
        Ok(())
    }

    /// Stops every process (SIGKILL after `stop_timeout`) and gathers the run's summary, with
    /// the recorder's counts when it was recorded to `record`.
    fn stop(
        &mut self,
        stop_timeout: Duration,
        exit_reason: String,
        failed: bool,
        record: Option<PathBuf>,
    ) -> Summary {
        eprintln!("stack: stopping ({exit_reason})");
        if self.started.elapsed() >= Duration::from_secs(1) {
            self.look_at_cpu();
        }
        let run_s = self.started.elapsed().as_secs_f64();
        self.monitor.poll();
        let at_stop = self.monitor.at_stop();
        stop_all(&mut self.procs, stop_timeout, &mut self.monitor);
        self.monitor.poll();
        let ended = End {
            run_s,
            shutdown_s: self.started.elapsed().as_secs_f64() - run_s,
            exit_reason,
            epoch_ns: self.epoch_ns,
            failed,
            at_stop,
        };
        let mut summary = summarize(&self.graph, &self.procs, &self.monitor, ended);
        summary.cpu = self.cpu.shares();
        let m = &self.monitor;
        summary.recorder = record.map(|file| crate::summary::RecorderCounts {
            file: file.display().to_string(),
            samples: m.total::<RecorderCounters>(|c| c.samples),
            dropped: m.total::<RecorderCounters>(|c| c.dropped),
            chunks: m.total::<RecorderCounters>(|c| c.chunks),
        });
        summary
    }

    /// Closes the launcher's ports and `node`, then removes the instance's shared memory if
    /// nothing of it is alive (a warning otherwise).
    fn release(self, node: GraphNode) {
        let Run {
            graph,
            retained,
            monitor,
            ..
        } = self;
        drop(retained);
        drop(monitor);
        drop(node);
        if !cleanup::remove_global_segment_if_idle(&graph)
            || cleanup::purge_if_idle(&graph).is_none()
        {
            eprintln!(
                "stack: warning: nodes of instance `{}` are still alive; shared memory left in place",
                graph.instance
            );
        }
    }
}

/// A duration of `s` seconds, saturating (config ranges keep it far from the limits).
fn secs(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::MAX)
}

/// How often the launcher republishes what it retains, ms.
const RETAINED_EVERY_MS: u64 = 50;

fn publish_retained(p: &mut stack_ipc::Publisher<Retained>, m: &Monitor) {
    let mut r = Retained {
        header: Header {
            seq: 0,
            stamp_ns: clock::monotonic_ns(),
        },
        ..Retained::default()
    };
    if let Some(s) = m.last_sample {
        r.has_state = 1;
        r.state = s;
    }
    if let Some(x) = m.last_manoeuvre {
        r.has_manoeuvre = 1;
        r.manoeuvre = x;
    }
    let _ = p.publish(r);
}

/// Hang detection: a live child without heartbeats for its `hang_timeout_ms` is reported, and
/// killed under `on_hang = "restart"` (its restart policy then applies).
fn watch_heartbeats(procs: &mut [Proc], m: &Monitor, started: Instant) {
    let now = Instant::now();
    for p in procs.iter_mut() {
        let Some(child) = &p.child else {
            continue;
        };
        let pid = child.id();
        let t = started.elapsed().as_secs_f64();
        match p.liveness.check(m.heartbeats.get(&pid).copied(), now) {
            Change::None => {}
            Change::Hung => {
                let action = match p.spec.on_hang {
                    HangPolicy::Wait => "waiting for it",
                    HangPolicy::Restart => "killing it",
                };
                let (what, ms) = if m.heartbeats.contains_key(&pid) {
                    ("no heartbeat for", p.spec.hang_timeout_ms)
                } else {
                    ("no first heartbeat", p.spec.startup_timeout_ms)
                };
                eprintln!(
                    "stack: [{t:6.1}s] process {} hangs: {what} for {ms:.0} ms; {action}",
                    p.name
                );
                if p.spec.on_hang == HangPolicy::Restart {
                    // SAFETY: kill(2) on a child we own and have not reaped yet.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                }
            }
            Change::Resumed(d) => eprintln!(
                "stack: [{t:6.1}s] process {} resumed after {:.1} s without heartbeats",
                p.name,
                d.as_secs_f64()
            ),
        }
    }
}

/// How often the launcher looks at its processes' CPU use, ms.
const CPU_LOOK_MS: u64 = 500;

/// How often a restart waiting for a foreign slot holder looks again, ms.
const SLOT_POLL_MS: u64 = 100;

fn spawn(
    p: &mut Proc,
    opts: &Options,
    graph: &GraphId,
    epoch_ns: u64,
    bind_origins: bool,
) -> Result<(), String> {
    let mut cmd = Command::new(&p.path);
    // The child accepts samples only from this launcher's processes (stack_ipc::origin).
    if bind_origins {
        cmd.env(stack_ipc::origin::ENV, std::process::id().to_string());
    } else {
        cmd.env_remove(stack_ipc::origin::ENV);
    }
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
    p.liveness.spawned(Instant::now());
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

/// How the run ended.
struct End {
    run_s: f64,
    shutdown_s: f64,
    exit_reason: String,
    epoch_ns: u64,
    failed: bool,
    at_stop: crate::monitor::AtStop,
}

/// The summary of a run: the monitor's counts, the processes' restarts, hangs and exits, and
/// how the run ended.
fn summarize(graph: &GraphId, procs: &[Proc], m: &Monitor, end: End) -> Summary {
    let End {
        run_s: duration_s,
        shutdown_s,
        exit_reason,
        epoch_ns,
        failed,
        at_stop,
    } = end;
    let drivers = driver_links(m);
    let can_drivers = can_links(m);
    let degraded = degradations(procs, &at_stop, &drivers);
    let per = |f: fn(&stack_ipc::ProcessStats) -> u64| by_name(procs, |p| m.sum(&p.name, f));
    Summary {
        instance: graph.instance.clone(),
        duration_s,
        exit_reason,
        collisions: m.collisions,
        min_clearance_m: m.min_clearance.is_finite().then_some(m.min_clearance),
        restarts: by_name(procs, |p| p.restarts),
        deadline_misses: per(|s| s.deadline_misses),
        rejected_samples: per(|s| s.rejected_samples),
        foreign_samples: per(|s| s.foreign_samples),
        slot_holders: procs.iter().flat_map(|p| p.held_by.clone()).collect(),
        cpu: BTreeMap::new(),
        plans_published: m.plans.total,
        actuator_samples: m.actuator.total,
        actuator_rate_hz: at_stop.actuator_samples as f64 / duration_s.max(1e-9),
        evasions: m.total::<MpcCounters>(|c| c.evasions_started),
        bmi: bmi_counts(m),
        dac_mode_ticks: mode_ticks(m),
        dac_order_counts: order_counts(m),
        dac_lateness_us: m
            .newest::<DacCounters>()
            .map(|s| s.lateness_ns.map(|x| x as f64 * 1e-3)),
        dac_max_body_us: m
            .newest::<DacCounters>()
            .map(|s| s.max_body_ns as f64 * 1e-3),
        final_state: at_stop.state,
        stopped_state: m.last_state,
        shutdown_s,
        max_y_m: m.y_range.map(|r| r.1),
        min_y_m: m.y_range.map(|r| r.0),
        evasion_starts: evasion_starts(m, epoch_ns),
        guard_stops: m.guard_events,
        guard_first_s: m.guard_first_ns.map(|t| since_epoch_s(t, epoch_ns)),
        watchdog_brakes: m.total::<PlantCounters>(|c| c.watchdog_brakes),
        manoeuvres_restored: m.total::<MpcCounters>(|c| c.restored),
        plant_resumed: m.total::<PlantCounters>(|c| c.resumed),
        hangs: by_name(procs, |p| p.liveness.hangs),
        realtime: realtime_entries(procs, m),
        failed,
        degraded,
        drivers,
        can_drivers,
        drive_watchdog_trips: m.total::<PlantCounters>(|c| c.drive_watchdog_trips),
        unfed_torque_max_ms: unfed_torque_max_ms(m),
        exits: by_name(procs, |p| p.exits.clone()),
        recorder: None,
    }
}

/// Why the run ended degraded: hangs, the DAC in safe stop or the guard holding at the end,
/// the plant's watchdog braking at the end, drive faults of `drivers`.
fn degradations(
    procs: &[Proc],
    at_stop: &crate::monitor::AtStop,
    drivers: &BTreeMap<String, crate::summary::DriverLink>,
) -> Vec<String> {
    let mut degraded = Vec::new();
    for p in procs {
        if p.liveness.hangs > 0 {
            degraded.push(format!("process {} hung ({}x)", p.name, p.liveness.hangs));
        }
    }
    match at_stop.dac_mode {
        Some(DacMode::SafeStop) => degraded.push("the DAC was in safe stop at the end".into()),
        Some(DacMode::Guard) => degraded.push("the guard held the chair at the end".into()),
        _ => {}
    }
    if at_stop.watchdog_braking {
        degraded.push("the plant's watchdog was braking at the end".into());
    }
    for (name, d) in drivers {
        if d.faults > 0 {
            degraded.push(format!(
                "driver {name} latched a drive fault (code 0x{:x})",
                d.fault_code
            ));
        }
    }
    degraded
}

/// `f` of every process, by process name.
fn by_name<T>(procs: &[Proc], f: impl Fn(&Proc) -> T) -> BTreeMap<String, T> {
    procs.iter().map(|p| (p.name.clone(), f(p))).collect()
}

/// Monotonic time `t_ns` as scenario time after `epoch_ns`, s.
fn since_epoch_s(t_ns: u64, epoch_ns: u64) -> f64 {
    (t_ns as i128 - epoch_ns as i128) as f64 * 1e-9
}

/// What the BMI source published, over all its runs.
fn bmi_counts(m: &Monitor) -> BmiCounts {
    BmiCounts {
        commands: m.total::<ClassifierCounters>(|c| c.commands),
        evasions: m.total::<ClassifierCounters>(|c| c.evasions),
        no_signal: m.total::<ClassifierCounters>(|c| c.no_signal),
    }
}

/// The DAC's ticks per mode, over all its runs.
fn mode_ticks(m: &Monitor) -> ModeTicks {
    let dac = |f: fn(&DacCounters) -> u64| m.total::<DacCounters>(f);
    ModeTicks {
        normal: dac(|c| c.normal_ticks),
        plan_tail: dac(|c| c.plan_tail_ticks),
        safe_stop: dac(|c| c.safe_stop_ticks),
        guard: dac(|c| c.guard_ticks),
    }
}

/// The DAC's intervals per chosen spline order, over all its runs.
fn order_counts(m: &Monitor) -> OrderCounts {
    let dac = |f: fn(&DacCounters) -> u64| m.total::<DacCounters>(f);
    OrderCounts {
        m0: dac(|c| c.order_m0),
        m1: dac(|c| c.order_m1),
        m2: dac(|c| c.order_m2),
    }
}

/// The evasions the mpc started, in scenario time.
fn evasion_starts(m: &Monitor, epoch_ns: u64) -> Vec<crate::summary::EvasionStart> {
    m.evasion_starts
        .iter()
        .map(|&(t, side)| crate::summary::EvasionStart {
            t_s: since_epoch_s(t, epoch_ns),
            side,
        })
        .collect()
}

/// What each process's loop thread got of its real-time settings (newest run), for those that
/// reported it.
fn realtime_entries(
    procs: &[Proc],
    m: &Monitor,
) -> BTreeMap<String, crate::summary::RealtimeEntry> {
    procs
        .iter()
        .filter_map(|p| {
            let s = m.newest_of(&p.name)?;
            Some((
                p.name.clone(),
                crate::summary::RealtimeEntry::of(&s.realtime)?,
            ))
        })
        .collect()
}

/// Simulated drives: the longest a torque stayed on unfed over every plant run, ms.
fn unfed_torque_max_ms(m: &Monitor) -> u64 {
    m.stats
        .values()
        .filter_map(|s| s.counters::<PlantCounters>())
        .map(|c| c.unfed_torque_max_ms)
        .max()
        .unwrap_or(0)
}

/// Folds the counters of role `C` of every process into one `T` per process name (summed over
/// its runs, i.e. its pids).
fn per_process<C: stack_ipc::Counters, T: Default>(
    m: &Monitor,
    mut add: impl FnMut(&mut T, &C),
) -> BTreeMap<String, T> {
    let mut out: BTreeMap<String, T> = BTreeMap::new();
    for ((name, _), s) in &m.stats {
        if let Some(c) = s.counters::<C>() {
            add(out.entry(name.clone()).or_default(), &c);
        }
    }
    out
}

/// The bus statistics of every process with the CANopen driver role.
fn can_links(m: &Monitor) -> BTreeMap<String, crate::summary::CanLink> {
    per_process(
        m,
        |d: &mut crate::summary::CanLink, c: &stack_ipc::CanDriverCounters| {
            d.rate_hz = c.rate_mhz as f64 * 1e-3;
            d.frames_tx += c.frames_tx;
            d.frames_rx += c.frames_rx;
            d.bus_errors += c.bus_errors;
            d.enables += c.enables;
            d.drops += c.drops;
            d.failed_bringups += c.failed_bringups;
            d.watchdog_stops += c.watchdog_stops;
            d.states += c.states;
        },
    )
}

/// The link statistics of every process with the driver role.
fn driver_links(m: &Monitor) -> BTreeMap<String, crate::summary::DriverLink> {
    per_process(
        m,
        |d: &mut crate::summary::DriverLink, c: &stack_ipc::DriverCounters| {
            d.rate_hz = c.rate_mhz as f64 * 1e-3;
            d.baud = c.baud;
            d.tx_bytes += c.tx_bytes;
            d.rx_bytes += c.rx_bytes;
            d.tx_lines += c.tx_lines;
            d.rx_lines += c.rx_lines;
            d.line_errors += c.line_errors;
            d.timeouts += c.timeouts;
            d.reconnects += c.reconnects;
            d.faults += c.faults;
            d.fault_code = d.fault_code.max(c.fault_code);
            d.command_watchdog_stops += c.command_watchdog_stops;
            d.drive_watchdog_recoveries += c.drive_watchdog_recoveries;
            d.states += c.states;
        },
    )
}

/// What a launch does first, so that a crashed earlier run of this instance (a launcher killed
/// by SIGKILL, a panic) cannot break this one: the resources of its dead nodes go and, when
/// nothing of the instance is alive, every file it left. Returns the live nodes found.
pub fn clean_up_after_a_crash(graph: &GraphId) -> usize {
    // Stale resources of a crashed earlier run of this instance must not break this one.
    let stale = cleanup::remove_dead_nodes(graph);
    if stale.removed > 0 {
        eprintln!(
            "stack: removed stale resources of {} dead node(s) from an earlier run",
            stale.removed
        );
    }
    if stale.alive == 0 {
        // Whatever a crash left that iceoryx2 could not clean goes too (nothing of ours runs).
        if let Some(n) = cleanup::purge_if_idle(graph).filter(|&n| n > 0) {
            eprintln!(
                "stack: removed {n} stale file(s) of instance `{}`",
                graph.instance
            );
        }
    }
    stale.alive
}
