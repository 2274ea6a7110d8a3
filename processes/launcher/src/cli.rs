//! The command line of `stack`: every subcommand and its arguments (clap definitions only).

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// A `--duration` in seconds: finite, > 0 and at most a day (the bound every run keeps, so a
/// typo such as 1e300 is refused instead of running without end).
pub fn seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= MAX_SECONDS => Ok(v),
        Ok(v) => Err(format!("expected seconds in (0, {MAX_SECONDS}], found {v}")),
        Err(_) => Err(format!("expected a number of seconds, found {s:?}")),
    }
}

/// `stack --help`'s two lists, each command with a line of its own (the whole description is
/// `stack COMMAND --help`'s): running and operating a graph, then the lab's studies and design
/// tools. A test holds them to the subcommands, each in exactly one list.
pub const OPERATE: &[(&str, &str)] = &[
    (
        "launch",
        "start the process graph of a config, supervise it, print a summary",
    ),
    ("check", "validate a config and find every process binary"),
    (
        "config",
        "show a config as the processes read it, each value with its file",
    ),
    (
        "top",
        "the running graph, live: processes, topic rates, latencies",
    ),
    (
        "fault",
        "one injected fault, or the fault matrix, judged SAFE or UNSAFE",
    ),
    ("plot", "figures of a recording (stack launch --record)"),
    ("replay", "publish a recording's topics again into a graph"),
    ("deploy", "write the graph's systemd unit"),
    (
        "rt-check",
        "the DAC loop's lateness with and without real-time settings",
    ),
    (
        "iox2-config",
        "let the upstream iox2 CLI see a graph instance",
    ),
];
/// The lab's commands: the scenario runner's studies, the synthesis, the BMI.
pub const STUDY: &[(&str, &str)] = &[
    (
        "simulate",
        "the scenario on a simulated clock, its report as JSON",
    ),
    (
        "mpc-step",
        "one MPC step: gamma, the input plan, iterations, time",
    ),
    (
        "dac-study",
        "seed 000 §5: the adaptive DAC's orders and boundary rules",
    ),
    (
        "robust-study",
        "seed 000 §6: each controller over the plant's (l, c) box",
    ),
    ("sweep", "the runner over a grid of any numeric config keys"),
    ("figures", "seed 000 Figs. 7-10"),
    (
        "synth",
        "seed 001: design LQG, MPC and the Youla-robustified MPCs",
    ),
    (
        "arm-study",
        "seed 001 §5: frequency and time responses, Table 1",
    ),
    (
        "bmi",
        "train, evaluate and replay the EEG classifier; the closed loop",
    ),
];

/// The command line with `stack --help` in the two lists of [`OPERATE`] and [`STUDY`].
pub fn command() -> clap::Command {
    use clap::CommandFactory;
    let list = |cmds: &[(&str, &str)]| -> String {
        cmds.iter()
            .map(|(n, what)| format!("  {n:<13} {what}\n"))
            .collect()
    };
    let template = format!(
        "{{about-with-newline}}\n{{usage-heading}} {{usage}}\n\nOperate a graph:\n{}\nStudy and design:\n{}\n  help          the whole description and every flag of a command (also COMMAND --help)\n\nOptions:\n{{options}}\n",
        list(OPERATE),
        list(STUDY)
    );
    Cli::command().help_template(template)
}

/// The longest run any command takes, s (a day).
pub const MAX_SECONDS: f64 = 86_400.0;

#[derive(Parser)]
#[command(
    name = "stack",
    version,
    about = "BMI wheelchair / flexible robot control stack"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum ConfigCommand {
    /// Print the resolved config (valid TOML), each value followed by `# FILE` that set it; the
    /// config is validated first, so what is shown is what `stack launch` runs.
    Show {
        /// Graph config (a plain file or an overlay).
        config: PathBuf,
        /// Only the merged TOML, without the provenance comments.
        #[arg(long)]
        plain: bool,
    },
}

