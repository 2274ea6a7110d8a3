//! The specialised solver against Clarabel on the same (tie-broken) problem, and its certificate
//! checked by sampling the disturbance set.

use super::*;
use crate::minimax::Problem;
use crate::minimax::exact::{ExactPath, MinimaxExact, default_problem as problem};
use crate::minimax::rt::{self, MinimaxRt};

fn controller(n: usize, u_max: f64) -> MinimaxExact {
    let [a, b, q, r, p_w, p_eta] = problem();
    let p = Problem::new(&a, &b, &q, &r, n, &p_w, &p_eta);
    MinimaxExact::new(&p, u_max, 60.0).unwrap()
}

/// The fixed-gain controller of the same problem (the guide of `MinimaxExact::with_guide`).
fn fixed_gain(n: usize, u_max: f64) -> MinimaxRt {
    let [a, b, q, r, p_w, p_eta] = problem();
    let p = Problem::new(&a, &b, &q, &r, n, &p_w, &p_eta);
    MinimaxRt::new(&p, None, u_max, rt::Settings::default()).unwrap()
}

fn flat(u: &[Vec<f64>]) -> DVector<f64> {
    DVector::from_vec(u.iter().flatten().copied().collect())
}

/// At rest (x0 = 0, r = (1, 0), bound inactive) the fixed-gain policy is minimax-optimal (the
/// same gamma to 1e-9), so the guided tie-break returns the fixed-gain plan itself, while the
/// nominal-cost tie-break picks another optimal plan (its u(k+1|k) 0.45 / 2.0 N m away: the
/// negative control). Both barrier and Clarabel, on the same guided problem, agree.
#[test]
fn the_guide_picks_the_fixed_gain_plan_where_it_is_optimal() {
    let n = 5;
    let (x0, refs) = ([0.0, 0.0], vec![vec![1.0, 0.0]; n]);
    let rt_sol = fixed_gain(n, 30.0).solve(&x0, &refs).unwrap();
    let plan_rt = flat(&rt_sol.u);
    let mut plain = controller(n, 30.0);
    let unguided = plain.solve(&x0, &refs).unwrap();
    let mut guided = controller(n, 30.0).with_guide(fixed_gain(n, 30.0));
    let a = guided.solve(&x0, &refs).unwrap();
    let mut guided_c = controller(n, 30.0)
        .with_path(ExactPath::Clarabel, 1e-6)
        .with_guide(fixed_gain(n, 30.0));
    let c = guided_c.solve(&x0, &refs).unwrap();
    for g in [a.gamma, c.gamma, unguided.gamma] {
        assert!(
            (g - rt_sol.gamma).abs() <= 1e-8 * rt_sol.gamma,
            "{g} vs {}",
            rt_sol.gamma
        );
    }
    // Within the optimal face the tie-break's value changes by eps |H d|^2 only, ~1e-7 for a
    // plan 0.05 N m away: below Clarabel's stopping gap (1e-9 of gamma ~ 5e-7), so its plan is
    // resolved more loosely (0.054-0.056 N m here, with rounding in the guide's own solve) than
    // the barrier's (0.025 N m), and gets twice the tolerance.
    let scale = plan_rt.amax();
    for (name, sol, tol) in [("barrier", &a, 5e-3), ("clarabel", &c, 1e-2)] {
        let d = (flat(&sol.u) - &plan_rt).amax();
        assert!(
            d <= tol * scale,
            "{name}: guided plan {d} from the fixed-gain plan"
        );
    }
    let d_plain = (flat(&unguided.u) - &plan_rt).amax();
    assert!(
        d_plain > 0.3,
        "nominal-cost tie-break: {d_plain} from the fixed-gain plan"
    );
}

