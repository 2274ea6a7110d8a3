//! The classifier's decisions as an LSL marker stream.
//!
//! One string channel, irregular rate, type "Markers", a JSON object per decision. Why a string
//! marker and not a float channel set: LabRecorder records string markers in XDF beside the EEG
//! like any stream, and the tools that read XDF (pyxdf, MNE's `read_raw_xdf` annotations,
//! EEGLAB's xdfimport, MNE-LSL, OpenViBE) treat a "Markers" stream of strings as events; a
//! float stream would be read as a signal. JSON keeps every field named, so a recording stays
//! readable without this code: `{"class","value","probabilities":[rest,left,right],
//! "raw_class","no_signal","window_end","t_s","stamp_ns"}`. The marker's LSL time stamp is the
//! decision's instant on this machine's LSL clock.

use crate::lsl::LslError;
use crate::lsl::clock::ClockMap;
use crate::online::Decision;

/// The marker text of decision `d`, made at scenario time `t_s` and graph time `stamp_ns`.
pub fn marker(d: &Decision, t_s: f64, stamp_ns: u64) -> String {
    serde_json::json!({
        "class": d.class,
        "value": d.value,
        "probabilities": d.probabilities,
        "raw_class": d.raw_class,
        "no_signal": d.no_signal,
        "window_end": d.window_end,
        "t_s": t_s,
        "stamp_ns": stamp_ns,
    })
    .to_string()
}

/// The marker outlet.
pub struct DecisionOutlet {
    outlet: labstream::Outlet,
    clock: ClockMap,
    name: String,
}

impl DecisionOutlet {
    /// Publishes the marker stream `name` (source id `source_id`); errors name the stream.
    pub fn new(name: &str, source_id: &str) -> Result<Self, LslError> {
        let fail = |source: labstream::Error| LslError::Publish {
            outlet: name.to_string(),
            source,
        };
        let info = labstream::StreamInfo::builder(name, "Markers", labstream::Format::String)
            .irregular()
            .source_id(source_id)
            .channel_labels(["decision"])
            .build()
            .map_err(fail)?;
        let outlet = labstream::Outlet::new(info).map_err(fail)?;
        Ok(Self {
            outlet,
            clock: ClockMap::from_pair(labstream::clock(), stack_ipc::clock::monotonic_ns()),
            name: name.to_string(),
        })
    }

    /// Pushes decision `d` (scenario time `t_s`, graph time `stamp_ns`); errors name the stream.
    pub fn push(&self, d: &Decision, t_s: f64, stamp_ns: u64) -> Result<(), LslError> {
        let lsl_s = (stamp_ns as f64 - self.clock.offset_ns) * 1e-9;
        self.outlet
            .push_text_at(&marker(d, t_s, stamp_ns), lsl_s)
            .map_err(|source| LslError::Push {
                outlet: self.name.clone(),
                source,
            })
    }

    /// Inlets reading it now.
    pub fn consumers(&self) -> usize {
        self.outlet.consumer_count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_marker_carries_every_field_of_the_decision() {
        let d = Decision {
            class: -1,
            value: 0.75,
            probabilities: [0.05, 0.2, 0.75],
            no_signal: false,
            raw_class: -1,
            window_end: Some(480),
        };
        let v: serde_json::Value = serde_json::from_str(&marker(&d, 3.5, 42)).unwrap();
        assert_eq!(v["class"], -1);
        assert_eq!(v["value"], 0.75);
        assert_eq!(v["probabilities"][2], 0.75);
        assert_eq!(v["raw_class"], -1);
        assert_eq!(v["no_signal"], false);
        assert_eq!(v["window_end"], 480);
        assert_eq!(v["t_s"], 3.5);
        assert_eq!(v["stamp_ns"], 42);
        let none = Decision {
            window_end: None,
            no_signal: true,
            ..d
        };
        let v: serde_json::Value = serde_json::from_str(&marker(&none, 0.0, 1)).unwrap();
        assert!(v["window_end"].is_null());
        assert_eq!(v["no_signal"], true);
    }
}
