//! `stack-recorder`: subscribes to every topic of a graph instance with deep buffers and writes
//! one MCAP file (docs/operating/recording.md). Thin shell over `stack_recorder`: join the graph,
//! drain every subscriber every 2 ms, close a chunk about once a second, report drops in its
//! stats, and on SIGTERM / SIGINT write the drop metadata and the summary section.

use clap::Parser;
use stack_ipc::{GraphNode, RecorderCounters, Subscriber, clock, signals};
use stack_recorder::accounting::SeqAccount;
use stack_recorder::chunks::ChunkPolicy;
use stack_recorder::topics::{Recorded, TopicVisitor, for_each_topic};
use stack_recorder::writer::Recording;
use stack_shell::{Joined, Loop, ProcessArgs, fail};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

mod joining;

const BINARY: &str = "stack-recorder";
/// Drain period, Hz: 2 ms, so a 1 kHz topic needs 2 of its 256 buffered samples.
const RATE_HZ: f64 = 500.0;

#[derive(Parser)]
#[command(name = BINARY, about = "Record every topic of a graph instance to one MCAP file")]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// The MCAP file to write (default: `[recorder] path` of the config).
    #[arg(long)]
    out: Option<PathBuf>,
}

type Rec = Recording<BufWriter<File>>;

/// One topic's subscriber and what it counted.
trait Source {
    fn drain(&mut self, rec: &mut Rec) -> Result<(), String>;
    fn topic(&self) -> &'static str;
    fn account(&self) -> &SeqAccount;
}

struct Typed<T: Recorded> {
    sub: Subscriber<T>,
    channel: u16,
    account: SeqAccount,
}

impl<T: Recorded> Source for Typed<T> {
    fn drain(&mut self, rec: &mut Rec) -> Result<(), String> {
        loop {
            match self.sub.receive_with_origin() {
                Ok(Some((sample, origin))) => {
                    let now = clock::monotonic_ns();
                    self.account.observe(origin, sample.header().seq);
                    rec.write(self.channel, &sample, now)
                        .map_err(|e| format!("{}: {e}", self.sub.service()))?;
                }
                Ok(None) => return Ok(()),
                Err(e) => return Err(e.to_string()),
            }
        }
    }
    fn topic(&self) -> &'static str {
        T::NAME
    }
    fn account(&self) -> &SeqAccount {
        &self.account
    }
}

struct Subscribe<'a> {
    node: &'a GraphNode,
    rec: &'a mut Rec,
    sources: Vec<Box<dyn Source>>,
    error: Option<String>,
}

impl TopicVisitor for Subscribe<'_> {
    fn visit<T: Recorded>(&mut self) {
        if self.error.is_some() {
            return;
        }
        let service = self.node.graph().service(T::NAME);
        let meta = BTreeMap::from([
            ("service".to_string(), service),
            ("instance".to_string(), self.node.graph().instance.clone()),
        ]);
        let made = self
            .node
            .recording_subscriber::<T>()
            .map_err(|e| e.to_string())
            .and_then(|sub| {
                let channel = self.rec.add_topic::<T>(meta).map_err(|e| e.to_string())?;
                Ok((sub, channel))
            });
        match made {
            Ok((sub, channel)) => self.sources.push(Box::new(Typed {
                sub,
                channel,
                account: SeqAccount::default(),
            })),
            Err(e) => self.error = Some(e),
        }
    }
}

fn realtime_minus_monotonic_ns() -> i128 {
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0);
    wall - clock::monotonic_ns() as i128
}

fn join(args: &Args) -> Result<(Joined, PathBuf), String> {
    let joined = joining::join(BINARY, &args.process).map_err(|e| e.to_string())?;
    let out = match (&args.out, &joined.scenario.common().recorder.path) {
        (Some(o), _) => o.clone(),
        (None, Some(p)) => PathBuf::from(p),
        (None, None) => {
            return Err("--out: no file given and no `recorder.path` in the config".into());
        }
    };
    Ok((joined, out))
}

