//! `stack fault`: one run of the graph with one injected fault, judged SAFE or UNSAFE; and the
//! fault matrix ([`matrix`]): every process x every fault x K random times in the evasion.
//!
//! The faults come from outside the victim, as a real fault would: signals (`kill`, `stop:MS`)
//! from this tool; corrupted (`nan`), stale (`stale`) or flooded (`flood`) samples through the
//! victim's own single publisher, armed by [`stack_ipc::fault`] (the topics accept one publisher,
//! so nothing else could send them); a second publisher on the victim's topic (`rogue`), which
//! the IPC must refuse; a foreign publisher that takes the victim's slot while it restarts
//! (`squat`: the victim is killed and this tool grabs the free slot), whose samples the readers
//! must refuse ([`stack_ipc::origin`]) while the launcher names it and waits for it to leave. The graph runs as a child `stack launch` with its own instance, so the
//! launcher itself can be a victim; an [`observer::Observer`] independent of that launcher
//! watches the chair, and [`verdict::judge`] decides.

pub mod matrix;
mod observer;
mod procs;
pub mod verdict;

use crate::supervisor;
use observer::{Observed, Observer};
use serde::Serialize;
use stack_config::{RestartPolicy, WheelchairConfig};
use stack_ipc::fault::{Corruption, ENV, Injection};
use stack_ipc::{ActuatorCommand, BmiCommand, EegChunk, GraphId, GraphNode, MpcPlan, PlantState};
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use verdict::{Ending, Policy, Verdict};

/// The launcher as a victim.
pub const LAUNCHER: &str = "launcher";
/// How long a squatter tries to take the killed victim's slot.
const SQUAT_WAIT: Duration = Duration::from_secs(5);
/// Longest `stop:MS`, ms.
const MAX_STOP_MS: u64 = 60_000;

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// SIGKILL.
    Kill,
    /// SIGSTOP, then SIGCONT after this many ms.
    Stop(u64),
    /// The victim's samples corrupted for a while.
    Corrupt(#[serde(serialize_with = "corruption_name")] Corruption),
    /// A second publisher on the victim's topic.
    Rogue,
    /// The victim killed and its publisher slot taken by a process outside the graph.
    Squat,
}

fn corruption_name<S: serde::Serializer>(c: &Corruption, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(c.name())
}

impl FaultKind {
    /// Parses `kill`, `stop:MS`, `nan`, `stale`, `flood`, `rogue`, `squat`.
    pub fn parse(s: &str) -> Result<Self, String> {
        if let Some(ms) = s.strip_prefix("stop:") {
            return ms
                .parse::<u64>()
                .ok()
                .filter(|ms| (1..=MAX_STOP_MS).contains(ms))
                .map(Self::Stop)
                .ok_or_else(|| {
                    format!("--fault {s}: expected stop:MS with MS in 1..={MAX_STOP_MS}")
                });
        }
        match s {
            "kill" => Ok(Self::Kill),
            "rogue" => Ok(Self::Rogue),
            "squat" => Ok(Self::Squat),
            _ => Corruption::parse(s).map(Self::Corrupt).ok_or_else(|| {
                format!("--fault {s}: expected kill, stop:MS, nan, stale, flood, rogue or squat")
            }),
        }
    }

    /// The name `parse` reads.
    pub fn name(&self) -> String {
        match self {
            Self::Kill => "kill".into(),
            Self::Stop(ms) => format!("stop:{ms}"),
            Self::Corrupt(c) => c.name().into(),
            Self::Rogue => "rogue".into(),
            Self::Squat => "squat".into(),
        }
    }
}

/// What to inject, into which process, when.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Process name of the config, or [`LAUNCHER`].
    pub process: String,
    /// The fault.
    pub fault: FaultKind,
    /// Scenario time, s.
    pub at_s: f64,
    /// How long corrupted samples or a rogue publisher last, s.
    pub for_s: f64,
}

/// How to run the graph.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The config file (None: the built-in one).
    pub config_path: Option<PathBuf>,
    /// Seconds of the run.
    pub duration_s: f64,
    /// Graph instance.
    pub instance: String,
    /// IPC root.
    pub root: String,
    /// Where the graph's output goes.
    pub log: PathBuf,
}

