//! The sample types on the wire. All are `#[repr(C)]`, `Copy`, fixed-size and self-contained
//! (no pointers), so iceoryx2 can hand them across processes without serialisation.
//!
//! Enumerations travel as plain integers and are decoded with `TryFrom`, so a corrupted or
//! foreign sample is an error for the receiver, never undefined behaviour or a panic. Every type
//! has a `check` that a receiver calls before trusting a sample (dimensions, finite numbers).

use iceoryx2::prelude::*;

/// Largest state dimension carried by [`PlantState`] and predicted states in [`MpcPlan`].
pub const MAX_STATE: usize = 16;
/// Largest input dimension carried by [`ActuatorCommand`] and [`MpcPlan`].
pub const MAX_INPUT: usize = 4;
/// Largest plan horizon (number of predicted inputs) in [`MpcPlan`].
pub const MAX_HORIZON: usize = 64;

/// The header every sample starts with.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct Header {
    /// Sequence number, counted by the publisher from 1.
    pub seq: u64,
    /// CLOCK_MONOTONIC stamp in ns when the content was valid (not when it was sent).
    pub stamp_ns: u64,
}

/// How far in the future a sample's stamp may be (clock reads of two processes, ns).
pub const FUTURE_TOLERANCE_NS: u64 = 5_000_000;

impl Header {
    /// Checks the stamp against the receiver's clock: not from the future (beyond
    /// [`FUTURE_TOLERANCE_NS`]) and not older than `max_age_ns`. A forged, replayed or stale
    /// sample is refused by the receiver and counted.
    pub fn check_stamp(
        &self,
        kind: &'static str,
        now_ns: u64,
        max_age_ns: u64,
    ) -> Result<(), SampleError> {
        if self.stamp_ns > now_ns.saturating_add(FUTURE_TOLERANCE_NS) {
            return Err(bad(
                kind,
                self.seq,
                "stamp_ns",
                format!(
                    "{:.3} ms in the future",
                    (self.stamp_ns - now_ns) as f64 * 1e-6
                ),
            ));
        }
        let age = now_ns.saturating_sub(self.stamp_ns);
        if age > max_age_ns {
            return Err(bad(
                kind,
                self.seq,
                "stamp_ns",
                format!(
                    "{:.1} ms old, expected at most {:.1} ms",
                    age as f64 * 1e-6,
                    max_age_ns as f64 * 1e-6
                ),
            ));
        }
        Ok(())
    }
}

/// A sample type with a [`Header`].
pub trait Stamped {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, mutable (the publisher fills it).
    fn header_mut(&mut self) -> &mut Header;
}

/// A sample failed its consistency check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{kind} sample seq {seq}: field `{field}`: {problem}")]
pub struct SampleError {
    /// The sample type.
    pub kind: &'static str,
    /// Its sequence number.
    pub seq: u64,
    /// The offending field.
    pub field: &'static str,
    /// What is wrong.
    pub problem: String,
}

pub(crate) fn bad(
    kind: &'static str,
    seq: u64,
    field: &'static str,
    problem: impl Into<String>,
) -> SampleError {
    SampleError {
        kind,
        seq,
        field,
        problem: problem.into(),
    }
}

fn check_finite(
    kind: &'static str,
    seq: u64,
    field: &'static str,
    values: &[f64],
) -> Result<(), SampleError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(bad(kind, seq, field, format!("entry {i} is {}", values[i]))),
    }
}

/// State of the plant, published by the plant process (simulation or real driver) every tick.
///
/// The meaning of `x` is fixed per scenario: for the wheelchair (seed 000, eqs. 1-2)
/// `x = [v, omega, x, y, theta]`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct PlantState {
    /// Header; the stamp is the instant the state was measured.
    pub header: Header,
    /// Number of valid entries of `x`.
    pub dim: u32,
    /// Collisions counted since the plant started (simulation only; 0 for drivers that cannot tell).
    pub collisions: u32,
    /// The state vector (first `dim` entries valid).
    pub x: [f64; MAX_STATE],
    /// Smallest clearance to any visible obstacle so far, m (`f64::INFINITY` if none yet).
    pub min_clearance_m: f64,
    /// Current clearance to the nearest visible obstacle, m.
    pub clearance_m: f64,
    /// 1 while the actuator watchdog brakes the plant.
    pub watchdog_braking: u8,
    /// 1 while the chair touches an obstacle.
    pub in_collision: u8,
    /// Padding, zero.
    pub _pad: [u8; 6],
}
stamped!(PlantState);

