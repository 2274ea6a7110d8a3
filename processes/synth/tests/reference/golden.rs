//! The synthesis against independent references (tools/reference/make_arm_golden.py: sympy,
//! scipy, python-control / slycot ab13dd and ab09ad).

use nalgebra::DMatrix;
use serde::Deserialize;
use stack_config::{ArmMpcSection, LqgSection};
use stack_model::arm::ArmParams;
use stack_synth::balance::{balanced_truncation, hankel_singular_values};
use stack_synth::lqg::{Lqg, augmented, kalman_continuous};
use stack_synth::lti::{Ss, hinf_norm};
use stack_synth::model::Linearized;
use stack_synth::predictive::{Augmented, kalman_predictor, receding_gains};
use stack_synth::riccati::care;

use stack_golden::{json as golden, matrix_value as mat};

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

fn diag_of(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).map(|i| m[(i, i)]).collect()
}

fn lin() -> Linearized {
    Linearized::new(&ArmParams::ASSUMED, [0.0, 0.0], 0.005).unwrap()
}

#[test]
fn linearisation_and_zoh_match_sympy_and_scipy() {
    let g = golden("arm_design.json");
    let lin = lin();
    let x0: Vec<f64> = Vec::deserialize(&g["x0"]).unwrap();
    assert!(
        x0.iter()
            .zip(lin.x0.iter())
            .all(|(a, b)| (a - b).abs() < 1e-15)
    );
    assert!(rel(&lin.ac, &mat(&g["a_c"])) < 1e-12, "A_c");
    assert!(rel(&lin.bc, &mat(&g["b_c"])) < 1e-12, "B_c");
    assert!(rel(&lin.cz, &mat(&g["c_z"])) < 1e-12, "C_z");
    assert!(
        rel(&lin.ad, &mat(&g["a_d"])) < 1e-11,
        "A_d {}",
        rel(&lin.ad, &mat(&g["a_d"]))
    );
    assert!(rel(&lin.bd, &mat(&g["b_d"])) < 1e-11, "B_d");
}

#[test]
fn lqr_care_matches_scipy() {
    let g = golden("arm_design.json");
    let lin = lin();
    let (a, b) = augmented(&lin);
    let (q, r) = (mat(&g["lqr_q"]), mat(&g["lqr_r"]));
    let p = care(&a, &b, &q, &r).unwrap();
    assert!(
        rel(&p, &mat(&g["lqr_p"])) < 1e-8,
        "P {}",
        rel(&p, &mat(&g["lqr_p"]))
    );
    let w = LqgSection {
        q: diag_of(&q),
        r: diag_of(&r),
        v_alpha: 1e5,
        v_eps: 1e-8,
        w: diag_of(&mat(&g["kalman_a"]["w"])),
    };
    let lqg = Lqg::design(&lin, &w).unwrap();
    let e = rel(&lqg.l1, &mat(&g["lqr_gain"]));
    assert!(e < 1e-8, "L_1 {e}");
    // The same design's filter gain: eqs. (7)-(8) with V_1 = 1e5 B B' + 1e-8 I.
    let e = rel(&lqg.k1, &mat(&g["kalman_a"]["gain"]));
    assert!(e < 1e-7, "K_1 {e}");
}

#[test]
fn continuous_kalman_filters_match_scipy() {
    let g = golden("arm_design.json");
    let lin = lin();
    for (key, c) in [("kalman_a", lin.cz.clone()), ("kalman_p", lin.cy.clone())] {
        let k = &g[key];
        let (gain, sigma) = kalman_continuous(&lin.ac, &c, &mat(&k["v"]), &mat(&k["w"])).unwrap();
        let (es, eg) = (rel(&sigma, &mat(&k["sigma"])), rel(&gain, &mat(&k["gain"])));
        assert!(es < 1e-7 && eg < 1e-7, "{key}: Σ {es}, K {eg}");
    }
}

