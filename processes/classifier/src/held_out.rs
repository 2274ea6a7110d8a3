//! The honest evaluation across runs: for every run of a set, train on the other runs and test
//! on it (the recording the model has never seen), for each training method; the figures a user
//! of a new session would get. `tools/reference/held_out_runs.py` computes scikit-learn's plain
//! SVC on the same windows, features and splits.

use crate::adapt::Adaptation;
use crate::cv::Report;
use crate::features::{Family, FeatureSpec};
use crate::model::{
    Grouping, TrainError, TrainOptions, TrainReport, held_out_tasks, load, predict, scores, subset,
    train_on,
};
use std::path::Path;

/// Why a held-out evaluation cannot run: the options (named as on the command line), a run out
/// of range, or a training that fails (naming the method and the held-out run).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HeldOutError {
    /// `--method` names no method.
    #[error(
        "--method: expected one of {expected}, found {found:?}",
        expected = Method::ALL.map(|m| m.name()).join(", ")
    )]
    UnknownMethod {
        /// The name given.
        found: String,
    },
    /// Fewer than two runs.
    #[error("--edf: expected at least two runs for a held-out evaluation")]
    TooFewRuns,
    /// No method.
    #[error("--method: expected at least one method")]
    NoMethod,
    /// The run to hold out is not one of the runs.
    #[error("held-out run: expected 0..{runs}, found {run}")]
    RunOutOfRange {
        /// The runs there are.
        runs: usize,
        /// The run asked for.
        run: usize,
    },
    /// A method's training (or its per-task models) on the other runs failed.
    #[error("{}: held out {test}: {source}", .method.name())]
    Train {
        /// The method trained.
        method: Method,
        /// The held-out run's file.
        test: String,
        /// Why.
        source: TrainError,
    },
    /// The runs' features cannot be computed.
    #[error(transparent)]
    Load(#[from] TrainError),
}

/// Time constant of the adaptive methods' running statistics, s.
pub const ADAPT_TAU_S: f64 = 30.0;

/// A training method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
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
    /// C = 1, the `riemann` features: each run's covariances re-centred at its running
    /// Riemannian mean ([`crate::recentre`]), one global scaler.
    Riemann,
    /// As `Riemann`, each run then standardised by its running statistics.
    RiemannAdaptive,
    /// One of [`Method::CANDIDATES`], chosen on the training runs only: the best 3-class
    /// accuracy of leave-one-run-out CV (trial-grouped 5-fold CV with one training run).
    Chosen,
}

impl Method {
    /// What [`Method::Chosen`] chooses from (ties: the earlier).
    pub const CANDIDATES: [Method; 6] = [
        Method::Plain,
        Method::PlainAdaptive,
        Method::Tangent,
        Method::TangentAdaptive,
        Method::Riemann,
        Method::RiemannAdaptive,
    ];