impl Default for PlantState {
    fn default() -> Self {
        Self {
            header: Header::default(),
            dim: 0,
            collisions: 0,
            x: [0.0; MAX_STATE],
            min_clearance_m: f64::INFINITY,
            clearance_m: f64::INFINITY,
            watchdog_braking: 0,
            in_collision: 0,
            _pad: [0; 6],
        }
    }
}

impl PlantState {
    /// The valid part of the state vector.
    pub fn state(&self) -> &[f64] {
        &self.x[..(self.dim as usize).min(MAX_STATE)]
    }

    /// Checks dimensions and finiteness; `expected_dim` is the scenario's state dimension.
    pub fn check(&self, expected_dim: usize) -> Result<(), SampleError> {
        let seq = self.header.seq;
        if self.dim as usize != expected_dim {
            return Err(bad(
                "PlantState",
                seq,
                "dim",
                format!("expected {expected_dim}, found {}", self.dim),
            ));
        }
        check_finite("PlantState", seq, "x", self.state())
    }
}

/// The wheelchair's view of a [`PlantState`] (seed 000 eqs. 1-2): `x = [v, omega, x, y, theta]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct WheelchairState {
    /// Forward speed v, m/s.
    pub v: f64,
    /// Yaw rate ω, rad/s.
    pub omega: f64,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Heading θ, rad.
    pub theta: f64,
}

impl WheelchairState {
    /// State dimension on the wire.
    pub const DIM: usize = 5;

    /// The view of a checked sample (dimension 5, finite).
    pub fn from_sample(s: &PlantState) -> Result<Self, SampleError> {
        s.check(Self::DIM)?;
        Ok(Self::from_array(&[s.x[0], s.x[1], s.x[2], s.x[3], s.x[4]]))
    }

    /// From `[v, omega, x, y, theta]`.
    pub fn from_array(a: &[f64; 5]) -> Self {
        Self {
            v: a[0],
            omega: a[1],
            x: a[2],
            y: a[3],
            theta: a[4],
        }
    }

    /// As `[v, omega, x, y, theta]`.
    pub fn to_array(&self) -> [f64; 5] {
        [self.v, self.omega, self.x, self.y, self.theta]
    }

    /// Writes the state into a sample's `x` and `dim`.
    pub fn write(&self, s: &mut PlantState) {
        s.dim = Self::DIM as u32;
        s.x[..Self::DIM].copy_from_slice(&self.to_array());
    }
}

/// The flexible arm's view of a [`PlantState`] (seed 001): the measurement z = [q_m; q̈] a driver
/// provides, and the simulator's true state x = [q̇; q̇_m; q; q_m] that no controller reads.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ArmState {
    /// Motor angles (pivot, C-arc), rad.
    pub q_m: [f64; 2],
    /// Link accelerations, rad/s².
    pub qdd: [f64; 2],
    /// The simulator's true state (absent from a driver).
    pub truth: Option<[f64; 8]>,
}

impl ArmState {
    /// Dimension of the measurement z.
    pub const MEASURED: usize = 4;
    /// Dimension of z followed by the true state.
    pub const WITH_TRUTH: usize = 12;

    /// The view of a checked sample (dimension 4 or 12, finite).
    pub fn from_sample(s: &PlantState) -> Result<Self, SampleError> {
        if s.dim as usize != Self::WITH_TRUTH {
            s.check(Self::MEASURED)?;
        } else {
            s.check(Self::WITH_TRUTH)?;
        }
        let x = &s.x;
        Ok(Self {
            q_m: [x[0], x[1]],
            qdd: [x[2], x[3]],
            truth: (s.dim as usize == Self::WITH_TRUTH).then(|| std::array::from_fn(|i| x[4 + i])),
        })
    }

    /// z = [q_m; q̈].
    pub fn z(&self) -> [f64; 4] {
        [self.q_m[0], self.q_m[1], self.qdd[0], self.qdd[1]]
    }

    /// Writes the view into a sample's `x` and `dim`.
    pub fn write(&self, s: &mut PlantState) {
        s.x[..4].copy_from_slice(&self.z());
        s.dim = Self::MEASURED as u32;
        if let Some(t) = self.truth {
            s.x[4..12].copy_from_slice(&t);
            s.dim = Self::WITH_TRUTH as u32;
        }
    }
}

