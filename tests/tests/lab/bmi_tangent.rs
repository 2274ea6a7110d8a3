//! `stack bmi train --features tangent` (and `riemann`) from outside: the model file says its
//! family and version, `stack bmi eval` and `stack bmi replay` run it (the online path), and a
//! bad family is a one-line error naming the flag.

use stack_tests::*;
use std::time::Duration;

#[test]
fn tangent_features_train_eval_and_replay() {
    covariance_features_train_eval_and_replay("tangent");
}

#[test]
fn riemann_features_train_eval_and_replay() {
    covariance_features_train_eval_and_replay("riemann");
}

fn covariance_features_train_eval_and_replay(family: &str) {
    let g = TestGraph::new(&format!("bmi{family}"));
    let (train, test) = (
        g.synthetic_edf("train.edf", 12, 3),
        g.synthetic_edf("test.edf", 6, 4),
    );
    let model = g.root.join(format!("{family}.json"));
    let s = |v: &[&str]| -> Vec<String> { v.iter().map(|x| x.to_string()).collect() };
    let (train_s, test_s, model_s) = (
        train.display().to_string(),
        test.display().to_string(),
        model.display().to_string(),
    );
    let train = |extra: &[&str], timeout_s: u64| {
        let head = ["bmi", "train", "--edf", &train_s, "--out", &model_s];
        run_stack(
            &s(&[&head[..], extra].concat()),
            Duration::from_secs(timeout_s),
        )
    };
    let out = train(&["--step-ms", "400", "--features", family], 300);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains(&format!("all 91 {family} features")), "{t}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(m["version"], 2, "{}", m["version"]);
    assert_eq!(m["spec"]["family"], family);
    assert_eq!(m["selected"].as_array().unwrap().len(), 91);
    let j = bmi_eval_json(&model, &test_s);
    // Above chance (the synthetic ERD is a power change the covariance sees; 12 training
    // trials, windows every 400 ms: 0.63 against a chance of 0.51 here).
    assert!(
        j["accuracy"].as_f64().unwrap() > j["chance"].as_f64().unwrap() + 0.05,
        "{j}"
    );
    let decisions = g.root.join("decisions.jsonl");
    let lines = bmi_replay_decisions(&model, &test_s, &decisions);
    assert!(lines.len() > 100, "{}", lines.len());
    // Imagery in the synthetic recording is strong: the tangent model's raw votes are not all
    // one class.
    let classes: std::collections::BTreeSet<i64> = lines
        .iter()
        .filter_map(|l| l["raw_class"].as_i64())
        .collect();
    assert!(classes.len() >= 2, "{classes:?}");
    let out = train(&["--features", "csp"], 60);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        e.lines()
            .last()
            .is_some_and(|l| l.starts_with("stack: error: ") && l.contains("--features")),
        "{e}"
    );
}