#[derive(Subcommand)]
pub enum BmiCommand {
    /// Train: features, C by cross-validation, backward electrode selection (nested CV), model file.
    Train {
        /// EDF+ recordings with T0 / T1 / T2 annotations.
        #[arg(long, num_args = 1.., required = true)]
        edf: Vec<PathBuf>,
        /// Model file to write.
        #[arg(long)]
        out: PathBuf,
        /// Window step inside a segment, ms (the seed reads every 100 ms; larger is faster).
        #[arg(long, default_value_t = 100)]
        step_ms: u32,
        /// Lower edge of the twelve 2 Hz components of the Welch features, Hz (default 4: band
        /// 4-28 Hz); refused with `--features tangent` or `riemann`, whose band is a fixed 8-30 Hz
        /// filter.
        #[arg(long)]
        band_lo_hz: Option<f64>,
        /// Standardise each recording by running statistics with this time constant, s
        /// (absent: one global standardisation, the seed's).
        #[arg(long)]
        adapt_tau_s: Option<f64>,
        /// Feature family: `welch` (the seed's 156 log-power features, electrode selection),
        /// `tangent` (8-30 Hz covariance in the log-Euclidean tangent space, every electrode) or
        /// `riemann` (the same covariance re-centred at the recording's running Riemannian mean).
        #[arg(long, default_value = "welch")]
        features: String,
    },
    /// Replay a recording through the online path (2 s window, a decision every 100 ms,
    /// debouncing): false evasions per minute at rest, detection and latency in imagery.
    Replay {
        /// Model file.
        #[arg(long)]
        model: PathBuf,
        /// EDF+ recording.
        #[arg(long)]
        edf: PathBuf,
        /// A decision must be stable this long, ms.
        #[arg(long, default_value_t = 500)]
        hold_ms: u32,
        /// ... with at least this probability.
        #[arg(long, default_value_t = 0.6)]
        threshold: f64,
        /// No new evasion within this time after one, ms.
        #[arg(long, default_value_t = 3000)]
        refractory_ms: u32,
        /// Also write every decision (window end sample, SVM vote, debounced class,
        /// probabilities) as JSON lines to this file.
        #[arg(long)]
        decisions: Option<PathBuf>,
    },
    /// The real EEG in the closed loop: N trials of the scenario on the runner, each with the
    /// cued replay of FILE (rest, then from the obstacle's appearance an imagery segment of the
    /// intended side), both sides alternating; collisions, evasions, guard stops, latency.
    ClosedLoop {
        /// Model file.
        #[arg(long)]
        model: PathBuf,
        /// EDF+ recording with T0 / T1 / T2 annotations.
        #[arg(long)]
        edf: PathBuf,
        /// Trials.
        #[arg(long, default_value_t = 10)]
        trials: u32,
        /// Graph config (default: the built-in config/wheelchair.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Simulated seconds per trial (default: graph.duration_s, else 20).
        #[arg(long, value_parser = seconds)]
        duration: Option<f64>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a model on EDF+ recordings (--model), or the training methods on held-out
    /// runs (--held-out: for every run, train on the others and test on it): 3-class,
    /// left/right and rest/task.
    Eval {
        /// Model file (without --held-out).
        #[arg(
            long,
            required_unless_present = "held_out",
            conflicts_with = "held_out"
        )]
        model: Option<PathBuf>,
        /// EDF+ recordings (with --held-out: the runs, each held out once).
        #[arg(long, num_args = 1.., required = true)]
        edf: Vec<PathBuf>,
        /// Leave-one-run-out evaluation of the training methods.
        #[arg(long)]
        held_out: bool,
        /// Methods to evaluate with --held-out (comma-separated): plain, plain-adaptive,
        /// seed-trials, seed-runs, adaptive-runs, tangent, tangent-adaptive, riemann,
        /// riemann-adaptive, chosen.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "plain,seed-trials,seed-runs,adaptive-runs"
        )]
        method: Vec<String>,
        /// With --held-out: window step inside a segment, ms.
        #[arg(long, default_value_t = 100)]
        step_ms: u32,
        /// With --held-out: also left/right and rest/task by a model trained for each task
        /// alone (the same features, C and standardisation).
        #[arg(long)]
        per_task: bool,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
