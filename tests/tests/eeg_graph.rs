//! The EEG classifier in the graph: an EEG source process streams synthetic EEG, the classifier
//! process decides every 100 ms with a model trained by `stack bmi train`; a source that stops
//! publishing makes the classifier say "no signal", never an evasion.

use stack_tests::*;
use std::time::Duration;

#[test]
fn eeg_pipeline_runs_in_the_graph_and_goes_silent_when_the_stream_stops() {
    let g = TestGraph::new("eeg");
    let (train, replay) = (
        g.synthetic_edf("train.edf", 16, 51),
        g.synthetic_edf("replay.edf", 12, 52),
    );
    let (out, model) = g.train_model(&train);
    assert!(out.status.success(), "{}", text(&out));
    let eeg_cfg = std::fs::read_to_string(workspace().join("config/wheelchair-eeg.toml")).unwrap();
    let cfg = g.root.join("eeg.toml");
    let eeg_cfg = eeg_cfg
        .replace(
            "model = \"target/models/s001r04.json\"",
            &format!("model = \"{}\"", model.display()),
        )
        .replace(
            "recording = \"data/eegmmidb/S001/S001R08.edf\"",
            &format!(
                "recording = \"{}\"\nsource_stops_after_s = 7.0",
                replay.display()
            ),
        );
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
