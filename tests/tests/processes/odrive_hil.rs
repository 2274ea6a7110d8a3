//! The HIL graph (`config/wheelchair-hil.toml`): the ODrive driver over a pseudo-terminal to the
//! simulated ODrive, in place of the plant simulator, through `stack launch`.
//!
//! - the default manoeuvre: the evasion, no collision, the summary names the driver and its link;
//! - a driver killed with SIGKILL leaves the drive at zero torque within the drive's watchdog
//!   (negative control: with the drive's watchdog broken the torque stays on);
//! - a port disconnect mid-run: the drive's watchdog stops the chair, the driver reconnects and
//!   the manoeuvre continues (negative control: without the watchdog the chair does not stop);
//! - protocol faults (garbled, cut and delayed replies) are counted and survived; an axis error
//!   and a frozen encoder latch a drive fault that stops the chair.

use stack_tests::*;
use std::time::{Duration, Instant};

/// The HIL config with this test's port, after `edits` (each `from` must be in the file).
fn hil_config(g: &TestGraph, edits: &[(&str, &str)]) -> std::path::PathBuf {
    let port = g.root.join("odrive.pty");
    let mut text = shipped_config("wheelchair-hil.toml").replacen(
        "port = \"/tmp/stack-odrive-hil.pty\"",
        &format!("port = {:?}", port.display().to_string()),
        1,
    );
    for (from, to) in edits {
        assert!(text.contains(from), "{from:?} not in the HIL config");
        text = text.replacen(from, to, 1);
    }
    let p = g.root.join("hil.toml");
    std::fs::write(&p, text).expect("write config");
    p
}