/// The DAC's operating mode, carried in every [`ActuatorCommand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum DacMode {
    /// Following the first interval of a fresh plan.
    Normal = 0,
    /// No fresh plan: following the later predicted inputs of the last plan.
    PlanTail = 1,
    /// Plan exhausted or state stale: bounded braking to standstill.
    SafeStop = 2,
    /// The guard brakes or holds the chair (an obstacle within the stopping path and margin, or
    /// no fresh range data).
    Guard = 3,
}

impl TryFrom<u8> for DacMode {
    type Error = u8;
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(Self::Normal),
            1 => Ok(Self::PlanTail),
            2 => Ok(Self::SafeStop),
            3 => Ok(Self::Guard),
            other => Err(other),
        }
    }
}

/// An actuator command, published by the DAC at its output rate (1 kHz).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct ActuatorCommand {
    /// Header; the stamp is the instant the command is meant for.
    pub header: Header,
    /// Sequence number of the plan this command follows (0 when none).
    pub plan_seq: u64,
    /// Number of valid inputs.
    pub dim: u32,
    /// [`DacMode`] as an integer.
    pub mode: u8,
    /// Spline order m (seed 000 §5) used to interpolate this sample: 0, 1 or 2.
    pub order: u8,
    /// Padding, zero.
    pub _pad: [u8; 2],
    /// Inputs (wheelchair: `[u_r, u_l]` torques in N m).
    pub u: [f64; MAX_INPUT],
}
stamped!(ActuatorCommand);

impl Default for ActuatorCommand {
    fn default() -> Self {
        Self {
            header: Header::default(),
            plan_seq: 0,
            dim: 0,
            mode: 2,
            order: 0,
            _pad: [0; 2],
            u: [0.0; MAX_INPUT],
        }
    }
}

impl ActuatorCommand {
    /// The valid inputs.
    pub fn inputs(&self) -> &[f64] {
        &self.u[..(self.dim as usize).min(MAX_INPUT)]
    }

    /// Decoded mode.
    pub fn dac_mode(&self) -> Result<DacMode, SampleError> {
        DacMode::try_from(self.mode).map_err(|m| {
            bad(
                "ActuatorCommand",
                self.header.seq,
                "mode",
                format!("unknown mode {m}"),
            )
        })
    }

    /// Checks dimensions, mode and finiteness.
    pub fn check(&self, expected_dim: usize) -> Result<(), SampleError> {
        let seq = self.header.seq;
        if self.dim as usize != expected_dim {
            return Err(bad(
                "ActuatorCommand",
                seq,
                "dim",
                format!("expected {expected_dim}, found {}", self.dim),
            ));
        }
        self.dac_mode()?;
        if self.order > 2 {
            return Err(bad(
                "ActuatorCommand",
                seq,
                "order",
                format!("expected 0..=2, found {}", self.order),
            ));
        }
        check_finite("ActuatorCommand", seq, "u", self.inputs())
    }
}

/// Outcome of one MPC solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum SolveStatus {
    /// Solved to tolerance.
    Solved = 0,
    /// Solved to a reduced tolerance (Clarabel's AlmostSolved).
    AlmostSolved = 1,
    /// The solver failed; such a plan is never published (the DAC keeps the previous plan's tail).
    Failed = 2,
}

impl TryFrom<u8> for SolveStatus {
    type Error = u8;
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(Self::Solved),
            1 => Ok(Self::AlmostSolved),
            2 => Ok(Self::Failed),
            other => Err(other),
        }
    }
}

