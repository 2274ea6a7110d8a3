//! Reading a recording back and when to publish each message again: a recording's messages of
//! the chosen topics in receive-time order, moved onto a new graph's clock (scenario time 0 of
//! the recording, metadata `stack.run` `epoch_ns`, becomes the new graph's epoch) and scaled by
//! the speed. The timing of the replay is the recording's receive time, so a consumer sees the
//! samples when the recorder saw them; every absolute time inside a sample moves with it
//! ([`Recorded::retime`](crate::topics::Recorded::retime)).

use std::collections::BTreeMap;

/// Why a recording cannot be replayed: each message names the file or the option.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The `mcap` reader panicked on the file (its records contradict each other).
    #[error("{file}: not a readable MCAP file (its records are inconsistent)")]
    Inconsistent {
        /// The file.
        file: String,
    },
    /// The `mcap` reader refused the file.
    #[error("{file}: not a readable MCAP file: {source}")]
    Mcap {
        /// The file.
        file: String,
        /// The reader's error.
        #[source]
        source: mcap::McapError,
    },
    /// The `stack.run` metadata has no `epoch_ns`.
    #[error("{file}: metadata `stack.run`: missing key `epoch_ns`")]
    MissingEpoch {
        /// The file.
        file: String,
    },
    /// The `stack.run` metadata's `epoch_ns` is not an integer.
    #[error("{file}: metadata `stack.run`: key `epoch_ns`: expected an integer, found {found:?}")]
    BadEpoch {
        /// The file.
        file: String,
        /// What was there.
        found: String,
    },
    /// No `stack.run` metadata: the file was not written by the recorder.
    #[error("{file}: no `stack.run` metadata: not a stack recording")]
    NotStack {
        /// The file.
        file: String,
    },
    /// A topic chosen with `--topics` has no messages in the file.
    #[error(
        "--topics: `{topic}` has no messages in {file} (topics with messages: {})",
        .present.join(", ")
    )]
    NoMessages {
        /// The chosen topic.
        topic: String,
        /// The file.
        file: String,
        /// The topics that have messages.
        present: Vec<String>,
    },
    /// A `--speed` out of range.
    #[error("--speed: expected a number in [0.01, 100], found {found}")]
    Speed {
        /// The value given.
        found: f64,
    },
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Topic name without the leading `/` (`mpc/plan`).
    pub topic: String,
    /// Receive time, recording's clock, ns.
    pub log_ns: u64,
    /// The JSON message.
    pub data: Vec<u8>,
}

/// A recording: its scenario epoch and the messages of the chosen topics in receive order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// CLOCK_MONOTONIC ns of the recorded graph's scenario time 0.
    pub epoch_ns: u64,
    /// The messages, ordered by receive time.
    pub items: Vec<Item>,
    /// Channel topics in the file (without `/`).
    pub topics: Vec<String>,
    /// True if the file ends before its summary (a killed recorder): read up to its last chunk.
    pub truncated: bool,
}

/// Reads `buf` (an MCAP file named `file` for errors); `topics` empty: every topic.
///
/// The `mcap` crate (0.26.0) can panic on a damaged file (an arithmetic underflow in its linear
/// reader, `sans_io/linear_reader.rs:745`, for a chunk whose inner record overruns the chunk):
/// that is caught here and becomes the same one-line error as any unreadable file.
pub fn read(buf: &[u8], file: &str, topics: &[String]) -> Result<Recording, ReplayError> {
    std::panic::catch_unwind(|| read_checked(buf, file, topics)).unwrap_or_else(|_| {
        Err(ReplayError::Inconsistent {
            file: file.to_string(),
        })
    })
}

