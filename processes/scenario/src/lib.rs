//! The in-process scenario runner: the same cores as the process graph (plant, the mpc core with
//! its BMI latch and plan samples, DAC, scripted BMI), wired without IPC on a simulated clock. A 20 s manoeuvre runs far faster
//! than real time and is deterministic, so tests, parameter sweeps and figures use it; the
//! multi-process graph is for deployment and fault tests. Same code, two wirings.

pub mod arm_study;
pub mod closed_loop;
pub mod dac_study;
pub mod parallel;
pub mod robust_study;
mod runner;
pub use runner::wheelchair_wiring;
pub mod svg;
pub mod sweep;
pub mod sweep_figures;

use serde::Serialize;
use stack_classifier::debounce::DebounceSettings;
use stack_classifier::model::Model;
use stack_classifier::node::{ClassifierCore, ClassifierInputs, ClassifierNode, EegSourceNode};
use stack_classifier::online::OnlineClassifier;
use stack_classifier::script::Script;
use stack_classifier::source::EegStream;
use stack_config::WheelchairConfig;
use stack_ipc::BmiCommand;
use stack_ipc::WheelchairState;
use stack_ipc::node::{Node, Tick};
use stack_model::wheelchair::Y;
use stack_mpc::MpcError;

const NS: u64 = 1_000_000_000;

/// One sample of the trajectory (every MPC period).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TraceSample {
    /// Scenario time, s.
    pub t: f64,
    /// Plant state `[v, omega, x, y, theta]`.
    pub state: [f64; 5],
    /// Applied torques.
    pub u: [f64; 2],
    /// (v, omega) reference r_1 of this step.
    pub reference: [f64; 2],
}

/// The outcome of one simulated run; the keys it shares with `stack launch --summary-json` have
/// the same names and meaning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioReport {
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Collisions counted.
    pub collisions: u32,
    /// Smallest clearance to a visible obstacle, m (None if none became visible).
    pub min_clearance_m: Option<f64>,
    /// Evasions started.
    pub evasions: u32,
    /// Largest / smallest y reached, m.
    pub max_y_m: f64,
    /// Smallest y reached, m.
    pub min_y_m: f64,
    /// Final state `{v, omega, x, y, theta}`.
    pub final_state: WheelchairState,
    /// Tracking cost sum_k |x(k) - r(k)|_Q^2 over the MPC steps (seed 000 eq. 8's output term).
    pub tracking_cost: f64,
    /// Input cost sum_k |u(k)|_R^2 over the MPC steps.
    pub input_cost: f64,
    /// Largest |u_i| applied, N m.
    pub max_abs_input_nm: f64,
    /// MPC solves that failed.
    pub solve_failures: u32,
    /// DAC ticks per mode: normal, plan tail, safe stop, guard.
    pub dac_mode_ticks: [u64; 4],
    /// Guard interventions (stops that began).
    pub guard_stops: u64,
    /// Scenario time of the first guard intervention, s.
    pub guard_first_s: Option<f64>,
    /// Times the plant's watchdog began to brake.
    pub watchdog_brakes: u64,
    /// The evasions the MPC started or renewed.
    pub evasion_starts: Vec<EvasionStart>,
    /// The BMI's evasion commands (for the scripted source, every held sample).
    pub bmi_evasions: Vec<EvasionStart>,
    /// MPC intervals for which the DAC chose order m = 0, 1, 2.
    pub dac_order_counts: [u64; 3],
    /// Tracking cost at the output rate: the integral of |x(t) - r(t)|_Q^2 dt, with r(t) the
    /// current MPC step's reference r(k+1|k).
    pub tracking_cost_integral: f64,
    /// Total variation of the applied torques, sum over ticks and wheels of |u(t) - u(t - dt)|, N m.
    pub input_total_variation_nm: f64,
    /// Largest |du/dt| of a wheel torque, N m/s.
    pub peak_input_rate_nmps: f64,
    /// Largest |d^2 v / dt^2| of the chair (longitudinal jerk), m/s^3.
    pub peak_jerk_mps3: f64,
    /// Applied torques at every output tick (for figures; not serialised).
    #[serde(skip)]
    pub output: Vec<(f64, [f64; 2], u8)>,
    /// Trajectory, one sample per MPC period (empty unless requested).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TraceSample>,
}

