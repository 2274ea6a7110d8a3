//! A strictly convex QP with box constraints, min 1/2 x'Px + q'x s.t. lo <= x <= hi, by the
//! primal active-set method (Nocedal & Wright, Numerical Optimization, Alg. 16.3) specialised to
//! bounds: the working set fixes variables at a bound, each iteration solves the equality-
//! constrained problem in the free variables by a Cholesky factorisation of P's free block,
//! then either steps to the first blocking bound or releases the bound with the most negative
//! multiplier. It ends at the exact optimum (up to rounding) in finitely many iterations.
//!
//! The nominal MPC's QP (20 variables at N = 10) is this problem; warm-started from the shifted
//! previous solution, a step typically needs one or two iterations.

use crate::dense;

/// Where a variable sits in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fixed {
    Free,
    Lower,
    Upper,
}

/// The solver for one Hessian P (kept with its buffers between solves).
#[derive(Debug, Clone)]
pub struct BoxQp {
    n: usize,
    p: Vec<f64>,
    state: Vec<Fixed>,
    free: Vec<usize>,
    factor: Vec<f64>,
    rhs: Vec<f64>,
    target: Vec<f64>,
    grad: Vec<f64>,
}

/// The result of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxQpSolution {
    /// The minimiser.
    pub x: Vec<f64>,
    /// Active-set iterations (equality-constrained solves).
    pub iterations: u32,
    /// 1/2 x'Px + q'x.
    pub objective: f64,
}

impl BoxQp {
    /// The solver for P (n x n, column-major, symmetric positive definite).
    pub fn new(p: &[f64], n: usize) -> Self {
        Self {
            n,
            p: p.to_vec(),
            state: vec![Fixed::Free; n],
            free: Vec::with_capacity(n),
            factor: vec![0.0; n * n],
            rhs: vec![0.0; n],
            target: vec![0.0; n],
            grad: vec![0.0; n],
        }
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solves from `start` (clipped into the box; the bounds it touches form the first working
    /// set), or from x = clip(0) without one. None if a bound is crossed (lo > hi), the data are
    /// not finite, P's free block is not positive definite, or `max_iter` is reached.
    pub fn solve(
        &mut self,
        q: &[f64],
        lo: &[f64],
        hi: &[f64],
        start: Option<&[f64]>,
        max_iter: u32,
    ) -> Option<BoxQpSolution> {
        let n = self.n;
        if q.len() != n || lo.len() != n || hi.len() != n || start.is_some_and(|s| s.len() != n) {
            return None;
        }
        if (0..n).any(|i| !(lo[i] <= hi[i]) || !q[i].is_finite()) {
            return None;
        }
        let mut x: Vec<f64> = (0..n)
            .map(|i| start.map_or(0.0, |s| s[i]).clamp(lo[i], hi[i]))
            .collect();
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        for i in 0..n {
            self.state[i] = if start.is_some() && x[i] == lo[i] {
                Fixed::Lower
            } else if start.is_some() && x[i] == hi[i] {
                Fixed::Upper
            } else {
                Fixed::Free
            };
        }
        let scale = (0..n).map(|i| self.p[i + i * n].abs()).fold(1.0, f64::max);
        let mut iterations = 0u32;
        loop {
            if iterations >= max_iter {
                return None;
            }
            iterations += 1;
            self.equality_solution(q, &x)?;
            // Step towards the equality-constrained minimiser, up to the first blocking bound.
            let mut alpha = 1.0;
            let mut blocking = None;
            for &i in &self.free {
                let p = self.target[i] - x[i];
                if p < 0.0 && x[i] + p < lo[i] {
                    let a = (lo[i] - x[i]) / p;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((i, Fixed::Lower));
                    }
                } else if p > 0.0 && x[i] + p > hi[i] {
                    let a = (hi[i] - x[i]) / p;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((i, Fixed::Upper));
                    }
                }
            }
            for &i in &self.free {
                x[i] += alpha * (self.target[i] - x[i]);
            }
            if let Some((i, side)) = blocking {
                x[i] = if side == Fixed::Lower { lo[i] } else { hi[i] };
                self.state[i] = side;
                continue;
            }
            // At the minimiser of the working set: release the worst bound, if any.
            dense::gemv(&self.p, n, n, &x, &mut self.grad);
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..n {
                let g = self.grad[i] + q[i];
                let multiplier = match self.state[i] {
                    Fixed::Free => continue,
                    Fixed::Lower => g,
                    Fixed::Upper => -g,
                };
                if multiplier < -1e-12 * scale.max(g.abs())
                    && worst.is_none_or(|(_, w)| multiplier < w)
                {
                    worst = Some((i, multiplier));
                }
            }
            match worst {
                Some((i, _)) => self.state[i] = Fixed::Free,
                None => {
                    let objective = 0.5 * dense::dot(&x, &self.grad) + dense::dot(q, &x);
                    return Some(BoxQpSolution {
                        x,
                        iterations,
                        objective,
                    });
                }
            }
        }
    }

