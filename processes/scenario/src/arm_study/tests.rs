use super::*;
use stack_synth::predictive::Mpc;

/// LQG and MPC0 of the shipped config (the Youla variants need the LMI; the graph test runs them).
fn config_and_file() -> (ArmConfig, ControllerFile) {
    let cfg = design::shipped_config();
    let lin = design::linearized(&cfg).unwrap();
    let (lw, mw) = design::weights(&cfg);
    let list = [
        ("lqg", Lqg::design(&lin, &lw).unwrap().controller(&lin)),
        (
            "mpc0",
            Mpc::design(&lin, &mw).unwrap().controller(&lin, None),
        ),
    ];
    let named: Vec<(&str, &str, &Ss)> = list.iter().map(|(n, s)| (*n, "", s)).collect();
    let file = design::controller_file(&lin, &named, serde_json::Value::Null);
    (cfg, file)
}

/// The seed's specification (§5.3) on the nonlinear model: no overshoot, rise times near 0.7 s,
/// the 200 N m disturbance rejected; and the structured perturbations of Table 1 stay stable.
#[test]
fn shipped_tuning_meets_the_seed_specification_on_the_nonlinear_model() {
    let (cfg, file) = config_and_file();
    for name in ["lqg", "mpc0"] {
        let r = simulate(&cfg, &file, name, 1.0, 1.0, 5.0).unwrap();
        assert!(r.stable, "{name}");
        for a in 0..2 {
            assert!(
                r.overshoot[a] < 0.01,
                "{name} axis {a}: overshoot {}",
                r.overshoot[a]
            );
            assert!(
                (0.5..=0.9).contains(&r.rise_s[a]),
                "{name} axis {a}: rise {}",
                r.rise_s[a]
            );
        }
        for (kf, jf) in [(0.8, 1.0), (1.2, 1.0), (1.0, 0.8), (1.0, 1.2)] {
            assert!(
                simulate(&cfg, &file, name, kf, jf, 5.0).unwrap().stable,
                "{name} K x{kf} J_m x{jf}"
            );
        }
    }
    // Without feedback the disturbance is not rejected: the criterion can fail.
    let mut open = file.clone();
    for c in &mut open.controllers {
        c.c.iter_mut().flatten().for_each(|v| *v = 0.0);
        c.d.iter_mut().flatten().for_each(|v| *v = 0.0);
    }
    assert!(!simulate(&cfg, &open, "lqg", 1.0, 1.0, 5.0).unwrap().stable);
}

#[test]
fn unknown_controller_is_an_error_not_a_panic() {
    let (cfg, file) = config_and_file();
    let e = simulate(&cfg, &file, "rmpc9", 1.0, 1.0, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("rmpc9") && e.contains("lqg"), "{e}");
}
