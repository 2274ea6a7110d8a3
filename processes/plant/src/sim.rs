//! One tick of the simulated plant: actuator watchdog, torque saturation, RK4 integration with the
//! plant's *true* parameters, world update.

use crate::sensor::RangeSensor;
use crate::simulated::{LatestCommand, SimulatedPlant};
use crate::world::{Contact, World};
use stack_config::{PlantSection, WorldSection};
use stack_ipc::{CollisionEvent, PlantCounters, PlantState, RangeScan, WheelchairState};
use stack_model::wheelchair::{self, Coefficients, State, WheelchairParams};

/// Time constant of the watchdog's braking law, s.
const BRAKE_TIME_CONSTANT_S: f64 = 0.3;

/// The simulated wheelchair.
#[derive(Debug, Clone)]
pub struct PlantSim {
    coeffs: Coefficients,
    /// Current state `[v, omega, x, y, theta]`.
    pub state: State,
    /// The world and its collision bookkeeping.
    pub world: World,
    torque_limit: f64,
    brake_torque: f64,
    watchdog_s: f64,
    /// True while the watchdog brakes.
    pub braking: bool,
    /// Ticks spent braking by the watchdog.
    pub watchdog_ticks: u64,
    /// Clearance to the nearest visible obstacle after the last step, m.
    pub clearance: f64,
    /// Times the watchdog began to brake.
    pub watchdog_brakes: u64,
    /// The range sensor.
    pub sensor: RangeSensor,
    next_scan_s: f64,
    scan_period_s: f64,
    resumed: bool,
    shutting_down: bool,
    /// The torques applied in the last tick (the command, saturated, or the brakes'), N m.
    pub applied: [f64; 2],
}

/// What one tick produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// Torques actually applied, N m.
    pub applied: [f64; 2],
    /// Clearance to the nearest visible obstacle, m.
    pub clearance: f64,
    /// Contacts that began in this tick.
    pub contacts: Vec<Contact>,
}

impl PlantSim {
    /// The plant of `[plant]` in the world of `[world]`: the nominal `[model]` with the true
    /// (l, c) of `[plant]`.
    pub fn from_sections(
        model: &WheelchairParams,
        plant: &PlantSection,
        world: &WorldSection,
    ) -> Self {
        let p = model.with_perturbation(plant.true_half_track_m, plant.true_friction);
        let pose = plant.initial_pose;
        Self::new(
            p,
            [0.0, 0.0, pose[0], pose[1], pose[2]],
            World::new(world.obstacles.clone(), plant.chair_radius_m),
            plant,
        )
    }

    /// A plant with explicit true parameters and initial state.
    pub fn new(
        true_params: WheelchairParams,
        initial: State,
        world: World,
        plant: &PlantSection,
    ) -> Self {
        Self {
            coeffs: true_params.coefficients(),
            state: initial,
            world,
            torque_limit: plant.torque_limit_nm,
            brake_torque: plant.brake_torque_nm,
            watchdog_s: if plant.watchdog_enabled {
                plant.watchdog_ms * 1e-3
            } else {
                f64::INFINITY
            },
            braking: false,
            watchdog_ticks: 0,
            clearance: f64::INFINITY,
            watchdog_brakes: 0,
            sensor: RangeSensor::new(plant.range_sensor),
            next_scan_s: 0.0,
            scan_period_s: 1.0 / plant.range_sensor.rate_hz,
            resumed: false,
            shutting_down: false,
            applied: [0.0; 2],
        }
    }

    /// Advances by `dt` at scenario time `t` (the start of the step). `command` is the latest
    /// actuator command and its age in s (`None` if none ever arrived): older than the watchdog
    /// limit means braking to standstill.
    pub fn tick(&mut self, t: f64, dt: f64, command: LatestCommand) -> TickOutput {
        let fresh = command.filter(|(_, age)| *age <= self.watchdog_s);
        let applied = match fresh {
            Some((u, _)) => {
                self.braking = false;
                [
                    u[0].clamp(-self.torque_limit, self.torque_limit),
                    u[1].clamp(-self.torque_limit, self.torque_limit),
                ]
            }
            None => {
                // A brake that begins on a moving robot, outside the shutdown, is a watchdog brake.
                let moving = self.state[wheelchair::V].abs() > 0.01
                    || self.state[wheelchair::OMEGA].abs() > 0.01;
                self.watchdog_brakes += (!self.braking && moving && !self.shutting_down) as u64;
                self.braking = true;
                self.watchdog_ticks += 1;
                let s = &self.state;
                wheelchair::braking_torques(
                    &self.coeffs,
                    s[0],
                    s[1],
                    f64::INFINITY,
                    f64::INFINITY,
                    self.brake_torque,
                    BRAKE_TIME_CONSTANT_S,
                )
            }
        };
        self.applied = applied;
        self.state = wheelchair::rk4_step(&self.coeffs, &self.state, &applied, dt);
        let (clearance, contacts) =
            self.world
                .update(t + dt, self.state[wheelchair::X], self.state[wheelchair::Y]);
        self.clearance = clearance;
        TickOutput {
            applied,
            clearance,
            contacts,
        }
    }
}

