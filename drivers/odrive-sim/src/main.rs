//! `stack-odrive-sim`: a simulated ODrive on a pseudo-terminal (a symlink at `odrive.port`),
//! backed by the wheelchair simulator with the plant's true parameters. At `plant.rate_hz` it
//! answers the driver's lines, runs the drive's watchdog, applies the axes' torques to the chair
//! (an idle axis engages the chair's fail-safe brake: `plant.brake_torque_nm`), reports the
//! wheels' encoders, and publishes what the world simulation publishes: `sensor/range` and
//! `plant/collision`. `[odrive.sim]` injects protocol faults.

use stack_config::{AnyConfig, OdriveSection, WheelchairConfig};
use stack_ipc::{CollisionEvent, PlantCounters, RangeScan, clock, signals};
use stack_odrive::codec::LineSplitter;
use stack_odrive::odometry::Geometry;
use stack_odrive_sim::drive::Drive;
use stack_odrive_sim::faults::ReplyFaults;
use stack_odrive_sim::pty::Pty;
use stack_plant::sim::PlantSim;
use stack_plant::simulated::SimulatedPlant;
use stack_shell::{Joined, Loop, join};
use std::path::Path;

const BIN: &str = "stack-odrive-sim";
const SHUTDOWN_BRAKING_NS: u64 = 1_500_000_000;

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => match &c.odrive {
            Some(o) => run(&j, c, o),
            None => j.fail("no [odrive] section in the graph config (odrive.port)"),
        },
        AnyConfig::FlexibleArm(_) => j.not_in("flexible-arm"),
    }
}

fn open(link: &Path, j: &Joined) -> Pty {
    match Pty::open(link) {
        Ok(p) => {
            eprintln!(
                "{BIN}: serving the ODrive protocol on {} -> {}",
                link.display(),
                p.slave_path.display()
            );
            p
        }
        Err(e) => j.fail(&format!("odrive.port: {e}")),
    }
}

