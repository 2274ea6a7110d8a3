//! The simulated ODrive's protocol side: two axes with the registers the driver uses, answering
//! ASCII lines as firmware 0.5.x does (`Firmware/communication/ascii_protocol.cpp`): checksum
//! checked when present (a mismatch is dropped silently), `;` starts a comment, `c`/`f`/`r`/`w`/
//! `u`/`sc`, the replies `invalid command format`, `invalid motor N`, `invalid property`,
//! `unknown command`; and the axis watchdog (`config.enable_watchdog`, `config.watchdog_timeout`):
//! unfed for longer than the timeout in closed loop, the axis sets `WATCHDOG_TIMER_EXPIRED` and
//! goes idle (zero torque).

use stack_odrive::axis::{
    CONTROL_MODE_TORQUE, ERROR_WATCHDOG_TIMER_EXPIRED, STATE_CLOSED_LOOP, STATE_IDLE,
};
use stack_odrive::codec;

/// One axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// `current_state`.
    pub state: u32,
    /// `error`.
    pub error: u32,
    /// `controller.config.control_mode`.
    pub control_mode: u32,
    /// `controller.input_torque`, N m (motor).
    pub input_torque: f64,
    /// `motor.config.torque_lim`, N m.
    pub torque_lim: f64,
    /// `config.enable_watchdog`.
    pub enable_watchdog: bool,
    /// `config.watchdog_timeout`, s.
    pub watchdog_timeout: f64,
    /// When the watchdog was last fed, s.
    pub last_feed: f64,
    /// `encoder.pos_estimate`, turns.
    pub pos: f64,
    /// `encoder.vel_estimate`, turns/s.
    pub vel: f64,
}

impl Default for Axis {
    fn default() -> Self {
        Self {
            state: STATE_IDLE,
            error: 0,
            control_mode: 3,
            input_torque: 0.0,
            torque_lim: 1e3,
            enable_watchdog: false,
            watchdog_timeout: 0.0,
            last_feed: 0.0,
            pos: 0.0,
            vel: 0.0,
        }
    }
}

impl Axis {
    fn feed(&mut self, now: f64) {
        self.last_feed = now;
    }

    fn go_idle(&mut self) {
        self.state = STATE_IDLE;
        self.input_torque = 0.0;
    }

    /// The motor torque applied now: Some in closed-loop torque control, None when idle (the
    /// motor is off).
    pub fn torque(&self) -> Option<f64> {
        (self.state == STATE_CLOSED_LOOP && self.control_mode == CONTROL_MODE_TORQUE)
            .then(|| self.input_torque.clamp(-self.torque_lim, self.torque_lim))
    }
}

/// The drive: two axes.
#[derive(Debug, Clone, Default)]
pub struct Drive {
    /// Axis 0 and 1.
    pub axes: [Axis; 2],
    /// False: the watchdog never expires (a negative control).
    pub watchdog_broken: bool,
    /// Times an axis's watchdog expired.
    pub watchdog_trips: u64,
}

/// A reply line: body and the framing the firmware adds.
fn respond(body: &str, with_checksum: bool) -> String {
    if with_checksum {
        format!("{body}*{}\r\n", codec::checksum(body.as_bytes()))
    } else {
        format!("{body}\r\n")
    }
}

/// `%f` as the firmware prints it (six decimals).
fn pf(v: f64) -> String {
    format!("{v:.6}")
}