/// The MPC's plan: the whole predicted input sequence u(k|k) .. u(k+N-1|k) (seed 000 §5.1: the
/// predicted inputs are the DAC's virtual future samples) and optionally the predicted states.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct MpcPlan {
    /// Header; the stamp is when the plan was published.
    pub header: Header,
    /// Instant at which u(k|k) applies (the state's stamp), ns.
    pub start_ns: u64,
    /// Sampling period of the plan, ns.
    pub period_ns: u64,
    /// Solver wall time, ns.
    pub solve_time_ns: u64,
    /// Horizon N: number of predicted inputs.
    pub horizon: u32,
    /// Input dimension.
    pub nu: u32,
    /// State dimension of the predicted states (0 when absent).
    pub nx: u32,
    /// Solver iterations.
    pub iterations: u32,
    /// [`SolveStatus`] as an integer.
    pub status: u8,
    /// Padding, zero.
    pub _pad: [u8; 7],
    /// Optimal cost J of eq. (8).
    pub cost: f64,
    /// Certified worst-case cost γ (minimax controllers; NaN for nominal).
    pub gamma: f64,
    /// Inputs, row-major: `u[j * nu + i]` is input i at step k + j.
    pub u: [f64; MAX_HORIZON * MAX_INPUT],
    /// Predicted states x(k+1|k) .. x(k+N|k), row-major like `u` (first `horizon * nx` valid).
    pub x: [f64; MAX_HORIZON * MAX_STATE],
    /// References r(k+1|k) .. r(k+N|k) the plan tracks, laid out like `x`.
    pub reference: [f64; MAX_HORIZON * MAX_STATE],
}
stamped!(MpcPlan);

impl Default for MpcPlan {
    fn default() -> Self {
        Self {
            header: Header::default(),
            start_ns: 0,
            period_ns: 0,
            solve_time_ns: 0,
            horizon: 0,
            nu: 0,
            nx: 0,
            iterations: 0,
            status: SolveStatus::Failed as u8,
            _pad: [0; 7],
            cost: f64::NAN,
            gamma: f64::NAN,
            u: [0.0; MAX_HORIZON * MAX_INPUT],
            x: [0.0; MAX_HORIZON * MAX_STATE],
            reference: [0.0; MAX_HORIZON * MAX_STATE],
        }
    }
}

impl MpcPlan {
    /// Input j of the plan (u(k+j|k)); `None` past the horizon.
    pub fn input(&self, j: usize) -> Option<&[f64]> {
        let nu = self.nu as usize;
        if j >= self.horizon as usize || nu == 0 || nu > MAX_INPUT {
            return None;
        }
        self.u.get(j * nu..(j + 1) * nu)
    }

    /// Predicted state j (x(k+j+1|k)); `None` when absent or past the horizon.
    pub fn predicted_state(&self, j: usize) -> Option<&[f64]> {
        let nx = self.nx as usize;
        if j >= self.horizon as usize || nx == 0 || nx > MAX_STATE {
            return None;
        }
        self.x.get(j * nx..(j + 1) * nx)
    }

    /// Reference j (r(k+j+1|k)); `None` when absent or past the horizon.
    pub fn reference(&self, j: usize) -> Option<&[f64]> {
        let nx = self.nx as usize;
        if j >= self.horizon as usize || nx == 0 || nx > MAX_STATE {
            return None;
        }
        self.reference.get(j * nx..(j + 1) * nx)
    }

    /// Decoded status.
    pub fn solve_status(&self) -> Result<SolveStatus, SampleError> {
        SolveStatus::try_from(self.status).map_err(|s| {
            bad(
                "MpcPlan",
                self.header.seq,
                "status",
                format!("unknown status {s}"),
            )
        })
    }

    /// Checks dimensions, status, period and finiteness of the valid part.
    pub fn check(&self, expected_nu: usize) -> Result<(), SampleError> {
        let seq = self.header.seq;
        if self.nu as usize != expected_nu {
            return Err(bad(
                "MpcPlan",
                seq,
                "nu",
                format!("expected {expected_nu}, found {}", self.nu),
            ));
        }
        if self.horizon == 0 || self.horizon as usize > MAX_HORIZON {
            return Err(bad(
                "MpcPlan",
                seq,
                "horizon",
                format!("expected 1..={MAX_HORIZON}, found {}", self.horizon),
            ));
        }
        if self.nx as usize > MAX_STATE {
            return Err(bad(
                "MpcPlan",
                seq,
                "nx",
                format!("expected <= {MAX_STATE}, found {}", self.nx),
            ));
        }
        if self.period_ns == 0 {
            return Err(bad("MpcPlan", seq, "period_ns", "expected > 0"));
        }
        self.solve_status()?;
        let n = self.horizon as usize;
        check_finite("MpcPlan", seq, "u", &self.u[..n * self.nu as usize])?;
        check_finite("MpcPlan", seq, "x", &self.x[..n * self.nx as usize])?;
        check_finite(
            "MpcPlan",
            seq,
            "reference",
            &self.reference[..n * self.nx as usize],
        )
    }
}

