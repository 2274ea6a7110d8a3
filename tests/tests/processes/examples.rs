//! The examples of `examples/` are real processes of the graph: the default scenario runs with
//! the example plant driver in place of the simulator and the example BMI source in place of the
//! scripted classifier, by configuration alone.

use stack_tests::*;
use std::time::Duration;

#[test]
fn the_default_graph_runs_on_the_example_driver_and_bmi_source() {
    let g = TestGraph::new("examples");
    let dir = examples_dir();
    let (driver, source) = (dir.join("plant_driver"), dir.join("bmi_source"));
    assert!(driver.is_file() && source.is_file(), "{}", dir.display());
    let cfg = g.config("examples.toml", |s| {
        s.replace(
            "binary = \"stack-plant\"",
            &format!("binary = \"{}\"", driver.display()),
        )
        .replace(
            "binary = \"stack-classifier\"",
            &format!("binary = \"{}\"", source.display()),
        )
    });
    let (args, json) = g.launch_args(Some(&cfg), Some("8"));
    let out = run_stack(&args, Duration::from_secs(90));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    for p in ["plant", "dac", "mpc", "classifier"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
    }
    // The button fired once at x = 2.3 m and the MPC took it up; the chair drove on and left.
    assert_eq!(s["bmi"]["evasions"].as_u64(), Some(1), "{t}");
    assert_eq!(s["evasions"].as_u64(), Some(1), "{t}");
    assert!(s["final_state"]["x"].as_f64().unwrap() > 4.0, "{t}");
    assert!(s["max_y_m"].as_f64().unwrap() > 0.5, "{t}");
    let rate = s["actuator_rate_hz"].as_f64().unwrap();
    assert!(
        (600.0..=1100.0).contains(&rate),
        "actuator rate {rate}: {t}"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}
