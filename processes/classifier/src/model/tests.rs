use super::*;
use crate::synthetic::{Settings, generate, write_edf};

/// Synthetic EEG written as EDF+ and read back trains a model through the whole procedure;
/// the selection keeps motor electrodes, the nested CV is high, the model file round-trips
/// and classifies a fresh recording of the same kind.
#[test]
fn trains_saves_loads_and_evaluates() {
    let dir = std::env::temp_dir().join(format!("stack-model-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (train_file, test_file, model_file) = (
        dir.join("train.edf"),
        dir.join("test.edf"),
        dir.join("model.json"),
    );
    write_edf(
        &generate(&Settings {
            trials: 20,
            seed: 21,
            ..Settings::default()
        }),
        &train_file,
    )
    .unwrap();
    write_edf(
        &generate(&Settings {
            trials: 6,
            seed: 22,
            ..Settings::default()
        }),
        &test_file,
    )
    .unwrap();
    let mut log = Vec::new();
    // Windows every 400 ms instead of 100 ms and one C keep this test fast; the procedure is
    // the same.
    let spec = FeatureSpec {
        step: 64,
        ..FeatureSpec::default()
    };
    let (model, report) = train_with(&[train_file.as_path()], spec, &[1.0], &mut |m| {
        log.push(m.to_string())
    })
    .unwrap();
    assert!(report.nested_cv_accuracy.unwrap() >= 0.8, "{report:?}");
    assert_eq!(
        report.grouping,
        Grouping::Trials,
        "one run: trial-grouped folds"
    );
    assert!(report.cv_all_features[0].accuracy >= 0.8, "{report:?}");
    let motor = ["C3", "C4", "C1", "C2", "FC1", "FC2", "CP1", "CP2"];
    assert!(
        report
            .selected_electrodes
            .iter()
            .any(|e| motor.contains(&e.as_str())),
        "{report:?}"
    );
    assert!(
        log.iter().any(|l| l.contains("nested CV")),
        "progress is reported"
    );
    model.save(&model_file).unwrap();
    let back = Model::load(&model_file).unwrap();
    assert_eq!(back.selected, model.selected);
    let r = evaluate(&back, &[test_file.as_path()]).unwrap();
    assert!(r[0].accuracy >= 0.8, "{:?}", r[0]);
    assert_eq!(r.len(), 3);
    // A model file from another version, or not a model at all, is a clear error.
    let text = std::fs::read_to_string(&model_file).unwrap().replacen(
        &format!("\"version\":{MODEL_VERSION}"),
        "\"version\":99",
        1,
    );
    std::fs::write(&model_file, text).unwrap();
    assert!(
        Model::load(&model_file)
            .unwrap_err()
            .to_string()
            .contains("model version 99")
    );
    std::fs::write(&model_file, "{}").unwrap();
    assert!(
        Model::load(&model_file)
            .unwrap_err()
            .to_string()
            .contains("not a model file")
    );
    // A model whose fields are out of range is refused, naming the field.
    let broken: [(&str, fn(&mut Model)); 5] = [
        ("scaler.scale", |m| m.scaler.scale[0] = 0.0),
        ("scaler.scale", |m| m.scaler.scale[1] = -2.0),
        ("svc.gamma", |m| m.svc.gamma = -1.0),
        ("spec.fs", |m| m.spec.fs = 1.6e302),
        ("svc.machines", |m| {
            m.svc.machines[0].2.support[0]
                .pop()
                .map(|_| ())
                .unwrap_or(())
        }),
    ];
    for (field, breaks) in broken {
        let mut m = model.clone();
        breaks(&mut m);
        m.save(&model_file).unwrap();
        let e = Model::load(&model_file).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped EEG configs read their model from `target/models/`, which a fresh checkout
/// does not have: saving makes the missing folders, leaves no temporary file beside the
/// model, and the model loads back.
#[test]
fn saves_into_a_folder_that_does_not_exist() {
    let files = crate::synthetic::write_runs("model-fresh-dir", 1, 6, 51);
    let root = files[0].parent().expect("the run's folder").to_path_buf();
    let dir = root.join("target").join("models");
    assert!(!dir.exists());
    let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
    let o = TrainOptions {
        spec: FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        },
        c_grid: vec![1.0],
        select: false,
        nested: false,
        adaptation: Adaptation::Global,
        grouping: None,
    };
    let (m, _) = train_opts(&paths, &o, &mut |_| {}).unwrap();
    let f = dir.join("m.json");
    m.save(&f).unwrap();
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["m.json"], "only the model, no temporary file");
    assert_eq!(Model::load(&f).unwrap().selected, m.selected);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn grouped_folds_keep_trials_together_and_balance() {
    let trial: Vec<usize> = (0..100).map(|i| i / 7).collect();
    let f = grouped_folds(&trial, 5);
    for w in trial.windows(2).zip(f.windows(2)) {
        if w.0[0] == w.0[1] {
            assert_eq!(w.1[0], w.1[1]);
        }
    }
    let sizes: Vec<usize> = (0..5)
        .map(|k| f.iter().filter(|&&x| x == k).count())
        .collect();
    assert!(
        sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 7,
        "{sizes:?}"
    );
}

#[test]
fn folds_are_by_run_with_two_runs_or_more() {
    let run = [3, 3, 7, 7, 7, 3];
    let trial = [0, 0, 1, 2, 2, 3];
    let (f, g) = folds_of(&run, &trial, 5);
    assert_eq!(g, Grouping::Runs);
    assert_eq!(f, vec![0, 0, 1, 1, 1, 0]);
    // One run: trial-grouped folds.
    let (f, g) = folds_of(&[0; 6], &trial, 2);
    assert_eq!(g, Grouping::Trials);
    assert_eq!(f[0], f[1]);
    assert_eq!(f[3], f[4]);
}

/// A per-run model: the offline prediction of a recording (each run standardised in window
/// order) equals the online path's window by window, and the model file keeps the
/// adaptation; a run whose EEG is scaled by a constant gain (log-power shifted) is
/// classified as well as the unscaled one by the adaptive model, while the global one drops
/// (negative control).
#[test]
fn per_run_standardisation_follows_a_shifted_run() {
    let files = crate::synthetic::write_runs("model-adapt", 2, 12, 40);
    let dir = files[0].parent().expect("the runs\' folder").to_path_buf();
    let spec = FeatureSpec {
        step: 64,
        ..FeatureSpec::default()
    };
    let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
    let d = load(&paths, &spec).unwrap();
    let o = |adaptation| TrainOptions {
        spec,
        c_grid: vec![1.0],
        select: false,
        nested: false,
        adaptation,
        grouping: None,
    };
    let train: Vec<usize> = (0..d.x.len()).filter(|&i| d.run[i] == 0).collect();
    let test: Vec<usize> = (0..d.x.len()).filter(|&i| d.run[i] == 1).collect();
    let (dtr, dte) = (subset(&d, &train), subset(&d, &test));
    let adaptive = Adaptation::PerRun { tau_s: 10.0 };
    let (m, _) = train_on(&dtr, &o(adaptive), &paths[..1], &mut |_| {}).unwrap();
    assert_eq!(m.adaptation, adaptive);
    let back = {
        let f = dir.join("m.json");
        m.save(&f).unwrap();
        Model::load(&f).unwrap()
    };
    let (a, b) = (
        back.adapt_init.as_ref().unwrap(),
        m.adapt_init.as_ref().unwrap(),
    );
    for (x, y) in a.mean.iter().chain(&a.var).zip(b.mean.iter().chain(&b.var)) {
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} {y}");
    }
    // Offline = the session fed window by window.
    let offline = predict(&back, &dte);
    let mut s = back.session();
    let online: Vec<i8> = (0..dte.x.len())
        .map(|i| {
            back.classify_in(&mut s, &dte.x[i], dte.start[i] as u64)
                .unwrap()
                .0
        })
        .collect();
    assert_eq!(offline, online);
    // A gain of 3 on every channel adds log10(9) to every log-power feature.
    let mut shifted = dte.clone();
    for r in &mut shifted.x {
        for v in r.iter_mut() {
            *v += 9f64.log10();
        }
    }
    // Scored after the running statistics have settled (three time constants).
    let acc = |m: &Model, d: &Dataset| {
        let p = predict(m, d);
        let late: Vec<usize> = (0..d.y.len())
            .filter(|&i| d.start[i] as f64 >= 3.0 * 10.0 * spec.fs)
            .collect();
        let (y, p): (Vec<i8>, Vec<i8>) = late.iter().map(|&i| (d.y[i], p[i])).unzip();
        scores(&y, &p)[0].accuracy
    };
    let (g, _) = train_on(&dtr, &o(Adaptation::Global), &paths[..1], &mut |_| {}).unwrap();
    let (a_plain, a_shift) = (acc(&back, &dte), acc(&back, &shifted));
    let (g_plain, g_shift) = (acc(&g, &dte), acc(&g, &shifted));
    assert!(a_plain >= 0.7 && g_plain >= 0.7, "{a_plain} {g_plain}");
    assert!(a_shift >= a_plain - 0.1, "adaptive: {a_plain} -> {a_shift}");
    assert!(g_shift < g_plain - 0.2, "global: {g_plain} -> {g_shift}");
    let _ = std::fs::remove_dir_all(&dir);
}
