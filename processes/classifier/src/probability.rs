//! Calibrated class probabilities for the one-vs-one SVM, as LIBSVM computes them: per class pair
//! a sigmoid P(first | f) = 1 / (1 + exp(A f + B)) fitted to decision values from an internal
//! 5-fold cross-validation (Platt 2000, with the robust Newton method of Lin, Lin, Weng 2007), then
//! the pairwise probabilities coupled into class probabilities (Wu, Lin, Weng 2004, method 2).

/// Fits (A, B) of Platt's sigmoid to decision values `dec` with targets `positive`.
pub fn fit_sigmoid(dec: &[f64], positive: &[bool]) -> (f64, f64) {
    let prior1 = positive.iter().filter(|&&p| p).count() as f64;
    let prior0 = positive.len() as f64 - prior1;
    let (hi, lo) = ((prior1 + 1.0) / (prior1 + 2.0), 1.0 / (prior0 + 2.0));
    let t: Vec<f64> = positive.iter().map(|&p| if p { hi } else { lo }).collect();
    let (mut a, mut b) = (0.0, ((prior0 + 1.0) / (prior1 + 1.0)).ln());
    let sigma = 1e-12;
    let fval = |a: f64, b: f64| -> f64 {
        dec.iter()
            .zip(&t)
            .map(|(&f, &ti)| {
                let fa = f * a + b;
                if fa >= 0.0 {
                    ti * fa + (1.0 + (-fa).exp()).ln()
                } else {
                    (ti - 1.0) * fa + (1.0 + fa.exp()).ln()
                }
            })
            .sum()
    };
    let mut f = fval(a, b);
    for _ in 0..100 {
        let (mut h11, mut h22, mut h21, mut g1, mut g2) = (sigma, sigma, 0.0, 0.0, 0.0);
        for (&d, &ti) in dec.iter().zip(&t) {
            let fa = d * a + b;
            let (p, q) = if fa >= 0.0 {
                let e = (-fa).exp();
                (e / (1.0 + e), 1.0 / (1.0 + e))
            } else {
                let e = fa.exp();
                (1.0 / (1.0 + e), e / (1.0 + e))
            };
            let d2 = p * q;
            h11 += d * d * d2;
            h22 += d2;
            h21 += d * d2;
            let d1 = ti - p;
            g1 += d * d1;
            g2 += d1;
        }
        if g1.abs() < 1e-5 && g2.abs() < 1e-5 {
            break;
        }
        let det = h11 * h22 - h21 * h21;
        let (da, db) = (-(h22 * g1 - h21 * g2) / det, -(-h21 * g1 + h11 * g2) / det);
        let gd = g1 * da + g2 * db;
        let mut step = 1.0;
        while step >= 1e-10 {
            let (na, nb) = (a + step * da, b + step * db);
            let nf = fval(na, nb);
            if nf < f + 1e-4 * step * gd {
                a = na;
                b = nb;
                f = nf;
                break;
            }
            step /= 2.0;
        }
        if step < 1e-10 {
            break;
        }
    }
    (a, b)
}

/// P(first class | decision value f) for sigmoid (A, B).
pub fn sigmoid(f: f64, (a, b): (f64, f64)) -> f64 {
    let fa = f * a + b;
    if fa >= 0.0 {
        (-fa).exp() / (1.0 + (-fa).exp())
    } else {
        1.0 / (1.0 + fa.exp())
    }
}

/// Couples pairwise probabilities `r[i][j]` = P(i | i or j) into class probabilities (Wu, Lin,
/// Weng 2004, method 2, as in LIBSVM).
pub fn couple(r: &[Vec<f64>]) -> Vec<f64> {
    let k = r.len();
    let mut q = vec![vec![0.0; k]; k];
    for t in 0..k {
        for j in 0..k {
            if j != t {
                q[t][t] += r[j][t] * r[j][t];
                q[t][j] = -r[j][t] * r[t][j];
            }
        }
    }
    let mut p = vec![1.0 / k as f64; k];
    let mut qp = vec![0.0; k];
    for _ in 0..100.max(k) {
        // Recompute Qp and pQp each iteration for numerical accuracy (as LIBSVM does).
        for t in 0..k {
            qp[t] = (0..k).map(|j| q[t][j] * p[j]).sum();
        }
        let mut pqp: f64 = (0..k).map(|t| p[t] * qp[t]).sum();
        let err = qp.iter().map(|v| (v - pqp).abs()).fold(0.0, f64::max);
        if err < 0.005 / k as f64 {
            break;
        }
        for t in 0..k {
            let diff = (-qp[t] + pqp) / q[t][t];
            p[t] += diff;
            pqp = (pqp + diff * (diff * q[t][t] + 2.0 * qp[t])) / (1.0 + diff) / (1.0 + diff);
            for j in 0..k {
                qp[j] = (qp[j] + diff * q[t][j]) / (1.0 + diff);
                p[j] /= 1.0 + diff;
            }
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigmoid_fits_a_calibrated_score() {
        // Scores whose true P(positive | f) = 1 / (1 + exp(-2 f)): A ~ -2, B ~ 0.
        let mut lcg = stack_prng::Lcg::new(5);
        let (mut dec, mut pos) = (vec![], vec![]);
        for i in 0..4000 {
            let f = -3.0 + 6.0 * (i as f64 / 4000.0);
            let u = lcg.unit();
            dec.push(f);
            pos.push(u < 1.0 / (1.0 + (-2.0 * f).exp()));
        }
        let (a, b) = fit_sigmoid(&dec, &pos);
        assert!((a + 2.0).abs() < 0.2 && b.abs() < 0.15, "A {a}, B {b}");
        assert!((sigmoid(0.0, (a, b)) - 0.5).abs() < 0.05);
    }

    #[test]
    fn coupling_recovers_consistent_probabilities() {
        let p = [0.6, 0.3, 0.1];
        let r: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| if i == j { 0.0 } else { p[i] / (p[i] + p[j]) })
                    .collect()
            })
            .collect();
        let got = couple(&r);
        assert!((got.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        for (g, w) in got.iter().zip(p) {
            assert!((g - w).abs() < 0.01, "{got:?}");
        }
    }
}
