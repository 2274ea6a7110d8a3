//! The minimax robust MPC of seed 000 §3-4.
//!
//! Model (eqs. 3-7): x(k+1) = A x + B u + w, y = x + eta, with the model error w = L Delta z
//! treated as a bounded disturbance (w' P_w w <= 1, eq. 6 ff.), eta' P_eta eta <= 1; cost (8).
//! The problem is eq. (9): min over the inputs of the max of J over every admissible (w, eta),
//! which eqs. (13)-(26) turn into one SDP in gamma: both controllers below solve that SDP.
//! x(k) is measured, so it sits in the constant column of the problem, not among the free
//! variables. [`prediction`] builds the affine maps from (x0, v, d) to the cost residuals and the
//! inputs; [`rt`] solves the S-procedure SDP with a pre-stabilising output feedback
//! (`minimax-rt`) by a barrier Newton method specialised to its one LMI; [`exact`] states the
//! free causal disturbance-feedback policy (`minimax-exact`) and solves it by [`exact_ipm`], a
//! barrier method specialised to its LMI, with Clarabel's PSD cone as the reference path and
//! fallback; [`uncertainty`] derives P_w from the parameter box of l and c.

pub mod dare;
pub mod exact;
pub mod exact_ipm;
pub mod prediction;
pub mod rt;
pub mod uncertainty;

/// What both minimax controllers are built from: the discrete model (A, B) (eq. 5), the weights
/// Q, R of the cost (8), the horizon N, and the ellipsoids P_w, P_eta bounding the model error
/// and the measurement noise.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// A.
    pub a: &'a nalgebra::DMatrix<f64>,
    /// B.
    pub b: &'a nalgebra::DMatrix<f64>,
    /// Q.
    pub q: &'a nalgebra::DMatrix<f64>,
    /// R.
    pub r: &'a nalgebra::DMatrix<f64>,
    /// Horizon N.
    pub n: usize,
    /// P_w.
    pub p_w: &'a nalgebra::DMatrix<f64>,
    /// P_eta.
    pub p_eta: &'a nalgebra::DMatrix<f64>,
}

impl<'a> Problem<'a> {
    /// The problem of model (A, B), weights Q, R, horizon N and bounds P_w, P_eta.
    pub fn new(
        a: &'a nalgebra::DMatrix<f64>,
        b: &'a nalgebra::DMatrix<f64>,
        q: &'a nalgebra::DMatrix<f64>,
        r: &'a nalgebra::DMatrix<f64>,
        n: usize,
        p_w: &'a nalgebra::DMatrix<f64>,
        p_eta: &'a nalgebra::DMatrix<f64>,
    ) -> Self {
        Self {
            a,
            b,
            q,
            r,
            n,
            p_w,
            p_eta,
        }
    }

    /// The prediction maps under the pre-stabilising feedback `k` ([`prediction`]), with the
    /// state-estimate error as one more disturbance block when `uncertain_x0`.
    pub fn prediction(
        &self,
        k: &nalgebra::DMatrix<f64>,
        uncertain_x0: bool,
    ) -> prediction::FeedbackPrediction {
        prediction::FeedbackPrediction::new(self.a, self.b, k, self.q, self.r, self.n, uncertain_x0)
    }

    /// The disturbance ellipsoids of the horizon, block by block ([`prediction::disturbance_blocks`]).
    pub fn disturbance_blocks(&self) -> Vec<nalgebra::DMatrix<f64>> {
        prediction::disturbance_blocks(self.n, self.p_w, self.p_eta)
    }
}

/// Checks one step's inputs: x0 = (v, omega) and N references of two, all finite.
pub(crate) fn check_step_inputs(
    x0: &[f64],
    refs: &[Vec<f64>],
    n: usize,
) -> Result<(), crate::MpcError> {
    let shapes = x0.len() == 2 && refs.len() == n && refs.iter().all(|r| r.len() == 2);
    if shapes
        && x0
            .iter()
            .chain(refs.iter().flatten())
            .all(|v| v.is_finite())
    {
        Ok(())
    } else {
        Err(crate::MpcError::Dimension(format!(
            "x0 of 2 and {n} references of 2, all finite"
        )))
    }
}
