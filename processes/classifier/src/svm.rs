//! The kernel SVM of seed 000 §2.1: C-SVC with the RBF kernel, trained by SMO with the
//! second-order working-set selection of LIBSVM (Fan, Chen, Lin 2005), multi-class by one-vs-one
//! voting as LIBSVM (and so scikit-learn's `SVC`) does it.
//!
//! Written here rather than taken from a crate: `linfa-svm` has no one-vs-one multi-class and no
//! LIBSVM-compatible decision values, and the binding crates need the C library. Matching LIBSVM's
//! algorithm lets the tests compare decision values with scikit-learn's directly.

use crate::model::FieldError;

/// Why an SVM cannot be trained on the data given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SvmError {
    /// No rows, or not one label per row.
    #[error("SVM: {rows} rows and {labels} labels")]
    Shape {
        /// Rows given.
        rows: usize,
        /// Labels given.
        labels: usize,
    },
    /// All rows have the same label.
    #[error("SVM: training data with fewer than two classes")]
    OneClass,
}

/// RBF kernel exp(-gamma |a - b|^2).
pub fn rbf(a: &[f64], b: &[f64], gamma: f64) -> f64 {
    (-gamma * a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>()).exp()
}

/// scikit-learn's `gamma = 'scale'`: 1 / (n_features * Var(X)) over all entries of X.
pub fn gamma_scale(x: &[Vec<f64>]) -> f64 {
    let n = x.iter().map(|r| r.len()).sum::<usize>() as f64;
    let mean = x.iter().flatten().sum::<f64>() / n;
    let var = x
        .iter()
        .flatten()
        .map(|v| (v - mean) * (v - mean))
        .sum::<f64>()
        / n;
    let nf = x.first().map(|r| r.len()).unwrap_or(1) as f64;
    if var > 0.0 { 1.0 / (nf * var) } else { 1.0 }
}

/// A trained binary SVM: f(x) = sum_i coef_i K(sv_i, x) - rho, positive for the first class.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BinarySvm {
    /// Support vectors.
    pub support: Vec<Vec<f64>>,
    /// alpha_i y_i of each support vector.
    pub coef: Vec<f64>,
    /// The offset rho.
    pub rho: f64,
}

impl BinarySvm {
    /// The decision value at `x`.
    pub fn decision(&self, x: &[f64], gamma: f64) -> f64 {
        self.support
            .iter()
            .zip(&self.coef)
            .map(|(s, c)| c * rbf(s, x, gamma))
            .sum::<f64>()
            - self.rho
    }
}

const TAU: f64 = 1e-12;

/// Trains a binary C-SVC on the rows `idx` of the Gram matrix `k` (labels `y` = +1 / -1 for those
/// rows) by SMO; stops when the maximal KKT violation is below `eps` (LIBSVM's default 1e-3).
/// Returns alpha (per row of `idx`) and rho.
fn smo(
    k: &[Vec<f64>],
    idx: &[usize],
    y: &[f64],
    c: f64,
    eps: f64,
    max_iter: usize,
) -> (Vec<f64>, f64) {
    let n = idx.len();
    let p = Problem::new(k, idx, y, c);
    let mut alpha = vec![0.0; n];
    let mut g = vec![-1.0; n];
    for _ in 0..max_iter {
        let (gmax, i) = p.select_i(&alpha, &g);
        if i == usize::MAX {
            break;
        }
        let (gmax2, j) = p.select_j(&alpha, &g, i, gmax);
        if gmax + gmax2 < eps || j == usize::MAX {
            break;
        }
        let (ai, aj) = (alpha[i], alpha[j]);
        p.update_pair(&mut alpha, &g, i, j);
        let (di, dj) = (alpha[i] - ai, alpha[j] - aj);
        p.update_gradient(&mut g, i, j, di, dj);
    }
    let rho = p.rho(&alpha, &g);
    (alpha, rho)
}

