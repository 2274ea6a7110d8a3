//! The scenario runner (`stack simulate`: the graph's cores on a simulated clock) and the process
//! graph (`stack launch`) do the same thing on the default wheelchair scenario.
//!
//! Stated tolerances: the same evasions and collisions; plans within 10 % of the runner's MPC
//! steps; the final pose within 0.5 m along x (the graph's processes start a little after its
//! clock, so the chair lags by that start-up), 0.1 m in y and 0.1 rad in heading; the largest
//! lateral excursion within 0.1 m and the minimum clearance within 0.15 m.

use stack_tests::*;
use std::collections::BTreeSet;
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

/// The lines of `src` (comments aside) that call what belongs to a node's `step` alone: the
/// calls whose order the step decides.
fn step_only_calls(src: &str, step_only: &[&str]) -> Vec<String> {
    src.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .filter(|l| step_only.iter().any(|p| l.contains(p)))
        .map(|l| l.trim().to_string())
        .collect()
}

/// Calls on a DAC converter, outside `stack_dac`'s converters and node.
fn converter_calls_outside_the_node(src: &str) -> Vec<String> {
    step_only_calls(src, &[".observe_scan(", ".take_event()", "hold.offer("])
}

/// Checks that each of `files` wires `node` and makes none of the `step_only` calls itself,
/// after a negative control: `before` (the former direct calls) is reported, `found` times.
fn driven_only_through(node: &str, files: &[&str], step_only: &[&str], before: &str, found: usize) {
    assert_eq!(
        step_only_calls(before, step_only).len(),
        found,
        "the negative control"
    );
    for f in files {
        let text = std::fs::read_to_string(workspace().join(f)).unwrap();
        assert!(text.contains(node), "{f} wires {node}");
        let calls = step_only_calls(&text, step_only);
        assert!(calls.is_empty(), "{f}: {calls:#?}");
    }
}

/// The property the node contract gives: the dac process and both runners (the wheelchair's and
/// the arm's) drive a DAC only through `DacNode::step`, so the order of its calls is written once.
/// The negative control: the runner's former direct calls are reported.
#[test]
fn the_dac_is_driven_only_through_its_node() {
    let before = "        if let Some(scan) = plant.sense(t, now) {\n            dac.observe_scan(&scan);\n        }\n            if let Some(e) = dac.take_event() {\n";
    assert_eq!(converter_calls_outside_the_node(before).len(), 2);
    let own = [
        "node.rs",
        "guarded.rs",
        "converter.rs",
        "hold.rs",
        "output.rs",
    ];
    let mut found = Vec::new();
    let mut read = 0;
    for dir in ["processes", "drivers", "examples"] {
        let mut stack = vec![workspace().join(dir)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() && p.file_name().is_some_and(|n| n != "target") {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    let in_dac = p.starts_with(workspace().join("processes/dac/src"));
                    let name = p.file_name().unwrap().to_string_lossy().to_string();
                    if in_dac && own.contains(&name.as_str()) {
                        continue;
                    }
                    read += 1;
                    let text = std::fs::read_to_string(&p).unwrap();
                    for l in converter_calls_outside_the_node(&text) {
                        found.push(format!("{}: {l}", p.display()));
                    }
                }
            }
        }
    }
    assert!(read > 50, "read {read} files");
    assert!(found.is_empty(), "{found:#?}");
}

/// The same for the plant: `stack-plant` and the wheelchair runner integrate, sample and sense
/// the simulated chair only through `PlantNode::step`. (The simulated ODrive is a drive's
/// protocol around the same simulator, not a plant process; the arm study drives `ArmSim`
/// directly.)
#[test]
fn the_plant_is_driven_only_through_its_node() {
    driven_only_through(
        "PlantNode",
        &[
            "processes/plant/src/main.rs",
            "processes/scenario/src/runner.rs",
        ],
        &[".advance(", ".sense(", "plant.tick("],
        "        if let Some(scan) = plant.sense(now as f64 / NS as f64, now) {\n        let out = plant.tick(\n",
        2,
    );
}

