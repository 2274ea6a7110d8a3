//! The golden vectors of the independent references and their loader. Every JSON file beside
//! this crate was made by a committed script of `tools/reference/` (scipy, cvxpy, scikit-learn,
//! pyedflib, slycot); this crate is the one place their formats are written down, so every test
//! reads them alike. Test-only: a missing or malformed file panics with its path.

#![allow(non_snake_case)]

use nalgebra::DMatrix;
use serde::Deserialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The path of golden file `name` (in `tests/golden/`).
pub fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(name)
}

/// Golden file `name`, parsed as `T`.
pub fn load<T: DeserializeOwned>(name: &str) -> T {
    let p = path(name);
    let text =
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("golden {}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("golden {}: {e}", p.display()))
}

/// Golden file `name` as untyped JSON (the synthesis references, read by key).
pub fn json(name: &str) -> serde_json::Value {
    load(name)
}

/// The EEGMMIDB subject S001 recordings kept in the repository (`data/eegmmidb/S001`).
pub fn eeg_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/eegmmidb/S001")
}

/// A dense matrix from nested rows.
pub fn matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let (r, c) = (rows.len(), rows.first().map_or(0, Vec::len));
    DMatrix::from_fn(r, c, |i, j| rows[i][j])
}

/// A dense matrix from a JSON array of rows.
pub fn matrix_value(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = Vec::deserialize(v).expect("a matrix as rows");
    matrix(&rows)
}

/// `wheelchair_zoh.json` (make_golden.py: scipy.signal.cont2discrete).
pub mod wheelchair_zoh {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// Cases.
        pub cases: Vec<Case>,
    }
    /// One model and period.
    #[derive(Deserialize)]
    pub struct Case {
        /// Label.
        pub label: String,
        /// Physical parameters (absent: the matrices are given directly).
        pub params: Option<Params>,
        /// Period, s.
        pub dt: f64,
        /// Continuous A.
        pub Ac: Vec<Vec<f64>>,
        /// Continuous B.
        pub Bc: Vec<Vec<f64>>,
        /// Discrete A.
        pub Ad: Vec<Vec<f64>>,
        /// Discrete B.
        pub Bd: Vec<Vec<f64>>,
    }
    /// Seed 000 Table 1 parameters.
    #[derive(Deserialize)]
    pub struct Params {
        /// M.
        pub M: f64,
        /// I_w.
        pub Iw: f64,
        /// I_v.
        pub Iv: f64,
        /// r.
        pub r: f64,
        /// l.
        pub l: f64,
        /// c.
        pub c: f64,
    }
}

/// `nominal_mpc_qp.json` (make_golden.py: cvxpy with Clarabel, OSQP, an active-set solve).
pub mod nominal_qp {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// Cases.
        pub cases: Vec<Case>,
    }
    /// One QP.
    #[derive(Deserialize)]
    pub struct Case {
        /// Label.
        pub label: String,
        /// Horizon.
        pub N: usize,
        /// Input bound.
        pub umax: f64,
        /// Initial state.
        pub x0: Vec<f64>,
        /// References.
        pub r: Vec<Vec<f64>>,
        /// A.
        pub A: Vec<Vec<f64>>,
        /// B.
        pub B: Vec<Vec<f64>>,
        /// Q.
        pub Q: Vec<Vec<f64>>,
        /// R.
        pub R: Vec<Vec<f64>>,
        /// Optimal inputs.
        pub U: Vec<Vec<f64>>,
        /// Optimal cost.
        pub cost: f64,
        /// Whether an input bound is active.
        pub any_active: bool,
    }
}

/// `minimax_rt.json`, `minimax_rt_xest.json`, `minimax_exact.json` (make_minimax_*golden.py:
/// cvxpy with Clarabel, SCS and CVXOPT).
pub mod minimax {
    use super::*;

