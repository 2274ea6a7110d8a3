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

/// Why an LSL stream cannot be used, or the decision outlet cannot publish: one line naming the
/// stream and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum LslError {
    /// Electrodes the model needs are not among the stream's channel labels.
    #[error(
        "LSL stream {stream:?}: channels: expected the model's electrodes {} by label, missing {} (the stream has {})",
        .electrodes.join(" "),
        .missing.join(" "),
        .labels.join(" ")
    )]
    MissingElectrodes {
        /// The stream's name.
        stream: String,
        /// The model's electrodes.
        electrodes: Vec<String>,
        /// Those the model needs and the stream lacks.
        missing: Vec<String>,
        /// The stream's channel labels.
        labels: Vec<String>,
    },
    /// Electrodes labelled more than once.
    #[error(
        "LSL stream {stream:?}: channels: expected each electrode once, found {} more than once",
        .twice.join(" ")
    )]
    Duplicate {
        /// The stream's name.
        stream: String,
        /// The electrodes labelled twice or more.
        twice: Vec<String>,
    },
    /// Electrodes the model needs in a unit that is not a voltage.
    #[error(
        "LSL stream {stream:?}: channels: expected units of voltage (µV, mV, V), found {}",
        .found.join(", ")
    )]
    Unit {
        /// The stream's name.
        stream: String,
        /// Each such electrode with its unit (`Fz in "degC"`).
        found: Vec<String>,
    },
    /// A stream without a regular rate.
    #[error(
        "LSL stream {stream:?}: nominal rate: expected {model_fs} Hz (the model's), found an irregular stream"
    )]
    Irregular {
        /// The stream's name.
        stream: String,
        /// The model's rate, Hz.
        model_fs: f64,
    },
    /// A stream at another rate than the model's.
    #[error(
        "LSL stream {stream:?}: nominal rate: expected {model_fs} Hz (the model's), found {rate} Hz; \
         resample at the amplifier or train a model at {rate} Hz"
    )]
    Rate {
        /// The stream's name.
        stream: String,
        /// The stream's nominal rate, Hz.
        rate: f64,
        /// The model's rate, Hz.
        model_fs: f64,
    },
    /// The stream's full description cannot be fetched.
    #[error("LSL stream {stream:?}: cannot read its description (channel labels): {source}")]
    Description {
        /// The stream's name.
        stream: String,
        /// Why.
        source: labstream::Error,
    },
    /// A stream of strings (markers), not of EEG samples.
    #[error("LSL stream {stream:?}: channel format: expected numbers (EEG), found strings")]
    Strings {
        /// The stream's name.
        stream: String,
    },
    /// No inlet can be opened on the stream.
    #[error("LSL stream {stream:?}: cannot open an inlet: {source}")]
    Inlet {
        /// The stream's name.
        stream: String,
        /// Why.
        source: labstream::Error,
    },
    /// The marker outlet cannot be published.
    #[error("LSL outlet {outlet:?}: cannot publish: {source}")]
    Publish {
        /// The outlet's stream name.
        outlet: String,
        /// Why.
        source: labstream::Error,
    },
    /// A decision cannot be pushed to the marker outlet.
    #[error("LSL outlet {outlet:?}: {source}")]
    Push {
        /// The outlet's stream name.
        outlet: String,
        /// Why.
        source: labstream::Error,
    },
}
