//! Real-time settings through the graph: what each process got is in the run summary and is
//! what the kernel shows from outside (`chrt -p`, `taskset -p` on the named loop thread), and a
//! setting the system refuses is a warning naming it, or with `required = true` a start-up
//! error that fails the graph.

use stack_tests::*;
use std::time::Duration;

/// The shipped real-time config, edited.
fn rt_config(g: &TestGraph, name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let text = shipped_config("wheelchair-rt.toml");
    let p = g.root.join(name);
    std::fs::write(&p, edit(text)).expect("write config");
    p
}

/// The loop thread named `name` of process `pid`, if it runs.
fn thread_named(pid: i32, name: &str) -> Option<u32> {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .ok()?
        .flatten()
        .find_map(|t| {
            let comm = std::fs::read_to_string(t.path().join("comm")).ok()?;
            (comm.trim() == name).then(|| t.file_name().to_string_lossy().parse().ok())?
        })
}

fn util(cmd: &str, tid: u32) -> Option<String> {
    match std::process::Command::new(cmd)
        .args(["-p", &tid.to_string()])
        .output()
    {
        Ok(o) if o.status.success() => Some(String::from_utf8_lossy(&o.stdout).into_owned()),
        _ => {
            eprintln!("skipped the `{cmd} -p` read-back: {cmd} not usable here");
            None
        }
    }
}