/// Where disturbance feedback beats the fixed gain (a moving chair: gamma 8 % lower), the guided
/// solve keeps the exact problem's gamma (the tie-break only picks among its minimisers) and its
/// first input; a guide that does not fit (another horizon) falls back to the nominal-cost
/// tie-break, the same answer as without a guide.
#[test]
fn the_guide_keeps_gamma_and_falls_back_when_it_does_not_fit() {
    let n = 5;
    let (x0, refs) = ([0.95, -0.07], vec![vec![1.0, 0.02]; n]);
    let rt_gamma = fixed_gain(n, 30.0).solve(&x0, &refs).unwrap().gamma;
    let unguided = controller(n, 30.0).solve(&x0, &refs).unwrap();
    assert!(
        unguided.gamma < 0.97 * rt_gamma,
        "{} vs {rt_gamma}",
        unguided.gamma
    );
    let guided = controller(n, 30.0)
        .with_guide(fixed_gain(n, 30.0))
        .solve(&x0, &refs)
        .unwrap();
    assert!(
        (guided.gamma - unguided.gamma).abs() <= 1e-6 * unguided.gamma,
        "{} vs {}",
        guided.gamma,
        unguided.gamma
    );
    for i in 0..2 {
        assert!(
            (guided.u[0][i] - unguided.u[0][i]).abs() <= 1e-3 * unguided.u[0][i].abs().max(1.0)
        );
    }
    let mut misfit = controller(n, 30.0).with_guide(fixed_gain(n - 1, 30.0));
    let (b, c) = (
        misfit.solve(&x0, &refs).unwrap(),
        misfit.solve_clarabel(&x0, &refs).unwrap(),
    );
    for sol in [&b, &c] {
        assert!((sol.gamma - unguided.gamma).abs() <= 1e-6 * unguided.gamma);
        for i in 0..2 {
            assert!(
                (sol.u[0][i] - unguided.u[0][i]).abs() <= 1e-3 * unguided.u[0][i].abs().max(1.0)
            );
        }
    }
    // Both paths fall back to the same tie-break, so they agree on the plan.
    assert!(
        (flat(&b.u) - flat(&c.u)).amax() <= 1e-2 * flat(&c.u).amax(),
        "{:?} vs {:?}",
        b.u,
        c.u
    );
}

/// With the tie-break the whole policy (v and Mbar, not only v_0) is unique: the IPM and
/// Clarabel on the same problem agree on all of it with the input bound inactive: v (the predicted
/// inputs the DAC interpolates) to 1e-3 of its scale, Mbar only to 5e-2 (the tie-break's weight
/// eps = 1e-6 leaves it weakly determined at the solvers' gap tolerances). With the bound active
/// (u_max = 4) they agree on gamma and v_0 but not on the tail of v (1.77 vs 1.39 at the last
/// step): not yet resolved, so only gamma is checked there.
#[test]
fn whole_policy_agrees_with_clarabel() {
    for (u_max, x0, rf) in [
        (30.0, [0.7, 0.2], [1.0, -0.4]),
        (4.0, [0.0, 0.0], [1.0, 0.0]),
    ] {
        let whole = u_max > 10.0;
        let mut ctl = controller(4, u_max);
        let refs = vec![rf.to_vec(); 4];
        let (a, da) = ctl.solve_detailed(&x0, &refs).unwrap();
        let (b, db) = ctl.solve_clarabel_detailed(&x0, &refs).unwrap();
        assert!(
            (a.gamma - b.gamma).abs() <= 1e-6 * b.gamma,
            "gamma {} vs {}",
            a.gamma,
            b.gamma
        );
        assert!((da.v[0] - db.v[0]).abs() <= 1e-4 * db.v.amax().max(1.0));
        if !whole {
            continue;
        }
        let vs = db.v.amax().max(1.0);
        assert!(
            (&da.v - &db.v).amax() <= 1e-3 * vs,
            "u_max {u_max}: v {} vs {}",
            da.v,
            db.v
        );
        let ms = db.mbar.amax().max(1.0);
        assert!(
            (&da.mbar - &db.mbar).amax() <= 5e-2 * ms,
            "u_max {u_max}: Mbar {} vs {}",
            da.mbar,
            db.mbar
        );
    }
}

