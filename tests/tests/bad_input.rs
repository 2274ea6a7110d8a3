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
