//! The ODrive ASCII protocol's lines (firmware 0.5.x, `Firmware/communication/ascii_protocol.cpp`;
//! <https://docs.odriverobotics.com/v/0.5.6/ascii-protocol.html>).
//!
//! Host to drive: `c <axis> <torque>` (torque mode, feeds the watchdog, no reply), `f <axis>`
//! (answers `"%f %f"`: position in turns, velocity in turns/s), `r <property>` (answers the value,
//! at most 9 characters), `w <property> <value>` (no reply on success), `u <axis>` (feeds the
//! watchdog), `sc` (clear errors). A line ends with `\n` (the firmware also takes `\r` and `!`); an
//! optional `*N` before the end is the XOR of every byte before the `*`, in decimal; the drive then
//! answers with a checksum too. Replies end with `\r\n`. Lines longer than 256 bytes are dropped by
//! the firmware; here they are an error.

/// The firmware's `MAX_LINE_LENGTH`.
pub const MAX_LINE: usize = 256;

/// What is wrong with a line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// More than [`MAX_LINE`] bytes without an end of line.
    #[error("line longer than {MAX_LINE} bytes")]
    TooLong,
    /// Not ASCII text.
    #[error("non-ASCII or control byte 0x{0:02x}")]
    NotText(u8),
    /// A checksum that does not match the line.
    #[error("checksum {found} does not match {computed}")]
    Checksum {
        /// The `*N` on the line.
        found: String,
        /// The XOR of the bytes before `*`.
        computed: u8,
    },
    /// A checksum was expected and is absent.
    #[error("no checksum")]
    NoChecksum,
    /// The line is not the reply asked for.
    #[error("expected {expected}, found {found:?}")]
    Unexpected {
        /// What was asked for.
        expected: &'static str,
        /// The line (truncated to 40 bytes).
        found: String,
    },
}

/// The protocol's checksum: XOR of the bytes.
pub fn checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |a, b| a ^ b)
}

/// `body` as a line to send: with `*N` when `with_checksum`, and `\n`.
pub fn frame(body: &str, with_checksum: bool) -> String {
    if with_checksum {
        format!("{body}*{}\n", checksum(body.as_bytes()))
    } else {
        format!("{body}\n")
    }
}

/// The body of a torque command on `axis`, N m (printed with 4 decimals).
pub fn torque(axis: u8, nm: f64) -> String {
    // "-0.0000" would be a valid float but reads oddly in a trace.
    let nm = if nm == 0.0 { 0.0 } else { nm };
    format!("c {axis} {nm:.4}")
}

/// The body of a feedback request on `axis`.
pub fn feedback(axis: u8) -> String {
    format!("f {axis}")
}

/// The body of a property read.
pub fn read(property: &str) -> String {
    format!("r {property}")
}

/// The body of a property write.
pub fn write(property: &str, value: &str) -> String {
    format!("w {property} {value}")
}

/// The body of a watchdog feed on `axis`.
pub fn feed(axis: u8) -> String {
    format!("u {axis}")
}

/// The body of "clear errors" (`odrv.clear_errors()`).
pub const CLEAR_ERRORS: &str = "sc";

/// Checks a received line (without its `\r\n`) and strips its checksum. `want_checksum`: the host
/// sent with checksums, so the drive's reply must carry one.
pub fn unframe(line: &[u8], want_checksum: bool) -> Result<&str, LineError> {
    if line.len() > MAX_LINE {
        return Err(LineError::TooLong);
    }
    if let Some(&b) = line.iter().find(|&&b| !(0x20..0x7f).contains(&b)) {
        return Err(LineError::NotText(b));
    }
    // Checked ASCII above, so this cannot fail; map rather than unwrap all the same.
    let text = std::str::from_utf8(line).map_err(|_| LineError::NotText(0))?;
    match text.rfind('*') {
        Some(star) => {
            let (body, ck) = (&text[..star], &text[star + 1..]);
            let computed = checksum(body.as_bytes());
            match ck.parse::<u8>() {
                Ok(v) if v == computed && !ck.starts_with('+') => Ok(body),
                _ => Err(LineError::Checksum {
                    found: ck.chars().take(8).collect(),
                    computed,
                }),
            }
        }
        None if want_checksum => Err(LineError::NoChecksum),
        None => Ok(text),
    }
}

