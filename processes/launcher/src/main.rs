//! `stack`: the one entry point. `stack launch` starts the process graph of a config file and
//! supervises it; `stack simulate` runs the same scenario in-process on a simulated clock;
//! `stack synth` / `stack arm-study` design and analyse seed 001's controllers;
//! `stack check` validates a config.

mod arm;
mod binaries;
mod bmi;
mod monitor;
mod studies;
mod summary;
mod supervisor;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "stack",
    version,
    about = "BMI wheelchair / flexible robot control stack"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum BmiCommand {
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
        /// Lower edge of the twelve 2 Hz components, Hz (default band 4-28 Hz).
        #[arg(long, default_value_t = 4.0)]
        band_lo_hz: f64,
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
    },
    /// Evaluate a model on EDF+ recordings: 3-class, left/right and rest/task.
    Eval {
        /// Model file.
        #[arg(long)]
        model: PathBuf,
        /// EDF+ recordings.
        #[arg(long, num_args = 1.., required = true)]
        edf: Vec<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Start every process of the graph, supervise it, stop it cleanly and print a summary.
    Launch {
        /// Graph config (default: the built-in config/wheelchair.toml).
        config: Option<PathBuf>,
        /// Stop after this many seconds (default: graph.duration_s, else until Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
        /// Also write the summary as JSON to this file.
        #[arg(long)]
        summary_json: Option<PathBuf>,
        /// Override ipc.instance (graph instance prefix).
        #[arg(long)]
        instance: Option<String>,
        /// Override ipc.root (iceoryx2 root directory).
        #[arg(long)]
        ipc_root: Option<String>,
    },
    /// Run the scenario in-process on a simulated clock (no IPC) and print its report as JSON.
    Simulate {
        /// Graph config (default: the built-in config/wheelchair.toml).
        config: Option<PathBuf>,
        /// Simulated seconds (default: graph.duration_s, else 20).
        #[arg(long)]
        duration: Option<f64>,
        /// Include the trajectory (one sample per MPC period).
        #[arg(long)]
        trace: bool,
    },
    /// The adaptive DAC study: orders [0] / [0,1] / [0,1,2] / [1] / [2] x boundary rules on the
    /// same manoeuvre (scenario runner); prints a Markdown table and writes SVG figures.
    DacStudy {
        /// Graph config (default: the built-in config/wheelchair.toml).
        config: Option<PathBuf>,
        /// Simulated seconds (default: graph.duration_s, else 20).
        #[arg(long)]
        duration: Option<f64>,
        /// Directory for dac_study.md, dac_sampling_functions.svg, dac_waveforms.svg.
        #[arg(long, default_value = "target/figures")]
        out: PathBuf,
    },
    /// The robustness study of seed 000 §6: each controller over a 5 x 5 grid of the plant's true
    /// (l, c) (scenario runner); prints a Markdown table.
    RobustStudy {
        /// Graph config (default: the built-in config/wheelchair.toml).
        config: Option<PathBuf>,
        /// Simulated seconds per run (default: graph.duration_s, else 20).
        #[arg(long)]
        duration: Option<f64>,
        /// Grid points per axis.
        #[arg(long, default_value_t = 5)]
        grid: usize,
        /// Also compare at this horizon including minimax-exact (slow: ~0.1 s per step at N = 5);
        /// 0 skips it.
        #[arg(long, default_value_t = 0)]
        exact_horizon: usize,
        /// Write the table and the per-point results (JSON) into this directory.
        #[arg(long, default_value = "target/figures")]
        out: PathBuf,
    },
    /// Solve one MPC step and print gamma, the whole input plan, status, iterations and solve time.
    MpcStep {
        /// Graph config (default: the built-in config/wheelchair.toml).
        config: Option<PathBuf>,
        /// Measured state "v,omega" (default 0,0); the chair is at its initial pose on the path.
        #[arg(long)]
        state: Option<String>,
        /// Controller (default: the config's).
        #[arg(long)]
        controller: Option<String>,
        /// Horizon (default: the config's).
        #[arg(long)]
        horizon: Option<usize>,
        /// Print JSON (default: a short text summary).
        #[arg(long)]
        json: bool,
    },
    /// Seed 001: design LQG, MPC0, RMPC0, RMPC1, RMPC1r for the flexible arm from the graph config
    /// and write the controller file the mpc process loads (synth.controller_file).
    Synth {
        /// Flexible-arm graph config.
        config: PathBuf,
        /// Write the controller file here instead of synth.controller_file.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print Clarabel's iteration log.
        #[arg(long)]
        verbose: bool,
    },
    /// Seed 001 §5 on this model: frequency analysis (Fig. 6-8, 11), nonlinear step and
    /// disturbance responses (Fig. 9-10), structured robustness (Table 1); SVG figures and tables.
    ArmStudy {
        /// Flexible-arm graph config.
        config: PathBuf,
        /// Controller file (default: synth.controller_file).
        #[arg(long)]
        controllers: Option<PathBuf>,
        /// Directory for arm_study.md and the figures.
        #[arg(long, default_value = "target/figures")]
        out: PathBuf,
        /// Simulated seconds per nonlinear run.
        #[arg(long, default_value_t = 5.0)]
        duration: f64,
    },
    /// The BMI classifier: train a model from EDF files, or evaluate one.
    Bmi {
        #[command(subcommand)]
        command: BmiCommand,
    },
    /// Validate a graph config (and that every process binary can be found).
    Check {
        /// Graph config.
        config: PathBuf,
    },
}

