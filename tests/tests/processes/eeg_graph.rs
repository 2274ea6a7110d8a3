//! The EEG classifier in the graph: an EEG source process streams synthetic EEG, the classifier
//! process decides every 100 ms with a model trained by `stack bmi train`; a source that stops
//! publishing makes the classifier say "no signal", never an evasion.

use stack_tests::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A model trained on a synthetic recording of `train` = (trials, seed) and a synthetic recording
/// of `replay` = (trials, seed) to replay.
fn trained(g: &TestGraph, train: (usize, u64), replay: (usize, u64)) -> (PathBuf, PathBuf) {
    let (train, replay) = (
        g.synthetic_edf("train.edf", train.0, train.1),
        g.synthetic_edf("replay.edf", replay.0, replay.1),
    );
    let (out, model) = g.train_model(&train);
    assert!(out.status.success(), "{}", text(&out));
    (model, replay)
}

/// The shipped EEG config with `model` and its recording line replaced by `recording`.
fn eeg_config(model: &Path, recording: &str) -> String {
    shipped_config("wheelchair-eeg.toml")
        .replace(
            "model = \"target/models/s001r04.json\"",
            &format!("model = \"{}\"", model.display()),
        )
        .replace("recording = \"data/eegmmidb/S001/S001R08.edf\"", recording)
}

#[test]
fn eeg_pipeline_runs_in_the_graph_and_goes_silent_when_the_stream_stops() {
    let g = TestGraph::new("eeg");
    let (model, replay) = trained(&g, (16, 51), (12, 52));
    let cfg = g.root.join("eeg.toml");
    let eeg_cfg = eeg_config(
        &model,
        &format!(
            "recording = \"{}\"\nsource_stops_after_s = 7.0",
            replay.display()
        ),
    )
    .replace("replay = \"cued\"", "replay = \"loop\"");
    std::fs::write(&cfg, eeg_cfg).unwrap();
    let (args, json) = g.launch_args(Some(&cfg), Some("11"));
    let out = run_stack(&args, Duration::from_secs(90));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&json);
    for p in ["eeg_source", "classifier", "mpc", "dac", "plant"] {
        assert_eq!(s["restarts"][p].as_u64(), Some(0), "{p}: {t}");
    }
    let bmi = &s["bmi"];
    let (commands, no_signal) = (
        bmi["commands"].as_u64().unwrap(),
        bmi["no_signal"].as_u64().unwrap(),
    );
    assert!(
        (80..=120).contains(&commands),
        "a decision every 100 ms: {commands}: {t}"
    );
    // No signal while the first 2 s window fills, and again from 0.3 s after the source stops at
    // 7 s to the end at 11 s: at least 20 + 30 decisions, at most all but the streaming ones.
    assert!(
        no_signal >= 45 && no_signal <= commands - 30,
        "no-signal decisions {no_signal} of {commands}: {t}"
    );
    assert_eq!(s["rejected_samples"]["classifier"].as_u64(), Some(0), "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// The cued EEG replay in the closed loop: the same trials (the imagery segment and rest
/// background of trial k, the intended side alternating) through the graph
/// (`config/wheelchair-eeg.toml`) and through the runner (`stack bmi closed-loop`) evade to the
/// same side, within 0.6 s of each other, without a collision.
#[test]
fn cued_closed_loop_agrees_between_graph_and_runner() {
    let g = TestGraph::new("eegcl");
    let (model, replay) = trained(&g, (16, 71), (10, 72));
    let args: Vec<String> = [
        "bmi",
        "closed-loop",
        "--model",
        &model.display().to_string(),
        "--edf",
        &replay.display().to_string(),
        "--trials",
        "2",
        "--duration",
        "12",
        "--json",
    ]
    .map(String::from)
    .to_vec();
    let out = run_stack(&args, Duration::from_secs(300));
    let runner: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)));
    for k in 0..2u32 {
        let trial = &runner["report"]["per_trial"][k as usize];
        let side = if k == 0 { "left" } else { "right" };
        let cfg = g.root.join(format!("eeg{k}.toml"));
        let text_cfg = eeg_config(&model, &format!("recording = \"{}\"", replay.display()))
            .replace("intent = \"left\"", &format!("intent = \"{side}\""))
            .replace("trial = 0", &format!("trial = {k}"));
        std::fs::write(&cfg, text_cfg).unwrap();
        let (args, json) = g.launch_args(Some(&cfg), Some("12"));
        let out = run_stack(&args, Duration::from_secs(120));
        let t = text(&out);
        let s = summary(&json);
        assert_eq!(s["collisions"].as_u64(), Some(0), "trial {k}: {t}");
        assert_eq!(trial["collisions"].as_u64(), Some(0), "trial {k}: {runner}");
        let graph_first = s["evasion_starts"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["t_s"].as_f64().unwrap() >= 2.5)
            .cloned();
        let runner_first = trial["first_evasion"].clone();
        match (graph_first, runner_first.is_null()) {
            (Some(g1), false) => {
                assert_eq!(g1["side"], runner_first["side"], "trial {k}: {t}\n{runner}");
                let dt = g1["t_s"].as_f64().unwrap() - runner_first["t_s"].as_f64().unwrap();
                assert!(
                    dt.abs() <= 0.6,
                    "trial {k}: graph {g1} vs runner {runner_first}"
                );
            }
            (None, true) => {}
            (g1, _) => panic!("trial {k}: graph {g1:?} vs runner {runner_first}"),
        }
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// An EEG source that goes silent before any decision: the classifier says "no signal", the mpc
/// plans a stop, and the chair stands well before the obstacle.
#[test]
fn a_silent_eeg_source_stops_the_chair_before_the_obstacle() {
    let g = TestGraph::new("eegsil");
    let (model, replay) = trained(&g, (16, 81), (10, 82));
    let cfg = g.root.join("silent.toml");
    let text_cfg = eeg_config(
        &model,
        &format!(
            "recording = \"{}\"\nsource_stops_after_s = 3.5",
            replay.display()
        ),
    )
    // Rest EEG only: the cue comes after the source went silent.
    .replace("appear_at_s = 2.5", "appear_at_s = 4.0");
    std::fs::write(&cfg, text_cfg).unwrap();
    let (args, json) = g.launch_args(Some(&cfg), Some("9"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    let s = summary(&json);
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    let fin = &s["final_state"];
    assert!(fin["v"].as_f64().unwrap().abs() < 0.05, "standing: {t}");
    assert!(
        fin["x"].as_f64().unwrap() < 5.5,
        "well before the obstacle at 7 m: {t}"
    );
    assert!(s["bmi"]["no_signal"].as_u64().unwrap() > 40, "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}
