//! A plant driver: the whole contract of a plant is `plant/actuator` in, `plant/state` and
//! `sensor/range` out (the guard holds the chair without fresh scans).
//!
//! A real driver talks to its motor controller and its scanner where `Hardware` stands; here
//! the "hardware" is seed 000's wheelchair model integrated in place and a scanner in an empty
//! room, so the example runs anywhere. Point `processes.plant.binary` at the built example and
//! `stack launch` runs the graph with it.

use stack_config::AnyConfig;
use stack_ipc::{ActuatorCommand, PlantCounters, PlantState, RangeScan, WheelchairState};
use stack_model::wheelchair::{State, WheelchairParams, braking_torques, rk4_step};
use stack_shell::{Loop, join, newest_valid};

/// Stands in for a motor board: apply torques, read back the chair's motion.
struct Hardware {
    params: WheelchairParams,
    state: State,
}

impl Hardware {
    fn apply(&mut self, torques: [f64; 2], dt: f64) -> WheelchairState {
        self.state = rk4_step(&self.params.coefficients(), &self.state, &torques, dt);
        WheelchairState::from_array(&self.state)
    }

    /// The scanner: 181 beams over 180 degrees, no echo within 8 m (an empty room).
    fn scan(&self, stamp_ns: u64) -> RangeScan {
        let mut s = RangeScan {
            angle_min_rad: -std::f64::consts::FRAC_PI_2,
            angle_step_rad: std::f64::consts::PI / 180.0,
            max_range_m: 8.0,
            beams: 181,
            ..RangeScan::default()
        };
        s.ranges[..181].fill(8.0);
        s.header.stamp_ns = stamp_ns;
        s
    }
}

fn main() {
    let j = join("plant_driver");
    let AnyConfig::Wheelchair(cfg) = &j.scenario else {
        j.not_in("flexible-arm")
    };
    let mut hw = Hardware {
        params: cfg.model,
        state: {
            let p = cfg.plant.initial_pose;
            [0.0, 0.0, p[0], p[1], p[2]]
        },
    };
    let actuator = j.subscriber::<ActuatorCommand>();
    let mut state_out = j.publisher::<PlantState>();
    let mut scans_out = j.publisher::<RangeScan>();
    let (watchdog_ns, limit) = (
        (cfg.plant.watchdog_ms * 1e6) as u64,
        cfg.plant.torque_limit_nm,
    );
    let mut lp = Loop::new(&j, cfg.plant.rate_hz);
    let lp_period_ns = lp.period_ns();
    let dt = lp_period_ns as f64 * 1e-9;
    let mut last: Option<([f64; 2], u64)> = None;
    let mut counters = PlantCounters::default();
    lp.run(|tick, stats| {
        if let Some(u) = newest_valid(&actuator, stats, |c| c.check(2).map(|_| [c.u[0], c.u[1]])) {
            last = Some((u, tick.now_ns));
        }
        // A driver's own watchdog: no fresh command, brake to standstill.
        let torques = match last.filter(|(_, at)| tick.now_ns - at <= watchdog_ns) {
            Some((u, _)) => u.map(|x| x.clamp(-limit, limit)),
            None => {
                counters.watchdog_ticks += 1;
                let k = hw.params.coefficients();
                braking_torques(&k, hw.state[0], hw.state[1], 1.0, 2.0, limit, 0.3)
            }
        };
        let mut s = PlantState::default();
        hw.apply(torques, dt).write(&mut s);
        s.header.stamp_ns = tick.now_ns;
        let _ = state_out.publish(s);
        if tick.now_ns % 25_000_000 < lp_period_ns {
            let _ = scans_out.publish(hw.scan(tick.now_ns));
            counters.scans += 1;
        }
        counters
    });
}
