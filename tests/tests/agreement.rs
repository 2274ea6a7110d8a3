//! The scenario runner (`stack simulate`: the graph's cores on a simulated clock) and the process
//! graph (`stack launch`) do the same thing on the default wheelchair scenario.
//!
//! Stated tolerances: the same evasions and collisions; plans within 10 % of the runner's MPC
//! steps; the final pose within 0.5 m along x (the graph's processes start a little after its
//! clock, so the chair lags by that start-up), 0.1 m in y and 0.1 rad in heading; the largest
//! lateral excursion within 0.1 m and the minimum clearance within 0.15 m.

use stack_tests::*;
use std::time::Duration;

#[test]
fn runner_and_graph_agree_on_the_default_scenario() {
    let g = TestGraph::new("agree");
    let out = run_stack(
        &["simulate".into(), "--duration".into(), "12".into()],
        Duration::from_secs(120),
    );
    let r: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)));
    let (args, json) = g.launch_args(None, Some("12"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert_eq!(r["evasions"], s["evasions"], "{t}");
    assert_eq!(r["evasions"].as_u64(), Some(1));
    assert_eq!(r["collisions"], s["collisions"], "{t}");
    let steps = 12.0 * 10.0;
    let plans = f(&s["plans_published"]);
    assert!((plans - steps).abs() <= 0.1 * steps, "plans {plans}: {t}");
    let (rf, gf) = (&r["final_state"], &s["final_state"]);
    let pose = [
        ("x", f(&rf["x"]), f(&gf["x"]), 0.5),
        ("y", f(&rf["y"]), f(&gf["y"]), 0.1),
        ("theta", f(&rf["theta"]), f(&gf["theta"]), 0.1),
    ];
    for (k, runner, graph, tol) in pose {
        assert!(
            (runner - graph).abs() <= tol,
            "{k}: runner {runner} vs graph {graph} (tolerance {tol})\n{t}"
        );
    }
    let (ry, gy) = (f(&r["max_y_m"]), f(&s["max_y_m"]));
    assert!(
        (ry - gy).abs() <= 0.1,
        "max y: runner {ry} vs graph {gy}\n{t}"
    );
    let (rc, gc) = (f(&r["min_clearance_m"]), f(&s["min_clearance_m"]));
    assert!(
        (rc - gc).abs() <= 0.15,
        "min clearance: runner {rc} vs graph {gc}\n{t}"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}
