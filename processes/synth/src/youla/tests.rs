use super::*;
use crate::predictive::MpcWeights;
use stack_plant::arm::ArmParams;

pub(crate) fn setup() -> (Linearized, Mpc) {
    let lin = Linearized::new(&ArmParams::ASSUMED, [0.0, 0.0], 0.005).unwrap();
    let w = MpcWeights {
        n1: 8,
        n2: 58,
        nu: 14,
        q: vec![1., 1., 1., 1., 80., 30., 30., 30.],
        r: vec![1e-7, 1e-8],
        v_alpha: 1e5,
        v_eps: 1e-8,
        v_input: 1e4,
        w: vec![1e-6, 1e-6, 0.1, 0.1],
        reference_time_constant_s: 0.0,
    };
    let mpc = Mpc::design(&lin, &w).unwrap();
    (lin, mpc)
}

fn objectives() -> [Objective; 2] {
    [
        Objective {
            transfer: Transfer::Ub,
            weight: Weight { a: 0.95, k: 0.05 },
            coefficient: 1.0,
            scale: 1.0 / 160_000.0,
        },
        Objective {
            transfer: Transfer::Yb,
            weight: Weight { a: 0.9, k: 0.1 },
            coefficient: 50.0,
            scale: 1.0,
        },
    ]
}

/// The split closed loop (youla.md's coordinates) and the assembled controller in closed loop
/// with the plant are two constructions of the same transfer: equal frequency responses for a
/// random Θ, balanced or not.
#[test]
fn split_data_equal_the_assembled_closed_loop() {
    let (lin, mpc) = setup();
    let nq = 3;
    let random = DMatrix::from_fn(NU, NY * (nq + 1), |i, j| {
        500.0 * (((i * 7 + j * 3) % 11) as f64 - 5.0)
    });
    for theta in [DMatrix::zeros(NU, NY * (nq + 1)), random] {
        let q = fir_q(&theta, nq, lin.ts);
        let ctrl = mpc.controller(&lin, Some(&q));
        for obj in objectives() {
            let reference = obj.system(&lin, &ctrl);
            let raw = Split::new(&lin, &mpc, nq, &obj);
            for sp in [raw.clone(), raw.balanced(&mpc, &lin).unwrap()] {
                let g = sp.closed_loop(&theta, lin.ts);
                for w in [0.0, 3.0, 30.0, 80.0, 300.0, 600.0] {
                    let (a, b) = (g.response(w), reference.response(w));
                    let err = (&a - &b).norm() / b.norm().max(1.0);
                    assert!(err < 1e-8, "{:?} at {w}: {err}", obj.transfer);
                }
            }
        }
    }
}
