//! One nominal MPC step (references + QP solve) at N = 10 and N = 20, and the QP solve alone.
//! Run: `cargo bench -p stack-mpc --bench mpc_step`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_mpc::planner::{BmiInput, ControllerImpl, Planner};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("nominal_mpc_step");
    for n in [10usize, 20] {
        // The default config runs minimax-rt; this bench is the nominal QP's.
        let mut cfg = stack_config::default_wheelchair();
        cfg.mpc.controller = stack_config::Controller::Nominal;
        cfg.mpc.horizon = n;
        let mut planner = Planner::from_config(&cfg).unwrap();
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
        let mut ctrl = ControllerImpl::from_config(&cfg).unwrap();
        let refs = vec![vec![1.0, 0.3]; n];
        g.bench_function(format!("qp N={n}"), |b| {
            b.iter(|| {
                ctrl.solve(std::hint::black_box(&[0.8, 0.1]), &refs)
                    .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