fn read_checked(buf: &[u8], file: &str, topics: &[String]) -> Result<Recording, ReplayError> {
    use mcap::records::Record;
    let err = |source: mcap::McapError| ReplayError::Mcap {
        file: file.to_string(),
        source,
    };
    let mut epoch_ns = None;
    // Metadata: a linear pass over the top-level records (works on a truncated file too).
    let reader =
        mcap::read::LinearReader::new_with_options(buf, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(err)?;
    let mut truncated = true;
    for r in reader {
        match r {
            Ok(Record::Metadata(m)) if m.name == "stack.run" => {
                let e = m
                    .metadata
                    .get("epoch_ns")
                    .ok_or_else(|| ReplayError::MissingEpoch {
                        file: file.to_string(),
                    })?;
                epoch_ns = Some(e.parse::<u64>().map_err(|_| ReplayError::BadEpoch {
                    file: file.to_string(),
                    found: e.clone(),
                })?);
            }
            Ok(Record::Footer(_)) => truncated = false,
            Ok(_) => {}
            // A truncated last record ends the readable part.
            Err(_) => break,
        }
    }
    let epoch_ns = epoch_ns.ok_or_else(|| ReplayError::NotStack {
        file: file.to_string(),
    })?;
    let mut items = Vec::new();
    let mut seen = BTreeMap::new();
    let stream =
        mcap::MessageStream::new_with_options(buf, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(err)?;
    for m in stream {
        let Ok(m) = m else { break };
        let topic = m.channel.topic.trim_start_matches('/').to_string();
        seen.insert(topic.clone(), ());
        if topics.is_empty() || topics.contains(&topic) {
            items.push(Item {
                topic,
                log_ns: m.log_time,
                data: m.data.into_owned(),
            });
        }
    }
    for t in topics {
        if !seen.contains_key(t) {
            return Err(ReplayError::NoMessages {
                topic: t.clone(),
                file: file.to_string(),
                present: seen.keys().cloned().collect(),
            });
        }
    }
    items.sort_by_key(|i| i.log_ns);
    Ok(Recording {
        epoch_ns,
        items,
        topics: seen.into_keys().collect(),
        truncated,
    })
}

/// The map from the recording's clock to the new graph's: scenario time scaled by 1 / `speed`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The recording's epoch, ns.
    pub recorded_epoch_ns: u64,
    /// The new graph's epoch, ns.
    pub epoch_ns: u64,
    /// Playback speed (1 = as recorded).
    pub speed: f64,
}

impl Clock {
    /// The new-clock instant of recorded instant `t_ns` (saturating at 0).
    pub fn map(&self, t_ns: u64) -> u64 {
        let dt = (t_ns as i128 - self.recorded_epoch_ns as i128) as f64 / self.speed;
        (self.epoch_ns as i128 + dt.round() as i128).clamp(0, u64::MAX as i128) as u64
    }
}

/// Checks a `--speed` value.
pub fn check_speed(speed: f64) -> Result<f64, ReplayError> {
    if speed.is_finite() && (0.01..=100.0).contains(&speed) {
        Ok(speed)
    } else {
        Err(ReplayError::Speed { found: speed })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chunks::ChunkPolicy;
    use crate::topics::Recorded;
    use crate::writer;
    use stack_ipc::{ActuatorCommand, MpcPlan};
    use std::io::Cursor;

    fn file(finish: bool) -> Vec<u8> {
        let mut r = writer::Recording::create(
            Cursor::new(Vec::new()),
            BTreeMap::from([("epoch_ns".into(), "1000".into())]),
            ChunkPolicy::default(),
            0,
        )
        .unwrap();
        let a = r.add_topic::<ActuatorCommand>(BTreeMap::new()).unwrap();
        let p = r.add_topic::<MpcPlan>(BTreeMap::new()).unwrap();
        // Written out of receive order across channels.
        r.write(p, &MpcPlan::default(), 3000).unwrap();
        r.write(a, &ActuatorCommand::default(), 2000).unwrap();
        r.write(a, &ActuatorCommand::default(), 4000).unwrap();
        if finish {
            r.finish([]).unwrap().into_inner()
        } else {
            r.tick(u64::MAX).unwrap();
            let mut v = r.into_partial();
            v.extend_from_slice(&[0x05, 1, 2]); // a torn record after the last chunk
            v
        }
    }

    #[test]
    fn reads_the_chosen_topics_in_receive_order() {
        let rec = read(&file(true), "f", &[]).unwrap();
        assert_eq!(rec.epoch_ns, 1000);
        assert!(!rec.truncated);
        let t: Vec<_> = rec
            .items
            .iter()
            .map(|i| (i.topic.as_str(), i.log_ns))
            .collect();
        assert_eq!(
            t,
            [
                ("plant/actuator", 2000),
                ("mpc/plan", 3000),
                ("plant/actuator", 4000)
            ]
        );
        let rec = read(&file(true), "f", &["mpc/plan".into()]).unwrap();
        assert_eq!(rec.items.len(), 1);
        let e = read(&file(true), "f", &["bmi/command".into()])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--topics: `bmi/command` has no messages in f \
             (topics with messages: mpc/plan, plant/actuator)"
        );
    }

    #[test]
    fn a_truncated_file_reads_up_to_its_last_chunk() {
        let rec = read(&file(false), "f", &[]).unwrap();
        assert!(rec.truncated);
        assert_eq!(rec.items.len(), 3);
        assert!(read(b"not mcap", "f", &[]).is_err());
    }

    #[test]
    fn a_damaged_file_is_an_error_or_less_never_a_panic() {
        use crate::json::Field;
        // Every truncation and a byte flip at every position of a small recording: the reader
        // and the sample decoder return (Ok or Err) without panicking.
        let good = file(true);
        for n in 0..good.len() {
            let _ = read(&good[..n], "f", &[]);
        }
        for i in 0..good.len() {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut bad = good.clone();
                bad[i] ^= flip;
                if let Ok(rec) = read(&bad, "f", &[]) {
                    for item in &rec.items {
                        if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&item.data) {
                            let _ = MpcPlan::from_json(&v, "");
                            let _ = ActuatorCommand::from_json(&v, "");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_clock_moves_and_scales_scenario_time() {
        let c = Clock {
            recorded_epoch_ns: 1_000,
            epoch_ns: 50_000,
            speed: 2.0,
        };
        assert_eq!(c.map(1_000), 50_000);
        assert_eq!(c.map(3_000), 51_000);
        assert_eq!(c.map(0), 49_500);
        let mut plan = MpcPlan::default();
        plan.header.stamp_ns = 3_000;
        plan.start_ns = 5_000;
        plan.retime(&|t| c.map(t));
        assert_eq!((plan.header.stamp_ns, plan.start_ns), (51_000, 52_000));
        assert!(check_speed(0.0).is_err() && check_speed(f64::NAN).is_err());
        assert_eq!(
            check_speed(0.0).unwrap_err().to_string(),
            "--speed: expected a number in [0.01, 100], found 0"
        );
    }
}
