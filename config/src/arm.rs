//! The flexible-arm scenario of seed 001: the schema of `config/flexible_arm.toml`.

use crate::ConfigError;
use crate::schema::{GraphSection, IpcSection, LauncherSection, ProcessSpec, RecorderSection};
use crate::validate::{Checker, validate_common};
use serde::{Deserialize, Serialize};
pub use stack_model::arm::ArmParams;
use std::collections::BTreeMap;

/// A whole flexible-arm graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// Name and scenario (`flexible-arm`).
    pub graph: GraphSection,
    /// iceoryx2 isolation.
    pub ipc: IpcSection,
    /// The robot's model (seed 001 eq. 1), link-side quantities.
    pub arm: ArmParams,
    /// The simulated plant: structured perturbation, watchdog, limits.
    pub plant: ArmPlantSection,
    /// The experiment: set-point step and load disturbance (seed 001 §5.3).
    pub scenario: ArmScenarioSection,
    /// Offline synthesis (`stack synth`).
    pub synth: SynthSection,
    /// The online controller process.
    pub controller: ArmControllerSection,
    /// The DA converter.
    pub dac: ArmDacSection,
    /// Supervisor settings.
    #[serde(default)]
    pub launcher: LauncherSection,
    /// Recording every topic to an MCAP file.
    #[serde(default)]
    pub recorder: RecorderSection,
    /// The processes of the graph.
    pub processes: BTreeMap<String, ProcessSpec>,
}

/// `[plant]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmPlantSection {
    /// Integration and publication rate, Hz.
    pub rate_hz: f64,
    /// The true K is this factor times the model's (seed 001 Table 1: 0.8, 1.2).
    pub k_factor: f64,
    /// The true J_m is this factor times the model's.
    pub jm_factor: f64,
    /// Motor torque saturation per axis, N m (link side).
    pub torque_limit_nm: f64,
    /// No command for longer than this -> brakes, ms.
    pub watchdog_ms: f64,
    /// Brake: viscous torque per motor velocity while the watchdog brakes, N m s/rad.
    pub brake_damping: f64,
}

/// `[scenario]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmScenarioSection {
    /// Motor-angle set-point step (pivot, C-arc), rad, relative to the operating point.
    pub setpoint_rad: [f64; 2],
    /// Time of the step, s.
    pub setpoint_at_s: f64,
    /// Step load-torque disturbance on both motors, N m.
    pub disturbance_nm: [f64; 2],
    /// Time of the disturbance, s.
    pub disturbance_at_s: f64,
}

/// `[synth]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthSection {
    /// Sampling period T_s, s.
    pub ts_s: f64,
    /// Where `stack synth` writes the controller file (relative: to the working directory).
    pub controller_file: String,
    /// LQG (seed 001 §3.1).
    pub lqg: LqgSection,
    /// MPC (§3.2).
    pub mpc: ArmMpcSection,
    /// Youla-Kučera robustification (§4).
    pub youla: YoulaSection,
}

/// `[synth.lqg]`: the tuning of seed 001 eq. (5) and its Kalman filter (`stack-synth` designs
/// the LQG from it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqgSection {
    /// Q_J1 diagonal (8 states + 2 integrals).
    pub q: Vec<f64>,
    /// R_J1 diagonal.
    pub r: Vec<f64>,
    /// V_1 = α B_c B_c' + ε I.
    pub v_alpha: f64,
    /// ε of V_1 (keeps the filter Riccati equation well posed).
    pub v_eps: f64,
    /// W_1 diagonal (measurement noise of z = [q_m; q̈]: q_m, q_m, q̈, q̈).
    pub w: Vec<f64>,
}

/// `[synth.mpc]`: the tuning of seed 001 eqs. (11) and (14) (`stack-synth` designs the MPC
/// from it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmMpcSection {
    /// N_1.
    pub n1: usize,
    /// N_2.
    pub n2: usize,
    /// N_u.
    pub nu: usize,
    /// Q_J0 diagonal (8 states).
    pub q: Vec<f64>,
    /// R_J0 diagonal.
    pub r: Vec<f64>,
    /// V_2 = blockdiag(α B_d B_d' + ε I, β I).
    pub v_alpha: f64,
    /// ε of V_2.
    pub v_eps: f64,
    /// β of V_2: process noise of u(k−1) (lets the filter estimate input disturbances).
    pub v_input: f64,
    /// W_2 diagonal.
    pub w: Vec<f64>,
    /// Time constant of the first-order reference trajectory x_sp follows towards a new
    /// set-point, s (0: a step). The horizon N_2 T_s = 0.29 s alone makes the response faster
    /// than the seed's specification.
    pub reference_time_constant_s: f64,
}

