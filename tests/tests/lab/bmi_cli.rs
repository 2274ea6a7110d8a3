//! `stack bmi train` and `stack bmi eval` from outside, on a small synthetic EDF+ recording.

use stack_tests::*;
use std::time::Duration;

#[test]
fn train_then_eval_as_json() {
    let g = TestGraph::new("bmi");
    let (train, test) = (
        g.synthetic_edf("train.edf", 16, 3),
        g.synthetic_edf("test.edf", 6, 4),
    );
    let (out, model) = g.train_model(&train);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "windows per class",
        "nested CV accuracy",
        "selected electrodes",
        "ThreeClass",
        "LeftRight",
        "RestTask",
        "chance",
    ] {
        assert!(stdout.contains(needle), "report has {needle}: {t}");
    }
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("stack bmi:"),
        "progress on stderr: {t}"
    );
    let j = bmi_eval_json(&model, &test.display().to_string());
    for key in ["accuracy", "balanced_accuracy", "confusion", "n_windows"] {
        assert!(!j[key].is_null(), "{key}: {j}");
    }
    for task in ["three_class", "left_right", "rest_task"] {
        assert!(j["tasks"][task]["accuracy"].is_f64(), "{task}: {j}");
    }
    assert!(
        j["accuracy"].as_f64().unwrap() > j["chance"].as_f64().unwrap() + 0.15,
        "{j}"
    );
}

