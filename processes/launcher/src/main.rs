//! `stack`: the one entry point. `stack launch` starts the process graph of a config file and
//! supervises it; `stack simulate` runs the same scenario in-process on a simulated clock;
//! `stack synth` / `stack arm-study` design and analyse seed 001's controllers; `stack bmi`
//! trains and evaluates the classifier; `stack check` validates a config. This file dispatches
//! only: the arguments are in `cli`, the commands in their modules.

mod arm;
mod binaries;
mod bmi;
mod cli;
mod cpu;
mod deploy;
mod fault;
mod fault_cmd;
mod liveness;
mod monitor;
mod output;
mod plot_run;
mod replay;
mod rt_check;
mod studies;
mod summary;
mod supervisor;
mod sweep_cmd;
mod top;

use cli::{BmiCommand, Cli, Command, ConfigCommand};
use stack_config::{AnyConfig, ArmConfig, WheelchairConfig};
use std::path::{Path, PathBuf};

fn load_any(config: &Option<PathBuf>) -> Result<(AnyConfig, String), String> {
    match config {
        Some(p) => stack_config::load_any(p)
            .map(|c| (c, p.display().to_string()))
            .map_err(|e| e.to_string()),
        None => Ok((
            AnyConfig::Wheelchair(Box::new(stack_config::default_wheelchair())),
            stack_config::DEFAULT_NAME.to_string(),
        )),
    }
}

/// A wheelchair config (seed 000): the commands that run its scenario.
fn load(config: &Option<PathBuf>) -> Result<WheelchairConfig, String> {
    match load_any(config)? {
        (AnyConfig::Wheelchair(c), _) => Ok(*c),
        (AnyConfig::FlexibleArm(_), f) => Err(format!(
            "{f}: a flexible-arm graph; this command runs the wheelchair scenario (for the arm: stack synth, stack arm-study, stack launch)"
        )),
    }
}

/// A flexible-arm config (seed 001).
fn load_arm(config: &Path) -> Result<ArmConfig, String> {
    match load_any(&Some(config.to_path_buf()))? {
        (AnyConfig::FlexibleArm(c), _) => Ok(*c),
        (AnyConfig::Wheelchair(_), f) => Err(format!(
            "{f}: key `graph.scenario`: expected \"flexible-arm\", found \"wheelchair\""
        )),
    }
}

/// The graph instance a config names, with the command line's overrides.
fn graph_of(
    config: &Option<PathBuf>,
    instance: Option<String>,
    ipc_root: Option<String>,
) -> Result<stack_ipc::GraphId, String> {
    let (cfg, file) = load_any(config)?;
    let ipc = cfg.common().ipc;
    stack_ipc::GraphId::resolve(
        instance.as_deref(),
        &ipc.instance,
        ipc_root.as_deref(),
        ipc.root.as_deref(),
    )
    .map_err(|e| format!("{file}: {e}"))
}

/// Every command to its function: the two groups of `stack --help` (`cli::OPERATE`,
/// `cli::STUDY`).
fn run(command: Command) -> Result<i32, String> {
    match command {
        // Operate a graph.
        Command::Launch(a) => launch(a),
        Command::Check(a) => check(a),
        Command::Config(a) => config(a),
        Command::Top(a) => top_cmd(a),
        Command::Fault(a) => fault(a),
        Command::Plot(a) => plot_cmd(a),
        Command::Replay(a) => replay_cmd(a),
        Command::Deploy(a) => deploy_cmd(a),
        Command::RtCheck(o) => rt_check::run(&o),
        Command::Iox2Config(a) => iox2_config(a),
        // Study and design.
        Command::Simulate(a) => simulate(a),
        Command::MpcStep(a) => mpc_step(a),
        Command::DacStudy(a) => dac_study(a),
        Command::RobustStudy(a) => robust_study(a),
        Command::Sweep(a) => sweep(a),
        Command::Figures(a) => figures(a),
        Command::Synth(a) => synth(a),
        Command::ArmStudy(a) => arm_study(a),
        Command::Bmi(a) => bmi(a),
    }
}

