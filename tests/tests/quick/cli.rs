//! The one-shot commands checked from outside: `stack mpc-step`, `stack iox2-config`, `stack
//! check`'s advisories.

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

/// `stack iox2-config` writes the iceoryx2 config of an instance (what the upstream `iox2` CLI
/// reads from ./config/iceoryx2.toml); a bad instance name is a one-line error.
#[test]
fn iox2_config_names_the_instance_and_its_root() {
    let g = TestGraph::new("iox2cfg");
    let out = g.root.join("config/iceoryx2.toml");
    let mut args = vec!["iox2-config".to_string()];
    args.extend(g.ipc_args());
    args.extend(["--out".into(), out.display().to_string()]);
    let o = run_stack(&args, Duration::from_secs(30));
    assert!(o.status.success(), "{}", text(&o));
    let t = std::fs::read_to_string(&out).unwrap();
    assert!(t.contains(&format!("prefix = \"{}-\"", g.instance)), "{t}");
    assert!(
        t.contains(&format!("root-path = \"{}/\"", g.root.display())),
        "{t}"
    );
    let o = run_stack(
        &[
            "iox2-config".into(),
            "--instance".into(),
            "Bad Name".into(),
            "--out".into(),
            out.display().to_string(),
        ],
        Duration::from_secs(30),
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(e.trim().lines().count(), 1, "{e}");
}

/// `stack top --once --json` on a running graph: every process from its heartbeat, the plant
/// state and the actuator at about their 1 kHz, the plan at about 10 Hz; on an instance that is
/// not running, a one-line error.
#[test]
fn top_sees_every_process_and_the_topic_rates() {
    let g = TestGraph::new("top");
    let (args, _json) = g.launch_args(None, Some("10"));
    let run = g.start_running(&args, Duration::from_secs(2));
    let mut top = vec!["top".to_string(), "--once".into(), "--json".into()];
    top.extend(g.ipc_args());
    let o = run_stack(&top, Duration::from_secs(60));
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|_| panic!("{}", text(&o)));
    let names: Vec<&str> = v["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["classifier", "dac", "mpc", "plant"], "{v}");
    let rate = |topic: &str| {
        v["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == topic)
            .and_then(|t| t["rate_hz"].as_f64())
            .unwrap_or(f64::NAN)
    };
    // Wide bands: a loaded machine slows the loops, but not by a factor of two.
    assert!((500.0..1500.0).contains(&rate("plant/state")), "{v}");
    assert!((500.0..1500.0).contains(&rate("plant/actuator")), "{v}");
    assert!((5.0..15.0).contains(&rate("mpc/plan")), "{v}");
    assert!(v["processes"][0]["state"] == "running", "{v}");
    let out = run.wait(Duration::from_secs(60));
    assert!(out.status.success(), "{}", text(&out));
    // The graph is gone: nothing to watch.
    let o = run_stack(&top, Duration::from_secs(30));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(e.contains("nothing of it"), "{e}");
}

/// `stack check` warns (and still passes) on minimax-exact under the continuous DAC boundary,
/// naming the keys; the same config with `boundary = "fresh"` gets no warning (the control).
#[test]
fn check_warns_on_minimax_exact_with_the_continuous_boundary() {
    let g = TestGraph::new("chkadv");
    let exact = |s: &str| {
        s.replacen(
            "controller = \"minimax-rt\"",
            "controller = \"minimax-exact\"",
            1,
        )
    };
    let continuous = g.config("exact-continuous.toml", exact);
    let fresh = g.config("exact-fresh.toml", |s| {
        exact(s).replacen("boundary = \"continuous\"", "boundary = \"fresh\"", 1)
    });
    for (cfg, warned) in [(continuous, true), (fresh, false)] {
        let out = run_stack(
            &["check".to_string(), cfg.display().to_string()],
            Duration::from_secs(30),
        );
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{}: {e}", cfg.display());
        assert_eq!(
            e.contains("warning") && e.contains("dac.boundary") && e.contains("minimax-exact"),
            warned,
            "{}: {e}",
            cfg.display()
        );
    }
}

/// `stack robust-study --disturbance-scale`: the nominal rows once, the minimax rows at each
/// scale, the scale in the table and the JSON; the scale reaches the controller (the rows at 1
/// and 0.1 differ: the flag ignored, they would be equal); a scale that leaves no feasible input
/// is refused before any row runs, naming the row.
#[test]
fn robust_study_runs_the_minimax_rows_at_each_disturbance_scale() {
    let g = TestGraph::new("robscale");
    let out_dir = g.root.join("study");
    let study = |scales: &str| {
        run_stack(
            &[
                "robust-study".into(),
                "--grid".into(),
                "2".into(),
                "--duration".into(),
                "2".into(),
                "--disturbance-scale".into(),
                scales.into(),
                "--out".into(),
                out_dir.display().to_string(),
            ],
            Duration::from_secs(300),
        )
    };
    let out = study("1,0.1");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("| controller | N | disturbance scale |"),
        "{t}"
    );
    let rows: Vec<Vec<&str>> = stdout
        .lines()
        .filter(|l| l.starts_with("| Nominal") || l.starts_with("| Minimax"))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    let names: Vec<(&str, &str)> = rows.iter().map(|r| (r[1], r[3])).collect();
    assert_eq!(
        names,
        vec![("Nominal", "-"), ("MinimaxRt", "1"), ("MinimaxRt", "0.1")],
        "{t}"
    );
    assert_ne!(
        rows[1][4..],
        rows[2][4..],
        "the scale changes the rows: {t}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("robust_study.json")).unwrap())
            .unwrap();
    let scales: Vec<serde_json::Value> = json
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["disturbance_scale"].clone())
        .collect();
    assert_eq!(scales.len(), 12, "4 (l, c) x 3 rows");
    assert!(scales[..4].iter().all(|s| s.is_null()), "{scales:?}");
    assert!(scales[4..8].iter().all(|s| s == 1.0), "{scales:?}");
    assert!(scales[8..].iter().all(|s| s == 0.1), "{scales:?}");

    let out = study("0.1,1000");
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{t}");
    assert!(
        t.contains("MinimaxRt, N = 10, disturbance scale 1000: MPC setup:")
            && t.contains("no robust input is feasible"),
        "{t}"
    );
    assert!(!t.contains("runs of"), "refused before any row ran: {t}");
    for bad in ["0", "1,1", "inf", "x"] {
        let out = study(bad);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", text(&out));
        assert!(
            text(&out).contains("--disturbance-scale"),
            "{bad}: {}",
            text(&out)
        );
    }
}

/// `stack config show` prints an overlay merged with its base, each value with its file;
/// `stack check` and `stack config show` refuse a broken overlay with one line naming the key.
#[test]
fn config_show_names_where_each_value_comes_from() {
    let nominal = workspace().join("config/wheelchair-nominal.toml");
    let out = run_stack(
        &[
            "config".into(),
            "show".into(),
            nominal.display().to_string(),
        ],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", text(&out));
    let shown = String::from_utf8_lossy(&out.stdout).to_string();
    let line = |key: &str| -> String {
        shown
            .lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .unwrap_or_else(|| panic!("no {key} in:\n{shown}"))
            .to_string()
    };
    assert!(line("controller").contains("\"nominal\""), "{shown}");
    assert!(
        line("controller").ends_with("wheelchair-nominal.toml"),
        "{shown}"
    );
    assert!(
        line("horizon").ends_with("config/wheelchair.toml"),
        "{shown}"
    );
    // The output is TOML that `stack check` accepts as a plain config of its own.
    let g = TestGraph::new("cfgshow");
    let whole = g.root.join("whole.toml");
    std::fs::write(&whole, &shown).unwrap();
    let out = run_stack(
        &["check".into(), whole.display().to_string()],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", text(&out));
    // An overlay whose base is missing, and one with an unknown key.
    for (name, body, key) in [
        ("orphan.toml", "extends = \"gone.toml\"\n", "extends"),
        (
            "typo.toml",
            &format!(
                "extends = {:?}\n[mpc]\nhorizn = 3\n",
                nominal.display().to_string()
            ),
            "mpc.horizn",
        ),
    ] {
        let p = g.root.join(name);
        std::fs::write(&p, body).unwrap();
        for cmd in [vec!["check"], vec!["config", "show"]] {
            let mut args: Vec<String> = cmd.iter().map(|s| s.to_string()).collect();
            args.push(p.display().to_string());
            let out = run_stack(&args, Duration::from_secs(60));
            assert_eq!(out.status.code(), Some(2), "{}", text(&out));
            let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
            assert_eq!(err.lines().count(), 1, "{err}");
            assert!(
                err.contains(name) && err.contains(&format!("key `{key}`")),
                "{err}"
            );
            assert!(out.stdout.is_empty(), "{}", text(&out));
        }
    }
}
