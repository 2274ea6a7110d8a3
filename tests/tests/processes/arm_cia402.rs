//! The flexible-arm graph over CANopen CiA 402 (`config/flexible_arm-cia402.toml`) through
//! `stack synth` and `stack launch`, with no code change: the driver `stack-arm-drive` in the
//! plant's place masters the two drives that `stack-sim-cia402` simulates, over the datagram
//! bus between the two processes; the synthesised controller must bring the arm to the
//! set-point through the disturbance as it does with the plant simulator (arm_graph.rs).
//! A driver killed with SIGKILL leaves the drives at zero torque within their RPDO timeout,
//! and the restarted driver brings them back (negative control: with a 60 s timeout the last
//! torque stays on while the driver is away). n_Q = 2 keeps the debug-build synthesis short.

use stack_tests::*;
use std::time::Duration;

/// The CiA 402 arm config for this test (its own controller file, n_Q = 2, then `edits`: each
/// `from` must be in the file), with its controllers synthesised.
fn arm402_config(g: &TestGraph, edits: &[(&str, &str)]) -> std::path::PathBuf {
    let base = shipped_config("flexible_arm-cia402.toml");
    let file = g.root.join("controllers.json");
    assert!(
        !base.contains("[synth"),
        "the CiA 402 overlay sets no [synth]"
    );
    // The shipped overlay's base keeps the synthesis; this test's own file and a small n_Q.
    let mut edited = format!(
        "{base}\n[synth]\ncontroller_file = {:?}\n\n[synth.youla]\nnq = 2\n",
        file.display().to_string()
    );
    assert!(edited.contains("binary = \"stack-arm-drive\"") && edited.contains("stack-sim-cia402"));
    for (from, to) in edits {
        assert!(edited.contains(from), "{from:?} not in the CiA 402 config");
        edited = edited.replacen(from, to, 1);
    }
    let cfg = g.root.join("arm402.toml");
    std::fs::write(&cfg, edited).expect("write config");
    let out = run_stack(
        &["synth".into(), cfg.display().to_string()],
        Duration::from_secs(900),
    );
    assert!(out.status.success(), "{}", text(&out));
    cfg
}

#[test]
fn the_arm_runs_over_cia402_between_a_driver_and_simulated_drives() {
    // Alone: it checks the control accuracy, which another graph's load bends.
    let g = TestGraph::alone("arm402");
    let cfg = arm402_config(&g, &[]);
    let (args, json) = g.launch_args(Some(&cfg), Some("4"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    // The driver brought both drives up once, over the bus, without a watchdog stop or a
    // failed bring-up.
    assert!(
        t.contains("stack-arm-drive: bus dgram:")
            && t.contains(
                " 0 bus errors; 2 enables, 0 drops, 0 failed bring-ups, 0 watchdog stops"
            ),
        "{t}"
    );
    // The bring-up read each drive's 29-byte device name 0x1008 by segmented upload.
    for axis in [0, 1] {
        let line =
            format!("stack-arm-drive: axis {axis}: device \"stack-sim-cia402 torque drive\"");
        assert!(t.contains(&line), "{line}\n{t}");
    }
    // The simulated drives end without an error code: in Operation enabled, or in the quick
    // stop of the driver's shutdown, whichever process the launcher stopped first.
    let sim = t
        .lines()
        .find(|l| l.contains("stack-sim-cia402: bus"))
        .unwrap_or_else(|| panic!("no exit line of stack-sim-cia402\n{t}"));
    assert!(
        sim.contains("error codes 0x0000 / 0x0000") && !sim.contains("FAULT"),
        "{sim}"
    );
    let s = summary(&json);
    // As with the simulator: step at 0 s, 200 N m at 2 s, within 5 mrad of the set-point by 4 s
    // (the C-arc's operating point carries the static deflection g / k).
    let r = [0.1, -0.15 + 200.0 / 1.5e5];
    for (a, r) in r.iter().enumerate() {
        let q = s["final_state"]["q_m"][a].as_f64().unwrap();
        assert!((q - r).abs() < 5e-3, "axis {a}: q_m {q} vs {r}\n{t}");
    }
    // The run summary names the driver with its bus statistics: at 1 kHz one RPDO per axis
    // and a SYNC each cycle, two TPDOs per axis back, for the 4 s run (start-up included).
    let can = &s["can_drivers"]["plant"];
    assert_eq!(can["enables"].as_u64(), Some(2), "{can}");
    assert_eq!(can["failed_bringups"].as_u64(), Some(0), "{can}");
    assert_eq!(can["bus_errors"].as_u64(), Some(0), "{can}");
    let (tx, rx) = (
        can["frames_tx"].as_u64().unwrap(),
        can["frames_rx"].as_u64().unwrap(),
    );
    assert!(tx >= 3 * 2000 && rx >= 4 * 2000, "{can}");
    assert!(can["states"].as_u64().unwrap() >= 2000, "{can}");
    assert!(
        t.contains("driver plant        CANopen 1000 Hz: out "),
        "{t}"
    );
    // A driver publishes no true state.
    assert!(s["final_state"]["truth"].is_null(), "{}", s["final_state"]);
    for p in ["plant", "drivesim", "dac", "mpc"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
    let bus = g.root.join(format!("{}-can0", g.id().instance));
    let left: Vec<_> = std::fs::read_dir(&bus)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "bus sockets left behind: {left:?}");
}

/// The driver restarts after 2 s, so a torque left on by the drive would stay on that long. (On a
/// loaded 2-core machine a restarted driver can send its first heartbeat over 1 s after its
/// start; the launcher gives the first heartbeat `startup_timeout_ms`, 10 s by default, not the
/// hang timeout.)
const RESTART_LATER: (&str, &str) = (
    "binary = \"stack-arm-drive\"\nargs = [\"--nodes\", \"1,2\"]\nrestart = \"never\"",
    "binary = \"stack-arm-drive\"\nargs = [\"--nodes\", \"1,2\"]\nrestart = \"on-failure\"\nmax_restarts = 3\nbackoff_ms = 2000.0",
);

/// Launches `cfg` for 7 s, SIGKILLs the driver 3 s after it started (the drives are enabled
/// and hold the arm against the set-point step with a non-zero torque), returns the summary
/// and the output.
fn kill_arm_driver(g: &TestGraph, cfg: &std::path::Path) -> (serde_json::Value, String) {
    let (args, json) = g.launch_args(Some(cfg), Some("7"));
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || g
            .pids_of("stack-arm-drive")
            .len()
            == 1),
        "the driver did not start"
    );
    std::thread::sleep(Duration::from_secs(3));
    let pids = g.pids_of("stack-arm-drive");
    assert_eq!(pids.len(), 1, "one driver");
    // SAFETY: signalling this test's driver.
    unsafe { libc::kill(pids[0], libc::SIGKILL) };
    let out = run.wait(Duration::from_secs(120));
    (summary(&json), text(&out))
}