/// The same for the classifier: `stack-classifier` and the runner's BMI feed decide only through
/// `ClassifierNode::step` (the EEG chunks pushed at their place in the stream, then one decision).
#[test]
fn the_classifier_is_driven_only_through_its_node() {
    driven_only_through(
        "ClassifierNode",
        &[
            "processes/classifier/src/main.rs",
            "processes/scenario/src/lib.rs",
        ],
        &[".push_at(", ".push(t", ".decide(", "script.command("],
        "                classifier.push(t, &chans);\n                classifier.decide(t).command(now_ns)\n",
        2,
    );
}

/// The same for the mpc: `stack-mpc` and the runner plan only through `MpcNode::step` (state,
/// then the BMI commands, then the period's job) and `MpcNode::finish`.
#[test]
fn the_mpc_is_driven_only_through_its_node() {
    driven_only_through(
        "MpcNode",
        &[
            "processes/mpc/src/main.rs",
            "processes/scenario/src/runner.rs",
        ],
        &[".observe(", ".job(", "planning.command(", "core.finish("],
        "            planning.command(&cmd, now);\n            if let Some(job) = planning.job(now, now) {\n",
        2,
    );
}

/// The topic types a `Node` impl for `node` declares in `READS` / `WRITES` (the identifiers
/// before `::NAME` in each constant), read from its source.
fn declared(src: &str, node: &str) -> (BTreeSet<String>, BTreeSet<String>) {
    let at = src
        .find(&format!("Node for {node}"))
        .unwrap_or_else(|| panic!("no `impl Node for {node}`"));
    let constant = |name: &str| -> BTreeSet<String> {
        let from = at + src[at..].find(&format!("const {name}")).unwrap();
        let to = from + src[from..].find(';').unwrap();
        names_before(&src[from..to], "::NAME")
    };
    (constant("READS"), constant("WRITES"))
}

/// The last path segment before each `marker` in `text`.
fn names_before(text: &str, marker: &str) -> BTreeSet<String> {
    text.match_indices(marker)
        .map(|(i, _)| {
            let head = &text[..i];
            let start = head
                .rfind(|c: char| !(c.is_alphanumeric() || c == '_'))
                .map_or(0, |k| k + 1);
            head[start..].to_string()
        })
        .collect()
}

/// The topic types a process main opens: `subscriber::<T>` and `publisher::<T>`.
fn opened(src: &str) -> (BTreeSet<String>, BTreeSet<String>) {
    let of = |call: &str| -> BTreeSet<String> {
        src.match_indices(call)
            .map(|(i, _)| {
                let rest = &src[i + call.len()..];
                rest[..rest.find('>').unwrap()].to_string()
            })
            .collect()
    };
    (of("subscriber::<"), of("publisher::<"))
}

/// The wiring is declared once: each process main opens exactly the topics its node declares
/// in `READS` / `WRITES`, the declaration the runner derives its step order from
/// (`stack_ipc::node::schedule`). The negative control: a main that subscribes one more topic
/// than its node reads is reported.
#[test]
fn each_process_opens_the_topics_its_node_declares() {
    let pairs = [
        (
            "processes/dac/src/main.rs",
            "processes/dac/src/node.rs",
            "DacNode",
        ),
        (
            "processes/mpc/src/main.rs",
            "processes/mpc/src/node.rs",
            "MpcNode",
        ),
        (
            "processes/plant/src/main.rs",
            "processes/plant/src/node.rs",
            "PlantNode",
        ),
        (
            "processes/classifier/src/main.rs",
            "processes/classifier/src/node.rs",
            "ClassifierNode",
        ),
        (
            "processes/classifier/src/bin/stack-eeg-source.rs",
            "processes/classifier/src/node.rs",
            "EegSourceNode",
        ),
    ];
    let read = |f: &str| std::fs::read_to_string(workspace().join(f)).unwrap();
    for (main, node_file, node) in pairs {
        let want = declared(&read(node_file), node);
        assert!(!want.1.is_empty(), "{node} writes something");
        assert_eq!(
            opened(&read(main)),
            want,
            "{main} against {node}'s READS / WRITES"
        );
    }
    let (main, node_file, node) = pairs[0];
    let extra = read(main) + "\n    let m = j.subscriber::<Manoeuvre>();\n";
    assert_ne!(
        opened(&extra),
        declared(&read(node_file), node),
        "the negative control"
    );
}
