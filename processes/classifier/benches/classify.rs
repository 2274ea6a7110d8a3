//! Feature extraction + prediction for one 2 s, 13-channel window (the online decision every
//! 100 ms), and training time on a synthetic recording.
//! Run: `cargo bench -p stack-classifier --bench classify`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_classifier::features::{Extractor, FeatureSpec};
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
    c.bench_function(
        "bmi features (13 ch x Welch) + SVM decision with probabilities, one 2 s window",
        |b| {
            b.iter(|| {
                start = (start + 16) % (rec.channels[0].len() - 400);
                let x = ex.features(black_box(&rec.channels), start).unwrap();
                model.classify(&x).unwrap()
            })
        },
    );
    c.bench_function("bmi features only, one 2 s window", |b| {
        b.iter(|| {
            start = (start + 16) % (rec.channels[0].len() - 400);
            ex.features(black_box(&rec.channels), start).unwrap()
        })
    });
    let mut g = c.benchmark_group("bmi training");
    g.sample_size(10);
    g.bench_function(
        "train_with: 12 synthetic trials, windows every 200 ms, C = 1, nested selection",
        |b| b.iter(|| train_with(&[file.as_path()], spec, &[1.0], &mut |_| {}).unwrap()),
    );
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
