//! The honest evaluation across runs: for every run of a set, train on the other runs and test
//! on it (the recording the model has never seen), for each training method; the figures a user
//! of a new session would get. `tools/reference/held_out_runs.py` computes scikit-learn's plain
//! SVC on the same windows, features and splits.

use crate::adapt::Adaptation;
use crate::cv::Report;
use crate::features::{Family, FeatureSpec};
use crate::model::{Grouping, TrainOptions, load, predict, scores, subset, train_on};
use std::path::Path;

/// Time constant of the adaptive methods' running statistics, s.
pub const ADAPT_TAU_S: f64 = 30.0;

/// A training method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// C = 1, all 156 features, one global scaler: scikit-learn's plain SVC.
    Plain,
    /// As `Plain`, each run standardised by its running statistics.
    PlainAdaptive,
    /// The seed's training as shipped before: C and electrodes by trial-grouped CV, global scaler.
    SeedTrials,
    /// C and electrodes by leave-one-run-out CV (trial-grouped with one training run).
    SeedRuns,
    /// As `SeedRuns`, each run standardised by its running statistics.
    AdaptiveRuns,
    /// C = 1, the tangent features of every electrode ([`crate::tangent`]), one global scaler.
    Tangent,
    /// As `Tangent`, each run re-centred and standardised by its running statistics.
    TangentAdaptive,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 7] = [
        Method::Plain,
        Method::PlainAdaptive,
        Method::SeedTrials,
        Method::SeedRuns,
        Method::AdaptiveRuns,
        Method::Tangent,
        Method::TangentAdaptive,
    ];

    /// The method's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Plain => "plain",
            Method::PlainAdaptive => "plain-adaptive",
            Method::SeedTrials => "seed-trials",
            Method::SeedRuns => "seed-runs",
            Method::AdaptiveRuns => "adaptive-runs",
            Method::Tangent => "tangent",
            Method::TangentAdaptive => "tangent-adaptive",
        }
    }

    /// The method named `s`.
    pub fn parse(s: &str) -> Result<Method, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!(
                    "--method: expected one of {}, found {s:?}",
                    Method::ALL.map(|m| m.name()).join(", ")
                )
            })
    }

    /// The training options of the method.
    pub fn options(self, spec: FeatureSpec) -> TrainOptions {
        let spec = FeatureSpec {
            family: self.family(),
            ..spec
        };
        let adaptive = Adaptation::PerRun { tau_s: ADAPT_TAU_S };
        let base = TrainOptions {
            spec,
            nested: false,
            ..TrainOptions::default()
        };
        match self {
            Method::Plain | Method::PlainAdaptive | Method::Tangent | Method::TangentAdaptive => {
                TrainOptions {
                    c_grid: vec![1.0],
                    select: false,
                    adaptation: if matches!(self, Method::Plain | Method::Tangent) {
                        Adaptation::Global
                    } else {
                        adaptive
                    },
                    ..base
                }
            }
            Method::SeedTrials => TrainOptions {
                grouping: Some(Grouping::Trials),
                ..base
            },
            Method::SeedRuns => base,
            Method::AdaptiveRuns => TrainOptions {
                adaptation: adaptive,
                ..base
            },
        }
    }
}

impl Method {
    /// The feature family the method trains on.
    pub fn family(self) -> Family {
        match self {
            Method::Tangent | Method::TangentAdaptive => Family::Tangent,
            _ => Family::Welch,
        }
    }
}

/// One held-out split of one method.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Split {
    /// Method.
    pub method: Method,
    /// Training runs.
    pub train: Vec<String>,
    /// The held-out run.
    pub test: String,
    /// Chosen C.
    pub c: f64,
    /// Electrodes kept.
    pub electrodes: Vec<String>,
    /// 3-class, left/right, rest/task on the held-out run.
    pub reports: Vec<Report>,
}

/// For every file: each method trained on the other files, tested on it.
pub fn held_out(
    files: &[&Path],
    methods: &[Method],
    spec: FeatureSpec,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Split>, String> {
    if files.len() < 2 {
        return Err("--edf: expected at least two runs for a held-out evaluation".into());
    }
    let mut data: Vec<(Family, crate::model::Dataset)> = Vec::new();
    for f in [Family::Welch, Family::Tangent] {
        if methods.iter().any(|m| m.family() == f) {
            progress(&format!(
                "computing {} features of {} runs",
                f.name(),
                files.len()
            ));
            data.push((f, load(files, &FeatureSpec { family: f, ..spec })?));
        }
    }
    let Some((_, d0)) = data.first() else {
        return Err("--method: expected at least one method".into());
    };
    let (n_windows, runs) = (d0.x.len(), d0.run.clone());
    let name = |r: usize| files[r].display().to_string();
    let mut out = Vec::new();
    for test in 0..files.len() {
        let tr: Vec<usize> = (0..n_windows).filter(|&i| runs[i] != test).collect();
        let te: Vec<usize> = (0..n_windows).filter(|&i| runs[i] == test).collect();
        let train_files: Vec<&Path> = (0..files.len())
            .filter(|&r| r != test)
            .map(|r| files[r])
            .collect();
        for &m in methods {
            progress(&format!("{}: held out {}", m.name(), name(test)));
            let Some((_, d)) = data.iter().find(|(f, _)| *f == m.family()) else {
                continue;
            };
            // Both families have the same windows (same spec but the family), in the same order.
            let (dtr, dte) = (subset(d, &tr), subset(d, &te));
            let (model, report) =
                train_on(&dtr, &m.options(spec), &train_files, &mut |l| progress(l))?;
            let pred = predict(&model, &dte);
            out.push(Split {
                method: m,
                train: train_files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect(),
                test: name(test),
                c: report.c,
                electrodes: report.selected_electrodes,
                reports: scores(&dte.y, &pred),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every run is held out once for every method, never in its own training set, and on
    /// synthetic runs the held-out accuracy is above chance; one run is a clear error.
    #[test]
    fn every_run_is_held_out_once_per_method() {
        let files = crate::synthetic::write_runs("held-out", 2, 10, 60);
        let dir = files[0].parent().expect("the runs\' folder").to_path_buf();
        let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let methods = [Method::Plain, Method::PlainAdaptive];
        let splits = held_out(&paths, &methods, spec, &mut |_| {}).unwrap();
        assert_eq!(splits.len(), 4);
        for s in &splits {
            assert_eq!(s.train.len(), 1);
            assert!(!s.train.contains(&s.test));
            assert_eq!(s.c, 1.0);
            assert_eq!(s.electrodes.len(), 13);
            assert_eq!(s.reports.len(), 3);
            assert!(s.reports[0].accuracy > s.reports[0].chance, "{s:?}");
            assert!(s.reports[2].accuracy > s.reports[2].chance, "{s:?}");
        }
        assert_eq!(
            splits.iter().filter(|s| s.test == splits[0].test).count(),
            2
        );
        assert!(held_out(&paths[..1], &methods, spec, &mut |_| {}).is_err());
        assert!(Method::parse("nope").unwrap_err().contains("--method"));
        assert_eq!(Method::parse("seed-runs").unwrap(), Method::SeedRuns);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