fn unexpected(expected: &'static str, body: &str) -> LineError {
    LineError::Unexpected {
        expected,
        found: body.chars().take(40).collect(),
    }
}

/// A feedback reply: position (turns) and velocity (turns/s), both finite.
pub fn parse_feedback(body: &str) -> Result<(f64, f64), LineError> {
    let mut it = body.split(' ');
    let (Some(p), Some(v), None) = (it.next(), it.next(), it.next()) else {
        return Err(unexpected("`<pos> <vel>`", body));
    };
    let num = |s: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && is_plain_float(s))
    };
    match (num(p), num(v)) {
        (Some(p), Some(v)) => Ok((p, v)),
        _ => Err(unexpected("`<pos> <vel>`", body)),
    }
}

/// What `%f` can print: an optional minus, digits, an optional point and digits (no `inf`, `nan`,
/// exponent or `+`, which Rust's parser would take).
fn is_plain_float(s: &str) -> bool {
    let d = s.strip_prefix('-').unwrap_or(s);
    let mut parts = d.splitn(2, '.');
    let int = parts.next().unwrap_or("");
    let frac = parts.next().unwrap_or("0");
    !int.is_empty()
        && int.bytes().all(|b| b.is_ascii_digit())
        && !frac.is_empty()
        && frac.bytes().all(|b| b.is_ascii_digit())
}

/// An integer property's value (`axis0.error`, `axis0.current_state`).
pub fn parse_uint(body: &str) -> Result<u32, LineError> {
    if !body.is_empty() && body.len() <= 10 && body.bytes().all(|b| b.is_ascii_digit()) {
        body.parse()
            .map_err(|_| unexpected("an unsigned integer", body))
    } else {
        Err(unexpected("an unsigned integer", body))
    }
}

/// Splits a byte stream into lines at `\r` or `\n` (empty lines skipped); a line that grows past
/// [`MAX_LINE`] is reported once and its bytes dropped up to the next end of line.
#[derive(Debug, Default, Clone)]
pub struct LineSplitter {
    buf: Vec<u8>,
    overflow: bool,
}

impl LineSplitter {
    /// Feeds `bytes`; returns the complete lines (or their errors) in order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Result<Vec<u8>, LineError>> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == b'\r' || b == b'\n' {
                if self.overflow {
                    out.push(Err(LineError::TooLong));
                } else if !self.buf.is_empty() {
                    out.push(Ok(std::mem::take(&mut self.buf)));
                }
                self.buf.clear();
                self.overflow = false;
            } else if !self.overflow {
                if self.buf.len() == MAX_LINE {
                    self.overflow = true;
                    self.buf.clear();
                } else {
                    self.buf.push(b);
                }
            }
        }
        out
    }

    /// Bytes of an unfinished line (a partial line still in flight).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Forgets an unfinished line (after a reconnect, or a cycle's replies timed out).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.overflow = false;
    }
}

#[cfg(test)]
mod tests {
    //! Golden lines are the firmware's formats (`"%f %f"` then `\r\n`, `"*%u\r\n"` for the
    //! checksum, `"invalid motor %u"`) and checksums computed by Python's
    //! `functools.reduce(operator.xor, line.encode())`, not by this encoder.
    use super::*;

    #[test]
    fn command_lines_match_the_protocol() {
        assert_eq!(frame(&torque(0, 1.5), false), "c 0 1.5000\n");
        assert_eq!(frame(&torque(1, -0.0), false), "c 1 0.0000\n");
        assert_eq!(frame(&torque(0, 1.5), true), "c 0 1.5000*73\n");
        assert_eq!(frame(&feedback(0), true), "f 0*118\n");
        assert_eq!(frame(&read("axis0.error"), true), "r axis0.error*55\n");
        assert_eq!(
            frame(&write("axis0.requested_state", "8"), true),
            "w axis0.requested_state 8*10\n"
        );
        assert_eq!(frame(&feed(1), false), "u 1\n");
        assert_eq!(frame(CLEAR_ERRORS, false), "sc\n");
    }

