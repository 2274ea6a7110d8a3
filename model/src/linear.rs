//! The linear model of eq. (1) and its zero-order-hold discretisation: the single source of the
//! model for the MPC and for the DAC's internal model.

use crate::wheelchair::WheelchairParams;
use nalgebra::DMatrix;

/// A discrete-time linear model x(k+1) = A x(k) + B u(k) (seed 000 eq. 5, without uncertainty).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteModel {
    /// A.
    pub a: DMatrix<f64>,
    /// B.
    pub b: DMatrix<f64>,
    /// Sampling period, s.
    pub dt: f64,
}

/// The continuous matrices of eq. (1): (A_c, B_c) for state (v, omega), input (u_r, u_l).
pub fn continuous(p: &WheelchairParams) -> (DMatrix<f64>, DMatrix<f64>) {
    let k = p.coefficients();
    let a = DMatrix::from_row_slice(2, 2, &[k.a1, 0.0, 0.0, k.a2]);
    let b = DMatrix::from_row_slice(2, 2, &[k.b1, k.b1, k.b2, -k.b2]);
    (a, b)
}

/// Zero-order-hold discretisation: exp([[A_c, B_c], [0, 0]] dt) = [[A, B], [0, I]].
pub fn zoh(ac: &DMatrix<f64>, bc: &DMatrix<f64>, dt: f64) -> DiscreteModel {
    let (n, m) = (ac.nrows(), bc.ncols());
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(ac * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(bc * dt));
    let e = aug.exp();
    DiscreteModel {
        a: e.view((0, 0), (n, n)).into_owned(),
        b: e.view((0, n), (n, m)).into_owned(),
        dt,
    }
}

/// The wheelchair's (v, omega) model discretised at `dt` with ZOH.
pub fn wheelchair_zoh(p: &WheelchairParams, dt: f64) -> DiscreteModel {
    let (a, b) = continuous(p);
    zoh(&a, &b, dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_golden::matrix as mat;
    use stack_golden::wheelchair_zoh::Golden;
    fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).amax() / b.amax().max(1e-300)
    }

    /// ZOH against scipy.signal.cont2discrete (tests/golden/wheelchair_zoh.json, made by
    /// tools/reference/make_golden.py).
    #[test]
    fn zoh_matches_scipy() {
        let golden: Golden = stack_golden::load("wheelchair_zoh.json");
        assert!(golden.cases.len() >= 10);
        for c in &golden.cases {
            let (ac, bc) = match &c.params {
                Some(p) => {
                    let params = WheelchairParams {
                        mass: p.M,
                        wheel_inertia: p.Iw,
                        yaw_inertia: p.Iv,
                        wheel_radius: p.r,
                        half_track: p.l,
                        friction: p.c,
                    };
                    let (ac, bc) = continuous(&params);
                    assert!(rel_err(&ac, &mat(&c.Ac)) < 1e-13, "{}: Ac", c.label);
                    assert!(rel_err(&bc, &mat(&c.Bc)) < 1e-13, "{}: Bc", c.label);
                    (ac, bc)
                }
                None => (mat(&c.Ac), mat(&c.Bc)),
            };
            let d = zoh(&ac, &bc, c.dt);
            // `got` against the golden `want`, named `what` in the failure.
            let close = |got: &DMatrix<f64>, want: &[Vec<f64>], what: &str| {
                assert!(
                    rel_err(got, &mat(want)) < 1e-12,
                    "{}: {what} {} vs {:?}",
                    c.label,
                    got,
                    want
                );
            };
            close(&d.a, &c.Ad, "Ad");
            close(&d.b, &c.Bd, "Bd");
        }
    }
}