pub enum Command {
    /// Start every process of the graph, supervise it, stop it cleanly and print a summary.
    /// Exit 0 clean, 1 when the graph failed, 3 when it ran but ended degraded, 2 on an error
    /// (a bad config or argument, a required real-time setting refused).
    Launch(LaunchArgs),
    /// Run the scenario in-process on a simulated clock (no IPC) and print its report as JSON.
    Simulate(SimulateArgs),
    /// The adaptive DAC study: orders [0] / [0,1] / [0,1,2] / [1] / [2] x boundary rules on the
    /// same manoeuvre (scenario runner); prints a Markdown table and writes SVG figures.
    DacStudy(DacStudyArgs),
    /// The robustness study of seed 000 §6: each controller over a 5 x 5 grid of the plant's true
    /// (l, c) (scenario runner); prints a Markdown table.
    RobustStudy(RobustStudyArgs),
    /// Solve one MPC step and print gamma, the whole input plan, status, iterations and solve time.
    MpcStep(MpcStepArgs),
    /// Seed 001: design LQG, MPC0, RMPC0, RMPC1, RMPC1r for the flexible arm from the graph config
    /// and write the controller file the mpc process loads (synth.controller_file).
    Synth(SynthArgs),
    /// Seed 001 §5 on this model: frequency analysis (Fig. 6-8, 11), nonlinear step and
    /// disturbance responses (Fig. 9-10), structured robustness (Table 1); SVG figures and tables.
    ArmStudy(ArmStudyArgs),
    /// The BMI classifier: train a model from EDF files, evaluate it or the training methods,
    /// replay a recording through the online path, run the real EEG in the closed loop.
    Bmi(BmiArgs),
    /// Run the graph with one injected fault and judge it SAFE or UNSAFE; with --matrix, every
    /// process x every fault x --seeds random times inside the evasion manoeuvre. Exit 0 when
    /// SAFE (with --matrix: every run), 1 otherwise, 2 on an error (a bad config or argument).
    Fault(FaultArgs),
    /// The running graph, live: processes from their heartbeats, topics with rate, newest
    /// sample's age and stamp-to-receipt latency.
    Top(TopArgs),
    /// Write the iceoryx2 config file that lets the upstream `iox2` CLI see a graph instance
    /// (`iox2 service list` / `iox2 service hz` read ./config/iceoryx2.toml).
    Iox2Config(Iox2ConfigArgs),
    /// The scenario runner over a grid of config keys (`l` and `c` are the true plant's
    /// half-track and friction; any numeric key by dotted path, `world.obstacles.0.y_m`), every
    /// case for every controller, in parallel; writes sweep.md, sweep.csv and figures.
    Sweep(SweepArgs),
    /// Seed 000 Figs. 7-10 on this model: one obstacle of two sizes and two obstacles, nominal
    /// and minimax-rt MPC over the (l, c) box; figures and the table into --out.
    Figures(FiguresArgs),
    /// Figures of a recording (`stack launch --record RUN.mcap`): the C.G. trajectory with the
    /// obstacles, the reference path and the guard's stops; v, ω, torques, the DAC's order and
    /// mode; the BMI decisions; the solver's time per plan; for the arm q, set-point, torques.
    Plot(PlotArgs),
    /// Publish a recording's topics (stack launch --record) again into a graph instance at their
    /// recorded times, e.g. a recorded plan stream into a graph without the MPC.
    Replay(ReplayArgs),
    /// A graph config as the processes read it: `show` prints an overlay merged with its bases
    /// (`extends`), every value with the file it came from.
    Config(ConfigArgs),
    /// Validate a graph config (and that every process binary can be found).
    Check(CheckArgs),
    /// The DAC loop's lateness with and without the config's real-time settings, the graph
    /// launched twice under the same CPU stress.
    RtCheck(crate::rt_check::Options),
    /// Write deployment files for a graph: `--systemd DIR` writes its service unit and a README.
    Deploy(DeployArgs),
}

/// The arguments of `stack launch`.
#[derive(clap::Args)]
pub struct LaunchArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Stop after this many seconds (default: graph.duration_s, else until Ctrl-C).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Also write the summary as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Override ipc.instance (graph instance prefix).
    #[arg(long)]
    pub instance: Option<String>,
    /// Override ipc.root (iceoryx2 root directory).
    #[arg(long)]
    pub ipc_root: Option<String>,
    /// Record every topic to this MCAP file (adds the process `recorder`; over
    /// `[recorder] path`).
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// The arguments of `stack simulate`.
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Simulated seconds (default: graph.duration_s, else 20).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Include the trajectory, one sample per MPC period (wheelchair configs; a flexible-arm
    /// report has none).
    #[arg(long)]
    pub trace: bool,
}

/// The arguments of `stack dac-study`.
#[derive(clap::Args)]
pub struct DacStudyArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Simulated seconds (default: graph.duration_s, else 20).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Directory for dac_study.md, dac_sampling_functions.svg, dac_waveforms.svg.
    #[arg(long, default_value = "target/figures")]
    pub out: PathBuf,
}