#[test]
fn the_summary_lists_what_each_process_got_and_the_kernel_agrees() {
    let g = TestGraph::new("rtgot");
    let cfg = rt_config(&g, "rt.toml", |t| t.replace("cpus = [1]", "cpus = [0]"));
    let (args, json) = g.launch_args(Some(&cfg), Some("4"));
    let run = Running::start(&args);
    // From outside, while it runs: the DAC's loop thread by its name.
    let mut seen = None;
    wait_for(Duration::from_secs(20), || {
        seen = g
            .pids_of("stack-dac")
            .first()
            .and_then(|&pid| thread_named(pid, "dac-loop"));
        seen.is_some()
    });
    let tid = seen.expect("a thread named dac-loop in stack-dac");
    let chrt = util("chrt", tid);
    let taskset = util("taskset", tid);
    let out = run.wait(Duration::from_secs(90));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let s = summary(&json);
    let dac = &s["realtime"]["dac"];
    assert_eq!(dac["tid"].as_u64(), Some(tid as u64), "{dac}");
    let refused: Vec<&str> = dac["refused"]
        .as_array()
        .expect("refused list")
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    if refused.contains(&"policy") {
        eprintln!("SCHED_FIFO refused on this machine: checking the warning instead");
        assert!(
            text(&out).contains("processes.dac.realtime.policy: SCHED_FIFO priority 80 refused"),
            "{}",
            text(&out)
        );
        assert_eq!(dac["policy"], "other");
    } else {
        assert_eq!(dac["policy"], "fifo", "{dac}");
        assert_eq!(dac["priority"], 80, "{dac}");
        assert_eq!(s["realtime"]["plant"]["policy"], "fifo");
        assert_eq!(s["realtime"]["plant"]["priority"], 70);
        if let Some(c) = chrt {
            assert!(
                c.contains("SCHED_FIFO") && c.contains("priority: 80"),
                "{c}"
            );
        }
    }
    assert_eq!(dac["cpus"], serde_json::json!([0]), "{dac}");
    if let Some(t) = taskset {
        assert!(t.trim_end().ends_with(": 1"), "{t}");
    }
    if !refused.contains(&"mlockall") {
        assert_eq!(dac["locked"], true, "{dac}");
    }
    // Negative control in the same run: the mpc asked for nothing and got SCHED_OTHER.
    assert_eq!(s["realtime"]["mpc"]["policy"], "other");
    assert_eq!(s["realtime"]["mpc"]["locked"], false);
    assert!(text(&out).contains("realtime dac"), "{}", text(&out));
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn a_cpu_that_does_not_exist_warns_or_fails_the_start_when_required() {
    // SAFETY: sysconf only reads.
    assert!(unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) } < 1000);
    let g = TestGraph::new("rtcpu");
    let warn = rt_config(&g, "warn.toml", |t| {
        t.replacen("cpus = [1]", "cpus = [1000]", 2)
    });
    let (args, json) = g.launch_args(Some(&warn), Some("2"));
    let out = run_stack(&args, Duration::from_secs(90));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(
        text(&out)
            .contains("stack-dac: warning: processes.dac.realtime.cpus: CPUs [1000] refused: "),
        "{}",
        text(&out)
    );
    let s = summary(&json);
    assert_eq!(s["realtime"]["dac"]["refused"], serde_json::json!(["cpus"]));
    assert_eq!(s["restarts"]["dac"], 0);

    // Required: the DAC ends at start with the error (exit 2) and, under restart = "never",
    // the graph fails.
    let strict = rt_config(&g, "strict.toml", |t| {
        // The overlay's dac table holds only its realtime settings: the policy joins them.
        t.replacen("cpus = [1]", "cpus = [1000]", 2)
            .replace("required = false", "required = true")
            + "\n[processes.dac]\nrestart = \"never\"\n"
    });
    let (args, json) = g.launch_args(Some(&strict), Some("10"));
    let out = run_stack(&args, Duration::from_secs(90));
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("stack-dac: error: processes.dac.realtime.cpus: CPUs [1000] refused: "),
        "{}",
        text(&out)
    );
    assert!(text(&out).contains("(required = true in processes.dac.realtime)"));
    let s = summary(&json);
    assert_eq!(s["failed"], true);
    assert_eq!(s["exits"]["dac"], serde_json::json!(["exit 2"]), "{s}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn rt_check_launches_the_graph_without_and_with_the_settings() {
    let g = TestGraph::new("rtchk");
    let config = workspace().join("config/wheelchair-rt.toml");
    let args: Vec<String> = vec![
        "rt-check".into(),
        config.display().to_string(),
        "--stress".into(),
        "0".into(),
        "--seconds".into(),
        "1".into(),
        "--json".into(),
        "--instance".into(),
        g.instance.clone(),
        "--ipc-root".into(),
        format!("{}/", g.root.display()),
    ];
    let out = run_stack(&args, Duration::from_secs(120));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let runs = r["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2, "{r}");
    assert_eq!(runs[0]["settings"], "off");
    assert_eq!(runs[1]["settings"], "on");
    // Off: the DAC got SCHED_OTHER; on: what the config asks, unless this machine refuses it.
    let off = runs[0]["dac_got"].as_str().unwrap();
    let on = runs[1]["dac_got"].as_str().unwrap();
    assert!(off.starts_with("other 0"), "{off}");
    assert!(
        on.starts_with("fifo 80") || on.starts_with("other 0"),
        "{on}"
    );
    assert_ne!(off, on, "the two runs must differ in their settings");
    for run in runs {
        assert_eq!(run["exit_code"], 0, "{run}");
        let p50 = run["p50_us"].as_f64().unwrap();
        let p99 = run["p99_us"].as_f64().unwrap();
        let max = run["max_us"].as_f64().unwrap();
        assert!(p50 <= p99 && p99 <= max, "{run}");
        let body = run["max_body_us"].as_f64().unwrap();
        assert!(body > 0.0 && body < 1e6, "{run}");
        assert!(run["actuator_rate_hz"].as_f64().unwrap() > 100.0, "{run}");
    }
    // A config without settings has nothing to compare: a one-line error, exit 2.
    let mut plain = args.clone();
    plain[1] = workspace()
        .join("config/wheelchair.toml")
        .display()
        .to_string();
    let out = run_stack(&plain, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("expected at least one [processes.NAME.realtime] to compare"),
        "{}",
        text(&out)
    );
    for run in ["off", "on"] {
        let id = stack_ipc::GraphId::new(
            &format!("{}_{run}", g.instance),
            &format!("{}/", g.root.display()),
        )
        .unwrap();
        let left = stack_ipc::cleanup::leftover_files(&id);
        assert!(left.is_empty(), "{run}: {left:?}");
    }
}
