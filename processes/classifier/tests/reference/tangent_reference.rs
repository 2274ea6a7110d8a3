//! The tangent-space feature families against pyRiemann and scikit-learn on real S001 windows
//! (tests/golden/tangent_s001.json from tools/reference/held_out_tangent.py): the band-pass
//! taps, the tangent vectors (plain and re-centred at the run's running Riemannian mean) of
//! windows of S001R04, and the held-out runs of the `tangent`, `tangent-adaptive`, `riemann`
//! and `riemann-adaptive` methods (R04 <-> R08, windows every 400 ms to keep the test short).

use stack_classifier::bandpass::{TAPS, firwin_bandpass};
use stack_classifier::features::{Family, FeatureSpec};
use stack_classifier::held_out::Method;
use stack_classifier::model::load;

fn golden() -> stack_golden::tangent::Golden {
    stack_golden::load("tangent_s001.json")
}

fn spec(g: &stack_golden::tangent::Golden) -> FeatureSpec {
    spec_of(g, Family::Tangent)
}

fn spec_of(g: &stack_golden::tangent::Golden, family: Family) -> FeatureSpec {
    FeatureSpec {
        step: g.step,
        family,
        ..FeatureSpec::default()
    }
}

#[test]
fn band_pass_taps_match_scipy_firwin() {
    let g = golden();
    let h = firwin_bandpass(TAPS, g.band_hz[0], g.band_hz[1], 160.0).unwrap();
    assert_eq!(h.len(), g.taps.len());
    for (k, (a, b)) in h.iter().zip(&g.taps).enumerate() {
        assert!((a - b).abs() < 1e-15, "tap {k}: Rust {a}, scipy {b}");
    }
}

/// Every golden window's tangent vector (band-pass, covariance, matrix log, upper) agrees
/// with pyRiemann's to 1e-9 relative; the Welch features of the same window are a different
/// vector (the family is really switched).
#[test]
fn tangent_vectors_match_pyriemann() {
    let g = golden();
    let f = stack_golden::eeg_dir().join(format!("{}.edf", g.windows.run));
    let d = load(&[f.as_path()], &spec(&g)).unwrap();
    let welch = load(
        &[f.as_path()],
        &FeatureSpec {
            step: g.step,
            ..FeatureSpec::default()
        },
    )
    .unwrap();
    for ((start, label), want) in g
        .windows
        .starts
        .iter()
        .zip(&g.windows.labels)
        .zip(&g.windows.features)
    {
        let (i, got) = window_matches(&d, *start, want, 1e-9);
        assert_eq!(d.y[i], *label);
        assert_eq!(got.len(), 91);
        assert_eq!(welch.x[i].len(), 156);
    }
}

/// The window of `d` starting at `start`: its features agree with `want` to `rel` of the
/// largest (or 1e-12); returns its index and features.
fn window_matches<'a>(
    d: &'a stack_classifier::model::Dataset,
    start: usize,
    want: &[f64],
    rel: f64,
) -> (usize, &'a [f64]) {
    let i = d
        .start
        .iter()
        .position(|&s| s == start)
        .unwrap_or_else(|| panic!("no window at sample {start}"));
    let got = &d.x[i];
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
    for (k, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= rel * scale,
            "window {start}, feature {k}: Rust {a}, pyRiemann {b}"
        );
    }
    (i, got)
}

/// Every golden window's re-centred tangent vector (the riemann family: the run's running
/// Riemannian mean over the 400 ms grid, then the window whitened by it) agrees with the
/// script's pyRiemann computation to 1e-8 relative; the plain tangent vector of the same window
/// is another (the re-centring is really applied).
#[test]
fn riemann_vectors_match_pyriemann() {
    let g = golden();
    let f = stack_golden::eeg_dir().join(format!("{}.edf", g.windows.run));
    let d = load(&[f.as_path()], &spec_of(&g, Family::Riemann)).unwrap();
    for ((start, want), plain) in g
        .windows
        .starts
        .iter()
        .zip(&g.windows.riemann_features)
        .zip(&g.windows.features)
    {
        let (_, got) = window_matches(&d, *start, want, 1e-8);
        if *start > 0 {
            let off = got
                .iter()
                .zip(plain)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                off > 0.1,
                "window {start}: as the plain tangent vector ({off})"
            );
        }
    }
}

/// Held-out runs of the tangent and riemann methods: accuracy and balanced accuracy of every task as
/// pyRiemann + scikit-learn's on the same split, to within one window of the scored ones
/// (features agree to ~1e-12, so a window on the SVM's boundary may fall either way): those of
/// the 3-class decision and those of the SVCs trained for left/right and rest/task alone.
/// On the left/right runs 4 and 8 (tests/golden/tangent_s001.json) and the fists/feet runs 6,
/// 10, 14 (tangent_fists_feet.json).
#[test]
fn tangent_held_out_runs_match_pyriemann_and_scikit_learn() {
    tangent_held_out_matches(golden(), &["S001R04.edf", "S001R08.edf"]);
    tangent_held_out_matches(
        stack_golden::load("tangent_fists_feet.json"),
        &["S001R06.edf", "S001R10.edf", "S001R14.edf"],
    );
}

fn tangent_held_out_matches(g: stack_golden::tangent::Golden, runs: &[&str]) {
    let splits = crate::common::held_out_splits(
        runs,
        &[
            Method::Tangent,
            Method::TangentAdaptive,
            Method::Riemann,
            Method::RiemannAdaptive,
        ],
        spec(&g),
    );
    assert_eq!(splits.len(), g.splits.len());
    for want in &g.splits {
        let got = splits
            .iter()
            .find(|s| s.method.name() == want.method && crate::common::stem(&s.test) == want.test)
            .unwrap_or_else(|| panic!("no split {} {}", want.method, want.test));
        assert_eq!(got.electrodes.len(), 13);
        crate::common::assert_split_matches(
            got,
            &format!("{} {}", want.method, want.test),
            &want.train,
            &want.reports,
            &want.per_task,
            |r, w| {
                let tol = 1.0 / w.n_windows as f64 + 1e-12;
                let min_count = *w.counts.iter().min().unwrap() as f64;
                (r.accuracy - w.accuracy).abs() <= tol
                    && (r.balanced_accuracy - w.balanced_accuracy).abs() <= 1.0 / min_count + 1e-12
            },
        );
    }
}
