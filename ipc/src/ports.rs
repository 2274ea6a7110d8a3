//! Typed ports over iceoryx2 publish-subscribe.
//!
//! Each sample type is bound to one topic by [`Topic`], together with its quality of service.
//! Plans, states and commands use *latest-value* semantics: a subscriber keeps a small buffer with
//! safe overflow (the oldest sample is dropped, the publisher never blocks) and
//! [`Subscriber::latest`] drains it and returns the newest sample. A history of one sample lets a
//! process that (re)starts get the last value at once.

use crate::fault::Corruption;
use crate::names::{GraphId, topic};
use crate::origin::{Decisions, Foreign, Holder, Trust};
use crate::safety::{GuardEvent, Manoeuvre, RangeScan, Retained};
use crate::samples::*;
use crate::stats::ProcessStats;
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use std::cell::{Cell, RefCell};
use std::fmt::Debug;

/// A sample type bound to its topic and quality of service.
pub trait Topic: ZeroCopySend + Copy + Debug + Default + Stamped + 'static {
    /// Topic name without the instance prefix.
    const NAME: &'static str;
    /// Subscriber buffer: small, latest value wins.
    const BUFFER: usize = 2;
    /// The recorder's subscriber buffer (and so the service's largest subscriber buffer): deep
    /// enough that a recorder draining every few ms loses nothing at the topic's rate.
    const RECORD_BUFFER: usize = 32;
    /// Samples delivered to a late-joining subscriber.
    const HISTORY: usize = 1;
    /// Publishers allowed at once: one, the process that owns the topic (the launcher removes a
    /// dead owner's port before it restarts it), so no other process can drive it.
    const MAX_PUBLISHERS: usize = 1;
    /// Fault injection ([`crate::fault`]) corrupts samples of this topic (data topics only: the
    /// stats and events the launcher reads stay clean, so a fault run can be judged).
    const INJECTABLE: bool = false;
    /// Makes the sample's numeric payload NaN (fault injection `nan`).
    fn poison(&mut self) {}
}

impl Topic for PlantState {
    const INJECTABLE: bool = true;
    // 1 kHz: 256 ms of samples.
    const RECORD_BUFFER: usize = 256;
    fn poison(&mut self) {
        self.x = [f64::NAN; MAX_STATE];
    }
    const NAME: &'static str = topic::PLANT_STATE;
}
impl Topic for ActuatorCommand {
    const INJECTABLE: bool = true;
    // 1 kHz: 256 ms of samples.
    const RECORD_BUFFER: usize = 256;
    fn poison(&mut self) {
        self.u = [f64::NAN; MAX_INPUT];
    }
    const NAME: &'static str = topic::PLANT_ACTUATOR;
}
impl Topic for MpcPlan {
    const INJECTABLE: bool = true;
    fn poison(&mut self) {
        self.u = [f64::NAN; MAX_HORIZON * MAX_INPUT];
    }
    const NAME: &'static str = topic::MPC_PLAN;
}
impl Topic for BmiCommand {
    const INJECTABLE: bool = true;
    fn poison(&mut self) {
        self.value = f64::NAN;
        self.probabilities = [f64::NAN; 3];
    }
    const NAME: &'static str = topic::BMI_COMMAND;
}
impl Topic for CollisionEvent {
    const NAME: &'static str = topic::PLANT_COLLISION;
    // Events are not latest-value: keep a few so none is lost between two polls.
    const BUFFER: usize = 16;
    const HISTORY: usize = 0;
}
impl Topic for EegChunk {
    const INJECTABLE: bool = true;
    fn poison(&mut self) {
        self.data = [f64::NAN; EEG_CHANNELS * EEG_CHUNK];
    }
    const NAME: &'static str = topic::BMI_EEG;
    // A stream, not a latest value: every chunk must reach the classifier.
    const BUFFER: usize = 64;
    const RECORD_BUFFER: usize = 64;
    const HISTORY: usize = 0;
}
impl Topic for RangeScan {
    const INJECTABLE: bool = true;
    fn poison(&mut self) {
        self.ranges = [f64::NAN; crate::safety::MAX_BEAMS];
    }
    const NAME: &'static str = topic::SENSOR_RANGE;
}
impl Topic for GuardEvent {
    const NAME: &'static str = topic::GUARD_EVENT;
    const BUFFER: usize = 16;
    const HISTORY: usize = 0;
}
impl Topic for Manoeuvre {
    const NAME: &'static str = topic::MPC_MANOEUVRE;
}
impl Topic for Retained {
    const NAME: &'static str = topic::GRAPH_RETAINED;
}
impl Topic for ProcessStats {
    const NAME: &'static str = topic::STATS;
    // Every process publishes here; the launcher must see each one's last sample.
    const BUFFER: usize = 64;
    const RECORD_BUFFER: usize = 64;
    const HISTORY: usize = 0;
    const MAX_PUBLISHERS: usize = 16;
}

