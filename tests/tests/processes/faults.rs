//! Fault injection: SIGKILL processes mid-run and check the graph does what its config says.

use stack_tests::*;
use std::time::Duration;

/// The processes of the default graph that a crash test waits for and kills.
const GRAPH: [&str; 4] = ["stack-plant", "stack-dac", "stack-mpc", "stack-classifier"];

fn kill9(pid: i32) {
    // SAFETY: signalling a process of this test's graph.
    unsafe { libc::kill(pid, libc::SIGKILL) };
}

#[test]
fn killed_mpc_is_restarted_and_the_dac_bridges_the_gap() {
    let g = TestGraph::new("kmpc");
    let (args, json) = g.launch_args(None, Some("9"));
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || g.pids_of("stack-mpc").len()
            == 1),
        "mpc did not start"
    );
    std::thread::sleep(Duration::from_secs(3));
    let victim = g.pids_of("stack-mpc")[0];
    kill9(victim);
    // A new mpc (other pid) comes up.
    assert!(
        wait_for(Duration::from_secs(20), || g
            .pids_of("stack-mpc")
            .iter()
            .any(|&p| p != victim)),
        "mpc not restarted"
    );
    let out = run.wait(Duration::from_secs(60));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    assert_eq!(s["restarts"]["mpc"].as_u64(), Some(1), "{t}");
    assert!(
        s["exits"]["mpc"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e == "signal 9"),
        "{t}"
    );
    // While no plan came, the DAC followed the plan tail (and did not stop the chair at once).
    assert!(
        s["dac_mode_ticks"]["plan_tail"].as_u64().unwrap() > 50,
        "{t}"
    );
    assert!(
        s["plans_published"].as_u64().unwrap() > 40,
        "plans resumed: {t}"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn killed_plant_with_policy_never_stops_the_graph() {
    let g = TestGraph::new("kplant");
    let cfg = g.config("never.toml", |s| {
        s.replacen(
            "binary = \"stack-plant\"\nrestart = \"on-failure\"",
            "binary = \"stack-plant\"\nrestart = \"never\"",
            1,
        )
    });
    let (args, json) = g.launch_args(Some(&cfg), Some("30"));
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || g.pids_of("stack-plant").len()
            == 1),
        "plant did not start"
    );
    std::thread::sleep(Duration::from_secs(1));
    kill9(g.pids_of("stack-plant")[0]);
    let out = run.wait(Duration::from_secs(30));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "the graph failed: {t}");
    let s = summary(&json);
    assert!(
        s["exit_reason"]
            .as_str()
            .unwrap()
            .contains("process plant ended (signal 9)"),
        "{t}"
    );
    assert!(
        s["duration_s"].as_f64().unwrap() < 25.0,
        "stopped at once, not at the duration: {t}"
    );
    for b in ["stack-dac", "stack-mpc", "stack-classifier"] {
        assert!(g.pids_of(b).is_empty(), "{b} reaped");
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn a_new_launch_right_after_a_crash_works() {
    let g = TestGraph::new("crash");
    let mut args = vec!["launch".to_string(), "--duration".into(), "30".into()];
    args.extend(g.ipc_args());
    let run = g.start_running_all(&args, &GRAPH, Duration::from_secs(1));
    // Crash the whole graph: every child and the launcher, with SIGKILL, nobody cleans up.
    for b in GRAPH {
        for pid in g.pids_of(b) {
            kill9(pid);
        }
    }
    kill9(run.pid());
    let _ = run.wait(Duration::from_secs(10));
    assert!(
        !g.leftovers().is_empty(),
        "the crash left stale resources (precondition)"
    );
    // The next launch of the same instance cleans them and runs.
    let (args, json) = g.launch_args(None, Some("4"));
    let out = run_stack(&args, Duration::from_secs(60));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    assert!(s["plans_published"].as_u64().unwrap() > 20, "{t}");
    assert!(s["actuator_samples"].as_u64().unwrap() > 2000, "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// No other process can drive the graph's command and state topics: a
/// second publisher on `plant/actuator`, `mpc/plan`, `plant/state` or `bmi/command` is refused
/// while the graph runs (malformed and stale samples from the owner itself are covered by
/// `stack fault`'s nan and stale faults).
#[test]
fn a_second_publisher_on_the_graphs_topics_is_refused() {
    use stack_ipc::{ActuatorCommand, BmiCommand, GraphNode, MpcPlan, PlantState};
    let g = TestGraph::new("rogue");
    let (args, json) = g.launch_args(None, Some("6"));
    let run = g.start_running_all(&args, &GRAPH, Duration::from_secs(2));
    {
        let node = GraphNode::new(&g.id(), &format!("{}_intruder", g.instance))
            .expect("join the test graph");
        let refused = |r: Result<(), stack_ipc::IpcError>, topic: &str| match r {
            Err(e) => assert!(e.to_string().contains(topic), "{e}"),
            Ok(()) => panic!("a second publisher on {topic} was accepted"),
        };
        refused(
            node.publisher::<ActuatorCommand>().map(|_| ()),
            "plant/actuator",
        );
        refused(node.publisher::<MpcPlan>().map(|_| ()), "mpc/plan");
        refused(node.publisher::<PlantState>().map(|_| ()), "plant/state");
        refused(node.publisher::<BmiCommand>().map(|_| ()), "bmi/command");
    }
    let out = run.wait(Duration::from_secs(60));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    for p in ["plant", "dac", "mpc", "classifier"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
    }
}

/// Negative control: without a running graph the same publishers are accepted (so the refusal
/// above comes from the owners holding the one slot).
#[test]
fn with_the_graph_down_the_topics_are_free() {
    use stack_ipc::{ActuatorCommand, GraphNode};
    let g = TestGraph::new("free");
    let node = GraphNode::new(&g.id(), &format!("{}_solo", g.instance)).expect("node");
    assert!(node.publisher::<ActuatorCommand>().is_ok());
}