impl Drive {
    /// Handles one received line (without its end-of-line byte) at time `now` (s); returns the
    /// reply, if the command has one.
    pub fn handle(&mut self, line: &[u8], now: f64) -> Option<String> {
        let mut line = line;
        if let Some(i) = line.iter().position(|&b| b == b';') {
            line = &line[..i];
        }
        let line = &line[..line.len().min(codec::MAX_LINE)];
        let (body, ck) = match line.iter().position(|&b| b == b'*') {
            Some(star) => {
                let computed = codec::checksum(&line[..star]);
                let digits = std::str::from_utf8(&line[star + 1..]).ok()?;
                let digits: String = digits.chars().take_while(|c| c.is_ascii_digit()).collect();
                if digits.parse::<u32>().ok()? != computed as u32 {
                    return None; // the firmware drops a line with a wrong checksum
                }
                (&line[..star], true)
            }
            None => (line, false),
        };
        let text = String::from_utf8_lossy(body);
        let words: Vec<&str> = text.split_whitespace().collect();
        let reply = |s: &str| Some(respond(s, ck));
        let first = text.chars().next()?;
        let axis_arg = |w: &[&str]| -> Result<usize, String> {
            let n: u32 = w
                .get(1)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| "invalid command format".to_string())?;
            if n >= 2 {
                Err(format!("invalid motor {n}"))
            } else {
                Ok(n as usize)
            }
        };
        match first {
            'c' => {
                let a = match axis_arg(&words) {
                    Ok(a) => a,
                    Err(e) => return reply(&e),
                };
                let Some(t) = words.get(2).and_then(|s| s.parse::<f64>().ok()) else {
                    return reply("invalid command format");
                };
                let ax = &mut self.axes[a];
                ax.control_mode = CONTROL_MODE_TORQUE;
                ax.input_torque = if t.is_finite() { t } else { 0.0 };
                ax.feed(now);
                None
            }
            'f' => match axis_arg(&words) {
                Ok(a) => reply(&format!(
                    "{} {}",
                    pf(self.axes[a].pos),
                    pf(self.axes[a].vel)
                )),
                Err(e) => reply(&e),
            },
            'u' => match axis_arg(&words) {
                Ok(a) => {
                    self.axes[a].feed(now);
                    None
                }
                Err(e) => reply(&e),
            },
            's' => {
                if text.as_bytes().get(1) == Some(&b'c') {
                    for ax in &mut self.axes {
                        ax.error = 0;
                    }
                }
                None
            }
            'r' => match words.get(1) {
                None => reply("invalid command format"),
                Some(p) => match self.read(p) {
                    Some(v) => reply(&v.chars().take(9).collect::<String>()),
                    None => reply("invalid property"),
                },
            },
            'w' => match (words.get(1), words.get(2)) {
                (None, _) => reply("invalid command format"),
                (Some(p), v) => {
                    if self.write(p, v.copied().unwrap_or(""), now) {
                        None
                    } else {
                        reply("invalid property")
                    }
                }
            },
            _ => reply("unknown command"),
        }
    }

    fn split(p: &str) -> Option<(usize, &str)> {
        let rest = p.strip_prefix("axis")?;
        let (n, field) = rest.split_once('.')?;
        let a: usize = n.parse().ok().filter(|&a| a < 2)?;
        Some((a, field))
    }

    fn read(&self, p: &str) -> Option<String> {
        let (a, field) = Self::split(p)?;
        let ax = &self.axes[a];
        Some(match field {
            "error" => ax.error.to_string(),
            "current_state" => ax.state.to_string(),
            "requested_state" => "0".into(),
            "controller.config.control_mode" => ax.control_mode.to_string(),
            "config.enable_watchdog" => (ax.enable_watchdog as u8).to_string(),
            "config.watchdog_timeout" => format!("{}", ax.watchdog_timeout),
            "motor.config.torque_lim" => format!("{}", ax.torque_lim),
            "encoder.pos_estimate" => pf(ax.pos),
            "encoder.vel_estimate" => pf(ax.vel),
            _ => return None,
        })
    }

    fn write(&mut self, p: &str, v: &str, now: f64) -> bool {
        let Some((a, field)) = Self::split(p) else {
            return false;
        };
        let num = v.parse::<f64>().ok().filter(|x| x.is_finite());
        let int = v.parse::<u32>().ok();
        let ax = &mut self.axes[a];
        match (field, num, int) {
            ("requested_state", _, Some(s)) => {
                if s == STATE_CLOSED_LOOP {
                    // An axis with an error refuses to arm and stays idle.
                    if ax.error == 0 {
                        ax.state = STATE_CLOSED_LOOP;
                        ax.feed(now);
                    }
                } else if s == STATE_IDLE {
                    ax.go_idle();
                }
                true
            }
            ("error", _, Some(e)) => {
                ax.error = e;
                true
            }
            ("controller.config.control_mode", _, Some(m)) => {
                ax.control_mode = m;
                true
            }
            ("config.enable_watchdog", _, Some(b)) => {
                ax.enable_watchdog = b != 0;
                true
            }
            ("config.watchdog_timeout", Some(t), _) => {
                ax.watchdog_timeout = t.max(0.0);
                true
            }
            ("motor.config.torque_lim", Some(t), _) => {
                ax.torque_lim = t.abs();
                true
            }
            // A known property with a value it cannot take: the firmware answers nothing useful
            // either; we say so.
            _ => false,
        }
    }

    /// The watchdog check of one control step at `now`, s.
    pub fn tick(&mut self, now: f64) {
        for ax in &mut self.axes {
            if ax.state == STATE_CLOSED_LOOP
                && ax.enable_watchdog
                && ax.watchdog_timeout > 0.0
                && !self.watchdog_broken
                && now - ax.last_feed > ax.watchdog_timeout
            {
                ax.error |= ERROR_WATCHDOG_TIMER_EXPIRED;
                ax.go_idle();
                self.watchdog_trips += 1;
            }
        }
    }

    /// Raises `flags` on `axis` (an injected fault): the axis goes idle.
    pub fn raise(&mut self, axis: usize, flags: u32) {
        if let Some(ax) = self.axes.get_mut(axis) {
            ax.error |= flags;
            ax.go_idle();
        }
    }

    /// Both axes idle (a lost port or a reset).
    pub fn idle_all(&mut self) {
        for ax in &mut self.axes {
            ax.go_idle();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(d: &mut Drive, now: f64) {
        for l in [
            "w axis0.config.watchdog_timeout 0.1",
            "w axis0.config.enable_watchdog 1",
            "w axis0.controller.config.control_mode 1",
            "w axis0.requested_state 8",
        ] {
            assert_eq!(d.handle(l.as_bytes(), now), None, "{l}");
        }
    }

    #[test]
    fn answers_as_the_firmware_does() {
        let mut d = Drive::default();
        d.axes[1].pos = 1.5;
        d.axes[1].vel = -0.25;
        assert_eq!(
            d.handle(b"f 1", 0.0).as_deref(),
            Some("1.500000 -0.250000\r\n")
        );
        // "f 1" with its checksum (Python: reduce(xor, b"f 1") = 119, of the reply 14).
        assert_eq!(
            d.handle(b"f 1*119", 0.0).as_deref(),
            Some("1.500000 -0.250000*14\r\n")
        );
        assert_eq!(
            d.handle(b"f 1*120", 0.0),
            None,
            "a wrong checksum is dropped"
        );
        assert_eq!(
            d.handle(b"f 2", 0.0).as_deref(),
            Some("invalid motor 2\r\n")
        );
        assert_eq!(
            d.handle(b"c 0", 0.0).as_deref(),
            Some("invalid command format\r\n")
        );
        assert_eq!(d.handle(b"x", 0.0).as_deref(), Some("unknown command\r\n"));
        assert_eq!(
            d.handle(b"r axis0.nothing", 0.0).as_deref(),
            Some("invalid property\r\n")
        );
        assert_eq!(
            d.handle(b"r axis0.error ; a comment", 0.0).as_deref(),
            Some("0\r\n")
        );
        assert_eq!(
            d.handle(b"r axis1.current_state", 0.0).as_deref(),
            Some("1\r\n")
        );
    }

    #[test]
    fn the_watchdog_idles_an_unfed_axis_and_a_broken_one_does_not() {
        for broken in [false, true] {
            let mut d = Drive {
                watchdog_broken: broken,
                ..Drive::default()
            };
            arm(&mut d, 0.0);
            d.handle(b"c 0 2.5", 0.0);
            assert_eq!(d.axes[0].torque(), Some(2.5));
            d.tick(0.1);
            assert_eq!(
                d.axes[0].torque(),
                Some(2.5),
                "fed 0.1 s ago: within the timeout"
            );
            d.tick(0.1011);
            if broken {
                assert_eq!(
                    d.axes[0].torque(),
                    Some(2.5),
                    "negative control: torque stays on"
                );
                assert_eq!(d.watchdog_trips, 0);
            } else {
                assert_eq!(d.axes[0].torque(), None);
                assert_eq!(d.axes[0].error, ERROR_WATCHDOG_TIMER_EXPIRED);
                assert_eq!(d.handle(b"r axis0.error", 0.2).as_deref(), Some("2048\r\n"));
                d.handle(b"w axis0.requested_state 8", 0.2);
                assert_eq!(d.axes[0].torque(), None, "an axis with an error stays idle");
                d.handle(b"sc", 0.2);
                d.handle(b"w axis0.requested_state 8", 0.2);
                d.handle(b"c 0 1.0", 0.2);
                assert_eq!(d.axes[0].torque(), Some(1.0), "cleared and re-armed");
            }
        }
    }

    #[test]
    fn garbage_never_panics() {
        let mut d = Drive::default();
        let junk: Vec<u8> = (0..5000u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 7) as u8)
            .collect();
        for chunk in junk.chunks(13) {
            let _ = d.handle(chunk, 0.0);
        }
        let _ = d.handle(b"c 0 nan", 0.0);
        let _ = d.handle(b"w axis0.config.watchdog_timeout inf", 0.0);
        assert!(
            d.axes
                .iter()
                .all(|a| a.input_torque.is_finite() && a.watchdog_timeout.is_finite())
        );
    }
}