fn count(t: &str, pat: &str) -> usize {
    t.lines().filter(|l| l.contains(pat)).count()
}

#[test]
fn a_killed_cia402_driver_leaves_the_drives_at_zero_torque_within_their_rpdo_timeout() {
    let g = TestGraph::new("arm402k");
    let cfg = arm402_config(&g, &[RESTART_LATER]);
    let (s, t) = kill_arm_driver(&g, &cfg);
    assert!(t.contains("signal 9"), "the driver was killed: {t}");
    // --rpdo-timeout-ms 200; the simulated drives check every 1 ms tick, which a loaded
    // machine delays by tens of ms at worst.
    let unfed = s["unfed_torque_max_ms"]
        .as_u64()
        .expect("unfed_torque_max_ms");
    eprintln!(
        "figure: CiA 402, RPDO timeout 200 ms: longest unfed torque {unfed} ms, {} trips",
        s["drive_watchdog_trips"]
    );
    assert!(
        unfed <= 200 + 60,
        "torque stayed on {unfed} ms without the host: {t}"
    );
    // Both drives faulted on the RPDO timeout (0x8250) out of Operation enabled: the fault
    // reaction brakes the motor, then Fault with zero torque and the holding brake on.
    assert_eq!(s["drive_watchdog_trips"].as_u64(), Some(2), "{t}");
    for node in [1, 2] {
        let faulted =
            format!("stack-sim-cia402: node {node}: OPERATION ENABLED -> FAULT REACTION ACTIVE");
        assert_eq!(count(&t, &faulted), 1, "node {node} faulted once: {t}");
        assert!(
            t.lines()
                .any(|l| l.contains(&faulted) && l.contains("error code 0x8250")),
            "node {node}: the RPDO timeout's code: {t}"
        );
        // The restarted driver reset the fault and enabled the drive again.
        let reset = format!("stack-sim-cia402: node {node}: FAULT -> SWITCH ON DISABLED");
        assert_eq!(count(&t, &reset), 1, "node {node}: one fault reset: {t}");
        let enabled = format!("stack-sim-cia402: node {node}: SWITCHED ON -> OPERATION ENABLED");
        assert_eq!(count(&t, &enabled), 2, "node {node} enabled twice: {t}");
    }
    assert_eq!(s["restarts"]["plant"].as_u64(), Some(1), "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

#[test]
fn without_the_rpdo_timeout_a_killed_cia402_driver_leaves_the_torque_on() {
    let g = TestGraph::new("arm402kn");
    let cfg = arm402_config(
        &g,
        &[
            RESTART_LATER,
            (
                "\"--rpdo-timeout-ms\", \"200\"",
                "\"--rpdo-timeout-ms\", \"60000\"",
            ),
        ],
    );
    let (s, t) = kill_arm_driver(&g, &cfg);
    assert!(t.contains("signal 9"), "the driver was killed: {t}");
    assert_eq!(s["drive_watchdog_trips"].as_u64(), Some(0), "{t}");
    // The driver is away for its 2 s restart backoff: the last torque stays applied.
    let unfed = s["unfed_torque_max_ms"]
        .as_u64()
        .expect("unfed_torque_max_ms");
    eprintln!("figure: CiA 402, RPDO timeout 60 s: longest unfed torque {unfed} ms");
    assert!(
        unfed >= 1500,
        "negative control: the torque went off after {unfed} ms: {t}"
    );
}