/// The arguments of `stack robust-study`.
#[derive(clap::Args)]
pub struct RobustStudyArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Simulated seconds per run (default: graph.duration_s, else 20).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Grid points per axis.
    #[arg(long, default_value_t = 5)]
    pub grid: usize,
    /// Also compare at this horizon including minimax-exact (the slow one: ~45 ms per step
    /// at N = 10 in a release build, ~11 s per case of 200 steps); 0 skips it.
    #[arg(long, default_value_t = 0)]
    pub exact_horizon: usize,
    /// Run the minimax rows once per scale of their disturbance bound, e.g. 1,0.3,0.1, each
    /// in 1e-6..=1e3 (it replaces `mpc.minimax.disturbance_scale`; default: the config's):
    /// what the bound's pessimism costs each robust controller. The nominal rows run once.
    #[arg(long, value_delimiter = ',')]
    pub disturbance_scale: Vec<f64>,
    /// Write the table and the per-point results (JSON) into this directory.
    #[arg(long, default_value = "target/figures")]
    pub out: PathBuf,
}

/// The arguments of `stack mpc-step`.
#[derive(clap::Args)]
pub struct MpcStepArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Measured state "v,omega", m/s and rad/s (default 0,0); the chair is at its initial pose
    /// on the path.
    #[arg(long)]
    pub state: Option<String>,
    /// Controller (default: the config's).
    #[arg(long)]
    pub controller: Option<String>,
    /// Horizon (default: the config's).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Print JSON (default: a short text summary).
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `stack synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Flexible-arm graph config.
    pub config: PathBuf,
    /// Write the controller file here instead of synth.controller_file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print Clarabel's iteration log.
    #[arg(long)]
    pub verbose: bool,
}

/// The arguments of `stack arm-study`.
#[derive(clap::Args)]
pub struct ArmStudyArgs {
    /// Flexible-arm graph config.
    pub config: PathBuf,
    /// Controller file (default: synth.controller_file).
    #[arg(long)]
    pub controllers: Option<PathBuf>,
    /// Directory for arm_study.md and the figures.
    #[arg(long, default_value = "target/figures")]
    pub out: PathBuf,
    /// Simulated seconds per nonlinear run.
    #[arg(long, default_value_t = 5.0, value_parser = seconds)]
    pub duration: f64,
}

/// The arguments of `stack bmi`.
#[derive(clap::Args)]
pub struct BmiArgs {
    #[command(subcommand)]
    pub command: BmiCommand,
}

/// The arguments of `stack fault`.
#[derive(clap::Args)]
pub struct FaultArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// The victim: a process of the config, or `launcher`.
    #[arg(long, required_unless_present = "matrix")]
    pub process: Option<String>,
    /// kill | stop:MS | nan | stale | flood | rogue | squat.
    #[arg(long, required_unless_present = "matrix")]
    pub fault: Option<String>,
    /// Scenario time of the fault, s (default: drawn from --seed inside the evasion).
    #[arg(long)]
    pub at: Option<f64>,
    /// How long nan / stale / flood samples or a rogue or squatting publisher last, s.
    #[arg(long = "for", default_value_t = 1.0)]
    pub for_s: f64,
    /// Seconds per run.
    #[arg(long, default_value_t = 14.0, value_parser = seconds)]
    pub duration: f64,
    /// Seed of the random fault times.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the run's outcome (the launcher's summary, the fault, when it was applied, what
    /// the observer saw, the verdict) as JSON.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Every process x every fault.
    #[arg(long)]
    pub matrix: bool,
    /// Random times per matrix cell.
    #[arg(long, default_value_t = 1)]
    pub seeds: u32,
    /// Matrix runs at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Only these cells: `process`, `fault` or `process:fault`, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// The matrix's `stop:MS`.
    #[arg(long, default_value_t = 3000)]
    pub stop_ms: u64,
    /// Scenario window of the fault times "A,B", s (default: the scripted evasion).
    #[arg(long)]
    pub window: Option<String>,
    /// Write the matrix (every run) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Directory of the runs' logs (default: a folder in the system's temp dir).
    #[arg(long)]
    pub logs: Option<PathBuf>,
    /// Instance prefix of the runs (default: fault<pid>).
    #[arg(long)]
    pub instance: Option<String>,
    /// Override ipc.root.
    #[arg(long)]
    pub ipc_root: Option<String>,
}

/// The arguments of `stack top`.
#[derive(clap::Args)]
pub struct TopArgs {
    /// Graph config whose ipc.instance / ipc.root to watch (default: the built-in one).
    pub config: Option<PathBuf>,
    /// Override ipc.instance.
    #[arg(long)]
    pub instance: Option<String>,
    /// Override ipc.root.
    #[arg(long)]
    pub ipc_root: Option<String>,
    /// One view, then exit: 0 when a process was seen, 1 when the instance's services exist
    /// but no process answered, 2 when nothing of the instance is there.
    #[arg(long)]
    pub once: bool,
    /// With --once: print JSON.
    #[arg(long)]
    pub json: bool,
    /// Seconds per view.
    #[arg(long, default_value_t = 1.0)]
    pub window: f64,
}

/// The arguments of `stack iox2-config`.
#[derive(clap::Args)]
pub struct Iox2ConfigArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Override ipc.instance.
    #[arg(long)]
    pub instance: Option<String>,
    /// Override ipc.root.
    #[arg(long)]
    pub ipc_root: Option<String>,
    /// Where to write it.
    #[arg(long, default_value = "config/iceoryx2.toml")]
    pub out: PathBuf,
}

/// The arguments of `stack sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// KEY=LO:HI:N[,KEY=LO:HI:N...] (N values, ends included) or KEY=V.
    #[arg(long, default_value = "l=0.08:0.12:5,c=0.03:0.07:5")]
    pub grid: String,
    /// KEY=VALUE written into every case (a TOML value; `world.obstacles.1={x_m = 11.0,
    /// y_m = 0.3, radius_m = 0.4}` appends an obstacle).
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Controllers, comma-separated: nominal, minimax-rt, minimax-exact.
    #[arg(long, value_delimiter = ',', default_value = "nominal,minimax-rt")]
    pub controller: Vec<String>,
    /// Simulated seconds per run (default: graph.duration_s, else 20).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Output directory.
    #[arg(long, default_value = "target/sweep")]
    pub out: PathBuf,
    /// Runs at once (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
}

