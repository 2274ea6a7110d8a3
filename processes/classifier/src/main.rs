//! `stack-classifier`: publishes `bmi/command` every 1 / `bmi.rate_hz` s. Source `scripted`: the
//! commands of `[[bmi.script]]`; source `eeg`: the EEG classifier on `bmi/eeg` (sliding 2 s
//! window, the model of `bmi.eeg.model`, debouncing, "no signal" when the stream is stale).

use stack_classifier::debounce::DebounceSettings;
use stack_classifier::model::Model;
use stack_classifier::online::OnlineClassifier;
use stack_classifier::script::Script;
use stack_config::{AnyConfig, BmiSource, WheelchairConfig};
use stack_ipc::{BmiCommand, ClassifierCounters, EEG_CHUNK, EegChunk};
use stack_shell::{Joined, Loop, for_each_valid, join};

const BIN: &str = "stack-classifier";

fn main() {
    let j = join(BIN);
    let cfg = match &j.scenario {
        AnyConfig::Wheelchair(c) => c.as_ref().clone(),
        AnyConfig::FlexibleArm(_) => j.not_in("flexible-arm"),
    };
    match cfg.bmi.source {
        BmiSource::Scripted => scripted(&j, &cfg),
        BmiSource::Eeg => online(&j, &cfg),
    }
}

fn scripted(j: &Joined, cfg: &WheelchairConfig) {
    let mut out = j.publisher::<BmiCommand>();
    let script = Script::new(cfg.bmi.script.clone());
    let mut c = ClassifierCounters::default();
    Loop::new(j, cfg.bmi.rate_hz).run(|tick, _| {
        let cmd = script.command(j.scenario_time(tick.now_ns), tick.now_ns);
        if let Err(e) = out.publish(cmd) {
            eprintln!("{BIN}: {e}");
        }
        c.commands += 1;
        c.evasions += (cmd.class != 0) as u64;
        c
    });
}

fn online(j: &Joined, cfg: &WheelchairConfig) {
    let Some(eeg) = cfg.bmi.eeg.clone() else {
        j.fail("the graph config has no [bmi.eeg] table")
    };
    let model = Model::load(std::path::Path::new(&eeg.model))
        .unwrap_or_else(|e| j.fail(&format!("bmi.eeg.model: {e}")));
    let debounce = DebounceSettings {
        hold_s: eeg.hold_ms * 1e-3,
        threshold: eeg.threshold,
        refractory_s: eeg.refractory_ms * 1e-3,
    };
    let mut core =
        OnlineClassifier::new(model, debounce, eeg.stale_ms * 1e-3).unwrap_or_else(|e| j.fail(&e));
    let chunks = j.subscriber::<EegChunk>();
    let mut out = j.publisher::<BmiCommand>();
    let max_age = (eeg.stale_ms * 1e6) as u64;
    Loop::new(j, cfg.bmi.rate_hz).run(|tick, stats| {
        let t = j.scenario_time(tick.now_ns);
        let now = tick.now_ns;
        for_each_valid(
            &chunks,
            stats,
            |c| {
                c.check()?;
                c.header.check_stamp("EegChunk", now, max_age).map(|_| *c)
            },
            |c| {
                let n = c.samples as usize;
                let chans: Vec<&[f64]> = (0..c.channels as usize)
                    .map(|ch| &c.data[ch * EEG_CHUNK..ch * EEG_CHUNK + n])
                    .collect();
                core.push(t, &chans);
            },
        );
        let d = core.decide(t);
        if let Err(e) = out.publish(d.command(tick.now_ns)) {
            eprintln!("{BIN}: {e}");
        }
        if d.class != 0 {
            eprintln!(
                "{BIN}: evasion {} (p = {:.2}) at t = {t:.1} s",
                d.class, d.value
            );
        }
        ClassifierCounters {
            commands: core.decisions,
            evasions: core.evasions,
            no_signal: core.no_signal,
        }
    });
}
