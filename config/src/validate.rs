//! Checks that types cannot express: signs, ranges, dimensions, definiteness, consistency.

use crate::{ConfigError, WheelchairConfig};

/// A number as an error shows it: scientific for the very large and very small.
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The largest magnitude any config number may have.
const SANE_MAX: f64 = 1e12;
/// What [`Checker::finite`] expects.
const FINITE: &str = "a number in [-1e12, 1e12]";

thread_local! {
    /// The expectations of a recording validation ([`recording`]), key by key; None on the
    /// normal path, where a check only tests a flag.
    static RECORD: std::cell::RefCell<Option<Vec<(String, String)>>> =
        const { std::cell::RefCell::new(None) };
}

/// Runs `validate` with every [`Checker`] check recording its key and what it expects (passed
/// or not), and returns them in check order. The recording ends with `validate`, also on an
/// error, so a later validation on this thread takes the normal path.
pub(crate) fn recording(
    validate: impl FnOnce() -> Result<(), ConfigError>,
) -> Result<Vec<(String, String)>, ConfigError> {
    RECORD.with(|r| *r.borrow_mut() = Some(Vec::new()));
    let result = validate();
    let seen = RECORD.with(|r| r.borrow_mut().take()).unwrap_or_default();
    result.map(|()| seen)
}

pub(crate) struct Checker<'a> {
    pub(crate) file: &'a str,
}

impl Checker<'_> {
    /// Records that `key` is checked against `expected` when recording (the text is built only
    /// then).
    fn note(&self, key: &str, expected: impl FnOnce() -> String) {
        RECORD.with(|r| {
            if let Some(seen) = r.borrow_mut().as_mut() {
                seen.push((key.to_string(), expected()));
            }
        });
    }

    /// `ok`, or the error that `key` should be `expected`; a check written out where it is made
    /// (a set of values, an integer range) that records like the others.
    pub(crate) fn require(
        &self,
        key: &str,
        ok: bool,
        expected: &str,
        found: impl std::fmt::Display,
    ) -> Result<(), ConfigError> {
        self.note(key, || expected.to_string());
        if ok {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, expected, found))
        }
    }

    /// An integer in lo..=hi.
    pub(crate) fn int_in_range(
        &self,
        key: &str,
        v: u64,
        lo: u64,
        hi: u64,
    ) -> Result<(), ConfigError> {
        let expected = || format!("an integer in {lo}..={hi}");
        self.note(key, expected);
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, expected(), v))
        }
    }

    /// A list of exactly `n` entries.
    pub(crate) fn lengths(&self, key: &str, v: &[f64], n: usize) -> Result<(), ConfigError> {
        self.note(key, || format!("{n} entries"));
        if v.len() == n {
            Ok(())
        } else {
            Err(ConfigError::invalid(
                self.file,
                key,
                format!("{n} entries"),
                format!("{} entries", v.len()),
            ))
        }
    }

    /// A number in (0, 1e12] (a weight or a tolerance without a natural scale; a physical
    /// quantity takes the range a real chair or arm can have through [`Checker::in_range`]).
    pub(crate) fn positive(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        const WHAT: &str = "a number > 0 and <= 1e12";
        self.note(key, || WHAT.to_string());
        if v.is_finite() && v > 0.0 && v <= SANE_MAX {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, WHAT, num(v)))
        }
    }

    /// A number in [0, 1e12].
    pub(crate) fn non_negative(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        const WHAT: &str = "a number >= 0 and <= 1e12";
        self.note(key, || WHAT.to_string());
        if v.is_finite() && (0.0..=SANE_MAX).contains(&v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, WHAT, num(v)))
        }
    }

    /// A number in [-1e12, 1e12].
    pub(crate) fn finite(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        self.note(key, || FINITE.to_string());
        self.finite_unrecorded(key, v)
    }

    /// [`Checker::finite`] without a record (an entry of a checked matrix).
    fn finite_unrecorded(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() && v.abs() <= SANE_MAX {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, FINITE, num(v)))
        }
    }

    /// A number in [lo, hi].
    pub(crate) fn in_range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
        let expected = || format!("a number in [{lo}, {hi}]");
        self.note(key, expected);
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.file, key, expected(), num(v)))
        }
    }

    /// A symmetric positive definite n x n matrix (Cholesky succeeds).
    fn spd(&self, key: &str, m: &[Vec<f64>], n: usize) -> Result<(), ConfigError> {
        self.note(key, || {
            format!("a symmetric positive definite {n}x{n} matrix")
        });
        if m.len() != n || m.iter().any(|row| row.len() != n) {
            let shape = format!("{}x{}", m.len(), m.first().map(|r| r.len()).unwrap_or(0));
            return Err(ConfigError::invalid(
                self.file,
                key,
                format!("a {n}x{n} matrix"),
                shape,
            ));
        }
        for (i, row) in m.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                self.finite_unrecorded(&format!("{key}[{i}][{j}]"), v)?;
                if (v - m[j][i]).abs() > 1e-12 * (1.0 + v.abs()) {
                    return Err(ConfigError::invalid(
                        self.file,
                        key,
                        "a symmetric matrix",
                        format!("[{i}][{j}] = {v} but [{j}][{i}] = {}", m[j][i]),
                    ));
                }
            }
        }
        let mut l = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let d = m[i][i] - s;
                    if d <= 0.0 {
                        return Err(ConfigError::invalid(
                            self.file,
                            key,
                            "a positive definite matrix",
                            format!("{m:?}"),
                        ));
                    }
                    l[i][j] = d.sqrt();
                } else {
                    l[i][j] = (m[i][j] - s) / l[j][j];
                }
            }
        }
        Ok(())
    }
}

