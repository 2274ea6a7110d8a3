//! Closed loops of the discrete plant (ZOH model, eq. 9) with any controller from [z; r] to u,
//! for the frequency analysis of seed 001 §5.2: the perturbation b is added to the measured
//! motor angles (Fig. 3-4); T_ub is the transfer from b to the plant input, T_yb (the
//! complementary sensitivity) from b to the motor angles.

use crate::lti::Ss;
use crate::model::{Linearized, NY, NZ};
use nalgebra::DMatrix;
use stack_model::arm::{NU, NX};

/// Which closed-loop transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transfer {
    /// b -> u (additive uncertainty, Fig. 3, 6, 7).
    Ub,
    /// b -> y = q_m (complementary sensitivity, multiplicative uncertainty, Fig. 4, 8).
    Yb,
    /// r -> y (set-point tracking).
    Yr,
}

/// A first-order weight W(z) = (1 − a z⁻¹) / k on every channel (seed 001 §5.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weight {
    /// a.
    pub a: f64,
    /// k.
    pub k: f64,
}

impl Weight {
    /// The weight of a config pair [a, k].
    pub fn from_pair([a, k]: [f64; 2]) -> Self {
        Self { a, k }
    }

    /// State space of W on `channels` channels: (0, I, −(a/k) I, (1/k) I).
    pub fn ss(&self, channels: usize, dt: f64) -> Ss {
        let i = DMatrix::<f64>::identity(channels, channels);
        Ss {
            a: DMatrix::zeros(channels, channels),
            b: i.clone(),
            c: &i * (-self.a / self.k),
            d: &i / self.k,
            dt,
        }
    }
}

/// Plant (ZOH) in closed loop with `ctrl` (inputs [z; r], output u): the chosen transfer.
pub fn closed_loop(lin: &Linearized, ctrl: &Ss, t: Transfer) -> Ss {
    let nc = ctrl.order();
    let n = NX + nc;
    let dz = ctrl.d.columns(0, NZ).into_owned();
    let bz = ctrl.b.columns(0, NZ).into_owned();
    // Exogenous input w enters z (b on the motor angles) or r.
    let (ez, er) = match t {
        Transfer::Ub | Transfer::Yb => {
            let mut e = DMatrix::zeros(NZ, NY);
            e[(0, 0)] = 1.0;
            e[(1, 1)] = 1.0;
            (e, DMatrix::zeros(NY, NY))
        }
        Transfer::Yr => (DMatrix::zeros(NZ, NY), DMatrix::identity(NY, NY)),
    };
    let dr = ctrl.d.columns(NZ, NY).into_owned();
    let br = ctrl.b.columns(NZ, NY).into_owned();
    // u = C_c xc + D_z (C_z x + E_z w) + D_r E_r w.
    let u_x = &dz * &lin.cz;
    let u_w = &dz * &ez + &dr * &er;
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (NX, NX))
        .copy_from(&(&lin.ad + &lin.bd * &u_x));
    a.view_mut((0, NX), (NX, nc))
        .copy_from(&(&lin.bd * &ctrl.c));
    a.view_mut((NX, 0), (nc, NX)).copy_from(&(&bz * &lin.cz));
    a.view_mut((NX, NX), (nc, nc)).copy_from(&ctrl.a);
    let mut b = DMatrix::zeros(n, NY);
    b.view_mut((0, 0), (NX, NY)).copy_from(&(&lin.bd * &u_w));
    b.view_mut((NX, 0), (nc, NY))
        .copy_from(&(&bz * &ez + &br * &er));
    let (c, d) = match t {
        Transfer::Ub => {
            let mut c = DMatrix::zeros(NU, n);
            c.view_mut((0, 0), (NU, NX)).copy_from(&u_x);
            c.view_mut((0, NX), (NU, nc)).copy_from(&ctrl.c);
            (c, u_w)
        }
        Transfer::Yb | Transfer::Yr => {
            let mut c = DMatrix::zeros(NY, n);
            c.view_mut((0, 0), (NY, NX)).copy_from(&lin.cy);
            (c, DMatrix::zeros(NY, NY))
        }
    };
    Ss {
        a,
        b,
        c,
        d,
        dt: lin.ts,
    }
}

/// W ∘ G: the weight applied to G's outputs.
pub fn weighted(w: &Weight, g: &Ss) -> Ss {
    let p = g.c.nrows();
    let ws = w.ss(p, g.dt);
    let (n, nw) = (g.order(), p);
    let mut a = DMatrix::zeros(n + nw, n + nw);
    a.view_mut((0, 0), (n, n)).copy_from(&g.a);
    a.view_mut((n, 0), (nw, n)).copy_from(&(&ws.b * &g.c));
    a.view_mut((n, n), (nw, nw)).copy_from(&ws.a);
    let mut b = DMatrix::zeros(n + nw, g.b.ncols());
    b.view_mut((0, 0), (n, g.b.ncols())).copy_from(&g.b);
    b.view_mut((n, 0), (nw, g.b.ncols()))
        .copy_from(&(&ws.b * &g.d));
    let mut c = DMatrix::zeros(p, n + nw);
    c.view_mut((0, 0), (p, n)).copy_from(&(&ws.d * &g.c));
    c.view_mut((0, n), (p, nw)).copy_from(&ws.c);
    Ss {
        a,
        b,
        c,
        d: &ws.d * &g.d,
        dt: g.dt,
    }
}
