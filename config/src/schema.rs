//! The typed schema of a graph file. Units are in the key names; every table rejects unknown keys.

use serde::{Deserialize, Serialize};
pub use stack_model::wheelchair::WheelchairParams;
use std::collections::BTreeMap;

/// A whole graph: which processes run, the model, the controller, the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairConfig {
    /// Name and scenario.
    pub graph: GraphSection,
    /// iceoryx2 isolation: instance prefix and root directory.
    pub ipc: IpcSection,
    /// The controller's nominal model of the wheelchair (seed 000 eq. 1, Table 1).
    pub model: WheelchairParams,
    /// The simulated plant: true parameters, chair geometry, watchdog.
    pub plant: PlantSection,
    /// Obstacles.
    #[serde(default)]
    pub world: WorldSection,
    /// Reference generation: path following and the half-oval evasion.
    pub reference: ReferenceSection,
    /// The MPC: controller choice, horizon, weights, limits.
    pub mpc: MpcSection,
    /// The DA converter: output rate, spline orders, safe stop.
    pub dac: DacSection,
    /// The guard on the actuator path: stops the chair before a sensed obstacle.
    #[serde(default)]
    pub guard: GuardSection,
    /// The BMI command source.
    pub bmi: BmiSection,
    /// Supervisor settings of the launcher.
    #[serde(default)]
    pub launcher: LauncherSection,
    /// Recording every topic to an MCAP file.
    #[serde(default)]
    pub recorder: RecorderSection,
    /// The processes of the graph, by name.
    pub processes: BTreeMap<String, ProcessSpec>,
    /// The ODrive driver and its simulated drive (the HIL graph, `config/wheelchair-hil.toml`).
    #[serde(default)]
    pub odrive: Option<crate::OdriveSection>,
}

/// `[graph]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSection {
    /// Human-readable name.
    pub name: String,
    /// Which physical scenario the graph runs.
    pub scenario: Scenario,
    /// Default run length of `stack launch` in s (absent: until Ctrl-C).
    #[serde(default)]
    pub duration_s: Option<f64>,
}

/// The scenario families of the seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Seed 000: the torque-driven BMI wheelchair.
    Wheelchair,
    /// Seed 001: the flexible two-axis robot (pivot and C-arc).
    FlexibleArm,
}

/// `[ipc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpcSection {
    /// Graph instance prefix of every service and shared-memory file (`[a-z0-9_]`, <= 24 chars).
    pub instance: String,
    /// iceoryx2 root directory for this graph's static files (absolute); absent: a private
    /// directory of the user (`$XDG_RUNTIME_DIR/stack-iceoryx2/` or `/tmp/stack-iceoryx2-<uid>/`).
    #[serde(default)]
    pub root: Option<String>,
}

/// `[plant]`: the simulated plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Integration and publication rate, Hz (RK4 step = 1 / rate).
    pub rate_hz: f64,
    /// The plant's true l, m (may differ from `model.half_track_m`).
    pub true_half_track_m: f64,
    /// The plant's true c (may differ from `model.friction`).
    pub true_friction: f64,
    /// The chair as a disc of this radius, m (collision geometry).
    pub chair_radius_m: f64,
    /// Initial pose [x m, y m, theta rad].
    pub initial_pose: [f64; 3],
    /// Actuator watchdog: no command for longer than this -> brake, ms.
    pub watchdog_ms: f64,
    /// false turns the watchdog off: the last accepted command is held however old it is (a
    /// negative control for the fault matrix; never in use).
    #[serde(default = "enabled")]
    pub watchdog_enabled: bool,
    /// Braking torque magnitude per wheel while the watchdog brakes, N m.
    pub brake_torque_nm: f64,
    /// Torque saturation of the motors, N m per wheel.
    pub torque_limit_nm: f64,
    /// The simulated range sensor (a planar scanner at the chair's centre).
    #[serde(default)]
    pub range_sensor: RangeSensorSection,
}

