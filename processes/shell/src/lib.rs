//! What every process shell shares: the command line the launcher gives it ([`ProcessArgs`]),
//! loading the graph config and joining the graph's iceoryx2 instance ([`Joined`]), the scenario
//! clock, and periodic statistics/heartbeats ([`StatsReporter`]).
//!
//! A process started by hand takes the same arguments, so any process of a graph can be run,
//! debugged or replaced (a real driver) on its own.

use clap::Parser;
use stack_config::{AnyConfig, GraphConfig};
use stack_ipc::{GraphId, GraphNode, ProcessStats, Publisher, Subscriber, Topic, clock};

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

/// A process that has loaded its graph and joined its iceoryx2 instance.
pub struct Joined {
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
    /// The wheelchair config; a flexible-arm graph is an error naming this binary (for the
    /// processes that exist only in the wheelchair graph).
    pub fn wheelchair(&self, binary: &str) -> &GraphConfig {
        match &self.scenario {
            AnyConfig::Wheelchair(c) => c,
            AnyConfig::FlexibleArm(_) => {
                fail(binary, "not part of a flexible-arm graph (graph.scenario)")
            }
        }
    }

    /// Scenario time of the monotonic instant `now_ns`, s.
    pub fn scenario_time(&self, now_ns: u64) -> f64 {
        (now_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9
    }
}

/// Parses the command line, loads the config and joins the graph. On any error prints one line
/// `stack-<what>: error: ...` and exits with code 2 (never a panic).
pub fn join(binary: &str) -> Joined {
    stack_ipc::signals::install();
    stack_ipc::signals::die_with_parent();
    let args = ProcessArgs::parse();
    match try_join(&args) {
        Ok(j) => j,
        Err(e) => fail(binary, &e),
    }
}

/// Prints `binary: error: msg` and exits with status 2.
pub fn fail(binary: &str, msg: &str) -> ! {
    eprintln!("{binary}: error: {msg}");
    std::process::exit(2)
}

fn try_join(args: &ProcessArgs) -> Result<Joined, String> {
    let scenario = match &args.config {
        Some(p) => stack_config::load_any(p).map_err(|e| e.to_string())?,
        None => AnyConfig::Wheelchair(Box::new(stack_config::default_wheelchair())),
    };
    let config = scenario.common();
    let instance = args
        .instance
        .clone()
        .unwrap_or_else(|| config.ipc.instance.clone());
    let root = args
        .ipc_root
        .clone()
        .unwrap_or_else(|| config.ipc.root.clone());
    let graph = GraphId::new(&instance, &root).map_err(|e| e.to_string())?;
    if !config.processes.contains_key(&args.name) {
        return Err(format!(
            "--name {}: no [processes.{}] in the graph config",
            args.name, args.name
        ));
    }
    std::fs::create_dir_all(&graph.root).map_err(|e| format!("ipc root {}: {e}", graph.root))?;
    let node = GraphNode::new(&graph, &format!("{}_{}", graph.instance, args.name))
        .map_err(|e| e.to_string())?;
    Ok(Joined {
        scenario,
        graph,
        node,
        epoch_ns: args.epoch_ns.unwrap_or_else(clock::monotonic_ns),
        name: args.name.clone(),
    })
}

/// Drains `sub` and returns the newest sample that passes `check` (None if none arrived); a
/// rejected sample is counted in `stats`, a port error printed as `binary: error`.
pub fn newest_valid<T: Topic, E: std::fmt::Display>(
    binary: &str,
    sub: &Subscriber<T>,
    stats: &mut StatsReporter,
    check: impl Fn(&T) -> Result<(), E>,
) -> Option<T> {
    let mut newest = None;
    loop {
        match sub.receive() {
            Ok(Some(v)) => match check(&v) {
                Ok(()) => newest = Some(v),
                Err(e) => stats.reject(binary, &e),
            },
            Ok(None) => return newest,
            Err(e) => {
                eprintln!("{binary}: {e}");
                return newest;
            }
        }
    }
}

/// Publishes [`ProcessStats`] a few times a second and once more at exit.
pub struct StatsReporter {
    /// The statistics; the process updates them in its loop.
    pub stats: ProcessStats,
    publisher: Option<Publisher<ProcessStats>>,
    interval_ns: u64,
    last_ns: u64,
}

impl StatsReporter {
    /// A reporter for this process; a failing stats port only disables reporting.
    pub fn new(joined: &Joined) -> Self {
        let publisher = match joined.node.publisher::<ProcessStats>() {
            Ok(p) => Some(p),
            Err(e) => {
                eprintln!("{}: warning: no stats port: {e}", joined.name);
                None
            }
        };
        Self {
            stats: ProcessStats::for_process(&joined.name),
            publisher,
            interval_ns: 200_000_000,
            last_ns: 0,
        }
    }

    /// True when the next periodic sample is due (compute costly fields only then).
    pub fn due(&self, now_ns: u64) -> bool {
        now_ns.saturating_sub(self.last_ns) >= self.interval_ns
    }

    /// Publishes if the interval has passed.
    pub fn maybe_publish(&mut self, now_ns: u64) {
        if self.due(now_ns) {
            self.publish(now_ns);
        }
    }

    /// Copies a ticker's counts and lateness quantiles (p50, p99, max) into the stats.
    pub fn record_ticker(&mut self, ticker: &stack_ipc::clock::Ticker) {
        let st = &mut self.stats;
        st.loops = ticker.ticks;
        st.deadline_misses = ticker.deadline_misses;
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

    /// Counts a rejected input sample and reports the first few on stderr.
    pub fn reject(&mut self, binary: &str, e: &dyn std::fmt::Display) {
        self.stats.rejected_samples += 1;
        if self.stats.rejected_samples <= 3 {
            eprintln!("{binary}: rejected: {e}");
        }
    }

    /// The last sample before exit.
    pub fn publish_final(&mut self) {
        self.stats.exiting = 1;
        self.publish(clock::monotonic_ns());
    }
}
