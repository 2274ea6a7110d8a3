//! `stack-odrive-driver`: the plant topics over an ODrive (ASCII protocol, firmware 0.5.x, two
//! wheel axes in torque mode). Each cycle at `odrive.rate_hz` (checked against the link budget at
//! load) it sends the newest actuator command as two `c` lines (clamped to
//! `odrive.torque_limit_nm`), asks `f` of both axes, turns the encoders into the wheelchair's
//! state by odometry and publishes `plant/state`; a few times a second it reads the axes' error
//! and state. No fresh command for `odrive.command_watchdog_ms`: the axes are set idle (zero
//! torque). An axis error other than the watchdog's, or a frozen encoder, latches a fault: axes
//! idle until the driver restarts. When the port drops the state goes stale (nothing is
//! published) and the driver reopens the port every `odrive.reconnect_ms`.

use stack_config::{AnyConfig, OdriveSection, WheelchairConfig};
use stack_ipc::{ActuatorCommand, DriverCounters, PlantState, WheelchairState, clock, signals};
use stack_odrive::axis::{self, Health, STATE_CLOSED_LOOP, STATE_IDLE};
use stack_odrive::codec::{self, LineSplitter};
use stack_odrive::command::CommandGate;
use stack_odrive::odometry::{Geometry, Odometry};
use stack_odrive::port::{PortError, SerialPort};
use stack_shell::{Joined, Loop, join, newest_valid};

const BIN: &str = "stack-odrive-driver";
/// No valid feedback for this long on an open port: close it and reopen (a hung drive), ns.
const STALL_NS: u64 = 500_000_000;
/// Torque above which an encoder that reports the same position cycle after cycle is frozen, N m.
const FROZEN_TORQUE_NM: f64 = 2.0;
/// How long an encoder may repeat itself under that torque, s.
const FROZEN_S: f64 = 0.3;
/// How long a stopping driver keeps reporting the braking chair, ns.
const SHUTDOWN_NS: u64 = 1_500_000_000;
/// The driver's own fault code for a frozen encoder (above the 32 axis error bits).
pub const FAULT_ENCODER_FROZEN: u64 = 1 << 32;

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => match &c.odrive {
            Some(o) => Driver::new(&j, c, o).run(&j),
            None => j.fail("no [odrive] section in the graph config (odrive.port)"),
        },
        AnyConfig::FlexibleArm(_) => j.not_in("flexible-arm"),
    }
}

/// What a reply is the answer to.
#[derive(Debug, Clone, Copy)]
enum Expect {
    Feedback(usize),
    Error(usize),
    State(usize),
}

struct Driver {
    o: OdriveSection,
    axes: [u8; 2],
    port: Option<SerialPort>,
    ever_connected: bool,
    next_try_ns: u64,
    splitter: LineSplitter,
    gate: CommandGate,
    odo: Odometry,
    armed: bool,
    fault: Option<u64>,
    c: DriverCounters,
    last_good_ns: u64,
    poll_every: u64,
    cycle: u64,
    last_pos: [Option<(f64, u32)>; 2],
    frozen_cycles: u32,
    out: Vec<u8>,
    expect: std::collections::VecDeque<Expect>,
    last_open_error: Option<String>,
    /// The last cycle lost replies: late ones may still come, so this cycle asks nothing.
    resync: bool,
    /// The error each axis reported at the last poll: a fault is latched when two polls in a
    /// row agree (the drive has already idled the axis itself; this is the driver's record).
    last_error: [Option<u32>; 2],
}

impl Driver {
    fn new(j: &Joined, c: &WheelchairConfig, o: &OdriveSection) -> Self {
        let geo = Geometry {
            wheel_radius: c.model.wheel_radius_m,
            half_track: o.half_track_m,
            gear_ratio: o.gear_ratio,
            signs: [o.right_sign as f64, o.left_sign as f64],
        };
        let b = stack_odrive::link_budget(o);
        eprintln!(
            "{BIN}: {} at {} baud, {} Hz: {:.0} bytes/cycle out, {:.0} in; {:.0} of {:.0} bytes/s \
             (at most {} Hz fit)",
            o.port,
            o.baud,
            o.rate_hz,
            b.tx_bytes_per_cycle,
            b.rx_bytes_per_cycle,
            b.needed_bytes_per_s,
            b.capacity_bytes_per_s,
            b.max_rate_hz
        );
        let _ = j;
        Self {
            o: o.clone(),
            axes: [o.right_axis, o.left_axis],
            port: None,
            ever_connected: false,
            next_try_ns: 0,
            splitter: LineSplitter::default(),
            gate: CommandGate::new(o.command_watchdog_ms, o.torque_limit_nm),
            odo: Odometry::new(geo, c.plant.initial_pose),
            armed: false,
            fault: None,
            c: DriverCounters {
                rate_mhz: (o.rate_hz * 1e3) as u64,
                baud: o.baud as u64,
                ..DriverCounters::default()
            },
            last_good_ns: 0,
            poll_every: ((o.rate_hz / o.error_poll_hz).round() as u64).max(1),
            cycle: 0,
            last_pos: [None; 2],
            frozen_cycles: (FROZEN_S * o.rate_hz).ceil() as u32,
            out: Vec::new(),
            expect: Default::default(),
            last_open_error: None,
            resync: false,
            last_error: [None; 2],
        }
    }

