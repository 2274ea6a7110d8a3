//! Mutation fuzzing of everything that reads outside input: the config loader, the EDF+ reader,
//! the model file and every IPC sample check. Each target mutates the files of its committed
//! corpus (`tests/fuzz/corpus/<target>/`, plus the shipped configs) with byte flips, inserts,
//! deletions, truncation and extreme numbers (`1e300`, `NaN`, `-1`, `1e20`, `160.5`, ...), and
//! checks that the reader never panics and that whatever it accepts is in range.
//!
//! Bounded here (`STACK_FUZZ_CASES`, default 400 per target: seconds); longer campaigns set it
//! higher, e.g. `STACK_FUZZ_CASES=200000 cargo test -p stack-tests --test lab fuzz:: --release`.
//! `STACK_FUZZ_WRITE_CORPUS=1` rewrites the generated corpus files (a synthetic EDF+ recording
//! and the model trained on it) with the code that made them.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use stack_tests::*;
use std::path::PathBuf;

/// Extreme numbers the number mutation writes.
const EXTREMES: &[&str] = &[
    "1e300",
    "-1e300",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0",
    "1e20",
    "160.5",
    "2e9",
    "1e-300",
    "18446744073709551616",
    "4294967296",
    "65536",
    "99999999",
    "",
    " ",
    "1e",
    ".",
];

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Set(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Number(usize, usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(p, v)| Mutation::Set(p, v)),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(p, v)| Mutation::Insert(p, v)),
        (any::<usize>(), 1usize..64).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (any::<usize>(), 0..EXTREMES.len()).prop_map(|(p, k)| Mutation::Number(p, k)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

/// Where the numbers of `b` start and end: runs of `[0-9.eE+-]` beginning with a digit, sign or
/// dot (in a text file: TOML, JSON, or the ASCII fields of an EDF+ header).
fn number_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let num = |c: u8| c.is_ascii_digit() || b".eE+-".contains(&c);
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || b[i] == b'-' || b[i] == b'.' {
            let start = i;
            while i < b.len() && num(b[i]) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Applies `ms` to `input`. `fixed_width` keeps the length of a replaced number (EDF+ header
/// fields are fixed-width, padded with spaces).
fn apply(input: &[u8], ms: &[Mutation], fixed_width: bool, header_len: usize) -> Vec<u8> {
    let mut b = input.to_vec();
    for m in ms {
        if b.is_empty() {
            break;
        }
        // Mutations of a large binary file aim at its header, where the parser decides.
        let span = header_len.min(b.len()).max(1);
        match m {
            Mutation::Flip(p, bit) => b[p % span] ^= 1 << bit,
            Mutation::Set(p, v) => b[p % span] = *v,
            Mutation::Insert(p, v) => {
                let at = p % (span + 1);
                b.splice(at..at, v.iter().copied());
            }
            Mutation::Delete(p, n) => {
                let at = p % span;
                let end = (at + n).min(b.len());
                b.drain(at..end);
            }
            Mutation::Number(p, k) => {
                let spans = number_spans(&b[..span.min(b.len())]);
                if let Some(&(s, e)) = spans.get(p % spans.len().max(1)) {
                    let mut with = EXTREMES[*k].as_bytes().to_vec();
                    if fixed_width {
                        with.resize(e - s, b' ');
                        with.truncate(e - s);
                    }
                    b.splice(s..e, with);
                }
            }
            Mutation::Truncate(p) => b.truncate(p % (b.len() + 1)),
        }
    }
    b
}

fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = workspace().join("tests/fuzz/corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .collect();
    if target == "config" {
        files.extend(
            std::fs::read_dir(workspace().join("config"))
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                // The crate's manifest lives beside the graph configs.
                .filter(|p| p.file_name().is_some_and(|n| n != "Cargo.toml")),
        );
    }
    files.sort();
    let out: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|p| (p.display().to_string(), std::fs::read(p).unwrap()))
        .collect();
    assert!(!out.is_empty(), "{target}: empty corpus");
    out
}

fn cases() -> u32 {
    std::env::var("STACK_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(400)
}

/// Runs `check` on `cases()` mutants of the corpus of `target`; prints the run count.
fn fuzz(target: &str, fixed_width: bool, header_len: usize, check: impl Fn(&[u8], &str)) {
    let files = corpus(target);
    let n = cases();
    // Every corpus file as it is, first.
    for (name, bytes) in &files {
        check(bytes, name);
    }
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (0..files.len(), proptest::collection::vec(mutation(), 1..6));
    let result = runner.run(&strategy, |(k, ms)| {
        let (name, bytes) = &files[k];
        let mutant = apply(bytes, &ms, fixed_width, header_len);
        check(&mutant, name);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{target}: {e}");
    }
    eprintln!(
        "fuzz {target}: {} corpus files, {n} mutants, no panic, every accepted input in range",
        files.len()
    );
}

/// Every number in `v` is finite and within the config's bound (TOML keeps NaN and infinities
/// as floats and leaves absent options out, so nothing hides).
fn numbers_in_range(v: &toml::Value, path: &str) -> Result<(), String> {
    match v {
        toml::Value::Float(x) if !(x.is_finite() && x.abs() <= 1e12) => {
            Err(format!("{path} = {x}"))
        }
        toml::Value::Integer(i) if i.unsigned_abs() > 1_000_000_000_000 => {
            Err(format!("{path} = {i}"))
        }
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, x)| numbers_in_range(x, &format!("{path}[{i}]"))),
        toml::Value::Table(t) => t
            .iter()
            .try_for_each(|(k, x)| numbers_in_range(x, &format!("{path}.{k}"))),
        _ => Ok(()),
    }
}

/// The corpus files themselves are accepted (a defect file is refused), so the mutants start
/// from inputs that reach past the first check.
fn corpus_is_valid(target: &str, accepts: impl Fn(&[u8], &str) -> bool) {
    for (name, bytes) in corpus(target) {
        let defect = name.contains("defect");
        assert_eq!(accepts(&bytes, &name), !defect, "{name}");
    }
}

#[test]
fn corpus_files_are_read() {
    corpus_is_valid("config", |b, n| {
        stack_config::parse_any(&String::from_utf8_lossy(b), n).is_ok()
    });
    corpus_is_valid("edf", |b, n| {
        stack_classifier::edf::EdfFile::parse(b, n).is_ok()
    });
    corpus_is_valid("model", |b, n| {
        stack_classifier::model::Model::parse(&String::from_utf8_lossy(b), n).is_ok()
    });
}

#[test]
fn config_loader() {
    fuzz("config", false, usize::MAX, |bytes, name| {
        let text = String::from_utf8_lossy(bytes);
        if let Ok(cfg) = stack_config::parse_any(&text, name) {
            let v = match &cfg {
                stack_config::AnyConfig::Wheelchair(c) => toml::Value::try_from(c),
                stack_config::AnyConfig::FlexibleArm(c) => toml::Value::try_from(c),
            }
            .unwrap_or_else(|e| panic!("{name}: an accepted config does not serialise: {e}"));
            if let Err(e) = numbers_in_range(&v, "config") {
                panic!("{name}: accepted out of range: {e}\n{text}");
            }
        }
    });
}

#[test]
fn edf_reader() {
    use stack_classifier::edf::EdfFile;
    fuzz("edf", true, 256 * 66, |bytes, name| {
        let Ok(f) = EdfFile::parse(bytes, name) else {
            return;
        };
        let duration = f.header.n_records as f64 * f.header.record_duration_s;
        assert!(
            duration.is_finite() && duration >= 0.0,
            "{name}: duration {duration}"
        );
        for i in 0..f.header.signals.len() {
            if let Some(fs) = f.sample_rate(i) {
                assert!(fs.is_finite() && fs > 0.0 && fs <= 1e5, "{name}: fs {fs}");
            }
            if let Some(x) = f.physical(i) {
                assert!(
                    x.iter().all(|v| v.is_finite()),
                    "{name}: signal {i} not finite"
                );
            }
        }
        for a in &f.annotations {
            assert!(
                a.onset_s.is_finite() && (0.0..=duration + 1.0).contains(&a.onset_s),
                "{name}: onset {} of {duration} s",
                a.onset_s
            );
            if let Some(d) = a.duration_s {
                assert!(
                    d.is_finite() && d >= 0.0 && a.onset_s + d <= duration + 1.0,
                    "{name}: {a:?}"
                );
            }
        }
    });
}

#[test]
fn model_file() {
    use stack_classifier::model::Model;
    fuzz("model", false, usize::MAX, |bytes, name| {
        let text = String::from_utf8_lossy(bytes);
        let Ok(m) = Model::parse(&text, name) else {
            return;
        };
        // An accepted model classifies any finite feature vector into a class with finite
        // probabilities that sum to one.
        let features: Vec<f64> = (0..156).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        if let Some((class, p)) = m.classify(&features) {
            assert!((-1..=1).contains(&class), "{name}: class {class}");
            assert!(
                p.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)),
                "{name}: {p:?}"
            );
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{name}: {p:?}");
        }
    });
}