/// `[plant.range_sensor]`: the simulated planar range scanner, publishing `sensor/range`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSensorSection {
    /// Scans per second, Hz.
    pub rate_hz: f64,
    /// Beams per scan, spread evenly over the field of view.
    pub beams: usize,
    /// Field of view, degrees, centred straight ahead.
    pub fov_deg: f64,
    /// Range limit, m (farther: no echo).
    pub max_range_m: f64,
    /// Standard deviation of the range noise, m.
    pub noise_m: f64,
    /// Probability that a beam returns no echo.
    pub beam_dropout: f64,
    /// Probability that a whole scan is lost.
    pub scan_dropout: f64,
    /// Seed of the noise and dropout generator.
    pub seed: u64,
}

impl Default for RangeSensorSection {
    fn default() -> Self {
        Self {
            rate_hz: 40.0,
            beams: 271,
            fov_deg: 270.0,
            max_range_m: 8.0,
            noise_m: 0.01,
            beam_dropout: 0.01,
            scan_dropout: 0.0,
            seed: 1,
        }
    }
}

/// `[guard]`: the last link before the actuators, independent of the MPC and the BMI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuardSection {
    /// false turns the guard off (a negative control for tests; never in use).
    pub enabled: bool,
    /// The chair stops at least this far from any sensed obstacle, m.
    pub margin_m: f64,
    /// Time before braking takes effect (sensor age, transport, one tick), ms.
    pub reaction_ms: f64,
    /// Braking deceleration of v, m/s^2.
    pub decel_mps2: f64,
    /// Braking deceleration of omega, rad/s^2.
    pub yaw_decel_radps2: f64,
    /// No range scan for longer than this: stop, ms.
    pub range_stale_ms: f64,
    /// After a stop, the command is let through again only when holding it this long keeps the
    /// margin, s.
    pub release_lookahead_s: f64,
}

impl Default for GuardSection {
    fn default() -> Self {
        Self {
            enabled: true,
            margin_m: 0.2,
            reaction_ms: 60.0,
            decel_mps2: 1.0,
            yaw_decel_radps2: 2.0,
            range_stale_ms: 150.0,
            release_lookahead_s: 1.0,
        }
    }
}

/// `[world]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// Circular obstacles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

/// One circular obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre x, m.
    pub x_m: f64,
    /// Centre y, m.
    pub y_m: f64,
    /// Radius, m.
    pub radius_m: f64,
    /// Scenario time at which it appears, s (before, it does not exist).
    #[serde(default)]
    pub appear_at_s: f64,
    /// Which way the user means to evade it (the cue of the cued EEG replay); absent: left.
    #[serde(default)]
    pub intent: Side,
}

/// An evasion side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// Left (BMI class 1, motor imagery of the left fist, annotation T1).
    #[default]
    Left,
    /// Right (BMI class -1, the right fist, T2).
    Right,
}

impl Side {
    /// The BMI class of this side.
    pub fn class(self) -> i8 {
        match self {
            Self::Left => 1,
            Self::Right => -1,
        }
    }
}

/// `[reference]`: path following and the seed's half-oval evasion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    /// Cruise speed along the path, m/s.
    pub cruise_speed_mps: f64,
    /// Pure-pursuit look-ahead distance, m.
    pub lookahead_m: f64,
    /// Along-track length of the half-oval evasion, m.
    pub evasion_length_m: f64,
    /// Lateral radius of the half-oval for a signal value of 0, m.
    pub evasion_radius_min_m: f64,
    /// Lateral radius of the half-oval for a signal value of 1, m.
    pub evasion_radius_max_m: f64,
    /// Largest reference yaw rate, rad/s.
    pub max_yaw_rate_radps: f64,
}

/// Controller choice of the mpc process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Controller {
    /// Nominal MPC: a box-constrained QP on the nominal linear model, solved by a warm-started
    /// active-set method (Clarabel when that fails).
    Nominal,
    /// Minimax robust MPC (seed 000 §3-4) under a pre-stabilising output feedback, solved by the
    /// specialised barrier method: meets the 100 ms loop.
    MinimaxRt,
    /// Minimax robust MPC with a free causal disturbance-feedback policy: the reference
    /// formulation (slow beyond small horizons), solved by a barrier method specialised to its
    /// LMI, on Clarabel's PSD cone when that does not converge.
    MinimaxExact,
}

