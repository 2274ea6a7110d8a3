//! The network side of the LSL input, on its own thread: resolve the stream (by name, type or
//! both), read its full description (the channel labels travel only with it: a discovery answer
//! and `labstream`'s `Inlet::info()` carry none, which is why a resolved stream's `channels()`
//! read Ch1..ChN), check its format and nominal rate against the model, map its channels, open
//! an inlet, pull samples and hand them over with LSL's time correction applied. A stream that
//! delivers nothing for the stall time, closes, or fails is dropped and resolved again; every
//! such event is one line naming the stream and what was expected.

use crate::lsl::LslError;
use crate::lsl::channels::ChannelMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::time::{Duration, Instant};

/// What to read and what the model expects of it.
#[derive(Debug, Clone)]
pub struct ReaderSettings {
    /// The stream's name, if the config names one.
    pub name: Option<String>,
    /// The stream's type, if the config names one.
    pub stream_type: Option<String>,
    /// One resolve's timeout (also the pause before trying a refused stream again).
    pub resolve_timeout: Duration,
    /// No sample for this long: the stream has stalled.
    pub stall: Duration,
    /// The model's electrodes, in its order.
    pub electrodes: Vec<String>,
    /// Which of them its features use.
    pub needed: Vec<bool>,
    /// The model's sampling rate, Hz.
    pub fs: f64,
}

impl ReaderSettings {
    /// The stream as the config names it, for messages: `name "X" type "EEG"`.
    pub fn describe(&self) -> String {
        let mut d = vec![];
        if let Some(n) = &self.name {
            d.push(format!("name {n:?}"));
        }
        if let Some(t) = &self.stream_type {
            d.push(format!("type {t:?}"));
        }
        d.join(" ")
    }

    fn query(&self) -> labstream::Query {
        match (&self.name, &self.stream_type) {
            (Some(n), Some(t)) => labstream::Query::name(n).and(labstream::Query::stream_type(t)),
            (Some(n), None) => labstream::Query::name(n),
            (None, Some(t)) => labstream::Query::stream_type(t),
            (None, None) => labstream::Query::all(),
        }
    }
}

/// What the reader thread reports.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Connected to a stream (a line for the log).
    Connected(String),
    /// Samples: each one's stamp on this machine's LSL clock (time correction applied) and
    /// the model's 13 electrodes in µV, row after row; `lost` samples are missing before them.
    Samples {
        /// Stamps, s.
        stamps: Vec<f64>,
        /// `stamps.len()` rows of the model's electrodes.
        data: Vec<f64>,
        /// Samples lost before these (dropped by the inlet's buffer).
        lost: u64,
    },
    /// The stream went away or stalled; the reader resolves it again.
    Lost(String),
    /// A stream was found but refused, or none found (a line; the reader tries again).
    Waiting(String),
}

/// The nominal rate check: the stream must run at the model's rate (no resampling is built).
pub fn check_rate(stream: &str, rate: f64, model_fs: f64) -> Result<(), LslError> {
    if rate <= 0.0 {
        return Err(LslError::Irregular {
            stream: stream.to_string(),
            model_fs,
        });
    }
    if (rate - model_fs).abs() > 1e-6 * model_fs {
        return Err(LslError::Rate {
            stream: stream.to_string(),
            rate,
            model_fs,
        });
    }
    Ok(())
}

/// Starts the reader; it runs until `stop` is set or `tx`'s receiver is gone.
pub fn spawn(
    s: ReaderSettings,
    tx: SyncSender<Event>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("lsl-reader".into())
        .spawn(move || run(&s, &tx, &stop))
}

fn run(s: &ReaderSettings, tx: &SyncSender<Event>, stop: &AtomicBool) {
    let want = s.describe();
    while !stop.load(Ordering::Relaxed) {
        let info = match labstream::resolve_first(&s.query(), s.resolve_timeout) {
            Ok(Some(i)) => i,
            Ok(None) => {
                let msg = format!(
                    "LSL stream {want}: expected on the network, none found within {} ms; still looking",
                    s.resolve_timeout.as_millis()
                );
                if tx.send(Event::Waiting(msg)).is_err() {
                    return;
                }
                continue;
            }
            Err(e) => {
                let msg = format!("LSL stream {want}: resolve failed: {e}; trying again");
                if tx.send(Event::Waiting(msg)).is_err() {
                    return;
                }
                std::thread::sleep(s.resolve_timeout);
                continue;
            }
        };
        let (mut inlet, map) = match connect(s, &info) {
            Ok(x) => x,
            Err(e) => {
                if tx.send(Event::Waiting(e.to_string())).is_err() {
                    return;
                }
                std::thread::sleep(s.resolve_timeout);
                continue;
            }
        };
        let line = format!(
            "LSL stream {:?} (type {:?}, {} channels at {} Hz, source id {:?}, host {}): connected",
            info.name(),
            info.stream_type(),
            map.stream_channels,
            info.rate(),
            info.source_id(),
            info.hostname()
        );
        let unused = if map.unused_absent.is_empty() {
            String::new()
        } else {
            format!(
                "; electrodes the model does not use, absent, sent as 0: {}",
                map.unused_absent.join(" ")
            )
        };
        if tx.send(Event::Connected(line + &unused)).is_err() {
            return;
        }
        let why = pull(s, &mut inlet, &map, info.name(), tx, stop);
        match why {
            Some(line) => {
                if tx.send(Event::Lost(line)).is_err() {
                    return;
                }
            }
            None => return,
        }
    }
}

