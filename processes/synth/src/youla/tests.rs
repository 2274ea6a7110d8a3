use super::*;

pub(crate) fn setup() -> (Linearized, Mpc) {
    let cfg = crate::design::shipped_config();
    let lin = crate::design::linearized(&cfg).unwrap();
    let mpc = Mpc::design(&lin, &crate::design::weights(&cfg).1).unwrap();
    (lin, mpc)
}

fn objectives() -> [Objective; 2] {
    crate::design::objectives(&crate::design::shipped_config())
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