/// The sections every scenario has: `[graph]`, `[ipc]`, `[launcher]`, `[processes]`. One
/// path for both scenarios, so an arm graph accepts exactly what a wheelchair graph accepts.
pub(crate) fn validate_common(file: &str, common: &crate::Common<'_>) -> Result<(), ConfigError> {
    graph(file, common.graph)?;
    ipc(file, common.ipc)?;
    launcher(file, common.launcher)?;
    recorder(file, common.recorder, common.processes)?;
    processes(file, common.processes)
}

/// `[recorder]`: a file when enabled; the name `recorder` is the launcher's.
fn recorder(
    file: &str,
    r: &crate::RecorderSection,
    processes: &std::collections::BTreeMap<String, crate::ProcessSpec>,
) -> Result<(), ConfigError> {
    if let Some(p) = &r.path {
        if p.is_empty() || p.len() > 4096 || p.contains('\0') {
            return Err(ConfigError::invalid(
                file,
                "recorder.path",
                "a file path (1..=4096 bytes)",
                format!("{p:?}"),
            ));
        }
    } else if r.enabled {
        return Err(ConfigError::invalid(
            file,
            "recorder.path",
            "a file path when recorder.enabled = true",
            "nothing",
        ));
    }
    if r.enabled && processes.contains_key(RECORDER_PROCESS) {
        return Err(ConfigError::invalid(
            file,
            "processes.recorder",
            "no process named `recorder` when recorder.enabled = true (the launcher adds it)",
            "one",
        ));
    }
    Ok(())
}

/// The name of the process the launcher adds for `[recorder]` / `stack launch --record`.
pub const RECORDER_PROCESS: &str = "recorder";

/// `[graph]`.
fn graph(file: &str, g: &crate::GraphSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    if let Some(d) = g.duration_s {
        c.in_range("graph.duration_s", d, 0.001, 86400.0)?;
    }
    Ok(())
}

/// `[ipc]`: instance name and root directory.
fn ipc(file: &str, ipc: &crate::IpcSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    let inst = &ipc.instance;
    c.require(
        "ipc.instance",
        !inst.is_empty()
            && inst.len() <= 24
            && inst
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_'),
        "1..=24 characters of [a-z0-9_]",
        format!("{inst:?}"),
    )?;
    if let Some(root) = &ipc.root {
        c.require(
            "ipc.root",
            root.starts_with('/') && !root.contains(' ') && root.len() <= 200,
            "an absolute directory path without spaces (at most 200 bytes)",
            format!("{root:?}"),
        )?;
    }
    Ok(())
}

