//! The safe-stop law: bounded braking of (v, omega) to standstill on the nominal model, with the
//! DAC's own estimate of the state when the measured state is stale.

use stack_config::DacSection;
use stack_model::wheelchair::{Coefficients, WheelchairParams, braking_torques};

/// Time constant of the braking law, s.
const TIME_CONSTANT_S: f64 = 0.3;

/// Braking law and the internal (v, omega) estimate it brakes.
#[derive(Debug, Clone)]
pub struct SafeStop {
    coeffs: Coefficients,
    max_decel: f64,
    max_yaw_decel: f64,
    torque_limit: f64,
    /// Estimated (v, omega): the last measured state, propagated with the DAC's own outputs.
    pub estimate: [f64; 2],
}

impl SafeStop {
    /// The law of `[dac]`'s deceleration limits on the nominal `model`, within `torque_limit`
    /// (the MPC's input bound), N m.
    pub fn new(dac: &DacSection, model: &WheelchairParams, torque_limit: f64) -> Self {
        Self {
            coeffs: model.coefficients(),
            max_decel: dac.safe_stop_decel_mps2,
            max_yaw_decel: dac.safe_stop_yaw_decel_radps2,
            torque_limit,
            estimate: [0.0, 0.0],
        }
    }

    /// Braking torques for the current estimate.
    pub fn torques(&self) -> [f64; 2] {
        braking_torques(
            &self.coeffs,
            self.estimate[0],
            self.estimate[1],
            self.max_decel,
            self.max_yaw_decel,
            self.torque_limit,
            TIME_CONSTANT_S,
        )
    }

    /// Corrects a propagation by `dt` that used `assumed` when `applied` was what went out.
    pub fn correct(&mut self, assumed: &[f64; 2], applied: &[f64; 2], dt: f64) {
        let k = &self.coeffs;
        let (ds, dd) = (
            applied[0] + applied[1] - assumed[0] - assumed[1],
            applied[0] - applied[1] - assumed[0] + assumed[1],
        );
        self.estimate[0] += dt * k.b1 * ds;
        self.estimate[1] += dt * k.b2 * dd;
    }

    /// Propagates the estimate by `dt` under input `u` (eq. 1, explicit Euler; dt is 1 ms).
    pub fn propagate(&mut self, u: &[f64; 2], dt: f64) {
        let k = &self.coeffs;
        let [v, w] = self.estimate;
        self.estimate = [
            v + dt * (k.a1 * v + k.b1 * (u[0] + u[1])),
            w + dt * (k.a2 * w + k.b2 * (u[0] - u[1])),
        ];
    }
}
