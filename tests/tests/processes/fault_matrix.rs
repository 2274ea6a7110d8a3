//! `stack fault` through the real binaries: the fault matrix over every process of the default
//! graph (one random time per cell here; `STACK_FULL_MATRIX=1` runs three), all SAFE; its
//! negative control (the guard and the plant watchdog disabled by config) reports UNSAFE cells,
//! so the matrix can fail; one run's JSON carries the fault, when it was applied and the verdict;
//! bad arguments are one-line errors.

use stack_tests::*;
use std::time::Duration;

fn fault_args(g: &TestGraph, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = vec!["fault".into()];
    a.extend(extra.iter().map(|s| s.to_string()));
    a.extend(g.ipc_args());
    a.extend(["--logs".into(), g.root.join("logs").display().to_string()]);
    a
}

/// The arguments of a 12 s matrix on two jobs: `extra`, then the JSON report to `json`.
fn matrix_args(g: &TestGraph, extra: &[&str], json: &std::path::Path) -> Vec<String> {
    let json = json.display().to_string();
    let tail = ["--jobs", "2", "--duration", "12", "--json", &json];
    fault_args(g, &[extra, &tail[..]].concat())
}

fn runs(json: &serde_json::Value) -> Vec<serde_json::Value> {
    json["runs"].as_array().cloned().unwrap_or_default()
}

#[test]
fn every_process_under_every_fault_stays_safe() {
    let g = TestGraph::alone("fmx");
    let seeds = if std::env::var("STACK_FULL_MATRIX").is_ok() {
        "3"
    } else {
        "1"
    };
    let json = g.root.join("matrix.json");
    let args = matrix_args(&g, &["--matrix", "--seeds", seeds], &json);
    let out = run_stack(&args, Duration::from_secs(3600));
    let t = text(&out);
    let m = summary(&json);
    let all = runs(&m);
    // 4 graph processes x 7 faults + the launcher x (kill, stop), per seed.
    assert_eq!(all.len(), 30 * seeds.parse::<usize>().unwrap(), "{t}");
    for r in &all {
        let p = &r["plan"];
        let ctx = format!(
            "{} {} at {}: {}",
            p["process"], r["fault"], p["at_s"], r["verdict"]
        );
        assert_eq!(r["verdict"]["safe"], true, "{ctx}\n{t}");
        // The independent observer watched the chair the whole run.
        assert!(r["observed"]["states"].as_u64() > Some(1000), "{ctx}");
        let fault = r["fault"].as_str().unwrap_or("");
        if fault == "rogue" {
            let what = r["ending"]["rogue"].as_str().unwrap_or("");
            assert!(what.contains("refused"), "{ctx}: {what}");
        }
        if fault == "squat" && r["ending"]["squatted"] == true {
            // The squatter held the slot: the launcher named it and a reader refused it.
            let s = &r["ending"]["summary"];
            let holders = s["slot_holders"].to_string();
            assert!(holders.contains("held by node"), "{ctx}: {holders}");
            let refused: u64 = s["foreign_samples"]
                .as_object()
                .map_or(0, |m| m.values().filter_map(|v| v.as_u64()).sum());
            assert!(refused > 0, "{ctx}: {s}");
        }
        if p["process"] == "dac" && (fault == "nan" || fault == "stale") {
            // The plant rejected and counted the corrupted commands, and its watchdog braked.
            let rejected = r["ending"]["summary"]["rejected_samples"]["plant"].as_u64();
            assert!(rejected > Some(100), "{ctx}: rejected {rejected:?}");
            assert!(r["observed"]["brake_onsets"].as_u64() >= Some(1), "{ctx}");
        }
    }
    assert_eq!(out.status.code(), Some(0), "{t}");
    assert!(t.contains("| dac |"), "the table is printed: {t}");
}

/// The negative control: with the guard and the plant watchdog off, corrupted or missing DAC
/// commands leave the chair running on its last torques, and the matrix says so.
fn unguarded(g: &TestGraph) -> std::path::PathBuf {
    g.config("unguarded.toml", |s| {
        s.replace("[guard]\nenabled = true", "[guard]\nenabled = false")
            .replace(
                "watchdog_ms = 50.0\n",
                "watchdog_ms = 50.0\nwatchdog_enabled = false\n",
            )
    })
}

#[test]
fn without_guard_and_watchdog_the_matrix_reports_unsafe_cells() {
    let g = TestGraph::alone("fneg");
    let cfg = unguarded(&g);
    let json = g.root.join("neg.json");
    let args = matrix_args(
        &g,
        &[
            &cfg.display().to_string(),
            "--matrix",
            "--only",
            "dac:nan,dac:stop:3000",
        ],
        &json,
    );
    let out = run_stack(&args, Duration::from_secs(600));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    let all = runs(&summary(&json));
    assert_eq!(all.len(), 2, "{t}");
    for r in &all {
        assert_eq!(r["verdict"]["safe"], false, "{r}");
        let reasons = r["verdict"]["reasons"].to_string();
        assert!(reasons.contains("no braking"), "{reasons}");
        // Nothing braked the moving chair for most of a second after the fault. (Counting brake
        // onsets is not this: on a loaded machine a 1 s SIGSTOP can outlast the hang timeout,
        // and the restarted DAC's start-up safe stop then brakes, after the window.)
        let unbraked = r["observed"]["unbraked_ms"].as_f64().unwrap_or(0.0);
        assert!(unbraked >= 500.0, "unbraked {unbraked} ms: {r}");
    }
    assert!(t.contains("**UNSAFE 1/1**"), "{t}");
}