/// `[launcher]`.
fn launcher(file: &str, l: &crate::LauncherSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("launcher.stop_timeout_ms", l.stop_timeout_ms, 1.0, 60000.0)?;
    c.in_range(
        "launcher.status_interval_ms",
        l.status_interval_ms,
        10.0,
        60000.0,
    )?;
    Ok(())
}

/// `[processes]`: names, binaries, restart settings.
fn processes(
    file: &str,
    procs: &std::collections::BTreeMap<String, crate::ProcessSpec>,
) -> Result<(), ConfigError> {
    let c = Checker { file };
    if procs.is_empty() {
        return Err(ConfigError::invalid(
            file,
            "processes",
            "at least one process",
            "none",
        ));
    }
    for (name, spec) in procs {
        if name.is_empty()
            || name.len() > 32
            || !name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(ConfigError::invalid(
                file,
                format!("processes.{name}"),
                "a name of 1..=32 characters [A-Za-z0-9_-]",
                format!("{name:?}"),
            ));
        }
        if spec.binary.trim().is_empty() {
            return Err(ConfigError::invalid(
                file,
                format!("processes.{name}.binary"),
                "a non-empty executable name or path",
                "\"\"",
            ));
        }
        c.in_range(
            &format!("processes.{name}.backoff_ms"),
            spec.backoff_ms,
            0.0,
            60_000.0,
        )?;
        c.in_range(
            &format!("processes.{name}.hang_timeout_ms"),
            spec.hang_timeout_ms,
            50.0,
            3_600_000.0,
        )?;
        c.in_range(
            &format!("processes.{name}.startup_timeout_ms"),
            spec.startup_timeout_ms,
            50.0,
            3_600_000.0,
        )?;
        c.int_in_range(
            &format!("processes.{name}.max_restarts"),
            spec.max_restarts.into(),
            0,
            1000,
        )?;
        if let Some(rt) = &spec.realtime {
            rt.validate(file, &format!("processes.{name}.realtime"))?;
        }
    }
    Ok(())
}

impl WheelchairConfig {
    /// Checks everything serde cannot; `file` names the config in errors.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        validate_common(file, &self.common())?;
        model(file, &self.model)?;
        plant(file, &self.plant)?;
        range_sensor(file, &self.plant.range_sensor)?;
        world(file, &self.world)?;
        guard(file, &self.guard, &self.plant)?;
        reference(file, &self.reference)?;
        mpc(file, &self.mpc, &self.model, &self.plant)?;
        dac(file, &self.dac, &self.mpc)?;
        if let Some(o) = &self.odrive {
            crate::odrive::validate(file, o)?;
        }
        bmi(file, &self.bmi)
    }
}

/// `[model]`: the wheelchair of seed 000 eq. (1).
fn model(file: &str, m: &crate::WheelchairParams) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("model.mass_kg", m.mass, 1.0, 1000.0)?;
    c.in_range("model.wheel_inertia", m.wheel_inertia, 1e-5, 100.0)?;
    c.in_range("model.yaw_inertia", m.yaw_inertia, 1e-4, 1000.0)?;
    c.in_range("model.wheel_radius_m", m.wheel_radius, 0.01, 2.0)?;
    c.in_range("model.half_track_m", m.half_track, 0.02, 2.0)?;
    c.in_range("model.friction", m.friction, 0.0, 100.0)?;
    Ok(())
}

/// `[plant]`: the simulated wheelchair.
fn plant(file: &str, p: &crate::PlantSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("plant.rate_hz", p.rate_hz, 1.0, 10000.0)?;
    c.in_range("plant.true_half_track_m", p.true_half_track_m, 0.02, 2.0)?;
    c.in_range("plant.true_friction", p.true_friction, 0.0, 100.0)?;
    c.in_range("plant.chair_radius_m", p.chair_radius_m, 0.05, 5.0)?;
    for (i, v) in p.initial_pose.iter().enumerate() {
        c.in_range(&format!("plant.initial_pose[{i}]"), *v, -1e6, 1e6)?;
    }
    c.in_range("plant.watchdog_ms", p.watchdog_ms, 1.0, 10000.0)?;
    c.in_range("plant.brake_torque_nm", p.brake_torque_nm, 0.01, 10_000.0)?;
    c.in_range("plant.torque_limit_nm", p.torque_limit_nm, 0.01, 10_000.0)?;
    if p.brake_torque_nm > p.torque_limit_nm {
        return Err(ConfigError::invalid(
            file,
            "plant.brake_torque_nm",
            format!("<= plant.torque_limit_nm ({})", p.torque_limit_nm),
            p.brake_torque_nm,
        ));
    }
    Ok(())
}

