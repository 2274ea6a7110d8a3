//! The adaptive order selection of seed 000 §5.3, steps 1-6, for one MPC interval.
//!
//! 1. For each candidate order m, the dividing points u_m(j; k), j = 0..d (eq. 29): the interpolant
//!    at the instants k tau + j tau / d.
//! 2. The state at the dividing points, predicted by the DAC's internal model (the nominal linear
//!    model of eq. 1, ZOH at tau / d, each section driven by its dividing point).
//! 3. An order whose waveform leaves the input bound anywhere in the interval is excluded
//!    (quadratic pieces can overshoot the samples).
//! 4. J of eq. (8) over the interval for each remaining order, against the interval's reference.
//! 5. The order with the smallest J is used (ties: the lower order).
//! 6. If every order is excluded, the staircase (which never leaves the range of its samples) is used.

use crate::sampling::{interpolate, range};
use stack_model::linear::DiscreteModel;

/// Windows `[u(k-1), u(k), u(k+1|k), u(k+2|k)]` for each of the two inputs.
pub type Windows = [[f64; 4]; 2];

/// The selector's fixed data: internal model, weights, bound, sections.
#[derive(Debug, Clone)]
pub struct Selector {
    a: [[f64; 2]; 2],
    b: [[f64; 2]; 2],
    q: [[f64; 2]; 2],
    r: [[f64; 2]; 2],
    u_max: f64,
    sections: usize,
    orders: Vec<u8>,
}

/// One candidate order's evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Order m.
    pub order: u8,
    /// Dividing points u_m(j; k), j = 0..=d.
    pub dividing: Vec<[f64; 2]>,
    /// J over the interval; `None` when the order is excluded by the input bound.
    pub cost: Option<f64>,
}

/// The outcome of one selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The order used.
    pub order: u8,
    /// Every candidate, in the configured order.
    pub candidates: Vec<Candidate>,
}

