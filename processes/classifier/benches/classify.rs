//! Feature extraction + prediction for one 2 s, 13-channel window (the online decision every
//! 100 ms), and training time on a synthetic recording.
//! Run: `cargo bench -p stack-classifier --bench classify`. With `STACK_BENCH_MODEL=MODEL` (a
//! model file of `stack bmi train`, e.g. trained on S001R04) it also times the online decision
//! with that model on S001R08 of `data/eegmmidb/`, computing only the electrodes it kept, and
//! the whole online core as the classifier process runs it (`OnlineClassifier::push_at` of 16
//! raw samples, then `decide`). The decisions go through a session (as online): its kernel
//! table is built once, not per window.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_classifier::features::{Extractor, FeatureSpec, Recording};
use stack_classifier::kernel_table::KernelTable;
use stack_classifier::model::train_with;
use stack_classifier::synthetic::{Settings, generate, write_edf};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("stack-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("train.edf");
    let rec = generate(&Settings {
        trials: 12,
        seed: 5,
        ..Settings::default()
    });
    write_edf(&rec, &file).unwrap();
    let spec = FeatureSpec {
        step: 32,
        ..FeatureSpec::default()
    };
    let (model, _) = train_with(&[file.as_path()], spec, &[1.0], &mut |_| {}).unwrap();
    let ex = Extractor::new(model.spec).unwrap();
    let mut start = 0usize;
    let mut session = model.session();
    c.bench_function(
        "bmi features (13 ch x Welch) + SVM decision with probabilities, one 2 s window",
        |b| {
            b.iter(|| {
                start = (start + 16) % (rec.channels[0].len() - 400);
                let x = ex.features(black_box(&rec.channels), start).unwrap();
                model.classify_in(&mut session, &x, 0).unwrap()
            })
        },
    );
    c.bench_function("bmi features only, one 2 s window", |b| {
        b.iter(|| {
            start = (start + 16) % (rec.channels[0].len() - 400);
            ex.features(black_box(&rec.channels), start).unwrap()
        })
    });
    tangent(c, &rec.channels, &file);
    let mut g = c.benchmark_group("bmi training");
    g.sample_size(10);
    g.bench_function(
        "train_with: 12 synthetic trials, windows every 200 ms, C = 1, nested selection",
        |b| b.iter(|| train_with(&[file.as_path()], spec, &[1.0], &mut |_| {}).unwrap()),
    );
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
    if let Ok(path) = std::env::var("STACK_BENCH_MODEL") {
        real_model(c, std::path::Path::new(&path));
    }
}

/// The online decision with a model trained on real EEG, on S001R08 (a per-run model's running
/// statistics updated with every window, as online); then the whole online core as the
/// classifier process runs it every 100 ms.
fn real_model(c: &mut Criterion, path: &std::path::Path) {
    use stack_classifier::edf::EdfFile;
    use stack_classifier::features::channels;
    use stack_classifier::model::Model;
    let m = Model::load(path).unwrap_or_else(|e| panic!("STACK_BENCH_MODEL: {e}"));
    let edf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/eegmmidb/S001/S001R08.edf");
    let f = EdfFile::read(&edf).unwrap_or_else(|e| panic!("{e}"));
    online_core(c, m.clone(), &channels(&f).unwrap());
    // A tangent model's windows hold band-passed samples (online: filtered as they arrive; the
    // per-window cost of that filter is timed on its own in `bench`).
    let ch = m.spec.prefiltered(&channels(&f).unwrap()).unwrap();
    let ex = Extractor::new(m.spec).unwrap();
    let needed = m.needed_channels();
    let sv: usize = m.svc.machines.iter().map(|(_, _, b)| b.support.len()).sum();
    let distinct = KernelTable::new(&m.svc, m.selected.len()).rows();
    // The stream's sample count goes on growing while the windows cycle through the recording,
    // as a long session's does: a riemann model's mean includes a window only a period after
    // the last one (a stream time that went back would freeze it, and time one
    // eigendecomposition of the two), and a per-run model's statistics follow the same clock.
    let span = ch[0].len() - 400;
    let mut sample = 0u64;
    // The next window, 16 samples on: its features in the stream `rec` and its sample count.
    let mut next = |rec: &mut Recording| {
        sample += 16;
        let start = sample as usize % span;
        let x = ex
            .features_in(rec, black_box(&ch), start, sample, &needed)
            .unwrap();
        (x, sample)
    };
    // The online path's standardisation state (updated with every window for a per-run model).
    let mut session = m.session();
    // The stream's feature state (a riemann model's running mean, updated with every window).
    let mut rec = ex.recording();
    c.bench_function(
        &format!(
            "bmi online decision, real {} model ({sv} support vectors, {distinct} distinct, {} electrodes kept, {:?})",
            m.spec.family.name(),
            needed.iter().filter(|&&n| n).count(),
            m.adaptation
        ),
        |b| {
            b.iter(|| {
                let (x, sample) = next(&mut rec);
                m.classify_in(&mut session, &x, sample).unwrap()
            })
        },
    );
    // The baseline in the same run: the same windows through each machine's own list of
    // support vectors (`Svc::decisions`, the path training and the golden tests use).
    let mut session = m.session();
    let mut rec = ex.recording();
    c.bench_function(
        "bmi online decision, same model, baseline: each machine's own support vectors",
        |b| {
            b.iter(|| {
                let (x, sample) = next(&mut rec);
                let mut row: Vec<f64> = m.selected.iter().map(|&k| x[k]).collect();
                session.prepare(&mut row, sample);
                let d = m.svc.decisions(&m.scaler.apply(&row));
                (m.svc.vote(&d), m.svc.probabilities_from(&d).unwrap())
            })
        },
    );
}

