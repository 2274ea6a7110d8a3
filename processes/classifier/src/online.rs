//! The classifier's online core: a sliding 2 s window over the incoming EEG, a decision every
//! 100 ms (seed 000 §6), debouncing, and "no signal" when the stream is stale or still filling.

use crate::bandpass::Fir;
use crate::debounce::{DebounceSettings, Debouncer};
use crate::features::{Extractor, FeatureError, Recording};
use crate::model::{Model, Session};
use stack_ipc::{BmiCommand, Header, bmi_flags};
use std::collections::VecDeque;

/// One decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Class to publish: 0, or 1 / -1 when an evasion is confirmed.
    pub class: i8,
    /// The confirmed class's probability (sets the evasion radius); 0 otherwise.
    pub value: f64,
    /// Class probabilities for (0, 1, -1).
    pub probabilities: [f64; 3],
    /// The EEG stream is stale (or the window not yet full): never an evasion.
    pub no_signal: bool,
    /// The SVM's vote on this window before debouncing (0 without a window).
    pub raw_class: i8,
    /// Index (in the stream) one past the window's last sample; None before any EEG.
    pub window_end: Option<u64>,
}

impl Decision {
    /// The `bmi/command` sample of this decision, stamped `stamp_ns`.
    pub fn command(&self, stamp_ns: u64) -> BmiCommand {
        BmiCommand {
            header: Header { seq: 0, stamp_ns },
            class: self.class,
            flags: if self.no_signal {
                bmi_flags::NO_SIGNAL
            } else {
                0
            },
            value: self.value.clamp(0.0, 1.0),
            probabilities: self.probabilities,
            ..BmiCommand::default()
        }
    }
}

/// Sliding window, model and debouncer.
pub struct OnlineClassifier {
    model: Model,
    extractor: Extractor,
    buffers: Vec<VecDeque<f64>>,
    /// The window of each electrode copied out of `buffers` for a decision (contiguous, as the
    /// features take it), kept between decisions so that the copy allocates nothing.
    window_copy: Vec<Vec<f64>>,
    window: usize,
    debouncer: Debouncer,
    stale_s: f64,
    last_chunk_t: Option<f64>,
    needed: Vec<bool>,
    /// The feature family's band-pass per electrode, fed every sample as it arrives (the
    /// window then holds filtered samples, as the evaluation's whole-recording filter gives).
    filters: Option<Vec<Fir>>,
    session: Session,
    /// The stream's feature state (the `riemann` family's running mean).
    recording: Recording,
    end_sample: Option<u64>,
    /// Decisions made.
    pub decisions: u64,
    /// Decisions flagged "no signal".
    pub no_signal: u64,
    /// Evasions confirmed.
    pub evasions: u64,
}

impl OnlineClassifier {
    /// The online classifier of `model`.
    pub fn new(
        model: Model,
        debounce: DebounceSettings,
        stale_s: f64,
    ) -> Result<Self, FeatureError> {
        let extractor = Extractor::new(model.spec)?;
        let n = model.electrodes.len();
        let window = model.spec.window;
        let needed = model.needed_channels();
        let session = model.session();
        let filters = model.spec.prefilter()?.map(|h| vec![Fir::new(h); n]);
        Ok(Self {
            filters,
            session,
            recording: extractor.recording(),
            end_sample: None,
            model,
            extractor,
            buffers: vec![VecDeque::with_capacity(window + 64); n],
            window_copy: vec![Vec::with_capacity(window); n],
            window,
            debouncer: Debouncer::new(debounce),
            stale_s,
            last_chunk_t: None,
            needed,
            decisions: 0,
            no_signal: 0,
            evasions: 0,
        })
    }

    /// Appends samples (`channels[c]` for each electrode) received at time `t`, following the
    /// previous ones.
    pub fn push(&mut self, t: f64, channels: &[&[f64]]) {
        let first = self.end_sample.unwrap_or(0);
        self.push_at(t, first, channels);
    }