/// BMI classes of seed 000 §2.1 / §6.
pub mod bmi_class {
    /// No evasion signal.
    pub const NONE: i8 = 0;
    /// Evade to the left.
    pub const LEFT: i8 = 1;
    /// Evade to the right.
    pub const RIGHT: i8 = -1;
}

/// Flag bits of [`BmiCommand::flags`].
pub mod bmi_flags {
    /// The EEG stream is stale: the command is "no signal" and must never start an evasion.
    pub const NO_SIGNAL: u8 = 1;
    /// The command comes from a script, not from a classifier.
    pub const SCRIPTED: u8 = 2;
}

/// The BMI command, published every 100 ms (seed 000 §6: "read at constant intervals").
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct BmiCommand {
    /// Header.
    pub header: Header,
    /// Class: 0 none, 1 left evasion, -1 right evasion.
    pub class: i8,
    /// [`bmi_flags`] bits.
    pub flags: u8,
    /// Padding, zero.
    pub _pad: [u8; 6],
    /// Signal value in [0, 1]; sets the evasion radius.
    pub value: f64,
    /// Class probabilities for classes (0, 1, -1).
    pub probabilities: [f64; 3],
}
stamped!(BmiCommand);

impl Default for BmiCommand {
    fn default() -> Self {
        Self {
            header: Header::default(),
            class: 0,
            flags: 0,
            _pad: [0; 6],
            value: 0.0,
            probabilities: [1.0, 0.0, 0.0],
        }
    }
}

impl BmiCommand {
    /// Checks class, value range and probabilities.
    pub fn check(&self) -> Result<(), SampleError> {
        let seq = self.header.seq;
        if !matches!(self.class, -1..=1) {
            return Err(bad(
                "BmiCommand",
                seq,
                "class",
                format!("expected -1, 0 or 1, found {}", self.class),
            ));
        }
        if !(0.0..=1.0).contains(&self.value) {
            return Err(bad(
                "BmiCommand",
                seq,
                "value",
                format!("expected [0, 1], found {}", self.value),
            ));
        }
        check_finite("BmiCommand", seq, "probabilities", &self.probabilities)
    }

    /// True when the stream behind this command is stale.
    pub fn no_signal(&self) -> bool {
        self.flags & bmi_flags::NO_SIGNAL != 0
    }
}

/// Channels carried by [`EegChunk`].
pub const EEG_CHANNELS: usize = 13;
/// Largest number of samples per channel in one [`EegChunk`].
pub const EEG_CHUNK: usize = 32;

/// A chunk of EEG from the EEG source (EDF replay, synthetic generator or an amplifier driver):
/// `samples` consecutive samples of the 13 electrodes of seed 000 §2.1, in µV.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct EegChunk {
    /// Header; the stamp is the instant of the chunk's last sample.
    pub header: Header,
    /// Sampling rate, Hz.
    pub fs: f64,
    /// Index of the chunk's first sample in the stream.
    pub first_sample: u64,
    /// Valid samples per channel.
    pub samples: u32,
    /// Channels (13).
    pub channels: u32,
    /// `data[c * EEG_CHUNK + k]`: sample k of channel c.
    pub data: [f64; EEG_CHANNELS * EEG_CHUNK],
}
stamped!(EegChunk);

impl Default for EegChunk {
    fn default() -> Self {
        Self {
            header: Header::default(),
            fs: 0.0,
            first_sample: 0,
            samples: 0,
            channels: 0,
            data: [0.0; EEG_CHANNELS * EEG_CHUNK],
        }
    }
}

impl EegChunk {
    /// Checks dimensions, rate and finiteness.
    pub fn check(&self) -> Result<(), SampleError> {
        let seq = self.header.seq;
        if self.channels as usize != EEG_CHANNELS {
            return Err(bad(
                "EegChunk",
                seq,
                "channels",
                format!("expected {EEG_CHANNELS}, found {}", self.channels),
            ));
        }
        if self.samples == 0 || self.samples as usize > EEG_CHUNK {
            return Err(bad(
                "EegChunk",
                seq,
                "samples",
                format!("expected 1..={EEG_CHUNK}, found {}", self.samples),
            ));
        }
        if !(self.fs.is_finite() && self.fs > 0.0) {
            return Err(bad(
                "EegChunk",
                seq,
                "fs",
                format!("expected > 0, found {}", self.fs),
            ));
        }
        for c in 0..EEG_CHANNELS {
            check_finite(
                "EegChunk",
                seq,
                "data",
                &self.data[c * EEG_CHUNK..c * EEG_CHUNK + self.samples as usize],
            )?;
        }
        Ok(())
    }
}