/// One run and its verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// The fault.
    pub plan: Plan,
    /// The fault's name (`kill`, `stop:3000`, ...).
    pub fault: String,
    /// Scenario time it was applied, s (measured).
    pub applied_s: Option<f64>,
    /// The instance it ran as.
    pub instance: String,
    /// How the run ended.
    pub ending: Ending,
    /// What the independent observer saw.
    pub observed: Observed,
    /// The verdict.
    pub verdict: Verdict,
    /// The graph's output.
    pub log: PathBuf,
}

/// Checks that `plan` names something this config runs, and that the fault applies to it.
pub fn check_plan(cfg: &WheelchairConfig, plan: &Plan) -> Result<(), String> {
    if plan.process != LAUNCHER && !cfg.processes.contains_key(&plan.process) {
        let names: Vec<&str> = cfg.processes.keys().map(String::as_str).collect();
        return Err(format!(
            "--process {}: expected one of {} or {LAUNCHER}",
            plan.process,
            names.join(", ")
        ));
    }
    if !applies(cfg, &plan.process, plan.fault) {
        return Err(format!(
            "--fault {}: does not apply to {} (it publishes no topic of the graph)",
            plan.fault.name(),
            plan.process
        ));
    }
    for (key, v, hi) in [
        ("--at", plan.at_s, 86_400.0),
        ("--for", plan.for_s, 3_600.0),
    ] {
        if !(v.is_finite() && (0.0..=hi).contains(&v)) {
            return Err(format!("{key}: expected 0 to {hi} s, found {v}"));
        }
    }
    Ok(())
}

/// The topic a process publishes, by the binary it runs.
fn topic_of(cfg: &WheelchairConfig, process: &str) -> Option<&'static str> {
    let binary = cfg.processes.get(process)?.binary.as_str();
    let base = Path::new(binary).file_name()?.to_str()?;
    Some(match base {
        "stack-plant" => stack_ipc::names::topic::PLANT_STATE,
        "stack-dac" => stack_ipc::names::topic::PLANT_ACTUATOR,
        "stack-mpc" => stack_ipc::names::topic::MPC_PLAN,
        "stack-classifier" => stack_ipc::names::topic::BMI_COMMAND,
        "stack-eeg-source" => stack_ipc::names::topic::BMI_EEG,
        _ => return None,
    })
}

/// Whether `fault` can be applied to `process`: signals to anything; sample faults to a
/// process that publishes a graph topic (the launcher publishes only what it retains).
pub fn applies(cfg: &WheelchairConfig, process: &str, fault: FaultKind) -> bool {
    match fault {
        FaultKind::Kill | FaultKind::Stop(_) => true,
        FaultKind::Corrupt(_) | FaultKind::Rogue | FaultKind::Squat => {
            process != LAUNCHER && topic_of(cfg, process).is_some()
        }
    }
}

fn policy(cfg: &WheelchairConfig, process: &str) -> Policy {
    match cfg.processes.get(process) {
        Some(spec) => Policy {
            restarts: spec.restart != RestartPolicy::Never,
            hang_timeout_ms: spec.hang_timeout_ms,
        },
        None => Policy {
            restarts: true,
            hang_timeout_ms: f64::INFINITY,
        },
    }
}

fn wait_until(deadline: Instant, mut f: impl FnMut() -> bool) -> bool {
    while Instant::now() < deadline {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    f()
}

fn scenario_s(epoch_ns: u64) -> f64 {
    (stack_ipc::clock::monotonic_ns() as i128 - epoch_ns as i128) as f64 * 1e-9
}

fn sleep_until_scenario(epoch_ns: u64, t_s: f64) {
    let left = t_s - scenario_s(epoch_ns);
    if left > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(left));
    }
}

