//! A synthetic EEG generator with the structure the classifier relies on: a 1/f background per
//! channel, alpha/mu (~10 Hz) and beta (~20 Hz) rhythms strongest over the motor cortex, and
//! event-related desynchronisation (ERD) of mu and beta over the motor cortex contralateral to an
//! imagined hand movement (left fist -> right hemisphere, C4 side; right fist -> C3 side). Rest
//! and task segments alternate as in EEGMMIDB (T0 / T1 / T2 annotations), so the same windowing
//! and features apply. Deterministic for a seed.

use crate::edf::Annotation;
use crate::features::ELECTRODES;

/// A generated recording: the 13 channels (µV) and their annotations.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Channels in [`ELECTRODES`] order.
    pub channels: Vec<Vec<f64>>,
    /// Annotations T0 / T1 / T2.
    pub annotations: Vec<Annotation>,
    /// Sampling rate, Hz.
    pub fs: f64,
}

/// Generator settings.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Number of task trials (each preceded by a rest segment).
    pub trials: usize,
    /// Rest segment, s.
    pub rest_s: f64,
    /// Task segment, s.
    pub task_s: f64,
    /// Fraction of mu/beta amplitude kept under ERD (0.3 = 70 % desynchronisation).
    pub erd_keep: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            trials: 30,
            rest_s: 4.2,
            task_s: 4.1,
            erd_keep: 0.35,
            seed: 1,
        }
    }
}

/// The synthetic EEG's and the crate's tests' random numbers: the stack's one generator.
pub(crate) struct Rng(stack_prng::Lcg);

