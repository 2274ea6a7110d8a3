//! The linear design model of seed 001 eqs. (3) and (9): the Jacobians of eq. (2) at an
//! equilibrium, the measurements z = [q_m; q̈], ZOH at T_s, and the steady-state maps of a
//! motor-angle set-point.

use crate::SynthError;
use nalgebra::DMatrix;
use stack_model::arm::{ArmParams, NU, NX};
use stack_model::linear::zoh;

/// Number of measurements z = [q_m (2); q̈ (2)].
pub const NZ: usize = 4;
/// Number of controlled outputs y = q_m (the set-point r has this size too).
pub const NY: usize = 2;

/// Eq. (3) and (9) at one operating point.
#[derive(Debug, Clone)]
pub struct Linearized {
    /// Operating state x0 (an equilibrium).
    pub x0: [f64; NX],
    /// Operating input u0 (the gravity torque).
    pub u0: [f64; NU],
    /// A_c.
    pub ac: DMatrix<f64>,
    /// B_c.
    pub bc: DMatrix<f64>,
    /// C_y: y = q_m.
    pub cy: DMatrix<f64>,
    /// C_z = [C_y; C_q̈], C_q̈ the first two rows of A_c.
    pub cz: DMatrix<f64>,
    /// Sampling period T_s, s.
    pub ts: f64,
    /// A_d (ZOH).
    pub ad: DMatrix<f64>,
    /// B_d (ZOH).
    pub bd: DMatrix<f64>,
    /// N_x: steady state x_ss = N_x r of a set-point r of y (deviations).
    pub nx: DMatrix<f64>,
    /// N_u: steady input u_ss = N_u r.
    pub nu: DMatrix<f64>,
}

impl Linearized {
    /// Linearises `p` at the equilibrium with link angles `q` and discretises at `ts`.
    pub fn new(p: &ArmParams, q: [f64; 2], ts: f64) -> Result<Self, SynthError> {
        let (x0, u0) = p.equilibrium(q);
        let (ac, bc) = p.jacobians(&x0, &u0);
        let mut cy = DMatrix::zeros(NY, NX);
        cy[(0, 6)] = 1.0;
        cy[(1, 7)] = 1.0;
        let mut cz = DMatrix::zeros(NZ, NX);
        cz.view_mut((0, 0), (NY, NX)).copy_from(&cy);
        cz.view_mut((NY, 0), (2, NX))
            .copy_from(&ac.view((0, 0), (2, NX)));
        let d = zoh(&ac, &bc, ts);
        // [[A_c, B_c], [C_y, 0]] [N_x; N_u] = [0; I].
        let mut m = DMatrix::zeros(NX + NY, NX + NU);
        m.view_mut((0, 0), (NX, NX)).copy_from(&ac);
        m.view_mut((0, NX), (NX, NU)).copy_from(&bc);
        m.view_mut((NX, 0), (NY, NX)).copy_from(&cy);
        let mut rhs = DMatrix::zeros(NX + NY, NY);
        rhs.view_mut((NX, 0), (NY, NY)).fill_with_identity();
        let s = m.lu().solve(&rhs).ok_or_else(|| {
            SynthError::Numerics("steady state: transmission zero at s = 0".into())
        })?;
        Ok(Self {
            x0,
            u0,
            ac,
            bc,
            cy,
            cz,
            ts,
            ad: d.a,
            bd: d.b,
            nx: s.rows(0, NX).into_owned(),
            nu: s.rows(NX, NU).into_owned(),
        })
    }

    /// z0: the measurement at the operating point.
    pub fn z0(&self) -> Vec<f64> {
        vec![self.x0[6], self.x0[7], 0.0, 0.0]
    }

    /// S: picks the motor angles out of z.
    pub fn select_y(&self) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(NY, NZ);
        s[(0, 0)] = 1.0;
        s[(1, 1)] = 1.0;
        s
    }
}
