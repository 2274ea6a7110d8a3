//! Bad input never panics: a one-line error naming file and key, and a non-zero exit.

use stack_tests::*;
use std::time::Duration;

fn launch_error(
    g: &TestGraph,
    name: &str,
    edit: impl Fn(&str) -> String,
) -> (String, std::process::Output) {
    let cfg = g.config(name, edit);
    let mut args = vec![
        "launch".to_string(),
        cfg.display().to_string(),
        "--duration".into(),
        "1".into(),
    ];
    args.extend(g.ipc_args());
    let out = run_stack(&args, Duration::from_secs(30));
    (String::from_utf8_lossy(&out.stderr).into_owned(), out)
}

fn assert_one_line_error(stderr: &str, out: &std::process::Output, file: &str, key: &str) {
    assert_eq!(out.status.code(), Some(2), "{}", text(out));
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    assert!(
        lines[0].contains(file) && lines[0].contains(&format!("`{key}`")),
        "names {file} and {key}: {stderr}"
    );
}

#[test]
fn unknown_key() {
    let g = TestGraph::new("bad1");
    let (e, out) = launch_error(&g, "unknown.toml", |s| {
        s.replace("horizon = 10", "horizon = 10\nhorizont = 5")
    });
    assert_one_line_error(&e, &out, "unknown.toml", "mpc.horizont");
}

#[test]
fn wrong_type() {
    let g = TestGraph::new("bad2");
    let (e, out) = launch_error(&g, "type.toml", |s| {
        s.replace("u_max_nm = 30.0", "u_max_nm = \"thirty\"")
    });
    assert_one_line_error(&e, &out, "type.toml", "mpc.u_max_nm");
}

#[test]
fn non_positive_rate() {
    let g = TestGraph::new("bad3");
    let (e, out) = launch_error(&g, "rate.toml", |s| {
        s.replace("[dac]\nrate_hz = 1000.0", "[dac]\nrate_hz = -5.0")
    });
    assert_one_line_error(&e, &out, "rate.toml", "dac.rate_hz");
}

#[test]
fn missing_binary() {
    let g = TestGraph::new("bad4");
    let (e, out) = launch_error(&g, "bin.toml", |s| {
        s.replace(
            "binary = \"stack-mpc\"",
            "binary = \"stack-mpc-nonexistent\"",
        )
    });
    assert_one_line_error(&e, &out, "bin.toml", "processes.mpc.binary");
    assert!(g.pids_of("stack-plant").is_empty(), "nothing was started");
}

#[test]
fn missing_file_and_bad_cli_values() {
    let g = TestGraph::new("bad5");
    let out = run_stack(
        &["launch".into(), "/nonexistent/graph.toml".into()],
        Duration::from_secs(30),
    );
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        e.contains("/nonexistent/graph.toml: cannot read") && !e.contains("panicked"),
        "{e}"
    );
    let mut args = vec!["launch".to_string(), "--duration".into(), "-3".into()];
    args.extend(g.ipc_args());
    let out = run_stack(&args, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let mut args = vec![
        "launch".to_string(),
        "--duration".into(),
        "1".into(),
        "--instance".into(),
        "Bad Name".into(),
    ];
    args.extend(["--ipc-root".to_string(), format!("{}/", g.root.display())]);
    let out = run_stack(&args, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

/// Numbers that would panic or hang a loop, or that no real chair has, are refused by `stack check`
/// and by `stack launch`.
#[test]
fn numbers_no_loop_can_honour_are_refused_by_check() {
    let g = TestGraph::new("nums");
    for (name, from, to, key) in [
        (
            "bo.toml",
            "backoff_ms = 100.0",
            "backoff_ms = 1e300",
            "backoff_ms",
        ),
        (
            "si.toml",
            "status_interval_ms = 1000.0",
            "status_interval_ms = 1e300",
            "launcher.status_interval_ms",
        ),
        (
            "rate.toml",
            "rate_hz = 1000.0",
            "rate_hz = 2e9",
            "plant.rate_hz",
        ),
        // Physically absurd: no real chair has them.
        (
            "m.toml",
            "mass_kg = 50.0",
            "mass_kg = 1e-300",
            "model.mass_kg",
        ),
        (
            "r.toml",
            "wheel_radius_m = 0.2",
            "wheel_radius_m = 30.0",
            "model.wheel_radius_m",
        ),
    ] {
        let cfg = g.config(name, |s| s.replacen(from, to, 1));
        let out = run_stack(
            &["check".to_string(), cfg.display().to_string()],
            Duration::from_secs(30),
        );
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        assert!(e.contains(name) && e.contains(key), "{name}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        let (e, out) = launch_error(&g, name, |s| s.replacen(from, to, 1));
        assert_eq!(out.status.code(), Some(2), "{name}: {e}");
    }
}

/// A summary that cannot be written is an error before the run, not after.
#[test]
fn an_unwritable_summary_path_is_refused_before_the_run() {
    let g = TestGraph::new("sumbad");
    let mut args = vec![
        "launch".to_string(),
        "--duration".into(),
        "30".into(),
        "--summary-json".into(),
        "/nonexistent/dir/s.json".into(),
    ];
    args.extend(g.ipc_args());
    // A 30 s run would exceed this watchdog: the error must come first.
    let out = run_stack(&args, Duration::from_secs(20));
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(e.contains("--summary-json /nonexistent/dir/s.json"), "{e}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("stack summary"));
}

/// Every CLI number has a range: a duration of 1e300 s or a state of 1e10 m/s is refused at
/// once, naming the flag (a physically absurd config value: the test above).
#[test]
fn absurd_cli_numbers_are_refused_naming_the_flag() {
    for (args, flag) in [
        (vec!["simulate", "--duration", "1e300"], "--duration"),
        (vec!["simulate", "--duration", "nan"], "--duration"),
        (vec!["dac-study", "--duration", "0"], "--duration"),
        (vec!["mpc-step", "--state", "1e10,0"], "--state"),
        (vec!["mpc-step", "--state", "0.5,1e3"], "--state"),
    ] {
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        // A watchdog far below what an unbounded run would take.
        let out = run_stack(&args, Duration::from_secs(60));
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        assert!(e.contains(flag) && !e.contains("panicked"), "{args:?}: {e}");
    }
    // In range, the same commands run (the negative control of the bounds).
    let out = run_stack(
        &["simulate".into(), "--duration".into(), "0.5".into()],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = run_stack(
        &[
            "mpc-step".into(),
            "--state".into(),
            "9.5,0".into(),
            "--json".into(),
        ],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", text(&out));
}