fn config(a: cli::ConfigArgs) -> Result<i32, String> {
    match a.command {
        ConfigCommand::Show { config, plain } => {
            load_any(&Some(config.clone()))?;
            let r = stack_config::resolve(&config).map_err(|e| e.to_string())?;
            print!("{}", if plain { r.to_toml() } else { r.show() });
            Ok(0)
        }
    }
}

fn launch(
    cli::LaunchArgs {
        config,
        duration,
        summary_json,
        instance,
        ipc_root,
        record,
    }: cli::LaunchArgs,
) -> Result<i32, String> {
    let (cfg, file) = load_any(&config)?;
    for a in cfg.advisories() {
        eprintln!("stack: warning: {}: {a}", file);
    }
    let opts = supervisor::Options {
        config_path: config,
        file,
        duration_s: duration.or(cfg.common().graph.duration_s),
        summary_json,
        instance,
        ipc_root,
        record,
    };
    supervisor::launch(cfg, opts)
}

fn simulate(
    cli::SimulateArgs {
        config,
        duration,
        trace,
    }: cli::SimulateArgs,
) -> Result<i32, String> {
    studies::simulate(&load_any(&config)?.0, duration, trace)
}

fn dac_study(
    cli::DacStudyArgs {
        config,
        duration,
        out,
    }: cli::DacStudyArgs,
) -> Result<i32, String> {
    studies::dac(&load(&config)?, duration, &out)
}

fn robust_study(
    cli::RobustStudyArgs {
        config,
        duration,
        grid,
        exact_horizon,
        disturbance_scale,
        out,
    }: cli::RobustStudyArgs,
) -> Result<i32, String> {
    studies::robust(
        &load(&config)?,
        duration,
        grid,
        exact_horizon,
        &disturbance_scale,
        &out,
    )
}

fn mpc_step(
    cli::MpcStepArgs {
        config,
        state,
        controller,
        horizon,
        json,
    }: cli::MpcStepArgs,
) -> Result<i32, String> {
    studies::mpc_step(load(&config)?, state, controller, horizon, json)
}

fn synth(
    cli::SynthArgs {
        config,
        out,
        verbose,
    }: cli::SynthArgs,
) -> Result<i32, String> {
    arm::synth(&load_arm(&config)?, out, verbose)
}

fn arm_study(
    cli::ArmStudyArgs {
        config,
        controllers,
        out,
        duration,
    }: cli::ArmStudyArgs,
) -> Result<i32, String> {
    arm::study(&load_arm(&config)?, controllers, &out, duration)
}

fn bmi(cli::BmiArgs { command }: cli::BmiArgs) -> Result<i32, String> {
    match command {
        BmiCommand::Train {
            edf,
            out,
            step_ms,
            band_lo_hz,
            adapt_tau_s,
            features,
        } => bmi::train_cmd(&edf, &out, step_ms, band_lo_hz, adapt_tau_s, &features),
        BmiCommand::Eval {
            model,
            edf,
            held_out,
            method,
            step_ms,
            per_task,
            json,
        } => match (model, held_out) {
            (Some(_), false) if per_task => {
                Err("--per-task: expected with --held-out (a model file is scored as it is)".into())
            }
            (Some(model), false) => bmi::eval_cmd(&model, &edf, json),
            _ => bmi::held_out_cmd(&edf, &method, step_ms, per_task, json),
        },
        BmiCommand::ClosedLoop {
            model,
            edf,
            trials,
            config,
            duration,
            json,
        } => bmi::closed_loop_cmd(&load(&config)?, &model, &edf, trials, duration, json),
        BmiCommand::Replay {
            model,
            edf,
            hold_ms,
            threshold,
            refractory_ms,
            decisions,
        } => bmi::replay_cmd(
            &model,
            &edf,
            hold_ms,
            threshold,
            refractory_ms,
            decisions.as_deref(),
        ),
    }
}

fn fault(
    cli::FaultArgs {
        config,
        process,
        fault,
        at,
        for_s,
        duration,
        seed,
        summary_json,
        matrix,
        seeds,
        jobs,
        only,
        stop_ms,
        window,
        json,
        logs,
        instance,
        ipc_root,
    }: cli::FaultArgs,
) -> Result<i32, String> {
    let cfg = load(&config)?;
    let common = fault_cmd::Common {
        config,
        duration,
        seed,
        for_s,
        window,
        logs,
        instance,
        ipc_root,
    };
    if matrix {
        fault_cmd::matrix(&cfg, common, seeds, jobs, only, stop_ms, json)
    } else {
        fault_cmd::single(&cfg, common, process, fault, at, summary_json)
    }
}

