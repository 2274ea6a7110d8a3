//! `stack-odrive-sim`: a simulated ODrive on a pseudo-terminal (a symlink at `odrive.port`),
//! backed by the wheelchair simulator with the plant's true parameters. At `plant.rate_hz` it
//! answers the driver's lines, runs the drive's watchdog, applies the axes' torques to the chair
//! (an idle axis engages the chair's fail-safe brake: `plant.brake_torque_nm`), reports the
//! wheels' encoders, and publishes what the world simulation publishes: `sensor/range` and
//! `plant/collision`. `[odrive.sim]` injects protocol faults.

use stack_config::{AnyConfig, OdriveSection, OdriveSimSection, WheelchairConfig};
use stack_ipc::{CollisionEvent, PlantCounters, Publisher, RangeScan, clock, signals};
use stack_odrive::codec::LineSplitter;
use stack_odrive::odometry::Geometry;
use stack_odrive_sim::drive::Drive;
use stack_odrive_sim::faults::ReplyFaults;
use stack_odrive_sim::pty::Pty;
use stack_plant::sim::PlantSim;
use stack_plant::simulated::SimulatedPlant;
use stack_shell::{Joined, Loop, Tick, join};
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

/// The simulator's state across ticks: the port, the drive behind it, the chair it moves and
/// how far the configured faults have gone.
struct Sim<'a> {
    j: &'a Joined,
    link: &'a Path,
    s: &'a OdriveSimSection,
    geo: Geometry,
    axes: [usize; 2],
    pty: Option<Pty>,
    plant: PlantSim,
    drive: Drive,
    faults: ReplyFaults,
    splitter: LineSplitter,
    wheel: [f64; 2],
    frozen: Option<(f64, f64)>,
    error_raised: bool,
    reopen_at: Option<f64>,
    disconnected: bool,
    unfed_max_s: f64,
    armed_before: [bool; 2],
    stop_at: Option<u64>,
    collision_out: Publisher<CollisionEvent>,
    scans_out: Publisher<RangeScan>,
}

fn run(j: &Joined, c: &WheelchairConfig, o: &OdriveSection) {
    let mut sim = Sim::new(j, c, o);
    let mut lp = Loop::new(j, c.plant.rate_hz);
    let dt = lp.period_ns() as f64 * 1e-9;
    let report = lp.run_until(|tick, _stats| sim.step(tick, dt));
    eprintln!(
        "{BIN}: {}; drive watchdog trips {}, longest unfed torque {:.0} ms, replies garbled {} / cut {}; {report}",
        sim.plant.exit_line(),
        sim.drive.watchdog_trips,
        sim.unfed_max_s * 1e3,
        sim.faults.garbled,
        sim.faults.partial
    );
}

impl<'a> Sim<'a> {
    /// Opens the port and builds the chair, the drive and the publishers.
    fn new(j: &'a Joined, c: &WheelchairConfig, o: &'a OdriveSection) -> Self {
        let link = Path::new(&o.port);
        let pty = Some(open(link, j));
        let plant = PlantSim::from_sections(&c.model, &c.plant, &c.world);
        // The encoders turn with the true wheels: the true half track, the driver's gear and signs.
        let geo = Geometry {
            wheel_radius: c.model.wheel_radius,
            half_track: c.plant.true_half_track_m,
            gear_ratio: o.gear_ratio,
            signs: [o.right_sign as f64, o.left_sign as f64],
        };
        let axes = [o.right_axis as usize, o.left_axis as usize];
        let s = &o.sim;
        let drive = Drive {
            watchdog_broken: !s.watchdog_works,
            ..Drive::default()
        };
        let faults = ReplyFaults::new(s.garble_every, s.partial_every, s.reply_delay_ms);
        Self {
            j,
            link,
            s,
            geo,
            axes,
            pty,
            plant,
            drive,
            faults,
            splitter: LineSplitter::default(),
            wheel: [0.0; 2],
            frozen: None,
            error_raised: false,
            reopen_at: None,
            disconnected: false,
            unfed_max_s: 0.0,
            armed_before: [false; 2],
            stop_at: None,
            collision_out: j.publisher::<CollisionEvent>(),
            scans_out: j.publisher::<RangeScan>(),
        }
    }

    /// One tick of `dt` s: the faults due, the port, the drive, the chair, the encoders and the
    /// range sensor; the counters and whether to go on.
    fn step(&mut self, tick: Tick, dt: f64) -> (PlantCounters, bool) {
        let t = self.j.scenario_time(tick.now_ns);
        self.inject_faults(t);
        self.serve_port(t);
        self.tick_drive(t);
        self.advance_plant(t, dt, tick.now_ns);
        self.update_encoders(t, dt);
        if let Some(scan) = self.plant.sense(t, tick.now_ns) {
            let _ = self.scans_out.publish(scan);
        }
        if signals::stop_requested() && self.stop_at.is_none() {
            self.stop_at = Some(tick.now_ns);
            self.plant.shutdown();
        }
        let counters = PlantCounters {
            unfed_torque_max_ms: (self.unfed_max_s * 1e3) as u64,
            drive_watchdog_trips: self.drive.watchdog_trips,
            ..self.plant.counters()
        };
        let go_on = self.stop_at.is_none_or(|at| {
            !self.plant.at_rest() && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_BRAKING_NS
        });
        (counters, go_on)
    }