/// The bytes of a sample, and back (every sample type is `#[repr(C)]` plain old data: integers
/// and floats only, so any bit pattern is a value).
fn bytes_of<T: Copy>(v: &T) -> Vec<u8> {
    // SAFETY: reading the bytes of a plain-old-data value.
    unsafe { std::slice::from_raw_parts(v as *const T as *const u8, size_of::<T>()) }.to_vec()
}

fn from_bytes<T: Copy + Default>(b: &[u8]) -> T {
    let mut v = T::default();
    let n = b.len().min(size_of::<T>());
    // SAFETY: T is plain old data (integers and floats); any bytes are a valid T.
    unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), &mut v as *mut T as *mut u8, n) };
    v
}

#[test]
fn ipc_sample_checks() {
    use stack_ipc::*;
    let runs = cases();
    let mut runner = TestRunner::new(Config {
        cases: runs,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (0usize..7, proptest::collection::vec(mutation(), 1..12));
    let now = 5_000_000_000u64;
    runner
        .run(&strategy, |(kind, ms)| {
            // A valid-looking sample of each type, mutated in its bytes (numbers are binary here:
            // the extreme-number mutation has nothing to aim at and the others do the work).
            macro_rules! case {
                ($t:ty, $check:expr) => {{
                    let mut s = <$t>::default();
                    stack_ipc::Stamped::header_mut(&mut s).stamp_ns = now;
                    let b = apply(&bytes_of(&s), &ms, true, usize::MAX);
                    let v: $t = from_bytes(&b);
                    let _ = v.header().check_stamp("fuzz", now, 1_000_000_000);
                    #[allow(clippy::redundant_closure_call)]
                    ($check)(&v);
                }};
            }
            match kind {
                0 => case!(PlantState, |s: &PlantState| {
                    if let Ok(w) = WheelchairState::from_sample(s) {
                        assert!(
                            [w.v, w.omega, w.x, w.y, w.theta]
                                .iter()
                                .all(|x| x.is_finite())
                        );
                    }
                    let _ = ArmState::from_sample(s);
                }),
                1 => case!(ActuatorCommand, |c: &ActuatorCommand| {
                    if c.check(2).is_ok() {
                        assert!(c.u[..2].iter().all(|x| x.is_finite()));
                    }
                    let _ = c.dac_mode();
                }),
                2 => case!(MpcPlan, |p: &MpcPlan| {
                    if p.check(2).is_ok() {
                        let n = (p.horizon as usize * 2).min(p.u.len());
                        assert!(p.u[..n].iter().all(|x| x.is_finite()));
                    }
                }),
                3 => case!(BmiCommand, |c: &BmiCommand| {
                    if c.check().is_ok() {
                        assert!(c.value.is_finite() && (-1..=1).contains(&c.class));
                    }
                }),
                4 => case!(EegChunk, |c: &EegChunk| {
                    let _ = c.check();
                }),
                5 => case!(RangeScan, |s: &RangeScan| {
                    if s.check().is_ok() {
                        assert!(s.valid().iter().all(|r| r.is_finite()));
                    }
                }),
                _ => case!(Manoeuvre, |m: &Manoeuvre| {
                    let _ = m.check();
                }),
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("ipc: {e}"));
    eprintln!("fuzz ipc: {runs} mutated samples over 7 types, no panic");
}

/// Rewrites the generated corpus: `STACK_FUZZ_WRITE_CORPUS=1 cargo test -p stack-tests --test
/// lab fuzz::write_generated_corpus`. Without the variable it checks that the files are there.
#[test]
fn write_generated_corpus() {
    let dir = workspace().join("tests/fuzz/corpus");
    let edf = dir.join("edf/synthetic_2_trials.edf");
    let model = dir.join("model/synthetic.json");
    if std::env::var("STACK_FUZZ_WRITE_CORPUS").is_ok() {
        let g = TestGraph::new("corpus");
        let train = g.synthetic_edf("train.edf", 12, 5);
        let (out, m) = g.train_model(&train);
        assert!(out.status.success(), "{}", text(&out));
        // The model names the files it was trained on: keep no path of this machine.
        let mut j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
        j["trained_on"] = serde_json::json!([
            "synthetic recording, 12 trials, seed 5 (stack_classifier::synthetic)"
        ]);
        std::fs::write(&model, j.to_string()).unwrap();
        std::fs::copy(g.synthetic_edf("small.edf", 2, 6), &edf).unwrap();
    }
    assert!(
        edf.exists() && model.exists(),
        "the generated corpus is committed"
    );
}
