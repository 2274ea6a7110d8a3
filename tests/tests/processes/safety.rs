//! Never into the obstacle, through the whole graph (`stack launch`): a killed mpc, dac or both
//! continue the evasion after their restart; the guard stops the chair at the margin when the BMI
//! never decides; a graph that stops (mpc killed under policy `never`) brakes the chair to rest
//! before the obstacle; a 3 s SIGSTOP of any process is detected and reported.
//!
//! The kill sweep runs a subset here; `STACK_FULL_SWEEP=1` runs every 0.3 s from 3.0 to 8.0 s.

use stack_tests::*;
use std::time::{Duration, Instant};

fn signal(pid: i32, sig: i32) {
    // SAFETY: signalling a process of this test's graph.
    unsafe { libc::kill(pid, sig) };
}

/// Launches `config` (default: the built-in) for `duration` s, sends `sig` to the processes
/// `binaries` at `at_s` (and SIGCONT `cont_after` later, for SIGSTOP), returns the exit code and
/// the summary.
fn run_with_fault(
    g: &TestGraph,
    config: Option<&std::path::Path>,
    duration: &str,
    at_s: f64,
    binaries: &[&str],
    sig: i32,
    cont_after: Option<Duration>,
) -> (Option<i32>, serde_json::Value, String) {
    let (args, json) = g.launch_args(config, Some(duration));
    let started = Instant::now();
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || binaries
            .iter()
            .all(|b| g.pids_of(b).len() == 1)),
        "graph did not start"
    );
    let at = Duration::from_secs_f64(at_s);
    std::thread::sleep(at.saturating_sub(started.elapsed()));
    let victims: Vec<i32> = binaries.iter().flat_map(|b| g.pids_of(b)).collect();
    for &p in &victims {
        signal(p, sig);
    }
    if let Some(d) = cont_after {
        std::thread::sleep(d);
        for &p in &victims {
            signal(p, libc::SIGCONT);
        }
    }
    let out = run.wait(Duration::from_secs(120));
    let t = text(&out);
    (out.status.code(), summary(&json), t)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The kill times of the sweep.
fn sweep_times() -> Vec<f64> {
    if std::env::var("STACK_FULL_SWEEP").is_ok() {
        (0..=16).map(|i| 3.0 + 0.3 * i as f64).collect()
    } else {
        vec![3.6, 4.8]
    }
}

fn kill_sweep(tag: &str, binaries: &[&str]) {
    for at in sweep_times() {
        let g = TestGraph::new(&format!("{tag}{}", (at * 10.0) as u32));
        let (code, s, t) = run_with_fault(&g, None, "14", at, binaries, libc::SIGKILL, None);
        let ctx = format!("{binaries:?} killed at {at} s");
        assert_eq!(code, Some(0), "{ctx}: {t}");
        assert_eq!(s["collisions"].as_u64(), Some(0), "{ctx}: {t}");
        for b in binaries {
            let name = b.trim_start_matches("stack-");
            assert_eq!(s["restarts"][name].as_u64(), Some(1), "{ctx}: {t}");
        }
        // The evasion was completed: the chair went out and passed the obstacle (x = 7 m).
        assert!(f(&s["max_y_m"]) > 1.0, "{ctx}: {t}");
        assert!(
            f(&s["final_state"]["x"]) > 9.0,
            "{ctx}: passed the obstacle: {t}"
        );
        assert!(f(&s["min_clearance_m"]) > 0.2, "{ctx}: {t}");
        if binaries.contains(&"stack-mpc") && at > 3.2 {
            assert!(s["manoeuvres_restored"].as_u64() >= Some(1), "{ctx}: {t}");
        }
        eprintln!(
            "{ctx}: min clearance {:.3} m, guard stops {}, final x {:.2} m",
            f(&s["min_clearance_m"]),
            s["guard_stops"],
            f(&s["final_state"]["x"])
        );
        assert!(g.leftovers().is_empty(), "{ctx}: {:?}", g.leftovers());
    }
}

#[test]
fn killed_mpc_continues_the_evasion() {
    kill_sweep("kspm", &["stack-mpc"]);
}

#[test]
fn killed_dac_continues_the_evasion() {
    kill_sweep("kspd", &["stack-dac"]);
}

#[test]
fn killed_mpc_and_dac_continue_the_evasion() {
    kill_sweep("kspb", &["stack-mpc", "stack-dac"]);
}