/// `[plant.range_sensor]`: the simulated scanner.
fn range_sensor(file: &str, r: &crate::RangeSensorSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("plant.range_sensor.rate_hz", r.rate_hz, 1.0, 1000.0)?;
    c.int_in_range(
        "plant.range_sensor.beams",
        r.beams as u64,
        1,
        stack_max_beams() as u64,
    )?;
    c.in_range("plant.range_sensor.fov_deg", r.fov_deg, 1.0, 360.0)?;
    c.in_range("plant.range_sensor.max_range_m", r.max_range_m, 0.1, 1000.0)?;
    c.in_range("plant.range_sensor.noise_m", r.noise_m, 0.0, 1.0)?;
    c.in_range("plant.range_sensor.beam_dropout", r.beam_dropout, 0.0, 1.0)?;
    c.in_range("plant.range_sensor.scan_dropout", r.scan_dropout, 0.0, 1.0)?;
    Ok(())
}

/// The most beams a scan sample carries (`stack_ipc::MAX_BEAMS`; the config crate does not
/// depend on the wire crate).
const fn stack_max_beams() -> usize {
    360
}

/// `[guard]`.
fn guard(file: &str, g: &crate::GuardSection, p: &crate::PlantSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("guard.margin_m", g.margin_m, 0.0, 5.0)?;
    c.in_range("guard.reaction_ms", g.reaction_ms, 0.0, 1000.0)?;
    c.in_range("guard.decel_mps2", g.decel_mps2, 0.05, 10.0)?;
    c.in_range("guard.yaw_decel_radps2", g.yaw_decel_radps2, 0.05, 20.0)?;
    c.in_range("guard.range_stale_ms", g.range_stale_ms, 1.0, 10_000.0)?;
    c.in_range(
        "guard.release_lookahead_s",
        g.release_lookahead_s,
        0.0,
        10.0,
    )?;
    let scan_ms = 1e3 / p.range_sensor.rate_hz;
    if g.enabled && g.range_stale_ms < scan_ms {
        return Err(ConfigError::invalid(
            file,
            "guard.range_stale_ms",
            format!(">= one scan period ({scan_ms} ms at plant.range_sensor.rate_hz)"),
            g.range_stale_ms,
        ));
    }
    Ok(())
}

/// `[world]`: obstacles.
fn world(file: &str, w: &crate::WorldSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    for (i, o) in w.obstacles.iter().enumerate() {
        c.finite(&format!("world.obstacles[{i}].x_m"), o.x_m)?;
        c.finite(&format!("world.obstacles[{i}].y_m"), o.y_m)?;
        c.in_range(
            &format!("world.obstacles[{i}].radius_m"),
            o.radius_m,
            0.01,
            100.0,
        )?;
        c.in_range(
            &format!("world.obstacles[{i}].appear_at_s"),
            o.appear_at_s,
            0.0,
            86_400.0,
        )?;
    }
    Ok(())
}

/// `[reference]`: path following and the half-oval evasion.
fn reference(file: &str, r: &crate::ReferenceSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("reference.cruise_speed_mps", r.cruise_speed_mps, 0.01, 10.0)?;
    c.in_range("reference.lookahead_m", r.lookahead_m, 0.01, 100.0)?;
    c.in_range(
        "reference.evasion_length_m",
        r.evasion_length_m,
        0.1,
        1000.0,
    )?;
    c.in_range(
        "reference.evasion_radius_min_m",
        r.evasion_radius_min_m,
        0.01,
        100.0,
    )?;
    c.in_range(
        "reference.evasion_radius_max_m",
        r.evasion_radius_max_m,
        0.01,
        100.0,
    )?;
    if r.evasion_radius_max_m < r.evasion_radius_min_m {
        return Err(ConfigError::invalid(
            file,
            "reference.evasion_radius_max_m",
            format!(
                ">= reference.evasion_radius_min_m ({})",
                r.evasion_radius_min_m
            ),
            r.evasion_radius_max_m,
        ));
    }
    c.in_range(
        "reference.max_yaw_rate_radps",
        r.max_yaw_rate_radps,
        0.01,
        50.0,
    )?;
    Ok(())
}

