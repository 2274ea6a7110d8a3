use super::*;
use stack_golden::matrix as mat;
use stack_golden::minimax::{
    Model as GoldenModel, Rt as Golden, RtCase as Case, Xest as XestGolden,
};

fn golden() -> Golden {
    stack_golden::load("minimax_rt.json")
}

fn controller(g: &GoldenModel, c: &Case) -> MinimaxRt {
    built(g, c.N, &c.Pw, &c.Peta, None, c.umax)
}

/// The controller of the golden model `g` with horizon `n`, bounds P_w, P_eta (nested rows), the
/// optional state-estimate ellipsoid P_e and input bound `u_max`.
fn built(
    g: &GoldenModel,
    n: usize,
    p_w: &[Vec<f64>],
    p_eta: &[Vec<f64>],
    p_e: Option<&DMatrix<f64>>,
    u_max: f64,
) -> MinimaxRt {
    let (a, b, q, r) = (mat(&g.A), mat(&g.B), mat(&g.Q), mat(&g.R));
    let (p_w, p_eta) = (mat(p_w), mat(p_eta));
    let problem = Problem::new(&a, &b, &q, &r, n, &p_w, &p_eta);
    MinimaxRt::new(&problem, p_e, u_max, Settings::default()).unwrap()
}

/// The prediction maps equal the reference script's (built independently in numpy).
#[test]
fn problem_data_match_the_reference() {
    let g = golden();
    for c in &g.cases {
        let ctl = controller(&g.model, c);
        assert!(
            (&ctl.k - mat(&g.model.K)).amax() < 1e-9 * mat(&g.model.K).amax(),
            "K"
        );
        let p = ctl.prediction();
        assert!(
            (&p.g - mat(&c.G)).amax() < 1e-9 * mat(&c.G).amax(),
            "{}: G",
            c.label
        );
        assert!(
            (&p.ev - mat(&c.Ev)).amax() < 1e-9 * mat(&c.Ev).amax(),
            "{}: Ev",
            c.label
        );
        let e0 = p.e0(&c.x0, &c.r);
        let want = DVector::from_vec(c.e0.clone());
        assert!(
            (&e0 - &want).amax() < 1e-9 * want.amax().max(1.0),
            "{}: e0",
            c.label
        );
        let t: Vec<f64> = c.t.iter().flatten().copied().collect();
        for (i, (a, b)) in ctl.tightening.iter().zip(&t).enumerate() {
            assert!(
                (a - b).abs() < 1e-9 * b.abs().max(1e-3),
                "{}: t[{i}] {a} vs {b}",
                c.label
            );
        }
    }
}

/// gamma and the first input against cvxpy (Clarabel, SCS, CVXOPT; Newton-polished where the
/// script could) to 1e-5 relative, on every case (N = 5 and 10, active and inactive bounds).
#[test]
fn gamma_and_first_input_match_cvxpy() {
    let g = golden();
    let (mut n5, mut n10, mut active) = (0, 0, 0);
    for c in &g.cases {
        let ctl = controller(&g.model, c);
        let (s, _) = ctl.solve_detailed(&c.x0, &c.r).unwrap();
        let (gamma, u0) = match &c.polished {
            Some(p) => (p.gamma, p.u0.clone()),
            None => (c.gamma, c.u0.clone()),
        };
        assert!(
            (s.gamma - gamma).abs() <= 1e-5 * gamma.abs(),
            "{}: gamma {} vs {}",
            c.label,
            s.gamma,
            gamma
        );
        let u0_got = [s.u[0][0], s.u[0][1]];
        let scale = u0.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for i in 0..2 {
            // The un-polishable case is only known to the solvers' accuracy (~1e-3 in v).
            let tol = if c.polished.is_some() { 1e-5 } else { 2e-3 };
            assert!(
                (u0_got[i] - u0[i]).abs() <= tol * scale,
                "{}: u0[{i}] {} vs {}",
                c.label,
                u0_got[i],
                u0[i]
            );
        }
        n5 += (c.N == 5) as usize;
        n10 += (c.N == 10) as usize;
        active += c.any_active as usize;
    }
    assert!(
        n5 >= 5 && n10 >= 5 && active >= 4,
        "{n5} / {n10} / {active}"
    );
}

/// The returned gamma certifies the worst case: random admissible disturbances (inside and on the
/// ellipsoids) never realise a larger cost, and the robust input bound holds for them.
#[test]
fn certificate_holds_for_sampled_disturbances() {
    let g = golden();
    let mut lcg = stack_prng::Lcg::new(7u64);
    let mut rnd = || lcg.symmetric();
    for c in g.cases.iter().take(6) {
        let ctl = controller(&g.model, c);
        let (s, d) = ctl.solve_detailed(&c.x0, &c.r).unwrap();
        let p = ctl.prediction();
        let e = p.e0(&c.x0, &c.r) + &p.ev * &d.v;
        let unom = &p.ux * DVector::from_column_slice(&c.x0) + &p.uv * &d.v;
        let blocks: Vec<DMatrix<f64>> = (0..2 * c.N)
            .map(|i| if i < c.N { mat(&c.Pw) } else { mat(&c.Peta) })
            .collect();
        let mut worst: f64 = 0.0;
        for trial in 0..2000 {
            let mut dv = DVector::zeros(4 * c.N);
            for (b, pb) in blocks.iter().enumerate() {
                let z = nalgebra::Vector2::new(rnd(), rnd());
                let z = if trial % 2 == 0 {
                    z / z.norm().max(1e-12)
                } else {
                    z
                };
                // Map the unit disc into the ellipse z' P z <= 1.
                let l = pb.clone().cholesky().unwrap();
                let w = l
                    .l()
                    .transpose()
                    .solve_upper_triangular(&DVector::from_column_slice(z.as_slice()))
                    .unwrap();
                let w = if (w.transpose() * pb * &w)[(0, 0)] > 1.0 {
                    &w / (w.transpose() * pb * &w)[(0, 0)].sqrt()
                } else {
                    w
                };
                dv.rows_mut(2 * b, 2).copy_from(&w);
            }
            let cost = (&e + &p.g * &dv).norm_squared();
            worst = worst.max(cost / s.gamma);
            let u = &unom + &p.ud * &dv;
            assert!(
                u.amax() <= c.umax * (1.0 + 1e-9),
                "{}: robust input bound violated: {}",
                c.label,
                u.amax()
            );
        }
        assert!(worst <= 1.0 + 1e-9, "{}: realised/gamma = {worst}", c.label);
        assert!(
            worst > 0.5,
            "{}: the samples reach a sizeable part of the bound ({worst})",
            c.label
        );
    }
}