/// `[mpc.minimax]`: the uncertainty description of the minimax controllers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MinimaxSection {
    /// The box of l the controller must be robust to, m.
    pub half_track_range_m: [f64; 2],
    /// The box of c.
    pub friction_range: [f64; 2],
    /// Operating envelope for the disturbance bound: |v| <= this, m/s.
    pub envelope_v_mps: f64,
    /// Operating envelope: |omega| <= this, rad/s.
    pub envelope_omega_radps: f64,
    /// Factor on the derived disturbance bound (1 = the full, conservative bound).
    pub disturbance_scale: f64,
    /// Measurement noise bound per channel (v, omega): eta' P_eta eta <= 1 with
    /// P_eta = diag(1 / sigma^2).
    pub noise: [f64; 2],
    /// Seed 000 §7, optional: the measured state is only an estimate, the true one within
    /// e' P_e e <= 1 of it with P_e = diag(1 / sigma^2) for (v, omega). Absent: x(k) is exact.
    #[serde(default)]
    pub state_estimate: Option<[f64; 2]>,
    /// minimax-exact's guide weight eps in the loop's objective gamma + eps (|H (v - v_rt)|^2 +
    /// 1e-3 |H Mbar Gz S|^2), v_rt minimax-rt's plan of the step. Absent: 1e-6, a tie-break (the
    /// exact problem's worst-case-optimal plan). Near 1000 the plan is minimax-rt's, certified by
    /// the exact problem's smaller gamma (docs/studies/minimax.md). 1e-9..=1e3.
    #[serde(default)]
    pub exact_guide_weight: Option<f64>,
}

/// `[mpc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSection {
    /// Which controller.
    pub controller: Controller,
    /// Control rate, Hz (the plan period is 1 / rate).
    pub rate_hz: f64,
    /// Horizon N, in MPC periods (at most 20 with `controller = "minimax-exact"`, whose Newton
    /// matrix has side about 2 N^2).
    pub horizon: usize,
    /// Q: weight on the (v, omega) tracking error, 2x2 symmetric positive definite.
    pub q: Vec<Vec<f64>>,
    /// R: weight on the inputs (u_r, u_l), 2x2 symmetric positive definite.
    pub r: Vec<Vec<f64>>,
    /// Input bound |u_i| <= u_max, N m.
    pub u_max_nm: f64,
    /// A solve that takes longer than this is late, ms (default: the period).
    #[serde(default)]
    pub deadline_ms: Option<f64>,
    /// State older than this is stale -> stop plan, ms.
    pub state_stale_ms: f64,
    /// BMI command older than this is stale -> no evasion, stop plan, ms.
    pub bmi_stale_ms: f64,
    /// Uncertainty of the minimax controllers (required when one is selected).
    #[serde(default)]
    pub minimax: Option<MinimaxSection>,
}

/// `[dac]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DacSection {
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Spline orders the adaptive DAC may choose from (seed 000 §5): subset of {0, 1, 2}.
    pub orders: Vec<u8>,
    /// Sections d per interval (seed 000 eq. 29).
    pub sections: usize,
    /// What an interval's u(k) is for m >= 1: the plan's fresh sample, or the output's current
    /// value (continuous waveform).
    #[serde(default)]
    pub boundary: Boundary,
    /// State older than this is stale -> safe stop, ms.
    pub state_stale_ms: f64,
    /// Safe stop: commanded deceleration of v, m/s^2.
    pub safe_stop_decel_mps2: f64,
    /// Safe stop: commanded deceleration of omega, rad/s^2.
    pub safe_stop_yaw_decel_radps2: f64,
}

/// Interval boundary rule of the DAC for orders m >= 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Boundary {
    /// u(k) = the value the output has at the boundary: an interval entered with m >= 1 never
    /// jumps (the plan's revision of u(k) is smoothed over the interval).
    #[default]
    Continuous,
    /// u(k) = the plan's u(k|k) (seed 000 §5.1 literally: no added delay; a boundary may jump by
    /// the MPC's revision of u(k)).
    Fresh,
}

/// BMI command sources.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BmiSource {
    /// Commands at scripted times (seed 000 §6's experiments are scripted).
    Scripted,
    /// The EEG classifier: `bmi/eeg` from the EEG source, a trained model, debouncing.
    Eeg,
    /// The EEG classifier as `eeg`, the EEG source reading a Lab Streaming Layer stream
    /// (`[bmi.lsl]`: an amplifier's LSL outlet) instead of a recording.
    Lsl,
}