/// `[mpc]` and `[mpc.minimax]`. A flat list: one check per key in the section's order, so a
/// key's range is found by its name; long because the section is, not because it does several
/// things.
fn mpc(
    file: &str,
    mpc: &crate::MpcSection,
    model: &crate::WheelchairParams,
    p: &crate::PlantSection,
) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("mpc.rate_hz", mpc.rate_hz, 0.1, 1000.0)?;
    c.int_in_range("mpc.horizon", mpc.horizon as u64, 1, 64)?;
    c.require(
        "mpc.horizon",
        mpc.controller != crate::Controller::MinimaxExact || mpc.horizon <= crate::MAX_EXACT_HORIZON,
        &format!(
            "1..={} with mpc.controller = \"minimax-exact\" (its Newton matrix has side about 2 N^2)",
            crate::MAX_EXACT_HORIZON
        ),
        mpc.horizon,
    )?;
    c.spd("mpc.q", &mpc.q, 2)?;
    c.spd("mpc.r", &mpc.r, 2)?;
    c.in_range("mpc.u_max_nm", mpc.u_max_nm, 0.01, 10_000.0)?;
    if mpc.u_max_nm > p.torque_limit_nm {
        return Err(ConfigError::invalid(
            file,
            "mpc.u_max_nm",
            format!("<= plant.torque_limit_nm ({})", p.torque_limit_nm),
            mpc.u_max_nm,
        ));
    }
    if let Some(d) = mpc.deadline_ms {
        c.in_range("mpc.deadline_ms", d, 0.1, 60000.0)?;
    }
    c.in_range("mpc.state_stale_ms", mpc.state_stale_ms, 1.0, 60000.0)?;
    match (&mpc.minimax, mpc.controller) {
        (None, crate::Controller::MinimaxRt | crate::Controller::MinimaxExact) => {
            return Err(ConfigError::invalid(
                file,
                "mpc.minimax",
                "a [mpc.minimax] table for a minimax controller",
                "none",
            ));
        }
        (Some(mm), _) => {
            for (key, r) in [
                ("mpc.minimax.half_track_range_m", mm.half_track_range_m),
                ("mpc.minimax.friction_range", mm.friction_range),
            ] {
                c.require(
                    key,
                    r[0].is_finite()
                        && r[1].is_finite()
                        && 0.0 < r[0]
                        && r[0] <= r[1]
                        && r[1] <= SANE_MAX,
                    "[lo, hi] with 0 < lo <= hi <= 1e12",
                    format_args!("{r:?}"),
                )?;
            }
            if !(mm.half_track_range_m[0]..=mm.half_track_range_m[1]).contains(&model.half_track) {
                return Err(ConfigError::invalid(
                    file,
                    "mpc.minimax.half_track_range_m",
                    format!(
                        "a range containing model.half_track_m ({})",
                        model.half_track
                    ),
                    format!("{:?}", mm.half_track_range_m),
                ));
            }
            if let Some(eps) = mm.exact_guide_weight {
                c.in_range("mpc.minimax.exact_guide_weight", eps, 1e-9, 1e3)?;
            }
            if !(mm.friction_range[0]..=mm.friction_range[1]).contains(&model.friction) {
                return Err(ConfigError::invalid(
                    file,
                    "mpc.minimax.friction_range",
                    format!("a range containing model.friction ({})", model.friction),
                    format!("{:?}", mm.friction_range),
                ));
            }
            c.positive("mpc.minimax.envelope_v_mps", mm.envelope_v_mps)?;
            c.positive("mpc.minimax.envelope_omega_radps", mm.envelope_omega_radps)?;
            c.positive("mpc.minimax.disturbance_scale", mm.disturbance_scale)?;
            c.positive("mpc.minimax.noise[0]", mm.noise[0])?;
            c.positive("mpc.minimax.noise[1]", mm.noise[1])?;
            if mm.state_estimate.is_some() && mpc.controller == crate::Controller::MinimaxExact {
                return Err(ConfigError::invalid(
                    file,
                    "mpc.minimax.state_estimate",
                    "absent for minimax-exact (the state-estimate ellipsoid is supported by minimax-rt)",
                    "a bound",
                ));
            }
            if let Some(se) = mm.state_estimate {
                c.positive("mpc.minimax.state_estimate[0]", se[0])?;
                c.positive("mpc.minimax.state_estimate[1]", se[1])?;
            }
        }
        (None, _) => {}
    }
    c.in_range("mpc.bmi_stale_ms", mpc.bmi_stale_ms, 1.0, 60000.0)?;
    Ok(())
}