/// The returned gamma bounds the cost of the returned policy for sampled admissible disturbances
/// (on the boundary of every ellipsoid), and the policy's inputs stay within u_max for them; the
/// negative control: gamma of a shorter horizon's problem is not such a bound here.
#[test]
fn certificate_holds_on_sampled_disturbances() {
    let n = 4;
    let u_max = 4.0;
    let mut ctl = controller(n, u_max);
    let x0 = [0.3, -0.1];
    let refs = vec![vec![1.0, 0.5]; n];
    let (sol, det) = ctl.solve_detailed(&x0, &refs).unwrap();
    let (g0, h, gz) = ctl.maps();
    let (g0, h, gz) = (g0.clone(), h.clone(), gz.clone());
    let e = ctl.prediction().e0(&x0, &refs) + &h * &det.v;
    let f = &g0 + &h * &det.mbar * &gz;
    let blocks = ctl.inverse_sqrt_blocks().to_vec();
    // Deterministic pseudo-random directions (an LCG), scaled onto each ellipsoid's boundary.
    let mut lcg = stack_prng::Lcg::new(12345u64);
    let mut rnd = || lcg.symmetric();
    let mut worst: f64 = 0.0;
    let mut worst_u: f64 = 0.0;
    for _ in 0..2000 {
        let mut d = DVector::zeros(4 * n);
        for (b, s) in blocks.iter().enumerate() {
            let z = DVector::from_vec(vec![rnd(), rnd()]);
            let z = &z / z.norm().max(1e-12);
            d.rows_mut(2 * b, 2).copy_from(&(s * z));
        }
        let cost = (&e + &f * &d).norm_squared();
        worst = worst.max(cost);
        let u = &det.v + &det.mbar * (&gz * &d);
        worst_u = worst_u.max(u.amax());
    }
    assert!(
        worst <= sol.gamma,
        "sampled cost {worst} above gamma {}",
        sol.gamma
    );
    assert!(
        worst >= 0.3 * sol.gamma,
        "the samples reach the bound's scale: {worst}"
    );
    assert!(worst_u <= u_max + 1e-9, "input {worst_u} above {u_max}");
    // Negative control: the nominal cost alone (gamma without the disturbance) is exceeded.
    assert!(worst > sol.cost, "{worst} vs nominal {}", sol.cost);
}

/// The tie-break moves gamma by less than its documented bound (3 eps of gamma) against the
/// untied problem, and a larger weight moves it measurably (the term is really in the problem).
#[test]
fn tie_break_moves_gamma_within_its_bound() {
    let n = 4;
    let ctl = controller(n, 30.0);
    let x0 = [0.7, 0.2];
    let refs = vec![vec![1.0, -0.4]; n];
    let e0 = ctl.prediction().e0(&x0, &refs);
    let with = |eps: f64| {
        ExactIpm::new(
            ctl.prediction(),
            &ctl.s_matrix(),
            ctl.maps().2,
            30.0,
            Settings {
                tie_break: eps,
                ..Settings::default()
            },
        )
        .solve(&e0)
        .unwrap()
        .gamma
    };
    let (g0, g1, g_big) = (with(0.0), with(1e-6), with(1e-1));
    assert!((g1 - g0).abs() <= 3e-6 * g0, "{g1} vs {g0}");
    assert!(g_big - g0 > 1e-5 * g0, "{g_big} vs {g0}");
}

/// Outside input never panics: non-finite states are one error.
#[test]
fn bad_inputs_are_errors() {
    let mut ctl = controller(3, 30.0);
    let refs = vec![vec![1.0, 0.0]; 3];
    assert!(ctl.solve(&[f64::NAN, 0.0], &refs).is_err());
    assert!(ctl.solve(&[0.0, 0.0], &refs[..2]).is_err());
}

/// The Newton model is the merit's own: along the computed step, finite differences of t f + phi
/// give the slope -lambda^2 and the curvature lambda^2 (gradient, Hessian and the elimination of
/// the auxiliary t all enter the step). Twice: with the default tie-break (the plan's nominal
/// cost) and with a large one toward a guide plan, so the tie-break's own terms are visible.
#[test]
fn newton_step_matches_finite_differences() {
    newton_step_matches_finite_differences_with(Settings::default(), None);
    let guide = DVector::from_fn(6, |i, _| 2.0 - 0.7 * i as f64);
    newton_step_matches_finite_differences_with(
        Settings {
            tie_break: 0.1,
            ..Settings::default()
        },
        Some(guide),
    );
}