/// One topic's binding as [`Topic`] states it: what a reference page or a tool lists about it
/// without naming the sample types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    /// [`Topic::NAME`].
    pub name: &'static str,
    /// The sample type's name without its module path (`PlantState`).
    pub sample: &'static str,
    /// The sample's size, bytes (what one publish copies into shared memory).
    pub size_bytes: usize,
    /// [`Topic::BUFFER`].
    pub buffer: usize,
    /// [`Topic::RECORD_BUFFER`].
    pub record_buffer: usize,
    /// [`Topic::HISTORY`].
    pub history: usize,
    /// [`Topic::MAX_PUBLISHERS`].
    pub max_publishers: usize,
    /// [`Topic::INJECTABLE`].
    pub injectable: bool,
}

impl TopicInfo {
    /// The binding of `T`.
    pub fn of<T: Topic>() -> Self {
        let full = std::any::type_name::<T>();
        Self {
            name: T::NAME,
            sample: full.rsplit("::").next().unwrap_or(full),
            size_bytes: std::mem::size_of::<T>(),
            buffer: T::BUFFER,
            record_buffer: T::RECORD_BUFFER,
            history: T::HISTORY,
            max_publishers: T::MAX_PUBLISHERS,
            injectable: T::INJECTABLE,
        }
    }
}

/// Every topic of the wire contract, one per `impl Topic` above, in that order (a unit test
/// holds the list to the impls).
pub fn topics() -> Vec<TopicInfo> {
    vec![
        TopicInfo::of::<PlantState>(),
        TopicInfo::of::<ActuatorCommand>(),
        TopicInfo::of::<MpcPlan>(),
        TopicInfo::of::<BmiCommand>(),
        TopicInfo::of::<CollisionEvent>(),
        TopicInfo::of::<EegChunk>(),
        TopicInfo::of::<RangeScan>(),
        TopicInfo::of::<GuardEvent>(),
        TopicInfo::of::<Manoeuvre>(),
        TopicInfo::of::<Retained>(),
        TopicInfo::of::<ProcessStats>(),
    ]
}

const MAX_SUBSCRIBERS: usize = 16;
const MAX_NODES: usize = 32;

