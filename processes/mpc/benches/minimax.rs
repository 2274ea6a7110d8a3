//! One MPC step of each formulation at N = 5, 10, 20 along the closed loop of the default
//! scenario (`stack_mpc::trajectory`: cruise, the left evasion at 2.5 s, 200 steps, run by the
//! controller measured): median and p99 of the solve time, mean iterations, and the ratio to the
//! nominal QP on Clarabel measured in the same run; also the median of the thread's CPU time
//! (CLOCK_THREAD_CPUTIME_ID), which a loaded machine's preemption does not inflate. The steps are solved in order, as in the
//! loop (the nominal QP's active set warm-starts from the previous step's solution).
//! Run: `cargo bench -p stack-mpc --bench minimax` (under `cargo test` it runs a few steps);
//! `cargo bench -p stack-mpc --bench minimax -- minimax-rt` runs only the rows whose name contains
//! the filter (the Clarabel baseline always runs, for the ratios). minimax-rt runs with the
//! widest build of the dense kernels the CPU has (AVX-512, AVX2 + FMA or portable), then again
//! with each narrower one (`dense::cap`).

use stack_config::Controller;
use stack_mpc::Solution;
use stack_mpc::planner::ControllerImpl;
use stack_mpc::trajectory::{Step, closed_loop};
use std::time::Instant;

struct Row {
    median: f64,
    /// Median thread CPU time.
    cpu: f64,
    p99: f64,
    iterations: f64,
}

fn measure(steps: &[Step], mut solve: impl FnMut(&Step) -> Solution) -> Row {
    let mut times = Vec::with_capacity(steps.len());
    let mut cpu = Vec::with_capacity(steps.len());
    let mut iterations = 0u64;
    for s in steps {
        let (t, c) = (Instant::now(), thread_cpu_s());
        let sol = solve(s);
        cpu.push(thread_cpu_s() - c);
        times.push(t.elapsed().as_secs_f64());
        iterations += sol.iterations as u64;
    }
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    let q = |p: f64| times[((p * times.len() as f64).ceil() as usize).clamp(1, times.len()) - 1];
    Row {
        median: q(0.5),
        cpu: cpu[(cpu.len() - 1) / 2],
        p99: q(0.99),
        iterations: iterations as f64 / steps.len() as f64,
    }
}

/// The calling thread's CPU time in seconds.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a pointer to a live timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn config(n: usize, c: Controller) -> stack_config::WheelchairConfig {
    let mut cfg = stack_config::default_wheelchair();
    cfg.mpc.horizon = n;
    cfg.mpc.controller = c;
    cfg
}

/// The controller `c` at horizon `n` on the default chair.
fn controller(n: usize, c: Controller) -> Result<ControllerImpl, stack_mpc::MpcError> {
    let cfg = config(n, c);
    ControllerImpl::new(&cfg.mpc, &cfg.model)
}