    fn line(&mut self, body: &str) {
        self.out
            .extend_from_slice(codec::frame(body, self.o.checksum).as_bytes());
        self.c.tx_lines += 1;
    }

    fn both(&mut self, f: impl Fn(u8) -> String) {
        for a in self.axes {
            let l = f(a);
            self.line(&l);
        }
    }

    fn flush(&mut self) -> Result<(), PortError> {
        let bytes = std::mem::take(&mut self.out);
        if let Some(p) = self.port.as_mut() {
            p.write_all(&bytes, self.o.reply_timeout_ms.ceil() as i32)?;
            self.c.tx_bytes += bytes.len() as u64;
        }
        Ok(())
    }

    fn drop_port(&mut self, why: &str) {
        if self.port.take().is_some() {
            eprintln!(
                "{BIN}: {}: link lost ({why}); the state goes stale until it is back",
                self.o.port
            );
        }
        self.armed = false;
        self.c.connected = 0;
        self.odo.rebase();
        self.last_pos = [None; 2];
        self.splitter.reset();
        self.expect.clear();
        self.out.clear();
        self.resync = false;
        self.last_error = [None; 2];
    }

    /// Opens the port and configures the axes (watchdog, torque mode, torque limit); idle.
    fn connect(&mut self, now_ns: u64) {
        self.next_try_ns = now_ns + (self.o.reconnect_ms * 1e6) as u64;
        match SerialPort::open(&self.o.port, self.o.baud) {
            Ok(p) => {
                self.port = Some(p);
                self.last_open_error = None;
                if self.ever_connected {
                    self.c.reconnects += 1;
                }
                self.ever_connected = true;
                self.c.connected = 1;
                self.last_good_ns = now_ns;
                eprintln!("{BIN}: {}: connected", self.o.port);
                let wd = format!("{}", self.o.drive_watchdog_ms * 1e-3);
                let lim = format!("{}", self.o.torque_limit_nm / self.o.gear_ratio);
                self.both(|a| {
                    codec::write(&format!("axis{a}.requested_state"), &STATE_IDLE.to_string())
                });
                self.both(|a| codec::write(&format!("axis{a}.config.watchdog_timeout"), &wd));
                self.both(|a| codec::write(&format!("axis{a}.config.enable_watchdog"), "1"));
                self.both(|a| {
                    codec::write(
                        &format!("axis{a}.controller.config.control_mode"),
                        &axis::CONTROL_MODE_TORQUE.to_string(),
                    )
                });
                self.both(|a| codec::write(&format!("axis{a}.motor.config.torque_lim"), &lim));
                if let Err(e) = self.flush() {
                    self.drop_port(&e.to_string());
                }
                // Poll the registers in the first cycle.
                self.cycle = 0;
            }
            Err(e) => {
                let msg = e.to_string();
                if self.last_open_error.as_deref() != Some(msg.as_str()) {
                    eprintln!("{BIN}: {msg}; retrying every {} ms", self.o.reconnect_ms);
                    self.last_open_error = Some(msg);
                }
            }
        }
    }

    fn latch(&mut self, code: u64, why: String) {
        if self.fault.is_none() {
            eprintln!("{BIN}: drive fault: {why}; axes idle until the driver restarts");
            self.fault = Some(code);
            self.c.faults += 1;
            self.c.fault_code = code;
        }
    }

