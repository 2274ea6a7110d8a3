use super::*;
use stack_config::{Obstacle, RangeSensorSection, WheelchairConfig};
use stack_model::wheelchair::rk4_step;
use stack_plant::sensor::RangeSensor;

const MS: u64 = 1_000_000;

fn cfg() -> WheelchairConfig {
    stack_config::default_wheelchair()
}

fn guard(c: &WheelchairConfig) -> Guard {
    Guard::new(
        c.guard,
        c.model.coefficients(),
        c.plant.chair_radius_m,
        c.mpc.u_max_nm,
    )
}

fn obstacle(x: f64, y: f64) -> Obstacle {
    Obstacle {
        x_m: x,
        y_m: y,
        radius_m: 0.4,
        appear_at_s: 0.0,
        intent: Default::default(),
    }
}

/// Outcome of a closed-loop run: the chair drives under `command(state)` with the guard in
/// between, a scan every 25 ms from the simulated sensor, the true plant of the config.
struct Run {
    min_clearance: f64,
    final_state: [f64; 5],
    stops: u64,
    first_event: Option<GuardEvent>,
}

fn drive(
    c: &WheelchairConfig,
    obstacles: &[Obstacle],
    seconds: f64,
    command: impl Fn(&[f64; 5]) -> [f64; 2],
) -> Run {
    let mut g = guard(c);
    let truth = c
        .model
        .with_perturbation(c.plant.true_half_track_m, c.plant.true_friction)
        .coefficients();
    let mut sensor = RangeSensor::new(RangeSensorSection {
        noise_m: 0.01,
        ..c.plant.range_sensor
    });
    let mut s = [0.8, 0.0, 0.0, 0.0, 0.0];
    let mut run = Run {
        min_clearance: f64::INFINITY,
        final_state: s,
        stops: 0,
        first_event: None,
    };
    for k in 0..(seconds * 1000.0) as u64 {
        let now = k * MS;
        if k % 25 == 0
            && let Some(scan) = sensor.scan(obstacles, [s[2], s[3], s[4]], 0.0, now)
        {
            g.observe(&scan);
        }
        let v = g.check(now, s[0], s[1], command(&s));
        if let Some(e) = v.event {
            run.first_event.get_or_insert(e);
        }
        s = rk4_step(&truth, &s, &v.u, 1e-3);
        for o in obstacles {
            let d = ((s[2] - o.x_m).powi(2) + (s[3] - o.y_m).powi(2)).sqrt();
            run.min_clearance = run
                .min_clearance
                .min(d - o.radius_m - c.plant.chair_radius_m);
        }
    }
    run.final_state = s;
    run.stops = g.stops;
    run
}

/// A cruise command: torques that hold v near 1 m/s and omega near 0 on the nominal model.
fn cruise(s: &[f64; 5]) -> [f64; 2] {
    let sum = (2.0 * (1.0 - s[0]) + 0.1).clamp(-20.0, 20.0) * 10.0;
    let diff = (-3.0 * s[1]).clamp(-5.0, 5.0);
    [0.5 * (sum + diff), 0.5 * (sum - diff)]
}

#[test]
fn stops_at_the_margin_before_an_obstacle_on_the_path_and_holds() {
    let c = cfg();
    let r = drive(&c, &[obstacle(5.0, 0.0)], 10.0, cruise);
    let margin = c.guard.margin_m;
    assert_eq!(r.stops, 1, "one stop");
    let e = r.first_event.unwrap();
    assert_eq!(e.reason, guard_reason::OBSTACLE);
    assert!(e.v > 0.9, "it braked from cruise: {e:?}");
    assert!(
        r.min_clearance >= margin && r.min_clearance <= margin + 0.25,
        "stopped at {} m, margin {margin}",
        r.min_clearance
    );
    assert!(
        r.final_state[0].abs() < 0.02,
        "standing: {:?}",
        r.final_state
    );
}

/// Negative control: without the guard the same run collides.
#[test]
fn without_the_guard_the_same_run_collides() {
    let mut c = cfg();
    c.guard.enabled = false;
    let r = drive(&c, &[obstacle(5.0, 0.0)], 10.0, cruise);
    assert!(r.min_clearance < 0.0, "collided: {}", r.min_clearance);
    assert_eq!(r.stops, 0);
}

#[test]
fn passing_beside_an_obstacle_by_the_margin_is_never_blocked() {
    let c = cfg();
    // The chair passes with 0.35 m clearance (> margin 0.2) on a straight line.
    let y = 0.4 + 0.35 + 0.35;
    let r = drive(&c, &[obstacle(4.0, y)], 8.0, cruise);
    assert_eq!(r.stops, 0, "not blocked");
    assert!((r.min_clearance - 0.35).abs() < 0.05, "{}", r.min_clearance);
    assert!(r.final_state[2] > 7.0, "drove on: {:?}", r.final_state);
    // The same obstacle 0.1 m closer than the margin allows is a stop.
    let r = drive(&c, &[obstacle(4.0, 0.4 + 0.35 + 0.1)], 8.0, cruise);
    assert_eq!(r.stops, 1);
}