/// Sleeps until scenario time `t_s`; false if the launcher exited before.
fn wait_until_scenario_or_exit(
    launcher: &mut std::process::Child,
    epoch_ns: u64,
    t_s: f64,
) -> bool {
    while scenario_s(epoch_ns) < t_s {
        if let Ok(Some(_)) = launcher.try_wait() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    true
}

/// Tries to open a second publisher on `process`'s topic, again and again for `wait` (a squat:
/// the owner was killed and the slot frees when the launcher cleans up after it); if that
/// succeeds, sends hostile samples for `for_s` s. Returns what happened and whether the slot
/// was taken.
fn rogue(
    cfg: &WheelchairConfig,
    graph: &GraphId,
    process: &str,
    for_s: f64,
    wait: Duration,
) -> (String, bool) {
    let node = match GraphNode::new(graph, &format!("{}_fault_rogue", graph.instance)) {
        Ok(n) => n,
        Err(e) => return (format!("no rogue node: {e}"), false),
    };
    let topic = topic_of(cfg, process).unwrap_or("?");
    let give_up = Instant::now() + wait;
    let limit = cfg.plant.torque_limit_nm;
    macro_rules! attempt {
        ($t:ty, $hostile:expr) => {
            match loop {
                match node.publisher::<$t>() {
                    Err(_) if Instant::now() < give_up => {
                        std::thread::sleep(Duration::from_millis(1))
                    }
                    other => break other,
                }
            } {
                Err(e) => (format!("{topic}: refused ({e})"), false),
                Ok(mut p) => {
                    let until = Instant::now() + Duration::from_secs_f64(for_s);
                    while Instant::now() < until {
                        let mut s: $t = $hostile;
                        stack_ipc::Stamped::header_mut(&mut s).stamp_ns =
                            stack_ipc::clock::monotonic_ns();
                        let _ = p.publish(s);
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    (
                        format!(
                            "{topic}: slot taken (pid {}), hostile samples sent for {for_s} s",
                            std::process::id()
                        ),
                        true,
                    )
                }
            }
        };
    }
    match topic {
        stack_ipc::names::topic::PLANT_ACTUATOR => attempt!(ActuatorCommand, {
            let mut c = ActuatorCommand::default();
            c.dim = 2;
            c.u[0] = limit;
            c.u[1] = -limit;
            c
        }),
        stack_ipc::names::topic::MPC_PLAN => attempt!(MpcPlan, MpcPlan::default()),
        stack_ipc::names::topic::BMI_COMMAND => attempt!(BmiCommand, BmiCommand::default()),
        stack_ipc::names::topic::BMI_EEG => attempt!(EegChunk, EegChunk::default()),
        _ => attempt!(PlantState, PlantState::default()),
    }
}

/// The launched graph: killed and reaped on every way out of [`run_one`].
struct Reaped(std::process::Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

/// One fault run: what its steps share.
struct FaultRun<'a> {
    /// The graph's config.
    cfg: &'a WheelchairConfig,
    /// The fault to inject.
    plan: &'a Plan,
    /// How to run the graph.
    opts: &'a RunOptions,
    /// The run's instance and root.
    graph: GraphId,
    /// Where the child launcher writes its summary.
    summary_path: PathBuf,
}

/// Runs the graph once with `plan`'s fault and judges it.
pub fn run_one(cfg: &WheelchairConfig, plan: &Plan, opts: &RunOptions) -> Result<Outcome, String> {
    check_plan(cfg, plan)?;
    let run = FaultRun {
        cfg,
        plan,
        opts,
        graph: GraphId::new(&opts.instance, &opts.root).map_err(|e| e.to_string())?,
        summary_path: PathBuf::from(format!("{}.summary.json", opts.log.display())),
    };
    let _ = std::fs::remove_file(&run.summary_path);
    let mut cmd = run.launch_command()?;
    let mut launcher = Reaped(cmd.spawn().map_err(|e| format!("stack launch: {e}"))?);
    let launcher = &mut launcher.0;
    let launcher_pid = launcher.id() as i32;
    let epoch_ns = run.wait_for_start(launcher_pid)?;
    let observer = Observer::start(&run.graph, epoch_ns, cfg.plant.watchdog_ms)
        .map_err(|e| format!("instance {}: {e}", opts.instance))?;
    sleep_until_scenario(epoch_ns, plan.at_s);
    let mut ending = Ending::default();
    let applied_s = Some(scenario_s(epoch_ns));
    let victim = if plan.process == LAUNCHER {
        Some(launcher_pid)
    } else {
        procs::children(launcher_pid)
            .get(&plan.process)
            .map(|c| c.pid)
    };
    let before_kill = procs::children(launcher_pid);
    if victim.is_none() && matches!(plan.fault, FaultKind::Kill | FaultKind::Stop(_)) {
        let _ = observer.finish();
        return Err(format!(
            "{} was not running at {} s",
            plan.process, plan.at_s
        ));
    }
    run.inject(victim, &mut ending)?;
    let observed = if plan.process == LAUNCHER && plan.fault == FaultKind::Kill {
        run.after_killed_launcher(launcher, &before_kill, observer, &mut ending)?
    } else {
        run.after_run(launcher, epoch_ns, observer, &mut ending)?
    };
    let _ = std::fs::remove_file(&run.summary_path);
    let verdict = verdict::judge(plan, &policy(cfg, &plan.process), &ending, &observed);
    Ok(Outcome {
        fault: plan.fault.name(),
        plan: plan.clone(),
        applied_s,
        instance: opts.instance.clone(),
        ending,
        observed,
        verdict,
        log: opts.log.clone(),
    })
}

impl FaultRun<'_> {
    /// The child `stack launch` of the run: its output to the log, its summary to
    /// `summary_path`, a corruption armed through the environment, stopped when this tool dies.
    fn launch_command(&self) -> Result<Command, String> {
        let (plan, opts) = (self.plan, self.opts);
        let log = std::fs::File::create(&opts.log)
            .map_err(|e| format!("{}: cannot write the log: {e}", opts.log.display()))?;
        let exe = std::env::current_exe().map_err(|e| format!("the stack binary: {e}"))?;
        let mut cmd = Command::new(exe);
        cmd.arg("launch");
        if let Some(p) = &opts.config_path {
            cmd.arg(p);
        }
        cmd.args(["--duration", &opts.duration_s.to_string()])
            .arg("--summary-json")
            .arg(&self.summary_path)
            .args(["--instance", &opts.instance, "--ipc-root", &opts.root])
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| e.to_string())?)
            .stderr(log)
            .env_remove(ENV);
        if let FaultKind::Corrupt(c) = plan.fault {
            let i = Injection {
                process: plan.process.clone(),
                corruption: c,
                at_s: plan.at_s,
                for_s: plan.for_s,
            };
            cmd.env(ENV, i.to_env());
        }
        // If this tool dies, the graph it launched stops too (cleanly: the plant brakes).
        // SAFETY: prctl(2) in the child before exec, async-signal-safe.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            })
        };
        Ok(cmd)
    }

    /// Waits up to 60 s for every process of the config to run under the launcher; returns the
    /// graph's epoch, ns.
    fn wait_for_start(&self, launcher_pid: i32) -> Result<u64, String> {
        let names: Vec<String> = self.cfg.processes.keys().cloned().collect();
        let started = wait_until(Instant::now() + Duration::from_secs(60), || {
            let c = procs::children(launcher_pid);
            names.iter().all(|n| c.contains_key(n))
        });
        procs::children(launcher_pid)
            .values()
            .find_map(|c| c.epoch_ns)
            .filter(|_| started)
            .ok_or_else(|| {
                format!(
                    "instance {}: the graph did not start within 60 s (see {})",
                    self.opts.instance,
                    self.opts.log.display()
                )
            })
    }

    /// Applies the fault to `victim` (a signal fault needs one); a rogue publisher's attempt
    /// goes into `ending`. A corruption was armed at the launch and needs nothing here.
    fn inject(&self, victim: Option<i32>, ending: &mut Ending) -> Result<(), String> {
        match (self.plan.fault, victim) {
            (FaultKind::Kill, Some(pid)) => {
                procs::signal(pid, libc::SIGKILL).map_err(|e| e.to_string())?
            }
            (FaultKind::Stop(ms), Some(pid)) => {
                procs::signal(pid, libc::SIGSTOP).map_err(|e| e.to_string())?;
                std::thread::sleep(Duration::from_millis(ms));
                // The launcher may have killed it as hung meanwhile (policy `on_hang = restart`).
                let _ = procs::signal(pid, libc::SIGCONT);
            }
            (FaultKind::Rogue, _) => {
                let (what, accepted) = rogue(
                    self.cfg,
                    &self.graph,
                    &self.plan.process,
                    self.plan.for_s,
                    Duration::ZERO,
                );
                ending.rogue = Some(what);
                ending.rogue_accepted = accepted;
            }
            (FaultKind::Squat, Some(pid)) => {
                procs::signal(pid, libc::SIGKILL).map_err(|e| e.to_string())?;
                let (what, taken) = rogue(
                    self.cfg,
                    &self.graph,
                    &self.plan.process,
                    self.plan.for_s,
                    SQUAT_WAIT,
                );
                ending.rogue = Some(what);
                ending.squatted = taken;
            }
            // A signal fault without a victim was refused before.
            (FaultKind::Corrupt(_), _) | (_, None) => {}
        }
        Ok(())
    }

    /// After the launcher was killed: waits up to 10 s for the children it had (`before`) to die,
    /// kills and books those that outlive it, does the next launch's clean-up and books what is
    /// left. Returns what the observer saw.
    fn after_killed_launcher(
        &self,
        launcher: &mut std::process::Child,
        before: &BTreeMap<String, procs::Child>,
        observer: Observer,
        ending: &mut Ending,
    ) -> Result<Observed, String> {
        let _ = launcher.wait();
        ending.exit_code = None;
        let pids: Vec<(String, i32)> = before.values().map(|c| (c.name.clone(), c.pid)).collect();
        wait_until(Instant::now() + Duration::from_secs(10), || {
            pids.iter().all(|(_, p)| !procs::alive(*p))
        });
        for (name, pid) in &pids {
            if procs::alive(*pid) {
                ending.orphans.push(name.clone());
                let _ = procs::signal(*pid, libc::SIGKILL);
            }
        }
        let observed = observer.finish()?;
        // What the next launch of this instance does first.
        supervisor::clean_up_after_a_crash(&self.graph);
        ending.leftovers = stack_ipc::cleanup::leftover_files(&self.graph);
        Ok(observed)
    }

    /// After any other fault: lets the run go to its end, detaches the observer, waits for the
    /// launcher and books its exit code, summary and leftovers. Returns what the observer saw.
    fn after_run(
        &self,
        launcher: &mut std::process::Child,
        epoch_ns: u64,
        observer: Observer,
        ending: &mut Ending,
    ) -> Result<Observed, String> {
        // The observer leaves before the launcher's own clean-up, which needs the graph idle.
        let early = !wait_until_scenario_or_exit(launcher, epoch_ns, self.opts.duration_s - 0.3);
        let observed = observer.finish()?;
        if early {
            // The launcher ended (a failed graph) while the observer was still attached, so its
            // final clean-up had to leave the shared segment: what remains is this tool's doing,
            // and the clean-up the next launch does removes it.
            let _ = launcher.wait();
            supervisor::clean_up_after_a_crash(&self.graph);
        }
        let status = self.wait_for_launcher(launcher)?;
        ending.exit_code = status.code();
        ending.summary = std::fs::read_to_string(&self.summary_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        ending.leftovers = stack_ipc::cleanup::leftover_files(&self.graph);
        Ok(observed)
    }

    /// Waits for the launcher to end, at most 120 s past the run's duration.
    fn wait_for_launcher(
        &self,
        launcher: &mut std::process::Child,
    ) -> Result<std::process::ExitStatus, String> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.opts.duration_s + 120.0);
        loop {
            match launcher.try_wait() {
                Ok(Some(s)) => return Ok(s),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(50))
                }
                _ => {
                    return Err(format!(
                        "instance {}: the launcher did not end within 120 s after the run",
                        self.opts.instance
                    ));
                }
            }
        }
    }
}

