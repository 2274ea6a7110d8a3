//! Odometry from the two wheel encoders to the wheelchair's state `[v, omega, x, y, theta]`
//! (seed 000 eq. 2's kinematics with eq. 1's wheel geometry: v = r (phi_r' + phi_l') / 2,
//! omega = r (phi_r' - phi_l') / (2 l)).

use stack_model::wheelchair::State;

/// The wheel geometry and the motor-to-wheel mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// r, m.
    pub wheel_radius: f64,
    /// l, m (the calibrated half track).
    pub half_track: f64,
    /// Motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Signs from each wheel's forward rotation to its motor's turns: `[right, left]`.
    pub signs: [f64; 2],
}

impl Geometry {
    /// Wheel angle (rad) of motor position `turns` on wheel `i` (0 right, 1 left).
    pub fn wheel_angle(&self, i: usize, turns: f64) -> f64 {
        std::f64::consts::TAU * turns * self.signs[i] / self.gear_ratio
    }

    /// Motor torque (what `c` takes) for wheel torque `nm` on wheel `i`.
    pub fn motor_torque(&self, i: usize, nm: f64) -> f64 {
        nm * self.signs[i] / self.gear_ratio
    }

    /// Wheel torque from the motor torque on wheel `i` (the inverse of [`Geometry::motor_torque`]).
    pub fn wheel_torque(&self, i: usize, motor_nm: f64) -> f64 {
        motor_nm * self.gear_ratio * self.signs[i]
    }

    /// Motor turns of wheel angle `rad` on wheel `i` (the inverse of [`Geometry::wheel_angle`]).
    pub fn motor_turns(&self, i: usize, rad: f64) -> f64 {
        rad * self.gear_ratio * self.signs[i] / std::f64::consts::TAU
    }

    /// (v, omega) from the wheels' angular speeds `[right, left]`, rad/s.
    pub fn body_rates(&self, wheel_rates: [f64; 2]) -> (f64, f64) {
        let r = self.wheel_radius;
        (
            r * (wheel_rates[0] + wheel_rates[1]) / 2.0,
            r * (wheel_rates[0] - wheel_rates[1]) / (2.0 * self.half_track),
        )
    }
}

/// Dead reckoning from encoder positions.
#[derive(Debug, Clone)]
pub struct Odometry {
    geo: Geometry,
    /// The last wheel angles, rad; None until the first reading (or after a reconnect).
    last: Option<[f64; 2]>,
    /// The state `[v, omega, x, y, theta]`.
    pub state: State,
}

impl Odometry {
    /// Odometry starting at `pose` `[x, y, theta]`.
    pub fn new(geo: Geometry, pose: [f64; 3]) -> Self {
        Self {
            geo,
            last: None,
            state: [0.0, 0.0, pose[0], pose[1], pose[2]],
        }
    }

