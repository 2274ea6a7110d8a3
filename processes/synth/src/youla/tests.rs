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

/// The Schur-reduced LMI is exact: at its optimum (n_Q = 2; the second solve, in the first one's coordinates, as
/// `synthesize_with` does) the LMI of youla.md as
/// written, evaluated at the same (X1, S, Z, Θ, γ), is positive definite; and with γ lowered by
/// 1e-4 (relative) it is not (the negative control: the point is at the optimum, so the full LMI
/// does bind there). Then, both solved to the end by `synthesize_with`, the reduced LMI's γ is its
/// design's H∞ norm to 1e-5 and that design is no worse than the full LMI's (whose γ sits above:
/// 5e-6 at n_Q = 10, 6e-5 at n_Q = 2, by its margin δ I on 88 rather than 46 + 12 + 30 rows).
#[test]
fn reduced_lmi_is_the_full_lmi_at_its_optimum() {
    let (lin, mpc) = setup();
    let objs = objectives();
    let nq = 2;
    let (mut splits, _) = prepared(&lin, &mpc, nq, &objs[..1]).unwrap();
    // The two solves of `synthesize_with`: the second in the first one's coordinates.
    let first = program(&splits, nq, &objs[..1], 1e-7, "faer", Formulation::Reduced);
    let x = first.0.solve(false).unwrap().x;
    let u = &first.2[0];
    splits[0] = splits[0]
        .transformed(&sqrt_pair(&u.x1.value(&x)).0, &sqrt_pair(&u.s.value(&x)).1)
        .unwrap();
    let (reduced, _, unknowns) =
        program(&splits, nq, &objs[..1], 1e-7, "faer", Formulation::Reduced);
    let (full, _, _) = program(&splits, nq, &objs[..1], 1e-7, "faer", Formulation::Full);
    assert_eq!(reduced.nvar, full.nvar, "the same variables");
    assert_eq!(
        reduced.lmis.iter().map(BlockLmi::side).collect::<Vec<_>>(),
        vec![12 + 14 + 2 + 2, 12, 14]
    );
    assert_eq!(full.lmis[0].side(), 2 * 12 + 2 * 14 + 2 + 2);
    let sol = reduced.solve(false).unwrap();
    assert_eq!(sol.status, "Solved");
    let min_rel = |x: &[f64]| {
        let e = full.lmis[0].value(x).symmetric_eigen().eigenvalues;
        e.min() / e.amax()
    };
    let at_opt = min_rel(&sol.x);
    eprintln!("full LMI's smallest eigenvalue / largest: {at_opt:e} at the reduced optimum");
    assert!(at_opt > 0.0, "full LMI at the reduced optimum: {at_opt:e}");
    let mut lower = sol.x.clone();
    lower[unknowns[0].gamma.value_index()] *= 1.0 - 1e-4;
    let below = min_rel(&lower);
    eprintln!("  {below:e} with gamma lowered by 1e-4");
    assert!(below < 0.0, "full LMI with gamma lowered: {below:e}");
    // Both formulations solved to the end (RMPC0; RMPC1 is the integration test's, against
    // cvxpy): the reduced one's certificate is tight and its design no worse by the H∞ norm.
    let r = synthesize_with(
        &lin,
        &mpc,
        nq,
        &objs[..1],
        false,
        "faer",
        Formulation::Reduced,
    )
    .unwrap();
    let f = synthesize_with(&lin, &mpc, nq, &objs[..1], false, "faer", Formulation::Full).unwrap();
    eprintln!(
        "gamma reduced {:?} ({}), full {:?} ({}); H-inf {:?} vs {:?}",
        r.gamma, r.status, f.gamma, f.status, r.verified, f.verified
    );
    let (g, h) = (r.gamma[0], r.verified[0]);
    assert!(
        (g - h).abs() <= 1e-5 * h,
        "reduced gamma {g} vs its H-inf norm {h}"
    );
    assert!(
        r.verified[0] <= f.verified[0] * (1.0 + 1e-6),
        "reduced {:?} vs full {:?}",
        r.verified,
        f.verified
    );
}

/// The re-centring of S: T' S T is the identity on the estimation error's block and has a unit
/// diagonal on the delay line's; T mixes no state of the delay line with another, so the
/// transformed A2 keeps the delay line's nonzeros (one per row of it), where the dense
/// S^{-1/2} (the negative control) fills them.
#[test]
fn s_recentring_is_block_diagonal_and_keeps_the_delay_line_sparse() {
    let (lin, mpc) = setup();
    let nq = 3;
    let sp = Split::new(&lin, &mpc, nq, &objectives()[0])
        .balanced(&mpc, &lin)
        .unwrap();
    let n2 = sp.a2.nrows();
    // A positive definite S with every entry coupled.
    let r = DMatrix::from_fn(n2, n2, |i, j| (((i * 5 + j * 11) % 13) as f64 - 6.0) / 13.0);
    let s = &r * r.transpose() + DMatrix::identity(n2, n2) * 0.5;
    let t = recentring_s(&s, NA);
    let c = t.transpose() * &s * &t;
    let eps = c.view((0, 0), (NA, NA));
    assert!((eps - DMatrix::identity(NA, NA)).amax() < 1e-9, "{eps}");
    for i in NA..n2 {
        assert!(
            (c[(i, i)] - 1.0).abs() < 1e-12,
            "x_Q diagonal {i}: {}",
            c[(i, i)]
        );
        for j in 0..n2 {
            if j != i {
                assert_eq!(t[(i, j)], 0.0, "T mixes x_Q state {i} with {j}");
            }
        }
    }
    let delay_nonzeros = |a2: &DMatrix<f64>| {
        let mut n = 0;
        for i in NA..n2 {
            for j in NA..n2 {
                n += (a2[(i, j)].abs() > 1e-12) as usize;
            }
        }
        n
    };
    let before = delay_nonzeros(&sp.a2);
    assert!(before <= n2 - NA, "{before}");
    let block = sp
        .transformed(&DMatrix::identity(sp.a1.nrows(), sp.a1.nrows()), &t)
        .unwrap();
    assert_eq!(delay_nonzeros(&block.a2), before);
    let dense = sp
        .transformed(
            &DMatrix::identity(sp.a1.nrows(), sp.a1.nrows()),
            &sqrt_pair(&s).1,
        )
        .unwrap();
    assert!(
        delay_nonzeros(&dense.a2) > 3 * before,
        "{}",
        delay_nonzeros(&dense.a2)
    );
}
