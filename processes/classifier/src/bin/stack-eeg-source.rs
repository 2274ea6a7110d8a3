//! `stack-eeg-source`: the EEG source of the graph. Replays `bmi.eeg.recording` (EDF+, the 13
//! electrodes) in real time, looped or cued by the scenario (`bmi.eeg.replay`), or the synthetic
//! generator when no recording is given, as `bmi/eeg` chunks of 100 ms; with `bmi.source =
//! "lsl"` it reads the Lab Streaming Layer stream of `[bmi.lsl]` instead (an amplifier's outlet;
//! `stack_classifier::lsl`).

use stack_classifier::lsl::clock::ClockMap;
use stack_classifier::lsl::input::LslInput;
use stack_classifier::lsl::reader::{self, Event, ReaderSettings};
use stack_classifier::model::Model;
use stack_classifier::node::EegSourceNode;
use stack_classifier::source::EegStream;
use stack_config::{AnyConfig, BmiSource, EegSection, LslInletSection, WheelchairConfig};
use stack_ipc::node::{Node, Tick};
use stack_ipc::{EegChunk, EegSourceCounters};
use stack_shell::{Joined, Loop, join};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

const BIN: &str = "stack-eeg-source";

fn main() {
    let j = join(BIN);
    let cfg = match &j.scenario {
        AnyConfig::Wheelchair(c) => c.as_ref().clone(),
        AnyConfig::FlexibleArm(_) => j.not_in("flexible-arm"),
    };
    let Some(eeg) = cfg.bmi.eeg.clone() else {
        j.fail("the graph config has no [bmi.eeg] table")
    };
    if cfg.bmi.source == BmiSource::Lsl {
        let Some(lsl) = cfg.bmi.lsl.clone() else {
            j.fail("the graph config has no [bmi.lsl] table")
        };
        return from_lsl(&j, &eeg, &lsl);
    }
    replay(&j, &cfg, &eeg);
}

fn replay(j: &Joined, cfg: &WheelchairConfig, eeg: &EegSection) {
    let stream =
        EegStream::new(cfg.bmi.eeg.as_ref(), &cfg.world).unwrap_or_else(|e| j.fail(&e.to_string()));
    let period_ns = stream.period_ns();
    let mut node = EegSourceNode::new(stream, eeg.source_stops_after_s, j.epoch_ns);
    let mut out = j.publisher::<EegChunk>();
    let mut c = EegSourceCounters::default();
    Loop::new(j, 1e9 / period_ns as f64).run(|tick, _| {
        let tick = Tick {
            now_ns: tick.now_ns,
            deadline_ns: tick.deadline_ns,
            period_s: period_ns as f64 * 1e-9,
        };
        if let Some(chunk) = node.step((), tick) {
            if let Err(e) = out.publish(chunk) {
                eprintln!("{BIN}: {e}");
            }
            c.chunks += 1;
        }
        c
    });
}

/// The LSL input: a reader thread resolves and reads the stream; this loop (50 Hz) turns its
/// samples into `bmi/eeg` chunks. No sample: nothing is published, and the classifier says "no
/// signal" after `bmi.eeg.stale_ms`.
fn from_lsl(j: &Joined, eeg: &EegSection, lsl: &LslInletSection) {
    // lab.KnownPeers must be set before LSL reads its configuration (at the first LSL call).
    if !lsl.known_peers.is_empty() {
        labstream_net::config::set_content(&format!(
            "[lab]\nKnownPeers = {{{}}}\n",
            lsl.known_peers.join(", ")
        ));
    }
    let model = Model::load(std::path::Path::new(&eeg.model))
        .unwrap_or_else(|e| j.fail(&format!("bmi.eeg.model: {e}")));
    let settings = ReaderSettings {
        name: lsl.stream_name.clone(),
        stream_type: lsl.stream_type.clone(),
        resolve_timeout: Duration::from_secs_f64(lsl.resolve_timeout_ms * 1e-3),
        stall: Duration::from_secs_f64(lsl.stall_ms * 1e-3),
        needed: model.needed_channels(),
        electrodes: model.electrodes.clone(),
        fs: model.spec.fs,
    };
    eprintln!(
        "{BIN}: LSL stream {}: resolving (the model's {} electrodes at {} Hz)",
        settings.describe(),
        settings.electrodes.len(),
        settings.fs
    );
    let (tx, rx) = std::sync::mpsc::sync_channel::<Event>(256);
    let stop = Arc::new(AtomicBool::new(false));
    let _reader = reader::spawn(settings, tx, Arc::clone(&stop))
        .unwrap_or_else(|e| j.fail(&format!("cannot start the LSL reader thread: {e}")));
    let clock = ClockMap::from_pair(labstream::clock(), stack_ipc::clock::monotonic_ns());
    let mut input = LslInput::new(model.spec.fs, clock);
    let mut out = j.publisher::<EegChunk>();
    let mut c = EegSourceCounters::default();
    let mut chunks = Vec::new();
    Loop::new(j, 50.0).run(|tick, _| {
        let stopped = eeg
            .source_stops_after_s
            .is_some_and(|s| j.scenario_time(tick.now_ns) >= s);
        loop {
            match rx.try_recv() {
                Ok(ev) => {
                    if let Some(line) = input.handle(ev, &mut chunks) {
                        eprintln!("{BIN}: {line}");
                    }
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                // The reader never returns while the loop runs: it ended by a panic in the LSL
                // library. Exit, so that the launcher restarts the source.
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    j.fail("LSL reader thread: expected it to run, found it ended")
                }
            }
        }
        for chunk in chunks.drain(..) {
            if stopped {
                continue;
            }
            if let Err(e) = out.publish(chunk) {
                eprintln!("{BIN}: {e}");
            }
            c.chunks += 1;
        }
        c
    });
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
}
