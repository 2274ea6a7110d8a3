//! What every process shell shares: the command line the launcher gives it ([`ProcessArgs`]),
//! loading the graph config and joining the graph's iceoryx2 instance ([`Joined`]), typed ports
//! that end the process with a one-line error when they cannot be opened, draining the newest
//! valid sample ([`newest_valid`]), periodic statistics and heartbeats ([`StatsReporter`]), and
//! the periodic loop itself ([`Loop`]: absolute deadlines, stop flag, stats, final report).
//!
//! A process's `main` joins, matches exhaustively on the scenario to build its core, and hands
//! the core to one loop; what differs per robot lives in the cores. A process started by hand
//! takes the same arguments, so any process of a graph can be run, debugged or replaced (a real
//! driver) on its own.

pub mod memory;
pub mod realtime;

pub use stack_ipc::procs;

use clap::Parser;
use stack_config::{AnyConfig, ConfigError};
use stack_ipc::names::NameError;
use stack_ipc::{
    Counters, GraphId, GraphNode, IpcError, ProcessStats, Publisher, Subscriber, Topic, clock,
    fault,
};

/// The arguments every process of the graph takes.
#[derive(Debug, Clone, Parser)]
pub struct ProcessArgs {
    /// Graph config file (the launcher passes the file it runs; default: the built-in scenario).
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// This process's name in the graph (`[processes.NAME]`).
    #[arg(long)]
    pub name: String,
    /// Overrides `ipc.instance` (the graph instance prefix).
    #[arg(long)]
    pub instance: Option<String>,
    /// Overrides `ipc.root` (the iceoryx2 root directory).
    #[arg(long)]
    pub ipc_root: Option<String>,
    /// CLOCK_MONOTONIC ns of scenario time 0 (default: now).
    #[arg(long)]
    pub epoch_ns: Option<u64>,
}