    /// The nominal model shared by the cases.
    #[derive(Deserialize)]
    pub struct Model {
        /// A.
        pub A: Vec<Vec<f64>>,
        /// B.
        pub B: Vec<Vec<f64>>,
        /// Q.
        pub Q: Vec<Vec<f64>>,
        /// R.
        pub R: Vec<Vec<f64>>,
        /// The LQR gain (minimax-rt files).
        #[serde(default)]
        pub K: Vec<Vec<f64>>,
    }
    /// A Newton-polished optimum.
    #[derive(Deserialize)]
    pub struct Polished {
        /// γ.
        pub gamma: f64,
        /// u(k|k).
        pub u0: Vec<f64>,
    }
    /// A minimax golden file: the model its cases share, and the cases.
    #[derive(Deserialize)]
    pub struct Cases<C> {
        /// Model.
        pub model: Model,
        /// Cases.
        pub cases: Vec<C>,
    }
    /// `minimax_rt.json`.
    pub type Rt = Cases<RtCase>;
    /// What every minimax case states: the problem's size, references and disturbance bounds.
    #[derive(Deserialize)]
    pub struct Problem {
        /// Label.
        pub label: String,
        /// Horizon.
        pub N: usize,
        /// Input bound.
        pub umax: f64,
        /// References.
        pub r: Vec<Vec<f64>>,
        /// P_w.
        pub Pw: Vec<Vec<f64>>,
        /// P_eta.
        pub Peta: Vec<Vec<f64>>,
        /// Whether an input bound is active at the optimum.
        pub any_active: bool,
    }
    /// The case types read their [`Problem`] fields directly (`case.label`).
    macro_rules! problem {
        ($($t:ty),*) => {$(
            impl std::ops::Deref for $t {
                type Target = Problem;
                fn deref(&self) -> &Problem {
                    &self.problem
                }
            }
        )*};
    }
    problem!(RtCase, XestCase, ExactCase);

    /// One minimax-rt case.
    #[derive(Deserialize)]
    pub struct RtCase {
        /// The problem.
        #[serde(flatten)]
        pub problem: Problem,
        /// Measured state.
        pub x0: Vec<f64>,
        /// Disturbance map G.
        pub G: Vec<Vec<f64>>,
        /// e0.
        pub e0: Vec<f64>,
        /// E_v.
        pub Ev: Vec<Vec<f64>>,
        /// Input tightening.
        pub t: Vec<Vec<f64>>,
        /// γ.
        pub gamma: f64,
        /// u(k|k).
        pub u0: Vec<f64>,
        /// Newton-polished optimum, where the solvers disagreed.
        pub polished: Option<Polished>,
    }
    /// `minimax_rt_xest.json`.
    pub type Xest = Cases<XestCase>;
    /// One case with the state-estimate ellipsoid.
    #[derive(Deserialize)]
    pub struct XestCase {
        /// The problem.
        #[serde(flatten)]
        pub problem: Problem,
        /// The state estimate.
        pub x0hat: Vec<f64>,
        /// P_e.
        pub Pe: Vec<Vec<f64>>,
        /// Disturbance map G.
        pub G: Vec<Vec<f64>>,
        /// Input tightening.
        pub t: Vec<Vec<f64>>,
        /// The optimum.
        pub polished: Polished,
        /// minimax-rt's γ on the same case without the ellipsoid.
        pub compare_rt: Option<CompareRt>,
    }
    /// The comparison with minimax-rt.
    #[derive(Deserialize)]
    pub struct CompareRt {
        /// γ of minimax-rt, polished.
        pub gamma_rt_polished: f64,
    }
    /// `minimax_exact.json`.
    pub type Exact = Cases<ExactCase>;
    /// One minimax-exact case.
    #[derive(Deserialize)]
    pub struct ExactCase {
        /// The problem.
        #[serde(flatten)]
        pub problem: Problem,
        /// Measured state.
        pub x0: Vec<f64>,
        /// G0.
        pub G0: Vec<Vec<f64>>,
        /// H.
        pub H: Vec<Vec<f64>>,
        /// G_zeta.
        pub Gzeta: Vec<Vec<f64>>,
        /// γ.
        pub gamma: f64,
        /// u(k|k).
        pub u0: Vec<f64>,
    }
}

