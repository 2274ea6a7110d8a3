//! The graph's CPU bill in `stack launch`'s summary: each process's CPU seconds per second of
//! operation and wake-ups per second, read from /proc. The 1 kHz loops wake a thousand times a
//! second and the 10 Hz classifier ten; a DAC told to spin the last 500 µs before each deadline
//! (`[processes.dac.realtime] spin_us = 500`) is billed about half a core more, so the bill
//! measures the processes rather than printing a constant.

use stack_tests::*;
use std::time::Duration;

fn bill(g: &TestGraph, config: Option<&std::path::Path>) -> serde_json::Value {
    let (args, json) = g.launch_args(config, Some("8"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("cpu total"), "the summary prints the bill: {t}");
    summary(&json)["cpu"].clone()
}

/// `stack top` shows the same bill live, over its window.
#[test]
fn stack_top_shows_each_process_cpu_and_wake_ups() {
    let g = TestGraph::new("cputop");
    let (args, _) = g.launch_args(None, Some("10"));
    let run = g.start_running_all(
        &args,
        &["stack-plant", "stack-dac", "stack-mpc"],
        Duration::from_secs(2),
    );
    let mut top: Vec<String> = ["top", "--once", "--json", "--window", "2"]
        .map(String::from)
        .to_vec();
    top.extend(g.ipc_args());
    let o = run_stack(&top, Duration::from_secs(60));
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|_| panic!("{}", text(&o)));
    let of = |name: &str| {
        v["processes"]
            .as_array()
            .and_then(|p| p.iter().find(|p| p["name"] == name).cloned())
            .unwrap_or_else(|| panic!("no {name} in stack top: {v}"))
    };
    let dac = of("dac");
    let w = dac["wakeups_per_s"].as_f64().unwrap_or(0.0);
    assert!((500.0..1500.0).contains(&w), "{dac}");
    let c = dac["cpu_percent"].as_f64().unwrap_or(-1.0);
    assert!((0.0..100.0).contains(&c), "{dac}");
    let w = of("classifier")["wakeups_per_s"].as_f64().unwrap_or(0.0);
    assert!((5.0..100.0).contains(&w), "{v}");
    let _ = run.wait(Duration::from_secs(60));
}

#[test]
fn every_process_is_billed_and_the_bill_follows_the_work() {
    let g = TestGraph::new("cpu");
    let cpu = bill(&g, None);
    let share = |p: &str, k: &str| cpu[p][k].as_f64().unwrap_or(f64::NAN);
    // The kernel counts CPU time in 10 ms ticks: the 10 Hz classifier may not reach one.
    for p in ["plant", "dac", "mpc", "classifier", "launcher"] {
        let c = share(p, "cpu_per_s");
        assert!((0.0..1.0).contains(&c), "{p}: {c} CPU s/s in {cpu}");
        assert!(share(p, "measured_s") >= 5.0, "{p}: {cpu}");
    }
    for p in ["plant", "dac", "mpc"] {
        assert!(share(p, "cpu_per_s") > 0.0, "{p}: {cpu}");
    }
    for p in ["plant", "dac"] {
        let w = share(p, "wakeups_per_s");
        assert!((500.0..1500.0).contains(&w), "{p}: {w} wake-ups/s in {cpu}");
    }
    let w = share("classifier", "wakeups_per_s");
    assert!(
        (5.0..100.0).contains(&w),
        "classifier: {w} wake-ups/s in {cpu}"
    );

    let spin = g.config("spin.toml", |s| {
        format!("{s}\n[processes.dac.realtime]\nspin_us = 500\n")
    });
    let spun = bill(&g, Some(&spin));
    let dac = spun["dac"]["cpu_per_s"].as_f64().unwrap_or(0.0);
    assert!(
        dac > share("dac", "cpu_per_s") + 0.2,
        "a spinning DAC costs more: {dac} against {}",
        share("dac", "cpu_per_s")
    );
}
