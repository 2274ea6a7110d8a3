//! The flexible-arm graph over CANopen CiA 402 (`config/flexible_arm-cia402.toml`) through
//! `stack synth` and `stack launch`, with no code change: the driver `stack-arm-drive` in the
//! plant's place masters the two drives that `stack-sim-cia402` simulates, over the datagram
//! bus between the two processes; the synthesised controller must bring the arm to the
//! set-point through the disturbance as it does with the plant simulator (arm_graph.rs).
//! n_Q = 2 keeps the debug-build synthesis short.

use stack_tests::*;
use std::time::Duration;

#[test]
fn the_arm_runs_over_cia402_between_a_driver_and_simulated_drives() {
    let g = TestGraph::new("arm402");
    let src = workspace().join("config/flexible_arm-cia402.toml");
    let base = std::fs::read_to_string(&src).expect("config/flexible_arm-cia402.toml");
    let file = g.root.join("controllers.json");
    let edited = base
        .replace(
            "controller_file = \"target/flexible_arm.controllers.json\"",
            &format!("controller_file = \"{}\"", file.display()),
        )
        .replace("nq = 10", "nq = 2");
    assert!(edited.contains("nq = 2") && edited.contains(&file.display().to_string()));
    assert!(edited.contains("binary = \"stack-arm-drive\"") && edited.contains("stack-sim-cia402"));
    let cfg = g.root.join("arm402.toml");
    std::fs::write(&cfg, edited).expect("write config");
    let out = run_stack(
        &["synth".into(), cfg.display().to_string()],
        Duration::from_secs(900),
    );
    assert!(out.status.success(), "{}", text(&out));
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
