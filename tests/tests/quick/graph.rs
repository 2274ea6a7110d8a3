//! The default graph, end to end, through `stack launch`.

use stack_tests::*;
use std::time::Duration;

#[test]
fn default_graph_runs_end_to_end_and_leaves_nothing_behind() {
    let g = TestGraph::new("e2e");
    let (args, json) = g.launch_args(None, Some("8"));
    let out = run_stack(&args, Duration::from_secs(60));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("== stack summary"),
        "{t}"
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("stack: ["),
        "progress lines: {t}"
    );
    let s = summary(&json);
    // Plans at ~10 Hz, actuator commands at ~1 kHz (generous bounds for a loaded 2-core machine).
    let plans = s["plans_published"].as_u64().unwrap();
    assert!((40..=90).contains(&plans), "plans {plans}\n{t}");
    let rate = s["actuator_rate_hz"].as_f64().unwrap();
    assert!(
        (600.0..=1100.0).contains(&rate),
        "actuator rate {rate}\n{t}"
    );
    // The chair follows the path and the scripted evasion (left, at 3 s) happens.
    assert_eq!(s["evasions"].as_u64(), Some(1), "{t}");
    assert!(
        s["final_state"]["x"].as_f64().unwrap() > 4.0,
        "x progressed: {t}"
    );
    assert!(s["max_y_m"].as_f64().unwrap() > 0.5, "evaded left: {t}");
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0, "{t}");
    // Most ticks follow a fresh plan (on a loaded machine late solves put the DAC on the plan's
    // tail more often: that is the design, and it is counted).
    let ticks = &s["dac_mode_ticks"];
    let normal = ticks["normal"].as_u64().unwrap();
    let other = ticks["plan_tail"].as_u64().unwrap() + ticks["safe_stop"].as_u64().unwrap();
    assert!(normal > other, "{t}");
    for p in ["plant", "dac", "mpc", "classifier"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
        assert!(s["deadline_misses"][p].is_u64(), "{p}: {t}");
    }
    let left = g.leftovers();
    assert!(
        left.is_empty(),
        "iceoryx2 resources left after stop: {left:?}"
    );
}

#[test]
fn sigterm_stops_the_graph_cleanly() {
    let g = TestGraph::new("term");
    let (args, json) = g.launch_args(None, None);
    let run = g.start_running(&args, Duration::from_millis(1500));
    // SAFETY: signalling the launcher we started.
    unsafe { libc::kill(run.pid(), libc::SIGTERM) };
    let out = run.wait(Duration::from_secs(30));
    assert!(out.status.success(), "{}", text(&out));
    let s = summary(&json);
    assert_eq!(s["exit_reason"].as_str(), Some("stopped by signal"));
    assert!(
        g.pids_of("stack-dac").is_empty() && g.pids_of("stack-plant").is_empty(),
        "children reaped"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// A launcher killed mid-run leaves no summary file at all (not an empty one), while the same
/// launch stopped by SIGTERM writes the whole summary (the negative control: the path works).
#[test]
fn a_killed_launcher_leaves_no_partial_summary() {
    let g = TestGraph::new("kill9");
    let (args, json) = g.launch_args(None, None);
    let run = g.start_running(&args, Duration::from_millis(1500));
    assert!(
        !json.exists(),
        "no summary before the run ends: {}",
        json.display()
    );
    // SAFETY: signalling the launcher we started.
    unsafe { libc::kill(run.pid(), libc::SIGKILL) };
    let _ = run.wait(Duration::from_secs(30));
    assert!(
        !json.exists(),
        "a killed run must not leave {}",
        json.display()
    );
    let strays: Vec<_> = std::fs::read_dir(&g.root)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("summary.json"))
        .collect();
    assert!(strays.is_empty(), "{strays:?}");
    let run = g.start_running(&args, Duration::from_millis(1500));
    // SAFETY: as above.
    unsafe { libc::kill(run.pid(), libc::SIGTERM) };
    let out = run.wait(Duration::from_secs(30));
    assert!(out.status.success(), "{}", text(&out));
    assert!(summary(&json)["exit_reason"].is_string());
}

#[test]
fn simulate_reports_the_same_manoeuvre_as_json() {
    let out = run_stack(
        &["simulate".into(), "--duration".into(), "12".into()],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", text(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    assert_eq!(r["evasions"].as_u64(), Some(1));
    assert_eq!(r["collisions"].as_u64(), Some(0));
    assert!(r["min_clearance_m"].as_f64().unwrap() > 0.2);
    assert!(r["max_y_m"].as_f64().unwrap() > 1.0);
    let bad = run_stack(
        &["simulate".into(), "--duration".into(), "0".into()],
        Duration::from_secs(30),
    );
    assert_eq!(bad.status.code(), Some(2));
}
