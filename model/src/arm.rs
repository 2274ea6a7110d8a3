//! The flexible two-axis robot of seed 001 §2: pivot and C-arc, each a two-mass-spring joint,
//! eqs. (1)-(2), with the analytic linearisation of eq. (3) and RK4.
//!
//! State x = [q̇ (2); q̇_m (2); q (2); q_m (2)] (link velocities, motor velocities, link angles,
//! motor angles; index 0 = pivot, 1 = C-arc), input u = Γ_m (motor torques, link side), optional
//! torque disturbance added to u.
//!
//! The GE robot's inertia parameters are not public; the inertia matrix is the assumed
//! A(q) = [[a + b sin² q_1, δ cos q_1], [δ cos q_1, a_22]] of the C-arc angle q_1, the Coriolis
//! vector is derived from it by Christoffel symbols, and gravity is the gradient of
//! V(q) = g sin q_1 cos q_0, so the C-arc carries g N m at q = 0.

use nalgebra::{DMatrix, Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Number of states.
pub const NX: usize = 8;
/// Number of inputs.
pub const NU: usize = 2;

/// The model's parameters (link-side quantities), its gear and its operating point. The
/// config's `[arm]` section deserialises into this type; `stack-config` checks the ranges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmParams {
    /// J_m, kg m² per axis.
    pub jm: [f64; 2],
    /// F_v, N m s/rad per axis.
    pub fv: [f64; 2],
    /// K (joint stiffness), N m/rad per axis.
    pub k: [f64; 2],
    /// D (link damping), N m s/rad per axis.
    pub d: [f64; 2],
    /// a in a_00 = a + b sin² q_1, kg m².
    pub a00: f64,
    /// b in a_00 = a + b sin² q_1, kg m².
    pub a00_sin2: f64,
    /// δ in a_01 = δ cos q_1, kg m².
    pub a01_cos: f64,
    /// a_11, kg m².
    pub a11: f64,
    /// g: gravity torque amplitude on the C-arc, N m.
    pub gravity_nm: f64,
    /// Gear ratio n_g: the synthesis reports T_ub in motor-side units (divided by n_g²).
    pub gear_ratio: f64,
    /// Link angles of the operating point (an equilibrium): where the controllers are
    /// synthesised and the simulated arm starts at rest, rad.
    pub operating_point_rad: [f64; 2],
}

impl ArmParams {
    /// The assumed parameter set (flexible modes near 12 and 13 Hz).
    pub const ASSUMED: ArmParams = ArmParams {
        jm: [32.0, 32.0],
        fv: [160.0, 160.0],
        k: [2e5, 1.5e5],
        d: [200.0, 150.0],
        a00: 300.0,
        a00_sin2: 150.0,
        a01_cos: 40.0,
        a11: 150.0,
        gravity_nm: 200.0,
        gear_ratio: 400.0,
        operating_point_rad: [0.0, 0.0],
    };

    /// The same robot with K and J_m scaled (seed 001 Table 1's structured perturbations).
    pub fn scaled(self, k_factor: f64, jm_factor: f64) -> Self {
        Self {
            k: self.k.map(|v| v * k_factor),
            jm: self.jm.map(|v| v * jm_factor),
            ..self
        }
    }

    /// A(q) of eq. (1).
    pub fn inertia(&self, q: &[f64]) -> Matrix2<f64> {
        let (s, c) = q[1].sin_cos();
        let a01 = self.a01_cos * c;
        Matrix2::new(self.a00 + self.a00_sin2 * s * s, a01, a01, self.a11)
    }

    /// ∂A/∂q_1 (A does not depend on q_0).
    fn inertia_derivative(&self, q: &[f64]) -> Matrix2<f64> {
        let s = q[1].sin();
        let d01 = -self.a01_cos * s;
        Matrix2::new(self.a00_sin2 * (2.0 * q[1]).sin(), d01, d01, 0.0)
    }

    /// C(q, q̇) of eq. (1): c_i = Σ_jk ½(∂a_ij/∂q_k + ∂a_ik/∂q_j − ∂a_jk/∂q_i) q̇_j q̇_k.
    pub fn coriolis(&self, q: &[f64], qd: &[f64]) -> Vector2<f64> {
        let b2 = self.a00_sin2 * (2.0 * q[1]).sin();
        let ds = self.a01_cos * q[1].sin();
        Vector2::new(
            b2 * qd[0] * qd[1] - ds * qd[1] * qd[1],
            -0.5 * b2 * qd[0] * qd[0],
        )
    }

    /// Q(q) of eq. (1): ∇V with V = g sin q_1 cos q_0.
    pub fn gravity(&self, q: &[f64]) -> Vector2<f64> {
        let g = self.gravity_nm;
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        Vector2::new(-g * s1 * s0, g * c1 * c0)
    }