    /// The minimiser over the free variables with the others at their bounds (as in `x`), into
    /// `target` (free entries only); None if P's free block is not positive definite.
    fn equality_solution(&mut self, q: &[f64], x: &[f64]) -> Option<()> {
        let n = self.n;
        self.free.clear();
        self.free
            .extend((0..n).filter(|&i| self.state[i] == Fixed::Free));
        let nf = self.free.len();
        if nf == 0 {
            return Some(());
        }
        for (a, &i) in self.free.iter().enumerate() {
            let mut r = -q[i];
            for j in 0..n {
                if self.state[j] != Fixed::Free {
                    r -= self.p[i + j * n] * x[j];
                }
            }
            self.rhs[a] = r;
            for (b, &j) in self.free.iter().enumerate() {
                self.factor[a + b * nf] = self.p[i + j * n];
            }
        }
        if !dense::cholesky(&mut self.factor[..nf * nf], nf) {
            return None;
        }
        dense::solve_cholesky(&self.factor[..nf * nf], nf, &mut self.rhs[..nf]);
        for (a, &i) in self.free.iter().enumerate() {
            self.target[i] = self.rhs[a];
        }
        self.rhs[..nf].iter().all(|v| v.is_finite()).then_some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd_spd(n: usize, seed: u64) -> (Vec<f64>, impl FnMut() -> f64) {
        let mut lcg = stack_prng::Lcg::new(seed);
        let mut rnd = move || lcg.symmetric();
        let a: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
        let mut p = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                p[i + j * n] = (0..n).map(|k| a[i + k * n] * a[j + k * n]).sum::<f64>()
                    + if i == j { 0.05 } else { 0.0 };
            }
        }
        (p, rnd)
    }

    /// Optimality by the KKT conditions, checked directly (not by the solver): x in the box,
    /// gradient zero on free variables, of the right sign at active bounds. Against brute force
    /// on a small problem: no box vertex/face combination does better.
    #[test]
    fn solutions_satisfy_kkt_and_beat_every_active_set() {
        for seed in 0..40u64 {
            let n = 4;
            let (p, mut rnd) = rnd_spd(n, seed);
            let q: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
            let lo = vec![-0.5; n];
            let hi = vec![0.7; n];
            let mut qp = BoxQp::new(&p, n);
            let s = qp.solve(&q, &lo, &hi, None, 100).unwrap();
            let obj = |x: &[f64]| {
                let mut px = vec![0.0; n];
                dense::gemv(&p, n, n, x, &mut px);
                0.5 * dense::dot(x, &px) + dense::dot(&q, x)
            };
            assert!((obj(&s.x) - s.objective).abs() < 1e-12 * (1.0 + s.objective.abs()));
            let mut g = vec![0.0; n];
            dense::gemv(&p, n, n, &s.x, &mut g);
            for i in 0..n {
                let gi = g[i] + q[i];
                assert!(s.x[i] >= lo[i] && s.x[i] <= hi[i]);
                if s.x[i] > lo[i] && s.x[i] < hi[i] {
                    assert!(gi.abs() < 1e-9, "seed {seed}: free gradient {gi}");
                } else if s.x[i] == lo[i] {
                    assert!(gi >= -1e-9, "seed {seed}: lower multiplier {gi}");
                } else {
                    assert!(gi <= 1e-9, "seed {seed}: upper multiplier {gi}");
                }
            }
            // Brute force over the 3^n working sets: each one's constrained minimiser, if
            // feasible, is no better.
            for code in 0..3usize.pow(n as u32) {
                let mut st = [Fixed::Free; 4];
                let mut c = code;
                for s in st.iter_mut() {
                    *s = [Fixed::Free, Fixed::Lower, Fixed::Upper][c % 3];
                    c /= 3;
                }
                let mut x = vec![0.0; n];
                for i in 0..n {
                    x[i] = match st[i] {
                        Fixed::Lower => lo[i],
                        Fixed::Upper => hi[i],
                        Fixed::Free => 0.0,
                    };
                }
                let mut other = BoxQp::new(&p, n);
                other.state.copy_from_slice(&st);
                other.equality_solution(&q, &x).unwrap();
                for i in 0..n {
                    if st[i] == Fixed::Free {
                        x[i] = other.target[i];
                    }
                }
                if (0..n).all(|i| x[i] >= lo[i] && x[i] <= hi[i]) {
                    assert!(
                        obj(&x) >= s.objective - 1e-10,
                        "seed {seed}: set {code} better"
                    );
                }
            }
        }
    }

    /// A warm start from anywhere (inside, outside, on bounds) gives the cold answer.
    #[test]
    fn warm_start_never_changes_the_answer() {
        for seed in 0..30u64 {
            let n = 12;
            let (p, mut rnd) = rnd_spd(n, 100 + seed);
            let q: Vec<f64> = (0..n).map(|_| 5.0 * rnd()).collect();
            let (lo, hi) = (vec![-1.0; n], vec![1.0; n]);
            let mut qp = BoxQp::new(&p, n);
            let cold = qp.solve(&q, &lo, &hi, None, 200).unwrap();
            let start: Vec<f64> = (0..n).map(|_| 2.0 * rnd()).collect();
            let warm = qp.solve(&q, &lo, &hi, Some(&start), 200).unwrap();
            for i in 0..n {
                assert!((cold.x[i] - warm.x[i]).abs() < 1e-10, "seed {seed}");
            }
            let again = qp.solve(&q, &lo, &hi, Some(&cold.x), 200).unwrap();
            assert_eq!(
                again.iterations, 1,
                "seed {seed}: from the optimum, one solve"
            );
        }
    }

    /// Bad data and exhausted budgets are refusals, never panics.
    #[test]
    fn bad_data_are_refused() {
        let (p, _) = rnd_spd(3, 1);
        let mut qp = BoxQp::new(&p, 3);
        let q = [1.0, -2.0, 0.5];
        assert!(qp.solve(&q, &[1.0; 3], &[-1.0; 3], None, 10).is_none());
        assert!(
            qp.solve(&[f64::NAN, 0.0, 0.0], &[-1.0; 3], &[1.0; 3], None, 10)
                .is_none()
        );
        assert!(qp.solve(&q, &[-1.0; 3], &[1.0; 3], None, 0).is_none());
        assert!(
            qp.solve(&q, &[-1.0; 3], &[1.0; 3], Some(&[f64::NAN; 3]), 10)
                .is_none()
        );
        let mut indefinite = BoxQp::new(&[1.0, 0.0, 0.0, -1.0], 2);
        assert!(
            indefinite
                .solve(&[0.0, 0.0], &[-1.0; 2], &[1.0; 2], None, 10)
                .is_none()
        );
    }
}