    /// One cycle on an open port; Err when the port failed.
    fn cycle(
        &mut self,
        now_ns: u64,
        publish: &mut impl FnMut(PlantState),
    ) -> Result<(), PortError> {
        // Late bytes of an earlier cycle would be taken for this cycle's replies: drop them.
        let mut buf = [0u8; 1024];
        if let Some(p) = self.port.as_mut() {
            loop {
                let n = p.read(&mut buf, 0)?;
                if n == 0 {
                    break;
                }
                self.c.rx_bytes += n as u64;
            }
        }
        self.splitter.reset();
        let want = self.gate.torques(now_ns).filter(|_| self.fault.is_none());
        match (want, self.armed) {
            (Some(_), false) => {
                self.both(|a| {
                    codec::write(
                        &format!("axis{a}.requested_state"),
                        &STATE_CLOSED_LOOP.to_string(),
                    )
                });
                self.armed = true;
            }
            (None, true) => {
                self.both(|a| codec::torque(a, 0.0));
                self.both(|a| {
                    codec::write(&format!("axis{a}.requested_state"), &STATE_IDLE.to_string())
                });
                self.armed = false;
            }
            _ => {}
        }
        if let (Some(u), true) = (want, self.armed) {
            let geo = *self.odo.geometry();
            for (i, a) in self.axes.into_iter().enumerate() {
                self.line(&codec::torque(a, geo.motor_torque(i, u[i])));
            }
        }
        // Replies carry no request id: after a lost one, a late reply could be taken for the
        // answer to another request. So a cycle after a loss asks nothing and lets the line go
        // quiet (the torque lines above need no reply).
        let ask = !std::mem::take(&mut self.resync);
        for (i, a) in self.axes.into_iter().enumerate().filter(|_| ask) {
            self.line(&codec::feedback(a));
            self.expect.push_back(Expect::Feedback(i));
        }
        if ask && self.cycle % self.poll_every == 0 {
            for (i, a) in self.axes.into_iter().enumerate() {
                self.line(&codec::read(&format!("axis{a}.error")));
                self.expect.push_back(Expect::Error(i));
                self.line(&codec::read(&format!("axis{a}.current_state")));
                self.expect.push_back(Expect::State(i));
            }
        }
        self.cycle += 1;
        self.flush()?;
        // Replies, in the order asked, until all are in or the timeout.
        let until = now_ns + (self.o.reply_timeout_ms * 1e6) as u64;
        let mut fb: [Option<(f64, f64)>; 2] = [None; 2];
        let mut regs: [(Option<u32>, Option<u32>); 2] = [(None, None); 2];
        while !self.expect.is_empty() {
            let left_ms = until
                .saturating_sub(clock::monotonic_ns())
                .div_ceil(1_000_000);
            if left_ms == 0 {
                self.c.timeouts += 1;
                self.expect.clear();
                self.resync = true;
                break;
            }
            let Some(p) = self.port.as_mut() else { break };
            let n = p.read(&mut buf, left_ms as i32)?;
            self.c.rx_bytes += n as u64;
            for line in self.splitter.push(&buf[..n]) {
                self.c.rx_lines += 1;
                let Some(e) = self.expect.pop_front() else {
                    self.c.line_errors += 1;
                    continue;
                };
                let parsed = line.map_err(|e| e.to_string()).and_then(|l| {
                    codec::unframe(&l, self.o.checksum)
                        .map(str::to_owned)
                        .map_err(|e| e.to_string())
                });
                let ok = match (e, parsed) {
                    (Expect::Feedback(i), Ok(b)) => {
                        codec::parse_feedback(&b).map(|v| fb[i] = Some(v)).is_ok()
                    }
                    (Expect::Error(i), Ok(b)) => {
                        codec::parse_uint(&b).map(|v| regs[i].0 = Some(v)).is_ok()
                    }
                    (Expect::State(i), Ok(b)) => {
                        codec::parse_uint(&b).map(|v| regs[i].1 = Some(v)).is_ok()
                    }
                    (_, Err(_)) => false,
                };
                if !ok {
                    // Every later reply of this cycle may now answer another request than the
                    // one it seems to: ignore them (the next cycle drains them and asks nothing).
                    self.c.line_errors += 1;
                    self.resync = true;
                    self.expect.clear();
                    fb = [None; 2];
                    regs = [(None, None); 2];
                    break;
                }
            }
        }
        self.registers(regs);
        if let [Some(r), Some(l)] = fb {
            self.last_good_ns = now_ns;
            self.check_frozen([r, l], want);
            self.odo.update([r.0, l.0], [r.1, l.1]);
            let mut s = PlantState {
                watchdog_braking: (!self.armed) as u8,
                ..PlantState::default()
            };
            WheelchairState::from_array(&self.odo.state).write(&mut s);
            s.header.stamp_ns = now_ns;
            publish(s);
            self.c.states += 1;
        }
        if now_ns.saturating_sub(self.last_good_ns) > STALL_NS {
            return Err(PortError {
                port: self.o.port.clone(),
                what: "feedback",
                reason: format!("no valid reply for {} ms", STALL_NS / 1_000_000),
            });
        }
        Ok(())
    }

