//! The recorder and the replay of a graph: every topic of an instance written to one MCAP file
//! (the format is docs/operating/recording.md), and a recording's topics published again.
//!
//! The core is pure: a sample's JSON message and schema (`json`, `topics`), the drop
//! accounting from sequence numbers (`accounting`), the chunk policy (`chunks`), the MCAP
//! writer (`writer`) and reader with the replay schedule (`replay`). The binary
//! `stack-recorder` is the thin shell that subscribes and writes; `stack replay` and the
//! process `stack-replay` publish.

pub mod accounting;
pub mod chunks;
pub mod json;
pub mod player;
pub mod replay;
pub mod topics;
pub mod writer;