/// An IPC failure, with the service it concerns.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Creating the node failed.
    #[error("iceoryx2 node `{node}`: {reason}")]
    Node {
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Opening or creating a service or port failed.
    #[error("service `{service}`: {reason}")]
    Service {
        /// Full service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Sending or receiving failed.
    #[error("service `{service}`: {reason}")]
    Transfer {
        /// Full service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// One process's iceoryx2 node in a graph instance.
pub struct GraphNode {
    node: Node<ipc::Service>,
    graph: GraphId,
    trust: Trust,
}

impl GraphNode {
    /// Creates the node `name` in graph `graph`. iceoryx2's own signal handling is disabled; see
    /// [`crate::signals`]. Its subscribers accept what [`Trust::from_env`] says (the graph that
    /// started this process, or anyone for a process started by hand).
    pub fn new(graph: &GraphId, name: &str) -> Result<Self, IpcError> {
        let err = |reason: String| IpcError::Node {
            node: name.to_string(),
            reason,
        };
        let trust = Trust::from_env().map_err(|e| err(e.to_string()))?;
        let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
        let config = graph.iceoryx_config();
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok(Self {
            node,
            graph: graph.clone(),
            trust,
        })
    }

    /// Whose samples the subscribers made from now on accept.
    pub fn set_trust(&mut self, trust: Trust) {
        self.trust = trust;
    }

    /// Whose samples this node's subscribers accept.
    pub fn trust(&self) -> Trust {
        self.trust
    }

    /// The publishers on `topic` from outside this node's trust (none under [`Trust::Any`], none
    /// for a topic no process has opened, none for a name that is not a topic): who holds a
    /// slot the graph's own process should have.
    pub fn foreign_publishers(&self, topic: &str) -> Vec<Holder> {
        use crate::names::topic::*;
        match topic {
            PLANT_STATE => self.foreign_publishers_of::<PlantState>(),
            PLANT_COLLISION => self.foreign_publishers_of::<CollisionEvent>(),
            PLANT_ACTUATOR => self.foreign_publishers_of::<ActuatorCommand>(),
            MPC_PLAN => self.foreign_publishers_of::<MpcPlan>(),
            BMI_EEG => self.foreign_publishers_of::<EegChunk>(),
            BMI_COMMAND => self.foreign_publishers_of::<BmiCommand>(),
            SENSOR_RANGE => self.foreign_publishers_of::<RangeScan>(),
            GUARD_EVENT => self.foreign_publishers_of::<GuardEvent>(),
            MPC_MANOEUVRE => self.foreign_publishers_of::<Manoeuvre>(),
            GRAPH_RETAINED => self.foreign_publishers_of::<Retained>(),
            STATS => self.foreign_publishers_of::<ProcessStats>(),
            _ => Vec::new(),
        }
    }

    fn foreign_publishers_of<T: Topic>(&self) -> Vec<Holder> {
        if self.trust == Trust::Any {
            return Vec::new();
        }
        let Ok((_, factory)) = self.service_opened::<T>(false) else {
            return Vec::new();
        };
        let mut ids = Vec::new();
        factory.dynamic_config().list_publishers(|p| {
            ids.push(p.node_id);
            CallbackProgression::Continue
        });
        let mut names = Vec::new();
        let _ = factory.nodes(|state| {
            if let NodeState::Alive(view) = &state
                && let Some(d) = view.details()
            {
                names.push((view.id().value(), d.name().as_str().to_string()));
            }
            CallbackProgression::Continue
        });
        let mut out = Vec::new();
        for id in ids {
            let pid = id.pid::<ipc::Service>().map(|p| p.value()).unwrap_or(0);
            if self.trust == Trust::Any || (pid > 0 && self.trust.accepts(pid)) {
                continue;
            }
            let node = names
                .iter()
                .find(|(n, _)| *n == id.value())
                .map_or_else(|| "?".to_string(), |(_, name)| name.clone());
            out.push(Holder {
                topic: T::NAME,
                node,
                pid,
                cmdline: if pid > 0 {
                    crate::procs::cmdline(pid)
                } else {
                    Vec::new()
                },
            });
        }
        out
    }

    /// The graph this node belongs to.
    pub fn graph(&self) -> &GraphId {
        &self.graph
    }

    fn service<T: Topic>(
        &self,
    ) -> Result<
        (
            String,
            iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        ),
        IpcError,
    > {
        self.service_opened::<T>(true)
    }

    /// The service of `T`, created when `create` and it does not exist yet.
    fn service_opened<T: Topic>(
        &self,
        create: bool,
    ) -> Result<
        (
            String,
            iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        ),
        IpcError,
    > {
        let full = self.graph.service(T::NAME);
        let err = |reason: String| IpcError::Service {
            service: full.clone(),
            reason,
        };
        let name = ServiceName::new(&full).map_err(|e| err(format!("{e:?}")))?;
        let builder = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(T::BUFFER.max(T::RECORD_BUFFER))
            .history_size(T::HISTORY)
            .max_publishers(T::MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES);
        let factory = if create {
            builder
                .open_or_create()
                .map_err(|e| err(format!("{e:?}")))?
        } else {
            builder.open().map_err(|e| err(format!("{e:?}")))?
        };
        Ok((full, factory))
    }

    /// A publisher of `T` on its topic.
    pub fn publisher<T: Topic>(&self) -> Result<Publisher<T>, IpcError> {
        let (service, factory) = self.service::<T>()?;
        let port = factory
            .publisher_builder()
            .create()
            .map_err(|e| IpcError::Service {
                service: service.clone(),
                reason: format!("{e:?}"),
            })?;
        Ok(Publisher {
            port,
            _factory: factory,
            service,
            seq: 0,
        })
    }

    /// A subscriber of `T` on its topic.
    pub fn subscriber<T: Topic>(&self) -> Result<Subscriber<T>, IpcError> {
        self.subscriber_with_buffer::<T>(T::BUFFER)
    }

    /// A subscriber of `T` that keeps the topic's [`Topic::RECORD_BUFFER`] samples (the
    /// recorder: every sample, not the latest value).
    pub fn recording_subscriber<T: Topic>(&self) -> Result<Subscriber<T>, IpcError> {
        self.subscriber_with_buffer::<T>(T::BUFFER.max(T::RECORD_BUFFER))
    }

    fn subscriber_with_buffer<T: Topic>(&self, buffer: usize) -> Result<Subscriber<T>, IpcError> {
        let (service, factory) = self.service::<T>()?;
        let port = factory
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| IpcError::Service {
                service: service.clone(),
                reason: format!("{e:?}"),
            })?;
        Ok(Subscriber {
            port,
            _factory: factory,
            service,
            trust: self.trust,
            decisions: RefCell::new(Decisions::default()),
            foreign: Cell::new(Foreign::default()),
        })
    }
}

/// A typed publisher that numbers its samples.
pub struct Publisher<T: Topic> {
    port: IoxPublisher<ipc::Service, T, ()>,
    _factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    service: String,
    seq: u64,
}

impl<T: Topic> Publisher<T> {
    /// Publishes `value`, filling its header's sequence number; the stamp is the caller's (the
    /// instant the content is valid). Returns the sequence number used.
    pub fn publish(&mut self, mut value: T) -> Result<u64, IpcError> {
        let mut copies = 1;
        if T::INJECTABLE {
            match crate::fault::active() {
                Some(Corruption::Nan) => value.poison(),
                Some(Corruption::Stale) => {
                    let h = value.header_mut();
                    h.stamp_ns = h.stamp_ns.saturating_sub(crate::fault::STALE_BY_NS);
                }
                Some(Corruption::Flood) => copies = crate::fault::FLOOD_FACTOR,
                None => {}
            }
        }
        for _ in 1..copies {
            self.send(value)?;
        }
        self.send(value)
    }

    fn send(&mut self, mut value: T) -> Result<u64, IpcError> {
        self.seq += 1;
        value.header_mut().seq = self.seq;
        let err = |reason: String| IpcError::Transfer {
            service: self.service.clone(),
            reason,
        };
        let sample = self.port.loan_uninit().map_err(|e| err(format!("{e:?}")))?;
        let sample = sample.write_payload(value);
        sample.send().map_err(|e| err(format!("{e:?}")))?;
        Ok(self.seq)
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// A typed subscriber. It hands out only samples whose sender its node's [`Trust`] accepts;
/// the others are refused and counted ([`Subscriber::foreign`]).
pub struct Subscriber<T: Topic> {
    port: IoxSubscriber<ipc::Service, T, ()>,
    _factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    service: String,
    trust: Trust,
    decisions: RefCell<Decisions>,
    foreign: Cell<Foreign>,
}

impl<T: Topic> Subscriber<T> {
    /// Drains the buffer and returns the newest sample, if any arrived since the last call.
    pub fn latest(&self) -> Result<Option<T>, IpcError> {
        let mut last = None;
        while let Some(sample) = self.receive()? {
            last = Some(sample);
        }
        Ok(last)
    }

    /// The next buffered sample (oldest first), copied out of shared memory.
    pub fn receive(&self) -> Result<Option<T>, IpcError> {
        Ok(self.receive_with_origin()?.map(|(s, _)| s))
    }

    /// Like [`Subscriber::receive`], with the id of the publisher port that sent it (each
    /// publisher numbers its own samples; a restarted process has a new id).
    pub fn receive_with_origin(&self) -> Result<Option<(T, u128)>, IpcError> {
        loop {
            match self.port.receive() {
                Ok(Some(sample)) => {
                    let node = sample.header().node_id();
                    let pid = node.pid::<ipc::Service>().ok().map(|p| p.value());
                    let accepted =
                        self.decisions
                            .borrow_mut()
                            .accepts(self.trust, node.value(), pid);
                    if accepted {
                        return Ok(Some((*sample, sample.header().publisher_id().value())));
                    }
                    let mut f = self.foreign.get();
                    f.count += 1;
                    f.last_pid = pid.unwrap_or(0);
                    self.foreign.set(f);
                }
                Ok(None) => return Ok(None),
                Err(e) => {
                    return Err(IpcError::Transfer {
                        service: self.service.clone(),
                        reason: format!("{e:?}"),
                    });
                }
            }
        }
    }

    /// The samples refused so far because a process outside the graph sent them.
    pub fn foreign(&self) -> Foreign {
        self.foreign.get()
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sample types of the `impl Topic for` blocks of `source` (up to its tests) that
    /// `list` misses, and the entries of `list` with no impl.
    fn mismatches(source: &str, list: &[TopicInfo]) -> Vec<String> {
        let code = source.split("#[cfg(test)]").next().unwrap_or(source);
        let marker = concat!("impl ", "Topic for ");
        let impls: Vec<&str> = code
            .match_indices(marker)
            .filter_map(|(i, _)| code[i + marker.len()..].split_whitespace().next())
            .collect();
        let mut out: Vec<String> = impls
            .iter()
            .filter(|t| !list.iter().any(|i| i.sample == **t))
            .map(|t| format!("impl Topic for {t} is not in topics()"))
            .collect();
        out.extend(
            list.iter()
                .filter(|i| !impls.contains(&i.sample))
                .map(|i| format!("topics() lists {} without an impl", i.sample)),
        );
        out
    }

    #[test]
    fn the_list_covers_every_topic_impl() {
        let list = topics();
        assert_eq!(
            mismatches(include_str!("ports.rs"), &list),
            Vec::<String>::new()
        );
        let mut names: Vec<&str> = list.iter().map(|t| t.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), list.len(), "a topic name twice");
        let stats = list.iter().find(|t| t.name == topic::STATS).unwrap();
        assert_eq!(stats.sample, "ProcessStats");
        assert_eq!(stats.max_publishers, 16);
        assert_eq!(stats.size_bytes, std::mem::size_of::<ProcessStats>());
    }

    /// Negative control: an impl the list lacks, and an entry without an impl, are reported.
    #[test]
    fn a_topic_missing_from_the_list_is_reported() {
        let list = topics();
        let source = format!(
            "{}\n{} Extra {{}}\n",
            include_str!("ports.rs")
                .split("#[cfg(test)]")
                .next()
                .unwrap(),
            concat!("impl ", "Topic for")
        );
        assert_eq!(
            mismatches(&source, &list),
            ["impl Topic for Extra is not in topics()"]
        );
        let short = &list[1..];
        assert_eq!(
            mismatches(include_str!("ports.rs"), short),
            ["impl Topic for PlantState is not in topics()"]
        );
        assert_eq!(
            mismatches("", &list[..1]),
            ["topics() lists PlantState without an impl"]
        );
    }
}