/// `welch_scipy.json`: one 2 s window of S001R04 and scipy.signal.welch's output.
pub mod welch {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// Where the window comes from.
        pub source: Source,
        /// The 13 labels as in the EDF file.
        pub channel_labels_in_file: Vec<String>,
        /// The window's samples per channel, µV.
        pub samples_uV: Vec<Vec<f64>>,
        /// Welch's output for each parameter set.
        pub welch: Vec<Entry>,
    }
    /// The window's place in the recording.
    #[derive(Deserialize)]
    pub struct Source {
        /// First sample.
        pub start_sample: usize,
        /// Samples.
        pub n_samples: usize,
    }
    /// One parameter set.
    #[derive(Deserialize)]
    pub struct Entry {
        /// Parameters.
        pub params: Params,
        /// Segments averaged.
        pub n_segments: usize,
        /// Frequencies, Hz.
        pub freqs_hz: Vec<f64>,
        /// PSD per channel, µV²/Hz.
        pub pxx_uV2_per_Hz: Vec<Vec<f64>>,
        /// log10 2 Hz components per band.
        pub components_log10: BTreeMap<String, Vec<Vec<f64>>>,
    }
    /// Welch's parameters.
    #[derive(Deserialize)]
    pub struct Params {
        /// Sampling rate, Hz.
        pub fs: f64,
        /// Segment length.
        pub nperseg: usize,
        /// Overlap.
        pub noverlap: usize,
    }
}

/// `eegmmidb_s001.json` (make_edf_golden.py: pyedflib, cross-checked with mne and numpy).
pub mod edf {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// The 13 electrodes.
        pub electrodes: Vec<String>,
        /// Per recording.
        pub files: BTreeMap<String, File>,
    }
    /// One recording.
    #[derive(Deserialize)]
    pub struct File {
        /// Header.
        pub header: Header,
        /// Sample indices the values are given at.
        pub sample_indices: Vec<usize>,
        /// Samples per electrode.
        pub samples: BTreeMap<String, Samples>,
        /// Annotations.
        pub annotations: Vec<Annotation>,
    }
    /// The EDF+ header.
    #[derive(Deserialize)]
    pub struct Header {
        /// Patient field.
        pub patient: String,
        /// Recording field.
        pub recording: String,
        /// Start date.
        pub startdate: String,
        /// Start time.
        pub starttime: String,
        /// Header length, bytes.
        pub header_bytes: usize,
        /// Data records.
        pub n_records: usize,
        /// Reserved field (EDF+C).
        pub reserved: String,
        /// Signals.
        pub signals: Vec<Signal>,
    }
    /// One signal's header.
    #[derive(Deserialize)]
    pub struct Signal {
        /// Label.
        pub label: String,
        /// Physical dimension.
        pub physical_dimension: String,
        /// Physical minimum.
        pub physical_min: f64,
        /// Physical maximum.
        pub physical_max: f64,
        /// Digital minimum.
        pub digital_min: i32,
        /// Digital maximum.
        pub digital_max: i32,
        /// Prefilter.
        pub prefilter: String,
        /// Samples per record.
        pub samples_per_record: usize,
    }
    /// Samples of one electrode.
    #[derive(Deserialize)]
    pub struct Samples {
        /// Index among the signals.
        pub signal_index: usize,
        /// Samples in the recording.
        pub n_samples: usize,
        /// Values at `sample_indices`.
        pub values: Vec<f64>,
        /// Sum of all samples.
        pub sum: f64,
        /// Sum of squares.
        pub sum_sq: f64,
    }
    /// One TAL annotation.
    #[derive(Deserialize)]
    pub struct Annotation {
        /// Onset, s.
        pub onset_s: f64,
        /// Duration, s.
        pub duration_s: Option<f64>,
        /// Text.
        pub text: String,
    }
}