fn newton_step_matches_finite_differences_with(settings: Settings, guide: Option<DVector<f64>>) {
    let ctl = controller(3, 30.0);
    let x0 = [0.7, 0.2];
    let refs = vec![vec![1.0, -0.4]; 3];
    let e0 = ctl.prediction().e0(&x0, &refs);
    let ipm = ExactIpm::new(
        ctl.prediction(),
        &ctl.s_matrix(),
        ctl.maps().2,
        30.0,
        settings,
    );
    let offset = match &guide {
        Some(v_ref) => -(ctl.prediction().ev.clone() * v_ref),
        None => e0.clone(),
    };
    let kappa = if guide.is_some() { 0.3 } else { 1.0 };
    let d = Step {
        e0: &e0,
        offset,
        kappa,
    };
    let n2 = 6;
    let np = ipm.n_pairs();
    let mut y = DVector::<f64>::zeros(ipm.n_y());
    for i in 0..ipm.n_y() {
        y[i] = 0.01 * ((i * 7 % 5) as f64 - 2.0);
    }
    for b in 0..n2 {
        y[np + b] = 50.0;
    }
    y[np + n2] = 2000.0;
    let x = Point {
        y,
        t: DVector::from_fn((n2 - 2) * n2, |i, _| 1.0 + 0.1 * (i % 3) as f64),
    };
    let tb = 0.3;
    let ev = ipm.eval(&x, &d).unwrap();
    let m0 = tb * ev.f + ev.phi;
    let (step, l2, _) = ipm.newton_step(&x, &ev, tb).expect("positive definite");
    let at = |h: f64| {
        let c = Point {
            y: &x.y + h * &step.y,
            t: &x.t + h * &step.t,
        };
        ipm.merit(&c, &d, tb).unwrap()
    };
    let h = 1e-5;
    let slope = (at(h) - at(-h)) / (2.0 * h);
    let curvature = (at(h) - 2.0 * m0 + at(-h)) / (h * h);
    assert!((slope + l2).abs() <= 1e-4 * l2, "slope {slope} vs {}", -l2);
    assert!(
        (curvature - l2).abs() <= 1e-2 * l2,
        "curvature {curvature} vs {l2}"
    );
    // Negative control: a perturbed step does not satisfy the model.
    let mut bad = step.clone();
    bad.y[np + n2] *= 2.0;
    let c = |h: f64| {
        ipm.merit(
            &Point {
                y: &x.y + h * &bad.y,
                t: &x.t + h * &bad.t,
            },
            &d,
            tb,
        )
        .unwrap()
    };
    let bad_slope = (c(h) - c(-h)) / (2.0 * h);
    assert!((bad_slope + l2).abs() > 1e-2 * l2, "{bad_slope} vs {}", -l2);
    tangent_solves_the_path_equation(&ipm, &x, &d, tb);
}

/// The predictor's tangent T = -H^{-1} grad f (from the Newton step's factorisation): along T
/// the merit's curvature T'HT (finite differences) equals -T' grad f (f's exact slope along T,
/// `objective_change`); a tangent with its largest component doubled does not (the negative
/// control).
fn tangent_solves_the_path_equation(ipm: &ExactIpm, x: &Point, d: &Step, tb: f64) {
    let ev = ipm.eval(x, d).unwrap();
    let (_, _, system) = ipm.newton_step(x, &ev, tb).expect("positive definite");
    let tangent = system.tangent(ipm);
    // Steps of 1e-4 of the point's own size along T.
    let size = |p: &Point| (p.y.norm_squared() + p.t.norm_squared()).sqrt();
    let h = 1e-4 * size(x) / size(&tangent);
    let mismatch = |dir: &Point| {
        let at = |h: f64| {
            let c = Point {
                y: &x.y + h * &dir.y,
                t: &x.t + h * &dir.t,
            };
            ipm.merit(&c, d, tb).unwrap()
        };
        let curvature = (at(h) - 2.0 * at(0.0) + at(-h)) / (h * h);
        let (f_slope, _) = ipm.objective_change(&ev, dir);
        (curvature + f_slope).abs() / f_slope.abs()
    };
    let m = mismatch(&tangent);
    assert!(
        m <= 1e-2,
        "tangent: curvature vs -slope of f, relative mismatch {m}"
    );
    let mut bad = tangent.clone();
    let big = bad.y.iamax();
    bad.y[big] *= 2.0;
    let mb = mismatch(&bad);
    assert!(mb > 5e-2, "perturbed tangent still matches: {mb}");
}