/// `[synth.youla]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YoulaSection {
    /// Degree n_Q of the FIR Q.
    pub nq: usize,
    /// Order of the reduced Q of RMPC1r.
    pub reduced_order: usize,
    /// c_0 of eq. (22).
    pub c0: f64,
    /// c_CS of eq. (22).
    pub c_cs: f64,
    /// W_u = (1 - a z^-1) / k as [a, k].
    pub w_u: [f64; 2],
    /// W_y = (1 - a z^-1) / k as [a, k].
    pub w_y: [f64; 2],
}

/// Names of the synthesised controllers.
pub const ARM_CONTROLLERS: [&str; 5] = ["lqg", "mpc0", "rmpc0", "rmpc1", "rmpc1r"];

/// `[controller]`: the online controller process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmControllerSection {
    /// Which controller of the file runs.
    pub name: String,
    /// Rate, Hz (must be 1 / synth.ts_s).
    pub rate_hz: f64,
    /// Measurements older than this -> no command (the DAC and the watchdog take over), ms.
    pub state_stale_ms: f64,
}

/// `[dac]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmDacSection {
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// A plan older than this is stale -> stop commanding (the plant watchdog brakes), ms.
    pub plan_stale_ms: f64,
}

impl ArmConfig {
    /// Checks everything serde cannot: one check per key in the section's order, so a key's
    /// range is found by its name; long because the section is, not because it does several
    /// things.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        validate_common(file, &self.common())?;
        let c = Checker { file };
        let a = &self.arm;
        // Link-side quantities of a real two-axis arm (gear ratios up to 10 000), with room.
        for (key, v, lo, hi) in [
            ("arm.jm", a.jm, 1e-4, 1e5),
            ("arm.k", a.k, 1.0, 1e9),
            ("arm.fv", a.fv, 0.0, 1e6),
            ("arm.d", a.d, 0.0, 1e6),
        ] {
            c.in_range(&format!("{key}[0]"), v[0], lo, hi)?;
            c.in_range(&format!("{key}[1]"), v[1], lo, hi)?;
        }
        c.in_range("arm.a00", a.a00, 1e-4, 1e6)?;
        c.in_range("arm.a00_sin2", a.a00_sin2, 0.0, 1e6)?;
        c.in_range("arm.a01_cos", a.a01_cos, -1e6, 1e6)?;
        c.in_range("arm.a11", a.a11, 1e-4, 1e6)?;
        // The three are range-checked above, so finite: `<=` also refuses what `!(>)` did.
        if a.a00 * a.a11 <= a.a01_cos * a.a01_cos {
            return Err(ConfigError::invalid(
                file,
                "arm.a01_cos",
                "a01_cos² < a00 a11 (A(q) positive definite)",
                a.a01_cos,
            ));
        }
        c.in_range("arm.gravity_nm", a.gravity_nm, -1e6, 1e6)?;
        c.in_range("arm.gear_ratio", a.gear_ratio, 0.01, 10_000.0)?;
        c.in_range(
            "arm.operating_point_rad[0]",
            a.operating_point_rad[0],
            -3.2,
            3.2,
        )?;
        c.in_range(
            "arm.operating_point_rad[1]",
            a.operating_point_rad[1],
            -3.2,
            3.2,
        )?;
        let p = &self.plant;
        c.in_range("plant.rate_hz", p.rate_hz, 1.0, 10000.0)?;
        c.in_range("plant.k_factor", p.k_factor, 0.1, 10.0)?;
        c.in_range("plant.jm_factor", p.jm_factor, 0.1, 10.0)?;
        c.in_range("plant.torque_limit_nm", p.torque_limit_nm, 0.01, 1e6)?;
        c.in_range("plant.watchdog_ms", p.watchdog_ms, 1.0, 10000.0)?;
        c.non_negative("plant.brake_damping", p.brake_damping)?;
        let s = &self.scenario;
        for i in 0..2 {
            c.in_range(
                &format!("scenario.setpoint_rad[{i}]"),
                s.setpoint_rad[i],
                -1.0,
                1.0,
            )?;
            c.finite(
                &format!("scenario.disturbance_nm[{i}]"),
                s.disturbance_nm[i],
            )?;
        }
        c.in_range("scenario.setpoint_at_s", s.setpoint_at_s, 0.0, 86400.0)?;
        c.in_range(
            "scenario.disturbance_at_s",
            s.disturbance_at_s,
            0.0,
            86400.0,
        )?;
        let y = &self.synth;
        c.in_range("synth.ts_s", y.ts_s, 1e-4, 0.1)?;
        if y.controller_file.is_empty() {
            return Err(ConfigError::invalid(
                file,
                "synth.controller_file",
                "a file path",
                "\"\"",
            ));
        }
        let l = &y.lqg;
        c.lengths("synth.lqg.q", &l.q, 10)?;
        c.lengths("synth.lqg.r", &l.r, 2)?;
        c.lengths("synth.lqg.w", &l.w, 4)?;
        positive_all(&c, "synth.lqg.r", &l.r)?;
        positive_all(&c, "synth.lqg.w", &l.w)?;
        nonneg_all(&c, "synth.lqg.q", &l.q)?;
        c.non_negative("synth.lqg.v_alpha", l.v_alpha)?;
        c.positive("synth.lqg.v_eps", l.v_eps)?;
        let m = &y.mpc;
        // One condition over the three horizons, recorded under each of their keys; a
        // violation is reported on `synth.mpc.n1`, the first.
        let horizons = 1 <= m.n1 && m.n1 <= m.n2 && m.n2 <= 500 && 1 <= m.nu && m.nu <= m.n2;
        for key in ["synth.mpc.n1", "synth.mpc.n2", "synth.mpc.nu"] {
            c.require(
                key,
                horizons,
                "1 <= n1 <= n2 <= 500 and 1 <= nu <= n2",
                format!("n1 = {}, n2 = {}, nu = {}", m.n1, m.n2, m.nu),
            )?;
        }
        c.lengths("synth.mpc.q", &m.q, 8)?;
        c.lengths("synth.mpc.r", &m.r, 2)?;
        c.lengths("synth.mpc.w", &m.w, 4)?;
        nonneg_all(&c, "synth.mpc.q", &m.q)?;
        positive_all(&c, "synth.mpc.r", &m.r)?;
        positive_all(&c, "synth.mpc.w", &m.w)?;
        c.non_negative("synth.mpc.v_alpha", m.v_alpha)?;
        c.positive("synth.mpc.v_eps", m.v_eps)?;
        c.non_negative("synth.mpc.v_input", m.v_input)?;
        c.non_negative(
            "synth.mpc.reference_time_constant_s",
            m.reference_time_constant_s,
        )?;
        let q = &y.youla;
        c.require("synth.youla.nq", (1..=30).contains(&q.nq), "1..=30", q.nq)?;
        c.require(
            "synth.youla.reduced_order",
            (1..=2 * q.nq).contains(&q.reduced_order),
            &format!("1..={}", 2 * q.nq),
            q.reduced_order,
        )?;
        c.non_negative("synth.youla.c0", q.c0)?;
        c.non_negative("synth.youla.c_cs", q.c_cs)?;
        for (key, w) in [("synth.youla.w_u", q.w_u), ("synth.youla.w_y", q.w_y)] {
            c.in_range(&format!("{key}[0]"), w[0], -0.999, 0.999)?;
            c.positive(&format!("{key}[1]"), w[1])?;
        }
        let k = &self.controller;
        c.require(
            "controller.name",
            ARM_CONTROLLERS.contains(&k.name.as_str()),
            &format!("one of {ARM_CONTROLLERS:?}"),
            format!("{:?}", k.name),
        )?;
        c.in_range("controller.rate_hz", k.rate_hz, 1.0, 10000.0)?;
        if (k.rate_hz * y.ts_s - 1.0).abs() > 1e-9 {
            return Err(ConfigError::invalid(
                file,
                "controller.rate_hz",
                format!("1 / synth.ts_s = {}", 1.0 / y.ts_s),
                k.rate_hz,
            ));
        }
        c.in_range("controller.state_stale_ms", k.state_stale_ms, 1.0, 60000.0)?;
        c.in_range("dac.rate_hz", self.dac.rate_hz, 1.0, 10000.0)?;
        c.in_range("dac.plan_stale_ms", self.dac.plan_stale_ms, 1.0, 60000.0)?;
        for name in ["plant", "mpc", "dac"] {
            if !self.processes.contains_key(name) {
                return Err(ConfigError::invalid(
                    file,
                    format!("processes.{name}"),
                    "a process of the flexible-arm graph",
                    "nothing",
                ));
            }
        }
        Ok(())
    }
}

fn positive_all(c: &Checker, key: &str, v: &[f64]) -> Result<(), ConfigError> {
    v.iter()
        .enumerate()
        .try_for_each(|(i, &x)| c.positive(&format!("{key}[{i}]"), x))
}

fn nonneg_all(c: &Checker, key: &str, v: &[f64]) -> Result<(), ConfigError> {
    v.iter()
        .enumerate()
        .try_for_each(|(i, &x)| c.non_negative(&format!("{key}[{i}]"), x))
}
