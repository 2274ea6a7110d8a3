//! The adaptive DAC's costs: one order selection per MPC interval (steps 1-6 over m = 0, 1, 2),
//! one output tick inside an interval for each order, and one tick of the whole converter.
//! Run: `cargo bench -p stack-dac --bench dac_tick`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_dac::converter::{Dac, Plan, PlanContract};
use stack_dac::sampling::interpolate;
use stack_dac::selection::Selector;
use stack_model::linear::wheelchair_zoh;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cfg = stack_config::default_wheelchair();
    let model = wheelchair_zoh(&cfg.model, cfg.mpc_period_s() / cfg.dac.sections as f64);
    let selector = Selector::new(
        &model,
        &cfg.mpc.q,
        &cfg.mpc.r,
        cfg.mpc.u_max_nm,
        cfg.dac.sections,
        &[0, 1, 2],
    );
    let windows = [[1.0, 2.5, 3.0, 2.0], [-1.0, 0.5, 0.7, 0.2]];
    c.bench_function("dac selection per interval (m = 0, 1, 2, d = 5)", |b| {
        b.iter(|| {
            selector.select(
                |_| black_box(windows),
                black_box(&[0.8, 0.1]),
                black_box(&[1.0, 0.2]),
            )
        })
    });
    for m in [0u8, 1, 2] {
        let mut a = 0.0;
        c.bench_function(&format!("dac interpolant per tick m = {m}"), |b| {
            b.iter(|| {
                a = (a + 0.01) % 1.0;
                [
                    interpolate(m, black_box(&windows[0]), a),
                    interpolate(m, black_box(&windows[1]), a),
                ]
            })
        });
    }
    let mut dac = Dac::new(&cfg.dac, &cfg.model, &PlanContract::of(&cfg.mpc));
    dac.offer_plan(Plan {
        seq: 1,
        start_ns: 0,
        period_ns: 100_000_000,
        inputs: (0..10).map(|j| [j as f64, -(j as f64)]).collect(),
        references: vec![[1.0, 0.0]; 10],
    });
    let mut now = 0u64;
    c.bench_function(
        "dac converter tick (orders [0, 1, 2], selection amortised)",
        |b| {
            b.iter(|| {
                now = (now + 1_000_000) % 900_000_000;
                dac.tick(black_box(now), Some(([1.0, 0.1], now)), 1e-3)
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
