//! `stack synth` and `stack arm-study`: seed 001's offline synthesis and its analysis.

use stack_config::ArmConfig;
use stack_synth::controller::ControllerFile;
use std::path::{Path, PathBuf};

/// Designs every controller and writes the controller file.
pub fn synth(cfg: &ArmConfig, out: Option<PathBuf>, verbose: bool) -> Result<i32, String> {
    let path = out.unwrap_or_else(|| PathBuf::from(&cfg.synth.controller_file));
    let started = std::time::Instant::now();
    let mut progress = |line: &str| {
        eprintln!(
            "stack synth: [{:6.1} s] {line}",
            started.elapsed().as_secs_f64()
        )
    };
    let d = stack_synth::design::design(cfg, verbose, &mut progress).map_err(|e| e.to_string())?;
    let file = d.file().map_err(|e| e.to_string())?;
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("--out {}: {e}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
    std::fs::write(&path, text).map_err(|e| format!("--out {}: {e}", path.display()))?;
    println!(
        "| controller | states | ||W_u T_ub|| | ||T_ub|| (motor units) | ||W_y T_yb|| | ||T_yb|| |"
    );
    println!("|---|---|---|---|---|---|");
    for row in file.report["controllers"].as_array().into_iter().flatten() {
        println!(
            "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            row["name"].as_str().unwrap_or("?"),
            row["states"],
            row["wu_tub_hinf"].as_f64().unwrap_or(f64::NAN),
            row["tub_hinf_motor_units"].as_f64().unwrap_or(f64::NAN),
            row["wy_tyb_hinf"].as_f64().unwrap_or(f64::NAN),
            row["tyb_hinf"].as_f64().unwrap_or(f64::NAN),
        );
    }
    eprintln!(
        "stack synth: wrote {} in {:.1} s",
        path.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(0)
}

/// The analysis of seed 001 §5: figures and tables.
pub fn study(
    cfg: &ArmConfig,
    controllers: Option<PathBuf>,
    out: &Path,
    duration: f64,
) -> Result<i32, String> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(format!(
            "--duration: expected a number > 0, found {duration}"
        ));
    }
    let path = controllers.unwrap_or_else(|| PathBuf::from(&cfg.synth.controller_file));
    let file = ControllerFile::load(&path).map_err(|e| e.to_string())?;
    eprintln!(
        "stack arm-study: {} controllers from {}; 25 nonlinear runs of {duration} s",
        file.controllers.len(),
        path.display()
    );
    let report =
        stack_scenario::arm_study::study(cfg, &file, out, duration).map_err(|e| e.to_string())?;
    print!("{report}");
    eprintln!(
        "stack arm-study: wrote {}/arm_study.md and fig6-fig11 SVGs",
        out.display()
    );
    Ok(0)
}
