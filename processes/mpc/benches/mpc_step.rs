//! Criterion medians of one MPC step along the closed loop of the default scenario (cruise, the
//! left evasion; `stack_mpc::trajectory`, run by the controller measured), each iteration the
//! next step of the sequence, so warm starts see what the loop gives them:
//! - the nominal QP by the active-set method, warm-started (the controller's path), and the same
//!   steps by Clarabel (the baseline, measured in the same run);
//! - minimax-rt (barrier Newton);
//! - references + QP (one whole nominal MPC step, as before).
//!
//! Run: `cargo bench -p stack-mpc --bench mpc_step`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_config::Controller;
use stack_mpc::planner::{BmiInput, ControllerImpl, Planner, PlannerSpec};
use stack_mpc::trajectory::{Step, closed_loop};

fn steps(n: usize, count: usize, c: Controller) -> Vec<Step> {
    let mut cfg = stack_config::default_wheelchair();
    cfg.mpc.horizon = n;
    cfg.mpc.controller = c;
    closed_loop(&cfg, (0.12, 0.03), count)
        .expect("closed loop")
        .into_iter()
        .map(|(s, _)| s)
        .collect()
}

fn controller(n: usize, c: Controller) -> ControllerImpl {
    let mut cfg = stack_config::default_wheelchair();
    cfg.mpc.horizon = n;
    cfg.mpc.controller = c;
    ControllerImpl::new(&cfg.mpc, &cfg.model).expect("controller")
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mpc_step");
    for n in [10usize, 20] {
        let seq = steps(n, 200, Controller::Nominal);
        let seq_rt = steps(n, 200, Controller::MinimaxRt);
        let mut k = 0usize;
        let mut next = move || {
            k = (k + 1) % 200;
            k
        };
        let ControllerImpl::Nominal(mut nominal) = controller(n, Controller::Nominal) else {
            unreachable!()
        };
        g.bench_function(format!("qp active-set warm N={n}"), |b| {
            b.iter(|| {
                let s = &seq[next()];
                nominal.solve(std::hint::black_box(&s.x0), &s.refs).unwrap()
            })
        });
        g.bench_function(format!("qp clarabel N={n}"), |b| {
            b.iter(|| {
                let s = &seq[next()];
                nominal
                    .solve_clarabel(std::hint::black_box(&s.x0), &s.refs)
                    .unwrap()
            })
        });
        let ControllerImpl::MinimaxRt(rt) = controller(n, Controller::MinimaxRt) else {
            unreachable!()
        };
        g.bench_function(format!("minimax-rt N={n}"), |b| {
            b.iter(|| {
                let s = &seq_rt[next()];
                rt.solve(std::hint::black_box(&s.x0), &s.refs).unwrap()
            })
        });
        // The default config runs minimax-rt; this one is the nominal QP's whole step.
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.controller = Controller::Nominal;
        cfg.mpc.horizon = n;
        let mut planner = Planner::new(&PlannerSpec::of(&cfg)).unwrap();
        let state = [0.8, 0.1, 3.0, 0.2, 0.05];
        let bmi = Some(BmiInput {
            class: 0,
            value: 0.0,
            no_signal: false,
            age_s: 0.0,
            fresh: false,
            stamp_ns: 0,
        });
        g.bench_function(format!("references+qp N={n}"), |b| {
            b.iter(|| planner.step(std::hint::black_box(&state), bmi))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
