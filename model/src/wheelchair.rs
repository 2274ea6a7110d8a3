//! The wheelchair of seed 000 §2.2: eq. (1) (torques -> v, omega) and eq. (2) (kinematics).

use serde::{Deserialize, Serialize};

/// Physical parameters (seed 000 Table 1). The config's `[model]` section deserialises into
/// this type (its keys are the serde names below); `stack-config` checks their ranges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairParams {
    /// M: mass, kg (`mass_kg`).
    #[serde(rename = "mass_kg")]
    pub mass: f64,
    /// I_w: wheel inertia, N m s^2/rad.
    pub wheel_inertia: f64,
    /// I_v: inertia about the rotation centre, N m s^2/rad.
    pub yaw_inertia: f64,
    /// r: wheel radius, m (`wheel_radius_m`).
    #[serde(rename = "wheel_radius_m")]
    pub wheel_radius: f64,
    /// l: distance between wheel and rotation centre, m (`half_track_m`; nominal).
    #[serde(rename = "half_track_m")]
    pub half_track: f64,
    /// c: viscous friction coefficient (nominal).
    pub friction: f64,
}

/// The coefficients of eq. (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// a1 = -2c / (M r^2 + 2 I_w).
    pub a1: f64,
    /// a2 = -2 c l^2 / (I_v r^2 + 2 I_w l^2).
    pub a2: f64,
    /// b1 = r / (M r^2 + 2 I_w).
    pub b1: f64,
    /// b2 = r l / (I_v r^2 + 2 I_w l^2).
    pub b2: f64,
}

impl WheelchairParams {
    /// The same chair with other (l, c), as in the seed's perturbation study (§6).
    pub fn with_perturbation(self, half_track: f64, friction: f64) -> Self {
        Self {
            half_track,
            friction,
            ..self
        }
    }

    /// Eq. (1)'s coefficients.
    pub fn coefficients(&self) -> Coefficients {
        let (m, iw, iv, r, l, c) = (
            self.mass,
            self.wheel_inertia,
            self.yaw_inertia,
            self.wheel_radius,
            self.half_track,
            self.friction,
        );
        let dv = m * r * r + 2.0 * iw;
        let dw = iv * r * r + 2.0 * iw * l * l;
        Coefficients {
            a1: -2.0 * c / dv,
            a2: -2.0 * c * l * l / dw,
            b1: r / dv,
            b2: r * l / dw,
        }
    }
}

/// Index of v in the plant state `[v, omega, x, y, theta]`.
pub const V: usize = 0;
/// Index of omega.
pub const OMEGA: usize = 1;
/// Index of x.
pub const X: usize = 2;
/// Index of y.
pub const Y: usize = 3;
/// Index of theta.
pub const THETA: usize = 4;
/// State dimension.
pub const STATE_DIM: usize = 5;
/// Input dimension: `[u_r, u_l]`.
pub const INPUT_DIM: usize = 2;

/// The full state `[v, omega, x, y, theta]`.
pub type State = [f64; STATE_DIM];

/// Time derivative of the state: eq. (1) for (v, omega), eq. (2) for (x, y, theta).
pub fn derivative(k: &Coefficients, s: &State, u: &[f64; 2]) -> State {
    let (v, w, th) = (s[V], s[OMEGA], s[THETA]);
    [
        k.a1 * v + k.b1 * (u[0] + u[1]),
        k.a2 * w + k.b2 * (u[0] - u[1]),
        v * th.cos(),
        v * th.sin(),
        w,
    ]
}