    /// At `t`: drops the port, brings it back and raises the axis error when `[odrive.sim]`
    /// says so.
    fn inject_faults(&mut self, t: f64) {
        let s = self.s;
        // The disconnect: close the pty (the driver's reads hang up), reopen it later.
        if let (Some(at), false) = (s.disconnect_at_s, self.disconnected)
            && t >= at
        {
            self.disconnected = true;
            self.pty = None;
            self.faults.clear();
            self.splitter.reset();
            self.reopen_at = Some(t + s.disconnect_for_s);
            eprintln!(
                "{BIN}: port dropped at t = {t:.2} s for {:.2} s",
                s.disconnect_for_s
            );
        }
        if self.reopen_at.is_some_and(|r| t >= r) {
            self.reopen_at = None;
            self.pty = Some(open(self.link, self.j));
            eprintln!(
                "{BIN}: port back at t = {t:.2} s; chair at v {:.3} m/s, omega {:.3} rad/s",
                self.plant.state[0], self.plant.state[1]
            );
        }
        if let (Some(at), false) = (s.error_at_s, self.error_raised)
            && t >= at
        {
            self.error_raised = true;
            self.drive.raise(self.axes[0], s.error_flags);
            eprintln!(
                "{BIN}: raised axis{} error 0x{:x} at t = {t:.2} s",
                self.axes[0], s.error_flags
            );
        }
    }

    /// Lines in, replies out: the drive answers every line read, the faults delay or spoil the
    /// replies, and those due by `t` are written.
    fn serve_port(&mut self, t: f64) {
        let Some(p) = self.pty.as_mut() else {
            return;
        };
        let mut buf = [0u8; 4096];
        while let Some(n) = p.read(&mut buf) {
            // The firmware also ends a line at '!'.
            let bytes: Vec<u8> = buf[..n]
                .iter()
                .map(|&b| if b == b'!' { b'\n' } else { b })
                .collect();
            for line in self.splitter.push(&bytes).into_iter().flatten() {
                if let Some(r) = self.drive.handle(&line, t) {
                    self.faults.push(r, t);
                }
            }
        }
        let out = self.faults.due(t);
        if !out.is_empty() {
            p.write(&out);
        }
    }

    /// Runs the drive's watchdog and reports its trips and the axes' changes of state; idles
    /// the axes once a stop was requested.
    fn tick_drive(&mut self, t: f64) {
        // A drive does not see its host go away: only its watchdog stops the motors.
        let before = self.drive.watchdog_trips;
        self.drive.tick(t);
        if self.drive.watchdog_trips > before {
            eprintln!("{BIN}: watchdog expired at t = {t:.3} s: axes idle (zero torque)");
        }
        for (i, a) in self.drive.axes.iter().enumerate() {
            let on = a.torque().is_some();
            if on != self.armed_before[i] {
                self.armed_before[i] = on;
                eprintln!(
                    "{BIN}: axis{i} {} at t = {t:.3} s",
                    if on { "in closed loop" } else { "idle" }
                );
            }
        }
        if self.stop_at.is_some() {
            self.drive.idle_all();
        }
    }

    /// Advances the chair by `dt` under the axes' torques (or the fail-safe brake), tracking
    /// the longest unfed torque and publishing the collisions.
    fn advance_plant(&mut self, t: f64, dt: f64, now_ns: u64) {
        let (axes, geo) = (self.axes, &self.geo);
        // Torques: both axes in closed loop, or the fail-safe brake.
        let motor = [
            self.drive.axes[axes[0]].torque(),
            self.drive.axes[axes[1]].torque(),
        ];
        for a in &self.drive.axes {
            if a.torque().is_some_and(|tq| tq.abs() > 1e-9) {
                self.unfed_max_s = self.unfed_max_s.max(t - a.last_feed);
            }
        }
        let u = match motor {
            [Some(r), Some(l)] => Some([geo.wheel_torque(0, r), geo.wheel_torque(1, l)]),
            _ => None,
        };
        for mut ev in self.plant.advance(t, dt, u.as_ref().map(|u| (u, 0.0))) {
            ev.header.stamp_ns = now_ns;
            eprintln!(
                "{BIN}: collision #{} with obstacle {} at t = {t:.2} s",
                ev.count, ev.obstacle
            );
            let _ = self.collision_out.publish(ev);
        }
    }

    /// The encoders: wheel rates from the true (v, omega), integrated over `dt`; the first
    /// axis's frozen from `freeze_encoder_at_s` on.
    fn update_encoders(&mut self, t: f64, dt: f64) {
        let (axes, geo) = (self.axes, &self.geo);
        let st = self.plant.state;
        let rates = [
            (st[0] + geo.half_track * st[1]) / geo.wheel_radius,
            (st[0] - geo.half_track * st[1]) / geo.wheel_radius,
        ];
        for i in 0..2 {
            self.wheel[i] += rates[i] * dt;
            let ax = &mut self.drive.axes[axes[i]];
            ax.pos = geo.motor_turns(i, self.wheel[i]);
            ax.vel = geo.motor_turns(i, rates[i]);
        }
        if self.s.freeze_encoder_at_s.is_some_and(|at| t >= at) {
            let ax = &mut self.drive.axes[axes[0]];
            let (p, v) = *self.frozen.get_or_insert((ax.pos, ax.vel));
            ax.pos = p;
            ax.vel = v;
        }
    }
}
