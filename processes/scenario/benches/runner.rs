//! Speed of the scenario runner (`stack simulate`): the 20 s default scenario of
//! `stack_config::default_wheelchair()` with the nominal QP and with minimax-rt. Prints the median
//! wall time, the real-time factor, and where the time goes (the runner's phases: BMI, mpc core,
//! solve, scans, DAC, plant, metrics) as shares of the loop.
//!
//! `cargo bench -p stack-scenario --bench runner` (STACK_BENCH_RUNS = runs per controller,
//! default 5). Under `cargo test` it runs one 2 s scenario per controller to check that it works.

use stack_config::Controller;
use stack_scenario::{BmiFeed, Phases, run_profiled};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let runs: usize = if quick {
        1
    } else {
        std::env::var("STACK_BENCH_RUNS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(5)
    };
    let duration = if quick { 2.0 } else { 20.0 };
    let mut factors = Vec::new();
    for controller in [Controller::Nominal, Controller::MinimaxRt] {
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.controller = controller;
        let mut walls = Vec::new();
        let mut phases = Vec::new();
        for _ in 0..runs {
            let feed = match BmiFeed::from_config(&cfg) {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("runner bench: {e}");
                    std::process::exit(2);
                }
            };
            let mut ph = Phases::default();
            let t = Instant::now();
            if let Err(e) = run_profiled(&cfg, feed, duration, false, Some(&mut ph)) {
                eprintln!("runner bench: {controller:?}: {e}");
                std::process::exit(1);
            }
            walls.push(t.elapsed().as_secs_f64());
            phases.push(ph);
        }
        let m = median(walls.clone());
        // The phases of the median run.
        let k = walls.iter().position(|&w| w == m).unwrap_or(0);
        let p = phases[k];
        let share = |x: f64| 100.0 * x / p.total().max(1e-12);
        println!(
            "runner/{controller:?} ({duration} s scenario)  median {:.3} s  ({:.0}x real time)",
            m,
            duration / m
        );
        println!(
            "  phases: solve {:.1} %, mpc core {:.1} %, dac {:.1} %, plant {:.1} %, scan {:.1} %, \
             bmi {:.1} %, metrics {:.1} %  (solve {:.3} s, outside it {:.3} s)",
            share(p.solve),
            share(p.mpc_core),
            share(p.dac),
            share(p.plant),
            share(p.scan),
            share(p.bmi),
            share(p.metrics),
            p.solve,
            p.total() - p.solve
        );
        factors.push((controller, duration / m));
    }
    if let [(_, a), (_, b)] = factors[..] {
        println!("runner: nominal is {:.2}x the speed of minimax-rt", a / b);
    }
}