/// The fixed data of one SMO problem, with the steps of LIBSVM's solver over a state (alpha and
/// the gradient g) that [`smo`] owns.
struct Problem<'a> {
    k: &'a [Vec<f64>],
    idx: &'a [usize],
    y: &'a [f64],
    c: f64,
    /// The kernel's diagonal over the rows of `idx`.
    qd: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// The problem on the rows `idx` of `k`, labels `y`, bound `c`.
    fn new(k: &'a [Vec<f64>], idx: &'a [usize], y: &'a [f64], c: f64) -> Self {
        let qd = (0..idx.len()).map(|i| k[idx[i]][idx[i]]).collect();
        Self { k, idx, y, c, qd }
    }

    /// The kernel between rows `a` and `b` of `idx`.
    fn kk(&self, a: usize, b: usize) -> f64 {
        self.k[self.idx[a]][self.idx[b]]
    }

    /// Alpha at its upper bound C.
    fn upper(&self, a: f64) -> bool {
        a >= self.c
    }

    /// Alpha at its lower bound 0.
    fn lower(&self, a: f64) -> bool {
        a <= 0.0
    }

    /// Selects i: maximal violation among I_up; returns (that violation, i), i = usize::MAX when
    /// I_up is empty.
    fn select_i(&self, alpha: &[f64], g: &[f64]) -> (f64, usize) {
        let y = self.y;
        let (mut gmax, mut i) = (f64::NEG_INFINITY, usize::MAX);
        for t in 0..alpha.len() {
            let v = if y[t] > 0.0 {
                (!self.upper(alpha[t])).then(|| -g[t])
            } else {
                (!self.lower(alpha[t])).then(|| g[t])
            };
            if let Some(v) = v
                && v >= gmax
            {
                gmax = v;
                i = t;
            }
        }
        (gmax, i)
    }

    /// Selects j by the second-order gain for `i` of violation `gmax`; returns (the maximal
    /// violation among I_low, j), j = usize::MAX when no pair gains.
    fn select_j(&self, alpha: &[f64], g: &[f64], i: usize, gmax: f64) -> (f64, usize) {
        let (y, qd) = (self.y, &self.qd);
        let (mut gmax2, mut j, mut best) = (f64::NEG_INFINITY, usize::MAX, f64::INFINITY);
        for t in 0..alpha.len() {
            let qit = y[i] * y[t] * self.kk(i, t);
            if y[t] > 0.0 {
                if !self.lower(alpha[t]) {
                    let diff = gmax + g[t];
                    gmax2 = gmax2.max(g[t]);
                    if diff > 0.0 {
                        let quad = (qd[i] + qd[t] - 2.0 * y[i] * qit).max(TAU);
                        let obj = -(diff * diff) / quad;
                        if obj <= best {
                            best = obj;
                            j = t;
                        }
                    }
                }
            } else if !self.upper(alpha[t]) {
                let diff = gmax - g[t];
                gmax2 = gmax2.max(-g[t]);
                if diff > 0.0 {
                    let quad = (qd[i] + qd[t] + 2.0 * y[i] * qit).max(TAU);
                    let obj = -(diff * diff) / quad;
                    if obj <= best {
                        best = obj;
                        j = t;
                    }
                }
            }
        }
        (gmax2, j)
    }

    /// Optimises the pair (i, j) analytically, clipping alpha to the box [0, C].
    fn update_pair(&self, alpha: &mut [f64], g: &[f64], i: usize, j: usize) {
        let (y, qd, c) = (self.y, &self.qd, self.c);
        let qij = y[i] * y[j] * self.kk(i, j);
        if y[i] != y[j] {
            let quad = (qd[i] + qd[j] + 2.0 * qij).max(TAU);
            let delta = (-g[i] - g[j]) / quad;
            let diff = alpha[i] - alpha[j];
            alpha[i] += delta;
            alpha[j] += delta;
            if diff > 0.0 {
                if alpha[j] < 0.0 {
                    alpha[j] = 0.0;
                    alpha[i] = diff;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = -diff;
            }
            if diff > 0.0 {
                if alpha[i] > c {
                    alpha[i] = c;
                    alpha[j] = c - diff;
                }
            } else if alpha[j] > c {
                alpha[j] = c;
                alpha[i] = c + diff;
            }
        } else {
            let quad = (qd[i] + qd[j] - 2.0 * qij).max(TAU);
            let delta = (g[i] - g[j]) / quad;
            let sum = alpha[i] + alpha[j];
            alpha[i] -= delta;
            alpha[j] += delta;
            if sum > c {
                if alpha[i] > c {
                    alpha[i] = c;
                    alpha[j] = sum - c;
                }
            } else if alpha[j] < 0.0 {
                alpha[j] = 0.0;
                alpha[i] = sum;
            }
            if sum > c {
                if alpha[j] > c {
                    alpha[j] = c;
                    alpha[i] = sum - c;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = sum;
            }
        }
    }

    /// Updates the gradient `g` for the changes `di`, `dj` of alpha i and j.
    fn update_gradient(&self, g: &mut [f64], i: usize, j: usize, di: f64, dj: f64) {
        let y = self.y;
        for t in 0..g.len() {
            g[t] += y[t] * (y[i] * self.kk(i, t) * di + y[j] * self.kk(j, t) * dj);
        }
    }

    /// rho (LIBSVM calculate_rho).
    fn rho(&self, alpha: &[f64], g: &[f64]) -> f64 {
        let y = self.y;
        let (mut ub, mut lb, mut sum, mut free) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for t in 0..alpha.len() {
            let yg = y[t] * g[t];
            if self.upper(alpha[t]) {
                if y[t] < 0.0 {
                    ub = ub.min(yg)
                } else {
                    lb = lb.max(yg)
                }
            } else if self.lower(alpha[t]) {
                if y[t] > 0.0 {
                    ub = ub.min(yg)
                } else {
                    lb = lb.max(yg)
                }
            } else {
                free += 1;
                sum += yg;
            }
        }
        if free > 0 {
            sum / free as f64
        } else {
            (ub + lb) / 2.0
        }
    }
}

/// A multi-class RBF C-SVC (one-vs-one).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Svc {
    /// Classes, ascending.
    pub classes: Vec<i8>,
    /// Kernel width.
    pub gamma: f64,
    /// C.
    pub c: f64,
    /// One machine per class pair (a, b), a < b, in LIBSVM's order; positive means classes[a].
    pub machines: Vec<(usize, usize, BinarySvm)>,
    /// Platt sigmoids (A, B) per machine, when trained with probabilities.
    #[serde(default)]
    pub sigmoids: Vec<(f64, f64)>,
}