fn launch(
    g: &TestGraph,
    cfg: &std::path::Path,
    duration: &str,
) -> (Option<i32>, serde_json::Value, String) {
    let (args, json) = g.launch_args(Some(cfg), Some(duration));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    (out.status.code(), summary(&json), t)
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

#[test]
fn the_hil_graph_runs_the_default_manoeuvre_over_the_pty() {
    let g = TestGraph::new("hil");
    let cfg = hil_config(&g, &[]);
    let (code, s, t) = launch(&g, &cfg, "11");
    assert_eq!(code, Some(0), "{t}");
    assert_eq!(u(&s["collisions"]), 0, "{t}");
    let ev = s["evasion_starts"].as_array().cloned().unwrap_or_default();
    assert!(ev.iter().any(|e| e["side"] == 1), "a left evasion: {t}");
    // The obstacle (x 7, radius 0.4) with the chair's radius 0.35: passing needs y > 0.75.
    assert!(f(&s["max_y_m"]) > 0.75, "evaded to the left: {t}");
    let fin = &s["final_state"];
    assert!(f(&fin["x"]) > 7.0, "went past the obstacle: {t}");
    let d = &s["drivers"]["driver"];
    eprintln!(
        "figure: clean HIL run: max y {} m, driver {d}",
        s["max_y_m"]
    );
    assert!(
        (f(&d["rate_hz"]) - 100.0).abs() < 1e-9 && u(&d["baud"]) == 115200,
        "{d}"
    );
    // 100 Hz for ~11 s: most cycles delivered a state (a loaded machine loses a few).
    assert!(u(&d["states"]) > 700, "{d}");
    assert!(
        u(&d["tx_bytes"]) > 30_000 && u(&d["rx_bytes"]) > 30_000,
        "{d}"
    );
    assert_eq!(u(&d["reconnects"]), 0, "{d}");
    assert_eq!(u(&d["faults"]), 0, "{d}");
    assert!(
        t.contains("driver driver") && t.contains("115200 baud"),
        "the summary names it: {t}"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
    assert!(
        !g.root.join("odrive.pty").exists(),
        "the sim removed its port link"
    );
}

/// SIGKILLs the driver at `at_s` (it restarts 2 s later) and returns the summary.
fn kill_driver(g: &TestGraph, watchdog_works: bool) -> (serde_json::Value, String) {
    let cfg = hil_config(
        g,
        &[
            (
                "watchdog_works = true",
                &format!("watchdog_works = {watchdog_works}"),
            ),
            (
                "binary = \"stack-odrive-driver\"\nrestart = \"on-failure\"\nmax_restarts = 3\nbackoff_ms = 200.0",
                "binary = \"stack-odrive-driver\"\nrestart = \"on-failure\"\nmax_restarts = 3\nbackoff_ms = 2000.0",
            ),
        ],
    );
    let (args, json) = g.launch_args(Some(&cfg), Some("7"));
    let started = Instant::now();
    let run = Running::start(&args);
    assert!(
        wait_for(Duration::from_secs(30), || g
            .pids_of("stack-odrive-driver")
            .len()
            == 1),
        "the driver did not start"
    );
    // Kill during the evasion (after 3.2 s) once the driver reports the chair at speed.
    {
        let node = stack_ipc::GraphNode::new(&g.id(), &format!("{}_obs", g.instance))
            .expect("observer node");
        let states = node
            .subscriber::<stack_ipc::PlantState>()
            .expect("plant/state");
        let moving = wait_for(Duration::from_secs(30), || {
            let v = states.latest().ok().flatten().map_or(0.0, |x| x.x[0]);
            started.elapsed() > Duration::from_secs_f64(3.2) && v > 0.5
        });
        assert!(moving, "the chair never drove");
    }
    for p in g.pids_of("stack-odrive-driver") {
        // SAFETY: signalling this test's driver.
        unsafe { libc::kill(p, libc::SIGKILL) };
    }
    let out = run.wait(Duration::from_secs(120));
    (summary(&json), text(&out))
}

/// Whether the simulated drive's watchdog expired in the run (its log line). A kill that lands
/// while the driver's own command watchdog has the axes idle (a DAC stalled past 50 ms on a
/// loaded machine) leaves no torque for the drive's watchdog to stop: such a run is inconclusive.
fn watchdog_tripped(t: &str) -> bool {
    t.contains("watchdog expired at t =")
}

#[test]
fn a_killed_driver_leaves_the_drive_at_zero_torque_within_its_watchdog() {
    // An attempt whose kill found the axes already idle proves nothing either way; up to three.
    for attempt in 1..=3 {
        let g = TestGraph::new("hilkill");
        let (s, t) = kill_driver(&g, true);
        assert!(t.contains("signal 9"), "the driver was killed: {t}");
        // drive_watchdog_ms = 100; the simulated drive checks every 1 ms tick, which a loaded
        // machine delays by tens of ms at worst. This holds in every attempt.
        let unfed = u(&s["unfed_torque_max_ms"]);
        eprintln!(
            "figure: watchdog on (attempt {attempt}): longest unfed torque {unfed} ms, trips {}",
            s["drive_watchdog_trips"]
        );
        assert!(
            unfed <= 100 + 60,
            "torque stayed on {unfed} ms without the host: {t}"
        );
        if !watchdog_tripped(&t) {
            eprintln!("attempt {attempt}: the kill found the axes idle; again");
            continue;
        }
        assert!(u(&s["drive_watchdog_trips"]) >= 1, "{t}");
        assert!(
            u(&s["drivers"]["driver"]["drive_watchdog_recoveries"]) >= 1,
            "the restarted driver cleared the expired watchdog and re-armed: {t}"
        );
        return;
    }
    panic!("in three attempts the kill never found the torque on");
}

#[test]
fn without_the_drives_watchdog_a_killed_driver_leaves_the_torque_on() {
    // As above, a kill that finds the axes idle is inconclusive; up to three attempts.
    for attempt in 1..=3 {
        let g = TestGraph::new("hilkillnc");
        let (s, t) = kill_driver(&g, false);
        assert!(t.contains("signal 9"), "the driver was killed: {t}");
        assert_eq!(u(&s["drive_watchdog_trips"]), 0, "{t}");
        // The driver is away for its 2 s restart backoff: the last torque stays applied.
        let unfed = u(&s["unfed_torque_max_ms"]);
        eprintln!("figure: watchdog broken (attempt {attempt}): longest unfed torque {unfed} ms");
        if unfed >= 1500 {
            return;
        }
    }
    panic!("negative control: in three attempts the torque never stayed on after the kill");
}

/// The speed at which the simulated drive's port came back, from its log line.
fn speed_at_reconnect(t: &str) -> Option<f64> {
    let line = t.lines().find(|l| l.contains("port back at t ="))?;
    let v = line.split("chair at v ").nth(1)?.split(' ').next()?;
    v.parse().ok()
}

fn disconnect(
    g: &TestGraph,
    watchdog_works: bool,
    duration: &str,
) -> (Option<i32>, serde_json::Value, String) {
    let cfg = hil_config(
        g,
        &[
            (
                "watchdog_works = true",
                &format!("watchdog_works = {watchdog_works}"),
            ),
            (
                "reply_delay_ms = 0.0",
                "reply_delay_ms = 0.0\ndisconnect_at_s = 4.0\ndisconnect_for_s = 1.0",
            ),
        ],
    );
    launch(g, &cfg, duration)
}

#[test]
fn a_port_disconnect_ends_in_a_safe_stop_and_the_run_recovers() {
    let g = TestGraph::new("hildisc");
    let (code, s, t) = disconnect(&g, true, "13");
    assert_eq!(code, Some(0), "{t}");
    let v = speed_at_reconnect(&t).expect("the port came back");
    eprintln!(
        "figure: disconnect, watchdog on: v at reconnect {v} m/s; driver {}",
        s["drivers"]["driver"]
    );
    assert!(
        v.abs() < 0.05,
        "the drive's watchdog stopped the chair during the outage: v {v}: {t}"
    );
    assert!(u(&s["watchdog_brakes"]) >= 1, "{t}");
    let d = &s["drivers"]["driver"];
    assert!(u(&d["reconnects"]) >= 1, "{d}");
    assert!(
        u(&d["drive_watchdog_recoveries"]) >= 1,
        "the expired watchdog was cleared: {d}"
    );
    assert!(
        u(&s["dac_mode_ticks"]["safe_stop"]) > 100,
        "the DAC saw the state go stale: {t}"
    );
    // Recovery: the manoeuvre went on after the outage.
    assert_eq!(u(&s["collisions"]), 0, "{t}");
    assert!(
        f(&s["final_state"]["x"]) > 7.0 && f(&s["final_state"]["v"]) > 0.5,
        "driving again: {t}"
    );
}

#[test]
fn without_the_drives_watchdog_a_disconnect_does_not_stop_the_chair() {
    let g = TestGraph::new("hildiscnc");
    let (_code, _s, t) = disconnect(&g, false, "6");
    let v = speed_at_reconnect(&t).expect("the port came back");
    eprintln!("figure: disconnect, watchdog broken: v at reconnect {v} m/s");
    assert!(
        v > 0.3,
        "negative control: the chair kept going on its last torque: v {v}: {t}"
    );
}

#[test]
fn garbled_cut_and_delayed_replies_are_counted_and_survived() {
    let g = TestGraph::new("hilgarb");
    let cfg = hil_config(
        &g,
        &[
            ("garble_every = 0", "garble_every = 40"),
            ("partial_every = 0", "partial_every = 55"),
        ],
    );
    let (code, s, t) = launch(&g, &cfg, "8");
    let d = &s["drivers"]["driver"];
    eprintln!("figure: protocol faults: driver {d}");
    assert!(u(&d["line_errors"]) >= 10, "{d}");
    assert_eq!(u(&d["faults"]), 0, "{d}");
    assert_eq!(u(&d["reconnects"]), 0, "{d}");
    assert!(
        u(&d["states"]) > 400,
        "most cycles still delivered a state: {d}"
    );
    assert_eq!(u(&s["collisions"]), 0, "{t}");
    assert!(f(&s["max_y_m"]) > 0.3, "the evasion began: {t}");
    assert_eq!(code, Some(0), "{t}");
}

#[test]
fn an_axis_error_and_a_frozen_encoder_latch_a_drive_fault() {
    for (edit, code_hex) in [
        (
            "reply_delay_ms = 0.0\nerror_at_s = 3.5\nerror_flags = 0x40000",
            "0x40000",
        ),
        (
            "reply_delay_ms = 0.0\nfreeze_encoder_at_s = 3.5",
            "0x100000000",
        ),
    ] {
        let g = TestGraph::new("hilfault");
        let cfg = hil_config(&g, &[("reply_delay_ms = 0.0", edit)]);
        let (code, s, t) = launch(&g, &cfg, "6");
        let d = &s["drivers"]["driver"];
        assert_eq!(u(&d["faults"]), 1, "{edit}: {t}");
        assert_eq!(format!("0x{:x}", u(&d["fault_code"])), code_hex, "{t}");
        assert_eq!(code, Some(3), "a latched fault ends the run degraded: {t}");
        assert!(t.contains("latched a drive fault"), "{t}");
        // The axes went idle: the chair's fail-safe brakes engaged on the moving chair.
        assert!(u(&s["watchdog_brakes"]) >= 1, "{edit}: braked: {t}");
        assert_eq!(u(&s["collisions"]), 0, "{t}");
    }
}

/// Started by hand on a graph without `[odrive]`, or with a port path that is not the simulated
/// drive's to replace, each binary ends with one line naming the key (exit 2), not a panic.
#[test]
fn the_driver_and_the_sim_refuse_what_they_cannot_serve() {
    let g = TestGraph::new("hilbad");
    let run = |bin: &str, cfg: &std::path::Path, name: &str| {
        let mut args = vec![
            "--config".to_string(),
            cfg.display().to_string(),
            "--name".into(),
            name.into(),
        ];
        args.extend(g.ipc_args());
        let out = std::process::Command::new(bin_dir().join(bin))
            .args(&args)
            .output()
            .expect("run");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let plain = workspace().join("config/wheelchair.toml");
    for bin in ["stack-odrive-driver", "stack-odrive-sim"] {
        let (code, err) = run(bin, &plain, "plant");
        assert_eq!(code, Some(2), "{bin}: {err}");
        assert!(
            err.trim().lines().count() == 1 && err.contains("odrive.port"),
            "{bin}: {err}"
        );
    }
    // A regular file at odrive.port is not replaced by the simulated drive.
    let cfg = hil_config(&g, &[]);
    let port = g.root.join("odrive.pty");
    std::fs::write(&port, "not a link").expect("write");
    let (code, err) = run("stack-odrive-sim", &cfg, "odrive_sim");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("not a symlink") && err.contains("odrive.port"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&port).ok().as_deref(),
        Some("not a link")
    );
}
