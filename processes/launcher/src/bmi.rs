//! `stack bmi train` and `stack bmi eval`: from EDF files to a model file and a report.

use stack_classifier::adapt::Adaptation;
use stack_classifier::cv::Report;
use stack_classifier::features::{Family, FeatureSpec};
use stack_classifier::held_out::{Method, Prepared};
use stack_classifier::model::{Model, TrainOptions, evaluate, train_opts};
use std::path::{Path, PathBuf};

fn print_report(r: &Report) {
    println!(
        "  {:<11} n = {:>5}, accuracy {:.4}, balanced accuracy {:.4}, chance {:.4}",
        format!("{:?}", r.task),
        r.n_windows,
        r.accuracy,
        r.balanced_accuracy,
        r.chance
    );
    println!(
        "    classes {:?}, counts {:?}, confusion (rows true, columns predicted) {:?}",
        r.classes, r.counts, r.confusion
    );
}

fn check_files(edf: &[PathBuf]) -> Result<Vec<&Path>, String> {
    if edf.is_empty() {
        return Err("--edf: expected at least one EDF file".into());
    }
    Ok(edf.iter().map(|p| p.as_path()).collect())
}

/// `stack bmi train --edf FILE... --out MODEL`.
pub fn train_cmd(
    edf: &[PathBuf],
    out: &Path,
    step_ms: u32,
    band_lo_hz: Option<f64>,
    adapt_tau_s: Option<f64>,
    features: &str,
) -> Result<i32, String> {
    let files = check_files(edf)?;
    // The model's folder is made and the file checked writable now, not after the training.
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--out {}: cannot create: {e}", dir.display()))?;
    }
    crate::output::check_writable("--out", out)?;
    let family = Family::parse(features).map_err(|e| e.to_string())?;
    let adaptation = match adapt_tau_s {
        None => Adaptation::Global,
        Some(t) if t.is_finite() && (1.0..=3600.0).contains(&t) => Adaptation::PerRun { tau_s: t },
        Some(t) => return Err(format!("--adapt-tau-s: expected 1..=3600 s, found {t}")),
    };
    let mut spec = spec_of(step_ms)?;
    let band_lo_hz = match (family, band_lo_hz) {
        (Family::Tangent | Family::Riemann, Some(b)) => {
            return Err(format!(
                "--band-lo-hz: applies to the welch features; --features {} band-passes a fixed 8-30 Hz (found --band-lo-hz {b})",
                family.name()
            ));
        }
        (_, b) => b.unwrap_or(spec.band_lo_hz),
    };
    let top = band_lo_hz + spec.width_hz * spec.components as f64;
    if !(band_lo_hz.is_finite() && band_lo_hz >= 0.0 && top <= spec.fs / 2.0) {
        return Err(format!(
            "--band-lo-hz: expected 0..={} Hz (12 components of 2 Hz below Nyquist), found {band_lo_hz}",
            spec.fs / 2.0 - spec.width_hz * spec.components as f64
        ));
    }
    spec.band_lo_hz = band_lo_hz;
    spec.family = family;
    let started = std::time::Instant::now();
    let o = TrainOptions {
        spec,
        adaptation,
        ..TrainOptions::default()
    };
    let (model, report) =
        train_opts(&files, &o, &mut |m| eprintln!("stack bmi: {m}")).map_err(|e| e.to_string())?;
    model.save(out).map_err(|e| e.to_string())?;
    println!(
        "== stack bmi train: {} file(s), {:.1} s ==",
        files.len(),
        started.elapsed().as_secs_f64()
    );
    println!(
        "windows per class (-1 right, 0 rest, 1 left): {:?}",
        report.class_counts
    );
    println!(
        "C = {} (CV folds grouped by {}), gamma = 'scale', standardisation {:?}",
        report.c,
        match report.grouping {
            stack_classifier::model::Grouping::Runs => "run: leave one run out",
            stack_classifier::model::Grouping::Trials => "trial: 5 folds",
        },
        model.adaptation
    );
    println!(
        "cross-validated on all {} {} features:",
        spec.n_features(model.electrodes.len()),
        family.name()
    );
    for r in &report.cv_all_features {
        print_report(r);
    }
    if let Some(a) = report.nested_cv_accuracy {
        println!("nested CV accuracy of the whole selection procedure (3-class): {a:.4}");
    }
    println!(
        "selected electrodes: {}",
        report.selected_electrodes.join(", ")
    );
    println!("model written to {}", out.display());
    Ok(0)
}

