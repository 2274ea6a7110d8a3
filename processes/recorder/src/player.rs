//! Publishing a recording again: one typed publisher per replayed topic, each message decoded
//! into its sample type, its times moved by the [`Clock`], published when its (moved) receive
//! time has come. A message that does not decode is counted and skipped, never published.

use crate::replay::{Clock, Item, Recording};
use crate::topics::{Recorded, TopicVisitor, for_each_topic};
use stack_ipc::{GraphNode, IpcError, Publisher};
use std::collections::BTreeMap;

/// Why a replay cannot start or go on.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// A replayed topic's publisher cannot be opened (its owner already publishes it).
    #[error("{source} (a topic accepts one publisher: is its owner running in this graph?)")]
    Open {
        /// The port's error.
        #[source]
        source: IpcError,
    },
    /// The recording has a topic this stack does not know.
    #[error("topic `{topic}`: not a topic of this stack (cannot be replayed)")]
    UnknownTopic {
        /// The topic.
        topic: String,
    },
    /// Publishing a sample failed.
    #[error(transparent)]
    Publish(#[from] IpcError),
}

trait Sink {
    fn publish(&mut self, data: &[u8], clock: &Clock) -> Result<bool, IpcError>;
}

struct Typed<T: Recorded>(Publisher<T>);

impl<T: Recorded> Sink for Typed<T> {
    /// Ok(false): the message did not decode (reported once by the caller).
    fn publish(&mut self, data: &[u8], clock: &Clock) -> Result<bool, IpcError> {
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) else {
            return Ok(false);
        };
        let Ok(mut sample) = T::from_json(&v, "") else {
            return Ok(false);
        };
        sample.retime(&|t| clock.map(t));
        self.0.publish(sample)?;
        Ok(true)
    }
}

struct Open<'a> {
    node: &'a GraphNode,
    wanted: Vec<String>,
    sinks: BTreeMap<String, Box<dyn Sink>>,
    error: Option<PlayError>,
}

impl TopicVisitor for Open<'_> {
    fn visit<T: Recorded>(&mut self) {
        if self.error.is_some() || !self.wanted.iter().any(|w| w == T::NAME) {
            return;
        }
        match self.node.publisher::<T>() {
            Ok(p) => {
                self.sinks.insert(T::NAME.to_string(), Box::new(Typed(p)));
            }
            Err(source) => self.error = Some(PlayError::Open { source }),
        }
    }
}

/// A replay in progress.
pub struct Player {
    sinks: BTreeMap<String, Box<dyn Sink>>,
    items: Vec<Item>,
    next: usize,
    clock: Clock,
    /// Samples published.
    pub published: u64,
    /// Messages that did not decode.
    pub rejected: u64,
    /// The first decode failure, for the report.
    pub first_rejection: Option<String>,
}

impl Player {
    /// Opens a publisher for every topic of `rec`'s messages.
    pub fn new(node: &GraphNode, rec: Recording, clock: Clock) -> Result<Self, PlayError> {
        let mut wanted: Vec<String> = rec.items.iter().map(|i| i.topic.clone()).collect();
        wanted.sort();
        wanted.dedup();
        let mut open = Open {
            node,
            wanted: wanted.clone(),
            sinks: BTreeMap::new(),
            error: None,
        };
        for_each_topic(&mut open);
        if let Some(e) = open.error {
            return Err(e);
        }
        if let Some(unknown) = wanted.iter().find(|w| !open.sinks.contains_key(*w)) {
            return Err(PlayError::UnknownTopic {
                topic: unknown.clone(),
            });
        }
        Ok(Self {
            sinks: open.sinks,
            items: rec.items,
            next: 0,
            clock,
            published: 0,
            rejected: 0,
            first_rejection: None,
        })
    }

    /// Publishes every message due at `now_ns` (new clock).
    pub fn step(&mut self, now_ns: u64) -> Result<(), PlayError> {
        while let Some(item) = self.items.get(self.next) {
            if self.clock.map(item.log_ns) > now_ns {
                break;
            }
            self.next += 1;
            let Some(sink) = self.sinks.get_mut(&item.topic) else {
                continue;
            };
            if sink.publish(&item.data, &self.clock)? {
                self.published += 1;
            } else {
                self.rejected += 1;
                self.first_rejection.get_or_insert_with(|| {
                    format!("{}: a message that is not a valid sample", item.topic)
                });
            }
        }
        Ok(())
    }

    /// When the next message is due (new clock), if any is left.
    pub fn next_due(&self) -> Option<u64> {
        self.items.get(self.next).map(|i| self.clock.map(i.log_ns))
    }

    /// Messages still to publish.
    pub fn remaining(&self) -> u64 {
        (self.items.len() - self.next) as u64
    }
}
