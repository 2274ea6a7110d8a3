//! `stack rt-check`: the 1 kHz DAC loop's lateness with and without the graph's real-time
//! settings, in one invocation under the same CPU stress. The graph is launched twice as a child
//! `stack launch` (first with every `[processes.NAME.realtime]` removed, then as the config has
//! them) while `--stress` busy loops of this process compete for the CPUs; the figures are the
//! DAC's own loop statistics from each run's summary (p50 and p99 over its last 8192 ticks, the
//! largest lateness and the deadline misses, a wake-up later than one period, over the whole
//! run).

use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The arguments of one check (`stack rt-check`).
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Graph config with [processes.NAME.realtime] settings.
    pub config: PathBuf,
    /// Busy loops competing for the CPUs during both runs.
    #[arg(long, default_value_t = 2)]
    pub stress: u32,
    /// Seconds per run.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Instance prefix of the two runs (`_off`, `_on` appended).
    #[arg(long, default_value = "rtcheck")]
    pub instance: String,
    /// iceoryx2 root of the runs.
    #[arg(long)]
    pub ipc_root: Option<String>,
}

/// One run's figures.
#[derive(Debug, Serialize)]
pub struct Row {
    /// `off` or `on`.
    pub settings: &'static str,
    /// What the DAC's loop thread got (`fifo 80, cpus [1], locked`).
    pub dac_got: String,
    /// Lateness p50, µs.
    pub p50_us: f64,
    /// Lateness p99, µs.
    pub p99_us: f64,
    /// Largest lateness, µs.
    pub max_us: f64,
    /// Longest tick body of the DAC, µs (a late wake-up needs no long body).
    pub max_body_us: f64,
    /// Ticks that woke more than one period late.
    pub deadline_misses: u64,
    /// Actuator commands per second.
    pub actuator_rate_hz: f64,
    /// The child launch's exit code.
    pub exit_code: i32,
}

/// The whole check.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Busy loops.
    pub stress: u32,
    /// Seconds per run.
    pub seconds: f64,
    /// Without, then with the settings.
    pub runs: Vec<Row>,
    /// p99 <= 100 µs and no deadline miss with the settings.
    pub goal_met: bool,
}

/// The config text without any `[processes.NAME.realtime]`; Err when it has none.
pub fn without_realtime(text: &str, file: &str) -> Result<String, String> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        format!("{file}: {}", e.to_string().lines().next().unwrap_or(""))
    })?;
    let mut removed = 0;
    if let Some(toml::Value::Table(procs)) = table.get_mut("processes") {
        for (_, p) in procs.iter_mut() {
            if let toml::Value::Table(p) = p {
                removed += p.remove("realtime").is_some() as usize;
            }
        }
    }
    if removed == 0 {
        return Err(format!(
            "{file}: key `processes`: expected at least one [processes.NAME.realtime] to compare, found none"
        ));
    }
    toml::to_string(&table).map_err(|e| format!("{file}: cannot write it back: {e}"))
}