    /// Appends samples whose first has index `first_sample` in the stream (`channels[c]` for
    /// each electrode), received at time `t`. Samples that do not follow the previous ones (a
    /// gap: a dropout, a lost chunk) start the window anew: no window spans a gap.
    pub fn push_at(&mut self, t: f64, first_sample: u64, channels: &[&[f64]]) {
        let n = channels.first().map_or(0, |c| c.len()) as u64;
        if self.end_sample.is_some_and(|e| e != first_sample) {
            self.buffers.iter_mut().for_each(VecDeque::clear);
        }
        self.end_sample = Some(first_sample + n);
        for (c, (b, x)) in self.buffers.iter_mut().zip(channels).enumerate() {
            match self.filters.as_mut().and_then(|f| f.get_mut(c)) {
                Some(f) => b.extend(x.iter().map(|&v| f.step(v))),
                None => b.extend(x.iter().copied()),
            }
            while b.len() > self.window {
                b.pop_front();
            }
        }
        self.last_chunk_t = Some(t);
    }

    /// The decision at time `t`.
    pub fn decide(&mut self, t: f64) -> Decision {
        self.decisions += 1;
        let stale = self.last_chunk_t.is_none_or(|l| t - l > self.stale_s);
        let full = self.buffers.iter().all(|b| b.len() == self.window);
        let none = Decision {
            class: 0,
            value: 0.0,
            probabilities: [1.0, 0.0, 0.0],
            no_signal: true,
            raw_class: 0,
            window_end: self.end_sample,
        };
        if stale || !full {
            self.no_signal += 1;
            // A gap must not let an old candidate complete its hold time later.
            self.debouncer.step(t, 0, 0.0);
            return none;
        }
        for (w, b) in self.window_copy.iter_mut().zip(&self.buffers) {
            w.clear();
            w.extend(b.iter().copied());
        }
        let start = self
            .end_sample
            .unwrap_or(0)
            .saturating_sub(self.window as u64);
        let Some((class, probs)) = self
            .extractor
            .features_in(
                &mut self.recording,
                &self.window_copy,
                0,
                start,
                &self.needed,
            )
            .and_then(|x| self.model.classify_in(&mut self.session, &x, start))
        else {
            self.no_signal += 1;
            return none;
        };
        let p_of = |c: i8| {
            self.model
                .svc
                .classes
                .iter()
                .position(|&k| k == c)
                .map(|i| probs[i])
                .unwrap_or(0.0)
        };
        let probabilities = [p_of(0), p_of(1), p_of(-1)];
        let out = self.debouncer.step(t, class, p_of(class));
        self.evasions += (out != 0) as u64;
        Decision {
            class: out,
            value: if out != 0 { p_of(out) } else { 0.0 },
            probabilities,
            no_signal: false,
            raw_class: class,
            window_end: self.end_sample,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureSpec;
    use crate::model::train_with;
    use crate::synthetic::{Settings, generate, write_edf};

    #[test]
    fn streams_decide_and_go_silent_when_stale() {
        let dir = std::env::temp_dir().join(format!("stack-online-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("t.edf");
        write_edf(
            &generate(&Settings {
                trials: 12,
                seed: 41,
                ..Settings::default()
            }),
            &f,
        )
        .unwrap();
        let (model, _) = train_with(
            &[f.as_path()],
            FeatureSpec {
                step: 64,
                ..FeatureSpec::default()
            },
            &[1.0],
            &mut |_| {},
        )
        .unwrap();
        let rec = generate(&Settings {
            trials: 8,
            seed: 42,
            ..Settings::default()
        });
        let mut o = OnlineClassifier::new(model, DebounceSettings::default(), 0.3).unwrap();
        // Before any EEG: no signal.
        assert!(o.decide(0.0).no_signal);
        let mut evasions = Vec::new();
        let n = rec.channels[0].len();
        let mut k = 0;
        while k + 16 <= n {
            let t = (k + 16) as f64 / 160.0;
            let chunk: Vec<&[f64]> = rec.channels.iter().map(|c| &c[k..k + 16]).collect();
            o.push(t, &chunk);
            let d = o.decide(t);
            assert_eq!(d.no_signal, t < 2.0 - 1e-9, "t = {t}");
            assert!((d.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-6);
            if d.class != 0 {
                assert!(d.value >= 0.6);
                evasions.push((t, d.class));
            }
            k += 16;
        }
        // Imagery segments produce evasions (synthetic ERD is strong).
        assert!(evasions.len() >= 4, "{evasions:?}");
        // A gap in the sample indices: no decision until a whole window follows the gap.
        let mut g =
            OnlineClassifier::new(o.model.clone(), DebounceSettings::default(), 0.3).unwrap();
        let part =
            |k: usize| -> Vec<&[f64]> { rec.channels.iter().map(|c| &c[k..k + 16]).collect() };
        for i in 0..20u64 {
            g.push_at(0.1 * i as f64, 16 * i, &part(16 * i as usize));
        }
        assert!(!g.decide(1.95).no_signal);
        g.push_at(2.0, 16 * 21, &part(0));
        assert!(g.decide(2.0).no_signal, "a window across the gap");
        for i in 22..41u64 {
            g.push_at(0.1 * i as f64, 16 * i, &part(16 * (i - 21) as usize));
        }
        assert!(!g.decide(4.0).no_signal);
        // The stream stops: after the stale time every decision is "no signal", never an evasion.
        let t_end = n as f64 / 160.0;
        for i in 1..20 {
            let d = o.decide(t_end + 0.1 * i as f64);
            assert_eq!(d.class, 0);
            assert_eq!(d.no_signal, 0.1 * i as f64 > 0.3 + 1e-9, "{i}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The tangent family online: each sample band-passed as it arrives, the window's tangent
    /// vector and the SVM's decision equal the offline evaluation's (the whole recording
    /// filtered, then windowed) for every window the two share; the model file keeps the family;
    /// a version 1 file claiming the tangent family is refused. Negative control: the same
    /// window without the band-pass gives other features.
    #[test]
    fn tangent_online_equals_the_evaluation() {
        online_equals_the_evaluation(crate::features::Family::Tangent);
    }

    /// As the tangent family's, for the riemann family: the stream's running mean, updated at
    /// every decision, is the one the evaluation's windows are re-centred at (its mean follows
    /// the same 100 ms grid); negative control besides the unfiltered window's: the same
    /// filtered window not re-centred gives other features.
    #[test]
    fn riemann_online_equals_the_evaluation() {
        online_equals_the_evaluation(crate::features::Family::Riemann);
    }

    fn online_equals_the_evaluation(family: crate::features::Family) {
        use crate::model::load;
        let dir = std::env::temp_dir().join(format!(
            "stack-online-{}-{}",
            family.name(),
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let (f_train, f_test) = (dir.join("train.edf"), dir.join("test.edf"));
        for (f, seed) in [(&f_train, 51), (&f_test, 52)] {
            write_edf(
                &generate(&Settings {
                    trials: 10,
                    seed,
                    ..Settings::default()
                }),
                f,
            )
            .unwrap();
        }
        let spec = FeatureSpec {
            step: 16,
            family,
            ..FeatureSpec::default()
        };
        let model = train_and_reload(&f_train, &dir, spec);
        let d = load(&[f_test.as_path()], &spec).unwrap();
        // The stream: the recording's samples as the EDF+ file holds them.
        let edf = crate::edf::EdfFile::read(&f_test).unwrap();
        let rec_channels = crate::features::channels(&edf).unwrap();
        assert_stream_equals_evaluation(&model, &d, &rec_channels);
        assert_negative_controls(&model, &d, &rec_channels);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Trains on `f_train` with `spec`'s family (selection asked for), saves the model in `dir`
    /// and loads it back; checks the file keeps the family and that a version 1 file claiming
    /// it is refused.
    fn train_and_reload(
        f_train: &std::path::Path,
        dir: &std::path::Path,
        spec: FeatureSpec,
    ) -> Model {
        use crate::model::{TrainOptions, train_opts};
        let o = TrainOptions {
            spec: FeatureSpec { step: 64, ..spec },
            c_grid: vec![1.0],
            nested: false,
            ..TrainOptions::default()
        };
        // Selection asked for: the tangent features keep every electrode.
        let (model, report) = train_opts(&[f_train], &o, &mut |_| {}).unwrap();
        assert_eq!(report.selected_electrodes.len(), 13);
        assert_eq!(model.selected.len(), 91);
        let file = dir.join("m.json");
        model.save(&file).unwrap();
        let model = Model::load(&file).unwrap();
        assert_eq!(model.spec.family, spec.family);
        let text = std::fs::read_to_string(&file).unwrap();
        let v1 = text.replacen("\"version\":2", "\"version\":1", 1);
        assert!(
            Model::parse(&v1, "m.json")
                .unwrap_err()
                .to_string()
                .contains("spec.family")
        );
        model
    }

    /// Streams `rec_channels` through an online classifier of `model` in 16-sample chunks; every
    /// window it shares with the evaluation's `d` gets the same vote and probabilities, more
    /// than half of `d`'s windows are shared and the votes differ between windows.
    fn assert_stream_equals_evaluation(
        model: &Model,
        d: &crate::model::Dataset,
        rec_channels: &[Vec<f64>],
    ) {
        let mut o = OnlineClassifier::new(model.clone(), DebounceSettings::default(), 1.0).unwrap();
        let n = rec_channels[0].len();
        let (mut k, mut shared) = (0, 0);
        let mut votes = std::collections::BTreeSet::new();
        while k + 16 <= n {
            let t = (k + 16) as f64 / 160.0;
            let chunk: Vec<&[f64]> = rec_channels.iter().map(|c| &c[k..k + 16]).collect();
            o.push(t, &chunk);
            let dec = o.decide(t);
            k += 16;
            let Some(start) = (k as u64).checked_sub(320) else {
                continue;
            };
            let Some(i) = d.start.iter().position(|&s| s as u64 == start) else {
                continue;
            };
            let (class, p) = model.classify(&d.x[i]).unwrap();
            assert!(!dec.no_signal);
            assert_eq!(dec.raw_class, class, "window at {start}");
            for (c, q) in model.svc.classes.iter().zip(&p) {
                let j = [0i8, 1, -1].iter().position(|x| x == c).unwrap();
                assert!(
                    (dec.probabilities[j] - q).abs() < 1e-12,
                    "window at {start}: {:?} {p:?}",
                    dec.probabilities
                );
            }
            votes.insert(class);
            shared += 1;
        }
        assert!(shared > d.x.len() / 2, "{shared} of {}", d.x.len());
        // The model tells the windows apart (equal decisions of a one-class model would say
        // nothing about the features).
        assert!(votes.len() >= 2, "{votes:?}");
    }

    /// Negative controls on the middle window of `d`: unfiltered it gives other features; for
    /// the riemann family, filtered but not re-centred it does too.
    fn assert_negative_controls(
        model: &Model,
        d: &crate::model::Dataset,
        rec_channels: &[Vec<f64>],
    ) {
        use crate::features::Family;
        // Negative control: the unfiltered window.
        let i = d.x.len() / 2;
        let raw = crate::tangent::features(rec_channels, d.start[i], 320).unwrap();
        let diff = raw
            .iter()
            .zip(&d.x[i])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff > 0.1, "{diff}");
        if model.spec.family == Family::Riemann {
            let filtered = model.spec.prefiltered(rec_channels).unwrap();
            let plain = crate::tangent::features(&filtered, d.start[i], 320).unwrap();
            let diff = plain
                .iter()
                .zip(&d.x[i])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(diff > 0.1, "not re-centred: {diff}");
        }
    }
}