fn top_cmd(
    cli::TopArgs {
        config,
        instance,
        ipc_root,
        once,
        json,
        window,
    }: cli::TopArgs,
) -> Result<i32, String> {
    top::run(&graph_of(&config, instance, ipc_root)?, once, json, window)
}

fn iox2_config(
    cli::Iox2ConfigArgs {
        config,
        instance,
        ipc_root,
        out,
    }: cli::Iox2ConfigArgs,
) -> Result<i32, String> {
    let graph = graph_of(&config, instance, ipc_root)?;
    let text = graph.iceoryx_config_file().map_err(|e| e.to_string())?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--out {}: cannot create: {e}", dir.display()))?;
    }
    std::fs::write(&out, text)
        .map_err(|e| format!("--out {}: cannot write: {e}", out.display()))?;
    println!(
        "{}: instance `{}`, root {}; run iox2 from the folder above config/",
        out.display(),
        graph.instance,
        graph.root
    );
    Ok(0)
}

fn sweep(
    cli::SweepArgs {
        config,
        grid,
        sets,
        controller,
        duration,
        out,
        jobs,
    }: cli::SweepArgs,
) -> Result<i32, String> {
    let (any, file) = load_any(&config)?;
    let cfg = load(&config)?;
    let duration_s = duration.or(any.common().graph.duration_s).unwrap_or(20.0);
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(format!(
            "--duration: expected a number > 0, found {duration_s}"
        ));
    }
    let o = sweep_cmd::Options {
        grid,
        sets,
        controllers: controller,
        duration_s,
        out,
        jobs,
    };
    sweep_cmd::run(&cfg, &file, o)
}

fn figures(
    cli::FiguresArgs {
        config,
        grid,
        duration,
        out,
        jobs,
    }: cli::FiguresArgs,
) -> Result<i32, String> {
    let file = load_any(&config)?.1;
    sweep_cmd::figures(&load(&config)?, &file, grid, duration, &out, jobs)
}

fn plot_cmd(cli::PlotArgs { run, config, out }: cli::PlotArgs) -> Result<i32, String> {
    plot_run::run(&run, config, &out)
}

fn replay_cmd(
    cli::ReplayArgs {
        file,
        topics,
        speed,
        config,
        instance,
        ipc_root,
    }: cli::ReplayArgs,
) -> Result<i32, String> {
    replay::run(
        &graph_of(&config, instance, ipc_root)?,
        &file,
        &topics,
        speed,
    )
}

fn check(cli::CheckArgs { config }: cli::CheckArgs) -> Result<i32, String> {
    let (cfg, file) = load_any(&Some(config.clone()))?;
    for (name, spec) in cfg.common().processes {
        binaries::resolve(&file, name, spec)?;
    }
    for a in cfg.advisories() {
        eprintln!("stack: warning: {}: {a}", config.display());
    }
    println!(
        "{}: ok ({} processes)",
        config.display(),
        cfg.common().processes.len()
    );
    Ok(0)
}

fn deploy_cmd(
    cli::DeployArgs {
        config,
        systemd,
        instance,
    }: cli::DeployArgs,
) -> Result<i32, String> {
    let (cfg, _) = load_any(&Some(config.clone()))?;
    let w = deploy::systemd(&cfg, &config, &systemd, instance.as_deref())?;
    println!("{}\n{}", w.unit.display(), w.readme.display());
    Ok(0)
}

fn main() {
    // Like other command-line tools, end quietly when the reader of stdout goes away (`| head`).
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    // The solver commands (mpc-step, simulate, the studies) keep freed memory as the graph's
    // processes do, so their figures are the loop's.
    stack_shell::memory::keep_freed_memory();
    let matches = cli::command().get_matches();
    let cli =
        <Cli as clap::FromArgMatches>::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match run(cli.command) {
        Ok(code) => std::process::exit(code),
        Err(msg) => {
            eprintln!("stack: error: {msg}");
            std::process::exit(2);
        }
    }
}
