//! EEG over the Lab Streaming Layer, through `stack launch config/wheelchair-lsl.toml` with an
//! independent LSL client: the PyPI `pylsl` (liblsl 1.18; tools/lsl/requirements.txt, installed
//! by `./dev.sh test` into target/py-lsl). `tools/lsl/stream_edf.py` streams S001R04 (EDF+,
//! EEGMMIDB) as an LSL outlet with its real channel labels; `tools/lsl/read_markers.py` reads the
//! classifier's decision outlet with a pylsl inlet.
//!
//! Discovery is LSL's default UDP multicast (it works on this machine's loopback); every test
//! uses its own stream names. Without that Python environment the tests are skipped with a plain
//! message.

use stack_tests::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

const R04: &str = "data/eegmmidb/S001/S001R04.edf";

/// The Python with pylsl and pyedflib: $STACK_LSL_PYTHON or target/py-lsl/bin/python.
fn python() -> Option<PathBuf> {
    client_python(
        "STACK_LSL_PYTHON",
        "py-lsl",
        "import pylsl, pyedflib; pylsl.local_clock()",
        "lsl",
        "the LSL tests",
    )
}

/// A Python child, killed and reaped when dropped.
struct Py(Child);

impl Py {
    fn start(py: &Path, script: &str, args: &[String], log: &Path) -> Self {
        let f = std::fs::File::create(log).expect("log file");
        let child = Command::new(py)
            .arg(workspace().join("tools/lsl").join(script))
            .args(args)
            .current_dir(workspace())
            .stdout(f.try_clone().expect("log"))
            .stderr(f)
            .spawn()
            .expect("spawn python");
        Py(child)
    }