impl Svc {
    /// Checks a loaded machine for `n_features` inputs: 2 or 3 distinct classes of -1, 0, 1, one
    /// binary machine per class pair, support vectors of the right length, every number finite,
    /// gamma and C positive.
    pub fn validate(&self, n_features: usize) -> Result<(), FieldError> {
        let bad = |field: &str, expected: &str, found: String| {
            Err(FieldError::new(format!("svc.{field}"), expected, found))
        };
        let k = self.classes.len();
        let distinct = self.classes.windows(2).all(|w| w[0] < w[1]);
        if !(2..=3).contains(&k) || !distinct || self.classes.iter().any(|c| !(-1..=1).contains(c))
        {
            return bad(
                "classes",
                "2 or 3 ascending classes of -1, 0, 1",
                format!("{:?}", self.classes),
            );
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return bad("gamma", "a finite number > 0", self.gamma.to_string());
        }
        if !(self.c.is_finite() && self.c > 0.0) {
            return bad("c", "a finite number > 0", self.c.to_string());
        }
        if self.machines.len() != k * (k - 1) / 2 {
            return bad(
                "machines",
                &format!("{} machines", k * (k - 1) / 2),
                self.machines.len().to_string(),
            );
        }
        for (m, (a, b, svm)) in self.machines.iter().enumerate() {
            if !(a < b && *b < k) {
                return bad(
                    "machines",
                    "class pairs a < b",
                    format!("machine {m}: ({a}, {b})"),
                );
            }
            let ok_vectors = svm.support.len() == svm.coef.len()
                && svm
                    .support
                    .iter()
                    .all(|v| v.len() == n_features && v.iter().all(|x| x.is_finite()))
                && svm.coef.iter().all(|c| c.is_finite())
                && svm.rho.is_finite();
            if !ok_vectors {
                return bad(
                    "machines",
                    &format!(
                        "finite support vectors of {n_features} features, one coefficient each"
                    ),
                    format!("machine {m}"),
                );
            }
        }
        if !(self.sigmoids.is_empty() || self.sigmoids.len() == self.machines.len())
            || self
                .sigmoids
                .iter()
                .any(|(a, b)| !(a.is_finite() && b.is_finite()))
        {
            return bad(
                "sigmoids",
                "none, or one finite (A, B) per machine",
                self.sigmoids.len().to_string(),
            );
        }
        Ok(())
    }

