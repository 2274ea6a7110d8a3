//! Synthesis time of RMPC0 (eq. 20) and RMPC1 (eq. 22) at the config's n_Q (config/flexible_arm.toml:
//! n_Q = 10, 948 and 1852 variables), with Clarabel's faer solver; the baseline in the same run is
//! RMPC0 with Clarabel's default QDLDL solver. Prints medians and ratios.
//!
//! `cargo bench -p stack-synth --bench synthesis` (STACK_BENCH_RUNS = runs of RMPC0, default 3;
//! STACK_BENCH_NO_BASELINE=1 skips the ~3 min QDLDL baseline). Under `cargo test` it runs once
//! at n_Q = 2.

use stack_synth::design::{linearized, objectives, weights};
use stack_synth::predictive::Mpc;
use stack_synth::youla::synthesize_with;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/flexible_arm.toml"
    );
    let cfg = match stack_config::load_any(std::path::Path::new(path)) {
        Ok(stack_config::AnyConfig::FlexibleArm(c)) => c,
        other => {
            eprintln!("synthesis bench: {path}: not a flexible-arm config ({other:?})");
            std::process::exit(2);
        }
    };
    // Under `cargo test` (no --bench) one quick pass at n_Q = 2 checks that the bench runs.
    let quick = !std::env::args().any(|a| a == "--bench");
    let runs: usize = if quick {
        1
    } else {
        std::env::var("STACK_BENCH_RUNS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3)
    };
    let lin = linearized(&cfg).expect("linearisation");
    let (_, mw) = weights(&cfg);
    let mpc = Mpc::design(&lin, &mw).expect("MPC design");
    let objs = objectives(&cfg);
    let nq = if quick { 2 } else { cfg.synth.youla.nq };
    let time = |objs: &[stack_synth::youla::Objective], solver: &'static str| {
        let t = Instant::now();
        let r = synthesize_with(&lin, &mpc, nq, objs, false, solver).expect("synthesis");
        let s = t.elapsed().as_secs_f64();
        eprintln!(
            "  {solver}: {s:.1} s, gamma {:?}, verified {:?}, {} variables, {} iterations",
            r.gamma, r.verified, r.variables, r.iterations
        );
        s
    };
    eprintln!("RMPC0 (faer) x {runs}");
    let r0: Vec<f64> = (0..runs).map(|_| time(&objs[..1], "faer")).collect();
    eprintln!("RMPC1 (faer) x 1");
    let r1 = time(&objs, "faer");
    let m0 = median(r0);
    println!("synthesis/rmpc0 (n_Q = {nq}, faer)  median {m0:.2} s");
    println!(
        "synthesis/rmpc1 (n_Q = {nq}, faer)  {r1:.2} s  ({:.2}x RMPC0)",
        r1 / m0
    );
    if !quick && std::env::var("STACK_BENCH_NO_BASELINE").is_err() {
        eprintln!("baseline: RMPC0 with QDLDL x 1");
        let b = time(&objs[..1], "qdldl");
        println!(
            "synthesis/rmpc0 (n_Q = {nq}, qdldl) {b:.2} s  (faer is {:.2}x faster)",
            b / m0
        );
    }
}
