//! `stack replay RUN.mcap`: publishes a recording's topics again into a graph instance at their
//! recorded times (scenario time 0 of the recording is now), then ends. Inside a launched graph
//! use the process `stack-replay`, which takes the graph's epoch.

use stack_ipc::{GraphId, GraphNode, clock, signals};
use stack_recorder::player::Player;
use stack_recorder::replay::{self, Clock};
use std::path::Path;
use std::time::Duration;

/// Replays `file` into `graph`; returns the exit code.
pub fn run(graph: &GraphId, file: &Path, topics: &[String], speed: f64) -> Result<i32, String> {
    signals::install();
    let speed = replay::check_speed(speed).map_err(|e| e.to_string())?;
    let name = file.display().to_string();
    let buf = std::fs::read(file).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let rec = replay::read(&buf, &name, topics).map_err(|e| e.to_string())?;
    if rec.truncated {
        eprintln!(
            "stack: {name} has no summary (a killed recorder): replaying up to its last chunk"
        );
    }
    let n = rec.items.len();
    graph.prepare_root().map_err(|e| e.to_string())?;
    let node =
        GraphNode::new(graph, &format!("{}_replay", graph.instance)).map_err(|e| e.to_string())?;
    stack_ipc::cleanup::restrict_permissions(graph);
    let clock = Clock {
        recorded_epoch_ns: rec.epoch_ns,
        epoch_ns: clock::monotonic_ns(),
        speed,
    };
    let mut player = Player::new(&node, rec, clock).map_err(|e| e.to_string())?;
    eprintln!(
        "stack: replaying {n} messages of {name} into instance `{}` at speed {speed}",
        graph.instance
    );
    while let Some(due) = player.next_due() {
        if signals::stop_requested() {
            break;
        }
        let now = clock::monotonic_ns();
        if due > now {
            std::thread::sleep(Duration::from_nanos((due - now).min(10_000_000)));
            continue;
        }
        player.step(now).map_err(|e| e.to_string())?;
    }
    if let Some(r) = &player.first_rejection {
        eprintln!("stack: {} messages skipped; first: {r}", player.rejected);
    }
    println!("published {} of {n} messages", player.published);
    Ok(if player.rejected > 0 { 1 } else { 0 })
}