/// Seed 000 §7 option: with the state-estimate ellipsoid, gamma and u0 match the cvxpy reference
/// (tests/golden/minimax_rt_xest.json) to 1e-5; a negligible ellipsoid gives back minimax-rt's
/// gamma; and the ellipsoid only ever raises gamma.
#[test]
fn state_estimate_ellipsoid_matches_cvxpy() {
    let g: XestGolden = stack_golden::load("minimax_rt_xest.json");
    let (mut active, mut n10) = (0, 0);
    for c in &g.cases {
        let ctl = built(&g.model, c.N, &c.Pw, &c.Peta, Some(&mat(&c.Pe)), c.umax);
        let p = ctl.prediction();
        assert_eq!(p.g.ncols(), 4 * c.N + 2);
        assert!(
            (&p.g - mat(&c.G)).amax() < 1e-9 * mat(&c.G).amax(),
            "{}: G",
            c.label
        );
        let t: Vec<f64> = c.t.iter().flatten().copied().collect();
        for (x, y) in ctl.tightening.iter().zip(&t) {
            assert!(
                (x - y).abs() < 1e-9 * y.abs().max(1e-3),
                "{}: t {x} vs {y}",
                c.label
            );
        }
        let (s, _) = ctl.solve_detailed(&c.x0hat, &c.r).unwrap();
        assert!(
            (s.gamma - c.polished.gamma).abs() <= 1e-5 * c.polished.gamma,
            "{}: gamma {} vs {}",
            c.label,
            s.gamma,
            c.polished.gamma
        );
        let scale = c.polished.u0.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for i in 0..2 {
            assert!(
                (s.u[0][i] - c.polished.u0[i]).abs() <= 1e-5 * scale,
                "{}: u0[{i}] {} vs {}",
                c.label,
                s.u[0][i],
                c.polished.u0[i]
            );
        }
        let plain = built(&g.model, c.N, &c.Pw, &c.Peta, None, c.umax)
            .solve(&c.x0hat, &c.r)
            .unwrap();
        assert!(
            s.gamma >= plain.gamma * (1.0 - 1e-7),
            "{}: the ellipsoid cannot lower gamma",
            c.label
        );
        if let Some(cmp) = &c.compare_rt {
            assert!(
                (plain.gamma - cmp.gamma_rt_polished).abs() <= 1e-5 * cmp.gamma_rt_polished,
                "{}: rt gamma",
                c.label
            );
            assert!(
                (s.gamma - plain.gamma).abs() <= 1e-5 * plain.gamma,
                "{}: negligible ellipsoid",
                c.label
            );
        }
        active += c.any_active as usize;
        n10 += (c.N == 10) as usize;
    }
    assert!(active >= 2 && n10 >= 3);
}

/// A barrier run whose line search stalls far from the central path fails instead of reporting
/// the stall as centred: there the gap bound nu / t says nothing, and the run below (the cold
/// point, with a t whose bound nu / t already meets the stopping gap) would otherwise return a
/// certificate far above the optimum after two Newton steps (the negative control shows that
/// point's gamma).
#[test]
fn a_stalled_run_far_from_the_path_fails() {
    let g = golden();
    let c = &g.cases[0];
    let ctl = controller(&g.model, c);
    let k = ctl.step_data(&c.x0, &c.r);
    let nv = 2 * c.N;
    let mut w = Work::new(2 * ctl.nb, nv, k.e0.len(), ctl.nb + nv);
    // The certificate f at (tau, v) (f does not depend on t).
    let certificate = |w: &mut Work, tau: &DVector<f64>, v: &DVector<f64>| {
        ctl.value(&k, w, tau.as_slice(), v.as_slice(), 1.0)
            .unwrap()
            .f
    };
    let cold = ctl.cold_start(&k, &mut w).unwrap();
    let f0 = certificate(&mut w, &cold.tau, &cold.v);
    let far = Start {
        t: ctl.nu_barrier() / (0.1 * ctl.settings.rel_gap * f0),
        ..cold
    };
    // Negative control: the stalled point's certificate is far from the optimum.
    let gamma = c.polished.as_ref().map_or(c.gamma, |p| p.gamma);
    assert!(f0 > 1.5 * gamma, "{f0} vs {gamma}");
    if let Some(r) = ctl.barrier(&k, &mut w, far) {
        panic!(
            "returned gamma {} (optimum {gamma}) after {} Newton steps",
            certificate(&mut w, &r.tau, &r.v),
            r.newton
        );
    }
    // From the cold start itself the same run meets the optimum.
    let cold = ctl.cold_start(&k, &mut w).unwrap();
    let r = ctl.barrier(&k, &mut w, cold).unwrap();
    let f = certificate(&mut w, &r.tau, &r.v);
    assert!((f - gamma).abs() <= 1e-5 * gamma, "{f} vs {gamma}");
}