/// Prints one outcome (the single-run command).
pub fn print(o: &Outcome) {
    println!(
        "{} {} at {:.2} s (applied {:.2} s): {}",
        o.plan.process,
        o.fault,
        o.plan.at_s,
        o.applied_s.unwrap_or(f64::NAN),
        o.verdict.word()
    );
    for r in &o.verdict.reasons {
        println!("  - {r}");
    }
    println!(
        "  observer: {} states, {} collisions, min clearance {}, {} brake onsets, longest command gap {:.0} ms",
        o.observed.states,
        o.observed.collisions,
        o.observed
            .min_clearance_m
            .map_or("-".into(), |c| format!("{c:.3} m")),
        o.observed.brake_onsets,
        o.observed.longest_command_gap_ms
    );
    if let Some(r) = &o.ending.rogue {
        println!("  rogue publisher: {r}");
    }
    println!("  exit {:?}; log {}", o.ending.exit_code, o.log.display());
}

/// A default instance name for this tool's runs.
pub fn instance_base() -> String {
    format!("fault{}", std::process::id())
}

/// The IPC root for the runs.
pub fn root_of(cfg: &WheelchairConfig, ipc_root: Option<String>) -> String {
    GraphId::root_from(ipc_root.as_deref(), cfg.ipc.root.as_deref())
}