/// The arguments of `stack figures`.
#[derive(clap::Args)]
pub struct FiguresArgs {
    /// Graph config (default: the built-in config/wheelchair.toml).
    pub config: Option<PathBuf>,
    /// Grid points per axis of the (l, c) box.
    #[arg(long, default_value_t = 5)]
    pub grid: usize,
    /// Simulated seconds per run.
    #[arg(long, default_value_t = 20.0, value_parser = seconds)]
    pub duration: f64,
    /// Output directory.
    #[arg(long, default_value = "target/figures/seed000")]
    pub out: PathBuf,
    /// Runs at once (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
}

/// The arguments of `stack plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// The MCAP file.
    pub run: PathBuf,
    /// Graph config for the obstacles and the reference path (default: the recording's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory (SVG and PNG of every figure).
    #[arg(long, default_value = "target/plots")]
    pub out: PathBuf,
}

/// The arguments of `stack replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Only these topics, comma-separated (e.g. mpc/plan,bmi/command); default all.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Playback speed (times inside the samples move with it; durations do not).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Graph config whose ipc.instance / ipc.root to publish into (default: the built-in one).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override ipc.instance.
    #[arg(long)]
    pub instance: Option<String>,
    /// Override ipc.root.
    #[arg(long)]
    pub ipc_root: Option<String>,
}

/// The arguments of `stack config`.
#[derive(clap::Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    pub command: ConfigCommand,
}

/// The arguments of `stack check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Graph config.
    pub config: PathBuf,
}

/// The arguments of `stack deploy`.
#[derive(clap::Args)]
pub struct DeployArgs {
    /// Graph config.
    pub config: PathBuf,
    /// Folder for the systemd unit.
    #[arg(long)]
    pub systemd: PathBuf,
    /// Override ipc.instance (names the unit `stack-<instance>.service`).
    #[arg(long)]
    pub instance: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every subcommand stands in exactly one of the help's two lists, so a new command cannot
    /// be left out of `stack --help`.
    #[test]
    fn the_help_lists_every_command_once() {
        use clap::CommandFactory;
        let all: Vec<String> = Cli::command()
            .get_subcommands()
            .map(|c| c.get_name().to_string())
            .collect();
        for n in &all {
            let times = OPERATE.iter().chain(STUDY).filter(|(m, _)| m == n).count();
            assert_eq!(times, 1, "{n} is listed {times} times");
        }
        for (n, _) in OPERATE.iter().chain(STUDY) {
            assert!(all.iter().any(|a| a == n), "{n} is no subcommand");
        }
        let help = command().render_help().to_string();
        let (ops, lab) = (
            help.find("Operate a graph:").unwrap(),
            help.find("Study and design:").unwrap(),
        );
        assert!(ops < help.find("  launch ").unwrap() && lab < help.find("  simulate ").unwrap());
        assert!(help.find("  deploy ").unwrap() < lab && help.find("  bmi ").unwrap() > lab);
        assert!(help.lines().all(|l| l.chars().count() <= 90), "{help}");
    }
}