/// One classical Runge-Kutta (RK4) step of length `dt` with the input held constant.
pub fn rk4_step(k: &Coefficients, s: &State, u: &[f64; 2], dt: f64) -> State {
    let add = |a: &State, b: &State, h: f64| -> State { std::array::from_fn(|i| a[i] + h * b[i]) };
    let k1 = derivative(k, s, u);
    let k2 = derivative(k, &add(s, &k1, dt / 2.0), u);
    let k3 = derivative(k, &add(s, &k2, dt / 2.0), u);
    let k4 = derivative(k, &add(s, &k3, dt), u);
    std::array::from_fn(|i| s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Bounded braking to standstill: the torques that drive (v, omega) to zero with time constant
/// `time_constant_s`, with |dv/dt| <= `max_decel`, |domega/dt| <= `max_yaw_decel` and each wheel's
/// torque within `torque_limit`. Used by the plant's watchdog and the DAC's safe stop.
pub fn braking_torques(
    k: &Coefficients,
    v: f64,
    omega: f64,
    max_decel: f64,
    max_yaw_decel: f64,
    torque_limit: f64,
    time_constant_s: f64,
) -> [f64; 2] {
    let dv = (-v / time_constant_s).clamp(-max_decel, max_decel);
    let dw = (-omega / time_constant_s).clamp(-max_yaw_decel, max_yaw_decel);
    // Solve eq. (1) for the torques giving (dv, dw), ignoring friction (which only helps).
    let sum = dv / k.b1; // u_r + u_l
    let diff = dw / k.b2; // u_r - u_l
    let ur = 0.5 * (sum + diff);
    let ul = 0.5 * (sum - diff);
    // Scale both together so the direction of the braking effort is kept.
    let peak = ur.abs().max(ul.abs());
    let s = if peak > torque_limit {
        torque_limit / peak
    } else {
        1.0
    };
    [ur * s, ul * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> WheelchairParams {
        WheelchairParams {
            mass: 100.0,
            wheel_inertia: 0.05,
            yaw_inertia: 10.0,
            wheel_radius: 0.2,
            half_track: 0.1,
            friction: 0.05,
        }
    }

    #[test]
    fn coefficients_follow_eq1() {
        // Hand computation: M r^2 + 2 I_w = 4.1, I_v r^2 + 2 I_w l^2 = 0.401.
        let k = nominal().coefficients();
        assert!((k.a1 - (-0.1 / 4.1)).abs() < 1e-15);
        assert!((k.a2 - (-0.1 * 0.01 / 0.401)).abs() < 1e-15);
        assert!((k.b1 - 0.2 / 4.1).abs() < 1e-15);
        assert!((k.b2 - 0.02 / 0.401).abs() < 1e-15);
    }

    /// Eq. (1) with constant torque has the closed form v(t) = v_ss + (v0 - v_ss) e^{a1 t}; with
    /// u_r = u_l the chair drives straight, so x(t) is the integral of v(t) in closed form too.
    #[test]
    fn rk4_matches_analytic_solution_for_constant_torque() {
        let k = nominal().coefficients();
        let u = [3.0, 3.0];
        let v0 = 0.2;
        let mut s: State = [v0, 0.0, 0.0, 0.0, 0.0];
        let dt = 1e-3;
        let t_end = 5.0;
        for _ in 0..(t_end / dt) as usize {
            s = rk4_step(&k, &s, &u, dt);
        }
        let vss = -k.b1 * (u[0] + u[1]) / k.a1;
        let e = (k.a1 * t_end).exp();
        let v = vss + (v0 - vss) * e;
        let x = vss * t_end + (v0 - vss) * (e - 1.0) / k.a1;
        assert!((s[V] - v).abs() < 1e-10, "v {} vs {}", s[V], v);
        assert!((s[X] - x).abs() < 1e-9, "x {} vs {}", s[X], x);
        assert!(s[Y].abs() < 1e-15 && s[THETA].abs() < 1e-15);
    }

    /// Pure rotation: u_r = -u_l gives omega(t) in closed form and theta its integral.
    #[test]
    fn rk4_matches_analytic_rotation() {
        let k = nominal().coefficients();
        let u = [2.0, -2.0];
        let mut s: State = [0.0; 5];
        let dt = 1e-3;
        let t_end = 2.0;
        for _ in 0..(t_end / dt) as usize {
            s = rk4_step(&k, &s, &u, dt);
        }
        let wss = -k.b2 * 4.0 / k.a2;
        let e = (k.a2 * t_end).exp();
        let w = wss * (1.0 - e);
        let th = wss * t_end - wss * (e - 1.0) / k.a2;
        assert!((s[OMEGA] - w).abs() < 1e-10);
        assert!((s[THETA] - th).abs() < 1e-9);
        assert!(s[V].abs() < 1e-15);
    }

    #[test]
    fn braking_opposes_motion_within_limits() {
        let k = nominal().coefficients();
        let u = braking_torques(&k, 1.0, 0.5, 1.0, 2.0, 20.0, 0.3);
        let d = derivative(&k, &[1.0, 0.5, 0.0, 0.0, 0.0], &u);
        assert!(d[V] < 0.0 && d[OMEGA] < 0.0);
        assert!(u.iter().all(|x| x.abs() <= 20.0 + 1e-12));
        assert!(
            d[V] >= -1.0 + k.a1 * 1.0 - 1e-9,
            "decel bound plus friction: {}",
            d[V]
        );
        let tight = braking_torques(&k, 1.0, 0.5, 10.0, 10.0, 1.0, 0.01);
        assert!(tight.iter().all(|x| x.abs() <= 1.0 + 1e-12));
        assert_eq!(
            braking_torques(&k, 0.0, 0.0, 1.0, 1.0, 20.0, 0.3),
            [0.0, 0.0]
        );
    }
}