    /// The geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geo
    }

    /// Takes one reading of both motors (position turns, velocity turns/s; `[right, left]`).
    /// The first reading after [`Odometry::rebase`] only sets the reference.
    pub fn update(&mut self, pos_turns: [f64; 2], vel_turns: [f64; 2]) {
        let ang = [
            self.geo.wheel_angle(0, pos_turns[0]),
            self.geo.wheel_angle(1, pos_turns[1]),
        ];
        let rates = [
            self.geo.wheel_angle(0, vel_turns[0]),
            self.geo.wheel_angle(1, vel_turns[1]),
        ];
        let (v, omega) = self.geo.body_rates(rates);
        self.state[0] = v;
        self.state[1] = omega;
        if let Some(last) = self.last {
            let r = self.geo.wheel_radius;
            let (dr, dl) = (r * (ang[0] - last[0]), r * (ang[1] - last[1]));
            let ds = 0.5 * (dr + dl);
            let dth = (dr - dl) / (2.0 * self.geo.half_track);
            let mid = self.state[4] + 0.5 * dth;
            self.state[2] += ds * mid.cos();
            self.state[3] += ds * mid.sin();
            self.state[4] += dth;
        }
        self.last = Some(ang);
    }

    /// Forgets the encoder reference (a drive that rebooted or a reconnected port may report
    /// positions from another origin); the pose is kept.
    pub fn rebase(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_model::wheelchair::{WheelchairParams, rk4_step};

    fn geo() -> Geometry {
        Geometry {
            wheel_radius: 0.2,
            half_track: 0.12,
            gear_ratio: 2.0,
            signs: [1.0, -1.0],
        }
    }

    /// The odometry of the wheel angles of a chair integrated by the model (eq. 1 and 2 with RK4)
    /// tracks the model's pose: the two are independent computations of the same kinematics.
    #[test]
    fn odometry_follows_the_model_through_a_turn() {
        let g = geo();
        let k = WheelchairParams {
            mass: 50.0,
            wheel_inertia: 0.05,
            yaw_inertia: 2.0,
            wheel_radius: g.wheel_radius,
            half_track: g.half_track,
            friction: 0.03,
        }
        .coefficients();
        let mut s = [0.0; 5];
        let mut wheels = [0.0f64; 2];
        let mut prev = [0.0f64; 2];
        let mut odo = Odometry::new(g, [0.0, 0.0, 0.0]);
        let dt = 1e-3;
        for i in 0..4000 {
            let u = if i < 2000 { [6.0, 6.0] } else { [6.0, 2.0] };
            s = rk4_step(&k, &s, &u, dt);
            // Wheel rates from the body rates (the inverse of eq. 2's wheel geometry).
            let rates = [
                (s[0] + g.half_track * s[1]) / g.wheel_radius,
                (s[0] - g.half_track * s[1]) / g.wheel_radius,
            ];
            // Trapezoidal rule: second order, like the pose error we accept.
            wheels[0] += 0.5 * (prev[0] + rates[0]) * dt;
            wheels[1] += 0.5 * (prev[1] + rates[1]) * dt;
            prev = rates;
            if i % 10 == 9 {
                odo.update(
                    [g.motor_turns(0, wheels[0]), g.motor_turns(1, wheels[1])],
                    [g.motor_turns(0, rates[0]), g.motor_turns(1, rates[1])],
                );
            }
        }
        let o = odo.state;
        assert!(
            (o[0] - s[0]).abs() < 1e-9 && (o[1] - s[1]).abs() < 1e-9,
            "{o:?} vs {s:?}"
        );
        let pos_err = ((o[2] - s[2]).powi(2) + (o[3] - s[3]).powi(2)).sqrt();
        assert!(s[3] > 0.2 && s[4] > 0.3, "the chair turned left: {s:?}");
        assert!(
            pos_err < 2e-3 && (o[4] - s[4]).abs() < 1e-5,
            "{o:?} vs {s:?}"
        );
    }

    #[test]
    fn a_rebase_keeps_the_pose_across_an_encoder_jump() {
        let mut odo = Odometry::new(geo(), [1.0, 2.0, 0.0]);
        odo.update([0.0, 0.0], [0.0, 0.0]);
        odo.update([1.0, -1.0], [0.0, 0.0]);
        let x = odo.state[2];
        assert!(
            (x - (1.0 + 0.2 * std::f64::consts::PI)).abs() < 1e-12,
            "{x}"
        );
        odo.rebase();
        odo.update([500.0, 7.0], [0.0, 0.0]);
        assert_eq!(
            odo.state[2], x,
            "the first reading after a rebase moves nothing"
        );
    }

    #[test]
    fn torque_mapping_round_trips_with_signs_and_gear() {
        let g = geo();
        assert_eq!(g.motor_torque(0, 10.0), 5.0);
        assert_eq!(g.motor_torque(1, 10.0), -5.0);
        assert_eq!(g.wheel_torque(1, g.motor_torque(1, 3.0)), 3.0);
    }
}
