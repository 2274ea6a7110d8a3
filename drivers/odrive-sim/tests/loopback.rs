//! The driver's protocol session against the simulated drive, in process (bytes handed across
//! directly, no pty): arming, torques reaching the axes, odometry from the encoders, the drive's
//! watchdog and its recovery, a latched axis error, and replies that a fault has shifted.

use stack_odrive::odometry::{Geometry, Odometry};
use stack_odrive::session::Session;
use stack_odrive_sim::drive::Drive;
use stack_odrive_sim::faults::ReplyFaults;

fn setup() -> (Session, Drive, Geometry) {
    let cfg = stack_config::parse(
        include_str!("../../../config/wheelchair-hil.toml"),
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/wheelchair-hil.toml"
        ),
    )
    .expect("the HIL config loads");
    let o = cfg.odrive.expect("[odrive]");
    let geo = Geometry {
        wheel_radius: cfg.model.wheel_radius,
        half_track: o.half_track_m,
        gear_ratio: o.gear_ratio,
        signs: [o.right_sign as f64, o.left_sign as f64],
    };
    (
        Session::new(&o, Odometry::new(geo, [0.0; 3])),
        Drive::default(),
        geo,
    )
}

/// Hands `bytes` to the drive line by line at `now`; returns its replies through `faults`.
fn exchange(d: &mut Drive, bytes: &[u8], now: f64, faults: &mut ReplyFaults) -> Vec<u8> {
    for line in bytes.split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
        if let Some(r) = d.handle(line, now) {
            faults.push(r, now);
        }
    }
    faults.due(now)
}

/// One cycle at `now` with wheel torques `want`; the state it produced.
fn cycle(
    s: &mut Session,
    d: &mut Drive,
    want: Option<[f64; 2]>,
    now: f64,
    faults: &mut ReplyFaults,
) -> Option<[f64; 5]> {
    let out = s.begin(want);
    let replies = exchange(d, &out, now, faults);
    s.receive(&replies);
    let (state, after) = s.finish();
    let late = exchange(d, &after, now, faults);
    // What arrives after the cycle is what the driver drains at the next one.
    let _ = late;
    d.tick(now);
    state
}

#[test]
fn torques_reach_the_axes_and_the_encoders_come_back_as_odometry() {
    let (mut s, mut d, geo) = setup();
    let mut f = ReplyFaults::new(0, 0, 0.0);
    exchange(&mut d, &s.connected(), 0.0, &mut f);
    assert!(
        d.axes
            .iter()
            .all(|a| a.enable_watchdog && a.watchdog_timeout == 0.1)
    );
    assert!(cycle(&mut s, &mut d, Some([4.0, -2.0]), 0.0, &mut f).is_some());
    // Right wheel on axis 0 (+), left on axis 1 (-), gear 1: motor torques as the wheel torques.
    assert_eq!(d.axes[0].torque(), Some(4.0));
    assert_eq!(d.axes[1].torque(), Some(2.0));
    // The wheels turn: 1 rad and 0.5 rad forward.
    d.axes[0].pos = geo.motor_turns(0, 1.0);
    d.axes[1].pos = geo.motor_turns(1, 0.5);
    d.axes[0].vel = geo.motor_turns(0, 2.0);
    d.axes[1].vel = geo.motor_turns(1, 2.0);
    let x = cycle(&mut s, &mut d, Some([4.0, -2.0]), 0.01, &mut f).expect("a state");
    // Through the firmware's six decimals of turns.
    assert!((x[0] - 0.2 * 2.0).abs() < 1e-5, "v = r (2 + 2) / 2: {x:?}");
    assert!(x[1].abs() < 1e-5, "{x:?}");
    // One step of ds = r (1 + 0.5) / 2 along the mean heading dtheta / 2, dtheta = r (1 - 0.5) / 2l.
    let (ds, dth) = (0.2 * 0.75, 0.2 * 0.5 / 0.24);
    assert!((x[4] - dth).abs() < 1e-5, "{x:?}");
    assert!((x[2] - ds * (dth / 2.0).cos()).abs() < 1e-5, "{x:?}");
    assert!((x[3] - ds * (dth / 2.0).sin()).abs() < 1e-5, "{x:?}");
    // No command: the axes go idle (zero torque).
    cycle(&mut s, &mut d, None, 0.02, &mut f);
    assert_eq!(d.axes[0].torque(), None);
    assert_eq!(s.c.line_errors, 0);
}

