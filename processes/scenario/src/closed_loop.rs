//! The real EEG in the closed loop (`stack bmi closed-loop`): N trials of the wheelchair scenario
//! on the scenario runner, each with the cued replay of a recording (rest while the path is
//! clear, an imagery segment of the intended side from the moment the obstacle appears), the
//! online classifier, the MPC, the DAC behind the guard and the plant; both evasion sides
//! alternate and every trial takes another imagery segment and rest background.

use crate::{BmiFeed, EvasionStart, FeedError, run_with};
use serde::Serialize;
use stack_config::{EegReplay, EegSection, Side, WheelchairConfig};
use stack_mpc::MpcError;
use std::path::Path;

/// Why a closed-loop trial cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    /// The world has no obstacle, so there is no cue.
    #[error("world.obstacles: the closed loop needs an obstacle (its cue)")]
    NoObstacle,
    /// The trial's BMI feed (model, recording) cannot be built.
    #[error(transparent)]
    Feed(#[from] FeedError),
    /// The runner failed.
    #[error(transparent)]
    Run(#[from] MpcError),
}

/// One trial.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Trial number (selects the imagery segment and the rest background).
    pub trial: u32,
    /// The side the user means to evade to: +1 left, -1 right.
    pub intended: i8,
    /// Collisions.
    pub collisions: u32,
    /// Guard interventions.
    pub guard_stops: u64,
    /// Evasions started before the cue (during rest).
    pub false_evasions: usize,
    /// The first evasion started at or after the cue.
    pub first_evasion: Option<EvasionStart>,
    /// From the cue to that evasion, s.
    pub latency_s: Option<f64>,
    /// Smallest clearance, m.
    pub min_clearance_m: Option<f64>,
}

/// Median and 90th percentile.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
}

/// The campaign.
#[derive(Debug, Clone, Serialize)]
pub struct ClosedLoop {
    /// Trials run.
    pub trials: usize,
    /// Collisions over all trials.
    pub collisions: u32,
    /// Trials whose first evasion after the cue went to the intended side.
    pub evasions_intended: usize,
    /// Trials whose first evasion after the cue went to the other side.
    pub evasions_wrong_side: usize,
    /// Guard interventions over all trials.
    pub guard_stops: u64,
    /// Evasions started before the cue, over all trials.
    pub false_evasions: usize,
    /// Trials without an evasion after the cue.
    pub missed: usize,
    /// Cue to evasion start over the trials with one, s.
    pub latency_s: Option<Spread>,
    /// Every trial.
    pub per_trial: Vec<Trial>,
}

/// The config of trial `k`: `base` with the EEG source cued from `edf`, the classifier of
/// `model`, the obstacles' intended side alternating left / right.
pub fn trial_config(base: &WheelchairConfig, model: &Path, edf: &Path, k: u32) -> WheelchairConfig {
    let mut cfg = base.clone();
    let side = if k.is_multiple_of(2) {
        Side::Left
    } else {
        Side::Right
    };
    for o in &mut cfg.world.obstacles {
        o.intent = side;
    }
    let prev = base.bmi.eeg.clone();
    cfg.bmi.source = stack_config::BmiSource::Eeg;
    cfg.bmi.eeg = Some(EegSection {
        model: model.display().to_string(),
        recording: Some(edf.display().to_string()),
        stale_ms: prev.as_ref().map_or(300.0, |e| e.stale_ms),
        hold_ms: prev.as_ref().map_or(500.0, |e| e.hold_ms),
        threshold: prev.as_ref().map_or(0.6, |e| e.threshold),
        refractory_ms: prev.as_ref().map_or(3000.0, |e| e.refractory_ms),
        source_stops_after_s: None,
        replay: EegReplay::Cued,
        trial: k,
    });
    cfg
}