    /// Eq. (2): ẋ for state x, torque u (disturbance included by the caller).
    pub fn derivative(&self, x: &[f64; NX], u: &[f64; NU]) -> [f64; NX] {
        let (qd, qmd, q, qm) = (&x[0..2], &x[2..4], &x[4..6], &x[6..8]);
        let spring = Vector2::new(self.k[0] * (qm[0] - q[0]), self.k[1] * (qm[1] - q[1]));
        let rhs = spring
            - Vector2::new(self.d[0] * qd[0], self.d[1] * qd[1])
            - self.coriolis(q, qd)
            - self.gravity(q);
        let qdd = self
            .inertia(q)
            .lu()
            .solve(&rhs)
            .unwrap_or_else(Vector2::zeros);
        let qmdd = [
            (u[0] - self.fv[0] * qmd[0] - spring[0]) / self.jm[0],
            (u[1] - self.fv[1] * qmd[1] - spring[1]) / self.jm[1],
        ];
        [
            qdd[0], qdd[1], qmdd[0], qmdd[1], qd[0], qd[1], qmd[0], qmd[1],
        ]
    }

    /// The equilibrium at link angles q: q_m = q + K⁻¹ Q(q), u = Q(q), velocities zero.
    pub fn equilibrium(&self, q: [f64; 2]) -> ([f64; NX], [f64; NU]) {
        let g = self.gravity(&q);
        let qm = [q[0] + g[0] / self.k[0], q[1] + g[1] / self.k[1]];
        ([0.0, 0.0, 0.0, 0.0, q[0], q[1], qm[0], qm[1]], [g[0], g[1]])
    }

    /// Eq. (3): the analytic Jacobians (A_c, B_c) of eq. (2) at (x, u), any state.
    pub fn jacobians(&self, x: &[f64; NX], u: &[f64; NU]) -> (DMatrix<f64>, DMatrix<f64>) {
        let (qd, q) = (&x[0..2], &x[4..6]);
        let m = self.inertia(q);
        let minv = m.try_inverse().unwrap_or_else(Matrix2::zeros);
        let qdd = Vector2::new(self.derivative(x, u)[0], self.derivative(x, u)[1]);
        let kd = Matrix2::new(self.k[0], 0.0, 0.0, self.k[1]);
        let s2 = (2.0 * q[1]).sin();
        let c2 = (2.0 * q[1]).cos();
        let b = self.a00_sin2;
        let dl = self.a01_cos;
        // ∂c/∂q̇ and ∂c/∂q_1 (c does not depend on q_0).
        let dc_dqd = Matrix2::new(
            b * s2 * qd[1],
            b * s2 * qd[0] - 2.0 * dl * q[1].sin() * qd[1],
            -b * s2 * qd[0],
            0.0,
        );
        let dc_dq1 = Vector2::new(
            2.0 * b * c2 * qd[0] * qd[1] - dl * q[1].cos() * qd[1] * qd[1],
            -b * c2 * qd[0] * qd[0],
        );
        let g = self.gravity_nm;
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        let dg_dq = Matrix2::new(-g * s1 * c0, -g * c1 * s0, -g * c1 * s0, -g * s1 * c0);
        // ∂q̈/∂q = M⁻¹(−K − ∂c/∂q − ∂Q/∂q) − M⁻¹ (∂M/∂q_j) q̈ in column j.
        let mut dr_dq = -kd - dg_dq;
        dr_dq[(0, 1)] -= dc_dq1[0];
        dr_dq[(1, 1)] -= dc_dq1[1];
        let mut dqdd_dq = minv * dr_dq;
        let dm_qdd = minv * (self.inertia_derivative(q) * qdd);
        dqdd_dq[(0, 1)] -= dm_qdd[0];
        dqdd_dq[(1, 1)] -= dm_qdd[1];
        let dqdd_dqd = minv * (-Matrix2::new(self.d[0], 0.0, 0.0, self.d[1]) - dc_dqd);
        let dqdd_dqm = minv * kd;

        let mut a = DMatrix::zeros(NX, NX);
        for i in 0..2 {
            for j in 0..2 {
                a[(i, j)] = dqdd_dqd[(i, j)];
                a[(i, 4 + j)] = dqdd_dq[(i, j)];
                a[(i, 6 + j)] = dqdd_dqm[(i, j)];
            }
            let (jm, k) = (self.jm[i], self.k[i]);
            a[(2 + i, 2 + i)] = -self.fv[i] / jm;
            a[(2 + i, 4 + i)] = k / jm;
            a[(2 + i, 6 + i)] = -k / jm;
            a[(4 + i, i)] = 1.0;
            a[(6 + i, 2 + i)] = 1.0;
        }
        let mut bm = DMatrix::zeros(NX, NU);
        bm[(2, 0)] = 1.0 / self.jm[0];
        bm[(3, 1)] = 1.0 / self.jm[1];
        (a, bm)
    }

