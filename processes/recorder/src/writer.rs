//! The MCAP file: one channel per topic with its JSON Schema, messages with receive time and
//! stamp, chunks closed by the [`ChunkPolicy`] and written whole (so a killed recorder leaves
//! only complete chunks behind), the `stack.run` and `stack.recorder` metadata, and the summary
//! section on [`Recording::finish`].

use crate::accounting::SeqAccount;
use crate::chunks::ChunkPolicy;
use crate::topics::{Recorded, channel_topic, schema_name};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// An MCAP file being written.
pub struct Recording<W: Write + Seek> {
    w: mcap::Writer<W>,
    policy: ChunkPolicy,
    last_chunk_ns: u64,
    open_bytes: u64,
    /// Chunks closed so far.
    pub chunks: u64,
    /// Message bytes written so far.
    pub bytes: u64,
    /// Messages written so far.
    pub messages: u64,
}

/// Why writing the MCAP file failed.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The `mcap` writer failed at one step (`cannot start the MCAP file`, `metadata`, `schema`,
    /// `channel`, `message`, `chunk`, `summary`).
    #[error("{step}: {source}")]
    Mcap {
        /// The step that failed.
        step: &'static str,
        /// The writer's error.
        #[source]
        source: mcap::McapError,
    },
    /// A schema or a message could not be serialised.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

fn mcap_err(step: &'static str) -> impl Fn(mcap::McapError) -> WriteError {
    move |source| WriteError::Mcap { step, source }
}

impl<W: Write + Seek> Recording<W> {
    /// Starts a file on `w` with the run's metadata (`stack.run`); `now_ns` starts the first
    /// chunk's clock.
    pub fn create(
        w: W,
        run: BTreeMap<String, String>,
        policy: ChunkPolicy,
        now_ns: u64,
    ) -> Result<Self, WriteError> {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .library(concat!("stack-recorder ", env!("CARGO_PKG_VERSION")))
            .use_chunks(true)
            // Chunks are assembled in memory and written whole: nothing half-written is seeked
            // back into, so the file is valid up to its last complete chunk at any moment.
            .disable_seeking(true)
            .chunk_size(Some(policy.max_bytes))
            .create(w)
            .map_err(mcap_err("cannot start the MCAP file"))?;
        w.write_metadata(&mcap::records::Metadata {
            name: "stack.run".into(),
            metadata: run,
        })
        .map_err(mcap_err("metadata"))?;
        Ok(Self {
            w,
            policy,
            last_chunk_ns: now_ns,
            open_bytes: 0,
            chunks: 0,
            bytes: 0,
            messages: 0,
        })
    }

    /// Adds the channel of topic `T` (and its schema); returns the channel id.
    pub fn add_topic<T: Recorded>(
        &mut self,
        metadata: BTreeMap<String, String>,
    ) -> Result<u16, WriteError> {
        let schema = serde_json::to_vec(&T::schema())?;
        let sid = self
            .w
            .add_schema(&schema_name(T::TYPE), "jsonschema", &schema)
            .map_err(mcap_err("schema"))?;
        self.w
            .add_channel(sid, &channel_topic(T::NAME), "json", &metadata)
            .map_err(mcap_err("channel"))
    }

    /// Writes one sample: `log_ns` when it was received, its stamp as publish time.
    pub fn write<T: Recorded>(
        &mut self,
        channel: u16,
        sample: &T,
        log_ns: u64,
    ) -> Result<(), WriteError> {
        let h = *sample.header();
        let data = serde_json::to_vec(&sample.to_json())?;
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: h.seq as u32,
                    log_time: log_ns,
                    publish_time: h.stamp_ns,
                },
                &data,
            )
            .map_err(mcap_err("message"))?;
        self.open_bytes += data.len() as u64;
        self.bytes += data.len() as u64;
        self.messages += 1;
        Ok(())
    }

    /// Closes and writes out the open chunk if the policy says so; true if it did.
    pub fn tick(&mut self, now_ns: u64) -> Result<bool, WriteError> {
        if !self.policy.due(now_ns, self.last_chunk_ns, self.open_bytes) {
            return Ok(false);
        }
        self.w.flush().map_err(mcap_err("chunk"))?;
        self.last_chunk_ns = now_ns;
        self.open_bytes = 0;
        self.chunks += 1;
        Ok(true)
    }

    /// Writes the `stack.recorder` metadata (received / dropped / restarts per topic) and the
    /// summary section, and returns the inner writer.
    pub fn finish<'a>(
        mut self,
        accounts: impl IntoIterator<Item = (&'a str, &'a SeqAccount)>,
    ) -> Result<W, WriteError> {
        let mut m = BTreeMap::new();
        let mut dropped = 0;
        for (topic, a) in accounts {
            m.insert(format!("{topic}.received"), a.received.to_string());
            m.insert(format!("{topic}.dropped"), a.dropped.to_string());
            m.insert(format!("{topic}.restarts"), a.restarts.to_string());
            dropped += a.dropped;
        }
        m.insert("total.dropped".into(), dropped.to_string());
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: "stack.recorder".into(),
                metadata: m,
            })
            .map_err(mcap_err("metadata"))?;
        self.w.finish().map_err(mcap_err("summary"))?;
        Ok(self.w.into_inner())
    }
}

impl Recording<std::io::Cursor<Vec<u8>>> {
    /// What is in memory so far, without a summary (what a killed recorder leaves; tests).
    pub fn into_partial(self) -> Vec<u8> {
        self.w.into_inner().into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_ipc::{ActuatorCommand, Stamped};
    use std::io::Cursor;

    #[test]
    fn a_file_reads_back_with_schema_channel_times_and_metadata() {
        let mut r = Recording::create(
            Cursor::new(Vec::new()),
            BTreeMap::from([("instance".into(), "t".into())]),
            ChunkPolicy::default(),
            0,
        )
        .unwrap();
        let ch = r.add_topic::<ActuatorCommand>(BTreeMap::new()).unwrap();
        let mut a = SeqAccount::default();
        for i in 1..=3u64 {
            let mut c = ActuatorCommand::default();
            c.header_mut().seq = i;
            c.header_mut().stamp_ns = 100 * i;
            c.u[0] = if i == 2 { f64::NAN } else { i as f64 };
            r.write(ch, &c, 100 * i + 7).unwrap();
            a.observe(1, i);
            assert!(!r.tick(100 * i + 7).unwrap());
        }
        assert!(r.tick(2_000_000_000).unwrap());
        let buf = r.finish([("plant/actuator", &a)]).unwrap().into_inner();
        let msgs: Vec<_> = mcap::MessageStream::new(&buf)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[1].channel.topic, "/plant/actuator");
        assert_eq!(msgs[1].channel.message_encoding, "json");
        let schema = msgs[1].channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, "stack.ActuatorCommand");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!((msgs[1].log_time, msgs[1].publish_time), (207, 200));
        let v: serde_json::Value = serde_json::from_slice(&msgs[1].data).unwrap();
        assert_eq!(v["u"][0], "NaN");
        let summary = mcap::Summary::read(&buf).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 3);
        let names: Vec<String> = summary
            .metadata_indexes
            .iter()
            .map(|i| mcap::read::metadata(&buf, i).unwrap().name)
            .collect();
        assert_eq!(names, ["stack.run", "stack.recorder"]);
    }
}