/// `[bmi.eeg]`: the EEG pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EegSection {
    /// Model file from `stack bmi train` (relative paths: from the working directory).
    pub model: String,
    /// EDF+ recording the EEG source replays in a loop; absent: the synthetic generator.
    #[serde(default)]
    pub recording: Option<String>,
    /// No EEG for longer than this: "no signal", never an evasion, ms.
    pub stale_ms: f64,
    /// Debounce: a decision must be stable this long, ms.
    pub hold_ms: f64,
    /// Debounce: with at least this probability.
    pub threshold: f64,
    /// Debounce: no new evasion within this time after one, ms.
    pub refractory_ms: f64,
    /// Fault injection: the source stops publishing (but keeps running) after this many s.
    #[serde(default)]
    pub source_stops_after_s: Option<f64>,
    /// How the recording is replayed: looped as it is, or cued by the scenario.
    #[serde(default)]
    pub replay: EegReplay,
    /// Cued replay: which imagery segment and rest background of the recording this run uses.
    #[serde(default)]
    pub trial: u32,
}

/// How the EEG source replays a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EegReplay {
    /// The recording as it is, looped.
    #[default]
    Loop,
    /// As a user would produce it in the scenario: rest (T0) while the path is clear, and from
    /// the moment an obstacle appears an imagery segment of its intended side (T1 left, T2 right).
    Cued,
}

/// `[bmi]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BmiSection {
    /// Where commands come from.
    pub source: BmiSource,
    /// Publication rate, Hz (seed: every 100 ms).
    pub rate_hz: f64,
    /// Scripted commands.
    #[serde(default)]
    pub script: Vec<ScriptedCommand>,
    /// The EEG pipeline (required when `source = "eeg"` or `"lsl"`).
    #[serde(default)]
    pub eeg: Option<EegSection>,
    /// The LSL stream the EEG source reads (required when `source = "lsl"`).
    #[serde(default)]
    pub lsl: Option<LslInletSection>,
    /// Publish every BMI decision as an LSL marker stream (optional, any EEG source).
    #[serde(default)]
    pub decisions_outlet: Option<LslOutletSection>,
}

/// `[bmi.lsl]`: the Lab Streaming Layer stream the EEG source reads (docs/operating/lsl.md).
/// The stream is found by name, by type, or both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LslInletSection {
    /// The stream's name (`StreamInfo.name`, e.g. "OpenBCI_EEG"); absent: any name.
    #[serde(default)]
    pub stream_name: Option<String>,
    /// The stream's content type (`StreamInfo.type`, e.g. "EEG"); absent: any type.
    #[serde(default)]
    pub stream_type: Option<String>,
    /// How long one resolve (discovery) waits for the stream before trying again, ms.
    pub resolve_timeout_ms: f64,
    /// No sample for this long: the stream has stalled; the source drops it and resolves it
    /// again, ms. (The classifier says "no signal" after its own `bmi.eeg.stale_ms`.)
    pub stall_ms: f64,
    /// Hosts queried directly as well as by multicast (LSL's `lab.KnownPeers`), for networks
    /// without multicast discovery; e.g. ["127.0.0.1"].
    #[serde(default)]
    pub known_peers: Vec<String>,
}

/// `[bmi.decisions_outlet]`: the classifier's decisions as an LSL marker stream (irregular rate,
/// one string channel, a JSON object per decision), recorded by LabRecorder beside the EEG.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LslOutletSection {
    /// The marker stream's name.
    pub name: String,
    /// Its source id (kept across restarts, so recorders and inlets find it again); absent:
    /// "stack-" + the name.
    #[serde(default)]
    pub source_id: Option<String>,
}

/// One scripted BMI command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedCommand {
    /// Scenario time at which it starts, s.
    pub at_s: f64,
    /// Class: 0 none, 1 left, -1 right.
    pub class: i8,
    /// Value in [0, 1] (sets the evasion radius).
    pub value: f64,
    /// How long it is held, s.
    pub hold_s: f64,
}