fn m2(m: &nalgebra::DMatrix<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

impl Selector {
    /// A selector with internal model `model` (discretised at tau / d), weights `q`, `r`, input
    /// bound, `sections` = d and the candidate `orders`.
    pub fn new(
        model: &DiscreteModel,
        q: &[Vec<f64>],
        r: &[Vec<f64>],
        u_max: f64,
        sections: usize,
        orders: &[u8],
    ) -> Self {
        let w = |m: &[Vec<f64>]| [[m[0][0], m[0][1]], [m[1][0], m[1][1]]];
        Self {
            a: m2(&model.a),
            b: m2(&model.b),
            q: w(q),
            r: w(r),
            u_max,
            sections: sections.max(1),
            orders: orders.to_vec(),
        }
    }

    /// Eq. (29): the dividing points of order `m` for `windows`.
    pub fn dividing_points(&self, m: u8, windows: &Windows) -> Vec<[f64; 2]> {
        let d = self.sections;
        (0..=d)
            .map(|j| [0, 1].map(|i| interpolate(m, &windows[i], j as f64 / d as f64)))
            .collect()
    }

    /// Step 3: does the order-`m` waveform stay within the bound over the whole interval?
    pub fn admissible(&self, m: u8, windows: &Windows) -> bool {
        windows.iter().all(|w| {
            let (lo, hi) = range(m, w);
            lo >= -self.u_max - 1e-9 && hi <= self.u_max + 1e-9
        })
    }

    /// Steps 2 and 4: J over the interval from state `x0` with dividing points `dividing`, as the
    /// mean over the d sections of |x - r|_Q^2 + |u|_R^2.
    pub fn cost(&self, x0: &[f64; 2], dividing: &[[f64; 2]], reference: &[f64; 2]) -> f64 {
        let quad = |w: &[[f64; 2]; 2], e: &[f64; 2]| {
            e[0] * (w[0][0] * e[0] + w[0][1] * e[1]) + e[1] * (w[1][0] * e[0] + w[1][1] * e[1])
        };
        let mut x = *x0;
        let mut j = 0.0;
        for u in dividing.iter().take(self.sections) {
            x = [0, 1].map(|i| {
                self.a[i][0] * x[0]
                    + self.a[i][1] * x[1]
                    + self.b[i][0] * u[0]
                    + self.b[i][1] * u[1]
            });
            j += quad(&self.q, &[x[0] - reference[0], x[1] - reference[1]]) + quad(&self.r, u);
        }
        j / self.sections as f64
    }

    /// Steps 1-6 with one window set per order (`windows_of(m)`).
    pub fn select(
        &self,
        windows_of: impl Fn(u8) -> Windows,
        x0: &[f64; 2],
        reference: &[f64; 2],
    ) -> Selection {
        let candidates: Vec<Candidate> = self
            .orders
            .iter()
            .map(|&m| {
                let w = windows_of(m);
                let dividing = self.dividing_points(m, &w);
                let cost = self
                    .admissible(m, &w)
                    .then(|| self.cost(x0, &dividing, reference));
                Candidate {
                    order: m,
                    dividing,
                    cost,
                }
            })
            .collect();
        let order = candidates
            .iter()
            .filter_map(|c| c.cost.map(|j| (c.order, j)))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(m, _)| m)
            .unwrap_or(0);
        Selection { order, candidates }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_model::linear::wheelchair_zoh;

    fn selector(u_max: f64) -> (Selector, DiscreteModel) {
        let cfg = stack_config::default_wheelchair();
        let model = wheelchair_zoh(&cfg.model, 0.1 / 5.0);
        (
            Selector::new(&model, &cfg.mpc.q, &cfg.mpc.r, u_max, 5, &[0, 1, 2]),
            model,
        )
    }

    #[test]
    fn dividing_points_are_the_interpolant_at_the_dividing_instants() {
        let (s, _) = selector(30.0);
        let w: Windows = [[0.0, 1.0, 3.0, 2.0], [1.0, -1.0, 0.5, 0.0]];
        for m in [0, 1, 2] {
            let dp = s.dividing_points(m, &w);
            assert_eq!(dp.len(), 6);
            for (j, p) in dp.iter().enumerate() {
                for i in 0..2 {
                    assert_eq!(p[i], interpolate(m, &w[i], j as f64 / 5.0));
                }
            }
        }
        // m = 1 at the dividing instants: u(k) + j/d (u(k+1) - u(k)).
        assert!((s.dividing_points(1, &w)[2][0] - (1.0 + 0.4 * 2.0)).abs() < 1e-15);
    }

    #[test]
    fn an_order_that_overshoots_the_bound_is_excluded() {
        let (s, _) = selector(1.0);
        // Samples within the bound, but the quadratic overshoots between u(k) = 1 and u(k+1) = 1.
        let w: Windows = [[-1.0, 1.0, 1.0, -1.0], [0.0; 4]];
        assert!(s.admissible(0, &w) && s.admissible(1, &w));
        assert!(!s.admissible(2, &w));
        let sel = s.select(|_| w, &[0.0, 0.0], &[1.0, 0.0]);
        assert_eq!(sel.candidates[2].cost, None);
        assert_ne!(sel.order, 2);
    }

    /// The selection equals a brute-force argmin: J recomputed here by simulating the internal
    /// model with nalgebra, over many random windows, states and references.
    #[test]
    fn selection_is_the_argmin_of_j() {
        let (s, model) = selector(30.0);
        let cfg = stack_config::default_wheelchair();
        let mut lcg = stack_prng::Lcg::new(12345u64);
        let mut rnd = || lcg.symmetric();
        let q = nalgebra::DMatrix::from_fn(2, 2, |i, j| cfg.mpc.q[i][j]);
        let r = nalgebra::DMatrix::from_fn(2, 2, |i, j| cfg.mpc.r[i][j]);
        let mut chosen = [0usize; 3];
        for _ in 0..500 {
            let w: Windows = [[0; 4].map(|_| 25.0 * rnd()), [0; 4].map(|_| 25.0 * rnd())];
            let x0 = [rnd(), rnd()];
            let reference = [rnd(), rnd()];
            let sel = s.select(|_| w, &x0, &reference);
            let mut best: Option<(u8, f64)> = None;
            for m in [0u8, 1, 2] {
                let ok = (0..=1000).all(|i| {
                    w.iter()
                        .all(|wi| interpolate(m, wi, i as f64 / 1000.0).abs() <= 30.0 + 1e-9)
                });
                if !ok {
                    continue;
                }
                let mut x = nalgebra::DVector::from_vec(x0.to_vec());
                let mut j = 0.0;
                for step in 0..5 {
                    let u = nalgebra::DVector::from_vec(
                        (0..2)
                            .map(|i| interpolate(m, &w[i], step as f64 / 5.0))
                            .collect(),
                    );
                    x = &model.a * &x + &model.b * &u;
                    let e = &x - nalgebra::DVector::from_vec(reference.to_vec());
                    j += (e.transpose() * &q * &e)[(0, 0)] + (u.transpose() * &r * &u)[(0, 0)];
                }
                if best.is_none_or(|(_, bj)| j / 5.0 < bj - 1e-12) {
                    best = Some((m, j / 5.0));
                }
            }
            let want = best.map(|b| b.0).unwrap_or(0);
            assert_eq!(sel.order, want, "windows {w:?}");
            chosen[sel.order as usize] += 1;
        }
        assert!(
            chosen.iter().filter(|&&c| c > 0).count() >= 2,
            "the test exercises several orders: {chosen:?}"
        );
    }
}