#[test]
fn stale_range_data_stops_the_chair() {
    let c = cfg();
    let mut g = guard(&c);
    assert!(
        !g.check(0, 1.0, 0.0, [10.0, 10.0]).intervened,
        "just started: waits for a scan"
    );
    let v = g.check(
        (c.guard.range_stale_ms as u64 + 1) * MS,
        1.0,
        0.0,
        [10.0, 10.0],
    );
    assert!(v.intervened, "no scan within the stale time: stop");
    assert_eq!(v.event.unwrap().reason, guard_reason::STALE_RANGE);
    assert!(v.u[0] + v.u[1] < 0.0, "braking torques: {:?}", v.u);
    let mut g = guard(&c);
    let mut scan = RangeScan {
        max_range_m: 8.0,
        beams: 1,
        angle_step_rad: 0.0,
        ..RangeScan::default()
    };
    scan.ranges[0] = 8.0;
    scan.header.stamp_ns = 0;
    g.observe(&scan);
    assert!(
        !g.check(100 * MS, 1.0, 0.0, [1.0, 1.0]).intervened,
        "fresh, empty"
    );
    let late = (c.guard.range_stale_ms as u64 + 1) * MS;
    assert!(g.check(late, 1.0, 0.0, [1.0, 1.0]).intervened, "stale");
}

#[test]
fn after_a_stop_a_command_that_turns_away_is_let_through() {
    let c = cfg();
    let mut g = guard(&c);
    let mut scan = RangeSensor::new(RangeSensorSection {
        noise_m: 0.0,
        beam_dropout: 0.0,
        ..c.plant.range_sensor
    });
    // Standing 0.3 m (clearance) in front of an obstacle, after a stop.
    let o = [obstacle(0.4 + 0.35 + 0.3, 0.0)];
    g.observe(&scan.scan(&o, [0.0, 0.0, 0.0], 0.0, 0).unwrap());
    assert!(g.check(MS, 0.5, 0.0, [5.0, 5.0]).intervened);
    assert_eq!(g.phase(), Phase::Braking);
    assert!(g.check(2 * MS, 0.0, 0.0, [5.0, 5.0]).intervened);
    assert_eq!(g.phase(), Phase::Holding);
    // Full forward is held back; a turn on the spot is let through once it has been asked for
    // 0.3 s on end.
    assert!(g.check(3 * MS, 0.0, 0.0, [5.0, 5.0]).intervened);
    let mut at = |g: &mut Guard, ms: u64, u: [f64; 2]| {
        g.observe(&scan.scan(&o, [0.0, 0.0, 0.0], 0.0, ms * MS).unwrap());
        g.check(ms * MS, 0.0, 0.0, u)
    };
    assert!(at(&mut g, 4, [3.0, -3.0]).intervened, "not at once");
    assert!(at(&mut g, 200, [3.0, -3.0]).intervened);
    assert!(
        at(&mut g, 250, [5.0, 5.0]).intervened,
        "forward again resets"
    );
    assert!(at(&mut g, 260, [3.0, -3.0]).intervened);
    assert!(at(&mut g, 400, [3.0, -3.0]).intervened);
    let turn = at(&mut g, 560, [3.0, -3.0]);
    assert!(!turn.intervened && turn.u == [3.0, -3.0], "{turn:?}");
    assert_eq!(g.phase(), Phase::Clear);
}

#[test]
fn a_standing_chair_without_range_data_is_held_without_a_stop_and_released_by_the_first_scan() {
    let c = cfg();
    let mut g = guard(&c);
    assert!(
        !g.check(0, 0.0, 0.0, [5.0, 5.0]).intervened,
        "waits one stale time"
    );
    assert!(g.check(200 * MS, 0.0, 0.0, [5.0, 5.0]).intervened, "held");
    assert_eq!(g.stops, 0, "not a stop: the chair stands");
    let mut scan = RangeScan {
        max_range_m: 8.0,
        beams: 1,
        ..RangeScan::default()
    };
    scan.ranges[0] = 8.0;
    scan.header.stamp_ns = 201 * MS;
    g.observe(&scan);
    let v = g.check(202 * MS, 0.0, 0.0, [5.0, 5.0]);
    assert!(
        !v.intervened && v.u == [5.0, 5.0],
        "released at once: {v:?}"
    );
}

#[test]
fn a_disabled_guard_passes_every_command() {
    let mut c = cfg();
    c.guard.enabled = false;
    let mut g = guard(&c);
    let v = g.check(0, 1.0, 0.0, [30.0, 30.0]);
    assert_eq!((v.u, v.intervened), ([30.0, 30.0], false));
}