/// Full description, checks, channel map, inlet; errors name the stream.
fn connect(
    s: &ReaderSettings,
    info: &labstream::StreamInfo,
) -> Result<(labstream::Inlet, ChannelMap), LslError> {
    let name = info.name().to_string();
    let full = info
        .fetch(s.resolve_timeout)
        .map_err(|source| LslError::Description {
            stream: name.clone(),
            source,
        })?;
    if full.format() == labstream::Format::String {
        return Err(LslError::Strings { stream: name });
    }
    check_rate(&name, full.rate(), s.fs)?;
    let channels = full.channels();
    let labels: Vec<String> = channels.iter().map(|c| c.label.clone()).collect();
    let units: Vec<String> = channels.iter().map(|c| c.unit.clone()).collect();
    let map = ChannelMap::new(&name, &labels, &units, &s.electrodes, &s.needed)?;
    let inlet = labstream::Inlet::builder(info)
        .buffer(labstream::Buffer::Seconds(10.0))
        // This reader resolves the stream again itself (after a stall too), one mechanism.
        .recover(false)
        .postprocess(labstream::Post::NONE)
        .open(s.resolve_timeout)
        .map_err(|source| LslError::Inlet {
            stream: name.clone(),
            source,
        })?;
    // LSL measures the clock offset in the background; wait briefly for the first estimate
    // (until then stamps are taken as on this machine's clock).
    inlet.wait_for_time_correction(s.resolve_timeout.min(Duration::from_secs(1)));
    Ok((inlet, map))
}

/// Pulls until the stream stalls, closes or fails (the line saying so), or the reader is asked
/// to stop (`None`).
fn pull(
    s: &ReaderSettings,
    inlet: &mut labstream::Inlet,
    map: &ChannelMap,
    name: &str,
    tx: &SyncSender<Event>,
    stop: &AtomicBool,
) -> Option<String> {
    let mut chunk = labstream::Chunk::<f64>::new(map.stream_channels, 1024);
    let mut last = Instant::now();
    let mut dropped = inlet.dropped();
    let mut row = Vec::with_capacity(map.source.len());
    let mut bad = 0u64;
    while !stop.load(Ordering::Relaxed) {
        chunk.clear();
        let got = match inlet.pull_chunk(&mut chunk, Duration::from_millis(20)) {
            Ok(n) => n,
            Err(e) => return Some(format!("LSL stream {name:?}: {e}; resolving it again")),
        };
        if got == 0 {
            if inlet.is_finished() {
                return Some(format!(
                    "LSL stream {name:?}: the outlet closed the connection; resolving it again"
                ));
            }
            if last.elapsed() > s.stall {
                return Some(format!(
                    "LSL stream {name:?}: expected a sample every {:.1} ms, none for {} ms (stalled); resolving it again",
                    1e3 / s.fs,
                    s.stall.as_millis()
                ));
            }
            continue;
        }
        last = Instant::now();
        let correction = inlet.time_correction();
        let now_dropped = inlet.dropped();
        let mut lost = now_dropped.saturating_sub(dropped);
        dropped = now_dropped;
        let (mut stamps, mut data) = (Vec::with_capacity(got), Vec::new());
        for (t, x) in chunk.iter() {
            let stamp = t + correction.unwrap_or(0.0);
            if map.electrodes(x, &mut row).is_some() && stamp.is_finite() {
                stamps.push(stamp);
                data.extend_from_slice(&row);
            } else {
                // A sample with a NaN / infinite value or stamp: counted as lost (a gap).
                bad += 1;
                if !stamps.is_empty() {
                    let ev = Event::Samples {
                        stamps: std::mem::take(&mut stamps),
                        data: std::mem::take(&mut data),
                        lost,
                    };
                    if tx.send(ev).is_err() {
                        return None;
                    }
                    lost = 0;
                }
                lost += 1;
                if bad.is_power_of_two() {
                    eprintln!(
                        "stack-eeg-source: LSL stream {name:?}: expected finite samples and stamps, found {bad} that are not; left out as a gap"
                    );
                }
            }
        }
        if !stamps.is_empty() || lost > 0 {
            let ev = Event::Samples { stamps, data, lost };
            if tx.send(ev).is_err() {
                return None;
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_other_than_the_models_is_refused_in_one_line() {
        assert!(check_rate("amp", 160.0, 160.0).is_ok());
        let e = check_rate("amp", 250.0, 160.0).unwrap_err().to_string();
        assert!(
            e.contains("\"amp\"") && e.contains("expected 160 Hz") && e.contains("found 250 Hz")
        );
        assert!(!e.contains('\n'));
        assert!(
            check_rate("m", 0.0, 160.0)
                .unwrap_err()
                .to_string()
                .contains("irregular")
        );
    }
}