#[test]
fn bad_bmi_inputs_are_one_line_errors() {
    let g = TestGraph::new("bmibad");
    let junk = g.root.join("junk.edf");
    std::fs::write(&junk, b"0       not an edf").unwrap();
    let edf = g.synthetic_edf("small.edf", 4, 3);
    let edf = edf.to_str().unwrap();
    // `bmi train --edf EDF ... --out /tmp/x.json`.
    let train = |edf: &str, extra: &[&'static str]| {
        let mut a = vec![
            "bmi".to_string(),
            "train".into(),
            "--edf".into(),
            edf.to_string(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a.extend(["--out".to_string(), "/tmp/x.json".into()]);
        a
    };
    let junk = junk.to_str().unwrap();
    for args in [
        train("/nonexistent.edf", &[]),
        train(junk, &[]),
        // The tangent family's band is fixed: a Welch band edge with it is refused, not ignored.
        train(edf, &["--features", "tangent", "--band-lo-hz", "6"]),
        ["bmi", "eval", "--model", "/nonexistent.json", "--edf", junk]
            .map(String::from)
            .to_vec(),
    ] {
        let out = run_stack(&args, Duration::from_secs(60));
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        // Progress lines may precede it; the error itself is one line naming the file.
        assert!(
            !e.contains("panicked") && e.lines().filter(|l| l.contains("error")).count() == 1,
            "{args:?}: {e}"
        );
        assert!(
            e.lines()
                .last()
                .is_some_and(|l| l.starts_with("stack: error: ") && l.contains(".edf")
                    || l.contains(".json")
                    || l.contains("--band-lo-hz")),
            "{args:?}: {e}"
        );
    }
}

/// EDF+ header fields that would panic ("capacity overflow") or be
/// accepted (a 1.6e302 Hz recording, a physical range of 1e308, 160.5 samples per record) are
/// one-line errors naming the file and the field.
#[test]
fn out_of_range_edf_headers_are_one_line_errors() {
    let g = TestGraph::new("edfbad");
    let good = std::fs::read(g.synthetic_edf("good.edf", 6, 1)).unwrap();
    let ns: usize = String::from_utf8_lossy(&good[252..256])
        .trim()
        .parse()
        .unwrap();
    let field = |offset: usize, text: &str, width: usize| {
        let mut b = good.clone();
        let padded = format!("{text:<width$}");
        b[offset..offset + width].copy_from_slice(padded.as_bytes());
        b
    };
    let samples_per_record = 256 + ns * (16 + 80 + 8 + 8 + 8 + 8 + 8 + 80);
    let physical_max = 256 + ns * (16 + 80 + 8 + 8);
    for (name, bytes, what) in [
        ("spr.edf", field(samples_per_record, "1e20", 8), "samples"),
        ("half.edf", field(samples_per_record, "160.5", 8), "samples"),
        ("fast.edf", field(244, "1e-300", 8), "sampling rate"),
        ("huge.edf", field(physical_max, "1e308", 8), "physical"),
    ] {
        let p = g.root.join(name);
        std::fs::write(&p, bytes).unwrap();
        let args: Vec<String> = ["bmi", "train", "--edf", p.to_str().unwrap(), "--out"]
            .iter()
            .map(|s| s.to_string())
            .chain([g.root.join("m.json").display().to_string()])
            .collect();
        let out = run_stack(&args, Duration::from_secs(60));
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        let last = e.lines().last().unwrap_or("");
        assert!(
            !e.contains("panicked") && last.contains(name) && last.to_lowercase().contains(what),
            "{name}: {e}"
        );
    }
    // The untouched file is accepted (so the errors above come from the fields).
    let p = g.root.join("good.edf");
    let model = g.root.join("good.json");
    let args: Vec<String> = ["bmi", "train", "--edf", p.to_str().unwrap(), "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([
            model.display().to_string(),
            "--step-ms".into(),
            "400".into(),
        ])
        .collect();
    let out = run_stack(&args, Duration::from_secs(300));
    assert!(out.status.success(), "{}", text(&out));
}

/// `stack bmi eval --held-out`: every run held out once per method, as JSON, with `--per-task`
/// also the tasks trained alone (which needs `--held-out`); a single run or an unknown method is
/// a one-line error. `stack bmi replay --decisions` writes one JSON line per
/// decision, windows in stream order.
#[test]
fn held_out_eval_and_replay_decisions() {
    let g = TestGraph::new("bmiheld");
    let (a, b) = (
        g.synthetic_edf("a.edf", 8, 5),
        g.synthetic_edf("b.edf", 8, 6),
    );
    let args = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["bmi", "eval", "--held-out", "--step-ms", "400", "--edf"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let (sa, sb) = (a.display().to_string(), b.display().to_string());
    let out = run_stack(
        &args(&[&sa, &sb, "--method", "plain,plain-adaptive", "--json"]),
        Duration::from_secs(300),
    );
    let j: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)));
    let splits = j["splits"].as_array().unwrap();
    assert_eq!(splits.len(), 4, "{j}");
    for s in splits {
        assert_ne!(s["train"][0], s["test"], "{s}");
        assert_eq!(s["reports"].as_array().unwrap().len(), 3, "{s}");
        assert!(s.get("per_task").is_none(), "{s}");
    }
    // --per-task adds left/right and rest/task trained alone; the 3-class reports stay the same.
    let out = run_stack(
        &args(&[
            &sa,
            &sb,
            "--method",
            "plain,plain-adaptive",
            "--per-task",
            "--json",
        ]),
        Duration::from_secs(300),
    );
    let k: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)));
    let with = k["splits"].as_array().unwrap();
    assert_eq!(with.len(), 4, "{k}");
    for (s, w) in splits.iter().zip(with) {
        assert_eq!(s["reports"], w["reports"], "{w}");
        let tasks: Vec<&str> = w["per_task"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["task"].as_str().unwrap())
            .collect();
        assert_eq!(tasks, ["left_right", "rest_task"], "{w}");
    }
    let model_args: Vec<String> = [
        "bmi",
        "eval",
        "--model",
        "m.json",
        "--edf",
        &sa,
        "--per-task",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let out = run_stack(&model_args, Duration::from_secs(60));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--per-task: expected with --held-out"),
        "{}",
        text(&out)
    );
    for (extra, needle) in [
        (vec![sa.as_str()], "at least two runs"),
        (
            vec![sa.as_str(), sb.as_str(), "--method", "nope"],
            "--method",
        ),
    ] {
        let out = run_stack(&args(&extra), Duration::from_secs(60));
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {}", text(&out));
        assert!(
            e.lines()
                .last()
                .is_some_and(|l| l.starts_with("stack: error: ") && l.contains(needle)),
            "{extra:?}: {e}"
        );
    }
    let (_, model) = g.train_model(&a);
    let decisions = g.root.join("decisions.jsonl");
    let lines = bmi_replay_decisions(&model, &sb, &decisions);
    assert!(lines.len() > 100, "{}", lines.len());
    let ends: Vec<u64> = lines
        .iter()
        .map(|l| l["window_end"].as_u64().unwrap())
        .collect();
    assert!(ends.windows(2).all(|w| w[1] > w[0]), "stream order");
    assert!(lines.iter().any(|l| !l["no_signal"].as_bool().unwrap()));
}
