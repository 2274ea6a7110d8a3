//! One tick of the simulated flexible arm: watchdog brake, torque saturation, the scheduled load
//! disturbance, RK4 of eq. (2) with the plant's *true* parameters, and the measurement
//! z = [q_m; q̈] a real driver would report.

use crate::simulated::{LatestCommand, SimulatedPlant};
use stack_config::{ArmPlantSection, ArmScenarioSection};
use stack_ipc::{ArmState, CollisionEvent, PlantCounters, PlantState, RangeScan};
use stack_model::arm::{ArmParams, NU, NX, measure, rk4_step};

/// The simulated arm.
#[derive(Debug, Clone)]
pub struct ArmSim {
    /// True parameters (the model's with `plant.k_factor`, `plant.jm_factor`).
    pub params: ArmParams,
    /// State x = [q̇; q̇_m; q; q_m].
    pub state: [f64; NX],
    /// Last applied torque (with disturbance), N m.
    pub applied: [f64; NU],
    gravity_hold: [f64; NU],
    torque_limit: f64,
    watchdog_s: f64,
    brake_damping: f64,
    disturbance: [f64; NU],
    disturbance_at_s: f64,
    /// True while the watchdog brakes.
    pub braking: bool,
    /// Ticks spent braking.
    pub watchdog_ticks: u64,
    /// States sampled while not bounded.
    pub unbounded_states: u64,
    /// The operating point's state (for the exit report).
    equilibrium: [f64; NX],
    /// Times the watchdog began to brake.
    pub watchdog_brakes: u64,
    resumed: bool,
    shutting_down: bool,
}

impl ArmSim {
    /// The robot `model` with the perturbation, limits and watchdog of `[plant]` and the
    /// disturbance of `[scenario]`, at rest at the operating point.
    pub fn new(model: &ArmParams, plant: &ArmPlantSection, scenario: &ArmScenarioSection) -> Self {
        let params = model.scaled(plant.k_factor, plant.jm_factor);
        let (state, u0) = params.equilibrium(model.operating_point_rad);
        Self {
            params,
            state,
            applied: u0,
            gravity_hold: u0,
            torque_limit: plant.torque_limit_nm,
            watchdog_s: plant.watchdog_ms * 1e-3,
            brake_damping: plant.brake_damping,
            disturbance: scenario.disturbance_nm,
            disturbance_at_s: scenario.disturbance_at_s,
            braking: false,
            watchdog_ticks: 0,
            unbounded_states: 0,
            equilibrium: state,
            watchdog_brakes: 0,
            resumed: false,
            shutting_down: false,
        }
    }

    /// Advances by `dt` at scenario time `t` under `command` (torque, age in s); a command
    /// older than the watchdog (or none) engages the brakes: the gravity-holding torque minus
    /// `brake_damping` times the motor velocity.
    pub fn tick(&mut self, t: f64, dt: f64, command: Option<(&[f64; NU], f64)>) {
        let mut u = match command {
            Some((u, age)) if age <= self.watchdog_s && u.iter().all(|v| v.is_finite()) => {
                self.braking = false;
                *u
            }
            _ => {
                // A brake that begins on a moving robot, outside the shutdown, is a watchdog brake.
                let moving = self.state[..4].iter().any(|v| v.abs() > 1e-3);
                self.watchdog_brakes += (!self.braking && moving && !self.shutting_down) as u64;
                self.braking = true;
                self.watchdog_ticks += 1;
                [
                    self.gravity_hold[0] - self.brake_damping * self.state[2],
                    self.gravity_hold[1] - self.brake_damping * self.state[3],
                ]
            }
        };
        for v in &mut u {
            *v = v.clamp(-self.torque_limit, self.torque_limit);
        }
        if t >= self.disturbance_at_s {
            for (v, d) in u.iter_mut().zip(self.disturbance) {
                *v += d;
            }
        }
        self.applied = u;
        self.state = rk4_step(&self.params, &self.state, &u, dt);
    }

    /// z = [q_m; q̈] at the current state and input.
    pub fn measurement(&self) -> [f64; 4] {
        measure(&self.params, &self.state, &self.applied)
    }

    /// True if the state is finite and bounded (|velocities| < 1e3 rad/s).
    pub fn bounded(&self) -> bool {
        self.state.iter().all(|v| v.is_finite()) && self.state[..4].iter().all(|v| v.abs() < 1e3)
    }
}

impl SimulatedPlant for ArmSim {
    fn advance(&mut self, t: f64, dt: f64, command: LatestCommand) -> Vec<CollisionEvent> {
        self.tick(t, dt, command);
        Vec::new()
    }

    fn sample(&mut self) -> PlantState {
        if !self.bounded() {
            self.unbounded_states += 1;
        }
        let z = self.measurement();
        let mut s = PlantState {
            watchdog_braking: self.braking as u8,
            ..PlantState::default()
        };
        ArmState {
            q_m: [z[0], z[1]],
            qdd: [z[2], z[3]],
            truth: Some(self.state),
        }
        .write(&mut s);
        s
    }

    fn resume(&mut self, last: &PlantState) -> bool {
        match ArmState::from_sample(last).ok().and_then(|a| a.truth) {
            Some(x) => {
                self.state = x;
                self.resumed = true;
                true
            }
            None => false,
        }
    }

    fn sense(&mut self, _t: f64, _stamp_ns: u64) -> Option<RangeScan> {
        None
    }

    fn at_rest(&self) -> bool {
        self.state[..4].iter().all(|v| v.abs() < 1e-3)
    }

    fn shutdown(&mut self) {
        self.shutting_down = true;
    }

    fn counters(&self) -> PlantCounters {
        PlantCounters {
            collisions: 0,
            watchdog_ticks: self.watchdog_ticks,
            unbounded_states: self.unbounded_states,
            watchdog_brakes: self.watchdog_brakes,
            scans: 0,
            resumed: self.resumed as u64,
            ..PlantCounters::default()
        }
    }

    fn exit_line(&self) -> String {
        format!(
            "flexible arm: motor angles {:+.5} / {:+.5} rad from the operating point, watchdog ticks {}",
            self.state[6] - self.equilibrium[6],
            self.state[7] - self.equilibrium[7],
            self.watchdog_ticks
        )
    }
}
