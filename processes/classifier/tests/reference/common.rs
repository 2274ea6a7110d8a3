//! What the held-out golden tests share: the runs' paths, a split's match in a reference golden,
//! and the comparison of their reports.

use stack_classifier::cv::Report;
use stack_classifier::features::FeatureSpec;
use stack_classifier::held_out::{Method, Split, held_out};
use stack_golden::held_out::Report as Want;
use std::path::{Path, PathBuf};

/// The EEG files `runs` (names in the repository's S001 folder).
pub fn eeg_files(runs: &[&str]) -> Vec<PathBuf> {
    let dir = stack_golden::eeg_dir();
    runs.iter().map(|r| dir.join(r)).collect()
}

/// The held-out splits, with the per-task decisions, of the EEG files `runs` by `methods` on
/// features `spec`.
pub fn held_out_splits(runs: &[&str], methods: &[Method], spec: FeatureSpec) -> Vec<Split> {
    let files = eeg_files(runs);
    let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
    held_out(&paths, methods, spec, true, &mut |_| {}).unwrap()
}

/// A path's file stem, as the goldens name runs.
pub fn stem(p: &str) -> String {
    Path::new(p)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .to_string()
}

/// `got` against the reference's split `what` (training runs `train`; the 3-class decision's
/// `reports`, then the `per_task` ones): the same training runs, windows and class counts, and
/// every accuracy and balanced accuracy `close` to the reference's.
pub fn assert_split_matches(
    got: &Split,
    what: &str,
    train: &[String],
    reports: &[Want],
    per_task: &[Want],
    close: impl Fn(&Report, &Want) -> bool,
) {
    assert_eq!(got.train.iter().map(|t| stem(t)).collect::<Vec<_>>(), train);
    assert_eq!(
        (got.reports.len(), got.per_task.len()),
        (reports.len(), per_task.len())
    );
    for (r, w) in got
        .reports
        .iter()
        .zip(reports)
        .chain(got.per_task.iter().zip(per_task))
    {
        assert_eq!(r.n_windows, w.n_windows, "{what} {}", w.task);
        assert_eq!(r.counts, w.counts, "{what} {}", w.task);
        assert!(
            close(r, w),
            "{what} {}: Rust {} / {}, reference {} / {}",
            w.task,
            r.accuracy,
            r.balanced_accuracy,
            w.accuracy,
            w.balanced_accuracy
        );
    }
}