/// Why the runner cannot build the BMI feed of a config; the message names the key.
#[derive(Debug, thiserror::Error)]
pub enum FeedError {
    /// `bmi.source = "lsl"`: a live stream exists only in the process graph.
    #[error(
        "bmi.source: expected \"scripted\" or \"eeg\" on the runner, found \"lsl\" (a live LSL stream runs only in the graph: stack launch)"
    )]
    Lsl,
    /// `bmi.source = "eeg"` without a `[bmi.eeg]` table.
    #[error("bmi.eeg: required for source = \"eeg\"")]
    NoEeg,
    /// The classifier model `bmi.eeg.model` cannot be loaded.
    #[error("bmi.eeg.model: {0}")]
    Model(#[source] stack_classifier::model::ModelError),
    /// The online classifier does not accept the model or the settings.
    #[error(transparent)]
    Classifier(stack_classifier::features::FeatureError),
    /// The EEG recording of `bmi.eeg` cannot be streamed (the message names the key and the
    /// file).
    #[error(transparent)]
    Stream(stack_classifier::source::SourceError),
}

/// Where the runner's BMI commands come from: the classifier process's node, fed (with the EEG
/// source) by the EEG source process's core.
pub struct BmiFeed {
    /// The EEG source's node (None for the scripted source).
    source: Option<Box<EegSourceNode>>,
    /// The classifier's node.
    classifier: ClassifierNode,
}

impl BmiFeed {
    /// The feed of `cfg`'s `[bmi]` (loads the model and the recording of an EEG source; errors
    /// name the key and the file).
    pub fn from_config(cfg: &WheelchairConfig) -> Result<Self, FeedError> {
        let scripted = |s: Script| Self {
            source: None,
            classifier: ClassifierNode::new(ClassifierCore::Scripted(s), 0),
        };
        match (cfg.bmi.source, &cfg.bmi.eeg) {
            (stack_config::BmiSource::Scripted, _) => {
                Ok(scripted(Script::new(cfg.bmi.script.clone())))
            }
            (stack_config::BmiSource::Lsl, _) => Err(FeedError::Lsl),
            (stack_config::BmiSource::Eeg, None) => Err(FeedError::NoEeg),
            (stack_config::BmiSource::Eeg, Some(eeg)) => {
                let model =
                    Model::load(std::path::Path::new(&eeg.model)).map_err(FeedError::Model)?;
                let debounce = DebounceSettings {
                    hold_s: eeg.hold_ms * 1e-3,
                    threshold: eeg.threshold,
                    refractory_s: eeg.refractory_ms * 1e-3,
                };
                let classifier = OnlineClassifier::new(model, debounce, eeg.stale_ms * 1e-3)
                    .map_err(FeedError::Classifier)?;
                let stream = EegStream::new(Some(eeg), &cfg.world).map_err(FeedError::Stream)?;
                Ok(Self {
                    source: Some(Box::new(EegSourceNode::new(
                        stream,
                        eeg.source_stops_after_s,
                        0,
                    ))),
                    classifier: ClassifierNode::new(
                        ClassifierCore::Online(Box::new(classifier)),
                        0,
                    ),
                })
            }
        }
    }

    /// The command at simulated time `now_ns`: the chunk the EEG source sends now, then the
    /// classifier's step.
    fn command(&mut self, now_ns: u64, period_s: f64) -> BmiCommand {
        let tick = Tick::at(now_ns, period_s);
        let mut inputs = ClassifierInputs::default();
        if let Some(source) = self.source.as_mut() {
            inputs.chunks.extend(source.step((), tick));
        }
        self.classifier.step(inputs, tick).command
    }
}

