//! The online form of the one-vs-one RBF SVM of seed 000 §2.1: every support vector once, in
//! one contiguous row-major block, and each machine as (row, coefficient) terms over it.
//!
//! A support vector of class a serves both machines (a, b) and (a, c), so the machines' lists
//! hold most of them twice; LIBSVM's `svm_predict_values` computes each support vector's kernel
//! once for all the machines, and so does this table. The squared distance is summed in four
//! lanes ([`crate::lanes`]), so a decision value may differ from
//! [`crate::svm::BinarySvm::decision`]'s in its last bits only; the tests bound that.

use crate::lanes::squared_distance;
use crate::svm::Svc;
use std::collections::HashMap;

/// The machines of one [`Svc`], ready for the decision every 100 ms.
#[derive(Debug, Clone)]
pub struct KernelTable {
    dim: usize,
    gamma: f64,
    /// Distinct support vectors, `dim` numbers each.
    rows: Vec<f64>,
    /// Per machine: its terms (row index, alpha_i y_i) and rho.
    machines: Vec<(Vec<(usize, f64)>, f64)>,
    /// exp(-gamma |row - x|^2) of the last decision, one per row.
    kernel: Vec<f64>,
}

impl KernelTable {
    /// The table of `svc`, whose support vectors all have `dim` features (as
    /// [`Svc::validate`] checks); support vectors equal bit for bit are stored once.
    pub fn new(svc: &Svc, dim: usize) -> Self {
        let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut rows = Vec::new();
        let machines = svc
            .machines
            .iter()
            .map(|(_, _, m)| {
                let terms = m
                    .support
                    .iter()
                    .zip(&m.coef)
                    .map(|(s, &c)| {
                        let key: Vec<u64> = s.iter().map(|v| v.to_bits()).collect();
                        let next = index.len();
                        let row = *index.entry(key).or_insert_with(|| {
                            rows.extend_from_slice(s);
                            next
                        });
                        (row, c)
                    })
                    .collect();
                (terms, m.rho)
            })
            .collect();
        let n = index.len();
        Self {
            dim,
            gamma: svc.gamma,
            rows,
            machines,
            kernel: vec![0.0; n],
        }
    }

    /// Distinct support vectors stored.
    pub fn rows(&self) -> usize {
        self.kernel.len()
    }

    /// The one-vs-one decision values at `x` (standardised, `dim` features), in machine order,
    /// written to `out`. None when `x` has the wrong length.
    pub fn decisions_into(&mut self, x: &[f64], out: &mut Vec<f64>) -> Option<()> {
        if x.len() != self.dim || self.dim == 0 {
            return None;
        }
        for (k, row) in self.kernel.iter_mut().zip(self.rows.chunks_exact(self.dim)) {
            *k = (-self.gamma * squared_distance(row, x)).exp();
        }
        out.clear();
        out.extend(
            self.machines.iter().map(|(terms, rho)| {
                terms.iter().map(|&(r, c)| c * self.kernel[r]).sum::<f64>() - rho
            }),
        );
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svm::{Svc, gamma_scale};

    /// Three overlapping classes in 7 features (so most training points are support vectors
    /// of two machines, and the 7 features leave a tail after the four lanes).
    fn blobs() -> (Vec<Vec<f64>>, Vec<i8>) {
        let mut rng = crate::synthetic::Rng::new(11);
        let mut rnd = || rng.signed();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..90 {
            let c = [-1i8, 0, 1][i % 3];
            x.push(
                (0..7)
                    .map(|f| c as f64 * (f % 2) as f64 + 1.5 * rnd())
                    .collect(),
            );
            y.push(c);
        }
        (x, y)
    }

    /// The table's decision values are the reference machines' to 1e-12, with each shared
    /// support vector stored once (fewer rows than the machines' lists hold together).
    #[test]
    fn equals_the_machines_with_each_support_vector_once() {
        let (x, y) = blobs();
        let svc = Svc::train(&x, &y, 1.0, gamma_scale(&x)).unwrap();
        let listed: usize = svc.machines.iter().map(|(_, _, m)| m.support.len()).sum();
        let mut t = KernelTable::new(&svc, 7);
        assert!(t.rows() < listed, "{} rows for {listed} listed", t.rows());
        assert!(t.rows() >= svc.machines[0].2.support.len());
        let mut out = Vec::new();
        for xi in x.iter().chain(&[vec![0.3; 7], vec![-4.0; 7]]) {
            t.decisions_into(xi, &mut out).unwrap();
            let reference = svc.decisions(xi);
            assert_eq!(out.len(), reference.len());
            for (a, b) in out.iter().zip(&reference) {
                assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
            }
        }
        // A wrong-length input is refused, not read past.
        assert!(t.decisions_into(&[0.0; 6], &mut out).is_none());
        assert!(t.decisions_into(&[0.0; 8], &mut out).is_none());
    }

    /// Negative control: a table that dropped the sharing (a row per listed vector, with one
    /// machine's coefficient moved to the wrong row) does not agree, so the comparison above
    /// can fail.
    #[test]
    fn a_table_with_a_term_on_the_wrong_row_disagrees() {
        let (x, y) = blobs();
        let svc = Svc::train(&x, &y, 1.0, gamma_scale(&x)).unwrap();
        let mut t = KernelTable::new(&svc, 7);
        let (terms, _) = &mut t.machines[0];
        let r = terms[0].0;
        terms[0].0 = (r + 1) % t.kernel.len();
        let mut out = Vec::new();
        let worst = x
            .iter()
            .map(|xi| {
                t.decisions_into(xi, &mut out).unwrap();
                (out[0] - svc.decisions(xi)[0]).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst > 1e-6, "worst {worst}");
    }
}
