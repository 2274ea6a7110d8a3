//! Sums over four lanes: the online decision's inner loops (the SVM's squared distances, the
//! window covariance's dot products and channel means, the band-pass FIR's taps) as independent
//! partial sums the compiler vectorises, instead of one chain of dependent additions. The
//! result may differ from the sequential sum in its last bits only.

/// a · b.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    fold(a, b, |p, q| p * q)
}

/// |a - b|².
pub fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    fold(a, b, |p, q| (p - q) * (p - q))
}

/// Σ a_i, in four lanes: the window mean of the covariance, whose sequential sum (one chain
/// of 320 dependent additions per channel) cost about as much as the covariance's 91 dot
/// products.
pub fn sum(a: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let (h, t) = a.as_chunks::<4>();
    for p in h {
        for l in 0..4 {
            lanes[l] += p[l];
        }
    }
    (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + t.iter().sum::<f64>()
}

/// Σ f(a_i, b_i) over the common length, in four lanes.
#[inline(always)]
fn fold(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0f64; 4];
    let (ha, ta) = a.as_chunks::<4>();
    let (hb, tb) = b.as_chunks::<4>();
    for (p, q) in ha.iter().zip(hb) {
        for l in 0..4 {
            lanes[l] += f(p[l], q[l]);
        }
    }
    let tail: f64 = ta.iter().zip(tb).map(|(&p, &q)| f(p, q)).sum();
    (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the plain sequential sums, for lengths with and without a tail after the lanes.
    #[test]
    fn equal_the_sequential_sums() {
        for n in [0usize, 1, 3, 4, 5, 8, 13, 96, 320] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
            let d: f64 = a.iter().zip(&b).map(|(p, q)| (p - q) * (p - q)).sum();
            let s: f64 = a.iter().zip(&b).map(|(p, q)| p * q).sum();
            let scale: f64 = a.iter().zip(&b).map(|(p, q)| (p * q).abs()).sum::<f64>() + 1.0;
            assert!(
                (squared_distance(&a, &b) - d).abs() <= 1e-13 * d.max(1.0),
                "n {n}"
            );
            assert!((dot(&a, &b) - s).abs() <= 1e-13 * scale, "n {n}");
            let total: f64 = a.iter().sum();
            let size: f64 = a.iter().map(|p| p.abs()).sum::<f64>() + 1.0;
            assert!((sum(&a) - total).abs() <= 1e-13 * size, "n {n}");
        }
    }
}
