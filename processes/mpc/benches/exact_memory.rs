//! minimax-exact at N = 10 along the default scenario's closed loop (200 steps, as in the
//! `minimax` bench), each run in a fresh child process as the graph's mpc process is: once with
//! glibc's default allocator settings, once with freed memory kept
//! (`stack_shell::memory::keep_freed_memory`, what every graph process sets when it joins).
//! The barrier allocates and frees its matrices at every Newton step; by default the heap's top
//! is trimmed and large blocks are mapped afresh, so the kernel faults and zeroes them again.
//! Prints the median, p99 and the child's minor page faults of each, and the ratio.
//! Run: `cargo bench -p stack-mpc --bench exact_memory` (under `cargo test` it runs 4 steps).

use stack_config::Controller;
use stack_mpc::planner::ControllerImpl;
use stack_mpc::trajectory::closed_loop;
use std::time::Instant;

const CHILD: &str = "STACK_BENCH_EXACT_MEMORY_CHILD";

/// The child: solve the closed loop's steps, print "median p99 faults".
fn child(mode: &str, count: usize) {
    if mode == "kept" {
        assert!(stack_shell::memory::keep_freed_memory(), "mallopt refused");
    }
    let mut cfg = stack_config::default_wheelchair();
    cfg.mpc.horizon = 10;
    cfg.mpc.controller = Controller::MinimaxRt;
    let steps = closed_loop(&cfg, (0.12, 0.03), count).expect("closed loop");
    cfg.mpc.controller = Controller::MinimaxExact;
    let ControllerImpl::MinimaxExact(mut exact) =
        ControllerImpl::new(&cfg.mpc, &cfg.model).expect("exact")
    else {
        unreachable!()
    };
    let f0 = faults();
    let mut times: Vec<f64> = steps
        .iter()
        .map(|(s, _)| {
            let t = Instant::now();
            exact.solve_barrier(&s.x0, &s.refs).expect("exact barrier");
            t.elapsed().as_secs_f64()
        })
        .collect();
    let f = faults() - f0;
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((p * times.len() as f64).ceil() as usize).clamp(1, times.len()) - 1];
    println!("{} {} {f}", q(0.5), q(0.99));
}

fn faults() -> i64 {
    // SAFETY: a zeroed rusage is valid; getrusage fills it.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u.ru_minflt
    }
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let count = if quick { 4 } else { 200 };
    if let Ok(mode) = std::env::var(CHILD) {
        child(&mode, count);
        return;
    }
    let exe = std::env::current_exe().expect("own path");
    let run = |mode: &str| -> (f64, f64, i64) {
        let mut cmd = std::process::Command::new(&exe);
        if !quick {
            cmd.arg("--bench");
        }
        let out = cmd.env(CHILD, mode).output().expect("child");
        assert!(
            out.status.success(),
            "{mode}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        // "median p99 faults" from the child; anything else names what it printed.
        let v: Vec<&str> = text.split_whitespace().collect();
        let parsed = match v[..] {
            [m, p, f] => m
                .parse::<f64>()
                .ok()
                .zip(p.parse::<f64>().ok())
                .zip(f.parse::<i64>().ok()),
            _ => None,
        };
        let ((median, p99), faults) = parsed.unwrap_or_else(|| {
            panic!("{mode}: expected \"median p99 faults\" from the child, found {text:?}")
        });
        (median, p99, faults)
    };
    println!("| minimax-exact N = 10, fresh process | median | p99 | minor page faults |");
    println!("|---|---|---|---|");
    let default = run("default");
    let kept = run("kept");
    for (name, r) in [("glibc defaults", default), ("freed memory kept", kept)] {
        println!(
            "| {name} | {:.2} ms | {:.2} ms | {} |",
            r.0 * 1e3,
            r.1 * 1e3,
            r.2
        );
    }
    println!(
        "| kept / defaults | {:.3} | {:.3} | |",
        kept.0 / default.0,
        kept.1 / default.1
    );
}