fn load_any(config: &Option<PathBuf>) -> Result<(stack_config::AnyConfig, String), String> {
    match config {
        Some(p) => stack_config::load_any(p)
            .map(|c| (c, p.display().to_string()))
            .map_err(|e| e.to_string()),
        None => Ok((
            stack_config::AnyConfig::Wheelchair(Box::new(stack_config::default_wheelchair())),
            stack_config::DEFAULT_NAME.to_string(),
        )),
    }
}

/// A wheelchair config (seed 000): the commands that run its scenario.
fn load(config: &Option<PathBuf>) -> Result<(stack_config::GraphConfig, String), String> {
    match load_any(config)? {
        (stack_config::AnyConfig::Wheelchair(c), f) => Ok((*c, f)),
        (stack_config::AnyConfig::FlexibleArm(_), f) => Err(format!(
            "{f}: a flexible-arm graph; this command runs the wheelchair scenario (for the arm: stack synth, stack arm-study, stack launch)"
        )),
    }
}

/// A flexible-arm config (seed 001).
fn load_arm(config: &std::path::Path) -> Result<stack_config::ArmGraphConfig, String> {
    match load_any(&Some(config.to_path_buf()))? {
        (stack_config::AnyConfig::FlexibleArm(c), _) => Ok(*c),
        (stack_config::AnyConfig::Wheelchair(_), f) => Err(format!(
            "{f}: key `graph.scenario`: expected \"flexible-arm\", found \"wheelchair\""
        )),
    }
}

fn dac_study(
    cfg: &stack_config::GraphConfig,
    duration: Option<f64>,
    out: &std::path::Path,
) -> Result<i32, String> {
    use stack_scenario::dac_study;
    let d = duration.or(cfg.graph.duration_s).unwrap_or(20.0);
    if !(d.is_finite() && d > 0.0) {
        return Err(format!("--duration: expected a number > 0, found {d}"));
    }
    eprintln!(
        "stack: dac study: {} runs of {d} s",
        2 * dac_study::ORDER_SETS.len()
    );
    let rows = dac_study::study(cfg, d).map_err(|e| e.to_string())?;
    let table = dac_study::table(&rows);
    std::fs::create_dir_all(out).map_err(|e| format!("--out {}: {e}", out.display()))?;
    let write = |name: &str, text: &str| {
        std::fs::write(out.join(name), text)
            .map_err(|e| format!("--out {}: {e}", out.join(name).display()))
    };
    write("dac_study.md", &table)?;
    write(
        "dac_sampling_functions.svg",
        &dac_study::sampling_functions_svg(),
    )?;
    // u_r(t) around the start of the evasion for the fixed orders and the adaptive set.
    let pick: Vec<&dac_study::Row> = rows
        .iter()
        .filter(|r| {
            r.controller == "Nominal"
                && r.boundary == stack_config::Boundary::Continuous
                && [&[0u8][..], &[1], &[2], &[0, 1, 2]].contains(&r.orders.as_slice())
        })
        .collect();
    let t0 = cfg.bmi.script.first().map(|s| s.at_s).unwrap_or(3.0);
    write(
        "dac_waveforms.svg",
        &dac_study::input_waveform_svg(
            &pick,
            t0 - 0.2,
            t0 + 0.6,
            "u_r(t) in closed loop, continuous boundaries",
        ),
    )?;
    let fresh: Vec<&dac_study::Row> = rows
        .iter()
        .filter(|r| {
            r.controller == "Nominal"
                && r.boundary == stack_config::Boundary::Fresh
                && [&[0u8][..], &[1], &[2]].contains(&r.orders.as_slice())
        })
        .collect();
    write(
        "dac_waveforms_fresh.svg",
        &dac_study::input_waveform_svg(
            &fresh,
            t0 - 0.2,
            t0 + 0.6,
            "u_r(t) in closed loop, fresh boundaries",
        ),
    )?;
    print!("{table}");
    eprintln!(
        "stack: wrote {}/dac_study.md and the figures dac_sampling_functions.svg, dac_waveforms.svg, dac_waveforms_fresh.svg",
        out.display()
    );
    Ok(0)
}

