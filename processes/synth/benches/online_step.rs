//! The online controller step of seed 001 (`stack_synth::controller::Stepper::step`) for controllers of
//! the sizes `stack synth` produces: LQG (10 states), MPC0 (14), RMPC-size (34: MPC0 with an FIR
//! Q of degree 10) and RMPC1r-size (18). Baseline in the same run: the same update with
//! allocating nalgebra matrix-vector products.
//!
//! `cargo bench -p stack-synth --bench online_step`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use stack_synth::balance::balanced_truncation;
use stack_synth::controller::{ControllerFile, Stepper};
use stack_synth::design::{controller_file, linearized, weights};
use stack_synth::lqg::Lqg;
use stack_synth::lti::Ss;
use stack_synth::predictive::{Mpc, fir_q};
use std::hint::black_box;

fn controllers() -> (ControllerFile, Vec<Ss>) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/flexible_arm.toml"
    );
    let Ok(stack_config::AnyConfig::FlexibleArm(cfg)) =
        stack_config::load_any(std::path::Path::new(path))
    else {
        panic!("{path}: not a flexible-arm config");
    };
    let lin = linearized(&cfg).unwrap();
    let (lw, mw) = weights(&cfg);
    let mpc = Mpc::design(&lin, &mw).unwrap();
    // A Q of the synthesised size (its values do not change the cost of a step).
    let theta = DMatrix::from_fn(2, 22, |i, j| {
        1e3 * (((3 * i + 5 * j) % 7) as f64 - 3.0) * 0.7f64.powi(j as i32 / 2)
    });
    let q = fir_q(&theta, 10, lin.ts);
    let (qr, _) = balanced_truncation(&q, 4).unwrap();
    let list = vec![
        ("lqg", Lqg::design(&lin, &lw).unwrap().controller(&lin)),
        ("mpc0", mpc.controller(&lin, None)),
        ("rmpc-size", mpc.controller(&lin, Some(&q))),
        ("rmpc1r-size", mpc.controller(&lin, Some(&qr))),
    ];
    let named: Vec<(&str, &str, &Ss)> = list.iter().map(|(n, s)| (*n, "", s)).collect();
    let file = controller_file(&lin, &named, serde_json::Value::Null);
    (file, list.into_iter().map(|(_, s)| s).collect())
}

fn bench(c: &mut Criterion) {
    let (file, systems) = controllers();
    let z = [0.001, 0.0012, 0.3, -0.2];
    let r = [0.1, -0.15];
    for (ctrl, ss) in file.controllers.iter().zip(&systems) {
        let mut s = Stepper::new(&file, ctrl).unwrap();
        let mut u = [0.0; 2];
        c.bench_function(
            &format!("online_step/{} ({} states)", ctrl.name, s.order()),
            |b| {
                b.iter(|| {
                    s.step(black_box(&z), black_box(&r), &mut u).unwrap();
                    black_box(u[0])
                })
            },
        );
        let mut x = DVector::zeros(ss.order());
        let input = DVector::from_column_slice(&[z[0], z[1], z[2], z[3], r[0], r[1]]);
        c.bench_function(
            &format!("online_step_baseline_nalgebra/{}", ctrl.name),
            |b| {
                b.iter(|| {
                    let u = &ss.c * &x + &ss.d * black_box(&input);
                    x = &ss.a * &x + &ss.b * &input;
                    black_box(u[0])
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
