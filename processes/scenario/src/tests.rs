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
fn without_a_command_the_chair_drives_into_the_obstacle() {
    // The obstacle sits on the path: no evasion -> a collision. Shows the world check can fail.
    let mut cfg = stack_config::default_wheelchair();
    cfg.bmi.script.clear();
    let r = run(&cfg, 12.0, false).unwrap();
    assert_eq!(r.evasions, 0);
    assert!(r.collisions >= 1);
}

#[test]
fn right_evasion_goes_right() {
    let mut cfg = stack_config::default_wheelchair();
    cfg.bmi.script[0].class = -1;
    let r = run(&cfg, 12.0, false).unwrap();
    assert!(r.min_y_m < -1.0 && r.collisions == 0, "{r:?}");
}