/// `[dac]`: the adaptive DA converter.
fn dac(file: &str, dac: &crate::DacSection, mpc: &crate::MpcSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("dac.rate_hz", dac.rate_hz, 1.0, 10000.0)?;
    if dac.rate_hz < mpc.rate_hz {
        return Err(ConfigError::invalid(
            file,
            "dac.rate_hz",
            format!(">= mpc.rate_hz ({})", mpc.rate_hz),
            dac.rate_hz,
        ));
    }
    c.require(
        "dac.orders",
        !dac.orders.is_empty() && dac.orders.iter().all(|&o| o <= 2),
        "a non-empty subset of [0, 1, 2]",
        format_args!("{:?}", dac.orders),
    )?;
    c.int_in_range("dac.sections", dac.sections as u64, 1, 100)?;
    c.in_range("dac.state_stale_ms", dac.state_stale_ms, 1.0, 60000.0)?;
    c.positive("dac.safe_stop_decel_mps2", dac.safe_stop_decel_mps2)?;
    c.positive(
        "dac.safe_stop_yaw_decel_radps2",
        dac.safe_stop_yaw_decel_radps2,
    )?;
    Ok(())
}

/// `[bmi]`: the command source.
fn bmi(file: &str, b: &crate::BmiSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    c.in_range("bmi.rate_hz", b.rate_hz, 0.1, 1000.0)?;
    match (&b.eeg, b.source) {
        (None, crate::BmiSource::Eeg | crate::BmiSource::Lsl) => {
            return Err(ConfigError::invalid(
                file,
                "bmi.eeg",
                format!("a [bmi.eeg] table for source = {}", source_name(b.source)),
                "none",
            ));
        }
        (Some(e), _) => {
            if e.model.trim().is_empty() {
                return Err(ConfigError::invalid(
                    file,
                    "bmi.eeg.model",
                    "a model file path",
                    "\"\"",
                ));
            }
            c.in_range("bmi.eeg.stale_ms", e.stale_ms, 1.0, 60000.0)?;
            c.in_range("bmi.eeg.hold_ms", e.hold_ms, 0.0, 60000.0)?;
            c.in_range("bmi.eeg.threshold", e.threshold, 0.0, 1.0)?;
            c.in_range("bmi.eeg.refractory_ms", e.refractory_ms, 0.0, 600000.0)?;
            if let Some(t) = e.source_stops_after_s {
                c.in_range("bmi.eeg.source_stops_after_s", t, 0.001, 86400.0)?;
            }
            if e.replay == crate::EegReplay::Cued && e.recording.is_none() {
                return Err(ConfigError::invalid(
                    file,
                    "bmi.eeg.recording",
                    "an EDF+ recording for replay = \"cued\"",
                    "none",
                ));
            }
        }
        (None, _) => {}
    }
    lsl(file, b)?;
    for (i, s) in b.script.iter().enumerate() {
        c.in_range(&format!("bmi.script[{i}].at_s"), s.at_s, 0.0, 86_400.0)?;
        c.require(
            &format!("bmi.script[{i}].class"),
            matches!(s.class, -1..=1),
            "-1, 0 or 1",
            s.class,
        )?;
        c.in_range(&format!("bmi.script[{i}].value"), s.value, 0.0, 1.0)?;
        c.in_range(
            &format!("bmi.script[{i}].hold_s"),
            s.hold_s,
            0.001,
            86_400.0,
        )?;
    }
    Ok(())
}