/// `bmi_reference.json` (make_bmi_reference.py: scipy + scikit-learn on S001 runs 4 + 8).
pub mod bmi {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// The windows.
        pub windows: Windows,
        /// Feature rows of a few windows.
        pub feature_rows: BTreeMap<String, Vec<f64>>,
        /// Per task.
        pub tasks: BTreeMap<String, TaskRef>,
        /// Fold 0 of the 3-class task in detail.
        pub three_class_fold0: Fold0,
    }
    /// The windows.
    #[derive(Deserialize)]
    pub struct Windows {
        /// Count.
        pub n: usize,
        /// Trial of each window.
        pub trial: Vec<usize>,
        /// Label of each window.
        pub label: Vec<i8>,
        /// First sample of each window.
        pub start_sample: Vec<usize>,
    }
    /// One task's cross-validation.
    #[derive(Deserialize)]
    pub struct TaskRef {
        /// Accuracy.
        pub accuracy: f64,
        /// Balanced accuracy.
        pub balanced_accuracy: f64,
        /// Windows of the task.
        pub windows: Vec<usize>,
        /// Fold of each window.
        pub fold_of_window: Vec<usize>,
    }
    /// Fold 0.
    #[derive(Deserialize)]
    pub struct Fold0 {
        /// Training windows.
        pub train_windows: Vec<usize>,
        /// Test windows.
        pub test_windows: Vec<usize>,
        /// Scaler mean.
        pub scaler_mean: Vec<f64>,
        /// Scaler scale.
        pub scaler_scale: Vec<f64>,
        /// RBF γ ('scale').
        pub gamma: f64,
        /// One-vs-one decision values of the first 40 test windows.
        pub decision_ovo_first40: Vec<Vec<f64>>,
        /// Predictions.
        pub predictions: Vec<i8>,
    }
}

/// `held_out_runs.json` and `held_out_fists_feet.json` (held_out_runs.py: scikit-learn's plain
/// SVC on S001's held-out runs: the left/right imagery runs 4 and 8, each trained on the other;
/// the fists/feet imagery runs 6, 10 and 14, each trained on the other two).
pub mod held_out {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// One per held-out run.
        pub splits: Vec<Split>,
    }
    /// One held-out run.
    #[derive(Deserialize)]
    pub struct Split {
        /// The held-out run (file stem).
        pub test: String,
        /// Training runs (file stems).
        pub train: Vec<String>,
        /// Training windows.
        pub n_train: usize,
        /// 3-class, left/right, rest/task on the held-out run.
        pub reports: Vec<Report>,
        /// Left/right and rest/task by an SVC trained for each task alone.
        pub per_task: Vec<Report>,
    }
    /// One task's score.
    #[derive(Deserialize)]
    pub struct Report {
        /// Task (snake case).
        pub task: String,
        /// Windows scored.
        pub n_windows: usize,
        /// Accuracy.
        pub accuracy: f64,
        /// Balanced accuracy.
        pub balanced_accuracy: f64,
        /// Windows per class, classes ascending.
        pub counts: Vec<usize>,
    }
}

/// tests/golden/tangent_s001.json and tangent_fists_feet.json (tools/reference/held_out_tangent.py):
/// the band-pass, a few windows' tangent vectors (plain and re-centred) by pyRiemann, and the
/// tangent and riemann methods' held-out splits (runs 4 and 8; runs 6, 10, 14).
pub mod tangent {
    use super::*;

    /// The file.
    #[derive(Deserialize)]
    pub struct Golden {
        /// Window step, samples.
        pub step: usize,
        /// `scipy.signal.firwin` taps.
        pub taps: Vec<f64>,
        /// Pass band, Hz.
        pub band_hz: [f64; 2],
        /// Windows of the first run.
        pub windows: Windows,
        /// One per method and held-out run.
        pub splits: Vec<Split>,
    }
    /// Windows and their tangent vectors.
    #[derive(Deserialize)]
    pub struct Windows {
        /// Run (file stem).
        pub run: String,
        /// First samples.
        pub starts: Vec<usize>,
        /// Labels.
        pub labels: Vec<i8>,
        /// `upper(log C)` per window.
        pub features: Vec<Vec<f64>>,
        /// The riemann family's: `upper(log(M^-1/2 C M^-1/2))`, M the run's running mean.
        pub riemann_features: Vec<Vec<f64>>,
    }
    /// One held-out run of one method.
    #[derive(Deserialize)]
    pub struct Split {
        /// `tangent`, `tangent-adaptive`, `riemann` or `riemann-adaptive`.
        pub method: String,
        /// The held-out run (file stem).
        pub test: String,
        /// Training runs (file stems).
        pub train: Vec<String>,
        /// 3-class, left/right, rest/task on the held-out run.
        pub reports: Vec<held_out::Report>,
        /// Left/right and rest/task by an SVC trained for each task alone.
        pub per_task: Vec<held_out::Report>,
    }
}