impl SimulatedPlant for PlantSim {
    fn advance(&mut self, t: f64, dt: f64, command: LatestCommand) -> Vec<CollisionEvent> {
        let out = self.tick(t, dt, command);
        out.contacts
            .iter()
            .map(|c| CollisionEvent {
                obstacle: c.obstacle as u32,
                count: self.world.collisions,
                position: [self.state[wheelchair::X], self.state[wheelchair::Y]],
                penetration_m: c.penetration,
                ..CollisionEvent::default()
            })
            .collect()
    }

    fn sample(&mut self) -> PlantState {
        let mut s = PlantState {
            collisions: self.world.collisions,
            min_clearance_m: self.world.min_clearance,
            clearance_m: self.clearance,
            watchdog_braking: self.braking as u8,
            in_collision: self.world.in_contact() as u8,
            ..PlantState::default()
        };
        WheelchairState::from_array(&self.state).write(&mut s);
        s
    }

    fn resume(&mut self, last: &PlantState) -> bool {
        let Ok(w) = WheelchairState::from_sample(last) else {
            return false;
        };
        self.state = w.to_array();
        self.world.resume(last.collisions, last.min_clearance_m);
        self.resumed = true;
        true
    }

    fn sense(&mut self, t: f64, stamp_ns: u64) -> Option<RangeScan> {
        if t + 1e-9 < self.next_scan_s {
            return None;
        }
        self.next_scan_s = (self.next_scan_s + self.scan_period_s).max(t);
        let s = &self.state;
        self.sensor.scan(
            self.world.obstacles(),
            [s[wheelchair::X], s[wheelchair::Y], s[wheelchair::THETA]],
            t,
            stamp_ns,
        )
    }

    fn at_rest(&self) -> bool {
        self.state[wheelchair::V].abs() < 0.01 && self.state[wheelchair::OMEGA].abs() < 0.01
    }

    fn shutdown(&mut self) {
        self.shutting_down = true;
    }

    fn counters(&self) -> PlantCounters {
        PlantCounters {
            collisions: self.world.collisions as u64,
            watchdog_ticks: self.watchdog_ticks,
            unbounded_states: 0,
            watchdog_brakes: self.watchdog_brakes,
            scans: self.sensor.scans - self.sensor.lost,
            resumed: self.resumed as u64,
            ..PlantCounters::default()
        }
    }

    fn exit_line(&self) -> String {
        let s = WheelchairState::from_array(&self.state);
        format!(
            "wheelchair at x {:.2} m, y {:.2} m; {} collisions, watchdog ticks {}",
            s.x, s.y, self.world.collisions, self.watchdog_ticks
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_brakes_to_standstill_without_commands() {
        let cfg = stack_config::default_wheelchair();
        let mut p = PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world);
        p.state[0] = 1.0;
        p.state[1] = 0.3;
        // Fresh command: no braking.
        p.tick(0.0, 1e-3, Some((&[1.0, 1.0], 0.0)));
        assert!(!p.braking);
        // Stale command: brake.
        for i in 0..5000 {
            p.tick(i as f64 * 1e-3, 1e-3, Some((&[30.0, 30.0], 1.0)));
        }
        assert!(p.braking);
        assert!(
            p.state[0].abs() < 1e-3 && p.state[1].abs() < 1e-3,
            "{:?}",
            p.state
        );
        // Never any command: also braking.
        let mut q = PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world);
        q.tick(0.0, 1e-3, None);
        assert!(q.braking);
    }

    /// The negative control of the fault matrix: with the watchdog off, a stale command is held.
    #[test]
    fn a_disabled_watchdog_holds_the_last_command() {
        let mut cfg = stack_config::default_wheelchair();
        cfg.plant.watchdog_enabled = false;
        let mut p = PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world);
        let out = p.tick(0.0, 1e-3, Some((&[5.0, 5.0], 10.0)));
        assert!(!p.braking);
        assert_eq!(out.applied, [5.0, 5.0]);
    }

    #[test]
    fn torques_are_saturated() {
        let cfg = stack_config::default_wheelchair();
        let mut p = PlantSim::from_sections(&cfg.model, &cfg.plant, &cfg.world);
        let out = p.tick(0.0, 1e-3, Some((&[100.0, -100.0], 0.0)));
        assert_eq!(out.applied, [30.0, -30.0]);
    }
}
