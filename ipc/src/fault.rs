//! Fault injection for `stack fault`: a process armed with an [`Injection`] corrupts what its own
//! publishers send during a window of scenario time. The topics keep their single publisher, so a
//! corrupted sample reaches the consumers through the same port as the healthy ones, exactly as a
//! faulty process would send it; the consumers' checks (finite values, stamp age) must reject it.
//!
//! The launcher-side tool passes the injection in the environment variable [`ENV`] as
//! `PROCESS:KIND:AT_S:FOR_S` (e.g. `dac:nan:4.2:1.0`); every process of the graph reads it at
//! start-up ([`Injection::from_env`]) and arms it only if `PROCESS` is its own name. Nothing is
//! armed without the variable.

use crate::clock::monotonic_ns;
use std::sync::OnceLock;

/// The environment variable carrying the injection.
pub const ENV: &str = "STACK_FAULT_INJECT";
/// How far back a `stale` sample's stamp is set, ns (well past every consumer's age limit).
pub const STALE_BY_NS: u64 = 2_000_000_000;
/// A `flood` sends every sample this many times (so a 1 kHz topic carries 50 kHz).
pub const FLOOD_FACTOR: usize = 50;
/// Largest window accepted, s.
const MAX_WINDOW_S: f64 = 86_400.0;

/// What an armed publisher does to its samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corruption {
    /// The sample's numeric payload becomes NaN.
    Nan,
    /// The sample's stamp is set [`STALE_BY_NS`] into the past.
    Stale,
    /// Every sample is sent [`FLOOD_FACTOR`] times.
    Flood,
}

impl Corruption {
    /// Parses `nan`, `stale`, `flood`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "nan" => Some(Self::Nan),
            "stale" => Some(Self::Stale),
            "flood" => Some(Self::Flood),
            _ => None,
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::Nan => "nan",
            Self::Stale => "stale",
            Self::Flood => "flood",
        }
    }
}

/// Why a `PROCESS:KIND:AT_S:FOR_S` value (the variable [`ENV`]) cannot be used; each message
/// starts with the variable's name and names the part.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// Not four parts separated by `:`.
    #[error("{env}: expected PROCESS:KIND:AT_S:FOR_S, found {spec:?}", env = ENV)]
    Format {
        /// The whole value.
        spec: String,
    },
    /// `PROCESS` is empty or has characters other than `[A-Za-z0-9_]`.
    #[error("{env}: PROCESS: expected a process name, found {found:?}", env = ENV)]
    Process {
        /// The `PROCESS` part.
        found: String,
    },
    /// `KIND` is not `nan`, `stale` or `flood`.
    #[error("{env}: KIND: expected nan, stale or flood, found {found:?}", env = ENV)]
    Kind {
        /// The `KIND` part.
        found: String,
    },
    /// `AT_S` or `FOR_S` is not a number of seconds in range.
    #[error("{env}: {part}: expected 0 to {max} s, found {found:?}", env = ENV, max = MAX_WINDOW_S)]
    Window {
        /// `AT_S` or `FOR_S`.
        part: &'static str,
        /// What was there.
        found: String,
    },
    /// The variable is set but not Unicode.
    #[error("{env}: {0}", env = ENV)]
    Env(#[source] std::env::VarError),
}

/// One injection: which process, what, and when (scenario seconds from the graph's epoch).
#[derive(Debug, Clone, PartialEq)]
pub struct Injection {
    /// The process name of the graph config (`dac`, `mpc`, ...).
    pub process: String,
    /// What happens to its samples.
    pub corruption: Corruption,
    /// Start, scenario s.
    pub at_s: f64,
    /// Length, s.
    pub for_s: f64,
}

impl Injection {
    /// The value of [`ENV`] for this injection.
    pub fn to_env(&self) -> String {
        format!(
            "{}:{}:{}:{}",
            self.process,
            self.corruption.name(),
            self.at_s,
            self.for_s
        )
    }

    /// Parses `PROCESS:KIND:AT_S:FOR_S`; the error names the part and what was expected.
    pub fn parse(spec: &str) -> Result<Self, FaultError> {
        let parts: Vec<&str> = spec.split(':').collect();
        let [process, kind, at, dur] = parts[..] else {
            return Err(FaultError::Format { spec: spec.into() });
        };
        if process.is_empty()
            || !process
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return Err(FaultError::Process {
                found: process.into(),
            });
        }
        let corruption =
            Corruption::parse(kind).ok_or_else(|| FaultError::Kind { found: kind.into() })?;
        let num = |part: &'static str, v: &str| -> Result<f64, FaultError> {
            v.parse::<f64>()
                .ok()
                .filter(|x| (0.0..=MAX_WINDOW_S).contains(x))
                .ok_or_else(|| FaultError::Window {
                    part,
                    found: v.into(),
                })
        };
        Ok(Self {
            process: process.to_string(),
            corruption,
            at_s: num("AT_S", at)?,
            for_s: num("FOR_S", dur)?,
        })
    }

    /// The injection of the environment, if any (an unreadable value is an error).
    pub fn from_env() -> Result<Option<Self>, FaultError> {
        match std::env::var(ENV) {
            Ok(v) => Self::parse(&v).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(e) => Err(FaultError::Env(e)),
        }
    }
}

struct Armed {
    corruption: Corruption,
    from_ns: u64,
    until_ns: u64,
}

static ARMED: OnceLock<Armed> = OnceLock::new();

/// Arms `injection` for this process, relative to the graph's epoch (CLOCK_MONOTONIC ns). Only
/// the first call has an effect.
pub fn arm(injection: &Injection, epoch_ns: u64) {
    let from_ns = epoch_ns.saturating_add((injection.at_s * 1e9) as u64);
    let _ = ARMED.set(Armed {
        corruption: injection.corruption,
        from_ns,
        until_ns: from_ns.saturating_add((injection.for_s * 1e9) as u64),
    });
}

/// The corruption in force now, if any.
pub fn active() -> Option<Corruption> {
    let a = ARMED.get()?;
    let now = monotonic_ns();
    (a.from_ns..a.until_ns)
        .contains(&now)
        .then_some(a.corruption)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_an_injection() {
        let i = Injection::parse("dac:nan:4.2:1.5").unwrap();
        assert_eq!(i.process, "dac");
        assert_eq!(i.corruption, Corruption::Nan);
        assert_eq!((i.at_s, i.for_s), (4.2, 1.5));
        assert_eq!(Injection::parse(&i.to_env()).unwrap(), i);
    }

    #[test]
    fn refuses_what_it_cannot_read() {
        for (bad, part) in [
            ("dac:nan:4.2", "expected PROCESS:KIND"),
            ("dac:boom:1:1", "KIND"),
            ("dac:nan:-1:1", "AT_S"),
            ("dac:nan:1:1e300", "FOR_S"),
            ("dac:nan:NaN:1", "AT_S"),
            ("d/c:nan:1:1", "PROCESS"),
        ] {
            let e = Injection::parse(bad).unwrap_err().to_string();
            assert!(e.contains(part) && e.starts_with(ENV), "{bad}: {e}");
        }
        assert_eq!(
            Injection::parse("dac:nan:-1:1").unwrap_err().to_string(),
            "STACK_FAULT_INJECT: AT_S: expected 0 to 86400 s, found \"-1\""
        );
    }
}