/// `[recorder]`: the launcher adds the process `recorder` (binary `stack-recorder`), which
/// writes every topic of the run to one MCAP file (docs/operating/recording.md).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecorderSection {
    /// Record this graph's runs.
    #[serde(default)]
    pub enabled: bool,
    /// The MCAP file (overwritten by each run; `stack launch --record` overrides it).
    #[serde(default)]
    pub path: Option<String>,
}

/// `[launcher]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LauncherSection {
    /// After SIGTERM, children get this long before SIGKILL, ms.
    pub stop_timeout_ms: f64,
    /// Status line interval, ms.
    pub status_interval_ms: f64,
    /// The processes the launcher starts read only samples sent by the graph (by the launcher
    /// and the processes it started): a command from any other process is refused and
    /// counted. `false` lets every process of the same user publish into the graph (a tool
    /// outside it, `stack replay` from another terminal), and so drive the robot.
    #[serde(default = "yes")]
    pub bind_origins: bool,
}

fn yes() -> bool {
    true
}

impl Default for LauncherSection {
    fn default() -> Self {
        Self {
            stop_timeout_ms: 2000.0,
            status_interval_ms: 1000.0,
            bind_origins: true,
        }
    }
}

/// Restart policy of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// A death stops the whole graph.
    Never,
    /// A non-zero exit or a signal restarts it, up to `max_restarts`, after `backoff_ms`.
    OnFailure,
}

/// `[processes.NAME]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Executable: a bare name is looked up beside `stack`, then on PATH.
    pub binary: String,
    /// Extra arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Most restarts before the graph stops.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Delay before a restart, ms (doubles with each restart).
    #[serde(default = "default_backoff_ms")]
    pub backoff_ms: f64,
    /// No heartbeat (stats sample) for longer than this: the process hangs, ms.
    #[serde(default = "default_hang_timeout_ms")]
    pub hang_timeout_ms: f64,
    /// No first heartbeat this long after the spawn: the process hangs while starting, ms (its
    /// start-up: loading models and controller files, bringing up a bus, is slower than a
    /// period; `hang_timeout_ms` applies from the first heartbeat on).
    #[serde(default = "default_startup_timeout_ms")]
    pub startup_timeout_ms: f64,
    /// What the launcher does with a hung process.
    #[serde(default)]
    pub on_hang: HangPolicy,
    /// Real-time settings of the process's loop thread (absent: none asked for).
    #[serde(default)]
    pub realtime: Option<crate::RealtimeSpec>,
}

/// What the launcher does with a process whose heartbeats stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HangPolicy {
    /// Report it and wait for it to resume.
    Wait,
    /// Kill it (SIGKILL); its restart policy then applies.
    #[default]
    Restart,
}

fn enabled() -> bool {
    true
}

fn default_max_restarts() -> u32 {
    3
}
fn default_backoff_ms() -> f64 {
    200.0
}
fn default_hang_timeout_ms() -> f64 {
    1000.0
}
fn default_startup_timeout_ms() -> f64 {
    10_000.0
}

impl MpcSection {
    /// The plan period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The solve's deadline, s (the period unless `deadline_ms` is set).
    pub fn deadline_s(&self) -> f64 {
        self.deadline_ms
            .map(|ms| ms * 1e-3)
            .unwrap_or_else(|| self.period_s())
    }
}

impl WheelchairConfig {
    /// The plan period of the MPC, s.
    pub fn mpc_period_s(&self) -> f64 {
        self.mpc.period_s()
    }

    /// The MPC deadline, s.
    pub fn mpc_deadline_s(&self) -> f64 {
        self.mpc.deadline_s()
    }

    /// Valid combinations that are known to work badly, one line each naming the keys (`stack
    /// check` and `stack launch` print them as warnings; the config still loads).
    pub fn advisories(&self) -> Vec<String> {
        let mut out = Vec::new();
        let interpolating = self.dac.orders.iter().any(|&m| m >= 1);
        if self.mpc.controller == Controller::MinimaxExact
            && self.dac.boundary == Boundary::Continuous
            && interpolating
        {
            out.push(
                "mpc.controller = \"minimax-exact\" with dac.boundary = \"continuous\": an interval of order >= 1 starts from the previous plan's u(k|k-1), so minimax-exact's u(k|k) (not consistent from step to step) is never applied and the chair may be stopped by the guard; use dac.boundary = \"fresh\"".into(),
            );
        }
        out
    }
}
