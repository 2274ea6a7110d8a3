//! `stack-eeg-source`: the EEG source of the graph. Replays `bmi.eeg.recording` (EDF+, the 13
//! electrodes, looped) in real time, or the synthetic generator when no recording is given, as
//! `bmi/eeg` chunks of 100 ms. An amplifier driver would publish the same topic.
//! Stats counters: [0] chunks published.

use stack_classifier::edf::EdfFile;
use stack_classifier::features::channels;
use stack_classifier::synthetic::{Settings, generate};
use stack_ipc::{EEG_CHANNELS, EEG_CHUNK, EegChunk, Header, clock, signals};
use stack_shell::{StatsReporter, fail, join};

const BIN: &str = "stack-eeg-source";

fn main() {
    let j = join(BIN);
    let Some(eeg) = j.wheelchair(BIN).bmi.eeg.clone() else {
        fail(BIN, "the graph config has no [bmi.eeg] table")
    };
    let (data, fs) = match &eeg.recording {
        Some(path) => {
            let f = EdfFile::read(std::path::Path::new(path))
                .unwrap_or_else(|e| fail(BIN, &format!("bmi.eeg.recording: {e}")));
            let ch = channels(&f)
                .unwrap_or_else(|e| fail(BIN, &format!("bmi.eeg.recording {path}: {e}")));
            let fs = f
                .signal_index("Fz")
                .and_then(|i| f.sample_rate(i))
                .unwrap_or(160.0);
            (ch, fs)
        }
        None => {
            let r = generate(&Settings {
                trials: 60,
                ..Settings::default()
            });
            (r.channels, r.fs)
        }
    };
    if data.len() != EEG_CHANNELS || data[0].is_empty() {
        fail(BIN, "expected 13 non-empty channels");
    }
    let mut out = j
        .node
        .publisher::<EegChunk>()
        .unwrap_or_else(|e| fail(BIN, &e.to_string()));
    let mut stats = StatsReporter::new(&j);
    let per_chunk = ((0.1 * fs).round() as usize).clamp(1, EEG_CHUNK);
    let period_ns = (per_chunk as f64 / fs * 1e9) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    let n = data[0].len();
    let mut pos = 0usize;
    let mut sample_index = 0u64;
    while !signals::stop_requested() {
        let (_, now) = ticker.wait();
        if eeg
            .source_stops_after_s
            .is_some_and(|s| j.scenario_time(now) >= s)
        {
            stats.maybe_publish(now);
            continue;
        }
        let mut c = EegChunk {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            fs,
            first_sample: sample_index,
            samples: per_chunk as u32,
            channels: EEG_CHANNELS as u32,
            ..EegChunk::default()
        };
        for (ch, x) in data.iter().enumerate() {
            for k in 0..per_chunk {
                c.data[ch * EEG_CHUNK + k] = x[(pos + k) % n];
            }
        }
        pos = (pos + per_chunk) % n;
        sample_index += per_chunk as u64;
        if let Err(e) = out.publish(c) {
            eprintln!("{BIN}: {e}");
        }
        stats.stats.counters[0] += 1;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
}