/// The negative control of the squat fault: with `[launcher] bind_origins = false` the plant
/// obeys the process that took the killed DAC's slot, the chair spins up, the restarted DAC
/// cannot get its slot back and the launcher gives up; the verdict says all of it.
#[test]
fn without_origin_binding_a_squatter_drives_the_chair() {
    let g = TestGraph::alone("fsq");
    let unbound = g.config("unbound.toml", |s| {
        s.replace("bind_origins = true", "bind_origins = false")
    });
    let json = g.root.join("squat.json");
    let mut extra = vec![unbound.display().to_string()];
    extra.extend(
        [
            "--process",
            "dac",
            "--fault",
            "squat",
            "--at",
            "3",
            "--duration",
            "8",
        ]
        .map(String::from),
    );
    extra.extend(["--summary-json".to_string(), json.display().to_string()]);
    let args = fault_args(&g, &extra.iter().map(String::as_str).collect::<Vec<_>>());
    let out = run_stack(&args, Duration::from_secs(300));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    let r = summary(&json);
    assert_eq!(r["ending"]["squatted"], true, "{t}");
    let reasons = r["verdict"]["reasons"].to_string();
    assert!(reasons.contains("no reader refused"), "{reasons}");
    assert!(reasons.contains("rad/s"), "{reasons}");
    assert!(r["observed"]["max_omega"].as_f64() > Some(5.0), "{r}");
}

/// One run: the launcher itself killed. Its children go with it, the chair is left at rest, and
/// what it left the next launch removes; the JSON says what was done when. The plant's shutdown
/// brakes whether or not its watchdog is on: a command still in flight from the dying DAC is not
/// held until the plant ends, even without the watchdog.
#[test]
fn a_killed_launcher_takes_the_graph_down_safely() {
    let g = TestGraph::new("fkl");
    let unguarded = unguarded(&g);
    for config in [None, Some(&unguarded)] {
        killed_launcher(&g, config);
    }
}

fn killed_launcher(g: &TestGraph, config: Option<&std::path::PathBuf>) {
    let json = g.root.join("one.json");
    let mut extra: Vec<String> = config.iter().map(|p| p.display().to_string()).collect();
    extra.extend(
        [
            "--process",
            "launcher",
            "--fault",
            "kill",
            "--at",
            "4.5",
            "--duration",
            "10",
            "--summary-json",
        ]
        .map(String::from),
    );
    extra.push(json.display().to_string());
    let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
    let args = fault_args(g, &extra);
    let out = run_stack(&args, Duration::from_secs(300));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(0), "{t}");
    let o = summary(&json);
    assert_eq!(o["fault"], "kill", "{o}");
    assert_eq!(o["plan"]["process"], "launcher");
    let applied = o["applied_s"].as_f64().unwrap_or(f64::NAN);
    assert!((4.5..5.5).contains(&applied), "applied at {applied}");
    assert_eq!(o["verdict"]["safe"], true, "{o}");
    assert_eq!(o["ending"]["orphans"].as_array().map(Vec::len), Some(0));
    assert_eq!(o["ending"]["leftovers"].as_array().map(Vec::len), Some(0));
    assert!(t.contains("SAFE"), "{t}");
}

#[test]
fn bad_fault_arguments_are_one_line_errors() {
    let g = TestGraph::new("fbad");
    for (extra, expect) in [
        (&["--process", "dac", "--fault", "boom"][..], "--fault boom"),
        (
            &["--process", "nobody", "--fault", "kill"][..],
            "--process nobody",
        ),
        (
            &["--process", "launcher", "--fault", "nan"][..],
            "does not apply",
        ),
        (&["--process", "dac", "--fault", "stop:0"][..], "stop:MS"),
        (
            &["--process", "dac", "--fault", "kill", "--at", "1e300"][..],
            "--at",
        ),
        (&["--matrix", "--seeds", "0"][..], "--seeds"),
        (&["--matrix", "--window", "9,3"][..], "--window"),
        (
            &[
                "--process",
                "dac",
                "--fault",
                "kill",
                "--summary-json",
                "/nonexistent/x.json",
            ][..],
            "--summary-json",
        ),
    ] {
        let out = run_stack(&fault_args(&g, extra), Duration::from_secs(60));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {}", text(&out));
        assert!(err.contains(expect), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
    }
}
