//! `[odrive]`: the ODrive driver of the HIL graph (two wheel axes in torque mode over the ODrive
//! ASCII protocol, firmware 0.5.x) and `[odrive.sim]`, the simulated drive's fault injection.
//! The link budget ([`link_budget`]) is checked here, at load, so `stack launch` refuses a rate
//! the serial line cannot carry before any process starts.

use crate::ConfigError;
use crate::validate::Checker;
use serde::{Deserialize, Serialize};

/// `[odrive]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdriveSection {
    /// Serial device of the drive (the simulated drive makes this path a symlink to its pty).
    pub port: String,
    /// Line rate, baud (8N1: 10 bits per byte).
    pub baud: u32,
    /// Command/feedback cycles per second (each: two `c`, two `f` and their replies).
    pub rate_hz: f64,
    /// ODrive axis of the right wheel (0 or 1).
    pub right_axis: u8,
    /// ODrive axis of the left wheel (0 or 1).
    pub left_axis: u8,
    /// +1 or -1: the sign from the right wheel's forward rotation to its motor's turns.
    pub right_sign: i8,
    /// +1 or -1: the sign from the left wheel's forward rotation to its motor's turns.
    pub left_sign: i8,
    /// Motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Half the wheel track the odometry uses, m (the calibrated geometry of the real chair).
    pub half_track_m: f64,
    /// Largest wheel torque the driver commands, N m (clamped before it is sent).
    pub torque_limit_nm: f64,
    /// The driver's own watchdog: an actuator command older than this sets the axes idle, ms.
    pub command_watchdog_ms: f64,
    /// Written to `axisN.config.watchdog_timeout` (the drive's watchdog), ms.
    pub drive_watchdog_ms: f64,
    /// How long the driver waits for a cycle's replies, ms (at most one period).
    pub reply_timeout_ms: f64,
    /// Reads of `axisN.error` and `axisN.current_state` per second.
    pub error_poll_hz: f64,
    /// Append the protocol's `*N` checksum to every line (the drive then answers with one).
    #[serde(default)]
    pub checksum: bool,
    /// Delay between attempts to (re)open the port, ms.
    pub reconnect_ms: f64,
    /// The simulated drive (`stack-odrive-sim`): protocol faults to inject.
    #[serde(default)]
    pub sim: OdriveSimSection,
}

/// `[odrive.sim]`: what the simulated ODrive injects (all off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdriveSimSection {
    /// The drive's watchdog works (false: a negative control, `enable_watchdog` is ignored).
    #[serde(default = "yes")]
    pub watchdog_works: bool,
    /// Every n-th reply is garbled (0: never).
    #[serde(default)]
    pub garble_every: u32,
    /// Every n-th reply is cut in half (0: never).
    #[serde(default)]
    pub partial_every: u32,
    /// Every reply is held back this long, ms.
    #[serde(default)]
    pub reply_delay_ms: f64,
    /// Scenario time at which the drive drops the port (closes and later reopens its pty), s.
    #[serde(default)]
    pub disconnect_at_s: Option<f64>,
    /// How long the port stays away, s.
    #[serde(default = "one")]
    pub disconnect_for_s: f64,
    /// Scenario time at which `error_flags` are raised on the right wheel's axis, s.
    #[serde(default)]
    pub error_at_s: Option<f64>,
    /// Axis error bits raised at `error_at_s` (0.5.x `AxisError`, e.g. 0x40 MOTOR_FAILED).
    #[serde(default)]
    pub error_flags: u32,
    /// Scenario time from which the right wheel's encoder reports a frozen value, s.
    #[serde(default)]
    pub freeze_encoder_at_s: Option<f64>,
}

fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}

impl Default for OdriveSimSection {
    fn default() -> Self {
        Self {
            watchdog_works: true,
            garble_every: 0,
            partial_every: 0,
            reply_delay_ms: 0.0,
            disconnect_at_s: None,
            disconnect_for_s: 1.0,
            error_at_s: None,
            error_flags: 0,
            freeze_encoder_at_s: None,
        }
    }
}

