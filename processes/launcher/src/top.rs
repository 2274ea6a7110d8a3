//! `stack top`: a running graph seen from outside, through its own subscribers: every process
//! from its heartbeats (pid, role, heartbeat age, loops, deadline misses, rejected samples, loop
//! lateness) and every data topic (rate from the publishers' sequence numbers, age of the newest
//! sample, p50 / p99 latency from stamp to receipt). Live in the terminal, or once as JSON.

use serde::Serialize;
use stack_ipc::{
    ActuatorCommand, BmiCommand, EegChunk, GraphId, GraphNode, MpcPlan, PlantState, ProcessStats,
    RangeScan, Subscriber, Topic, clock::monotonic_ns,
};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// One process, from its newest heartbeat.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessView {
    /// Name in the graph config.
    pub name: String,
    /// OS pid of the newest run.
    pub pid: u32,
    /// Its role.
    pub role: String,
    /// `running`, `silent` (no heartbeat for 1 s) or `exited`.
    pub state: &'static str,
    /// Runs seen (more than one: it was restarted while watched).
    pub runs_seen: usize,
    /// Age of the newest heartbeat, ms.
    pub heartbeat_age_ms: f64,
    /// Loop iterations.
    pub loops: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Samples its checks rejected.
    pub rejected_samples: u64,
    /// Loop lateness p50, p99, max, µs.
    pub lateness_us: [f64; 3],
    /// Its CPU use over the window, % of one core (None: not readable from /proc, or seen for
    /// too short a time).
    pub cpu_percent: Option<f64>,
    /// Its threads' wake-ups (voluntary context switches) per second over the window.
    pub wakeups_per_s: Option<f64>,
}

/// One topic over the watch window.
#[derive(Debug, Clone, Serialize)]
pub struct TopicView {
    /// Topic name (without the instance).
    pub topic: &'static str,
    /// Samples published per second (from sequence numbers), Hz.
    pub rate_hz: Option<f64>,
    /// Samples received by this tool.
    pub received: u64,
    /// Age of the newest sample at the end of the window, ms.
    pub newest_age_ms: Option<f64>,
    /// Stamp-to-receipt latency p50 and p99, ms.
    pub latency_ms: Option<[f64; 2]>,
}

/// The whole view.
#[derive(Debug, Clone, Serialize)]
pub struct View {
    /// The instance.
    pub instance: String,
    /// The watch window, s.
    pub window_s: f64,
    /// Processes, by name.
    pub processes: Vec<ProcessView>,
    /// Topics.
    pub topics: Vec<TopicView>,
}

trait Probe {
    fn poll(&mut self, now: u64);
    fn view(&self, now: u64) -> TopicView;
    /// Starts the next window (the live view).
    fn reset(&mut self);
}

struct TopicProbe<T: Topic> {
    sub: Subscriber<T>,
    first: Option<(u64, u64)>,
    last: Option<(u64, u64)>,
    newest_stamp: Option<u64>,
    received: u64,
    latency_ms: Vec<f64>,
}

impl<T: Topic> Probe for TopicProbe<T> {
    fn poll(&mut self, now: u64) {
        while let Ok(Some(s)) = self.sub.receive() {
            let h = s.header();
            self.received += 1;
            // A restarted publisher counts from 1 again: start the rate anew.
            if self.last.is_some_and(|(seq, _)| h.seq < seq) {
                self.first = None;
            }
            self.first.get_or_insert((h.seq, now));
            self.last = Some((h.seq, now));
            self.newest_stamp = Some(self.newest_stamp.map_or(h.stamp_ns, |t| t.max(h.stamp_ns)));
            // The first sample may be the topic's history (published before this tool came).
            if self.received > 1 {
                self.latency_ms
                    .push((now as i128 - h.stamp_ns as i128) as f64 * 1e-6);
            }
        }
    }

    fn reset(&mut self) {
        self.first = self.last;
        self.received = 0;
        self.latency_ms.clear();
    }

    fn view(&self, now: u64) -> TopicView {
        let rate_hz = match (self.first, self.last) {
            (Some((s0, t0)), Some((s1, t1))) if t1 > t0 && s1 > s0 => {
                Some((s1 - s0) as f64 / ((t1 - t0) as f64 * 1e-9))
            }
            _ => None,
        };
        let mut l = self.latency_ms.clone();
        l.sort_by(f64::total_cmp);
        let q = |p: f64| l[((l.len() - 1) as f64 * p).round() as usize];
        TopicView {
            topic: T::NAME,
            rate_hz,
            received: self.received,
            newest_age_ms: self
                .newest_stamp
                .map(|t| (now as i128 - t as i128) as f64 * 1e-6),
            latency_ms: (!l.is_empty()).then(|| [q(0.5), q(0.99)]),
        }
    }
}

fn probe<T: Topic>(node: &GraphNode) -> Result<Box<dyn Probe>, String> {
    Ok(Box::new(TopicProbe::<T> {
        sub: node.subscriber::<T>().map_err(|e| e.to_string())?,
        first: None,
        last: None,
        newest_stamp: None,
        received: 0,
        latency_ms: Vec::new(),
    }))
}