/// A collision event from the simulated plant (published when contact begins).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct CollisionEvent {
    /// Header.
    pub header: Header,
    /// Index of the obstacle in the config.
    pub obstacle: u32,
    /// Collisions counted so far including this one.
    pub count: u32,
    /// Chair position at contact, m.
    pub position: [f64; 2],
    /// Penetration depth (negative clearance), m.
    pub penetration_m: f64,
}
stamped!(CollisionEvent);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_indexing_respects_horizon_and_dims() {
        let mut p = MpcPlan {
            horizon: 3,
            nu: 2,
            nx: 5,
            period_ns: 1,
            status: 0,
            ..MpcPlan::default()
        };
        p.u[..6].copy_from_slice(&[1., 2., 3., 4., 5., 6.]);
        assert_eq!(p.input(1), Some(&[3., 4.][..]));
        assert_eq!(p.input(3), None);
        assert!(p.check(2).is_ok());
        p.u[5] = f64::NAN;
        let e = p.check(2).unwrap_err();
        assert_eq!(e.field, "u");
        p.u[5] = 0.0;
        p.nu = 9;
        assert!(p.input(0).is_none());
        assert!(p.check(2).is_err());
    }

    #[test]
    fn corrupted_enums_are_errors_not_panics() {
        let c = ActuatorCommand {
            mode: 7,
            dim: 2,
            ..ActuatorCommand::default()
        };
        assert_eq!(c.check(2).unwrap_err().field, "mode");
        let p = MpcPlan {
            status: 99,
            horizon: 1,
            nu: 2,
            period_ns: 1,
            ..MpcPlan::default()
        };
        assert_eq!(p.check(2).unwrap_err().field, "status");
        let b = BmiCommand {
            class: 5,
            ..BmiCommand::default()
        };
        assert_eq!(b.check().unwrap_err().field, "class");
        let b = BmiCommand {
            value: 1.5,
            ..BmiCommand::default()
        };
        assert_eq!(b.check().unwrap_err().field, "value");
    }

    #[test]
    fn typed_state_views_round_trip_and_check() {
        let w = WheelchairState {
            v: 1.0,
            omega: -0.2,
            x: 3.0,
            y: 0.5,
            theta: 0.1,
        };
        let mut s = PlantState::default();
        w.write(&mut s);
        assert_eq!(WheelchairState::from_sample(&s), Ok(w));
        assert!(
            ArmState::from_sample(&s).is_err(),
            "dimension 5 is not an arm state"
        );
        let a = ArmState {
            q_m: [0.1, -0.2],
            qdd: [1.0, 2.0],
            truth: Some([0.5; 8]),
        };
        let mut s = PlantState::default();
        a.write(&mut s);
        assert_eq!(s.dim, 12);
        assert_eq!(ArmState::from_sample(&s), Ok(a));
        let measured = ArmState { truth: None, ..a };
        measured.write(&mut s);
        assert_eq!(ArmState::from_sample(&s), Ok(measured));
        s.x[1] = f64::NAN;
        assert_eq!(ArmState::from_sample(&s).unwrap_err().field, "x");
        assert!(WheelchairState::from_sample(&s).is_err());
    }

    #[test]
    fn stamps_from_the_future_or_too_old_are_refused() {
        let h = Header {
            seq: 3,
            stamp_ns: 1_000_000_000,
        };
        assert!(h.check_stamp("X", 1_000_000_000, 10).is_ok());
        assert!(h.check_stamp("X", 1_004_000_000, 10_000_000).is_ok());
        assert_eq!(
            h.check_stamp("X", 1_020_000_000, 10_000_000)
                .unwrap_err()
                .field,
            "stamp_ns"
        );
        assert!(
            h.check_stamp("X", 990_000_000, u64::MAX).is_err(),
            "10 ms ahead"
        );
        assert!(
            h.check_stamp("X", 996_000_000, u64::MAX).is_ok(),
            "within the tolerance"
        );
    }

    #[test]
    fn plant_state_dim_is_checked() {
        let s = PlantState {
            dim: 40,
            ..PlantState::default()
        };
        assert!(s.state().len() <= MAX_STATE);
        assert!(s.check(5).is_err());
    }
}
