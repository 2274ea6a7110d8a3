//! The recorder and the replay, through `stack launch --record`: a recording read back by an
//! independent reader (the Python `mcap` package, tools/mcap_check/check_mcap.py, pinned in its
//! requirements.txt; installed by `./dev.sh test` into target/py-mcap), a recorder killed by
//! SIGKILL, and a recorded plan stream replayed into a graph without the MPC.
//!
//! Without that Python environment the Python checks are skipped with a plain message and the
//! Rust `mcap` crate's reader checks what it can.

use stack_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The Python with `mcap` and `jsonschema`: $STACK_MCAP_PYTHON or target/py-mcap/bin/python.
fn python() -> Option<PathBuf> {
    client_python(
        "STACK_MCAP_PYTHON",
        "py-mcap",
        "import mcap, jsonschema",
        "mcap_check",
        "the Python mcap reader checks",
    )
}

/// Runs check_mcap.py; Ok(report) or Err(its failure line).
fn check(py: &Path, file: &Path, extra: &[&str]) -> Result<serde_json::Value, String> {
    let out = Command::new(py)
        .arg(workspace().join("tools/mcap_check/check_mcap.py"))
        .arg(file)
        .args(extra)
        .output()
        .expect("run check_mcap.py");
    if out.status.success() {
        Ok(serde_json::from_slice(&out.stdout).expect("check_mcap.py prints JSON"))
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

const ALL_TOPICS: &str = "/plant/state,/plant/actuator,/plant/collision,/mpc/plan,/mpc/manoeuvre,\
/bmi/command,/bmi/eeg,/sensor/range,/guard/event,/graph/retained,/stats";

fn launch_recorded(g: &TestGraph, config: Option<&Path>, secs: &str, file: &Path) -> Vec<String> {
    let (mut args, _) = g.launch_args(config, Some(secs));
    args.extend(["--record".to_string(), file.display().to_string()]);
    args
}

fn rate_within(report: &serde_json::Value, topic: &str, hz: f64, rel: f64) {
    let r = report["channels"][topic]["rate_hz"].as_f64().unwrap_or(0.0);
    assert!(
        (r / hz - 1.0).abs() <= rel,
        "{topic}: {r:.1} Hz in the file, expected {hz} Hz within {:.0} %",
        rel * 100.0
    );
}

#[test]
fn a_recorded_run_reads_back_with_an_independent_reader() {
    // Alone: it checks the recorded rates against the graph's, which another graph on the
    // two cores would bend.
    let g = TestGraph::alone("rec");
    let file = g.root.join("run.mcap");
    let args = launch_recorded(&g, None, "6", &file);
    let out = run_stack(&args, Duration::from_secs(90));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    let s = summary(&g.root.join("summary.json"));
    assert_eq!(s["recorder"]["dropped"].as_u64(), Some(0), "{t}");
    assert!(s["recorder"]["samples"].as_u64().unwrap_or(0) > 5000, "{t}");

    // The Rust mcap crate: a complete file with a summary section.
    let buf = std::fs::read(&file).expect("recording");
    let summ = mcap::Summary::read(&buf)
        .expect("readable")
        .expect("summary section");
    assert_eq!(summ.channels.len(), 11, "one channel per topic");

    // `stack plot` reads the recording as written, world included (the config's text is in the
    // `stack.run` metadata: before it was, the plot drew no obstacles and said so).
    let plots = g.root.join("plots");
    let p = run_stack(
        &[
            "plot".into(),
            file.display().to_string(),
            "--out".into(),
            plots.display().to_string(),
        ],
        Duration::from_secs(60),
    );
    let pt = text(&p);
    assert!(p.status.success(), "{pt}");
    assert!(!pt.contains("no readable config"), "{pt}");
    for f in [
        "trajectory.svg",
        "trajectory.png",
        "inputs.svg",
        "solver.svg",
    ] {
        assert!(plots.join(f).is_file(), "{f} missing: {pt}");
    }

    let Some(py) = python() else { return };
    let report = check(
        &py,
        &file,
        &[
            "--expect-topics",
            ALL_TOPICS,
            "--min-messages",
            "/plant/state=3000,/plant/actuator=3000,/mpc/plan=30,/sensor/range=100,/stats=10",
        ],
    )
    .unwrap_or_else(|e| panic!("{e}\n{t}"));
    // The 1 kHz topics over the span the recorder saw them, 40 Hz scans, 10 Hz plans.
    rate_within(&report, "/plant/actuator", 1000.0, 0.03);
    rate_within(&report, "/plant/state", 1000.0, 0.03);
    rate_within(&report, "/sensor/range", 40.0, 0.05);
    rate_within(&report, "/mpc/plan", 10.0, 0.10);
    let meta = &report["metadata"]["stack.recorder"];
    assert_eq!(meta["total.dropped"], "0", "a quiet run drops nothing");
    for (topic, c) in report["channels"].as_object().unwrap() {
        assert!(matches!(c["gaps"].as_u64(), Some(0) | None), "{topic}: {c}");
    }

    // Negative control: the reader notices a damaged chunk (its CRC).
    let mut bad = buf.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x5a;
    let bad_file = g.root.join("damaged.mcap");
    std::fs::write(&bad_file, bad).unwrap();
    assert!(
        check(&py, &bad_file, &[]).is_err(),
        "a flipped byte must fail the check"
    );
}

#[test]
fn a_sigkilled_recorder_leaves_a_file_readable_to_its_last_chunk() {
    let g = TestGraph::new("reckill");
    let file = g.root.join("run.mcap");
    let run = Running::start(&launch_recorded(&g, None, "60", &file));
    assert!(
        wait_for(Duration::from_secs(30), || !g
            .pids_of("stack-recorder")
            .is_empty()),
        "no recorder started"
    );
    // Three chunks' worth of time.
    std::thread::sleep(Duration::from_millis(3500));
    let pid = g.pids_of("stack-recorder")[0];
    let kill_ns = stack_ipc::clock::monotonic_ns();
    // SAFETY: SIGKILL to the recorder child of this test's graph.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    // A dead recorder ends the run (a restart would overwrite the file).
    let out = run.wait(Duration::from_secs(60));
    let t = text(&out);
    assert!(t.contains("process recorder ended (signal 9)"), "{t}");

    let buf = std::fs::read(&file).expect("recording");
    // No summary: a strict reader refuses the file.
    assert!(
        !matches!(mcap::Summary::read(&buf), Ok(Some(_))),
        "a killed recorder wrote no summary"
    );
    // The Rust crate's linear reader (ignoring the missing end) reads the complete chunks.
    let rust_count =
        mcap::MessageStream::new_with_options(&buf, mcap::read::Options::IgnoreEndMagic.into())
            .expect("starts like an MCAP file")
            .take_while(Result::is_ok)
            .count();
    assert!(rust_count > 2000, "{rust_count} messages read");

    let Some(py) = python() else { return };
    assert!(
        check(&py, &file, &[]).is_err(),
        "strict mode needs the summary"
    );
    let report = check(&py, &file, &["--truncated", "--expect-topics", ALL_TOPICS])
        .unwrap_or_else(|e| panic!("{e}\n{t}"));
    let act = &report["channels"]["/plant/actuator"];
    assert!(act["count"].as_u64().unwrap_or(0) >= 1500, "{act}");
    // Chunks close about once a second: the file reaches to within ~1 s (2.5 s on a loaded
    // machine) of the kill.
    let last = act["last_log_ns"].as_u64().unwrap();
    assert!(
        last < kill_ns && kill_ns - last < 2_500_000_000,
        "last actuator sample {:.2} s before the kill",
        (kill_ns as f64 - last as f64) * 1e-9
    );
}

/// Scenario time, x, y of every plant state in a recording (the mcap crate's reader).
fn path(file: &Path) -> Vec<(f64, f64, f64)> {
    let buf = std::fs::read(file).expect("recording");
    let summ = mcap::Summary::read(&buf).unwrap().expect("summary");
    let epoch: u64 = summ
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&buf, i).unwrap())
        .find(|m| m.name == "stack.run")
        .expect("stack.run")
        .metadata["epoch_ns"]
        .parse()
        .unwrap();
    mcap::MessageStream::new(&buf)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/plant/state")
        .map(|m| {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let x = |i: usize| v["x"][i].as_f64().unwrap();
            ((m.publish_time as f64 - epoch as f64) * 1e-9, x(2), x(3))
        })
        .collect()
}

