//! The disturbance bound P_w from the parameter box of seed 000 §6 (l in [0.08, 0.12],
//! c in [0.03, 0.07]).
//!
//! For every (l, c) on a grid over the box, the ZOH model (A, B) differs from the nominal one by
//! (dA, dB); the model error acting on the state is w = dA x + dB u (eq. 3's L Delta (R_A x + R_B u)
//! with L = I). Over an operating envelope |v| <= v_max, |omega| <= omega_max, |u_i| <= u_max each
//! component is bounded by |w_i| <= sum_j max|dA_ij| x_max_j + sum_j max|dB_ij| u_max = a_i, and the
//! box |w_i| <= a_i lies inside the ellipse w' P_w w <= 1 with P_w = diag(1 / (2 a_i^2)). This bound
//! is conservative (it takes the worst entry, state and input at once); `scale` lets a study shrink
//! it towards the model error actually seen in a manoeuvre.

use nalgebra::DMatrix;
use stack_model::linear::wheelchair_zoh;
use stack_model::wheelchair::WheelchairParams;

/// The derived bound.
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceBound {
    /// Per-step box half-widths (a_v, a_omega).
    pub half_widths: [f64; 2],
    /// P_w.
    pub p_w: DMatrix<f64>,
    /// Largest entry deviations of A and B over the box.
    pub max_da: DMatrix<f64>,
    /// Largest entry deviations of B.
    pub max_db: DMatrix<f64>,
}

/// Derives P_w for the nominal `params`, the box `l_range` x `c_range`, period `dt` and envelope.
pub fn derive(
    params: &WheelchairParams,
    l_range: [f64; 2],
    c_range: [f64; 2],
    dt: f64,
    envelope: [f64; 2],
    u_max: f64,
    scale: f64,
) -> DisturbanceBound {
    let nominal = wheelchair_zoh(params, dt);
    let mut max_da = DMatrix::zeros(2, 2);
    let mut max_db = DMatrix::zeros(2, 2);
    let steps = 40;
    for i in 0..=steps {
        for j in 0..=steps {
            let l = l_range[0] + (l_range[1] - l_range[0]) * i as f64 / steps as f64;
            let c = c_range[0] + (c_range[1] - c_range[0]) * j as f64 / steps as f64;
            let m = wheelchair_zoh(&params.with_perturbation(l, c), dt);
            max_da = max_da.zip_map(&(&m.a - &nominal.a), |acc: f64, d: f64| acc.max(d.abs()));
            max_db = max_db.zip_map(&(&m.b - &nominal.b), |acc: f64, d: f64| acc.max(d.abs()));
        }
    }
    let half = [0, 1].map(|r| {
        scale
            * ((0..2).map(|c| max_da[(r, c)] * envelope[c]).sum::<f64>()
                + (0..2).map(|c| max_db[(r, c)] * u_max).sum::<f64>())
    });
    let p_w = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(
        half.iter().map(|a| 1.0 / (2.0 * a * a)).collect(),
    ));
    DisturbanceBound {
        half_widths: half,
        p_w,
        max_da,
        max_db,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_inside_the_ellipse_and_grid_bounds_every_model() {
        let cfg = stack_config::default_wheelchair();
        let p = cfg.model;
        let b = derive(&p, [0.08, 0.12], [0.03, 0.07], 0.1, [1.2, 1.5], 30.0, 1.0);
        // Corners of the box are on the ellipse boundary's inside (value 1/2 + 1/2 = 1).
        let corner = nalgebra::DVector::from_vec(b.half_widths.to_vec());
        assert!(((corner.transpose() * &b.p_w * &corner)[(0, 0)] - 1.0).abs() < 1e-12);
        // Random models in the box deviate by no more than the bound (up to grid resolution).
        let nominal = wheelchair_zoh(&p, 0.1);
        for (l, c) in [(0.0812, 0.0333), (0.119, 0.0689), (0.1003, 0.0301)] {
            let m = wheelchair_zoh(&p.with_perturbation(l, c), 0.1);
            for i in 0..2 {
                for j in 0..2 {
                    assert!(
                        (m.a[(i, j)] - nominal.a[(i, j)]).abs() <= b.max_da[(i, j)] * 1.01 + 1e-15
                    );
                    assert!(
                        (m.b[(i, j)] - nominal.b[(i, j)]).abs() <= b.max_db[(i, j)] * 1.01 + 1e-15
                    );
                }
            }
        }
        assert!(b.half_widths.iter().all(|&a| a > 0.0));
    }
}