fn source_name(s: crate::BmiSource) -> &'static str {
    match s {
        crate::BmiSource::Scripted => "\"scripted\"",
        crate::BmiSource::Eeg => "\"eeg\"",
        crate::BmiSource::Lsl => "\"lsl\"",
    }
}

/// A name or address that goes into an LSL query or `lsl_api.cfg` set: 1..=200 printable
/// characters; `extra` are further characters it may not hold.
fn lsl_text(file: &str, key: &str, v: &str, extra: &[char]) -> Result<(), ConfigError> {
    let bad = v.chars().find(|ch| ch.is_control() || extra.contains(ch));
    if v.trim().is_empty() || v.chars().count() > 200 || bad.is_some() {
        let what = if extra.is_empty() {
            "1 to 200 printable characters"
        } else {
            "1 to 200 printable characters without spaces, commas or braces"
        };
        return Err(ConfigError::invalid(file, key, what, format!("{v:?}")));
    }
    Ok(())
}

/// `[bmi.lsl]` (the EEG source's LSL stream, only with source = "lsl") and
/// `[bmi.decisions_outlet]` (only with a classifier, source = "eeg" or "lsl").
fn lsl(file: &str, b: &crate::BmiSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    match (&b.lsl, b.source) {
        (None, crate::BmiSource::Lsl) => {
            return Err(ConfigError::invalid(
                file,
                "bmi.lsl",
                "a [bmi.lsl] table (the stream to read) for source = \"lsl\"",
                "none",
            ));
        }
        (Some(_), crate::BmiSource::Scripted | crate::BmiSource::Eeg) => {
            return Err(ConfigError::invalid(
                file,
                "bmi.lsl",
                "no [bmi.lsl] table unless source = \"lsl\"",
                format!("a table with source = {}", source_name(b.source)),
            ));
        }
        (Some(l), _) => {
            if l.stream_name.is_none() && l.stream_type.is_none() {
                return Err(ConfigError::invalid(
                    file,
                    "bmi.lsl",
                    "stream_name, stream_type or both",
                    "neither",
                ));
            }
            if let Some(n) = &l.stream_name {
                lsl_text(file, "bmi.lsl.stream_name", n, &[])?;
            }
            if let Some(t) = &l.stream_type {
                lsl_text(file, "bmi.lsl.stream_type", t, &[])?;
            }
            c.in_range(
                "bmi.lsl.resolve_timeout_ms",
                l.resolve_timeout_ms,
                100.0,
                60000.0,
            )?;
            c.in_range("bmi.lsl.stall_ms", l.stall_ms, 10.0, 60000.0)?;
            if l.known_peers.len() > 64 {
                return Err(ConfigError::invalid(
                    file,
                    "bmi.lsl.known_peers",
                    "at most 64 hosts",
                    l.known_peers.len(),
                ));
            }
            for (i, p) in l.known_peers.iter().enumerate() {
                lsl_text(
                    file,
                    &format!("bmi.lsl.known_peers[{i}]"),
                    p,
                    &[' ', ',', '{', '}'],
                )?;
            }
            if let Some(e) = &b.eeg
                && e.recording.is_some()
            {
                return Err(ConfigError::invalid(
                    file,
                    "bmi.eeg.recording",
                    "no recording with source = \"lsl\" (the EEG comes from [bmi.lsl])",
                    "a recording",
                ));
            }
        }
        (None, _) => {}
    }
    if let Some(o) = &b.decisions_outlet {
        if b.source == crate::BmiSource::Scripted {
            return Err(ConfigError::invalid(
                file,
                "bmi.decisions_outlet",
                "source = \"eeg\" or \"lsl\" (the classifier's decisions)",
                "source = \"scripted\"",
            ));
        }
        lsl_text(file, "bmi.decisions_outlet.name", &o.name, &[])?;
        if let Some(id) = &o.source_id {
            lsl_text(file, "bmi.decisions_outlet.source_id", id, &[])?;
        }
    }
    Ok(())
}
