//! Feature standardisation that follows the recording: each run's features are z-scored by
//! running statistics of that run (an exponentially weighted mean and variance over every window
//! in time order, no labels), so a shift of the EEG's log-power between sessions (electrode
//! impedance, arousal) does not move every window across the SVM's boundary. The statistics start
//! from the training data's pooled ones and are updated online with each window, so the offline
//! evaluation and the online classifier compute the same thing.

use serde::{Deserialize, Serialize};

/// How the features are standardised before the model's fixed scaler.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Adaptation {
    /// One fixed standardisation from the training windows (the seed's procedure).
    #[default]
    Global,
    /// Per run: running mean and variance with time constant `tau_s`, started from the training
    /// windows' pooled statistics.
    PerRun {
        /// Time constant of the running statistics, s.
        tau_s: f64,
    },
}

/// Running statistics of one feature vector stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningStats {
    /// Running mean per feature.
    pub mean: Vec<f64>,
    /// Running variance per feature.
    pub var: Vec<f64>,
}

impl RunningStats {
    /// Pooled (population) statistics of `rows`, a variance floor of 1e-12.
    pub fn pooled(rows: &[&[f64]]) -> Self {
        let n = rows.len().max(1) as f64;
        let d = rows.first().map(|r| r.len()).unwrap_or(0);
        let mean: Vec<f64> = (0..d)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let var = (0..d)
            .map(|j| (rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n).max(1e-12))
            .collect();
        Self { mean, var }
    }

    /// Includes `row`, weighted `alpha` in (0, 1], then returns it z-scored by the updated
    /// statistics (written over `row`).
    pub fn update_and_apply(&mut self, row: &mut [f64], alpha: f64) {
        let a = alpha.clamp(0.0, 1.0);
        for ((x, m), v) in row.iter_mut().zip(&mut self.mean).zip(&mut self.var) {
            let d = *x - *m;
            *m += a * d;
            *v = ((1.0 - a) * (*v + a * d * d)).max(1e-12);
            *x = (*x - *m) / v.sqrt();
        }
    }
}

/// The weight of a window `dt_s` after the previous one for time constant `tau_s`.
pub fn alpha(dt_s: f64, tau_s: f64) -> f64 {
    if !(dt_s.is_finite() && tau_s.is_finite() && tau_s > 0.0) {
        return 0.0;
    }
    (dt_s.max(0.0) / tau_s).min(1.0)
}

/// Standardises the rows of every run causally: for each run in window order, running
/// statistics started from `init` and updated with each window (`start[i]` its first sample,
/// `fs` the rate), as the online classifier does it.
pub fn normalise_runs(
    x: &[Vec<f64>],
    run: &[usize],
    start: &[usize],
    fs: f64,
    init: &RunningStats,
    tau_s: f64,
) -> Vec<Vec<f64>> {
    let mut out = x.to_vec();
    let mut state: std::collections::BTreeMap<usize, (RunningStats, usize)> = Default::default();
    for i in 0..x.len() {
        let (s, last) = state
            .entry(run[i])
            .or_insert_with(|| (init.clone(), start[i]));
        let a = alpha((start[i] as f64 - *last as f64) / fs, tau_s);
        s.update_and_apply(&mut out[i], a);
        *last = start[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run shifted by a constant offset is standardised to the same values as the unshifted
    /// run once the running mean has caught up; the global scaler would keep the offset.
    #[test]
    fn a_shifted_run_converges_to_the_same_features() {
        let base: Vec<Vec<f64>> = (0..2000)
            .map(|k| vec![(k as f64 * 0.37).sin(), (k as f64 * 0.11).cos() * 2.0])
            .collect();
        let shifted: Vec<Vec<f64>> = base.iter().map(|r| vec![r[0] + 5.0, r[1] - 3.0]).collect();
        let rows: Vec<&[f64]> = base.iter().map(|r| r.as_slice()).collect();
        let init = RunningStats::pooled(&rows);
        let mut x = base.clone();
        x.extend(shifted.iter().cloned());
        let run: Vec<usize> = (0..4000).map(|i| i / 2000).collect();
        let start: Vec<usize> = (0..4000).map(|i| (i % 2000) * 16).collect();
        let z = normalise_runs(&x, &run, &start, 160.0, &init, 10.0);
        // After 30 s (300 windows at 0.1 s, three time constants) the two runs agree closely.
        for k in 1000..2000 {
            for j in 0..2 {
                assert!((z[k][j] - z[2000 + k][j]).abs() < 0.05, "{k} {j}");
            }
        }
        // Negative control: without adaptation (alpha 0) the offset stays.
        let frozen = normalise_runs(&x, &run, &start, 160.0, &init, f64::INFINITY);
        assert!((frozen[2500][0] - frozen[500][0]).abs() > 3.0);
    }

    #[test]
    fn alpha_is_bounded() {
        assert_eq!(alpha(0.1, 10.0), 0.01);
        assert_eq!(alpha(100.0, 10.0), 1.0);
        assert_eq!(alpha(-1.0, 10.0), 0.0);
        assert_eq!(alpha(0.1, 0.0), 0.0);
        assert_eq!(alpha(f64::NAN, 1.0), 0.0);
    }
}
