//! Synthesis time of RMPC0 (eq. 20) and RMPC1 (eq. 22) at the config's n_Q (config/flexible_arm.toml:
//! n_Q = 10, 948 and 1852 variables) with the Schur-reduced LMI ([`Formulation::Reduced`], PSD
//! side 46 + 12 + 30 per objective); the baseline in the same run is youla.md's LMI as written
//! ([`Formulation::Full`], PSD side 88), both on Clarabel's faer solver. Prints medians, ratios
//! and the γ of both formulations with the design objective by the independent H∞ norm (the
//! reduced one's must be no worse than the full one's by 1e-6; the full LMI's γ sits ~5e-6 above
//! the reduced one's at n_Q = 10, by its margin δ I on more rows).
//!
//! `cargo bench -p stack-synth --bench synthesis` (STACK_BENCH_RUNS = runs of each reduced
//! synthesis, default 3; STACK_BENCH_NO_BASELINE=1 skips the ~3 min full-LMI baseline;
//! STACK_BENCH_VERBOSE=1 prints Clarabel's iteration logs; STACK_BENCH_ONLY=rmpc0 or rmpc1 runs one). Under `cargo test` it runs once at
//! n_Q = 2 and checks the two formulations against each other.

use stack_synth::design::{linearized, objectives, weights};
use stack_synth::predictive::Mpc;
use stack_synth::youla::{Formulation, Objective, YoulaResult, synthesize_with};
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
    let verbose = std::env::var("STACK_BENCH_VERBOSE").is_ok();
    let lin = linearized(&cfg).expect("linearisation");
    let (_, mw) = weights(&cfg);
    let mpc = Mpc::design(&lin, &mw).expect("MPC design");
    let objs = objectives(&cfg);
    let nq = if quick { 2 } else { cfg.synth.youla.nq };
    let time = |objs: &[Objective], f: Formulation| -> (f64, YoulaResult) {
        let t = Instant::now();
        let r = synthesize_with(&lin, &mpc, nq, objs, verbose, "faer", f).expect("synthesis");
        let s = t.elapsed().as_secs_f64();
        eprintln!(
            "  {f:?}: {s:.2} s (solver {:.2} s, {} iterations, {}), gamma {:?}, verified {:?}, \
             sides {:?}",
            r.solve_time_s, r.iterations, r.status, r.gamma, r.verified, r.lmi_sides
        );
        (s, r)
    };
    let mut reduced = Vec::new();
    let only = std::env::var("STACK_BENCH_ONLY").ok();
    for (name, o) in [("rmpc0", &objs[..1]), ("rmpc1", &objs[..])] {
        if only.as_deref().is_some_and(|n| n != name) {
            continue;
        }
        eprintln!("{name} (reduced) x {runs}");
        let rs: Vec<(f64, YoulaResult)> =
            (0..runs).map(|_| time(o, Formulation::Reduced)).collect();
        let m = median(rs.iter().map(|r| r.0).collect());
        println!("synthesis/{name} (n_Q = {nq}, reduced)  median {m:.2} s");
        reduced.push((name, o, m, rs.into_iter().next().map(|r| r.1)));
    }
    if let [a, b] = &reduced[..] {
        println!(
            "synthesis/rmpc0 + rmpc1 (n_Q = {nq}, reduced)  {:.2} s",
            a.2 + b.2
        );
    }
    if quick || std::env::var("STACK_BENCH_NO_BASELINE").is_err() {
        for (name, o, m, r) in &reduced {
            eprintln!("baseline: {name} with the full LMI x 1");
            let (b, full) = time(o, Formulation::Full);
            let r = r.as_ref().expect("one run");
            let dg = r
                .gamma
                .iter()
                .zip(&full.gamma)
                .map(|(a, b)| ((a - b) / b).abs())
                .fold(0.0, f64::max);
            // The design objective Σ c_i ‖·‖∞ by the independent H∞ norm: the smaller is the
            // better controller, whatever the LMI's margin did to its γ.
            let cost = |x: &YoulaResult| {
                x.verified
                    .iter()
                    .zip(o.iter())
                    .map(|(v, ob)| v * ob.coefficient)
                    .sum::<f64>()
            };
            let (cr, cf) = (cost(r), cost(&full));
            println!(
                "synthesis/{name} (n_Q = {nq}, full)  {b:.2} s  (reduced is {:.1}x faster; gamma \
                 reduced {:?} vs full {:?}, max rel diff {dg:.1e}; verified objective reduced \
                 {cr:.9} vs full {cf:.9}, rel {:.1e})",
                b / m,
                r.gamma,
                full.gamma,
                (cr - cf) / cf
            );
            if cr > cf * (1.0 + 1e-6) {
                eprintln!(
                    "synthesis bench: {name}: the reduced LMI's design is worse than the full \
                     one's ({cr} vs {cf})"
                );
                std::process::exit(1);
            }
        }
    }
}
