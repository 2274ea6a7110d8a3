//! The robustification end to end on the assumed robot, at a small n_Q so the test is quick:
//! every γ of the LMI is checked against the independently computed H∞ norm, and the Youla
//! parameter leaves the nominal set-point response unchanged.

use stack_synth::balance::{balanced_truncation, hankel_singular_values};
use stack_synth::closed_loop::{Transfer, closed_loop};
use stack_synth::design;
use stack_synth::lti::{Ss, hinf_norm};
use stack_synth::model::Linearized;
use stack_synth::predictive::Mpc;
use stack_synth::youla::{Objective, synthesize};

fn setup() -> (Linearized, Mpc, [Objective; 2]) {
    let cfg = design::shipped_config();
    let lin = design::linearized(&cfg).unwrap();
    let mpc = Mpc::design(&lin, &design::weights(&cfg).1).unwrap();
    (lin, mpc, design::objectives(&cfg))
}

fn step(g: &Ss, n: usize) -> Vec<f64> {
    let mut x = nalgebra::DVector::zeros(g.order());
    let r = nalgebra::DVector::from_column_slice(&[0.1, -0.15]);
    (0..n)
        .map(|_| {
            let y = &g.c * &x + &g.d * &r;
            x = &g.a * &x + &g.b * &r;
            y[0]
        })
        .collect()
}

#[test]
fn lmi_gamma_equals_the_independent_hinf_norm_and_improves_on_mpc0() {
    let (lin, mpc, objs) = setup();
    let mpc0 = mpc.controller(&lin, None);
    let base: Vec<f64> = objs
        .iter()
        .map(|o| hinf_norm(&o.system(&lin, &mpc0)).unwrap().0)
        .collect();
    let nq = 3;
    let r0 = synthesize(&lin, &mpc, nq, &objs[..1], false).unwrap();
    let r1 = synthesize(&lin, &mpc, nq, &objs, false).unwrap();
    for r in [&r0, &r1] {
        for (g, h) in r.gamma.iter().zip(&r.verified) {
            assert!(
                (g - h).abs() <= 2e-3 * h,
                "LMI gamma {g} vs H-inf {h} ({})",
                r.status
            );
        }
    }
    // The optimum against cvxpy (Clarabel and SCS, its own derivation of the closed loop:
    // tools/reference/make_youla_golden.py), by verified norms (Θ itself is not unique).
    let g = stack_golden::json("arm_youla.json");
    assert_eq!(g["nq"].as_u64(), Some(nq as u64));
    let mpc0_ref = g["mpc0"]["wu_tub"].as_f64().unwrap();
    assert!(
        (base[0] - mpc0_ref).abs() < 1e-6 * mpc0_ref,
        "MPC0 {} vs {mpc0_ref}",
        base[0]
    );
    let r0_ref = g["rmpc0"]["objective_verified"].as_f64().unwrap();
    assert!(
        (r0.verified[0] - r0_ref).abs() < 1e-4 * r0_ref,
        "RMPC0 {} vs cvxpy {r0_ref}",
        r0.verified[0]
    );
    let r1_ref = g["rmpc1"]["objective_verified"].as_f64().unwrap();
    let r1_obj = r1.verified[0] + 50.0 * r1.verified[1];
    assert!(
        (r1_obj - r1_ref).abs() < 1e-4 * r1_ref,
        "RMPC1 {r1_obj} vs cvxpy {r1_ref}"
    );
    // RMPC0 cuts ||W_u T_ub|| below MPC0's (Q = 0 is feasible); RMPC1 trades it for T_yb.
    assert!(
        r0.verified[0] < 0.5 * base[0],
        "{:?} vs {base:?}",
        r0.verified
    );
    assert!(r1.verified[0] >= r0.verified[0] * (1.0 - 2e-3));
    assert!(
        r1.verified[0] < base[0] && r1.verified[1] < base[1],
        "{:?} vs {base:?}",
        r1.verified
    );
    assert_eq!(
        r0.variables,
        2 * 2 * (nq + 1) + 78 + (10 + 2 * nq) * (11 + 2 * nq) / 2 + 12 * (10 + 2 * nq) + 1
    );
    // Youla: the set-point response (b = 0) is that of MPC0.
    let rmpc1 = mpc.controller(&lin, Some(&r1.q));
    let (a, b) = (
        step(&closed_loop(&lin, &mpc0, Transfer::Yr), 400),
        step(&closed_loop(&lin, &rmpc1, Transfer::Yr), 400),
    );
    let err = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "set-point response changed by {err}");
    // Balanced truncation of the Q found: the error is within twice the discarded Hankel values.
    let (qr, hsv) = balanced_truncation(&r1.q, 2).unwrap();
    let diff = Ss {
        a: {
            let (n, m) = (r1.q.order(), qr.order());
            let mut a = nalgebra::DMatrix::zeros(n + m, n + m);
            a.view_mut((0, 0), (n, n)).copy_from(&r1.q.a);
            a.view_mut((n, n), (m, m)).copy_from(&qr.a);
            a
        },
        b: {
            let mut b = nalgebra::DMatrix::zeros(r1.q.order() + qr.order(), 2);
            b.view_mut((0, 0), (r1.q.order(), 2)).copy_from(&r1.q.b);
            b.view_mut((r1.q.order(), 0), (qr.order(), 2))
                .copy_from(&qr.b);
            b
        },
        c: {
            let mut c = nalgebra::DMatrix::zeros(2, r1.q.order() + qr.order());
            c.view_mut((0, 0), (2, r1.q.order())).copy_from(&r1.q.c);
            c.view_mut((0, r1.q.order()), (2, qr.order()))
                .copy_from(&(-&qr.c));
            c
        },
        d: &r1.q.d - &qr.d,
        dt: lin.ts,
    };
    let bound = 2.0 * hsv[2..].iter().sum::<f64>();
    let err = hinf_norm(&diff).unwrap().0;
    assert!(
        err <= bound * (1.0 + 1e-6),
        "truncation error {err} > bound {bound}"
    );
    let hr = hankel_singular_values(&qr).unwrap();
    assert!((hr[0] - hsv[0]).abs() < 0.05 * hsv[0]);
}
