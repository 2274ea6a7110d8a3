//! The guard's cost per 1 kHz tick (target <= 5 us): the stopping-path check against a scan of
//! the default sensor with an obstacle ahead (the worst case: many echoes within reach), and
//! the pass-through of a disabled guard as the baseline in the same run.
//! Run: `cargo bench -p stack-guard --bench guard_tick`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_config::Obstacle;
use stack_guard::Guard;
use stack_plant::sensor::RangeSensor;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cfg = stack_config::default_wheelchair();
    let coeffs = cfg.model.coefficients();
    let mut sensor = RangeSensor::new(cfg.plant.range_sensor);
    let o = [Obstacle {
        x_m: 2.0,
        y_m: 0.3,
        radius_m: 0.4,
        appear_at_s: 0.0,
        intent: Default::default(),
    }];
    let scan = sensor.scan(&o, [0.0, 0.0, 0.0], 0.0, 0).unwrap();
    let mut g = Guard::new(
        cfg.guard,
        coeffs,
        cfg.plant.chair_radius_m,
        cfg.mpc.u_max_nm,
    );
    g.observe(&scan);
    let mut group = c.benchmark_group("guard tick");
    group.bench_function(
        "stopping-path check, obstacle 1.25 m ahead, 271-beam scan",
        |b| b.iter(|| black_box(g.clearance(black_box(1.0), 0.1, [6.0, 5.0], 0.085, true))),
    );
    let mut off = cfg.guard;
    off.enabled = false;
    let mut pass = Guard::new(off, coeffs, cfg.plant.chair_radius_m, cfg.mpc.u_max_nm);
    group.bench_function("baseline: disabled guard (pass-through)", |b| {
        b.iter(|| black_box(pass.check(black_box(1_000_000), 1.0, 0.1, [6.0, 5.0])))
    });
    group.bench_function("one scan observed (echo points within reach)", |b| {
        b.iter(|| g.observe(black_box(&scan)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
