//! One DAC output tick (m = 0, following a plan). Run: `cargo bench -p stack-dac --bench dac_tick`.

use criterion::{Criterion, criterion_group, criterion_main};
use stack_dac::converter::{Dac, Plan};

fn bench(c: &mut Criterion) {
    let cfg = stack_config::default_wheelchair();
    let mut dac = Dac::from_config(&cfg);
    dac.offer_plan(Plan {
        seq: 1,
        start_ns: 0,
        period_ns: 100_000_000,
        inputs: (0..10).map(|j| [j as f64, -(j as f64)]).collect(),
        references: vec![[1.0, 0.0]; 10],
    });
    let mut now = 0u64;
    c.bench_function("dac_tick m=0", |b| {
        b.iter(|| {
            now = (now + 1_000_000) % 900_000_000;
            dac.tick(std::hint::black_box(now), Some(([1.0, 0.1], now)), 1e-3)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