#[test]
fn an_expired_drive_watchdog_is_cleared_and_the_axes_re_armed() {
    let (mut s, mut d, _) = setup();
    let mut f = ReplyFaults::new(0, 0, 0.0);
    exchange(&mut d, &s.connected(), 0.0, &mut f);
    cycle(&mut s, &mut d, Some([3.0, 3.0]), 0.0, &mut f);
    // The host goes silent for 0.2 s (> 0.1 s): the drive idles the axes.
    d.tick(0.2);
    assert_eq!(d.axes[0].torque(), None);
    assert_eq!(d.watchdog_trips, 2);
    // The driver resumes; two polls confirm the expiry, `sc` clears it, then it re-arms.
    let mut t = 0.2;
    for _ in 0..40 {
        t += 0.01;
        cycle(&mut s, &mut d, Some([3.0, 3.0]), t, &mut f);
    }
    assert_eq!(s.c.drive_watchdog_recoveries, 1);
    assert_eq!(d.axes[0].torque(), Some(3.0), "armed again");
    assert!(s.fault.is_none());
}

#[test]
fn an_axis_error_latches_a_fault_and_keeps_the_axes_idle() {
    let (mut s, mut d, _) = setup();
    let mut f = ReplyFaults::new(0, 0, 0.0);
    exchange(&mut d, &s.connected(), 0.0, &mut f);
    cycle(&mut s, &mut d, Some([3.0, 3.0]), 0.0, &mut f);
    d.raise(0, 0x40000);
    let mut t = 0.0;
    for _ in 0..30 {
        t += 0.01;
        cycle(&mut s, &mut d, Some([3.0, 3.0]), t, &mut f);
    }
    assert_eq!(s.c.faults, 1);
    assert_eq!(s.c.fault_code, 0x40000);
    assert!(
        s.fault
            .as_ref()
            .is_some_and(|(_, why)| why.contains("OVER_TEMP"))
    );
    assert!(d.axes.iter().all(|a| a.torque().is_none()), "both idle");
}

/// Encoders that do not move under 3 N m for 0.3 s are frozen; under 1 N m they are not judged.
#[test]
fn an_encoder_that_does_not_move_under_torque_is_frozen() {
    for (torque, frozen) in [(3.0, true), (1.0, false)] {
        let (mut s, mut d, _) = setup();
        let mut f = ReplyFaults::new(0, 0, 0.0);
        exchange(&mut d, &s.connected(), 0.0, &mut f);
        let mut t = 0.0;
        for _ in 0..50 {
            t += 0.01;
            cycle(&mut s, &mut d, Some([torque, torque]), t, &mut f);
        }
        assert_eq!(
            s.c.fault_code == 1 << 32,
            frozen,
            "{torque} N m: {:?}",
            s.fault
        );
    }
}

/// A reply cut short merges with the next one; every later reply of that cycle would answer
/// another request than it seems to (the state register's "8" read as the error register).
/// The session drops the rest of the cycle and never latches a fault from a shifted reply.
#[test]
fn shifted_replies_are_never_misread() {
    let (mut s, mut d, _) = setup();
    let mut f = ReplyFaults::new(0, 7, 0.0);
    exchange(&mut d, &s.connected(), 0.0, &mut f);
    let mut t = 0.0;
    let mut states = 0;
    // 1 N m: below the frozen-encoder threshold (these encoders do not move).
    for _ in 0..200 {
        t += 0.01;
        states += cycle(&mut s, &mut d, Some([1.0, 1.0]), t, &mut f).is_some() as u32;
    }
    assert!(f.partial > 20, "{}", f.partial);
    assert!(s.c.line_errors > 20, "{:?}", s.c);
    assert_eq!(
        s.c.faults, 0,
        "no fault from a misread register: {:?}",
        s.fault
    );
    assert!(
        states > 20,
        "cycles between the faults still delivered states: {states}"
    );
}