    /// Trains on rows `x` with labels `y`.
    pub fn train(x: &[Vec<f64>], y: &[i8], c: f64, gamma: f64) -> Result<Self, SvmError> {
        if x.len() != y.len() || x.is_empty() {
            return Err(SvmError::Shape {
                rows: x.len(),
                labels: y.len(),
            });
        }
        let mut classes: Vec<i8> = y.to_vec();
        classes.sort_unstable();
        classes.dedup();
        if classes.len() < 2 {
            return Err(SvmError::OneClass);
        }
        let n = x.len();
        let k: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| rbf(&x[i], &x[j], gamma)).collect())
            .collect();
        let mut machines = Vec::new();
        for a in 0..classes.len() {
            for b in a + 1..classes.len() {
                let idx: Vec<usize> = (0..n)
                    .filter(|&i| y[i] == classes[a] || y[i] == classes[b])
                    .collect();
                let yy: Vec<f64> = idx
                    .iter()
                    .map(|&i| if y[i] == classes[a] { 1.0 } else { -1.0 })
                    .collect();
                let (alpha, rho) = smo(&k, &idx, &yy, c, 1e-3, 10_000_000);
                let (mut support, mut coef) = (Vec::new(), Vec::new());
                for (t, &i) in idx.iter().enumerate() {
                    if alpha[t] > 0.0 {
                        support.push(x[i].clone());
                        coef.push(alpha[t] * yy[t]);
                    }
                }
                machines.push((a, b, BinarySvm { support, coef, rho }));
            }
        }
        Ok(Self {
            classes,
            gamma,
            c,
            machines,
            sigmoids: Vec::new(),
        })
    }

    /// Trains like [`Self::train`] and calibrates class probabilities as LIBSVM does: for each
    /// class pair, decision values from a 5-fold internal cross-validation (folds by position
    /// modulo 5, deterministic) fit Platt's sigmoid.
    pub fn train_with_probability(
        x: &[Vec<f64>],
        y: &[i8],
        c: f64,
        gamma: f64,
    ) -> Result<Self, SvmError> {
        let mut svc = Self::train(x, y, c, gamma)?;
        let mut sigmoids = Vec::new();
        for (a, b, _) in &svc.machines {
            let (ca, cb) = (svc.classes[*a], svc.classes[*b]);
            let idx: Vec<usize> = (0..x.len()).filter(|&i| y[i] == ca || y[i] == cb).collect();
            let mut dec = vec![0.0; idx.len()];
            for f in 0..5 {
                let tr: Vec<usize> = (0..idx.len()).filter(|k| k % 5 != f).collect();
                let te: Vec<usize> = (0..idx.len()).filter(|k| k % 5 == f).collect();
                let xs: Vec<Vec<f64>> = tr.iter().map(|&k| x[idx[k]].clone()).collect();
                let ys: Vec<i8> = tr.iter().map(|&k| y[idx[k]]).collect();
                match Svc::train(&xs, &ys, c, gamma) {
                    // Both classes in the sub-problem: its decision for the pair (ca first).
                    Ok(sub) => {
                        for &k in &te {
                            let d = sub.machines[0].2.decision(&x[idx[k]], gamma);
                            dec[k] = if sub.classes[0] == ca { d } else { -d };
                        }
                    }
                    // One class only in this fold: LIBSVM's convention, +1 / -1.
                    Err(_) => {
                        for &k in &te {
                            dec[k] = if ys.first() == Some(&ca) { 1.0 } else { -1.0 };
                        }
                    }
                }
            }
            let positive: Vec<bool> = idx.iter().map(|&i| y[i] == ca).collect();
            sigmoids.push(crate::probability::fit_sigmoid(&dec, &positive));
        }
        svc.sigmoids = sigmoids;
        Ok(svc)
    }

    /// Class probabilities in `classes` order (None without calibration).
    pub fn probabilities(&self, x: &[f64]) -> Option<Vec<f64>> {
        self.probabilities_from(&self.decisions(x))
    }

    /// Class probabilities from decision values already computed (see [`Self::decisions`]).
    pub fn probabilities_from(&self, decisions: &[f64]) -> Option<Vec<f64>> {
        if self.sigmoids.len() != self.machines.len()
            || self.sigmoids.is_empty()
            || decisions.len() != self.machines.len()
        {
            return None;
        }
        let k = self.classes.len();
        let mut r = vec![vec![0.0; k]; k];
        for ((a, b, _), (&d, s)) in self
            .machines
            .iter()
            .zip(decisions.iter().zip(&self.sigmoids))
        {
            let p = crate::probability::sigmoid(d, *s).clamp(1e-7, 1.0 - 1e-7);
            r[*a][*b] = p;
            r[*b][*a] = 1.0 - p;
        }
        Some(if k == 2 {
            vec![r[0][1], r[1][0]]
        } else {
            crate::probability::couple(&r)
        })
    }

    /// One-vs-one decision values, in machine order.
    pub fn decisions(&self, x: &[f64]) -> Vec<f64> {
        self.machines
            .iter()
            .map(|(_, _, m)| m.decision(x, self.gamma))
            .collect()
    }

    /// The predicted class: most votes, ties to the lower class index (as LIBSVM).
    pub fn predict(&self, x: &[f64]) -> i8 {
        self.vote(&self.decisions(x))
    }

    /// The class the decision values vote for.
    pub fn vote(&self, decisions: &[f64]) -> i8 {
        let mut votes = vec![0usize; self.classes.len()];
        for ((a, b, _), &d) in self.machines.iter().zip(decisions) {
            votes[if d > 0.0 { *a } else { *b }] += 1;
        }
        let best = votes
            .iter()
            .enumerate()
            .max_by(|p, q| p.1.cmp(q.1).then(q.0.cmp(&p.0)))
            .map(|(i, _)| i)
            .unwrap_or(0);
        self.classes[best]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_blobs_are_learnt() {
        let mut rng = crate::synthetic::Rng::new(3);
        let mut rnd = || rng.signed();
        let centres = [(-1i8, [-3.0, 0.0]), (0, [0.0, 3.0]), (1, [3.0, 0.0])];
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for _ in 0..40 {
            for (c, m) in centres {
                x.push(vec![m[0] + rnd(), m[1] + rnd()]);
                y.push(c);
            }
        }
        let svc = Svc::train(&x, &y, 1.0, gamma_scale(&x)).unwrap();
        assert_eq!(svc.classes, vec![-1, 0, 1]);
        assert_eq!(svc.machines.len(), 3);
        let correct = x
            .iter()
            .zip(&y)
            .filter(|(xi, yi)| svc.predict(xi) == **yi)
            .count();
        assert_eq!(correct, x.len());
        assert_eq!(svc.predict(&[-3.0, 0.2]), -1);
        assert_eq!(svc.predict(&[0.1, 3.0]), 0);
        // KKT: 0 <= alpha <= C, sum alpha_i y_i = 0 per machine.
        for (_, _, m) in &svc.machines {
            assert!(m.coef.iter().all(|c| c.abs() <= 1.0 + 1e-12));
            assert!(m.coef.iter().sum::<f64>().abs() < 1e-9);
        }
    }

    #[test]
    fn bad_training_sets_are_errors() {
        assert!(Svc::train(&[vec![0.0]], &[1], 1.0, 1.0).is_err());
        assert!(Svc::train(&[vec![0.0], vec![1.0]], &[1], 1.0, 1.0).is_err());
    }
}
