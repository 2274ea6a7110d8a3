//! The classifier process's core as a [`Node`]: each BMI period, the EEG chunks that arrived
//! (oldest first, each at its place in the stream, so a lost chunk restarts the window) into the
//! online classifier, then one decision and its command; or, with the scripted source, the
//! script's command at the step's time. `stack-classifier` runs it on iceoryx2 ports; the
//! scenario runner on its simulated clock.

use crate::online::{Decision, OnlineClassifier};
use crate::script::Script;
use crate::source::EegStream;
use stack_ipc::node::{Node, Tick};
use stack_ipc::{BmiCommand, EEG_CHUNK, EegChunk, Topic};

/// What the classifier reads in one step: every checked chunk since the last (a stream, not a
/// latest value).
#[derive(Debug, Clone, Default)]
pub struct ClassifierInputs {
    /// `bmi/eeg`, oldest first.
    pub chunks: Vec<EegChunk>,
}

/// What it writes in one step.
#[derive(Debug, Clone, Copy)]
pub struct ClassifierOutputs {
    /// `bmi/command`.
    pub command: BmiCommand,
    /// The online classifier's decision (None for the scripted source).
    pub decision: Option<Decision>,
}

/// Where the commands come from.
pub enum ClassifierCore {
    /// `[[bmi.script]]`.
    Scripted(Script),
    /// The EEG through the online classifier.
    Online(Box<OnlineClassifier>),
}

/// The classifier node; scenario time counts from `epoch_ns`.
pub struct ClassifierNode {
    /// The core (the online classifier's counters, for reports).
    pub core: ClassifierCore,
    epoch_ns: u64,
}

impl ClassifierNode {
    /// The node of `core`.
    pub fn new(core: ClassifierCore, epoch_ns: u64) -> Self {
        Self { core, epoch_ns }
    }
}

impl Node for ClassifierNode {
    type Inputs = ClassifierInputs;
    type Outputs = ClassifierOutputs;
    const READS: &'static [&'static str] = &[EegChunk::NAME];
    const WRITES: &'static [&'static str] = &[BmiCommand::NAME];

    fn step(&mut self, inputs: ClassifierInputs, tick: Tick) -> ClassifierOutputs {
        let t = (tick.now_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9;
        match &mut self.core {
            ClassifierCore::Scripted(s) => ClassifierOutputs {
                command: s.command(t, tick.now_ns),
                decision: None,
            },
            ClassifierCore::Online(core) => {
                for c in &inputs.chunks {
                    let n = c.samples as usize;
                    let chans: Vec<&[f64]> = (0..c.channels as usize)
                        .map(|ch| &c.data[ch * EEG_CHUNK..ch * EEG_CHUNK + n])
                        .collect();
                    core.push_at(t, c.first_sample, &chans);
                }
                let d = core.decide(t);
                ClassifierOutputs {
                    command: d.command(tick.now_ns),
                    decision: Some(d),
                }
            }
        }
    }
}

/// The EEG source's replay as a node: it reads nothing of the graph; each step, the chunk its
/// stream plays now (the stream started at the first step), until `stops_after_s` if set.
pub struct EegSourceNode {
    /// The replayed (or synthetic) stream.
    pub stream: EegStream,
    stops_after_s: Option<f64>,
    epoch_ns: u64,
    started: bool,
}

impl EegSourceNode {
    /// The node of `stream`, silent from `stops_after_s` of scenario time on (None: never).
    pub fn new(stream: EegStream, stops_after_s: Option<f64>, epoch_ns: u64) -> Self {
        Self {
            stream,
            stops_after_s,
            epoch_ns,
            started: false,
        }
    }
}

impl Node for EegSourceNode {
    type Inputs = ();
    type Outputs = Option<EegChunk>;
    const READS: &'static [&'static str] = &[];
    const WRITES: &'static [&'static str] = &[EegChunk::NAME];

    fn step(&mut self, _: (), tick: Tick) -> Option<EegChunk> {
        let t = (tick.now_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9;
        if !self.started {
            self.stream.start_at(t);
            self.started = true;
        }
        if self.stops_after_s.is_some_and(|s| t >= s) {
            return None;
        }
        Some(self.stream.next_chunk(tick.now_ns))
    }
}
