//! EEG over the Lab Streaming Layer (LSL): the EEG source's live input and the classifier's
//! decision outlet.
//!
//! The pure parts are here and unit-tested: the stream's channels mapped to the model's
//! electrodes by label, with their units ([`channels`]); LSL time stamps onto the graph's clock
//! ([`clock`]); samples cut into `bmi/eeg` chunks on sample indices, with the gaps a dropout
//! leaves ([`chunker`]); a decision as an LSL marker ([`marker`]). The network side
//! ([`reader`]: resolve, full description, inlet, stall and reconnection) runs on its own thread
//! over the pure-Rust `labstream` crate (the LSL protocol of liblsl 1.16+), so nothing from the
//! network can block the source's loop.

pub mod channels;
pub mod chunker;
pub mod clock;
pub mod input;
pub mod marker;
pub mod reader;
