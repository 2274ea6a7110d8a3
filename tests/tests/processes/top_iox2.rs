//! `stack top --once --json` against the upstream CLI: both measure the actuator rate of one
//! running graph, and agree within 5 %. Needs `iox2` (iceoryx2-cli 0.10.0) on PATH:
//! `cargo install iceoryx2-cli --version 0.10.0` (slow, so not part of `./dev.sh test`); without
//! it the test says so and skips.
//!
//! `iox2 service hz` writes one RON record per second (`rate_hz: 997.0,` among others); the
//! parse takes the last `rate_hz`, checked against output of the real iceoryx2-cli 0.10.0, and a
//! format it does not understand fails the test with the output.

use stack_tests::*;
use std::process::{Command, Stdio};
use std::time::Duration;

fn last_hz(text: &str) -> Option<f64> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("rate_hz:"))
        .filter_map(|v| v.trim().trim_end_matches(',').parse::<f64>().ok())
        .next_back()
}

#[test]
fn the_hz_parser_reads_the_last_rate() {
    // Verbatim from iceoryx2-cli 0.10.0 (`iox2 service hz`, one RON record per second).
    let real = "(\n    rate_hz: 995.9235218736806,\n    avg_s: 0.0010040931638190956,\n    \
                min_s: 0.00000036400000000000003,\n    max_s: 0.00503562,\n    \
                std_dev_s: 0.0002569467206245193,\n    window: 995,\n)\n(\n    \
                rate_hz: 997.0021670604986,\n    avg_s: 0.0010030068469643754,\n";
    assert_eq!(last_hz(real), Some(997.0021670604986));
    assert_eq!(last_hz("window: 995,\n"), None);
    assert_eq!(last_hz("no rate"), None);
}

#[test]
fn top_agrees_with_iox2_service_hz_on_the_actuator_rate() {
    if !Command::new("iox2")
        .arg("--help")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        eprintln!(
            "SKIPPED: `iox2` is not on PATH (cargo install iceoryx2-cli --version 0.10.0, then \
             cargo test -p stack-tests --test processes top_iox2::)"
        );
        return;
    }
    let g = TestGraph::new("iox2");
    let (args, _) = g.launch_args(None, Some("25"));
    let run = g.start_running(&args, Duration::from_secs(2));
    let work = g.root.join("iox2");
    let mut cfg = vec!["iox2-config".to_string()];
    cfg.extend(g.ipc_args());
    cfg.extend([
        "--out".into(),
        work.join("config/iceoryx2.toml").display().to_string(),
    ]);
    let o = run_stack(&cfg, Duration::from_secs(30));
    assert!(o.status.success(), "{}", text(&o));
    let mut hz = Command::new("iox2")
        .args(["service", "hz", &format!("{}/plant/actuator", g.instance)])
        .current_dir(&work)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn iox2");
    let mut top = vec![
        "top".to_string(),
        "--once".into(),
        "--json".into(),
        "--window".into(),
        "3".into(),
    ];
    top.extend(g.ipc_args());
    let o = run_stack(&top, Duration::from_secs(60));
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|_| panic!("{}", text(&o)));
    std::thread::sleep(Duration::from_secs(2));
    let _ = hz.kill();
    let out = hz.wait_with_output().expect("iox2 output");
    let iox = String::from_utf8_lossy(&out.stdout).into_owned();
    let ours = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == "plant/actuator")
        .and_then(|t| t["rate_hz"].as_f64())
        .unwrap_or_else(|| panic!("no actuator rate from stack top: {v}"));
    let theirs = last_hz(&iox).unwrap_or_else(|| {
        panic!(
            "no rate in the output of iox2 service hz:\n{iox}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    eprintln!("actuator rate: stack top {ours:.1} Hz, iox2 service hz {theirs:.1} Hz");
    assert!(
        (ours / theirs - 1.0).abs() <= 0.05,
        "stack top {ours:.1} Hz vs iox2 {theirs:.1} Hz"
    );
    let _ = run.wait(Duration::from_secs(60));
}
