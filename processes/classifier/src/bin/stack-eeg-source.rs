//! `stack-eeg-source`: the EEG source of the graph. Replays `bmi.eeg.recording` (EDF+, the 13
//! electrodes) in real time, looped or cued by the scenario (`bmi.eeg.replay`), or the synthetic
//! generator when no recording is given, as `bmi/eeg` chunks of 100 ms. An amplifier driver
//! would publish the same topic.

use stack_classifier::source::EegStream;
use stack_config::AnyConfig;
use stack_ipc::{EegChunk, EegSourceCounters};
use stack_shell::{Loop, join};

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
    let mut replay = EegStream::from_config(&cfg).unwrap_or_else(|e| j.fail(&e));
    let mut out = j.publisher::<EegChunk>();
    let mut c = EegSourceCounters::default();
    let mut started = false;
    Loop::new(&j, 1e9 / replay.period_ns() as f64).run(|tick, _| {
        if !started {
            replay.start_at(j.scenario_time(tick.now_ns));
            started = true;
        }
        let stopped = eeg
            .source_stops_after_s
            .is_some_and(|s| j.scenario_time(tick.now_ns) >= s);
        if !stopped {
            if let Err(e) = out.publish(replay.next_chunk(tick.now_ns)) {
                eprintln!("{BIN}: {e}");
            }
            c.chunks += 1;
        }
        c
    });
}
