//! One MPC step of each formulation at N = 5, 10, 20: median and p99 of the solve time, Newton /
//! interior-point iterations, and the ratio to the nominal QP measured in the same run.
//! Run: `cargo bench -p stack-mpc --bench minimax` (under `cargo test` it runs one repetition).

use stack_config::Controller;
use stack_mpc::planner::ControllerImpl;
use std::time::Instant;

fn measure(ctl: &mut ControllerImpl, refs: &[Vec<f64>], reps: usize) -> (f64, f64, u32) {
    let mut times = Vec::with_capacity(reps);
    let mut iterations = 0;
    for i in 0..reps {
        // Vary the state a little so no two solves are identical.
        let x0 = [0.5 + 0.001 * (i % 7) as f64, 0.05];
        let t = Instant::now();
        let s = ctl.solve(&x0, refs).expect("solve");
        times.push(t.elapsed().as_secs_f64());
        iterations = s.iterations;
    }
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((p * times.len() as f64).ceil() as usize).clamp(1, times.len()) - 1];
    (q(0.5), q(0.99), iterations)
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    println!("| formulation | N | median | p99 | iterations | median / nominal QP |");
    println!("|---|---|---|---|---|---|");
    for n in [5usize, 10, 20] {
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.horizon = n;
        let refs: Vec<Vec<f64>> = (0..n)
            .map(|j| vec![1.0, 0.3 * (0.2 * j as f64).sin()])
            .collect();
        let reps = if quick {
            1
        } else if n == 20 {
            60
        } else {
            300
        };
        cfg.mpc.controller = Controller::Nominal;
        let mut nominal = ControllerImpl::from_config(&cfg).expect("nominal");
        let (nom_med, nom_p99, nom_it) = measure(&mut nominal, &refs, reps.max(1) * 3);
        println!(
            "| nominal QP (Clarabel) | {n} | {:.3} ms | {:.3} ms | {nom_it} | 1 |",
            nom_med * 1e3,
            nom_p99 * 1e3
        );
        cfg.mpc.controller = Controller::MinimaxRt;
        let mut rt = ControllerImpl::from_config(&cfg).expect("minimax-rt");
        let (med, p99, it) = measure(&mut rt, &refs, reps);
        println!(
            "| minimax-rt (barrier Newton) | {n} | {:.3} ms | {:.3} ms | {it} | {:.0} |",
            med * 1e3,
            p99 * 1e3,
            med / nom_med
        );
        // The reference formulation on Clarabel's PSD cone (side 8N + 1): seconds at N = 10; at
        // N = 20 (side 161) one solve takes minutes, so it is not run here.
        let side = 8 * n + 1;
        if n <= 10 {
            cfg.mpc.controller = Controller::MinimaxExact;
            let mut exact = ControllerImpl::from_config(&cfg).expect("minimax-exact");
            let reps = if quick {
                1
            } else if n == 10 {
                5
            } else {
                30
            };
            let (med, p99, it) = measure(&mut exact, &refs, reps);
            println!(
                "| minimax-exact (Clarabel PSD {side} x {side}) | {n} | {:.3} ms | {:.3} ms | {it} | {:.0} |",
                med * 1e3,
                p99 * 1e3,
                med / nom_med
            );
        } else {
            println!(
                "| minimax-exact (Clarabel PSD {side} x {side}) | {n} | not run (minutes per solve) | | | |"
            );
        }
    }
}