fn main() {
    // As every graph process does when it joins (`bench exact_memory` measures the difference).
    stack_shell::memory::keep_freed_memory();
    let quick = !std::env::args().any(|a| a == "--bench");
    let count = if quick { 4 } else { 200 };
    let filter = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .unwrap_or_default();
    let wanted = |name: &str| name.contains(filter.as_str());
    println!(
        "| formulation | N | median | p99 | median CPU | mean iterations | median / Clarabel QP | CPU / Clarabel QP CPU |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let print = |name: &str, n: usize, r: &Row, base: &Row| {
        println!(
            "| {name} | {n} | {:.4} ms | {:.4} ms | {:.4} ms | {:.1} | {:.2} | {:.2} |",
            r.median * 1e3,
            r.p99 * 1e3,
            r.cpu * 1e3,
            r.iterations,
            r.median / base.median,
            r.cpu / base.cpu
        );
    };
    for n in [5usize, 10, 20] {
        let seq = |c| -> Vec<Step> {
            closed_loop(&config(n, c), (0.12, 0.03), count)
                .expect("closed loop")
                .into_iter()
                .map(|(s, _)| s)
                .collect()
        };
        let (seq_nominal, seq_rt) = (seq(Controller::Nominal), seq(Controller::MinimaxRt));
        let ControllerImpl::Nominal(mut nominal) =
            controller(n, Controller::Nominal).expect("nominal")
        else {
            unreachable!()
        };
        let clarabel = measure(&seq_nominal, |s| {
            nominal.solve_clarabel(&s.x0, &s.refs).expect("clarabel")
        });
        print("nominal QP, Clarabel (baseline)", n, &clarabel, &clarabel);
        if wanted("nominal QP, active set warm") {
            let warm = measure(&seq_nominal, |s| nominal.solve(&s.x0, &s.refs).expect("qp"));
            print("nominal QP, active set warm", n, &warm, &clarabel);
        }
        let ControllerImpl::MinimaxRt(rt) = controller(n, Controller::MinimaxRt).expect("rt")
        else {
            unreachable!()
        };
        if wanted("minimax-rt, barrier Newton") {
            let r = measure(&seq_rt, |s| rt.solve(&s.x0, &s.refs).expect("minimax-rt"));
            print("minimax-rt, barrier Newton", n, &r, &clarabel);
            // The same solves with each narrower build of the dense kernels, for the ratios.
            use stack_mpc::dense::{Build, build, cap};
            let best = build();
            for narrower in [Build::Avx2, Build::Portable] {
                if narrower >= best {
                    continue;
                }
                cap(narrower);
                let p = measure(&seq_rt, |s| rt.solve(&s.x0, &s.refs).expect("minimax-rt"));
                cap(Build::Avx512);
                print(
                    &format!("minimax-rt, barrier Newton, {} kernels", narrower.name()),
                    n,
                    &p,
                    &clarabel,
                );
                println!(
                    "| minimax-rt {} kernels / {} | {n} | {:.3} | | {:.3} | | | |",
                    best.name(),
                    narrower.name(),
                    r.median / p.median,
                    r.cpu / p.cpu
                );
            }
        }
        // The reference formulation on Clarabel's PSD cone (side 8N + 1): seconds at N = 10; at
        // N = 20 (side 161) one solve takes minutes, so it is not run here.
        let side = 8 * n + 1;
        if n <= 10 && wanted("minimax-exact") {
            let mut exact = controller(n, Controller::MinimaxExact).expect("exact");
            let take = if quick {
                1
            } else if n == 10 {
                5
            } else {
                30
            };
            let picks: Vec<Step> = seq_rt
                .iter()
                .step_by(count / take)
                .take(take)
                .cloned()
                .collect();
            let ControllerImpl::MinimaxExact(exact) = &mut exact else {
                unreachable!()
            };
            let r = measure(&picks, |s| {
                exact.solve_clarabel(&s.x0, &s.refs).expect("exact")
            });
            print(
                &format!("minimax-exact, Clarabel PSD {side} x {side}"),
                n,
                &r,
                &clarabel,
            );
            // The specialised barrier method on the same problem, on the same steps and on
            // the whole closed loop; its ratio to the Clarabel path of this run.
            let ipm = measure(&picks, |s| {
                exact.solve_barrier(&s.x0, &s.refs).expect("exact barrier")
            });
            print(
                "minimax-exact, specialised barrier (same steps)",
                n,
                &ipm,
                &clarabel,
            );
            println!(
                "| minimax-exact barrier / Clarabel PSD | {n} | {:.4} | | | | | |",
                ipm.median / r.median
            );
            let all = measure(&seq_rt, |s| {
                exact.solve_barrier(&s.x0, &s.refs).expect("exact barrier")
            });
            print(
                "minimax-exact, specialised barrier (closed loop)",
                n,
                &all,
                &clarabel,
            );
        } else if wanted("minimax-exact") {
            println!(
                "| minimax-exact, Clarabel PSD {side} x {side} | {n} | not run (minutes per solve) | | | |"
            );
        }
    }
}