    /// Central-difference Jacobians of eq. (2) (the check of [`ArmParams::jacobians`]).
    pub fn numeric_jacobians(&self, x: &[f64; NX], u: &[f64; NU]) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut a = DMatrix::zeros(NX, NX);
        let mut b = DMatrix::zeros(NX, NU);
        for j in 0..NX {
            let h = 1e-6 * x[j].abs().max(1e-2);
            let (mut xp, mut xm) = (*x, *x);
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (self.derivative(&xp, u), self.derivative(&xm, u));
            for i in 0..NX {
                a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        for j in 0..NU {
            let h = 1e-3;
            let (mut up, mut um) = (*u, *u);
            up[j] += h;
            um[j] -= h;
            let (fp, fm) = (self.derivative(x, &up), self.derivative(x, &um));
            for i in 0..NX {
                b[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        (a, b)
    }
}

/// One classical RK4 step of eq. (2) with the input held.
pub fn rk4_step(p: &ArmParams, x: &[f64; NX], u: &[f64; NU], dt: f64) -> [f64; NX] {
    let add = |a: &[f64; NX], k: &[f64; NX], h: f64| {
        let mut r = *a;
        for i in 0..NX {
            r[i] += h * k[i];
        }
        r
    };
    let k1 = p.derivative(x, u);
    let k2 = p.derivative(&add(x, &k1, dt / 2.0), u);
    let k3 = p.derivative(&add(x, &k2, dt / 2.0), u);
    let k4 = p.derivative(&add(x, &k3, dt), u);
    let mut r = *x;
    for i in 0..NX {
        r[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    r
}

/// The measurement of seed 001 §3: motor angles q_m and link accelerations q̈ (z = [q_m; q̈]).
pub fn measure(p: &ArmParams, x: &[f64; NX], u: &[f64; NU]) -> [f64; 4] {
    let dx = p.derivative(x, u);
    [x[6], x[7], dx[0], dx[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states() -> Vec<([f64; NX], [f64; NU])> {
        vec![
            ArmParams::ASSUMED.equilibrium([0.0, 0.0]),
            ArmParams::ASSUMED.equilibrium([0.3, -0.7]),
            (
                [0.4, -0.9, 0.2, 1.1, 0.25, -0.6, 0.251, -0.599],
                [30.0, -120.0],
            ),
            ([-1.3, 0.7, -0.5, 0.4, 1.2, 2.1, 1.199, 2.102], [0.0, 80.0]),
        ]
    }

    #[test]
    fn equilibrium_is_at_rest() {
        let p = ArmParams::ASSUMED;
        for q in [[0.0, 0.0], [0.3, -0.7], [-1.0, 1.4]] {
            let (x, u) = p.equilibrium(q);
            let dx = p.derivative(&x, &u);
            assert!(dx.iter().all(|v| v.abs() < 1e-9), "{dx:?}");
        }
    }

    #[test]
    fn analytic_jacobians_match_central_differences() {
        let p = ArmParams::ASSUMED;
        for (x, u) in states() {
            let (a, b) = p.jacobians(&x, &u);
            let (an, bn) = p.numeric_jacobians(&x, &u);
            let err = (&a - &an).amax() / a.amax();
            assert!(err < 1e-7, "A relative error {err}");
            assert!((&b - &bn).amax() < 1e-9);
        }
    }

    #[test]
    fn conserves_energy_without_damping_and_gravity() {
        // Coriolis derived from A(q) is power-neutral: with D = F_v = 0, u = 0, g = 0 the kinetic
        // plus spring energy is constant (RK4 at 0.1 ms over 1 s).
        let p = ArmParams {
            d: [0.0; 2],
            fv: [0.0; 2],
            gravity_nm: 0.0,
            ..ArmParams::ASSUMED
        };
        let energy = |x: &[f64; NX]| {
            let qd = Vector2::new(x[0], x[1]);
            let kin = 0.5 * (qd.transpose() * p.inertia(&x[4..6]) * qd)[0]
                + 0.5 * (p.jm[0] * x[2] * x[2] + p.jm[1] * x[3] * x[3]);
            let spring = 0.5 * (p.k[0] * (x[6] - x[4]).powi(2) + p.k[1] * (x[7] - x[5]).powi(2));
            kin + spring
        };
        let mut x = [1.5, -2.0, 0.5, 1.0, 0.2, 0.8, 0.21, 0.79];
        let e0 = energy(&x);
        for _ in 0..10_000 {
            x = rk4_step(&p, &x, &[0.0, 0.0], 1e-4);
        }
        assert!(
            (energy(&x) - e0).abs() < 1e-6 * e0,
            "{} vs {e0}",
            energy(&x)
        );
    }

    #[test]
    fn flexible_modes_near_12_and_13_hz() {
        let p = ArmParams::ASSUMED;
        let (x, u) = p.equilibrium([0.0, 0.0]);
        let (a, _) = p.jacobians(&x, &u);
        let mut hz: Vec<f64> = a
            .complex_eigenvalues()
            .iter()
            .filter(|e| e.im > 1.0)
            .map(|e| e.norm() / (2.0 * std::f64::consts::PI))
            .collect();
        hz.sort_by(f64::total_cmp);
        assert_eq!(hz.len(), 2, "{hz:?}");
        assert!(
            (hz[0] - 12.0).abs() < 0.5 && (hz[1] - 13.2).abs() < 0.5,
            "{hz:?}"
        );
    }
}