/// Watches `graph` for `window_s` and returns the view.
fn watch(
    probes: &mut [Box<dyn Probe>],
    stats: &Subscriber<ProcessStats>,
    seen: &mut BTreeMap<String, (ProcessStats, u64, Vec<u32>)>,
    instance: &str,
    window_s: f64,
) -> View {
    let end = Instant::now() + Duration::from_secs_f64(window_s);
    // The CPU use of each pid when this window first heard of it.
    let mut first_cpu = std::collections::HashMap::new();
    while Instant::now() < end && !stack_ipc::signals::stop_requested() {
        let now = monotonic_ns();
        for p in probes.iter_mut() {
            p.poll(now);
        }
        while let Ok(Some(s)) = stats.receive() {
            if let std::collections::hash_map::Entry::Vacant(v) = first_cpu.entry(s.pid)
                && let Some(c) = stack_ipc::procs::cpu_use(s.pid as i32)
            {
                v.insert((Instant::now(), c));
            }
            let e = seen
                .entry(s.process_name())
                .or_insert_with(|| (s, now, Vec::new()));
            if !e.2.contains(&s.pid) {
                e.2.push(s.pid);
            }
            e.0 = s;
            e.1 = now;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let now = monotonic_ns();
    let at = Instant::now();
    let processes = seen
        .iter()
        .map(|(name, (s, rx, pids))| {
            let age_ms = now.saturating_sub(*rx) as f64 * 1e-6;
            let cpu = first_cpu.get(&s.pid).and_then(|(t0, c0)| {
                let c1 = stack_ipc::procs::cpu_use(s.pid as i32)?;
                let dt = at.duration_since(*t0).as_secs_f64();
                (dt >= 0.2).then(|| {
                    (
                        (c1.cpu_s - c0.cpu_s) / dt * 100.0,
                        c1.voluntary.saturating_sub(c0.voluntary) as f64 / dt,
                    )
                })
            });
            ProcessView {
                name: name.clone(),
                pid: s.pid,
                role: format!("{:?}", s.role()),
                state: if s.exiting == 1 {
                    "exited"
                } else if age_ms > 1000.0 {
                    "silent"
                } else {
                    "running"
                },
                runs_seen: pids.len(),
                heartbeat_age_ms: age_ms,
                loops: s.loops,
                deadline_misses: s.deadline_misses,
                rejected_samples: s.rejected_samples,
                lateness_us: s.lateness_ns.map(|v| v as f64 * 1e-3),
                cpu_percent: cpu.map(|c| c.0),
                wakeups_per_s: cpu.map(|c| c.1),
            }
        })
        .collect();
    View {
        instance: instance.to_string(),
        window_s,
        processes,
        topics: probes.iter().map(|p| p.view(now)).collect(),
    }
}

fn print(v: &View) {
    let f = |x: Option<f64>, d: usize| x.map_or("-".to_string(), |x| format!("{x:.d$}"));
    println!(
        "stack top: instance `{}` ({} s window)",
        v.instance, v.window_s
    );
    println!(
        "{:<12} {:>8} {:<10} {:<8} {:>6} {:>10} {:>8} {:>8} {:>10} {:>7} {:>8}",
        "process",
        "pid",
        "role",
        "state",
        "runs",
        "beat ms",
        "misses",
        "rejected",
        "p99 us",
        "cpu %",
        "wake/s"
    );
    for p in &v.processes {
        println!(
            "{:<12} {:>8} {:<10} {:<8} {:>6} {:>10.0} {:>8} {:>8} {:>10.1} {:>7} {:>8}",
            p.name,
            p.pid,
            p.role,
            p.state,
            p.runs_seen,
            p.heartbeat_age_ms,
            p.deadline_misses,
            p.rejected_samples,
            p.lateness_us[1],
            f(p.cpu_percent, 1),
            f(p.wakeups_per_s, 0)
        );
    }
    println!(
        "\n{:<16} {:>10} {:>10} {:>12} {:>10} {:>10}",
        "topic", "rate Hz", "received", "newest ms", "p50 ms", "p99 ms"
    );
    for t in &v.topics {
        println!(
            "{:<16} {:>10} {:>10} {:>12} {:>10} {:>10}",
            t.topic,
            f(t.rate_hz, 1),
            t.received,
            f(t.newest_age_ms, 1),
            f(t.latency_ms.map(|l| l[0]), 2),
            f(t.latency_ms.map(|l| l[1]), 2)
        );
    }
}

/// `stack top`: once (`--once`, text or `--json`), or refreshed every `window_s` until Ctrl-C.
pub fn run(graph: &GraphId, once: bool, json: bool, window_s: f64) -> Result<i32, String> {
    if !(window_s.is_finite() && (0.1..=60.0).contains(&window_s)) {
        return Err(format!("--window: expected 0.1 to 60 s, found {window_s}"));
    }
    if json && !once {
        return Err("--json: only with --once".into());
    }
    stack_ipc::signals::install();
    if stack_ipc::cleanup::leftover_files(graph).is_empty() {
        return Err(format!(
            "instance `{}`: nothing of it under {} (is it running? --instance, --ipc-root)",
            graph.instance, graph.root
        ));
    }
    let node = GraphNode::new(
        graph,
        &format!("{}_top_{}", graph.instance, std::process::id()),
    )
    .map_err(|e| e.to_string())?;
    let stats = node
        .subscriber::<ProcessStats>()
        .map_err(|e| e.to_string())?;
    let mut probes = vec![
        probe::<PlantState>(&node)?,
        probe::<ActuatorCommand>(&node)?,
        probe::<MpcPlan>(&node)?,
        probe::<BmiCommand>(&node)?,
        probe::<EegChunk>(&node)?,
        probe::<RangeScan>(&node)?,
    ];
    let mut seen = BTreeMap::new();
    loop {
        let v = watch(&mut probes, &stats, &mut seen, &graph.instance, window_s);
        if once {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
                );
            } else {
                print(&v);
            }
            return Ok(if v.processes.is_empty() { 1 } else { 0 });
        }
        print!("\x1b[2J\x1b[H");
        print(&v);
        for p in probes.iter_mut() {
            p.reset();
        }
        if stack_ipc::signals::stop_requested() {
            return Ok(0);
        }
    }
}