/// Runs the check; exit code 0 when both runs completed (the goal is reported, not enforced:
/// the figures depend on the machine).
pub fn run(o: &Options) -> Result<i32, String> {
    let file = o.config.display().to_string();
    if !(o.seconds.is_finite() && (1.0..=3600.0).contains(&o.seconds)) {
        return Err(format!(
            "--seconds: expected a number in [1, 3600], found {}",
            o.seconds
        ));
    }
    if o.stress > 64 {
        return Err(format!(
            "--stress: expected an integer in 0..=64, found {}",
            o.stress
        ));
    }
    stack_config::load_any(&o.config).map_err(|e| e.to_string())?;
    // An overlay's realtime sections may sit in any file of its chain: strip them from the whole.
    let text = stack_config::resolve(&o.config)
        .map_err(|e| e.to_string())?
        .to_toml();
    let off_text = without_realtime(&text, &file)?;
    let dir = std::env::temp_dir().join(format!("stack-rt-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let off_cfg = dir.join("settings-off.toml");
    std::fs::write(&off_cfg, off_text)
        .map_err(|e| format!("{}: cannot write: {e}", off_cfg.display()))?;

    let stop = Arc::new(AtomicBool::new(false));
    let busy: Vec<_> = (0..o.stress)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let runs = [("off", off_cfg.as_path()), ("on", o.config.as_path())]
        .into_iter()
        .map(|(settings, cfg)| one_run(o, &dir, settings, cfg))
        .collect::<Result<Vec<_>, _>>();
    stop.store(true, Ordering::Relaxed);
    for b in busy {
        let _ = b.join();
    }
    let _ = std::fs::remove_dir_all(&dir);
    let runs = runs?;
    let on = &runs[1];
    let report = Report {
        stress: o.stress,
        seconds: o.seconds,
        goal_met: on.p99_us <= 100.0 && on.deadline_misses == 0,
        runs,
    };
    if o.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        print_table(&report);
    }
    Ok(0)
}

fn one_run(o: &Options, dir: &Path, settings: &'static str, cfg: &Path) -> Result<Row, String> {
    let summary = dir.join(format!("summary-{settings}.json"));
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the stack binary: {e}"))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("launch")
        .arg(cfg)
        .arg("--duration")
        .arg(o.seconds.to_string())
        .arg("--summary-json")
        .arg(&summary)
        .arg("--instance")
        .arg(format!("{}_{settings}", o.instance));
    if let Some(r) = &o.ipc_root {
        cmd.arg("--ipc-root").arg(r);
    }
    eprintln!("stack rt-check: settings {settings}: {} s ...", o.seconds);
    let out = cmd
        .stdout(std::process::Stdio::null())
        .output()
        .map_err(|e| format!("cannot start stack launch: {e}"))?;
    let code = out.status.code().unwrap_or(-1);
    let text = std::fs::read_to_string(&summary).map_err(|e| {
        format!(
            "settings {settings}: the launch (exit {code}) wrote no summary ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )
    })?;
    let s: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", summary.display()))?;
    let lat = |i: usize| s["dac_lateness_us"][i].as_f64().unwrap_or(f64::NAN);
    let got = &s["realtime"]["dac"];
    let dac_got = if got.is_null() {
        "not reported".to_string()
    } else {
        let cpus: Vec<String> = got["cpus"]
            .as_array()
            .map(|a| a.iter().map(|c| c.to_string()).collect())
            .unwrap_or_default();
        format!(
            "{} {}, cpus [{}], {}",
            got["policy"].as_str().unwrap_or("?"),
            got["priority"],
            cpus.join(", "),
            if got["locked"].as_bool() == Some(true) {
                "locked"
            } else {
                "not locked"
            }
        )
    };
    Ok(Row {
        settings,
        dac_got,
        p50_us: lat(0),
        p99_us: lat(1),
        max_us: lat(2),
        max_body_us: s["dac_max_body_us"].as_f64().unwrap_or(f64::NAN),
        deadline_misses: s["deadline_misses"]["dac"].as_u64().unwrap_or(0),
        actuator_rate_hz: s["actuator_rate_hz"].as_f64().unwrap_or(f64::NAN),
        exit_code: code,
    })
}

fn print_table(r: &Report) {
    println!(
        "DAC loop lateness, {} s per run, {} busy loop(s) on {} CPU(s)",
        r.seconds,
        r.stress,
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!(
        "| settings | dac loop thread got | p50 µs | p99 µs | max µs | longest body µs | deadline misses | actuator Hz | exit |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for x in &r.runs {
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {:.0} | {} |",
            x.settings,
            x.dac_got,
            x.p50_us,
            x.p99_us,
            x.max_us,
            x.max_body_us,
            x.deadline_misses,
            x.actuator_rate_hz,
            x.exit_code
        );
    }
    println!(
        "goal (with the settings p99 <= 100 µs and no deadline miss): {}",
        if r.goal_met { "met" } else { "NOT met" }
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_off_config_is_the_same_graph_without_realtime() {
        let text = stack_config::DEFAULT_WHEELCHAIR.replace(
            "[processes.dac]\nbinary = \"stack-dac\"\n",
            "[processes.dac]\nbinary = \"stack-dac\"\nrealtime = { policy = \"fifo\", priority = 80 }\n",
        );
        let on = stack_config::parse(&text, "on.toml").unwrap();
        assert!(on.processes["dac"].realtime.is_some());
        let off =
            stack_config::parse(&without_realtime(&text, "on.toml").unwrap(), "off.toml").unwrap();
        assert!(off.processes.values().all(|p| p.realtime.is_none()));
        let mut back = off.clone();
        back.processes.get_mut("dac").unwrap().realtime = on.processes["dac"].realtime.clone();
        assert_eq!(back, on, "only the realtime section differs");
        // A config without settings has nothing to compare.
        let e = without_realtime(stack_config::DEFAULT_WHEELCHAIR, "plain.toml").unwrap_err();
        assert!(e.starts_with("plain.toml: key `processes`"), "{e}");
    }
}