/// Longest torque line: `c N -9999.9999` (the driver prints 4 decimals; validation keeps the motor
/// torque below 1e4 N m) plus the newline.
pub const TORQUE_LINE_MAX: usize = "c 0 -9999.9999\n".len();
/// Feedback request `f N` plus the newline.
pub const FEEDBACK_REQUEST: usize = "f 0\n".len();
/// Longest feedback reply: firmware `"%f %f\r\n"`, each value with sign, up to 6 integer digits
/// (|pos| < 1e6 turns, |vel| < 1e6 turns/s) and 6 decimals.
pub const FEEDBACK_REPLY_MAX: usize = "-999999.999999 -999999.999999\r\n".len();
/// Longest property read: `r axisN.current_state` plus the newline (`axisN.error` is shorter).
pub const READ_REQUEST_MAX: usize = "r axis0.current_state\n".len();
/// Longest property reply: the firmware prints into a 10-byte buffer (9 characters) + `\r\n`.
pub const READ_REPLY_MAX: usize = 9 + 2;
/// What a checksum adds to a line: `*` and up to three digits.
pub const CHECKSUM_MAX: usize = 4;

/// The bytes one cycle needs in each direction and what the line carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBudget {
    /// Host to drive, bytes per cycle (error polls averaged in).
    pub tx_bytes_per_cycle: f64,
    /// Drive to host, bytes per cycle (error polls averaged in).
    pub rx_bytes_per_cycle: f64,
    /// What the line carries per direction, bytes/s (baud / 10 for 8N1).
    pub capacity_bytes_per_s: f64,
    /// The busier direction at `rate_hz`, bytes/s.
    pub needed_bytes_per_s: f64,
    /// The highest cycle rate within [`LINK_UTILISATION`] of the capacity, Hz.
    pub max_rate_hz: f64,
}

/// The share of the line's capacity the driver may plan to use; the rest absorbs the replies the
/// driver did not ask for (error messages) and the drive's own latency.
pub const LINK_UTILISATION: f64 = 0.8;

/// The link budget of `o`: worst-case bytes per cycle in each direction (two torque lines, two
/// feedback requests and replies, and `error_poll_hz / rate_hz` of a poll of both axes' error and
/// state), against baud / 10 bytes/s; the highest rate is where the busier direction reaches
/// [`LINK_UTILISATION`] of the line with the polls at `error_poll_hz`.
pub fn link_budget(o: &OdriveSection) -> LinkBudget {
    let ck = if o.checksum { CHECKSUM_MAX } else { 0 };
    // Per cycle: two torque lines, two feedback requests; back: two feedback replies.
    let tx_cycle = (2 * (TORQUE_LINE_MAX + ck) + 2 * (FEEDBACK_REQUEST + ck)) as f64;
    let rx_cycle = (2 * (FEEDBACK_REPLY_MAX + ck)) as f64;
    // Per poll: error and current_state of both axes, four requests and four replies.
    let tx_poll = (4 * (READ_REQUEST_MAX + ck)) as f64;
    let rx_poll = (4 * (READ_REPLY_MAX + ck)) as f64;
    let polls_per_s = o.error_poll_hz.min(o.rate_hz);
    let per_cycle = |cycle: f64, poll: f64| cycle + poll * polls_per_s / o.rate_hz;
    let capacity = o.baud as f64 / 10.0;
    let usable = LINK_UTILISATION * capacity;
    // The highest rate at which the busier direction fits: rate * cycle + polls * poll <= usable.
    let fit = |cycle: f64, poll: f64| (usable - o.error_poll_hz * poll) / cycle;
    LinkBudget {
        tx_bytes_per_cycle: per_cycle(tx_cycle, tx_poll),
        rx_bytes_per_cycle: per_cycle(rx_cycle, rx_poll),
        capacity_bytes_per_s: capacity,
        needed_bytes_per_s: o.rate_hz
            * per_cycle(tx_cycle, tx_poll).max(per_cycle(rx_cycle, rx_poll)),
        max_rate_hz: fit(tx_cycle, tx_poll)
            .min(fit(rx_cycle, rx_poll))
            .floor()
            .max(0.0),
    }
}