/// The tangent family online: the band-pass of the 16 samples a decision brings (13 channels,
/// streaming), the window's covariance and matrix log, and the decision with a tangent model
/// trained on the synthetic recording.
fn tangent(c: &mut Criterion, raw: &[Vec<f64>], file: &std::path::Path) {
    use stack_classifier::bandpass::Fir;
    use stack_classifier::features::Family;
    use stack_classifier::model::{TrainOptions, train_opts};
    let spec = FeatureSpec {
        step: 32,
        family: Family::Tangent,
        ..FeatureSpec::default()
    };
    let h = spec.prefilter().unwrap().unwrap();
    let mut firs: Vec<Fir> = (0..raw.len()).map(|_| Fir::new(h.clone())).collect();
    let mut k = 0usize;
    c.bench_function(
        "bmi tangent band-pass of 16 new samples x 13 channels",
        |b| {
            b.iter(|| {
                k = (k + 16) % (raw[0].len() - 16);
                let mut acc = 0.0;
                for (f, ch) in firs.iter_mut().zip(raw) {
                    for &v in &ch[k..k + 16] {
                        acc += f.step(black_box(v));
                    }
                }
                acc
            })
        },
    );
    let filtered = spec.prefiltered(raw).unwrap();
    let ex = Extractor::new(spec).unwrap();
    let mut start = 0usize;
    c.bench_function(
        "bmi tangent features (13 x 13 covariance, log), one 2 s window",
        |b| {
            b.iter(|| {
                start = (start + 16) % (filtered[0].len() - 400);
                ex.features(black_box(&filtered), start).unwrap()
            })
        },
    );
    let o = TrainOptions {
        spec,
        c_grid: vec![1.0],
        select: false,
        nested: false,
        ..TrainOptions::default()
    };
    let (model, _) = train_opts(&[file], &o, &mut |_| {}).unwrap();
    let sv: usize = model
        .svc
        .machines
        .iter()
        .map(|(_, _, b)| b.support.len())
        .sum();
    let mut session = model.session();
    c.bench_function(
        &format!(
            "bmi tangent features + SVM decision with probabilities, synthetic model ({sv} support vectors)"
        ),
        |b| {
            b.iter(|| {
                start = (start + 16) % (filtered[0].len() - 400);
                let x = ex.features(black_box(&filtered), start).unwrap();
                model.classify_in(&mut session, &x, 0).unwrap()
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);

/// The classifier process's work per 100 ms on a real model: `OnlineClassifier::push_at` of a
/// chunk of 16 raw samples × 13 electrodes (a covariance family's band-pass of each as it
/// arrives, the sliding window) and `decide` (the window copied out, features, decision,
/// debouncing), the stream's clock and sample count growing while the chunks cycle through the
/// recording. What the budget of 50 µs per window is for, end to end.
fn online_core(c: &mut Criterion, m: stack_classifier::model::Model, raw: &[Vec<f64>]) {
    use stack_classifier::debounce::DebounceSettings;
    use stack_classifier::online::OnlineClassifier;
    let family = m.spec.family.name();
    let mut core = OnlineClassifier::new(m, DebounceSettings::default(), 1.0).unwrap();
    let span = raw[0].len() / 16 * 16;
    let mut sample = 0u64;
    let push = |core: &mut OnlineClassifier, sample: &mut u64| {
        let at = *sample as usize % span;
        let chunk: Vec<&[f64]> = raw.iter().map(|x| &x[at..at + 16]).collect();
        core.push_at(*sample as f64 / 160.0, *sample, &chunk);
        *sample += 16;
    };
    // A full window first, so every timed decision decides.
    for _ in 0..20 {
        push(&mut core, &mut sample);
    }
    c.bench_function(
        &format!("bmi online core, real {family} model: push 16 samples x 13 electrodes + decide"),
        |b| {
            b.iter(|| {
                push(&mut core, &mut sample);
                core.decide(sample as f64 / 160.0)
            })
        },
    );
    assert_eq!(core.no_signal, 0, "every timed decision decided");
}