fn main() {
    // Like other command-line tools, end quietly when the reader of stdout goes away (`| head`).
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Launch {
            config,
            duration,
            summary_json,
            instance,
            ipc_root,
        } => load_any(&config).and_then(|(cfg, file)| {
            let opts = supervisor::Options {
                config_path: config,
                file,
                duration_s: duration.or(cfg.common().graph.duration_s),
                summary_json,
                instance,
                ipc_root,
            };
            supervisor::launch(cfg, opts)
        }),
        Command::Simulate {
            config,
            duration,
            trace,
        } => load(&config).and_then(|(cfg, _)| {
            let d = duration.or(cfg.graph.duration_s).unwrap_or(20.0);
            if !(d.is_finite() && d > 0.0) {
                return Err(format!("--duration: expected a number > 0, found {d}"));
            }
            let started = std::time::Instant::now();
            let report = stack_scenario::run(&cfg, d, trace).map_err(|e| e.to_string())?;
            eprintln!(
                "stack: simulated {d} s in {:.3} s of wall time",
                started.elapsed().as_secs_f64()
            );
            println!(
                "{}",
                serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
            );
            Ok(0)
        }),
        Command::DacStudy {
            config,
            duration,
            out,
        } => load(&config).and_then(|(cfg, _)| dac_study(&cfg, duration, &out)),
        Command::RobustStudy {
            config,
            duration,
            grid,
            exact_horizon,
            out,
        } => load(&config)
            .and_then(|(cfg, _)| studies::robust(&cfg, duration, grid, exact_horizon, &out)),
        Command::MpcStep {
            config,
            state,
            controller,
            horizon,
            json,
        } => load(&config)
            .and_then(|(cfg, _)| studies::mpc_step(cfg, state, controller, horizon, json)),
        Command::Synth {
            config,
            out,
            verbose,
        } => load_arm(&config).and_then(|cfg| arm::synth(&cfg, out, verbose)),
        Command::ArmStudy {
            config,
            controllers,
            out,
            duration,
        } => load_arm(&config).and_then(|cfg| arm::study(&cfg, controllers, &out, duration)),
        Command::Bmi {
            command:
                BmiCommand::Train {
                    edf,
                    out,
                    step_ms,
                    band_lo_hz,
                },
        } => bmi::train_cmd(&edf, &out, step_ms, band_lo_hz),
        Command::Bmi {
            command: BmiCommand::Eval { model, edf, json },
        } => bmi::eval_cmd(&model, &edf, json),
        Command::Bmi {
            command:
                BmiCommand::Replay {
                    model,
                    edf,
                    hold_ms,
                    threshold,
                    refractory_ms,
                },
        } => bmi::replay_cmd(&model, &edf, hold_ms, threshold, refractory_ms),
        Command::Check { config } => load_any(&Some(config.clone())).and_then(|(cfg, file)| {
            for (name, spec) in cfg.common().processes {
                binaries::resolve(&file, name, spec)?;
            }
            println!(
                "{}: ok ({} processes)",
                config.display(),
                cfg.common().processes.len()
            );
            Ok(0)
        }),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(msg) => {
            eprintln!("stack: error: {msg}");
            std::process::exit(2);
        }
    }
}