    fn registers(&mut self, regs: [(Option<u32>, Option<u32>); 2]) {
        let mut expired = false;
        for (i, (err, state)) in regs.into_iter().enumerate() {
            let a = self.axes[i];
            let confirmed = err.filter(|e| self.last_error[i] == Some(*e));
            if err.is_some() {
                self.last_error[i] = err;
            }
            match confirmed.map(axis::health) {
                Some(Health::Fault(e)) => self.latch(
                    e as u64,
                    format!("axis{a}.error = 0x{e:x} ({})", axis::error_names(e)),
                ),
                Some(Health::WatchdogExpired) => expired = true,
                _ => {}
            }
            if self.armed && state.is_some_and(|s| s != STATE_CLOSED_LOOP) {
                // The axis left closed loop (its watchdog, an error): arm again next cycle.
                self.armed = false;
            }
        }
        if expired && self.fault.is_none() {
            // The drive's watchdog expired (the link or this driver paused): clear and re-arm.
            self.line(codec::CLEAR_ERRORS);
            self.c.drive_watchdog_recoveries += 1;
            self.armed = false;
        }
    }

    fn check_frozen(&mut self, fb: [(f64, f64); 2], want: Option<[f64; 2]>) {
        for i in 0..2 {
            let pushing = want.is_some_and(|u| u[i].abs() > FROZEN_TORQUE_NM) && self.armed;
            let same = self.last_pos[i].is_some_and(|(p, _)| p == fb[i].0);
            let n = match self.last_pos[i] {
                Some((_, n)) if same && pushing => n + 1,
                _ => 0,
            };
            self.last_pos[i] = Some((fb[i].0, n));
            if n >= self.frozen_cycles {
                self.latch(
                    FAULT_ENCODER_FROZEN,
                    format!(
                        "axis{} encoder frozen for {FROZEN_S} s under torque",
                        self.axes[i]
                    ),
                );
            }
        }
    }

    fn run(mut self, j: &Joined) {
        let actuator = j.subscriber::<ActuatorCommand>();
        let mut state_out = j.publisher::<PlantState>();
        let max_age = (self.o.command_watchdog_ms * 1e6) as u64;
        let mut lp = Loop::new(j, self.o.rate_hz);
        let mut stop_at: Option<u64> = None;
        let report = lp.run_until(|tick, stats| {
            let check = |c: &ActuatorCommand| {
                c.check(2)?;
                c.header
                    .check_stamp("ActuatorCommand", tick.now_ns, max_age)?;
                Ok::<_, stack_ipc::SampleError>([c.u[0], c.u[1]])
            };
            if let Some(u) = newest_valid(&actuator, stats, check) {
                self.gate.receive(u, tick.now_ns);
            }
            let stop = signals::stop_requested();
            if stop {
                self.gate.clear();
                stop_at.get_or_insert(tick.now_ns);
            }
            if self.port.is_none() && tick.now_ns >= self.next_try_ns && !stop {
                self.connect(tick.now_ns);
            }
            if self.port.is_some() {
                let mut publish = |s: PlantState| {
                    if let Err(e) = state_out.publish(s) {
                        eprintln!("{BIN}: {e}");
                    }
                };
                if let Err(e) = self.cycle(tick.now_ns, &mut publish) {
                    self.drop_port(&e.to_string());
                    self.next_try_ns = tick.now_ns + (self.o.reconnect_ms * 1e6) as u64;
                }
            }
            self.c.command_watchdog_stops = self.gate.stops;
            // Stop: the cycle above has set the axes idle (no command: the chair's brakes hold);
            // the state is published until the chair is at rest, so the graph sees it stop.
            let at_rest = self.odo.state[0].abs() < 0.01 && self.odo.state[1].abs() < 0.01;
            let go_on = stop_at.is_none_or(|at| {
                self.port.is_some()
                    && (self.armed || !at_rest)
                    && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_NS
            });
            (self.c, go_on)
        });
        eprintln!(
            "{BIN}: link {}: {} lines / {} bytes out, {} lines / {} bytes in, {} line errors, \
             {} timeouts, {} reconnects, {} faults; {report}",
            self.o.port,
            self.c.tx_lines,
            self.c.tx_bytes,
            self.c.rx_lines,
            self.c.rx_bytes,
            self.c.line_errors,
            self.c.timeouts,
            self.c.reconnects,
            self.c.faults
        );
    }
}
