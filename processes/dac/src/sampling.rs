//! Sampling functions of the adaptive DA converter (seed 000 §5.2, eqs. 27-28).
//!
//! The spline ("fluency") sampling functions of Toraichi's school, with the sampling interval
//! normalised to 1: order m = 0 is the staircase, m = 1 the first-order (hat) function, m = 2 the
//! quadratic fluency sampling function H(t) with support [-2, 2] (C^1, piecewise quadratic on
//! half-unit pieces; `docs/design/dac.md`, WO 99/38090). Each is interpolatory (1 at its own
//! sample, 0 at the others); the tests check that, partition of unity, polynomial reproduction and
//! the continuity class rather than trusting the formulas.

/// The sampling function psi_m(t) of order `m` (eq. 27); 0 outside its support. For m = 0 the
/// support is [0, 1) (the staircase holds the sample to its right).
pub fn psi(m: u8, t: f64) -> f64 {
    match m {
        0 => {
            if (0.0..1.0).contains(&t) {
                1.0
            } else {
                0.0
            }
        }
        1 => (1.0 - t.abs()).max(0.0),
        _ => quadratic_fluency(t),
    }
}

/// H(t), the quadratic fluency sampling function.
fn quadratic_fluency(t: f64) -> f64 {
    let q = |a: f64, b: f64, c: f64| (a * t * t + b * t + c) / 4.0;
    match t {
        t if !(-2.0..=2.0).contains(&t) => 0.0,
        t if t < -1.5 => q(-1.0, -4.0, -4.0),
        t if t < -1.0 => q(3.0, 8.0, 5.0),
        t if t < -0.5 => q(5.0, 12.0, 7.0),
        t if t < 0.5 => q(-7.0, 0.0, 4.0),
        t if t < 1.0 => q(5.0, -12.0, 7.0),
        t if t < 1.5 => q(3.0, -8.0, 5.0),
        _ => q(-1.0, 4.0, -4.0),
    }
}

/// The interpolant of order `m` at k + a (0 <= a <= 1) from the window
/// `w = [u(k-1), u(k), u(k+1|k), u(k+2|k)]` (eq. 28: the predicted inputs are the virtual future
/// samples; the quadratic function's support needs u(k-1) as well).
pub fn interpolate(m: u8, w: &[f64; 4], a: f64) -> f64 {
    match m {
        0 => w[1],
        1 => (1.0 - a) * w[1] + a * w[2],
        _ => {
            w[0] * psi(2, 1.0 + a)
                + w[1] * psi(2, a)
                + w[2] * psi(2, 1.0 - a)
                + w[3] * psi(2, 2.0 - a)
        }
    }
}