    /// Every method, in table order.
    pub const ALL: [Method; 10] = [
        Method::Plain,
        Method::PlainAdaptive,
        Method::SeedTrials,
        Method::SeedRuns,
        Method::AdaptiveRuns,
        Method::Tangent,
        Method::TangentAdaptive,
        Method::Riemann,
        Method::RiemannAdaptive,
        Method::Chosen,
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
            Method::Riemann => "riemann",
            Method::RiemannAdaptive => "riemann-adaptive",
            Method::Chosen => "chosen",
        }
    }

    /// The method named `s`.
    pub fn parse(s: &str) -> Result<Method, HeldOutError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| HeldOutError::UnknownMethod {
                found: s.to_string(),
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
            Method::Plain
            | Method::PlainAdaptive
            | Method::Tangent
            | Method::TangentAdaptive
            | Method::Riemann
            | Method::RiemannAdaptive
            | Method::Chosen => TrainOptions {
                c_grid: vec![1.0],
                select: false,
                adaptation: if matches!(self, Method::Plain | Method::Tangent | Method::Riemann) {
                    Adaptation::Global
                } else {
                    adaptive
                },
                ..base
            },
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
    /// The feature family the method trains on (`Chosen`: see [`Split::trained`]).
    pub fn family(self) -> Family {
        match self {
            Method::Tangent | Method::TangentAdaptive => Family::Tangent,
            Method::Riemann | Method::RiemannAdaptive => Family::Riemann,
            _ => Family::Welch,
        }
    }

    /// The methods that train for this one's split.
    fn trains(self) -> Vec<Method> {
        match self {
            Method::Chosen => Method::CANDIDATES.to_vec(),
            m => vec![m],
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
    /// The method that was trained (the choice of `chosen`, else `method`).
    pub trained: Method,
    /// 3-class CV accuracy on the training runs (leave one run out with two or more).
    pub cv_accuracy: f64,
    /// With `per_task`: left/right and rest/task by an SVM trained for each task alone
    /// ([`crate::model::held_out_tasks`]), else empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_task: Vec<Report>,
}

/// For every file: each method trained on the other files, tested on it; with `per_task`,
/// also left/right and rest/task by a model trained for each task alone. The splits one after
/// the other ([`Prepared::split`] runs one, e.g. on its own thread).
pub fn held_out(
    files: &[&Path],
    methods: &[Method],
    spec: FeatureSpec,
    per_task: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Split>, HeldOutError> {
    let p = Prepared::new(files, methods, spec, per_task, progress)?;
    let mut out = Vec::new();
    for test in 0..p.runs() {
        out.extend(p.split(test, progress)?);
    }
    Ok(out)
}

/// The features of every run, computed once for every split of a held-out evaluation.
pub struct Prepared {
    files: Vec<std::path::PathBuf>,
    methods: Vec<Method>,
    spec: FeatureSpec,
    per_task: bool,
    data: Vec<(Family, crate::model::Dataset)>,
}

impl Prepared {
    /// Reads the runs and computes each feature family the methods need.
    pub fn new(
        files: &[&Path],
        methods: &[Method],
        spec: FeatureSpec,
        per_task: bool,
        progress: &mut dyn FnMut(&str),
    ) -> Result<Prepared, HeldOutError> {
        if files.len() < 2 {
            return Err(HeldOutError::TooFewRuns);
        }
        if methods.is_empty() {
            return Err(HeldOutError::NoMethod);
        }
        let mut data: Vec<(Family, crate::model::Dataset)> = Vec::new();
        for f in [Family::Welch, Family::Tangent, Family::Riemann] {
            if methods
                .iter()
                .any(|m| m.trains().iter().any(|t| t.family() == f))
            {
                progress(&format!(
                    "computing {} features of {} runs",
                    f.name(),
                    files.len()
                ));
                data.push((f, load(files, &FeatureSpec { family: f, ..spec })?));
            }
        }
        Ok(Prepared {
            files: files.iter().map(|f| f.to_path_buf()).collect(),
            methods: methods.to_vec(),
            spec,
            per_task,
            data,
        })
    }

    /// Number of runs, each held out once.
    pub fn runs(&self) -> usize {
        self.files.len()
    }

    /// Run `test` held out: each method trained on the other runs, tested on it.
    pub fn split(
        &self,
        test: usize,
        progress: &mut dyn FnMut(&str),
    ) -> Result<Vec<Split>, HeldOutError> {
        let (files, methods, spec, per_task) =
            (&self.files, &self.methods, self.spec, self.per_task);
        let Some((_, d0)) = self.data.first() else {
            return Err(HeldOutError::NoMethod);
        };
        if test >= files.len() {
            return Err(HeldOutError::RunOutOfRange {
                runs: files.len(),
                run: test,
            });
        }
        let (n_windows, runs) = (d0.x.len(), &d0.run);
        let name = |r: usize| files[r].display().to_string();
        let failed = |method: Method| {
            move |source: TrainError| HeldOutError::Train {
                method,
                test: name(test),
                source,
            }
        };
        let mut out = Vec::new();
        let tr: Vec<usize> = (0..n_windows).filter(|&i| runs[i] != test).collect();
        let te: Vec<usize> = (0..n_windows).filter(|&i| runs[i] == test).collect();
        let train_files: Vec<&Path> = (0..files.len())
            .filter(|&r| r != test)
            .map(|r| files[r].as_path())
            .collect();
        // Each method trained once per split (`chosen` reuses its candidates' models).
        let mut trained: std::collections::HashMap<Method, (Vec<i8>, TrainReport, Vec<Report>)> =
            Default::default();
        for &m in methods.iter() {
            for t in m.trains() {
                if trained.contains_key(&t) {
                    continue;
                }
                progress(&format!("{}: held out {}", t.name(), name(test)));
                let Some((_, d)) = self.data.iter().find(|(f, _)| *f == t.family()) else {
                    continue;
                };
                // Both families have the same windows (the spec but the family), in one order.
                let (dtr, dte) = (subset(d, &tr), subset(d, &te));
                let (model, report) =
                    train_on(&dtr, &t.options(spec), &train_files, &mut |l| progress(l))
                        .map_err(failed(t))?;
                let tasks = if per_task {
                    progress(&format!(
                        "{}: held out {}: left/right and rest/task trained for each task",
                        t.name(),
                        name(test)
                    ));
                    held_out_tasks(d, &model, report.c, test).map_err(failed(t))?
                } else {
                    Vec::new()
                };
                trained.insert(t, (predict(&model, &dte), report, tasks));
            }
            // The best training-runs CV among what the method trains (ties: the earlier).
            let mut best: Option<(Method, f64)> = None;
            for t in m.trains() {
                let cv = trained
                    .get(&t)
                    .and_then(|(_, r, _)| r.cv_all_features.first())
                    .map_or(f64::NEG_INFINITY, |r| r.accuracy);
                if best.is_none_or(|(_, b)| cv > b) {
                    best = Some((t, cv));
                }
            }
            let Some((pick, cv_accuracy)) = best else {
                continue;
            };
            let Some((pred, report, tasks)) = trained.get(&pick) else {
                continue;
            };
            let (report, per_task) = (report.clone(), tasks.clone());
            let y: Vec<i8> = te.iter().map(|&i| d0.y[i]).collect();
            out.push(Split {
                trained: pick,
                cv_accuracy,
                method: m,
                train: train_files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect(),
                test: name(test),
                c: report.c,
                electrodes: report.selected_electrodes,
                reports: scores(&y, pred),
                per_task,
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cv::Task;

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
        let splits = held_out(&paths, &methods, spec, false, &mut |_| {}).unwrap();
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
        assert!(splits.iter().all(|s| s.per_task.is_empty()));
        // Per task: left/right scored on the task windows, rest/task on every window, as the
        // 3-class decision's per-task scores, each by its own model, above chance here.
        let alone = held_out(&paths, &[Method::PlainAdaptive], spec, true, &mut |_| {}).unwrap();
        assert_eq!(alone.len(), 2);
        for s in &alone {
            let tasks: Vec<Task> = s.per_task.iter().map(|r| r.task).collect();
            assert_eq!(tasks, [Task::LeftRight, Task::RestTask]);
            for (a, d) in s.per_task.iter().zip(&s.reports[1..]) {
                assert_eq!((a.n_windows, &a.counts), (d.n_windows, &d.counts));
                assert!(a.accuracy > a.chance, "{s:?}");
            }
        }
        assert!(held_out(&paths[..1], &methods, spec, false, &mut |_| {}).is_err());
        assert!(
            Method::parse("nope")
                .unwrap_err()
                .to_string()
                .contains("--method")
        );
        assert_eq!(Method::parse("seed-runs").unwrap(), Method::SeedRuns);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The splits run each on its own thread give the serial evaluation exactly (what `stack
    /// bmi eval --held-out` does on all cores); a run out of range is an error.
    #[test]
    fn splits_on_threads_equal_the_serial_evaluation() {
        let files = crate::synthetic::write_runs("held-out-threads", 3, 8, 60);
        let dir = files[0].parent().expect("the runs\' folder").to_path_buf();
        let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let methods = [Method::PlainAdaptive, Method::Riemann];
        let serial = held_out(&paths, &methods, spec, true, &mut |_| {}).unwrap();
        let p = Prepared::new(&paths, &methods, spec, true, &mut |_| {}).unwrap();
        let threaded: Vec<Split> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..p.runs())
                .map(|t| {
                    let p = &p;
                    s.spawn(move || p.split(t, &mut |_| {}).unwrap())
                })
                .collect();
            hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(serial.len(), 3 * methods.len());
        assert_eq!(
            serde_json::to_string(&serial).unwrap(),
            serde_json::to_string(&threaded).unwrap()
        );
        assert!(
            p.split(3, &mut |_| {})
                .unwrap_err()
                .to_string()
                .contains("held-out run")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `chosen` trains on the training runs only and reports exactly the candidate with the best
    /// training-runs CV: its held-out scores are that candidate's split's, and no candidate had a
    /// better CV.
    #[test]
    fn chosen_is_the_best_candidate_by_training_runs_cv() {
        let files = crate::synthetic::write_runs("held-out-chosen", 2, 16, 60);
        let dir = files[0].parent().expect("the runs\' folder").to_path_buf();
        let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let mut methods = Method::CANDIDATES.to_vec();
        methods.push(Method::Chosen);
        let splits = held_out(&paths, &methods, spec, false, &mut |_| {}).unwrap();
        assert_eq!(splits.len(), 2 * (Method::CANDIDATES.len() + 1));
        for c in splits.iter().filter(|s| s.method == Method::Chosen) {
            let same: Vec<&Split> = splits
                .iter()
                .filter(|s| s.test == c.test && s.method != Method::Chosen)
                .collect();
            assert!(Method::CANDIDATES.contains(&c.trained));
            let picked = same.iter().find(|s| s.method == c.trained).unwrap();
            assert_eq!(picked.cv_accuracy, c.cv_accuracy);
            for (a, b) in picked.reports.iter().zip(&c.reports) {
                assert_eq!(a.accuracy, b.accuracy);
            }
            assert!(same.iter().all(|s| s.cv_accuracy <= c.cv_accuracy));
            assert!(same.iter().any(|s| s.method.family() == Family::Tangent));
            assert!(same.iter().any(|s| s.method.family() == Family::Riemann));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