/// The feature specification with windows every `step_ms`.
fn spec_of(step_ms: u32) -> Result<FeatureSpec, String> {
    let mut spec = FeatureSpec::default();
    let step = (step_ms as f64 * spec.fs / 1000.0).round() as usize;
    if step == 0 || step > spec.window {
        return Err(format!("--step-ms: expected 7..=2000 ms, found {step_ms}"));
    }
    spec.step = step;
    Ok(spec)
}

/// A recording's file name without its extension (a table's or a progress line's label).
fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// `stack bmi eval --held-out --edf RUN... [--method M,...] [--step-ms 100] [--per-task] [--json]`.
pub fn held_out_cmd(
    edf: &[PathBuf],
    methods: &[String],
    step_ms: u32,
    per_task: bool,
    json: bool,
) -> Result<i32, String> {
    let files = check_files(edf)?;
    let methods: Vec<Method> = methods
        .iter()
        .map(|m| Method::parse(m.trim()))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let spec = spec_of(step_ms)?;
    let started = std::time::Instant::now();
    // The runs' features once, then the splits in parallel on all cores (each split is
    // deterministic and shares only the features, so the result is the serial one).
    let prepared = Prepared::new(&files, &methods, spec, per_task, &mut |m| {
        eprintln!("stack bmi: {m}")
    })
    .map_err(|e| e.to_string())?;
    let tests: Vec<usize> = (0..prepared.runs()).collect();
    let parts = stack_scenario::parallel::map(&tests, stack_scenario::parallel::workers(), |&t| {
        let run = stem(files[t]);
        prepared.split(t, &mut |m| eprintln!("stack bmi: [{run}] {m}"))
    });
    let mut splits = Vec::new();
    for p in parts {
        splits.extend(p.map_err(|e| e.to_string())?);
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "runs": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
                "step_ms": step_ms,
                "splits": splits,
            }))
            .map_err(|e| e.to_string())?
        );
        return Ok(0);
    }
    println!(
        "== stack bmi eval --held-out: {} runs, {} method(s), {:.1} s ==",
        files.len(),
        methods.len(),
        started.elapsed().as_secs_f64()
    );
    let extra = if per_task {
        " left/right trained alone | rest/task trained alone |"
    } else {
        ""
    };
    println!(
        "| held-out run | method | C | electrodes | 3-class acc / bal | left/right acc / bal | rest/task acc / bal |{extra}"
    );
    println!(
        "|---|---|---|---|---|---|---|{}",
        if per_task { "---|---|" } else { "" }
    );
    let cell = |r: &stack_classifier::cv::Report| {
        format!("{:.3} / {:.3}", r.accuracy, r.balanced_accuracy)
    };
    for s in &splits {
        let alone: String = s
            .per_task
            .iter()
            .map(|r| format!(" {} |", cell(r)))
            .collect();
        println!(
            "| {} | {} | {} | {} | {} | {} | {} |{alone}",
            stem(Path::new(&s.test)),
            s.method.name(),
            s.c,
            s.electrodes.len(),
            cell(&s.reports[0]),
            cell(&s.reports[1]),
            cell(&s.reports[2])
        );
    }
    Ok(0)
}

/// `stack bmi eval --model MODEL --edf FILE... [--json]`.
pub fn eval_cmd(model: &Path, edf: &[PathBuf], json: bool) -> Result<i32, String> {
    let files = check_files(edf)?;
    let m = Model::load(model).map_err(|e| e.to_string())?;
    let reports = evaluate(&m, &files).map_err(|e| e.to_string())?;
    if json {
        let tasks: serde_json::Map<String, serde_json::Value> = reports
            .iter()
            .map(|r| {
                (
                    serde_json::to_value(r.task)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_string))
                        .unwrap_or_default(),
                    serde_json::to_value(r).unwrap_or_default(),
                )
            })
            .collect();
        let three = &reports[0];
        let out = serde_json::json!({
            "model": model.display().to_string(),
            "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "n_windows": three.n_windows,
            "accuracy": three.accuracy,
            "balanced_accuracy": three.balanced_accuracy,
            "confusion": three.confusion,
            "chance": three.chance,
            "tasks": tasks,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "== stack bmi eval: {} on {} file(s) ==",
            model.display(),
            files.len()
        );
        for r in &reports {
            print_report(r);
        }
    }
    Ok(0)
}