/// Extremes of the interpolant over the interval [0, 1] (for the input-constraint check of step
/// 3): the window's end points and, for m = 2, the stationary points of each quadratic piece.
pub fn range(m: u8, w: &[f64; 4]) -> (f64, f64) {
    let mut pts = vec![interpolate(m, w, 0.0), interpolate(m, w, 1.0)];
    if m == 0 {
        pts.truncate(1);
    }
    if m >= 2 {
        // On [0, 1/2] and [1/2, 1] the interpolant is one quadratic each; evaluate a dense set of
        // candidate points including the exact vertex of each piece.
        for (lo, hi) in [(0.0, 0.5), (0.5, 1.0)] {
            let (f0, fm, f1) = (
                interpolate(m, w, lo),
                interpolate(m, w, 0.5 * (lo + hi)),
                interpolate(m, w, hi),
            );
            pts.push(interpolate(m, w, 0.5));
            // Vertex of the parabola through the three points (in the local coordinate s in [0, 1]).
            let a2 = 2.0 * (f0 - 2.0 * fm + f1);
            let a1 = -3.0 * f0 + 4.0 * fm - f1;
            if a2.abs() > 1e-300 {
                let s = -a1 / (2.0 * a2);
                if (0.0..=1.0).contains(&s) {
                    pts.push(interpolate(m, w, lo + s * (hi - lo)));
                }
            }
        }
    }
    pts.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
            (lo.min(p), hi.max(p))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORDERS: [u8; 3] = [0, 1, 2];

    #[test]
    fn interpolatory_at_the_samples() {
        for m in ORDERS {
            assert_eq!(psi(m, 0.0), 1.0, "m = {m}");
            for l in [-2.0, -1.0, 1.0, 2.0] {
                assert_eq!(psi(m, l), 0.0, "m = {m}, t = {l}");
            }
        }
    }

    #[test]
    fn partition_of_unity_and_polynomial_reproduction() {
        for m in ORDERS {
            for i in 0..100 {
                let t = -3.0 + 6.0 * i as f64 / 99.0 + 1e-3;
                for degree in 0..=m as i32 {
                    let sum: f64 = (-6..=6)
                        .map(|l| (l as f64).powi(degree) * psi(m, t - l as f64))
                        .sum();
                    // The staircase reproduces constants in the sense u(t) = u(floor t).
                    let want = if m == 0 {
                        t.floor().powi(degree)
                    } else {
                        t.powi(degree)
                    };
                    assert!(
                        (sum - want).abs() < 1e-12,
                        "m = {m}, degree {degree}, t = {t}: {sum} vs {want}"
                    );
                }
            }
        }
    }

    fn derivative(m: u8, t: f64, h: f64) -> (f64, f64) {
        (
            (psi(m, t) - psi(m, t - h)) / h,
            (psi(m, t + h) - psi(m, t)) / h,
        )
    }

    #[test]
    fn continuity_class_at_the_knots() {
        let h = 1e-7;
        for k in [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0] {
            // m = 2: continuous and continuously differentiable everywhere (C^1).
            assert!(
                (psi(2, k - h) - psi(2, k + h)).abs() < 1e-6,
                "H continuous at {k}"
            );
            let (l, r) = derivative(2, k, h);
            assert!((l - r).abs() < 1e-5, "H' continuous at {k}: {l} vs {r}");
        }
        // m = 1: continuous (C^0) but its derivative jumps at the integer knots.
        for k in [-1.0, 0.0, 1.0] {
            assert!((psi(1, k - h) - psi(1, k + h)).abs() < 1e-6);
        }
        let (l, r) = derivative(1, 0.0, h);
        assert!((l - r).abs() > 1.0, "hat is not C^1 at 0");
        // m = 0: jumps.
        assert!((psi(0, -h) - psi(0, h)).abs() > 0.5);
    }

    #[test]
    fn window_interpolation_matches_the_sum_of_shifted_functions() {
        let w = [0.3, -1.2, 2.5, 0.7];
        for m in ORDERS {
            for i in 0..=10 {
                let a = i as f64 / 10.0 * 0.999;
                let direct: f64 = (0..4).map(|j| w[j] * psi(m, a - (j as f64 - 1.0))).sum();
                assert!(
                    (interpolate(m, &w, a) - direct).abs() < 1e-12,
                    "m = {m}, a = {a}"
                );
            }
        }
    }

    #[test]
    fn range_brackets_a_dense_evaluation() {
        let w = [0.0, 1.0, -1.0, 3.0];
        for m in ORDERS {
            let (lo, hi) = range(m, &w);
            for i in 0..=1000 {
                let v = interpolate(m, &w, i as f64 / 1000.0 * if m == 0 { 0.999 } else { 1.0 });
                assert!(
                    v >= lo - 1e-12 && v <= hi + 1e-12,
                    "m = {m}: {v} outside [{lo}, {hi}]"
                );
            }
        }
        // The quadratic overshoots the samples: its maximum exceeds max(u(k), u(k+1)).
        let (_, hi) = range(2, &[-1.0, 1.0, 1.0, -1.0]);
        assert!(hi > 1.0);
    }
}
