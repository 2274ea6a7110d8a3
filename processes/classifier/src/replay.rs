//! Replaying a recording through the online core the classifier process runs
//! ([`OnlineClassifier`]: sliding 2 s window, a decision every 100 ms, debouncing) and measuring what a user would feel: false evasions per minute during rest,
//! and detection and latency during imagery segments.

use crate::debounce::DebounceSettings;
use crate::edf::EdfFile;
use crate::features::{channels, class_of};
use crate::model::Model;
use crate::online::OnlineClassifier;
use crate::source::SourceError;
use std::path::Path;

/// What a replay measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayReport {
    /// Replayed duration, s.
    pub duration_s: f64,
    /// Evasions emitted in total.
    pub evasions: usize,
    /// Evasions emitted while the user rested (T0) with the whole 2 s window inside the rest
    /// segment, per minute of rest.
    pub false_evasions_per_min: f64,
    /// Rest time, s.
    pub rest_s: f64,
    /// Imagery segments.
    pub task_segments: usize,
    /// Imagery segments whose first evasion (decided on a window overlapping the segment) had
    /// the right direction.
    pub detected: usize,
    /// Imagery segments whose first evasion had the wrong direction.
    pub wrong_direction: usize,
    /// Median latency from segment onset to the first correct evasion, s (detected segments).
    pub median_latency_s: Option<f64>,
}

/// One decision of the online path on a window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindowDecision {
    /// Index one past the window's last sample.
    pub window_end: u64,
    /// The SVM's vote on the window.
    pub raw_class: i8,
    /// The debounced class published.
    pub class: i8,
    /// Probabilities of (0, 1, -1).
    pub probabilities: [f64; 3],
    /// No decision possible (the window not yet full).
    pub no_signal: bool,
}

impl WindowDecision {
    /// The record of decision `d` (None before any EEG).
    pub fn of(d: &crate::online::Decision) -> Option<Self> {
        Some(Self {
            window_end: d.window_end?,
            raw_class: d.raw_class,
            class: d.class,
            probabilities: d.probabilities,
            no_signal: d.no_signal,
        })
    }
}

/// Replays `edf` through `model` with debouncer `settings`.
pub fn replay(
    model: &Model,
    edf: &Path,
    settings: DebounceSettings,
) -> Result<ReplayReport, SourceError> {
    replay_decisions(model, edf, settings).map(|r| r.0)
}

/// [`replay`], with every decision of the online path.
pub fn replay_decisions(
    model: &Model,
    edf: &Path,
    settings: DebounceSettings,
) -> Result<(ReplayReport, Vec<WindowDecision>), SourceError> {
    let f = EdfFile::read(edf)?;
    let ch = channels(&f).map_err(|source| SourceError::Channels {
        file: edf.display().to_string(),
        source,
    })?;
    let spec = model.spec;
    let n = ch[0].len();
    // The online core as the classifier process runs it: 100 ms chunks, a decision after each.
    let chunk = (0.1 * spec.fs).round() as usize;
    let mut online = OnlineClassifier::new(model.clone(), settings, f64::INFINITY)?;
    // The segment (label, onset, end) that contains a time.
    let segments: Vec<(i8, f64, f64)> = f
        .annotations
        .iter()
        .filter_map(|a| {
            class_of(&a.text).map(|c| (c, a.onset_s, a.onset_s + a.duration_s.unwrap_or(0.0)))
        })
        .collect();
    let segment_at = |t: f64| segments.iter().position(|s| t >= s.1 && t < s.2);
    let mut emitted: Vec<(f64, i8)> = Vec::new();
    let mut decisions = Vec::new();
    let mut end = chunk;
    while end <= n {
        let t = end as f64 / spec.fs; // the decision is available at the chunk's end
        let part: Vec<&[f64]> = ch.iter().map(|c| &c[end - chunk..end]).collect();
        online.push(t, &part);
        let d = online.decide(t);
        decisions.extend(WindowDecision::of(&d));
        if d.class != 0 {
            emitted.push((t, d.class));
        }
        end += chunk;
    }
    let rest_s: f64 = segments
        .iter()
        .filter(|s| s.0 == 0)
        .map(|s| s.2 - s.1)
        .sum();
    // A false evasion: its whole window lies in one rest segment (just after imagery the window
    // still holds imagery EEG: that is a late detection, counted with its segment below).
    let win_s = spec.window as f64 / spec.fs;
    let false_evasions = emitted
        .iter()
        .filter(|(t, _)| {
            segment_at(*t).is_some_and(|i| segments[i].0 == 0 && t - win_s >= segments[i].1 - 1e-9)
        })
        .count();
    let (mut detected, mut wrong, mut latencies) = (0, 0, Vec::new());
    let tasks: Vec<&(i8, f64, f64)> = segments.iter().filter(|s| s.0 != 0).collect();
    for s in &tasks {
        let inside: Vec<&(f64, i8)> = emitted
            .iter()
            // Decisions whose window overlaps the segment.
            .filter(|(t, _)| *t >= s.1 && *t < s.2 + win_s)
            .collect();
        match inside.first() {
            Some((t, c)) if *c == s.0 => {
                detected += 1;
                latencies.push(t - s.1);
            }
            Some(_) => wrong += 1,
            None => {}
        }
    }
    latencies.sort_by(f64::total_cmp);
    Ok((
        ReplayReport {
            duration_s: n as f64 / spec.fs,
            evasions: emitted.len(),
            false_evasions_per_min: false_evasions as f64 / (rest_s / 60.0).max(1e-9),
            rest_s,
            task_segments: tasks.len(),
            detected,
            wrong_direction: wrong,
            median_latency_s: latencies.get(latencies.len() / 2).copied(),
        },
        decisions,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureSpec;
    use crate::model::train_with;
    use crate::synthetic::{Settings, generate, write_edf};

    /// On synthetic EEG with clear ERD the replayed online path detects most imagery segments in
    /// the right direction and rarely evades during rest.
    #[test]
    fn replay_detects_imagery_and_rarely_fires_at_rest() {
        let dir = std::env::temp_dir().join(format!("stack-replay-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.edf"), dir.join("b.edf"));
        write_edf(
            &generate(&Settings {
                trials: 16,
                seed: 31,
                ..Settings::default()
            }),
            &a,
        )
        .unwrap();
        write_edf(
            &generate(&Settings {
                trials: 10,
                seed: 32,
                ..Settings::default()
            }),
            &b,
        )
        .unwrap();
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let (model, _) = train_with(&[a.as_path()], spec, &[1.0], &mut |_| {}).unwrap();
        let r = replay(&model, &b, DebounceSettings::default()).unwrap();
        assert_eq!(r.task_segments, 10);
        assert!(r.detected >= 7, "{r:?}");
        assert!(r.false_evasions_per_min <= 2.0, "{r:?}");
        assert!(
            r.median_latency_s.is_some_and(|l| l > 0.4 && l < 4.2),
            "{r:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