#[test]
fn discrete_kalman_and_mpc_gains_match_scipy() {
    let g = golden("arm_design.json");
    let lin = lin();
    let aug = Augmented::new(&lin);
    let k = &g["dkalman"];
    let (gain, sigma) = kalman_predictor(&aug, &mat(&k["v"]), &mat(&k["w"])).unwrap();
    let (es, eg) = (rel(&sigma, &mat(&k["sigma"])), rel(&gain, &mat(&k["gain"])));
    assert!(es < 1e-8 && eg < 1e-8, "Σ_2 {es}, K_2 {eg}");
    let m = &g["mpc"];
    let w = ArmMpcSection {
        n1: m["n1"].as_u64().unwrap() as usize,
        n2: m["n2"].as_u64().unwrap() as usize,
        nu: m["nu"].as_u64().unwrap() as usize,
        q: diag_of(&mat(&m["q"])),
        r: diag_of(&mat(&m["r"])),
        v_alpha: 0.0,
        v_eps: 0.0,
        v_input: 0.0,
        w: vec![],
        reference_time_constant_s: 0.0,
    };
    let (l2, f_r) = receding_gains(&aug, &w).unwrap();
    let (el, ef) = (rel(&l2, &mat(&m["l2"])), rel(&f_r, &mat(&m["f_r"])));
    assert!(el < 1e-7 && ef < 1e-7, "L_2 {el}, F_r {ef}");
}

fn ss(c: &serde_json::Value) -> Ss {
    Ss {
        a: mat(&c["a"]),
        b: mat(&c["b"]),
        c: mat(&c["c"]),
        d: mat(&c["d"]),
        dt: c["dt"].as_f64().unwrap(),
    }
}

#[test]
fn hinf_norm_matches_slycot_ab13dd() {
    let g = golden("arm_hinf.json");
    for c in g["cases"].as_array().unwrap() {
        let sys = ss(c);
        let (h, w) = hinf_norm(&sys).unwrap();
        let href = c["hinf"].as_f64().unwrap();
        let label = c["label"].as_str().unwrap();
        assert!(
            (h - href).abs() <= 1e-7 * href,
            "{label}: {h} vs {href} (peak {w} vs {})",
            c["peak_omega"]
        );
        for s in c["sigma_max_at"].as_array().unwrap() {
            let (om, sv) = (
                s["omega"].as_f64().unwrap(),
                s["sigma_max"].as_f64().unwrap(),
            );
            assert!(
                (sys.sigma_max(om) - sv).abs() <= 1e-9 * sv.max(1.0),
                "{label} at {om}"
            );
        }
    }
}

#[test]
fn balanced_truncation_matches_slycot_ab09ad() {
    let g = golden("arm_balred.json");
    for c in g["cases"].as_array().unwrap() {
        let label = c["label"].as_str().unwrap();
        let sys = ss(c);
        let nr = c["nr"].as_u64().unwrap() as usize;
        let href: Vec<f64> = Vec::deserialize(&c["hsv"]).unwrap();
        let hsv = hankel_singular_values(&sys).unwrap();
        for (a, b) in hsv.iter().zip(&href) {
            assert!((a - b).abs() <= 1e-8 * href[0], "{label}: hsv {a} vs {b}");
        }
        let (red, _) = balanced_truncation(&sys, nr).unwrap();
        assert_eq!(red.order(), nr);
        // The reduced realisation is unique up to coordinates: compare invariants.
        for f in c["freq_response"].as_array().unwrap() {
            let om = f["omega"].as_f64().unwrap();
            let (re, im) = (mat(&f["re"]), mat(&f["im"]));
            let resp = red.response(om);
            let err = resp.map(|z| z.re) - &re;
            let erri = resp.map(|z| z.im) - &im;
            let scale = re.norm() + im.norm();
            assert!(
                err.norm() + erri.norm() <= 1e-7 * scale.max(1.0),
                "{label}: response at {om}"
            );
        }
        let mut cab = red.d.clone();
        let mut ak = DMatrix::identity(nr, nr);
        for (k, mk) in c["markov"].as_array().unwrap().iter().enumerate() {
            if k > 0 {
                cab = &red.c * &ak * &red.b;
                ak = &red.a * ak;
            }
            let m = mat(mk);
            assert!(
                (&cab - &m).norm() <= 1e-7 * m.norm().max(1.0),
                "{label}: Markov {k}"
            );
        }
    }
}
