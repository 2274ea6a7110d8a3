//! `stack-classifier`: publishes `bmi/command` every 1 / `bmi.rate_hz` s. Source `scripted`: the
//! commands of `[[bmi.script]]`; source `eeg`: the EEG classifier on `bmi/eeg` (sliding 2 s
//! window, the model of `bmi.eeg.model`, debouncing, "no signal" when the stream is stale); source
//! `lsl`: the same, the EEG source reading an LSL stream. With `[bmi.decisions_outlet]` every
//! decision also goes out as an LSL marker (`stack_classifier::lsl::marker`).

use stack_classifier::debounce::DebounceSettings;
use stack_classifier::lsl::marker::DecisionOutlet;
use stack_classifier::model::Model;
use stack_classifier::node::{ClassifierCore, ClassifierInputs, ClassifierNode};
use stack_classifier::online::Decision;
use stack_classifier::online::OnlineClassifier;
use stack_classifier::script::Script;
use stack_config::{AnyConfig, BmiSource, WheelchairConfig};
use stack_ipc::node::{Node, Tick};
use stack_ipc::{BmiCommand, ClassifierCounters, EegChunk};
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
        BmiSource::Eeg | BmiSource::Lsl => online(&j, &cfg),
    }
}

fn scripted(j: &Joined, cfg: &WheelchairConfig) {
    let mut out = j.publisher::<BmiCommand>();
    let script = Script::new(cfg.bmi.script.clone());
    let mut node = ClassifierNode::new(ClassifierCore::Scripted(script), j.epoch_ns);
    let mut c = ClassifierCounters::default();
    let mut lp = Loop::new(j, cfg.bmi.rate_hz);
    let period_s = lp.period_ns() as f64 * 1e-9;
    lp.run(|tick, _| {
        let tick = Tick {
            now_ns: tick.now_ns,
            deadline_ns: tick.deadline_ns,
            period_s,
        };
        let cmd = node.step(ClassifierInputs::default(), tick).command;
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
    let core = OnlineClassifier::new(model, debounce, eeg.stale_ms * 1e-3)
        .unwrap_or_else(|e| j.fail(&e.to_string()));
    let mut node = ClassifierNode::new(ClassifierCore::Online(Box::new(core)), j.epoch_ns);
    let chunks = j.subscriber::<EegChunk>();
    let mut out = j.publisher::<BmiCommand>();
    let max_age = (eeg.stale_ms * 1e6) as u64;
    // The decisions as LSL markers: a recorder's outlet that cannot be opened is logged, and
    // the BMI runs on without it.
    let outlet = cfg.bmi.decisions_outlet.as_ref().and_then(|o| {
        let id = o
            .source_id
            .clone()
            .unwrap_or_else(|| format!("stack-{}", o.name));
        DecisionOutlet::new(&o.name, &id)
            .inspect(|_| {
                eprintln!(
                    "{BIN}: LSL outlet {:?} (Markers, source id {id:?}): publishing decisions",
                    o.name
                )
            })
            .map_err(|e| eprintln!("{BIN}: {e}; running without it"))
            .ok()
    });
    let mut outlet_failed = false;
    let mut lp = Loop::new(j, cfg.bmi.rate_hz);
    let period_s = lp.period_ns() as f64 * 1e-9;
    lp.run(|tick, stats| {
        let t = j.scenario_time(tick.now_ns);
        let now = tick.now_ns;
        let mut inputs = ClassifierInputs::default();
        for_each_valid(
            &chunks,
            stats,
            |c| {
                c.check()?;
                c.header.check_stamp("EegChunk", now, max_age).map(|_| *c)
            },
            |c| inputs.chunks.push(c),
        );
        let tick = Tick {
            now_ns: now,
            deadline_ns: tick.deadline_ns,
            period_s,
        };
        let step = node.step(inputs, tick);
        if let Err(e) = out.publish(step.command) {
            eprintln!("{BIN}: {e}");
        }
        // The online core decides every step (the scripted one has no decision to show).
        if let Some(d) = step.decision {
            if let Some(o) = &outlet
                && let Err(e) = o.push(&d, t, tick.now_ns)
                && !outlet_failed
            {
                eprintln!("{BIN}: {e}");
                outlet_failed = true;
            }
            log_evasion(&d, t);
        }
        match &node.core {
            ClassifierCore::Online(core) => ClassifierCounters {
                commands: core.decisions,
                evasions: core.evasions,
                no_signal: core.no_signal,
            },
            ClassifierCore::Scripted(_) => ClassifierCounters::default(),
        }
    });
}

/// An evasion decided, for the process's log.
fn log_evasion(d: &Decision, t: f64) {
    if d.class != 0 {
        eprintln!(
            "{BIN}: evasion {} (p = {:.2}) at t = {t:.1} s",
            d.class, d.value
        );
    }
}
