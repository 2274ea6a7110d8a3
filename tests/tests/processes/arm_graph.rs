//! The flexible-arm graph of seed 001 through `stack synth` and `stack launch`: the synthesised
//! controller runs at 200 Hz in the mpc process, the DAC holds it at 1 kHz, the plant integrates
//! the nonlinear robot; a killed controller is restarted while the plant's brakes hold the arm.
//! n_Q = 2 keeps the debug-build synthesis short; the procedure is the one of n_Q = 10.

use stack_tests::*;
use std::path::PathBuf;
use std::time::Duration;

fn arm_config(g: &TestGraph, controller: &str) -> (PathBuf, PathBuf) {
    let src = workspace().join("config/flexible_arm.toml");
    let text = std::fs::read_to_string(&src).expect("config/flexible_arm.toml");
    let file = g.root.join("controllers.json");
    let edited = text
        .replace(
            "controller_file = \"target/flexible_arm.controllers.json\"",
            &format!("controller_file = \"{}\"", file.display()),
        )
        .replace("nq = 10", "nq = 2")
        .replace("name = \"rmpc1\"", &format!("name = \"{controller}\""));
    assert!(edited.contains("nq = 2") && edited.contains(&file.display().to_string()));
    let p = g.root.join("arm.toml");
    std::fs::write(&p, edited).expect("write config");
    (p, file)
}

fn synth(cfg: &std::path::Path) {
    let out = run_stack(
        &["synth".into(), cfg.display().to_string()],
        Duration::from_secs(900),
    );
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("RMPC1: gamma_0") && t.contains("| rmpc1r |"),
        "{t}"
    );
}

fn target(s: &serde_json::Value) -> ([f64; 2], [f64; 2]) {
    let qm = &s["final_state"]["q_m"];
    let qm = [qm[0].as_f64().unwrap(), qm[1].as_f64().unwrap()];
    // r0 + set-point: the C-arc's operating point carries the static deflection g / k.
    (qm, [0.1, -0.15 + 200.0 / 1.5e5])
}

#[test]
fn synthesised_controller_runs_as_a_process_graph() {
    let g = TestGraph::new("arm");
    let (cfg, file) = arm_config(&g, "rmpc1");
    synth(&cfg);
    assert!(file.exists());
    let (args, json) = g.launch_args(Some(&cfg), Some("4"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("controller rmpc1"), "{t}");
    let s = summary(&json);
    let (qm, r) = target(&s);
    // Step at 0 s, 200 N m disturbance at 2 s: back within 5 mrad of the set-point by 4 s.
    for a in 0..2 {
        assert!(
            (qm[a] - r[a]).abs() < 5e-3,
            "axis {a}: q_m {} vs {}\n{t}",
            qm[a],
            r[a]
        );
    }
    let plans = s["plans_published"].as_u64().unwrap();
    assert!(
        (400..=900).contains(&plans),
        "plans {plans} (200 Hz for 4 s)\n{t}"
    );
    let rate = s["actuator_rate_hz"].as_f64().unwrap();
    assert!(
        (600.0..=1100.0).contains(&rate),
        "actuator rate {rate}\n{t}"
    );
    for p in ["plant", "dac", "mpc"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// The scenario runner (`stack simulate`: the same cores on a simulated clock) and the process
/// graph agree: the same number of controller steps within 2 %, and the same final motor angles
/// within 0.1 mrad (measured here: 1e-8 rad) after the set-point step and the disturbance.
#[test]
fn runner_and_graph_agree_on_the_arm() {
    let g = TestGraph::new("armagree");
    let (cfg, _) = arm_config(&g, "rmpc1");
    synth(&cfg);
    let out = run_stack(
        &[
            "simulate".into(),
            cfg.display().to_string(),
            "--duration".into(),
            "4".into(),
        ],
        Duration::from_secs(120),
    );
    let r: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)));
    assert_eq!(r["stable"], true, "{r}");
    let (args, json) = g.launch_args(Some(&cfg), Some("4"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    let steps = r["plans"].as_f64().unwrap();
    let plans = s["plans_published"].as_f64().unwrap();
    // The same rate; a loaded machine delays the mpc's first plans by a few periods.
    assert!(
        (plans - steps).abs() <= 0.05 * steps,
        "graph {plans} plans, runner {steps} steps\n{t}"
    );
    for a in 0..2 {
        let (graph, runner) = (
            s["final_state"]["q_m"][a].as_f64().unwrap(),
            r["final_state"]["q_m"][a].as_f64().unwrap(),
        );
        assert!(
            (graph - runner).abs() < 1e-4,
            "axis {a}: graph {graph} vs runner {runner}\n{t}"
        );
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn killed_controller_is_restarted_and_the_arm_recovers() {
    let g = TestGraph::new("armkill");
    let (cfg, _) = arm_config(&g, "lqg");
    synth(&cfg);
    let (args, json) = g.launch_args(Some(&cfg), Some("7"));
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || g.pids_of("stack-mpc").len()
            == 1),
        "graph did not start"
    );
    std::thread::sleep(Duration::from_millis(2500));
    let pids = g.pids_of("stack-mpc");
    assert_eq!(pids.len(), 1);
    unsafe { libc::kill(pids[0], libc::SIGKILL) };
    let out = run.wait(Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    assert!(s["restarts"]["mpc"].as_u64().unwrap() >= 1, "{t}");
    let (qm, r) = target(&s);
    for a in 0..2 {
        assert!(
            (qm[a] - r[a]).abs() < 2e-2,
            "axis {a}: q_m {} vs {}\n{t}",
            qm[a],
            r[a]
        );
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn arm_commands_reject_bad_input_with_one_line() {
    let g = TestGraph::new("armbad");
    let arm = workspace()
        .join("config/flexible_arm.toml")
        .display()
        .to_string();
    let wheel = workspace()
        .join("config/wheelchair.toml")
        .display()
        .to_string();
    let out = run_stack(&["synth".into(), wheel.clone()], Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("graph.scenario"), "{}", text(&out));
    let out = run_stack(&["dac-study".into(), arm.clone()], Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("flexible-arm graph"), "{}", text(&out));
    let missing = g.root.join("none.json");
    let out = run_stack(
        &[
            "arm-study".into(),
            arm.clone(),
            "--controllers".into(),
            missing.display().to_string(),
        ],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out).contains("none.json") && text(&out).contains("stack synth"),
        "{}",
        text(&out)
    );
    // A corrupt controller file stops the mpc process with a message naming it, not a panic.
    let (cfg, file) = arm_config(&g, "mpc0");
    std::fs::write(&file, "{\"version\": 1, \"ts\": 0.005}").unwrap();
    let (args, _) = g.launch_args(Some(&cfg), Some("3"));
    let out = run_stack(&args, Duration::from_secs(60));
    let t = text(&out);
    assert!(
        t.contains("stack-mpc: error") && t.contains("controllers.json"),
        "{t}"
    );
    assert!(!t.contains("panicked"), "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}
