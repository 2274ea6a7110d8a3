//! `stack-classifier`: publishes `bmi/command` every 1 / `bmi.rate_hz` s. Source `scripted`: the
//! commands of `[[bmi.script]]`; source `eeg`: the EEG classifier on `bmi/eeg` (sliding 2 s window,
//! the model of `bmi.eeg.model`, debouncing, "no signal" when the stream is stale).
//! Stats counters: [0] commands published, [1] evasion commands, [2] "no signal" commands.

use stack_classifier::script::{Script, probabilities};
use stack_ipc::{BmiCommand, Header, bmi_flags, clock, signals};
use stack_shell::{StatsReporter, fail, join};

const BIN: &str = "stack-classifier";

fn main() {
    let j = join(BIN);
    if j.wheelchair(BIN).bmi.source == stack_config::BmiSource::Eeg {
        return online(j);
    }
    let cfg = j.wheelchair(BIN);
    let mut out = match j.node.publisher::<BmiCommand>() {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(&j);
    let script = Script::new(cfg.bmi.script.clone());
    let period_ns = (1e9 / cfg.bmi.rate_hz) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    while !signals::stop_requested() {
        let (_, now) = ticker.wait();
        let (class, value) = script.at(j.scenario_time(now));
        let cmd = BmiCommand {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            class,
            flags: bmi_flags::SCRIPTED,
            value,
            probabilities: probabilities(class),
            ..BmiCommand::default()
        };
        if let Err(e) = out.publish(cmd) {
            eprintln!("{BIN}: {e}");
        }
        stats.stats.counters[0] += 1;
        stats.stats.counters[1] += (class != 0) as u64;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.publish_final();
}

fn online(j: stack_shell::Joined) {
    use stack_classifier::debounce::DebounceSettings;
    use stack_classifier::model::Model;
    use stack_classifier::online::OnlineClassifier;
    use stack_ipc::{EEG_CHUNK, EegChunk};
    let Some(eeg) = j.wheelchair(BIN).bmi.eeg.clone() else {
        fail(BIN, "the graph config has no [bmi.eeg] table")
    };
    let model = Model::load(std::path::Path::new(&eeg.model))
        .unwrap_or_else(|e| fail(BIN, &format!("bmi.eeg.model: {e}")));
    let debounce = DebounceSettings {
        hold_s: eeg.hold_ms * 1e-3,
        threshold: eeg.threshold,
        refractory_s: eeg.refractory_ms * 1e-3,
    };
    let mut core = OnlineClassifier::new(model, debounce, eeg.stale_ms * 1e-3)
        .unwrap_or_else(|e| fail(BIN, &e));
    let chunks = j
        .node
        .subscriber::<EegChunk>()
        .unwrap_or_else(|e| fail(BIN, &e.to_string()));
    let mut out = j
        .node
        .publisher::<BmiCommand>()
        .unwrap_or_else(|e| fail(BIN, &e.to_string()));
    let mut stats = StatsReporter::new(&j);
    let period_ns = (1e9 / j.wheelchair(BIN).bmi.rate_hz) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    while !signals::stop_requested() {
        let (_, now) = ticker.wait();
        let t = j.scenario_time(now);
        loop {
            match chunks.receive() {
                Ok(Some(c)) => match c.check() {
                    Ok(()) => {
                        let n = c.samples as usize;
                        let chans: Vec<&[f64]> = (0..c.channels as usize)
                            .map(|ch| &c.data[ch * EEG_CHUNK..ch * EEG_CHUNK + n])
                            .collect();
                        core.push(t, &chans);
                    }
                    Err(e) => stats.reject(BIN, &e),
                },
                Ok(None) => break,
                Err(e) => {
                    eprintln!("{BIN}: {e}");
                    break;
                }
            }
        }
        let d = core.decide(t);
        let flags = if d.no_signal { bmi_flags::NO_SIGNAL } else { 0 };
        let cmd = BmiCommand {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            class: d.class,
            flags,
            value: d.value.clamp(0.0, 1.0),
            probabilities: d.probabilities,
            ..BmiCommand::default()
        };
        if let Err(e) = out.publish(cmd) {
            eprintln!("{BIN}: {e}");
        }
        if d.class != 0 {
            eprintln!(
                "{BIN}: evasion {} (p = {:.2}) at t = {t:.1} s",
                d.class, d.value
            );
        }
        stats.stats.counters[0] = core.decisions;
        stats.stats.counters[1] = core.evasions;
        stats.stats.counters[2] = core.no_signal;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
}