/// `[odrive]` and `[odrive.sim]`; `model_torque_limit` is `plant.torque_limit_nm`. A flat list:
/// one check per key in the section's order, so a key's range is found by its name; long
/// because the section is, not because it does several things.
pub(crate) fn validate(file: &str, o: &OdriveSection) -> Result<(), ConfigError> {
    let c = Checker { file };
    if o.port.is_empty() || o.port.len() > 4096 || o.port.contains('\0') {
        return Err(ConfigError::invalid(
            file,
            "odrive.port",
            "a device path",
            format!("{:?}", o.port),
        ));
    }
    c.require(
        "odrive.baud",
        (1200..=4_000_000).contains(&o.baud),
        "a baud rate in [1200, 4000000]",
        o.baud,
    )?;
    c.in_range("odrive.rate_hz", o.rate_hz, 1.0, 2000.0)?;
    for (key, axis) in [
        ("odrive.right_axis", o.right_axis),
        ("odrive.left_axis", o.left_axis),
    ] {
        c.require(key, axis <= 1, "0 or 1", axis)?;
    }
    if o.right_axis == o.left_axis {
        return Err(ConfigError::invalid(
            file,
            "odrive.left_axis",
            format!("another axis than odrive.right_axis ({})", o.right_axis),
            o.left_axis,
        ));
    }
    for (key, s) in [
        ("odrive.right_sign", o.right_sign),
        ("odrive.left_sign", o.left_sign),
    ] {
        c.require(key, s == 1 || s == -1, "1 or -1", s)?;
    }
    c.in_range("odrive.gear_ratio", o.gear_ratio, 0.01, 1000.0)?;
    c.in_range("odrive.half_track_m", o.half_track_m, 0.01, 5.0)?;
    c.in_range("odrive.torque_limit_nm", o.torque_limit_nm, 0.01, 1000.0)?;
    if o.torque_limit_nm / o.gear_ratio >= 1e4 {
        return Err(ConfigError::invalid(
            file,
            "odrive.torque_limit_nm",
            "a motor torque (torque_limit_nm / gear_ratio) below 1e4 N m",
            o.torque_limit_nm,
        ));
    }
    c.in_range(
        "odrive.command_watchdog_ms",
        o.command_watchdog_ms,
        1.0,
        10000.0,
    )?;
    c.in_range(
        "odrive.drive_watchdog_ms",
        o.drive_watchdog_ms,
        1.0,
        10000.0,
    )?;
    let period_ms = 1e3 / o.rate_hz;
    c.in_range("odrive.error_poll_hz", o.error_poll_hz, 0.1, o.rate_hz)?;
    c.in_range("odrive.reconnect_ms", o.reconnect_ms, 1.0, 60000.0)?;
    let b = link_budget(o);
    if o.rate_hz > b.max_rate_hz {
        return Err(ConfigError::invalid(
            file,
            "odrive.rate_hz",
            format!(
                "at most {} Hz at odrive.baud = {} ({:.0} bytes/cycle in the busier direction; \
                 {:.0} of {:.0} bytes/s usable), or a higher odrive.baud",
                b.max_rate_hz,
                o.baud,
                b.tx_bytes_per_cycle.max(b.rx_bytes_per_cycle),
                LINK_UTILISATION * b.capacity_bytes_per_s,
                b.capacity_bytes_per_s,
            ),
            format!(
                "{} Hz (needs {:.0} bytes/s)",
                o.rate_hz, b.needed_bytes_per_s
            ),
        ));
    }
    c.in_range(
        "odrive.reply_timeout_ms",
        o.reply_timeout_ms,
        0.1,
        period_ms,
    )?;
    let s = &o.sim;
    c.in_range("odrive.sim.reply_delay_ms", s.reply_delay_ms, 0.0, 10000.0)?;
    if let Some(t) = s.disconnect_at_s {
        c.in_range("odrive.sim.disconnect_at_s", t, 0.0, 1e6)?;
    }
    c.in_range(
        "odrive.sim.disconnect_for_s",
        s.disconnect_for_s,
        0.01,
        3600.0,
    )?;
    if let Some(t) = s.error_at_s {
        c.in_range("odrive.sim.error_at_s", t, 0.0, 1e6)?;
    }
    if let Some(t) = s.freeze_encoder_at_s {
        c.in_range("odrive.sim.freeze_encoder_at_s", t, 0.0, 1e6)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::{ConfigError, parse};

    const HIL: &str = include_str!("../wheelchair-hil.toml");

    fn with(edit: &str, by: &str) -> Result<crate::WheelchairConfig, ConfigError> {
        assert!(HIL.contains(edit), "{edit} not in the HIL config");
        parse(&HIL.replacen(edit, by, 1), "hil.toml")
    }

    /// The arithmetic by hand (8N1: baud / 10 bytes/s): out `c 0 -9999.9999*NNN\n` 19 x 2, `f 0*NNN\n`
    /// 8 x 2, a tenth of four `r axis0.current_state*NNN\n` (26); in `"%f %f*NNN\r\n"` 35 x 2, a
    /// tenth of four 9-character values with `*NNN\r\n` (15).
    #[test]
    fn the_budget_is_the_protocols_arithmetic() {
        let cfg = parse(HIL, "hil.toml").expect("the shipped HIL config loads");
        let o = cfg.odrive.expect("[odrive]");
        let b = super::link_budget(&o);
        let tx = 2.0 * 19.0 + 2.0 * 8.0 + 0.1 * 4.0 * 26.0;
        let rx = 2.0 * 35.0 + 0.1 * 4.0 * 15.0;
        assert!((b.tx_bytes_per_cycle - tx).abs() < 1e-9, "{b:?}");
        assert!((b.rx_bytes_per_cycle - rx).abs() < 1e-9, "{b:?}");
        assert_eq!(b.capacity_bytes_per_s, 11520.0);
        assert_eq!(
            b.max_rate_hz,
            ((0.8 * 11520.0 - 10.0 * 4.0 * 15.0) / 70.0f64).floor()
        );
        assert!(o.rate_hz <= b.max_rate_hz);
    }

    #[test]
    fn a_rate_the_line_cannot_carry_is_refused_naming_the_keys() {
        let e = with(
            "rate_hz = 100.0\nright_axis",
            "rate_hz = 1000.0\nright_axis",
        )
        .expect_err("1 kHz at 115200 baud does not fit")
        .to_string();
        assert!(e.starts_with("hil.toml: key `odrive.rate_hz`"), "{e}");
        assert!(
            e.contains("odrive.baud = 115200") && e.contains("at most 123 Hz"),
            "{e}"
        );
        // The same rate fits at 921600 baud.
        let ok = parse(
            &HIL.replacen(
                "rate_hz = 100.0\nright_axis",
                "rate_hz = 1000.0\nright_axis",
                1,
            )
            .replacen("baud = 115200", "baud = 921600", 1)
            .replacen("reply_timeout_ms = 5.0", "reply_timeout_ms = 0.5", 1),
            "hil.toml",
        );
        assert!(ok.is_ok(), "{ok:?}");
        // Without checksums the lines are shorter and more cycles fit.
        let cfg = with("checksum = true", "checksum = false").expect("loads");
        let b = super::link_budget(cfg.odrive.as_ref().expect("[odrive]"));
        assert_eq!(
            b.max_rate_hz,
            ((0.8 * 11520.0 - 10.0 * 4.0 * 11.0) / 62.0f64).floor()
        );
    }

    #[test]
    fn odrive_keys_are_range_checked() {
        for (from, to, key) in [
            ("right_axis = 0", "right_axis = 2", "odrive.right_axis"),
            ("left_axis = 1", "left_axis = 0", "odrive.left_axis"),
            ("left_sign = -1", "left_sign = 0", "odrive.left_sign"),
            ("baud = 115200", "baud = 100", "odrive.baud"),
            (
                "reply_timeout_ms = 5.0",
                "reply_timeout_ms = 20.0",
                "odrive.reply_timeout_ms",
            ),
            ("gear_ratio = 1.0", "gear_ratio = 0.0", "odrive.gear_ratio"),
            (
                "port = \"/tmp/stack-odrive-hil.pty\"",
                "port = \"\"",
                "odrive.port",
            ),
            (
                "reply_delay_ms = 0.0",
                "reply_delay_ms = -1.0",
                "odrive.sim.reply_delay_ms",
            ),
        ] {
            let e = with(from, to).expect_err(to);
            assert_eq!(e.key(), key, "{e}");
        }
    }
}