    /// Waits up to `timeout` for it to exit by itself; false if it had to be killed.
    fn finish(&mut self, timeout: Duration) -> bool {
        let exited = wait_for(timeout, || matches!(self.0.try_wait(), Ok(Some(_))));
        if !exited {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
        exited
    }

    fn kill(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Drop for Py {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Names no other test or machine user streams at the same time.
fn unique(tag: &str) -> String {
    format!(
        "stack-test-{tag}-{}-{}",
        std::process::id(),
        stack_ipc::clock::monotonic_ns() % 1_000_000_000
    )
}

/// config/wheelchair-lsl.toml for this graph: its model, stream, outlet and staleness.
fn lsl_config(g: &TestGraph, model: &Path, stream: &str, outlet: &str) -> PathBuf {
    let text = shipped_config("wheelchair-lsl.toml");
    let text = text
        .replace(
            "model = \"target/models/s001r04.json\"",
            &format!("model = \"{}\"", model.display()),
        )
        .replace(
            "stream_name = \"S001R08\"",
            &format!("stream_name = \"{stream}\""),
        )
        .replace(
            "name = \"stack-bmi-decisions\"",
            &format!("name = \"{outlet}\""),
        );
    assert!(text.contains(stream) && text.contains(outlet));
    let p = g.root.join("lsl.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// One decision as the pylsl inlet read it.
#[derive(Debug, Clone)]
struct Marker {
    lsl_t: f64,
    v: serde_json::Value,
}

impl Marker {
    fn no_signal(&self) -> bool {
        self.v["no_signal"].as_bool().unwrap()
    }
    fn stamp_ns(&self) -> u64 {
        self.v["stamp_ns"].as_u64().unwrap()
    }
    fn window_end(&self) -> Option<u64> {
        self.v["window_end"].as_u64()
    }
}

fn markers(path: &Path) -> Vec<Marker> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|o| Marker {
            lsl_t: o["lsl_t"].as_f64().unwrap(),
            v: serde_json::from_str(o["text"].as_str().unwrap()).unwrap(),
        })
        .collect()
}

/// A model trained by `stack bmi train` on S001R08 (the run not streamed); windows every 1 s keep
/// the training to a second (the procedure is the same).
fn model(g: &TestGraph) -> PathBuf {
    let model = g.root.join("model.json");
    let edf = workspace().join("data/eegmmidb/S001/S001R08.edf");
    let args = ["bmi", "train", "--edf", &edf.display().to_string()]
        .into_iter()
        .map(String::from)
        .chain(["--out".into(), model.display().to_string()])
        .chain(["--step-ms".into(), "1000".into()])
        .collect::<Vec<String>>();
    let out = run_stack(&args, Duration::from_secs(300));
    assert!(out.status.success(), "{}", text(&out));
    model
}

/// What every LSL test starts from, or None without python: the python, the graph named `tag`,
/// the trained model, unique names of the EEG stream and the decision outlet, and the config.
fn lsl_graph(tag: &str) -> Option<(PathBuf, TestGraph, PathBuf, String, String, PathBuf)> {
    let py = python()?;
    let g = TestGraph::new(tag);
    let model = model(&g);
    let (stream, outlet) = (unique("eeg"), unique("dec"));
    let cfg = lsl_config(&g, &model, &stream, &outlet);
    Some((py, g, model, stream, outlet, cfg))
}

/// A pylsl inlet on the decision outlet `outlet` for at most `seconds` (ending after 2 s without
/// a marker), writing the markers it reads to `<root>/markers.jsonl`: that path and the reader.
fn marker_reader(py: &Path, g: &TestGraph, outlet: &str, seconds: &str) -> (PathBuf, Py) {
    let marks = g.root.join("markers.jsonl");
    let reader = Py::start(
        py,
        "read_markers.py",
        &[
            outlet.to_string(),
            marks.display().to_string(),
            "--seconds".into(),
            seconds.into(),
            "--idle".into(),
            "2".into(),
        ],
        &g.root.join("reader.log"),
    );
    (marks, reader)
}

/// The graph's decisions over LSL equal `stack bmi replay --decisions`'s on the same file, window
/// by window (compared on the window's end sample index, not on wall time), and the pylsl inlet
/// reads the decision outlet as a string marker stream.
#[test]
fn lsl_decisions_equal_the_offline_replay_and_reach_a_pylsl_inlet() {
    let Some((py, g, model, stream, outlet, cfg)) = lsl_graph("lsl") else {
        return;
    };
    let (marks, mut reader) = marker_reader(&py, &g, &outlet, "60");
    // 8 s of R04 from its first sample; the outlet waits for the source's inlet, so the source's
    // sample 0 is the file's sample 0.
    let mut streamer = Py::start(
        &py,
        "stream_edf.py",
        &[
            R04.into(),
            "--name".into(),
            stream.clone(),
            "--seconds".into(),
            "8".into(),
            "--wait-consumer".into(),
        ],
        &g.root.join("streamer.log"),
    );
    let (args, _) = g.launch_args(Some(&cfg), Some("16"));
    let out = run_stack(&args, Duration::from_secs(120));
    let t = text(&out);
    assert!(streamer.finish(Duration::from_secs(30)), "streamer hung");
    reader.finish(Duration::from_secs(30));
    let slog = std::fs::read_to_string(g.root.join("streamer.log")).unwrap();
    let rlog = std::fs::read_to_string(g.root.join("reader.log")).unwrap();
    assert!(slog.contains("done 1280 samples"), "{slog}\n{t}");
    assert!(
        rlog.contains(&format!(
            "resolved {outlet}: type Markers, format string, rate 0.0"
        )),
        "{rlog}"
    );
    assert!(t.contains("connected"), "{t}");
    // The offline replay of the whole file.
    let dec = g.root.join("replay.jsonl");
    let r = run_stack(
        &[
            "bmi".into(),
            "replay".into(),
            "--model".into(),
            model.display().to_string(),
            "--edf".into(),
            workspace().join(R04).display().to_string(),
            "--decisions".into(),
            dec.display().to_string(),
        ],
        Duration::from_secs(120),
    );
    assert!(r.status.success(), "{}", text(&r));
    let offline: std::collections::HashMap<u64, serde_json::Value> = std::fs::read_to_string(&dec)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|v| (v["window_end"].as_u64().unwrap(), v))
        .collect();
    let got = markers(&marks);
    let live: Vec<&Marker> = got.iter().filter(|m| !m.no_signal()).collect();
    // Compare each live decision with the offline one of the same window; as a negative control,
    // with the offline one a chunk later (the comparison must tell windows apart).
    let same = |m: &Marker, shift: u64| -> bool {
        let w = m.window_end().unwrap();
        offline.get(&(w + shift)).is_some_and(|o| {
            o["raw_class"] == m.v["raw_class"]
                && (0..3).all(|i| {
                    let (a, b) = (
                        o["probabilities"][i].as_f64().unwrap(),
                        m.v["probabilities"][i].as_f64().unwrap(),
                    );
                    (a - b).abs() <= 1e-9
                })
        })
    };
    let mut windows: Vec<u64> = live.iter().map(|m| m.window_end().unwrap()).collect();
    windows.dedup();
    let matched = live.iter().filter(|m| same(m, 0)).count();
    let shifted = live.iter().filter(|m| same(m, 16)).count();
    eprintln!(
        "LSL round trip: {} markers read by pylsl, {} with a window, {} distinct windows, {} equal to the offline replay, {} equal a chunk later",
        got.len(),
        live.len(),
        windows.len(),
        matched,
        shifted
    );
    // 8 s streamed: windows end at 320..=1280 in steps of 16 (61); a loaded machine may merge
    // two chunks into one decision now and then.
    assert!(windows.len() >= 40, "{windows:?}\n{t}");
    assert!(
        windows
            .iter()
            .all(|w| w % 16 == 0 && (320..=1280).contains(w)),
        "{windows:?}"
    );
    assert_eq!(
        matched,
        live.len(),
        "every live decision equals the replay's"
    );
    assert!(
        shifted < live.len() / 2,
        "the negative control matched {shifted}"
    );
    // The marker's LSL stamp is the decision's instant on the LSL clock (CLOCK_MONOTONIC here).
    for m in &got {
        assert!((m.lsl_t - m.stamp_ns() as f64 * 1e-9).abs() < 0.05, "{m:?}");
    }
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// The stream dies (SIGKILL of the outlet): every decision from 2 x `bmi.eeg.stale_ms` after the
/// last sample on says "no signal" (a chunk is accepted up to stale_ms old, and the classifier
/// goes silent stale_ms after the last one), and a new outlet of the same stream is found again:
/// decisions resume, on a window that starts after the gap.
#[test]
fn a_dropout_says_no_signal_in_time_and_the_source_recovers() {
    let Some((py, g, _, stream, outlet, cfg)) = lsl_graph("lsldrop") else {
        return;
    };
    let stale_ms = 300.0;
    let (marks, mut reader) = marker_reader(&py, &g, &outlet, "90");
    let streamer = |log: &str, start: &str| {
        Py::start(
            &py,
            "stream_edf.py",
            &[
                R04.into(),
                "--name".into(),
                stream.clone(),
                "--source-id".into(),
                format!("{stream}-amp"),
                "--start".into(),
                start.into(),
            ],
            &g.root.join(log),
        )
    };
    let mut a = streamer("a.log", "0");
    let (args, _) = g.launch_args(Some(&cfg), Some("24"));
    let run = Running::start(&args);
    let signal_after = |t0: u64| {
        markers(&marks)
            .iter()
            .any(|m| m.stamp_ns() > t0 && !m.no_signal())
    };
    assert!(
        wait_for(Duration::from_secs(40), || signal_after(0)),
        "no decision with a signal before the dropout"
    );
    std::thread::sleep(Duration::from_secs(1));
    a.kill();
    let killed = stack_ipc::clock::monotonic_ns();
    std::thread::sleep(Duration::from_secs(3));
    let mut b = streamer("b.log", "4000");
    let restarted = stack_ipc::clock::monotonic_ns();
    let back = wait_for(Duration::from_secs(30), || signal_after(restarted));
    let out = run.wait(Duration::from_secs(90));
    let t = text(&out);
    b.kill();
    reader.finish(Duration::from_secs(30));
    assert!(
        back,
        "no decision with a signal after the stream came back: {t}"
    );
    let got = markers(&marks);
    let bound = killed + (2.0 * stale_ms * 1e6) as u64;
    let before = got
        .iter()
        .filter(|m| m.stamp_ns() < killed && !m.no_signal())
        .count();
    let gap: Vec<&Marker> = got
        .iter()
        .filter(|m| m.stamp_ns() > killed && m.stamp_ns() < restarted)
        .collect();
    let late: Vec<&&Marker> = gap
        .iter()
        .filter(|m| m.stamp_ns() > bound && !m.no_signal())
        .collect();
    let first_silent = gap.iter().find(|m| m.no_signal()).map(|m| m.stamp_ns());
    let first_back = got
        .iter()
        .find(|m| m.stamp_ns() > restarted && !m.no_signal())
        .map(|m| m.stamp_ns());
    eprintln!(
        "LSL dropout: {before} decisions with a signal before the kill; first \"no signal\" {:?} ms after it; {} decisions in the 3 s gap; first signal {:?} s after the new outlet",
        first_silent.map(|s| (s - killed) as f64 * 1e-6),
        gap.len(),
        first_back.map(|s| (s - restarted) as f64 * 1e-9)
    );
    // Negative control: the check below sees decisions with a signal when there is one.
    assert!(before >= 5, "{before}: {t}");
    assert!(gap.len() >= 20, "{}", gap.len());
    assert!(
        late.is_empty(),
        "decisions with a signal after the bound: {late:?}"
    );
    // The first "no signal" by the bound, with 1 s of slack for a late tick on a loaded machine
    // (the check above is the strict one: nothing but "no signal" after the bound).
    assert!(
        first_silent.is_some_and(|s| s <= bound + 1_000_000_000),
        "{first_silent:?} vs kill {killed}"
    );
    // The window after the gap starts anew: 2 s of the new stream before a decision.
    assert!(
        first_back.is_some_and(|s| s >= restarted + 1_900_000_000),
        "{first_back:?} vs restart {restarted}"
    );
    assert!(t.contains("resolving it again"), "{t}");
    assert!(
        t.matches("connected").count() >= 2,
        "the source connected twice: {t}"
    );
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}

/// A stream at another rate than the model's is refused in one line naming the stream and both
/// rates, and the classifier never decides on it (every decision "no signal").
#[test]
fn a_stream_at_another_rate_is_refused() {
    let Some((py, g, _, stream, _, cfg)) = lsl_graph("lslrate") else {
        return;
    };
    let _streamer = Py::start(
        &py,
        "stream_edf.py",
        &[
            R04.into(),
            "--name".into(),
            stream.clone(),
            "--rate-hz".into(),
            "250".into(),
        ],
        &g.root.join("streamer.log"),
    );
    let (args, json) = g.launch_args(Some(&cfg), Some("6"));
    let out = run_stack(&args, Duration::from_secs(90));
    let t = text(&out);
    let line =
        format!("LSL stream {stream:?}: nominal rate: expected 160 Hz (the model's), found 250 Hz");
    assert!(t.contains(&line), "{t}");
    let s = summary(&json);
    let (commands, no_signal) = (
        s["bmi"]["commands"].as_u64().unwrap(),
        s["bmi"]["no_signal"].as_u64().unwrap(),
    );
    assert!(commands >= 30, "{commands}: {t}");
    assert_eq!(no_signal, commands, "{t}");
    assert!(g.leftovers().is_empty(), "{:?}", g.leftovers());
}