fn main() {
    // SAFETY: umask(2) only sets the process's file mode creation mask.
    unsafe { libc::umask(0o077) };
    signals::install();
    signals::die_with_parent();
    let args = Args::parse();
    let (j, out) = join(&args).unwrap_or_else(|e| fail(BINARY, &e));
    if let Err(e) = run(&j, &out, args.process.config.as_deref()) {
        fail(BINARY, &e);
    }
}

/// The text of the graph config the recorder joined with (the built-in default without one);
/// an overlay with its bases merged in, so the recording alone holds the whole config.
fn config_text(config: Option<&std::path::Path>) -> Result<String, String> {
    match config {
        None => Ok(stack_config::DEFAULT_WHEELCHAIR.to_string()),
        Some(c) => stack_config::resolve(c)
            .map(|r| {
                if r.is_overlay() {
                    r.to_toml()
                } else {
                    std::fs::read_to_string(c).unwrap_or_else(|_| r.to_toml())
                }
            })
            .map_err(|e| format!("cannot read the config to record it: {e}")),
    }
}

fn run(j: &Joined, out: &std::path::Path, config: Option<&std::path::Path>) -> Result<(), String> {
    let file =
        File::create(out).map_err(|e| format!("--out {}: cannot create: {e}", out.display()))?;
    let run_meta = BTreeMap::from([
        ("instance".to_string(), j.graph.instance.clone()),
        ("root".to_string(), j.graph.root.clone()),
        ("epoch_ns".to_string(), j.epoch_ns.to_string()),
        (
            "realtime_minus_monotonic_ns".to_string(),
            realtime_minus_monotonic_ns().to_string(),
        ),
        (
            "config_file".to_string(),
            config.map_or_else(
                || stack_config::DEFAULT_NAME.into(),
                |c| c.display().to_string(),
            ),
        ),
        // The config's text, so `stack plot` draws the obstacles and the reference path of the
        // run it was recorded with (the file may have changed or be elsewhere).
        ("config".to_string(), config_text(config)?),
    ]);
    let mut rec = Recording::create(
        BufWriter::new(file),
        run_meta,
        ChunkPolicy::default(),
        clock::monotonic_ns(),
    )
    .map_err(|e| format!("{}: {e}", out.display()))?;
    let mut s = Subscribe {
        node: &j.node,
        rec: &mut rec,
        sources: Vec::new(),
        error: None,
    };
    for_each_topic(&mut s);
    if let Some(e) = s.error {
        return Err(e);
    }
    let mut sources = s.sources;
    eprintln!(
        "{BINARY}: recording {} topics to {}",
        sources.len(),
        out.display()
    );
    let mut lp = Loop::new(j, RATE_HZ);
    let mut error = None;
    let counters = |rec: &Rec, sources: &[Box<dyn Source>]| RecorderCounters {
        samples: rec.messages,
        dropped: sources.iter().map(|s| s.account().dropped).sum(),
        chunks: rec.chunks,
        bytes: rec.bytes,
    };
    let lateness = lp.run_until(|tick, _stats| {
        for s in sources.iter_mut() {
            if let Err(e) = s.drain(&mut rec) {
                error = Some(e);
            }
        }
        if error.is_none()
            && let Err(e) = rec.tick(tick.now_ns)
        {
            error = Some(format!("{}: {e}", out.display()));
        }
        let go_on = error.is_none() && !signals::stop_requested();
        (counters(&rec, &sources), go_on)
    });
    if let Some(e) = error {
        return Err(e);
    }
    // What arrived between the last tick and the stop.
    for s in sources.iter_mut() {
        s.drain(&mut rec)?;
    }
    let (messages, chunks) = (rec.messages, rec.chunks);
    let per_topic: Vec<String> = sources
        .iter()
        .filter(|s| s.account().received > 0)
        .map(|s| {
            format!(
                "{} {}/{}",
                s.topic(),
                s.account().received,
                s.account().dropped
            )
        })
        .collect();
    rec.finish(sources.iter().map(|s| (s.topic(), s.account())))
        .map_err(|e| e.to_string())
        .and_then(|mut w| std::io::Write::flush(&mut w).map_err(|e| e.to_string()))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    eprintln!(
        "{BINARY}: wrote {} ({messages} messages, {} chunks); received/dropped: {}; {lateness}",
        out.display(),
        chunks + 1,
        per_topic.join(", ")
    );
    Ok(())
}
