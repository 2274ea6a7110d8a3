//! The classifier against scikit-learn on real EEG (PhysioNet EEGMMIDB S001, runs 4 and 8, motor
//! imagery): tests/golden/bmi_reference.json from tools/reference/make_bmi_reference.py, which uses
//! pyedflib, scipy.signal.welch, StandardScaler and SVC(C = 1, gamma = 'scale') with GroupKFold.
//! Same windows, same features, same folds: the figures must agree.

use stack_classifier::cv::{Task, cross_validate};
use stack_classifier::edf::EdfFile;
use stack_classifier::features::{Extractor, FeatureSpec, Standardizer, channels, windows};
use stack_classifier::kernel_table::KernelTable;
use stack_classifier::svm::{Svc, gamma_scale};
use stack_golden::bmi::Golden;

struct Data {
    x: Vec<Vec<f64>>,
    y: Vec<i8>,
    trial: Vec<usize>,
    start: Vec<usize>,
}

fn data() -> Data {
    let dir = stack_golden::eeg_dir();
    let spec = FeatureSpec::default();
    let ex = Extractor::new(spec).unwrap();
    let mut d = Data {
        x: vec![],
        y: vec![],
        trial: vec![],
        start: vec![],
    };
    let mut trial_base = 0;
    for run in ["S001R04.edf", "S001R08.edf"] {
        let f = EdfFile::read(&dir.join(run)).unwrap();
        let ch = channels(&f).unwrap();
        for w in windows(&f.annotations, &spec, ch[0].len()) {
            d.x.push(ex.features(&ch, w.start).unwrap());
            d.y.push(w.label);
            d.trial.push(trial_base + w.trial);
            d.start.push(w.start);
        }
        trial_base += f.annotations.len();
    }
    d
}

fn golden() -> Golden {
    stack_golden::load("bmi_reference.json")
}

#[test]
fn windows_and_features_match_scipy() {
    let (g, d) = (golden(), data());
    assert_eq!(d.x.len(), g.windows.n);
    assert_eq!(d.y, g.windows.label);
    assert_eq!(d.trial, g.windows.trial);
    assert_eq!(d.start, g.windows.start_sample);
    for (k, want) in &g.feature_rows {
        let got = &d.x[k.parse::<usize>().unwrap()];
        for (a, b) in got.iter().zip(want) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "window {k}: {a} vs {b}"
            );
        }
    }
}

/// Fold 0 of the 3-class task: the scaler and gamma equal scikit-learn's, the one-vs-one decision
/// values agree to LIBSVM's stopping tolerance, the predictions (almost) all agree.
#[test]
fn svm_matches_sklearn_on_one_fold() {
    let (g, d) = (golden(), data());
    let f = &g.three_class_fold0;
    let raw: Vec<Vec<f64>> = f.train_windows.iter().map(|&i| d.x[i].clone()).collect();
    let scaler = Standardizer::fit(&raw);
    for (a, b) in scaler
        .mean
        .iter()
        .zip(&f.scaler_mean)
        .chain(scaler.scale.iter().zip(&f.scaler_scale))
    {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    }
    let xt: Vec<Vec<f64>> = raw.iter().map(|r| scaler.apply(r)).collect();
    let gamma = gamma_scale(&xt);
    assert!((gamma - f.gamma).abs() <= 1e-12 * f.gamma);
    let yt: Vec<i8> = f.train_windows.iter().map(|&i| d.y[i]).collect();
    let svc = Svc::train(&xt, &yt, 1.0, gamma).unwrap();
    // The online path's table (each support vector once) against the same golden values.
    let mut table = KernelTable::new(&svc, xt[0].len());
    let mut online = Vec::new();
    for (k, want) in f.decision_ovo_first40.iter().enumerate() {
        let z = scaler.apply(&d.x[f.test_windows[k]]);
        let got = svc.decisions(&z);
        table.decisions_into(&z, &mut online).unwrap();
        for ((a, o), b) in got.iter().zip(&online).zip(want) {
            assert!((a - b).abs() <= 5e-3, "test window {k}: {a} vs {b}");
            assert!((o - b).abs() <= 5e-3, "test window {k}, table: {o} vs {b}");
        }
    }
    let agree = f
        .test_windows
        .iter()
        .zip(&f.predictions)
        .filter(|(i, p)| svc.predict(&scaler.apply(&d.x[**i])) == **p)
        .count();
    assert!(
        agree as f64 >= 0.99 * f.predictions.len() as f64,
        "{agree} of {} predictions agree",
        f.predictions.len()
    );
}