/// The largest distance of the replayed path (scenario time in `[t0, t1]`) from the recorded
/// path, m.
fn deviation(recorded: &[(f64, f64, f64)], replayed: &[(f64, f64, f64)], t0: f64, t1: f64) -> f64 {
    replayed
        .iter()
        .filter(|p| (t0..=t1).contains(&p.0))
        .map(|p| {
            recorded
                .iter()
                .map(|q| (p.1 - q.1).hypot(p.2 - q.2))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// A copy of `src` with every plan's right-wheel torques scaled by `factor` (the perturbed
/// replay of the negative control).
fn perturbed(src: &Path, dst: &Path, factor: f64) {
    use stack_recorder::json::Field;
    let buf = std::fs::read(src).unwrap();
    let summ = mcap::Summary::read(&buf).unwrap().unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(dst).unwrap())).unwrap();
    for i in &summ.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(&buf, i).unwrap())
            .unwrap();
    }
    for m in mcap::MessageStream::new(&buf).unwrap().map(Result::unwrap) {
        let mut m = m;
        if m.channel.topic == "/mpc/plan" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let mut p = stack_ipc::MpcPlan::from_json(&v, "").unwrap();
            for k in 0..p.horizon as usize {
                p.u[k * p.nu as usize] *= factor;
            }
            m.data = serde_json::to_vec(&p.to_json()).unwrap().into();
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_replayed_plan_stream_drives_dac_and_plant_along_the_recorded_path() {
    let g = TestGraph::new("replay");
    let recorded = g.root.join("run.mcap");
    let out = run_stack(
        &launch_recorded(&g, None, "7", &recorded),
        Duration::from_secs(90),
    );
    assert!(out.status.success(), "{}", text(&out));
    let rec_path = path(&recorded);

    // The graph without the MPC: stack-replay publishes the recorded mpc/plan instead.
    let replay_into = |file: &Path, tag: &str| {
        let cfg = g.config(&format!("{tag}.toml"), |s| {
            let i = s.find("[processes.mpc]").unwrap();
            let j = s.find("[processes.classifier]").unwrap();
            format!(
                "{}[processes.replay]\nbinary = \"stack-replay\"\nargs = [\"--file\", \"{}\", \"--topics\", \"mpc/plan\"]\nrestart = \"never\"\n\n{}",
                &s[..i],
                file.display(),
                &s[j..]
            )
        });
        let out_file = g.root.join(format!("{tag}.mcap"));
        let out = run_stack(
            &launch_recorded(&g, Some(&cfg), "7", &out_file),
            Duration::from_secs(90),
        );
        let t = text(&out);
        assert!(out.status.success(), "{t}");
        assert!(t.contains("stack-replay: published"), "{t}");
        path(&out_file)
    };
    let replayed = replay_into(&recorded, "replayed");
    // From the first plan to the end of the shorter run.
    let end = rec_path.last().unwrap().0.min(replayed.last().unwrap().0) - 0.2;
    let d = deviation(&rec_path, &replayed, 0.3, end);
    let moved = rec_path.last().unwrap().1 - rec_path[0].1;
    eprintln!("replayed path: largest deviation {d:.3} m over {moved:.2} m of travel");
    // Open loop, the replayed torques are the recorded ones, but nothing corrects the plant:
    // the differences are those of timing (a DAC tick of 1 ms, a plan adopted a tick later;
    // under load the plant brakes for commands that came too late), which at 1 m/s move the
    // chair by about a mm per late tick and build up without feedback. On a quiet machine the
    // path deviates by a few mm (measured: 0.004 m over 5.8 m); a hand run on this machine under
    // heavy load (DAC wake-ups up to 80 ms late, the plant braking for stale commands) deviated
    // by about 0.09 m. 0.10 m is half the guard's margin (0.2 m) and under 2 % of the travel.
    const TOLERANCE_M: f64 = 0.10;
    assert!(d < TOLERANCE_M, "replayed path deviates {d:.3} m");

    // Negative control: the same stream with the right wheel's torques 10 % larger turns the
    // chair off the recorded path.
    let bent = g.root.join("bent.mcap");
    perturbed(&recorded, &bent, 1.1);
    let perturbed_path = replay_into(&bent, "perturbed");
    let dp = deviation(&rec_path, &perturbed_path, 0.3, end);
    eprintln!("perturbed replay: largest deviation {dp:.3} m");
    assert!(
        dp > TOLERANCE_M,
        "a perturbed replay stayed within the tolerance ({dp:.3} m)"
    );
}

#[test]
fn the_recorder_section_is_checked_and_its_errors_name_the_key() {
    let with = |extra: &str| {
        stack_config::parse_any(
            &format!("{}\n{extra}", stack_config::DEFAULT_WHEELCHAIR),
            "g.toml",
        )
        .map(|_| ())
        .map_err(|e| e.to_string())
    };
    assert!(with("[recorder]\nenabled = true\npath = \"run.mcap\"").is_ok());
    let e = with("[recorder]\nenabled = true").unwrap_err();
    assert!(e.contains("g.toml") && e.contains("recorder.path"), "{e}");
    let e = with("[recorder]\npath = \"\"").unwrap_err();
    assert!(e.contains("recorder.path"), "{e}");
    let e = with("[recorder]\nenabled = true\npath = \"a\"\n[processes.recorder]\nbinary = \"x\"\nrestart = \"never\"")
        .unwrap_err();
    assert!(e.contains("processes.recorder"), "{e}");
    assert!(
        with("[recorder]\nenable = true").is_err(),
        "unknown keys are refused"
    );
}

#[test]
fn bad_replay_input_is_a_one_line_error() {
    let g = TestGraph::new("repbad");
    let junk = g.root.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    let mut args = vec!["replay".to_string(), junk.display().to_string()];
    args.extend(g.ipc_args());
    let o = run_stack(&args, Duration::from_secs(30));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        e.contains("junk.mcap") && e.trim().lines().count() == 1,
        "{e}"
    );
    let mut args = vec![
        "replay".to_string(),
        junk.display().to_string(),
        "--speed".into(),
        "0".into(),
    ];
    args.extend(g.ipc_args());
    let o = run_stack(&args, Duration::from_secs(30));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--speed"),
        "{}",
        text(&o)
    );
}