/// `stack bmi replay --model MODEL --edf FILE`: prints the replay report as JSON.
pub fn replay_cmd(
    model: &Path,
    edf: &Path,
    hold_ms: u32,
    threshold: f64,
    refractory_ms: u32,
    decisions: Option<&Path>,
) -> Result<i32, String> {
    if !(0.0..=1.0).contains(&threshold) {
        return Err(format!(
            "--threshold: expected a probability in [0, 1], found {threshold}"
        ));
    }
    let m = Model::load(model).map_err(|e| e.to_string())?;
    let settings = stack_classifier::debounce::DebounceSettings {
        hold_s: hold_ms as f64 * 1e-3,
        threshold,
        refractory_s: refractory_ms as f64 * 1e-3,
    };
    let (r, windows) =
        stack_classifier::replay::replay_decisions(&m, edf, settings).map_err(|e| e.to_string())?;
    if let Some(p) = decisions {
        let mut text = String::new();
        for w in &windows {
            text.push_str(&serde_json::to_string(w).map_err(|e| e.to_string())?);
            text.push('\n');
        }
        std::fs::write(p, text).map_err(|e| format!("--decisions: {}: {e}", p.display()))?;
    }
    println!("{}", serde_json::to_string_pretty(&serde_json::json!({"model": model.display().to_string(), "edf": edf.display().to_string(), "debounce": settings, "report": r})).map_err(|e| e.to_string())?);
    Ok(0)
}

/// `stack bmi closed-loop --model MODEL --edf FILE [--trials N] [--config CONFIG] [--json]`.
pub fn closed_loop_cmd(
    cfg: &stack_config::WheelchairConfig,
    model: &Path,
    edf: &Path,
    trials: u32,
    duration: Option<f64>,
    json: bool,
) -> Result<i32, String> {
    use stack_scenario::closed_loop::{Trial, campaign};
    if !(1..=10_000).contains(&trials) {
        return Err(format!("--trials: expected 1..=10000, found {trials}"));
    }
    let d = duration.or(cfg.graph.duration_s).unwrap_or(20.0);
    if !(d.is_finite() && d > 0.0 && d <= 3600.0) {
        return Err(format!("--duration: expected (0, 3600] s, found {d}"));
    }
    // Fail early on a bad model or recording, naming it.
    Model::load(model).map_err(|e| e.to_string())?;
    stack_classifier::edf::EdfFile::read(edf).map_err(|e| e.to_string())?;
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let started = std::time::Instant::now();
    let progress = |t: &Trial| {
        eprintln!(
            "stack bmi: [{:6.1} s] trial {:>3}: intended {:+}, first evasion {}, guard stops {}, collisions {}",
            started.elapsed().as_secs_f64(),
            t.trial,
            t.intended,
            t.first_evasion
                .map(|e| format!("{:+} at +{:.2} s", e.side, t.latency_s.unwrap_or(f64::NAN)))
                .unwrap_or_else(|| "none".into()),
            t.guard_stops,
            t.collisions
        )
    };
    eprintln!("stack bmi: closed loop, {trials} trials of {d} s on {workers} threads");
    let r = campaign(cfg, model, edf, trials, d, workers, &progress).map_err(|e| e.to_string())?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "model": model.display().to_string(),
                "edf": edf.display().to_string(),
                "duration_s": d,
                "report": r,
            }))
            .map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "== stack bmi closed-loop: {} on {} ==",
            model.display(),
            edf.display()
        );
        println!(
            "trials {}, collisions {}, evasions to the intended side {}, to the wrong side {}, missed {}, false evasions {}, guard stops {}",
            r.trials,
            r.collisions,
            r.evasions_intended,
            r.evasions_wrong_side,
            r.missed,
            r.false_evasions,
            r.guard_stops
        );
        if let Some(l) = r.latency_s {
            println!(
                "latency cue -> evasion: median {:.2} s, p90 {:.2} s",
                l.median, l.p90
            );
        }
    }
    Ok(0)
}
