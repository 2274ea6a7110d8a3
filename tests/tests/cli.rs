//! The one-shot commands checked from outside: `stack mpc-step`.

use stack_tests::*;
use std::time::Duration;

fn step(args: &[&str]) -> (std::process::Output, Option<serde_json::Value>) {
    let mut a = vec!["mpc-step".to_string()];
    a.extend(args.iter().map(|s| s.to_string()));
    let out = run_stack(&a, Duration::from_secs(60));
    let json = serde_json::from_slice(&out.stdout).ok();
    (out, json)
}

#[test]
fn mpc_step_prints_the_plan_as_json() {
    let (out, j) = step(&[
        "--controller",
        "minimax-rt",
        "--horizon",
        "5",
        "--state",
        "0.5,0.1",
        "--json",
    ]);
    let j = j.unwrap_or_else(|| panic!("{}", text(&out)));
    assert_eq!(j["status"], "Solved");
    assert_eq!(j["u"].as_array().unwrap().len(), 5);
    assert_eq!(j["state"], serde_json::json!([0.5, 0.1]));
    let (gamma, cost) = (j["gamma"].as_f64().unwrap(), j["cost"].as_f64().unwrap());
    assert!(
        gamma > cost,
        "the worst case exceeds the nominal cost: {gamma} vs {cost}"
    );
    assert!(j["iterations"].as_u64().unwrap() > 0 && j["solve_time_s"].as_f64().unwrap() > 0.0);
    let (out, j) = step(&["--controller", "nominal", "--json"]);
    let j = j.unwrap_or_else(|| panic!("{}", text(&out)));
    assert!(j["gamma"].is_null(), "nominal MPC certifies nothing");
    assert_eq!(j["horizon"], 10);
}

#[test]
fn mpc_step_rejects_bad_arguments() {
    for args in [
        &["--state", "1,x"][..],
        &["--controller", "magic"],
        &["--horizon", "0"],
        &["--state", "1"],
    ] {
        let (out, _) = step(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            !e.contains("panicked") && e.lines().count() == 1,
            "{args:?}: {e}"
        );
    }
}
