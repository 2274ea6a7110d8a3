//! The wire contract of the control stack.
//!
//! Every process of the graph talks to the others only through the fixed-size, `#[repr(C)]`
//! sample types of [`samples`], published on iceoryx2 publish-subscribe services whose names are
//! built by [`names`] from a graph instance prefix, so two graphs (or two tests) on one machine
//! never see each other. [`ports`] holds the typed port helpers (latest-value semantics, safe
//! overflow, small buffers), [`clock`] the CLOCK_MONOTONIC time base shared by all stamps, and
//! [`cleanup`] the removal of stale resources left by a process that died, and [`stats`] the
//! heartbeat every process publishes, with typed counters per role. [`origin`] binds what a
//! process reads to the graph that started it: a sample from a process outside the graph is
//! refused and counted ([`procs`] reads who sent it from `/proc`).
//!
//! A real driver (plant hardware, EEG amplifier) is just another binary that serves the same
//! topics with the same types: nothing else in the graph needs to know.

/// Implements [`samples::Stamped`] for sample types with a `header` field.
macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl $crate::samples::Stamped for $t {
            fn header(&self) -> &$crate::samples::Header { &self.header }
            fn header_mut(&mut self) -> &mut $crate::samples::Header { &mut self.header }
        }
    )*};
}

pub mod cleanup;
pub mod clock;
pub mod fault;
pub mod names;
pub mod node;
pub mod origin;
pub mod ports;
pub mod procs;
pub mod rt_report;
pub mod safety;
pub mod samples;
pub mod signals;
pub mod stats;

pub use names::GraphId;
pub use node::{Node, Tick, Wiring};
pub use ports::{GraphNode, IpcError, Publisher, Subscriber, Topic, TopicInfo, topics};
pub use rt_report::RealtimeGot;
pub use safety::*;
pub use samples::*;
pub use stats::*;