impl Rng {
    /// The generator seeded with `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Self(stack_prng::Lcg::new(seed))
    }
    /// Uniform in (0, 1).
    fn uniform(&mut self) -> f64 {
        self.0.open_unit()
    }
    /// Uniform in [-1, 1) (the tests' noise).
    #[cfg(test)]
    pub(crate) fn signed(&mut self) -> f64 {
        self.0.symmetric()
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Hemisphere of an electrode: -1 left (odd numbers), +1 right (even), 0 midline; and how
/// strongly it sits over the motor cortex (C row 1, FC/CP 0.7, others 0.3).
fn placement(e: &str) -> (i8, f64) {
    let side = match e.chars().last() {
        Some('1') | Some('3') => -1,
        Some('2') | Some('4') => 1,
        _ => 0,
    };
    let motor = if e.starts_with('C') && !e.starts_with("CP") {
        1.0
    } else if e.starts_with("FC") || e.starts_with("CP") {
        0.7
    } else {
        0.3
    };
    (side, motor)
}

/// Generates a recording.
pub fn generate(s: &Settings) -> Recording {
    let fs = 160.0;
    let mut rng = Rng::new(s.seed.wrapping_add(0x9e37_79b9_7f4a_7c15));
    // Segments: rest, task, rest, task, ... with left / right chosen at random.
    let mut annotations = Vec::new();
    let mut t = 0.0;
    for _ in 0..s.trials {
        annotations.push(Annotation {
            onset_s: t,
            duration_s: Some(s.rest_s),
            text: "T0".into(),
        });
        t += s.rest_s;
        let text = if rng.uniform() < 0.5 { "T1" } else { "T2" };
        annotations.push(Annotation {
            onset_s: t,
            duration_s: Some(s.task_s),
            text: text.into(),
        });
        t += s.task_s;
    }
    let n = (t * fs).round() as usize;
    // Which hemisphere desynchronises at each sample: +1 right (left-hand imagery), -1 left.
    let mut erd_side = vec![0i8; n];
    for a in &annotations {
        let side = match a.text.as_str() {
            "T1" => 1,
            "T2" => -1,
            _ => continue,
        };
        let (from, to) = (
            (a.onset_s * fs) as usize,
            (((a.onset_s + a.duration_s.unwrap_or(0.0)) * fs) as usize).min(n),
        );
        erd_side[from..to].iter_mut().for_each(|x| *x = side);
    }
    // Shared rhythms (a common source seen by all channels with different gains), with slowly
    // drifting phase and amplitude.
    let mut channels = Vec::with_capacity(ELECTRODES.len());
    for e in ELECTRODES {
        let (side, motor) = placement(e);
        let mut pink = [0.0f64; 7];
        // A random start phase in [0, 6.28): not meant as 2 pi; kept so that the generator (and
        // every test written against its recordings) stays bit-identical.
        #[allow(clippy::approx_constant)]
        let (mut phase_mu, mut phase_beta) = (rng.uniform() * 6.28, rng.uniform() * 6.28);
        let (f_mu, f_beta) = (10.0 + rng.gauss() * 0.5, 21.0 + rng.gauss());
        let mut amp = 1.0;
        let mut x = Vec::with_capacity(n);
        for (k, &erd) in erd_side.iter().enumerate() {
            // Paul Kellet's pink-noise filter: ~1/f background.
            let w = rng.gauss();
            pink[0] = 0.99886 * pink[0] + w * 0.0555179;
            pink[1] = 0.99332 * pink[1] + w * 0.0750759;
            pink[2] = 0.96900 * pink[2] + w * 0.1538520;
            pink[3] = 0.86650 * pink[3] + w * 0.3104856;
            pink[4] = 0.55000 * pink[4] + w * 0.5329522;
            pink[5] = -0.7616 * pink[5] - w * 0.0168980;
            let background = pink[..6].iter().sum::<f64>() + pink[6] + w * 0.5362;
            pink[6] = w * 0.115926;
            amp = (amp + 0.02 * rng.gauss()).clamp(0.6, 1.4);
            phase_mu += std::f64::consts::TAU * f_mu / fs + 0.05 * rng.gauss();
            phase_beta += std::f64::consts::TAU * f_beta / fs + 0.08 * rng.gauss();
            let keep = if erd != 0 && side == erd {
                s.erd_keep
            } else {
                1.0
            };
            let mu = 12.0 * motor * amp * keep * phase_mu.sin();
            let beta = 5.0 * motor * amp * keep * phase_beta.sin();
            let _ = k;
            x.push(8.0 * background + mu + beta);
        }
        channels.push(x);
    }
    Recording {
        channels,
        annotations,
        fs,
    }
}

/// Writes `rec` as an EDF+ file with the EEGMMIDB labels of the 13 electrodes.
pub fn write_edf(rec: &Recording, path: &std::path::Path) -> Result<(), crate::edf::EdfError> {
    let labels = [
        "Fz..", "Fcz.", "Fc1.", "Fc2.", "Cz..", "C1..", "C2..", "C3..", "C4..", "Cpz.", "Cp1.",
        "Cp2.", "Pz..",
    ];
    let signals: Vec<(&str, &[f64])> = labels
        .iter()
        .zip(&rec.channels)
        .map(|(l, c)| (*l, c.as_slice()))
        .collect();
    crate::edf::write_edf_plus(path, &signals, rec.fs as usize, &rec.annotations)
}

/// Writes `runs` synthetic recordings of `trials` trials each (seeds `seed`, `seed + 1`, ...)
/// into a fresh folder of the temp dir named after `tag`: the runs of the multi-run tests.
#[cfg(test)]
pub(crate) fn write_runs(
    tag: &str,
    runs: usize,
    trials: usize,
    seed: u64,
) -> Vec<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!("stack-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    (0..runs)
        .map(|k| {
            let p = dir.join(format!("run{k}.edf"));
            write_edf(
                &generate(&Settings {
                    trials,
                    seed: seed + k as u64,
                    ..Settings::default()
                }),
                &p,
            )
            .expect("write a synthetic run");
            p
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cv::{Task, cross_validate};
    use crate::features::{Extractor, FeatureSpec, windows};

    fn dataset(seed: u64) -> (Vec<Vec<f64>>, Vec<i8>, Vec<usize>) {
        let r = generate(&Settings {
            seed,
            ..Settings::default()
        });
        let spec = FeatureSpec::default();
        let ex = Extractor::new(spec).unwrap();
        let w = windows(&r.annotations, &spec, r.channels[0].len());
        let x: Vec<Vec<f64>> = w
            .iter()
            .map(|w| ex.features(&r.channels, w.start).unwrap())
            .collect();
        let y: Vec<i8> = w.iter().map(|w| w.label).collect();
        // Trial-grouped folds: trials in consecutive blocks of five.
        let fold: Vec<usize> = w.iter().map(|w| (w.trial / 2) % 5).collect();
        (x, y, fold)
    }

    #[test]
    fn is_deterministic_and_has_the_seeds_structure() {
        let a = generate(&Settings::default());
        let b = generate(&Settings::default());
        assert_eq!(a.channels, b.channels);
        assert_eq!(a.annotations.len(), 60);
        assert!(
            a.annotations.iter().any(|x| x.text == "T1")
                && a.annotations.iter().any(|x| x.text == "T2")
        );
        // ERD: mu power at C4 is lower during left-hand imagery (T1) than at rest.
        let w = crate::welch::Welch::new(160.0, 160, 80).unwrap();
        let c4 = ELECTRODES.iter().position(|e| *e == "C4").unwrap();
        let power = |label: &str| -> f64 {
            let segs: Vec<f64> = a
                .annotations
                .iter()
                .filter(|x| x.text == label)
                .map(|x| {
                    let s = (x.onset_s * 160.0) as usize;
                    w.psd(&a.channels[c4][s..s + 640]).unwrap()[10]
                })
                .collect();
            segs.iter().sum::<f64>() / segs.len() as f64
        };
        assert!(
            power("T1") < 0.5 * power("T0"),
            "ERD at C4 during left-hand imagery"
        );
        assert!(
            power("T2") > 0.7 * power("T0"),
            "no ERD at C4 during right-hand imagery"
        );
    }

    /// With clearly separable classes the whole pipeline (windows, Welch features, standardisation,
    /// RBF SVM, trial-grouped CV) reaches >= 0.9 accuracy.
    #[test]
    fn separable_synthetic_classes_are_classified() {
        let (x, y, fold) = dataset(7);
        let r = cross_validate(Task::ThreeClass, &x, &y, &fold, 1.0).unwrap();
        assert!(
            r.accuracy >= 0.9,
            "3-class accuracy {} (chance {})",
            r.accuracy,
            r.chance
        );
        assert!(r.balanced_accuracy >= 0.85, "{r:?}");
        let lr = cross_validate(Task::LeftRight, &x, &y, &fold, 1.0).unwrap();
        assert!(lr.accuracy >= 0.9, "left/right {}", lr.accuracy);
    }

    /// Calibrated probabilities: they sum to one, their argmax agrees with the vote almost always,
    /// and on held-out data they are sharper than chance (Brier score well below uniform).
    #[test]
    fn probabilities_are_calibrated_on_held_out_data() {
        use crate::features::Standardizer;
        use crate::svm::{Svc, gamma_scale};
        let (x, y, fold) = dataset(11);
        let tr: Vec<usize> = (0..x.len()).filter(|&i| fold[i] != 0).collect();
        let te: Vec<usize> = (0..x.len()).filter(|&i| fold[i] == 0).collect();
        let raw: Vec<Vec<f64>> = tr.iter().map(|&i| x[i].clone()).collect();
        let sc = Standardizer::fit(&raw);
        let xt: Vec<Vec<f64>> = raw.iter().map(|r| sc.apply(r)).collect();
        let yt: Vec<i8> = tr.iter().map(|&i| y[i]).collect();
        let svc = Svc::train_with_probability(&xt, &yt, 1.0, gamma_scale(&xt)).unwrap();
        let (mut brier, mut agree) = (0.0, 0);
        for &i in &te {
            let xi = sc.apply(&x[i]);
            let p = svc.probabilities(&xi).unwrap();
            assert!(
                (p.iter().sum::<f64>() - 1.0).abs() < 1e-6
                    && p.iter().all(|v| (0.0..=1.0).contains(v))
            );
            let arg = svc.classes[p
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0];
            agree += (arg == svc.predict(&xi)) as usize;
            brier += svc
                .classes
                .iter()
                .zip(&p)
                .map(|(c, pc)| (pc - (*c == y[i]) as i32 as f64).powi(2))
                .sum::<f64>();
        }
        let n = te.len() as f64;
        assert!(agree as f64 >= 0.95 * n, "{agree} of {n}");
        assert!(
            brier / n < 0.5 * (2.0 / 3.0),
            "Brier {} vs uniform 0.667",
            brier / n
        );
    }
}
