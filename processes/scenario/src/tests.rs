use super::*;

#[test]
fn default_manoeuvre_follows_the_path_and_evades() {
    let cfg = stack_config::default_wheelchair();
    let r = run(&cfg, 20.0, true).unwrap();
    assert_eq!(r.evasions, 1);
    assert_eq!(r.solve_failures, 0);
    // Drove forward about cruise speed x time (minus the evasion detour and start-up).
    assert!(
        r.final_state.x > 14.0 && r.final_state.x < 21.0,
        "x = {}",
        r.final_state.x
    );
    // Evaded to the left (class 1) and came back to the path.
    assert!(r.max_y_m > 1.0, "max y {}", r.max_y_m);
    assert!(
        r.final_state.y.abs() < 0.1,
        "back on the path: y = {}",
        r.final_state.y
    );
    assert_eq!(r.collisions, 0, "min clearance {:?}", r.min_clearance_m);
    assert!(r.min_clearance_m.unwrap() > 0.2);
    assert!(r.max_abs_input_nm <= cfg.mpc.u_max_nm + 1e-9);
    assert_eq!(r.trace.len(), 200);
}

#[test]
fn runs_are_deterministic() {
    let cfg = stack_config::default_wheelchair();
    let a = run(&cfg, 5.0, true).unwrap();
    let b = run(&cfg, 5.0, true).unwrap();
    assert_eq!(a, b);
}

#[test]
fn without_a_command_the_guard_stops_the_chair_at_the_margin() {
    let mut cfg = stack_config::default_wheelchair();
    cfg.bmi.script.clear();
    let r = run(&cfg, 12.0, false).unwrap();
    assert_eq!(r.evasions, 0);
    assert_eq!((r.collisions, r.guard_stops), (0, 1), "{r:?}");
    let c = r.min_clearance_m.unwrap();
    let margin = cfg.guard.margin_m;
    assert!(
        c >= margin && c <= margin + 0.15,
        "stopped at {c} m, margin {margin}"
    );
    assert!(
        r.final_state.v.abs() < 0.02,
        "standing: {:?}",
        r.final_state
    );
    assert!(
        r.guard_first_s.is_some_and(|t| t > 2.5),
        "after the obstacle appeared"
    );
}

/// Negative control: the obstacle sits on the path; with no evasion and the guard off, the chair
/// drives into it (so the world check, and the guard's test above, can fail).
#[test]
fn without_a_command_and_without_the_guard_the_chair_drives_into_the_obstacle() {
    let mut cfg = stack_config::default_wheelchair();
    cfg.bmi.script.clear();
    cfg.guard.enabled = false;
    let r = run(&cfg, 12.0, false).unwrap();
    assert_eq!((r.evasions, r.guard_stops), (0, 0));
    assert!(r.collisions >= 1);
}

/// The guard never blocks the default evasion, which clears the obstacle by more than the
/// margin: the same path with and without it.
#[test]
fn the_guard_does_not_touch_the_default_evasion() {
    let cfg = stack_config::default_wheelchair();
    let with = run(&cfg, 14.0, false).unwrap();
    let mut off = cfg.clone();
    off.guard.enabled = false;
    let without = run(&off, 14.0, false).unwrap();
    assert_eq!(with.guard_stops, 0);
    assert_eq!(with.dac_mode_ticks[3], 0, "no guard tick");
    assert_eq!(with.final_state, without.final_state);
    assert_eq!(with.min_clearance_m, without.min_clearance_m);
}

#[test]
fn right_evasion_goes_right() {
    let mut cfg = stack_config::default_wheelchair();
    cfg.bmi.script[0].class = -1;
    let r = run(&cfg, 12.0, false).unwrap();
    assert!(r.min_y_m < -1.0 && r.collisions == 0, "{r:?}");
}

/// A decision that comes while an early evasion is in progress renews it (the EEG graph's
/// "confirmed evasion not taken up"): the chair stays out and passes the obstacle; had the second
/// command been dropped, the first evasion would bring the chair back to the path at the
/// obstacle and the guard would stop it.
#[test]
fn a_second_decision_during_an_early_evasion_keeps_the_chair_out() {
    let mut cfg = stack_config::default_wheelchair();
    let early = cfg.bmi.script[0];
    cfg.bmi.script = vec![
        stack_config::ScriptedCommand { at_s: 1.0, ..early },
        stack_config::ScriptedCommand { at_s: 4.5, ..early },
    ];
    let r = run(&cfg, 14.0, false).unwrap();
    assert_eq!(r.evasions, 2, "started, then renewed: {r:?}");
    assert_eq!((r.collisions, r.guard_stops), (0, 0), "{r:?}");
    assert!(
        r.final_state.x > 9.0,
        "passed the obstacle: {:?}",
        r.final_state
    );
    // Negative control: only the early decision; its evasion ends before the obstacle.
    cfg.bmi.script.truncate(1);
    let r = run(&cfg, 14.0, false).unwrap();
    assert!(r.guard_stops >= 1 || r.collisions >= 1, "{r:?}");
}

/// Profiling only reads the clock: the report is the unprofiled one, and the phases add up to
/// a non-zero loop time with a solve in it.
#[test]
fn profiling_does_not_change_the_run() {
    let cfg = stack_config::default_wheelchair();
    let plain = run(&cfg, 3.0, true).unwrap();
    let mut ph = Phases::default();
    let feed = BmiFeed::from_config(&cfg).unwrap();
    let profiled = run_profiled(&cfg, feed, 3.0, true, Some(&mut ph)).unwrap();
    assert_eq!(plain, profiled);
    assert!(ph.solve > 0.0 && ph.dac > 0.0 && ph.plant > 0.0, "{ph:?}");
    assert!(ph.total() > ph.solve);
}

#[test]
fn the_public_wiring_is_the_runners_nodes_and_the_eeg_source() {
    let w = crate::wheelchair_wiring();
    let names: Vec<&str> = w.iter().map(|n| n.name).collect();
    assert_eq!(names, ["eeg_source", "classifier", "mpc", "dac", "plant"]);
    assert!(w[0].writes.contains(&stack_ipc::names::topic::BMI_EEG));
    assert!(w[1].reads.contains(&stack_ipc::names::topic::BMI_EEG));
    // The EEG source feeds the classifier, so the whole list orders too.
    assert!(stack_ipc::node::schedule(&w).is_ok());
}