impl ScenarioReport {
    /// The report of a run of `duration_s` from the plant `state`, before any step.
    fn start(duration_s: f64, state: &[f64; 5]) -> Self {
        Self {
            duration_s,
            collisions: 0,
            min_clearance_m: None,
            evasions: 0,
            max_y_m: state[Y],
            min_y_m: state[Y],
            final_state: WheelchairState::from_array(state),
            tracking_cost: 0.0,
            input_cost: 0.0,
            max_abs_input_nm: 0.0,
            solve_failures: 0,
            dac_mode_ticks: [0; 4],
            guard_stops: 0,
            guard_first_s: None,
            watchdog_brakes: 0,
            evasion_starts: Vec::new(),
            bmi_evasions: Vec::new(),
            dac_order_counts: [0; 3],
            tracking_cost_integral: 0.0,
            input_total_variation_nm: 0.0,
            peak_input_rate_nmps: 0.0,
            peak_jerk_mps3: 0.0,
            output: Vec::new(),
            trace: Vec::new(),
        }
    }
}

/// An evasion the MPC started (or renewed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvasionStart {
    /// Scenario time, s.
    pub t_s: f64,
    /// +1 left, -1 right.
    pub side: i8,
}

/// Runs the graph of `cfg` for `duration_s` of simulated time with the BMI of its config.
pub fn run(
    cfg: &WheelchairConfig,
    duration_s: f64,
    keep_trace: bool,
) -> Result<ScenarioReport, MpcError> {
    let feed = BmiFeed::from_config(cfg).map_err(|e| MpcError::Setup(e.to_string()))?;
    run_with(cfg, feed, duration_s, keep_trace)
}

/// Wall time the runner spent in each part of its loop (for the runner bench: where the time
/// goes outside the MPC solve), s.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Phases {
    /// The BMI feed (script or EEG stream + classifier) and the mpc core's latch.
    pub bmi: f64,
    /// The mpc core around the solve: observe, job (references), finish, plan sample, DAC offer.
    pub mpc_core: f64,
    /// The controller's solve.
    pub solve: f64,
    /// The plant's range sensor and the guard's scan intake.
    pub scan: f64,
    /// The DAC behind the guard at its rate.
    pub dac: f64,
    /// The plant's RK4 step and contact check at its rate.
    pub plant: f64,
    /// The report's per-tick metrics (costs, variation, jerk).
    pub metrics: f64,
}

impl Phases {
    /// Their sum.
    pub fn total(&self) -> f64 {
        self.bmi + self.mpc_core + self.solve + self.scan + self.dac + self.plant + self.metrics
    }
}

/// A stopwatch that only reads the clock when profiling.
struct Stopwatch(Option<std::time::Instant>);

impl Stopwatch {
    /// Seconds since the last lap (0 when not profiling).
    fn lap(&mut self) -> f64 {
        match &mut self.0 {
            Some(t) => {
                let now = std::time::Instant::now();
                let d = (now - *t).as_secs_f64();
                *t = now;
                d
            }
            None => 0.0,
        }
    }
}

/// Runs the graph of `cfg` for `duration_s` of simulated time: the BMI feed's commands, the mpc
/// process's core (latch, references, controller, plan sample), the DAC's converter behind the
/// guard fed with the same plan samples and range scans, the simulated plant.
pub fn run_with(
    cfg: &WheelchairConfig,
    feed: BmiFeed,
    duration_s: f64,
    keep_trace: bool,
) -> Result<ScenarioReport, MpcError> {
    run_profiled(cfg, feed, duration_s, keep_trace, None)
}

/// [`run_with`], adding the wall time of each part of the loop to `phases` if given.
pub fn run_profiled(
    cfg: &WheelchairConfig,
    feed: BmiFeed,
    duration_s: f64,
    keep_trace: bool,
    phases: Option<&mut Phases>,
) -> Result<ScenarioReport, MpcError> {
    runner::Runner::new(cfg, feed, duration_s, keep_trace, phases.is_some())?.run(phases)
}

fn quad(w: &[Vec<f64>], e: &[f64; 2]) -> f64 {
    (0..2)
        .map(|i| (0..2).map(|j| e[i] * w[i][j] * e[j]).sum::<f64>())
        .sum()
}

#[cfg(test)]
mod tests;