/// The BMI never decides (a script without commands): the guard stops the chair at the margin
/// and holds it; the run ends degraded (exit 3) and says why.
#[test]
fn without_a_decision_the_guard_stops_the_chair_at_the_margin() {
    let g = TestGraph::new("gnever");
    let cfg = g.config("never.toml", |s| {
        s.replace(
            "[[bmi.script]]\nat_s = 3.0\nclass = 1",
            "[[bmi.script]]\nat_s = 3.0\nclass = 0",
        )
    });
    let (args, json) = g.launch_args(Some(&cfg), Some("12"));
    let out = run_stack(&args, Duration::from_secs(90));
    let t = text(&out);
    let s = summary(&json);
    assert_eq!(out.status.code(), Some(3), "{t}");
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    assert_eq!(s["evasions"].as_u64(), Some(0), "{t}");
    assert!(s["guard_stops"].as_u64() >= Some(1), "{t}");
    assert!(
        f(&s["guard_first_s"]) > 2.5,
        "after the obstacle appeared: {t}"
    );
    let c = f(&s["min_clearance_m"]);
    assert!(
        (0.2..=0.5).contains(&c),
        "stopped at the margin 0.2 m: {c}: {t}"
    );
    assert!(f(&s["final_state"]["v"]).abs() < 0.02, "standing: {t}");
    let why = s["degraded"].to_string();
    assert!(why.contains("guard held the chair"), "{why}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// With the mpc killed under policy `never` the graph stops, and the plant brakes the chair to
/// rest before the obstacle; the run failed (exit 1).
#[test]
fn mpc_killed_under_policy_never_stops_the_chair_before_the_obstacle() {
    let g = TestGraph::new("gstop");
    let cfg = g.config("stop.toml", |s| {
        s.replace(
            "binary = \"stack-mpc\"\nrestart = \"on-failure\"",
            "binary = \"stack-mpc\"\nrestart = \"never\"",
        )
    });
    let (code, s, t) = run_with_fault(
        &g,
        Some(&cfg),
        "14",
        4.2,
        &["stack-mpc"],
        libc::SIGKILL,
        None,
    );
    assert_eq!(code, Some(1), "{t}");
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    let rest = &s["stopped_state"];
    assert!(f(&rest["v"]).abs() < 0.05, "braked to rest: {t}");
    assert!(f(&rest["x"]) < 6.0, "before the obstacle at 7 m: {t}");
    assert!(f(&s["min_clearance_m"]) > 0.2, "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// A 3 s SIGSTOP of each process is detected (no heartbeat for 1 s), reported per process, and
/// the run ends degraded (exit 3) without a collision.
#[test]
fn a_stopped_process_is_detected_and_reported() {
    for (b, name) in [
        ("stack-plant", "plant"),
        ("stack-dac", "dac"),
        ("stack-mpc", "mpc"),
        ("stack-classifier", "classifier"),
    ] {
        let g = TestGraph::new(&format!("hang{name}"));
        let (code, s, t) = run_with_fault(
            &g,
            None,
            "10",
            4.0,
            &[b],
            libc::SIGSTOP,
            Some(Duration::from_secs(3)),
        );
        assert_eq!(code, Some(3), "{name}: {t}");
        assert_eq!(s["hangs"][name].as_u64(), Some(1), "{name}: {t}");
        let why = s["degraded"].to_string();
        assert!(
            why.contains(&format!("process {name} hung")),
            "{name}: {why}"
        );
        assert!(t.contains(&format!("process {name} hangs")), "{name}: {t}");
        assert_eq!(s["collisions"].as_u64(), Some(0), "{name}: {t}");
        assert!(g.leftovers().is_empty(), "{name}: {:?}", g.leftovers());
    }
}

/// Negative control for the hang detector: the same run without a SIGSTOP reports no hang and
/// exits 0.
#[test]
fn an_unstopped_graph_reports_no_hang() {
    let g = TestGraph::new("nohang");
    let (args, json) = g.launch_args(None, Some("6"));
    let out = run_stack(&args, Duration::from_secs(60));
    let s = summary(&json);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    for p in ["plant", "dac", "mpc", "classifier"] {
        assert_eq!(s["hangs"][p].as_u64(), Some(0), "{p}");
    }
    assert_eq!(s["degraded"], serde_json::json!([]));
    assert_eq!(s["guard_stops"].as_u64(), Some(0));
}
