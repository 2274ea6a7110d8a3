//! Sampling functions of the DA converter (seed 000 §5.2, eq. 27).
//!
//! Only order m = 0, the staircase (zero-order hold), is built so far; the adaptive selection
//! among m = 0, 1, 2 plugs in here: [`interpolate`] takes the order, the plan's samples around
//! the interval and the position inside it.

/// Evaluates the interpolant of order `order` at `k + a` (0 <= a < 1) from the samples
/// `samples[j] = u(k + j - 1)` for j = 0..4 (that is u(k-1), u(k), u(k+1|k), u(k+2|k); the window
/// a quadratic spline needs). Order 0 is the staircase psi_0(t) = 1 on [0, 1): u(k).
pub fn interpolate(order: u8, samples: &[f64; 4], a: f64) -> f64 {
    // Orders 1 and 2 are refused by config validation until the adaptive DAC is built.
    let _ = (order, a);
    samples[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staircase_holds_the_current_sample() {
        let s = [1.0, 2.0, 3.0, 4.0];
        for a in [0.0, 0.3, 0.999] {
            assert_eq!(interpolate(0, &s, a), 2.0);
        }
    }
}