/// The three tasks with the reference's trial-grouped folds: accuracy and balanced accuracy within
/// 0.03 of scikit-learn's (the noise of this protocol).
#[test]
fn cross_validation_matches_sklearn_figures() {
    let (g, d) = (golden(), data());
    for (name, task) in [
        ("three_class", Task::ThreeClass),
        ("left_right", Task::LeftRight),
        ("rest_task", Task::RestTask),
    ] {
        let t = &g.tasks[name];
        let mut fold = vec![usize::MAX; d.x.len()];
        for (&w, &f) in t.windows.iter().zip(&t.fold_of_window) {
            fold[w] = f;
        }
        // Windows outside the task keep usize::MAX and are dropped by the task's relabelling.
        let keep: Vec<usize> = (0..d.x.len()).filter(|&i| fold[i] != usize::MAX).collect();
        let x: Vec<Vec<f64>> = keep.iter().map(|&i| d.x[i].clone()).collect();
        let y: Vec<i8> = keep.iter().map(|&i| d.y[i]).collect();
        let fo: Vec<usize> = keep.iter().map(|&i| fold[i]).collect();
        let r = cross_validate(task, &x, &y, &fo, 1.0).unwrap();
        eprintln!(
            "{name}: accuracy {:.4} (sklearn {:.4}), balanced {:.4} (sklearn {:.4}), chance {:.4}",
            r.accuracy, t.accuracy, r.balanced_accuracy, t.balanced_accuracy, r.chance
        );
        assert!(
            (r.accuracy - t.accuracy).abs() <= 0.03,
            "{name}: {} vs {}",
            r.accuracy,
            t.accuracy
        );
        assert!(
            (r.balanced_accuracy - t.balanced_accuracy).abs() <= 0.03,
            "{name}"
        );
    }
}

/// The held-out-run evaluation's plain method (C = 1, all 156 features, one scaler) against
/// scikit-learn's SVC on the same split (tests/golden/held_out_runs.json and
/// held_out_fists_feet.json from tools/reference/held_out_runs.py): trained on one imagery run
/// and scored on the other (left/right runs 4 and 8), or on two and scored on the third (the
/// fists/feet runs 6, 10, 14), every task's accuracy and balanced accuracy agree, those of the
/// 3-class decision and those of the SVCs trained for each task alone.
#[test]
fn plain_held_out_runs_match_scikit_learn() {
    plain_held_out_matches("held_out_runs.json", &["S001R04.edf", "S001R08.edf"]);
    plain_held_out_matches(
        "held_out_fists_feet.json",
        &["S001R06.edf", "S001R10.edf", "S001R14.edf"],
    );
}

fn plain_held_out_matches(golden: &str, runs: &[&str]) {
    use stack_classifier::held_out::Method;
    let g: stack_golden::held_out::Golden = stack_golden::load(golden);
    let splits = crate::common::held_out_splits(runs, &[Method::Plain], FeatureSpec::default());
    assert_eq!(splits.len(), g.splits.len());
    for want in &g.splits {
        let got = splits
            .iter()
            .find(|s| crate::common::stem(&s.test) == want.test)
            .unwrap_or_else(|| panic!("no split for {}", want.test));
        crate::common::assert_split_matches(
            got,
            &want.test,
            &want.train,
            &want.reports,
            &want.per_task,
            |r, w| {
                (r.accuracy - w.accuracy).abs() < 1e-12
                    && (r.balanced_accuracy - w.balanced_accuracy).abs() < 1e-12
            },
        );
    }
}
