//! The stream's channels mapped to the model's electrodes by label (an LSL stream declares them
//! in `desc/channels/channel/label`, LSL's meta-data convention for EEG), and the scale of each
//! channel's unit to the model's µV.

use crate::lsl::LslError;

/// One label as the electrode it names: trimmed, without EDF's trailing dots ("Fc5." is FC5),
/// without an "EEG " prefix ("EEG Fz"), case-insensitive.
pub fn electrode_of(label: &str) -> String {
    let l = label.trim().trim_end_matches('.').trim();
    let l = l
        .strip_prefix("EEG ")
        .or_else(|| l.strip_prefix("eeg "))
        .unwrap_or(l);
    l.trim().to_ascii_lowercase()
}

/// The factor from a channel's declared unit to µV; `None` for a unit that is not a voltage.
/// An undeclared unit is taken as µV (what amplifiers' LSL apps stream and EDF+ EEG holds).
pub fn to_microvolts(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "" | "microvolts" | "microvolt" | "uv" | "µv" | "μv" => Some(1.0),
        "millivolts" | "millivolt" | "mv" => Some(1e3),
        "volts" | "volt" | "v" => Some(1e6),
        "nanovolts" | "nanovolt" | "nv" => Some(1e-3),
        _ => None,
    }
}

/// Where each of the model's electrodes is in the stream's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelMap {
    /// For each model electrode, its stream channel and scale to µV; `None`: absent from the
    /// stream and not used by the model (sent as 0).
    pub source: Vec<Option<(usize, f64)>>,
    /// The stream's channel count.
    pub stream_channels: usize,
    /// Electrodes the model does not use and the stream lacks.
    pub unused_absent: Vec<String>,
}

impl ChannelMap {
    /// Maps `labels` / `units` (the stream's channels, in order) to `electrodes` (the model's,
    /// `needed[i]`: used by its selected features). Errors (one line, naming `stream`): an
    /// electrode the model needs is absent (all of them are named), or labelled twice, or one
    /// it needs is in a unit that is not a voltage.
    pub fn new(
        stream: &str,
        labels: &[String],
        units: &[String],
        electrodes: &[String],
        needed: &[bool],
    ) -> Result<Self, LslError> {
        let have: Vec<String> = labels.iter().map(|l| electrode_of(l)).collect();
        let mut source = Vec::with_capacity(electrodes.len());
        let (mut missing, mut twice, mut bad_unit, mut unused_absent) =
            (vec![], vec![], vec![], vec![]);
        for (i, e) in electrodes.iter().enumerate() {
            let want = electrode_of(e);
            let at: Vec<usize> = (0..have.len()).filter(|&k| have[k] == want).collect();
            let used = needed.get(i).copied().unwrap_or(true);
            match at.as_slice() {
                [] if used => missing.push(e.clone()),
                [] => {
                    unused_absent.push(e.clone());
                    source.push(None);
                }
                [k] => {
                    let unit = units.get(*k).map(String::as_str).unwrap_or("");
                    match to_microvolts(unit) {
                        Some(s) => source.push(Some((*k, s))),
                        None if used => bad_unit.push(format!("{e} in {unit:?}")),
                        None => {
                            unused_absent.push(e.clone());
                            source.push(None);
                        }
                    }
                }
                _ if used => twice.push(e.clone()),
                _ => {
                    unused_absent.push(e.clone());
                    source.push(None);
                }
            }
        }
        if !missing.is_empty() {
            return Err(LslError::MissingElectrodes {
                stream: stream.to_string(),
                electrodes: electrodes.to_vec(),
                missing,
                labels: labels.to_vec(),
            });
        }
        if !twice.is_empty() {
            return Err(LslError::Duplicate {
                stream: stream.to_string(),
                twice,
            });
        }
        if !bad_unit.is_empty() {
            return Err(LslError::Unit {
                stream: stream.to_string(),
                found: bad_unit,
            });
        }
        Ok(Self {
            source,
            stream_channels: labels.len(),
            unused_absent,
        })
    }

    /// The model's electrodes (in µV) of one stream sample; `None` if the sample has the wrong
    /// length or a value that is not finite.
    pub fn electrodes(&self, sample: &[f64], out: &mut Vec<f64>) -> Option<()> {
        if sample.len() != self.stream_channels {
            return None;
        }
        out.clear();
        for s in &self.source {
            let v = match s {
                Some((k, scale)) => sample[*k] * scale,
                None => 0.0,
            };
            if !v.is_finite() {
                return None;
            }
            out.push(v);
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn labels_map_by_name_in_any_order_and_unit() {
        let electrodes = strings(&["FC3", "Fz", "C4"]);
        let labels = strings(&["C4..", "EEG FZ", "x", "Fc3."]);
        let units = strings(&["microvolts", "mV", "", "V"]);
        let m = ChannelMap::new("s", &labels, &units, &electrodes, &[true; 3]).unwrap();
        assert_eq!(
            m.source,
            vec![Some((3, 1e6)), Some((1, 1e3)), Some((0, 1.0))]
        );
        let mut out = vec![];
        m.electrodes(&[4.0, 2.0, 9.0, 1e-6], &mut out).unwrap();
        assert_eq!(out, vec![1.0, 2000.0, 4.0]);
        // A short sample or a NaN is refused.
        assert!(m.electrodes(&[1.0, 2.0, 3.0], &mut out).is_none());
        assert!(m.electrodes(&[f64::NAN, 2.0, 3.0, 4.0], &mut out).is_none());
    }

    #[test]
    fn missing_electrodes_are_all_named() {
        let electrodes = strings(&["FC3", "Fz", "C4", "Cz"]);
        let labels = strings(&["Ch1", "Ch2", "Ch3"]);
        let e = ChannelMap::new("amp", &labels, &[], &electrodes, &[true, true, false, true])
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"amp\""), "{e}");
        assert!(e.contains("missing FC3 Fz Cz"), "{e}");
        assert!(!e.contains('\n'), "{e}");
        // An electrode the model does not use may be absent: sent as 0.
        let labels = strings(&["FC3", "Fz", "Cz"]);
        let m =
            ChannelMap::new("amp", &labels, &[], &electrodes, &[true, true, false, true]).unwrap();
        assert_eq!(m.unused_absent, vec!["C4".to_string()]);
        let mut out = vec![];
        m.electrodes(&[1.0, 2.0, 3.0], &mut out).unwrap();
        assert_eq!(out, vec![1.0, 2.0, 0.0, 3.0]);
    }

    #[test]
    fn twice_labelled_and_non_voltage_channels_are_refused() {
        let electrodes = strings(&["Fz"]);
        let e = ChannelMap::new("s", &strings(&["Fz", "FZ."]), &[], &electrodes, &[true]);
        assert!(e.unwrap_err().to_string().contains("more than once"));
        let e = ChannelMap::new(
            "s",
            &strings(&["Fz"]),
            &strings(&["degC"]),
            &electrodes,
            &[true],
        );
        assert!(e.unwrap_err().to_string().contains("Fz in \"degC\""));
    }
}
