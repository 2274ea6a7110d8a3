//! What the simulated drive's motors move: a simple per-axis motor model, or the flexible arm
//! of seed 001 (stack-model's eqs. (1)-(2), motor side: the drive's encoder is on the motor).

use stack_model::arm::{ArmParams, NX, measure, rk4_step};

/// The mechanics behind a set of drive axes.
pub trait Plant {
    /// Number of axes.
    fn axes(&self) -> usize;
    /// Advances by `dt` seconds with the motor torques (N m) held.
    fn step(&mut self, torque: &[f64], dt: f64);
    /// Motor angle of an axis, rad.
    fn position(&self, axis: usize) -> f64;
    /// Motor velocity of an axis, rad/s.
    fn velocity(&self, axis: usize) -> f64;
    /// Link acceleration of an axis, rad/s² (an accelerometer on the load; 0 where there is
    /// none).
    fn link_acceleration(&self, _axis: usize) -> f64 {
        0.0
    }
    /// The holding brake: the motor of `axis` stands at `position` (called after `step`).
    fn hold(&mut self, axis: usize, position: f64);
}

/// Independent rigid motors: J ω̇ = τ - F ω per axis (semi-implicit Euler).
#[derive(Debug, Clone)]
pub struct Motors {
    /// Inertia per axis, kg m².
    pub inertia: Vec<f64>,
    /// Viscous friction per axis, N m s/rad.
    pub friction: Vec<f64>,
    pos: Vec<f64>,
    vel: Vec<f64>,
}

impl Motors {
    /// `n` equal motors at rest at angle 0.
    pub fn new(n: usize, inertia: f64, friction: f64) -> Self {
        Self {
            inertia: vec![inertia; n],
            friction: vec![friction; n],
            pos: vec![0.0; n],
            vel: vec![0.0; n],
        }
    }
}

impl Plant for Motors {
    fn axes(&self) -> usize {
        self.pos.len()
    }
    fn step(&mut self, torque: &[f64], dt: f64) {
        for i in 0..self.pos.len() {
            let t = torque.get(i).copied().unwrap_or(0.0);
            self.vel[i] += dt * (t - self.friction[i] * self.vel[i]) / self.inertia[i];
            self.pos[i] += dt * self.vel[i];
        }
    }
    fn position(&self, axis: usize) -> f64 {
        self.pos.get(axis).copied().unwrap_or(0.0)
    }
    fn velocity(&self, axis: usize) -> f64 {
        self.vel.get(axis).copied().unwrap_or(0.0)
    }
    fn hold(&mut self, axis: usize, position: f64) {
        if axis < self.pos.len() {
            (self.pos[axis], self.vel[axis]) = (position, 0.0);
        }
    }
}

/// The flexible two-axis arm (axis 0 = pivot, 1 = C-arc), integrated by RK4; the drives see
/// the motor angles q_m and velocities q̇_m.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The model's parameters.
    pub params: ArmParams,
    /// x = [q̇; q̇_m; q; q_m].
    pub x: [f64; NX],
    /// The torque of the last step, N m.
    pub applied: [f64; 2],
}

impl Arm {
    /// The arm at rest at its equilibrium for link angles `q`.
    pub fn at_rest(params: ArmParams, q: [f64; 2]) -> Self {
        let (x, _) = params.equilibrium(q);
        Self {
            params,
            x,
            applied: [0.0; 2],
        }
    }
}

impl Plant for Arm {
    fn axes(&self) -> usize {
        2
    }
    fn step(&mut self, torque: &[f64], dt: f64) {
        let u = [
            torque.first().copied().unwrap_or(0.0),
            torque.get(1).copied().unwrap_or(0.0),
        ];
        self.x = rk4_step(&self.params, &self.x, &u, dt);
        self.applied = u;
    }
    fn position(&self, axis: usize) -> f64 {
        self.x[6 + axis.min(1)]
    }
    fn velocity(&self, axis: usize) -> f64 {
        self.x[2 + axis.min(1)]
    }
    fn link_acceleration(&self, axis: usize) -> f64 {
        measure(&self.params, &self.x, &self.applied)[2 + axis.min(1)]
    }
    fn hold(&mut self, axis: usize, position: f64) {
        let i = axis.min(1);
        (self.x[6 + i], self.x[2 + i]) = (position, 0.0);
    }
}