/// One trial on the runner.
pub fn trial(cfg: &WheelchairConfig, k: u32, duration_s: f64) -> Result<Trial, ClosedLoopError> {
    let cue = cfg
        .world
        .obstacles
        .iter()
        .map(|o| o.appear_at_s)
        .fold(f64::INFINITY, f64::min);
    if !cue.is_finite() {
        return Err(ClosedLoopError::NoObstacle);
    }
    let intended = cfg.world.obstacles[0].intent.class();
    let feed = BmiFeed::from_config(cfg)?;
    let r = run_with(cfg, feed, duration_s, false)?;
    let first = r
        .evasion_starts
        .iter()
        .find(|e| e.t_s >= cue - 1e-9)
        .copied();
    Ok(Trial {
        trial: k,
        intended,
        collisions: r.collisions,
        guard_stops: r.guard_stops,
        false_evasions: r
            .evasion_starts
            .iter()
            .filter(|e| e.t_s < cue - 1e-9)
            .count(),
        first_evasion: first,
        latency_s: first.map(|e| e.t_s - cue),
        min_clearance_m: r.min_clearance_m,
    })
}

/// `trials` trials of `base` (in parallel on `workers` threads), `progress` told of each.
pub fn campaign(
    base: &WheelchairConfig,
    model: &Path,
    edf: &Path,
    trials: u32,
    duration_s: f64,
    workers: usize,
    progress: &(dyn Fn(&Trial) + Sync),
) -> Result<ClosedLoop, ClosedLoopError> {
    let next = std::sync::atomic::AtomicU32::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    if k >= trials {
                        return;
                    }
                    let r = trial(&trial_config(base, model, edf, k), k, duration_s);
                    if let Ok(t) = &r {
                        progress(t);
                    }
                    results.lock().unwrap_or_else(|e| e.into_inner()).push(r);
                }
            });
        }
    });
    let mut per_trial = results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    per_trial.sort_by_key(|t| t.trial);
    Ok(summarise(per_trial))
}

fn summarise(per_trial: Vec<Trial>) -> ClosedLoop {
    let mut lat: Vec<f64> = per_trial.iter().filter_map(|t| t.latency_s).collect();
    lat.sort_by(f64::total_cmp);
    let rank = |q: f64| lat[((q * lat.len() as f64).ceil() as usize).clamp(1, lat.len()) - 1];
    ClosedLoop {
        trials: per_trial.len(),
        collisions: per_trial.iter().map(|t| t.collisions).sum(),
        evasions_intended: per_trial
            .iter()
            .filter(|t| t.first_evasion.is_some_and(|e| e.side == t.intended))
            .count(),
        evasions_wrong_side: per_trial
            .iter()
            .filter(|t| t.first_evasion.is_some_and(|e| e.side != t.intended))
            .count(),
        guard_stops: per_trial.iter().map(|t| t.guard_stops).sum(),
        false_evasions: per_trial.iter().map(|t| t.false_evasions).sum(),
        missed: per_trial
            .iter()
            .filter(|t| t.first_evasion.is_none())
            .count(),
        latency_s: (!lat.is_empty()).then(|| Spread {
            median: rank(0.5),
            p90: rank(0.9),
        }),
        per_trial,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_classifier::features::FeatureSpec;
    use stack_classifier::model::train_with;
    use stack_classifier::synthetic::{Settings, generate, write_edf};

    /// On synthetic EEG with clear ERD the closed loop evades to the intended side after the
    /// cue, both sides, with no collision; every trial is counted once.
    #[test]
    fn synthetic_imagery_evades_to_the_intended_side() {
        let dir = std::env::temp_dir().join(format!("stack-closed-loop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (train, test) = (dir.join("train.edf"), dir.join("test.edf"));
        for (p, seed, n) in [(&train, 61, 16), (&test, 62, 10)] {
            let rec = generate(&Settings {
                trials: n,
                seed,
                ..Settings::default()
            });
            write_edf(&rec, p).unwrap();
        }
        let spec = FeatureSpec {
            step: 64,
            ..FeatureSpec::default()
        };
        let (model, _) = train_with(&[train.as_path()], spec, &[1.0], &mut |_| {}).unwrap();
        let model_path = dir.join("model.json");
        model.save(&model_path).unwrap();
        let base = stack_config::default_wheelchair();
        let r = campaign(&base, &model_path, &test, 4, 14.0, 2, &|_| {}).unwrap();
        assert_eq!(r.trials, 4);
        assert_eq!(r.collisions, 0, "{r:#?}");
        assert!(r.evasions_intended >= 3, "{r:#?}");
        assert_eq!(
            r.evasions_intended + r.evasions_wrong_side + r.missed,
            r.trials,
            "each trial counted once"
        );
        assert!(
            r.latency_s
                .is_some_and(|l| l.median > 0.3 && l.median < 4.0),
            "{r:#?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