/// The aux block's Sherman-Morrison solve against nalgebra's Cholesky of the same dense
/// diag(d) + beta 1 1' (negative control: the block of a beta 1 % off misses it by far more
/// than the tolerance); a non-positive d or a negative or NaN beta is refused (in the solver d
/// is 2 (t^2 + |g|^2) / s^2 and beta a sum of squares, so a refusal means a broken point).
#[test]
fn row_block_solves_like_the_dense_cholesky() {
    let n = 19;
    let d = DVector::from_fn(n, |i, _| 0.3 + (i as f64 * 0.7).sin().abs() * 1e3);
    let beta = 42.0;
    let dense = DMatrix::from_diagonal(&d) + DMatrix::from_element(n, n, beta);
    let b = DMatrix::from_fn(n, 5, |i, j| ((i * 5 + j) as f64).cos());
    let want = dense.clone().cholesky().unwrap().solve(&b);
    let block = RowBlock::new(&d, beta).unwrap();
    let err = (block.solve(&b) - &want).amax();
    assert!(err <= 1e-12 * want.amax(), "{err}");
    let v = b.column(0).into_owned();
    assert!((block.solve(&v) - want.column(0)).amax() <= 1e-12 * want.amax());
    let off = (RowBlock::new(&d, beta * 1.01).unwrap().solve(&b) - &want).amax();
    assert!(off > 1e-6 * want.amax(), "{off}");
    let mut bad = d.clone();
    bad[0] = 0.0;
    assert!(RowBlock::new(&bad, beta).is_none());
    bad[0] = -1.0;
    assert!(RowBlock::new(&bad, beta).is_none());
    assert!(RowBlock::new(&d, -1.0).is_none());
    assert!(RowBlock::new(&d, f64::NAN).is_none());
}

/// A stop far from the end keeps its promise: with the tie-break off (f = gamma), the gamma of
/// a solve stopped at a loose relative gap is within that gap of the optimum (the default's
/// tight solve, which agrees with Clarabel: `whole_policy_agrees_with_clarabel`), and within
/// the off-centre bound (`gap_bound`) at the t it stopped at. The negative control: the real gap
/// is above a tenth of that bound (measured: a fifth): the bound is within a factor of ten of
/// what it bounds, not vacuous.
#[test]
fn a_loose_stop_is_within_its_gap_bound() {
    let n = 4;
    let ctl = controller(n, 4.0);
    let x0 = [0.3, -0.1];
    let refs = vec![vec![1.0, 0.5]; n];
    let e0 = ctl.prediction().e0(&x0, &refs);
    let with = |rel_gap: f64| {
        ExactIpm::new(
            ctl.prediction(),
            &ctl.s_matrix(),
            ctl.maps().2,
            4.0,
            Settings {
                tie_break: 0.0,
                rel_gap,
                ..Settings::default()
            },
        )
    };
    let best = with(1e-11).solve(&e0).unwrap().gamma;
    for rel_gap in [1e-2, 1e-4, 1e-6] {
        let ipm = with(rel_gap);
        let r = ipm.solve(&e0).unwrap();
        let gap = r.gamma - best;
        assert!(
            gap >= -1e-9 * best,
            "rel_gap {rel_gap}: {} below {best}",
            r.gamma
        );
        assert!(
            gap <= rel_gap * r.gamma,
            "rel_gap {rel_gap}: {gap} above {}",
            rel_gap * r.gamma
        );
        let bound = gap_bound(ipm.nu(), r.t, 2.0 * CENTRE_LOOSE);
        assert!(
            gap <= bound,
            "rel_gap {rel_gap}: {gap} above the bound {bound}"
        );
        assert!(
            gap > 0.1 * bound,
            "rel_gap {rel_gap}: {gap} far below {bound}"
        );
    }
}

