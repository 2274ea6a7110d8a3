//! The dependency rules of ARCHITECTURE.md, checked over `cargo metadata`: the models sit below
//! everything, no controller or synthesis depends on the simulator, the offline synthesis and
//! the models link no IPC, the scenario runner wires cores without the process shell.

use stack_tests::workspace;
use std::collections::{BTreeMap, BTreeSet};

/// Normal (non-dev, non-build) dependencies of every package, by name.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn metadata_graph() -> Graph {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--offline"])
        .current_dir(workspace())
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata JSON");
    let names: BTreeMap<&str, &str> = m["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    let mut g = Graph::new();
    for node in m["resolve"]["nodes"].as_array().unwrap() {
        let from = names[node["id"].as_str().unwrap()].to_string();
        let deps = g.entry(from).or_default();
        for d in node["deps"].as_array().unwrap() {
            let normal = d["dep_kinds"]
                .as_array()
                .unwrap()
                .iter()
                .any(|k| k["kind"].is_null());
            if normal {
                deps.insert(names[d["pkg"].as_str().unwrap()].to_string());
            }
        }
    }
    g
}

fn reachable(g: &Graph, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.to_string()];
    while let Some(p) = stack.pop() {
        for d in g.get(&p).into_iter().flatten() {
            if seen.insert(d.clone()) {
                stack.push(d.clone());
            }
        }
    }
    seen
}

/// Every broken rule, one line each.
fn violations(g: &Graph) -> Vec<String> {
    let mut v = Vec::new();
    let ours = |s: &String| s.starts_with("stack-");
    let direct = |p: &str| -> BTreeSet<String> {
        g.get(p)
            .into_iter()
            .flatten()
            .filter(|d| ours(d))
            .cloned()
            .collect()
    };
    // Who may depend on whom, directly, among the stack's crates.
    let allowed: [(&str, &[&str]); 10] = [
        // The model owns its parameter types; the config deserialises into them.
        ("stack-model", &[]),
        ("stack-config", &["stack-model"]),
        ("stack-prng", &[]),
        ("stack-ipc", &[]),
        // The guard sees the range scan, the model and nothing of the MPC, the DAC or the BMI.
        ("stack-guard", &["stack-model", "stack-config", "stack-ipc"]),
        ("stack-synth", &["stack-model", "stack-config"]),
        ("stack-shell", &["stack-ipc", "stack-config"]),
        (
            "stack-mpc",
            &[
                "stack-model",
                "stack-config",
                "stack-ipc",
                "stack-synth",
                "stack-shell",
            ],
        ),
        // A real driver is at the simulator's level: the model, the wire, the shell; no
        // controller, no simulator.
        (
            "stack-odrive",
            &["stack-model", "stack-config", "stack-ipc", "stack-shell"],
        ),
        (
            "stack-dac",
            &[
                "stack-model",
                "stack-config",
                "stack-ipc",
                "stack-shell",
                "stack-guard",
            ],
        ),
    ];
    for (p, ok) in allowed {
        for d in direct(p) {
            if !ok.contains(&d.as_str()) {
                v.push(format!("{p} depends on {d}"));
            }
        }
    }
    // The models and the offline synthesis link no IPC and no process shell.
    for p in ["stack-model", "stack-synth", "stack-config"] {
        for d in reachable(g, p) {
            if d == "iceoryx2" || d == "stack-shell" || d == "stack-ipc" {
                v.push(format!("{p} reaches {d}"));
            }
        }
    }
    // Nothing but the runner, the launcher, the tests and the simulated ODrive (a simulator
    // itself: the chair behind a simulated drive) depends on the simulator.
    for (p, deps) in g {
        let may = [
            "stack-scenario",
            "stack-launcher",
            "stack-tests",
            "stack-odrive-sim",
        ];
        if deps.contains("stack-plant") && !may.contains(&p.as_str()) {
            v.push(format!("{p} depends on the simulator stack-plant"));
        }
        if deps.contains("stack-golden") {
            v.push(format!("{p} depends on stack-golden outside its tests"));
        }
    }
    // The scenario runner wires the cores itself: no process shell of its own (a process crate
    // carries its shell for its binary, so the shell is reachable through the cores' packages).
    for p in ["stack-scenario", "stack-model", "stack-synth"] {
        if direct(p).contains("stack-shell") {
            v.push(format!("{p} depends on stack-shell"));
        }
    }
    v
}

#[test]
fn the_dependency_rules_hold() {
    let g = metadata_graph();
    for p in ["stack-model", "stack-synth", "stack-mpc", "stack-plant"] {
        assert!(g.contains_key(p), "{p} is a workspace package");
    }
    let v = violations(&g);
    assert!(v.is_empty(), "{}", v.join("\n"));
}

/// Negative control: the same checks on the real graph with forbidden edges added (controllers
/// on the simulator, the synthesis on the mpc, the models on the config) report them.
#[test]
fn the_rules_catch_a_forbidden_layout() {
    let mut g = metadata_graph();
    for (from, to) in [
        ("stack-mpc", "stack-plant"),
        ("stack-dac", "stack-plant"),
        ("stack-synth", "stack-mpc"),
        ("stack-model", "stack-config"),
    ] {
        g.get_mut(from).unwrap().insert(to.to_string());
    }
    let v = violations(&g);
    for needle in [
        "stack-mpc depends on stack-plant",
        "stack-dac depends on the simulator stack-plant",
        "stack-synth depends on stack-mpc",
        "stack-synth reaches iceoryx2",
        "stack-model depends on stack-config",
    ] {
        assert!(v.iter().any(|l| l == needle), "{needle}: {v:?}");
    }
}