    #[test]
    fn good_replies_parse() {
        assert_eq!(
            unframe(b"0.000000 0.000000", false),
            Ok("0.000000 0.000000")
        );
        assert_eq!(
            unframe(b"0.000000 0.000000*32", true),
            Ok("0.000000 0.000000")
        );
        assert_eq!(
            parse_feedback(unframe(b"12.345678 -0.500000*48", true).unwrap()),
            Ok((12.345678, -0.5))
        );
        assert_eq!(
            parse_feedback("-999999.999999 3.000000"),
            Ok((-999999.999999, 3.0))
        );
        assert_eq!(parse_uint("2048"), Ok(2048));
        assert_eq!(parse_uint("8"), Ok(8));
    }

    #[test]
    fn malformed_replies_are_errors() {
        let bad_feedback = [
            "",
            "12.5",
            "12.5 1.0 3.0",
            "12.5  1.0",
            "nan 1.0",
            "inf 0.000000",
            "1e3 0.0",
            "+1.0 0.0",
            "1.0 -",
            "1.0 .5",
            "1. 0.5",
            "invalid motor 3",
            "unknown command",
            "0.000000 0.00\u{0}000",
        ];
        for l in bad_feedback {
            assert!(parse_feedback(l).is_err(), "{l:?} was accepted");
        }
        for l in ["", "-1", "1.5", "invalid property", "99999999999", "0x800"] {
            assert!(parse_uint(l).is_err(), "{l:?} was accepted as an integer");
        }
        // A wrong, absent, over-long or signed checksum.
        assert!(matches!(
            unframe(b"0.000000 0.000000*33", true),
            Err(LineError::Checksum { computed: 32, .. })
        ));
        assert_eq!(
            unframe(b"0.000000 0.000000", true),
            Err(LineError::NoChecksum)
        );
        assert!(unframe(b"0.000000 0.000000*", true).is_err());
        assert!(unframe(b"0.000000 0.000000*288", true).is_err());
        assert!(unframe(b"0.000000 0.000000*+32", true).is_err());
        assert_eq!(
            unframe(b"1.0 \xff2.0", false),
            Err(LineError::NotText(0xff))
        );
        assert_eq!(
            unframe(&[b'1'; MAX_LINE + 1], false),
            Err(LineError::TooLong)
        );
    }

    #[test]
    fn the_splitter_frames_lines_and_refuses_over_long_ones() {
        let mut s = LineSplitter::default();
        let out = s.push(b"1.000000 2.000000\r\n3.0");
        assert_eq!(out, vec![Ok(b"1.000000 2.000000".to_vec())]);
        assert_eq!(s.pending(), 3, "a partial line waits for its end");
        let out = s.push(b"00000 4.000000\r\n\r\n");
        assert_eq!(out, vec![Ok(b"3.000000 4.000000".to_vec())]);
        let mut long = vec![b'7'; MAX_LINE + 10];
        long.extend_from_slice(b"\r\n5.000000 6.000000\r\n");
        let out = s.push(&long);
        assert_eq!(
            out,
            vec![Err(LineError::TooLong), Ok(b"5.000000 6.000000".to_vec())],
            "one error for the over-long line, then the next line is intact"
        );
        // Arbitrary bytes never panic.
        let junk: Vec<u8> = (0..2000u32).map(|i| (i * 7919 % 256) as u8).collect();
        for chunk in junk.chunks(37) {
            for l in s.push(chunk).into_iter().flatten() {
                let _ = unframe(&l, true).and_then(parse_feedback);
                let _ = unframe(&l, false).map(parse_uint);
            }
        }
    }

    /// The budget's per-line sizes are at least what this encoder writes at its extremes.
    #[test]
    fn the_budget_covers_the_longest_lines() {
        let longest_torque = frame(&torque(1, -9999.9999), false);
        assert_eq!(longest_torque.len(), stack_config::TORQUE_LINE_MAX);
        assert_eq!(
            frame(&feedback(1), false).len(),
            stack_config::FEEDBACK_REQUEST
        );
        assert!(frame(&read("axis1.current_state"), false).len() <= stack_config::READ_REQUEST_MAX);
        assert!(frame(&read("axis1.error"), false).len() <= stack_config::READ_REQUEST_MAX);
        // The firmware's "%f %f\r\n" at the largest magnitudes the budget allows.
        let reply = format!("{:.6} {:.6}\r\n", -999999.999999f64, -999999.999999f64);
        assert_eq!(reply.len(), stack_config::FEEDBACK_REPLY_MAX);
        let ck = frame(&torque(1, -9999.9999), true).len() - longest_torque.len();
        assert!(ck <= stack_config::CHECKSUM_MAX);
    }
}
