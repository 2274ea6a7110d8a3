//! `stack-replay`: a process of a graph that publishes a recording's topics again at their
//! recorded times on the graph's own clock (scenario time 0 of the recording is the graph's
//! epoch), e.g. a recorded plan stream into a graph without the MPC. After the last message it
//! keeps its heartbeat until it is stopped, like every process.

use clap::Parser;
use stack_ipc::{ReplayCounters, clock, signals};
use stack_recorder::player::Player;
use stack_recorder::replay::{self, Clock};
use stack_shell::{Loop, ProcessArgs, fail};
use std::path::PathBuf;

#[path = "../joining.rs"]
mod joining;

const BINARY: &str = "stack-replay";

#[derive(Parser)]
#[command(name = BINARY, about = "Publish a recording's topics again inside a graph")]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// The MCAP file.
    #[arg(long)]
    file: PathBuf,
    /// Only these topics (e.g. mpc/plan,bmi/command); default every topic with messages.
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Playback speed.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

fn main() {
    // SAFETY: umask(2) only sets the process's file mode creation mask.
    unsafe { libc::umask(0o077) };
    signals::install();
    signals::die_with_parent();
    let args = Args::parse();
    let j = joining::join(BINARY, &args.process).unwrap_or_else(|e| fail(BINARY, &e.to_string()));
    let speed = replay::check_speed(args.speed).unwrap_or_else(|e| fail(BINARY, &e.to_string()));
    let name = args.file.display().to_string();
    let buf = std::fs::read(&args.file)
        .unwrap_or_else(|e| fail(BINARY, &format!("--file {name}: cannot read: {e}")));
    let rec =
        replay::read(&buf, &name, &args.topics).unwrap_or_else(|e| fail(BINARY, &e.to_string()));
    let clock = Clock {
        recorded_epoch_ns: rec.epoch_ns,
        epoch_ns: j.epoch_ns,
        speed,
    };
    let n = rec.items.len();
    let mut player =
        Player::new(&j.node, rec, clock).unwrap_or_else(|e| fail(BINARY, &e.to_string()));
    eprintln!("{BINARY}: replaying {n} messages of {name}");
    let mut lp = Loop::new(&j, 1000.0);
    let mut error = None;
    let lateness = lp.run(|tick, _| {
        if error.is_none()
            && let Err(e) = player.step(tick.now_ns.max(clock::monotonic_ns()))
        {
            error = Some(e);
        }
        ReplayCounters {
            published: player.published,
            rejected: player.rejected,
            remaining: player.remaining(),
        }
    });
    if let Some(e) = error {
        fail(BINARY, &e.to_string());
    }
    if let Some(r) = &player.first_rejection {
        eprintln!("{BINARY}: {} messages skipped; first: {r}", player.rejected);
    }
    eprintln!(
        "{BINARY}: published {} of {n} messages; {lateness}",
        player.published
    );
}