/// Why a process cannot join its graph: each message is the one line `binary: error: ...` ends
/// the process with.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    /// The graph config cannot be loaded.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The instance prefix or the ipc root is not usable.
    #[error(transparent)]
    Name(#[from] NameError),
    /// `--name` names no process of the graph config.
    #[error("--name {name}: no [processes.{name}] in the graph config")]
    NotInGraph {
        /// The `--name` value.
        name: String,
    },
    /// The iceoryx2 node cannot be created.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The fault injection of the environment cannot be read.
    #[error(transparent)]
    Fault(#[from] fault::FaultError),
}

/// A process that has loaded its graph and joined its iceoryx2 instance.
pub struct Joined {
    /// The binary's name, for messages (`stack-dac`).
    pub binary: &'static str,
    /// The graph config (either scenario).
    pub scenario: AnyConfig,
    /// The graph id (instance prefix, root).
    pub graph: GraphId,
    /// This process's node.
    pub node: GraphNode,
    /// Scenario time origin, CLOCK_MONOTONIC ns.
    pub epoch_ns: u64,
    /// This process's name.
    pub name: String,
}

impl Joined {
    /// Scenario time of the monotonic instant `now_ns`, s.
    pub fn scenario_time(&self, now_ns: u64) -> f64 {
        (now_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9
    }

    /// A subscriber of `T`; on failure the process ends with a one-line error (exit 2).
    pub fn subscriber<T: Topic>(&self) -> Subscriber<T> {
        self.node
            .subscriber::<T>()
            .unwrap_or_else(|e| fail(self.binary, &e.to_string()))
    }

    /// A publisher of `T`; on failure the process ends with a one-line error (exit 2).
    pub fn publisher<T: Topic>(&self) -> Publisher<T> {
        self.node
            .publisher::<T>()
            .unwrap_or_else(|e| fail(self.binary, &e.to_string()))
    }

    /// Ends the process with a one-line error (exit 2).
    pub fn fail(&self, msg: &str) -> ! {
        fail(self.binary, msg)
    }

    /// The launcher's retained sample (the last manoeuvre and plant state of this graph), waiting
    /// up to `wait_ms` for it; None when no launcher publishes one (a process started by hand).
    pub fn retained(&self, wait_ms: u64) -> Option<stack_ipc::Retained> {
        let sub = self.node.subscriber::<stack_ipc::Retained>().ok()?;
        let until = clock::monotonic_ns() + wait_ms * 1_000_000;
        loop {
            if let Ok(Some(r)) = sub.latest() {
                return Some(r);
            }
            if clock::monotonic_ns() >= until || stack_ipc::signals::stop_requested() {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    /// Ends the process for a scenario it has no part in.
    pub fn not_in(&self, scenario: &str) -> ! {
        fail(
            self.binary,
            &format!("not part of a {scenario} graph (graph.scenario)"),
        )
    }
}

/// Parses the command line, loads the config and joins the graph. On any error prints one line
/// `stack-<what>: error: ...` and exits with code 2 (never a panic).
pub fn join(binary: &'static str) -> Joined {
    join_with(binary, &ProcessArgs::parse())
}

/// [`join`] with arguments the process parsed itself (a binary with options of its own
/// flattens [`ProcessArgs`] into its parser, e.g. a driver's `--bus`).
pub fn join_with(binary: &'static str, args: &ProcessArgs) -> Joined {
    // Nothing this process creates is readable or writable by other users.
    // SAFETY: umask(2) only sets the process's file mode creation mask.
    unsafe { libc::umask(0o077) };
    // Before any solver or port allocates: freed memory is kept, not page-faulted back in.
    memory::keep_freed_memory();
    stack_ipc::signals::install();
    stack_ipc::signals::die_with_parent();
    match try_join(binary, args) {
        Ok(j) => j,
        Err(e) => fail(binary, &e.to_string()),
    }
}

/// Prints `binary: error: msg` and exits with status 2.
pub fn fail(binary: &str, msg: &str) -> ! {
    eprintln!("{binary}: error: {msg}");
    std::process::exit(2)
}

fn try_join(binary: &'static str, args: &ProcessArgs) -> Result<Joined, JoinError> {
    let scenario = match &args.config {
        Some(p) => stack_config::load_any(p)?,
        None => AnyConfig::Wheelchair(Box::new(stack_config::default_wheelchair())),
    };
    let config = scenario.common();
    let graph = GraphId::resolve(
        args.instance.as_deref(),
        &config.ipc.instance,
        args.ipc_root.as_deref(),
        config.ipc.root.as_deref(),
    )?;
    if !config.processes.contains_key(&args.name) {
        return Err(JoinError::NotInGraph {
            name: args.name.clone(),
        });
    }
    graph.prepare_root()?;
    let node = GraphNode::new(&graph, &format!("{}_{}", graph.instance, args.name))?;
    // Started by hand (no launcher), this node may have created the global segment.
    stack_ipc::cleanup::restrict_permissions(&graph);
    let epoch_ns = args.epoch_ns.unwrap_or_else(clock::monotonic_ns);
    // `stack fault` corrupts this process's samples when the injection names it.
    if let Some(i) = fault::Injection::from_env()?.filter(|i| i.process == args.name) {
        eprintln!(
            "{binary}: fault injection armed: {} from t = {} s for {} s",
            i.corruption.name(),
            i.at_s,
            i.for_s
        );
        fault::arm(&i, epoch_ns);
    }
    Ok(Joined {
        binary,
        scenario,
        graph,
        node,
        epoch_ns,
        name: args.name.clone(),
    })
}

/// Drains `sub` and returns the newest sample that passes `check` (None if none arrived); a
/// rejected sample is counted in `stats`, a port error printed as `binary: error`.
pub fn newest_valid<T: Topic, V, E: std::fmt::Display>(
    sub: &Subscriber<T>,
    stats: &mut StatsReporter,
    check: impl Fn(&T) -> Result<V, E>,
) -> Option<V> {
    let mut newest = None;
    for_each_valid(sub, stats, check, |v| newest = Some(v));
    newest
}

/// Drains `sub` oldest first and hands every sample that passes `check` to `f`; rejected
/// samples are counted in `stats`.
pub fn for_each_valid<T: Topic, V, E: std::fmt::Display>(
    sub: &Subscriber<T>,
    stats: &mut StatsReporter,
    check: impl Fn(&T) -> Result<V, E>,
    mut f: impl FnMut(V),
) {
    let before = sub.foreign().count;
    loop {
        match sub.receive() {
            Ok(Some(v)) => match check(&v) {
                Ok(v) => f(v),
                Err(e) => stats.reject(&e),
            },
            Ok(None) => break,
            Err(e) => {
                eprintln!("{}: {e}", stats.binary);
                break;
            }
        }
    }
    let foreign = sub.foreign();
    if foreign.count > before {
        stats.refuse_foreign(sub.service(), foreign.count - before, foreign.last_pid);
    }
}

/// Publishes [`ProcessStats`] a few times a second and once more at exit.
pub struct StatsReporter {
    /// The statistics; the process updates them in its loop.
    pub stats: ProcessStats,
    binary: &'static str,
    publisher: Option<Publisher<ProcessStats>>,
    interval_ns: u64,
    last_ns: u64,
    misses: u64,
}

impl StatsReporter {
    /// A reporter for this process; a failing stats port only disables reporting.
    pub fn new(joined: &Joined) -> Self {
        let publisher = match joined.node.publisher::<ProcessStats>() {
            Ok(p) => Some(p),
            Err(e) => {
                eprintln!("{}: warning: no stats port: {e}", joined.binary);
                None
            }
        };
        Self {
            stats: ProcessStats::for_process(&joined.name),
            binary: joined.binary,
            publisher,
            interval_ns: 200_000_000,
            last_ns: 0,
            misses: 0,
        }
    }

    /// True when the next periodic sample is due (compute costly fields only then).
    pub fn due(&self, now_ns: u64) -> bool {
        now_ns.saturating_sub(self.last_ns) >= self.interval_ns
    }

    /// Stores the role's counters.
    pub fn set<C: Counters>(&mut self, c: &C) {
        self.stats.set_counters(c);
    }

    /// Copies a ticker's counts and lateness quantiles (p50, p99, max) into the stats.
    pub fn record_ticker(&mut self, ticker: &clock::Ticker) {
        let st = &mut self.stats;
        st.loops = ticker.ticks;
        st.deadline_misses = ticker.deadline_misses + self.misses;
        st.lateness_ns = [
            ticker.lateness_quantile(0.5),
            ticker.lateness_quantile(0.99),
            ticker.max_late_ns,
        ];
    }

    /// Publishes now.
    pub fn publish(&mut self, now_ns: u64) {
        self.last_ns = now_ns;
        self.stats.header.stamp_ns = now_ns;
        if let Some(p) = &mut self.publisher {
            let _ = p.publish(self.stats);
        }
    }

    /// Counts a deadline the process missed in its own work (a late or failed solve), beside the
    /// late wake-ups its ticker counts.
    pub fn miss(&mut self) {
        self.misses += 1;
        self.stats.deadline_misses += 1;
    }

    /// Counts a rejected input sample and reports the first few on stderr.
    pub fn reject(&mut self, e: &dyn std::fmt::Display) {
        self.stats.rejected_samples += 1;
        if self.stats.rejected_samples <= 3 {
            eprintln!("{}: rejected: {e}", self.binary);
        }
    }

    /// Counts `n` samples on `service` refused because process `pid`, outside the graph, sent
    /// them ([`stack_ipc::origin`]); the first few refusals are reported on stderr.
    pub fn refuse_foreign(&mut self, service: &str, n: u64, pid: i32) {
        let first = self.stats.foreign_samples == 0;
        self.stats.foreign_samples += n;
        if first {
            let who = stack_ipc::procs::cmdline(pid).join(" ");
            eprintln!(
                "{}: refused {n} sample(s) on {service} from pid {pid} ({}), outside the graph",
                self.binary,
                if who.is_empty() { "gone" } else { &who }
            );
        }
    }

    /// The last sample before exit.
    pub fn publish_final(&mut self) {
        self.stats.exiting = 1;
        self.publish(clock::monotonic_ns());
    }
}

/// One tick of a [`Loop`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The absolute deadline this tick was scheduled for, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    /// When the loop woke up, ns (>= the deadline).
    pub now_ns: u64,
    /// The next tick's deadline, ns: a body may wait for work until then, never longer.
    pub next_ns: u64,
}

/// A process's periodic loop on absolute deadlines (`clock_nanosleep(TIMER_ABSTIME)`), with its
/// stats: every process runs exactly one.
pub struct Loop {
    ticker: clock::Ticker,
    period_ns: u64,
    /// The process's statistics and heartbeats.
    pub stats: StatsReporter,
}

impl Loop {
    /// A loop at `rate_hz` (validated by the config) for process `j`; a wake-up later than one
    /// period is a deadline miss.
    ///
    /// The calling thread becomes the loop thread: it gets the process's
    /// `[processes.NAME.realtime]` settings here, then the name `NAME-loop`; a refused setting
    /// is a warning on stderr, or under `required = true` ends the process (exit 2). What it
    /// got goes into every stats sample.
    pub fn new(j: &Joined, rate_hz: f64) -> Self {
        let spec = j
            .scenario
            .common()
            .processes
            .get(&j.name)
            .and_then(|p| p.realtime.as_ref());
        let applied = realtime::apply(spec, &j.name).unwrap_or_else(|e| j.fail(&e.to_string()));
        for w in &applied.warnings {
            eprintln!("{}: warning: {w}", j.binary);
        }
        // Named after the settings are applied: a thread seen by its name has them.
        realtime::name_this_thread(&realtime::thread_name(&j.name));
        let mut stats = StatsReporter::new(j);
        stats.stats.realtime = applied.got;
        let period_ns = clock::period_ns(rate_hz);
        let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
        ticker.set_spin_ns(spec.map_or(0, |s| u64::from(s.spin_us) * 1000));
        Self {
            ticker,
            period_ns,
            stats,
        }
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Runs `body` once per period until SIGTERM / SIGINT, stores the counters it returns and
    /// publishes the stats when due; publishes the final stats at the end and returns the
    /// loop's lateness line for the exit report.
    pub fn run<C: Counters>(
        &mut self,
        mut body: impl FnMut(Tick, &mut StatsReporter) -> C,
    ) -> String {
        self.run_until(|tick, stats| {
            let c = body(tick, stats);
            (c, !stack_ipc::signals::stop_requested())
        })
    }

    /// Like [`Loop::run`], but the body decides when to end: it returns its counters and whether
    /// to go on (a plant brakes to standstill after a stop request before it ends).
    pub fn run_until<C: Counters>(
        &mut self,
        mut body: impl FnMut(Tick, &mut StatsReporter) -> (C, bool),
    ) -> String {
        loop {
            let (deadline_ns, now_ns) = self.ticker.wait();
            let tick = Tick {
                deadline_ns,
                now_ns,
                next_ns: deadline_ns + self.period_ns,
            };
            let (counters, go_on) = body(tick, &mut self.stats);
            self.stats.set(&counters);
            let after = clock::monotonic_ns();
            let body = &mut self.stats.stats.max_body_ns;
            *body = (*body).max(after.saturating_sub(now_ns));
            if self.stats.due(after) {
                self.stats.record_ticker(&self.ticker);
                self.stats.publish(after);
            }
            if !go_on {
                break;
            }
        }
        self.stats.record_ticker(&self.ticker);
        self.stats.publish_final();
        self.ticker.lateness_summary()
    }
}