fn run(j: &Joined, c: &WheelchairConfig, o: &OdriveSection) {
    let link = Path::new(&o.port);
    let mut pty = Some(open(link, j));
    let mut plant = PlantSim::from_sections(&c.model, &c.plant, &c.world);
    // The encoders turn with the true wheels: the true half track, the driver's gear and signs.
    let geo = Geometry {
        wheel_radius: c.model.wheel_radius,
        half_track: c.plant.true_half_track_m,
        gear_ratio: o.gear_ratio,
        signs: [o.right_sign as f64, o.left_sign as f64],
    };
    let axes = [o.right_axis as usize, o.left_axis as usize];
    let s = &o.sim;
    let mut drive = Drive {
        watchdog_broken: !s.watchdog_works,
        ..Drive::default()
    };
    let mut faults = ReplyFaults::new(s.garble_every, s.partial_every, s.reply_delay_ms);
    let mut splitter = LineSplitter::default();
    let mut wheel = [0.0f64; 2];
    let mut frozen: Option<(f64, f64)> = None;
    let mut error_raised = false;
    let mut reopen_at: Option<f64> = None;
    let mut disconnected = false;
    let mut unfed_max_s = 0.0f64;
    let mut armed_before = [false; 2];
    let mut stop_at: Option<u64> = None;
    let mut collision_out = j.publisher::<CollisionEvent>();
    let mut scans_out = j.publisher::<RangeScan>();
    let mut lp = Loop::new(j, c.plant.rate_hz);
    let dt = lp.period_ns() as f64 * 1e-9;
    let report = lp.run_until(|tick, _stats| {
        let t = j.scenario_time(tick.now_ns);
        // The disconnect: close the pty (the driver's reads hang up), reopen it later.
        if let (Some(at), false) = (s.disconnect_at_s, disconnected)
            && t >= at
        {
            disconnected = true;
            pty = None;
            faults.clear();
            splitter.reset();
            reopen_at = Some(t + s.disconnect_for_s);
            eprintln!(
                "{BIN}: port dropped at t = {t:.2} s for {:.2} s",
                s.disconnect_for_s
            );
        }
        if reopen_at.is_some_and(|r| t >= r) {
            reopen_at = None;
            pty = Some(open(link, j));
            eprintln!(
                "{BIN}: port back at t = {t:.2} s; chair at v {:.3} m/s, omega {:.3} rad/s",
                plant.state[0], plant.state[1]
            );
        }
        if let (Some(at), false) = (s.error_at_s, error_raised)
            && t >= at
        {
            error_raised = true;
            drive.raise(axes[0], s.error_flags);
            eprintln!(
                "{BIN}: raised axis{} error 0x{:x} at t = {t:.2} s",
                axes[0], s.error_flags
            );
        }
        // Lines in, replies out.
        if let Some(p) = pty.as_mut() {
            let mut buf = [0u8; 4096];
            while let Some(n) = p.read(&mut buf) {
                // The firmware also ends a line at '!'.
                let bytes: Vec<u8> = buf[..n]
                    .iter()
                    .map(|&b| if b == b'!' { b'\n' } else { b })
                    .collect();
                for line in splitter.push(&bytes).into_iter().flatten() {
                    if let Some(r) = drive.handle(&line, t) {
                        faults.push(r, t);
                    }
                }
            }
            let out = faults.due(t);
            if !out.is_empty() {
                p.write(&out);
            }
        }
        // A drive does not see its host go away: only its watchdog stops the motors.
        let before = drive.watchdog_trips;
        drive.tick(t);
        if drive.watchdog_trips > before {
            eprintln!("{BIN}: watchdog expired at t = {t:.3} s: axes idle (zero torque)");
        }
        for (i, a) in drive.axes.iter().enumerate() {
            let on = a.torque().is_some();
            if on != armed_before[i] {
                armed_before[i] = on;
                eprintln!(
                    "{BIN}: axis{i} {} at t = {t:.3} s",
                    if on { "in closed loop" } else { "idle" }
                );
            }
        }
        if stop_at.is_some() {
            drive.idle_all();
        }
        // Torques: both axes in closed loop, or the fail-safe brake.
        let motor = [drive.axes[axes[0]].torque(), drive.axes[axes[1]].torque()];
        for a in &drive.axes {
            if a.torque().is_some_and(|tq| tq.abs() > 1e-9) {
                unfed_max_s = unfed_max_s.max(t - a.last_feed);
            }
        }
        let u = match motor {
            [Some(r), Some(l)] => Some([geo.wheel_torque(0, r), geo.wheel_torque(1, l)]),
            _ => None,
        };
        for mut ev in plant.advance(t, dt, u.as_ref().map(|u| (u, 0.0))) {
            ev.header.stamp_ns = tick.now_ns;
            eprintln!(
                "{BIN}: collision #{} with obstacle {} at t = {t:.2} s",
                ev.count, ev.obstacle
            );
            let _ = collision_out.publish(ev);
        }
        // The encoders: wheel rates from the true (v, omega), integrated.
        let st = plant.state;
        let rates = [
            (st[0] + geo.half_track * st[1]) / geo.wheel_radius,
            (st[0] - geo.half_track * st[1]) / geo.wheel_radius,
        ];
        for i in 0..2 {
            wheel[i] += rates[i] * dt;
            let ax = &mut drive.axes[axes[i]];
            ax.pos = geo.motor_turns(i, wheel[i]);
            ax.vel = geo.motor_turns(i, rates[i]);
        }
        if s.freeze_encoder_at_s.is_some_and(|at| t >= at) {
            let ax = &mut drive.axes[axes[0]];
            let (p, v) = *frozen.get_or_insert((ax.pos, ax.vel));
            ax.pos = p;
            ax.vel = v;
        }
        if let Some(scan) = plant.sense(t, tick.now_ns) {
            let _ = scans_out.publish(scan);
        }
        if signals::stop_requested() && stop_at.is_none() {
            stop_at = Some(tick.now_ns);
            plant.shutdown();
        }
        let counters = PlantCounters {
            unfed_torque_max_ms: (unfed_max_s * 1e3) as u64,
            drive_watchdog_trips: drive.watchdog_trips,
            ..plant.counters()
        };
        let go_on = stop_at.is_none_or(|at| {
            !plant.at_rest() && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_BRAKING_NS
        });
        (counters, go_on)
    });
    eprintln!(
        "{BIN}: {}; drive watchdog trips {}, longest unfed torque {:.0} ms, replies garbled {} / cut {}; {report}",
        plant.exit_line(),
        drive.watchdog_trips,
        unfed_max_s * 1e3,
        faults.garbled,
        faults.partial
    );
}