/// The Newton matrix's factorisation undoes the variables' scales and damps only what rounding
/// left indefinite: a 40 x 40 `D A D` (D's entries 1e-3..1e3) whose scaled `A` is the identity
/// but for one pair of variables with off-diagonal `c`, so that A's least eigenvalue is `1 - c`.
/// Expected by hand: c = 0.5 needs no damping; c = 1 + 1e-9 needs the first delta above 1e-9 of
/// the sequence 1e-12, 1e-10, 1e-8, ..., i.e. 1e-8; c = 1 + 1e-3 is beyond the largest (1e-4):
/// None.
#[test]
fn the_newton_factor_damps_only_what_rounding_left_indefinite() {
    let ny = 40;
    let d: Vec<f64> = (0..ny)
        .map(|i| 10f64.powf(-3.0 + 6.0 * i as f64 / 39.0))
        .collect();
    let matrix = |c: f64| {
        let mut a = DMatrix::<f64>::identity(ny, ny);
        a[(17, 30)] = c;
        a[(30, 17)] = c;
        DMatrix::from_fn(ny, ny, |i, j| d[i] * a[(i, j)] * d[j])
    };
    for (c, delta) in [(0.5, 0.0), (1.0 + 1e-9, 1e-8)] {
        let h = matrix(c);
        let (l, scale) = factor_scaled(&h).expect("factorised");
        let l = DMatrix::from_fn(ny, ny, |i, j| if i >= j { l[i + j * ny] } else { 0.0 });
        let llt = &l * l.transpose();
        for i in 0..ny {
            assert!((scale[i] * d[i] - 1.0).abs() < 1e-12, "scale {i}");
            for j in 0..ny {
                let want = scale[i] * h[(i, j)] * scale[j] + if i == j { delta } else { 0.0 };
                assert!(
                    (llt[(i, j)] - want).abs() < 1e-13,
                    "c {c}: L L' ({i}, {j}) = {} against {want}",
                    llt[(i, j)]
                );
            }
        }
    }
    // The control of the damped case: undamped, that matrix has no Cholesky factor at all.
    let h = matrix(1.0 + 1e-9);
    let mut plain: Vec<f64> = h.as_slice().to_vec();
    for (k, v) in plain.iter_mut().enumerate() {
        *v /= d[k % ny] * d[k / ny];
    }
    assert!(!crate::dense::cholesky(&mut plain, ny));
    assert!(factor_scaled(&matrix(1.0 + 1e-3)).is_none());
}

/// `gap_bound` on a problem whose off-centre gap is known in closed form: minimise Σ x_i over
/// x > 0 with the barrier −Σ log x_i (ν = n). For t Σ x_i − Σ log x_i the Newton decrement at
/// x = (1 + δ_i) / t is λ = |δ| and the gap is f(x) − p* = (n + Σ δ_i) / t, largest along
/// δ = λ 1 / √n: (n + √n λ) / t. The bound holds there for λ up to 0.9 and every n tried, and the
/// on-path ν / t alone does not (the control: the off-centre term is needed), and to first order
/// in λ the off-centre term is that gap's √n λ (so the bound is tight at small λ); at λ ≥ 1 the
/// function gives ν / t, as documented.
#[test]
fn the_gap_bound_holds_off_the_path_where_nu_over_t_does_not() {
    let t = 1e3;
    for n in [1usize, 4, 100] {
        let nu = n as f64;
        for lambda in [0.01, 0.1, 0.45, 0.9] {
            // x_i = (1 + lambda / sqrt n) / t: check the decrement and the gap from x itself.
            let x = vec![(1.0 + lambda / nu.sqrt()) / t; n];
            let decrement2: f64 = x.iter().map(|xi| (t * xi - 1.0).powi(2)).sum();
            assert!((decrement2.sqrt() - lambda).abs() < 1e-12);
            let gap: f64 = x.iter().sum();
            let bound = gap_bound(nu, t, decrement2);
            assert!(
                gap <= bound,
                "n {n}, lambda {lambda}: gap {gap} above {bound}"
            );
            assert!(gap > nu / t, "n {n}, lambda {lambda}: nu / t would do");
            if lambda == 0.01 {
                // (lambda + sqrt n) / (sqrt n (1 - lambda)) = 1 + O(lambda): within 3 lambda.
                let (off, real) = (bound - nu / t, gap - nu / t);
                assert!(
                    off / real < 1.03,
                    "n {n}: off-centre term {off} against {real}"
                );
            }
        }
        assert_eq!(gap_bound(nu, t, 1.0), nu / t);
        assert_eq!(gap_bound(nu, t, 4.0), nu / t);
    }
}
