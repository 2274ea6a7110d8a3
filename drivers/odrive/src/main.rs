//! `stack-odrive-driver`: the plant topics over an ODrive (ASCII protocol, firmware 0.5.x, two
//! wheel axes in torque mode). Each cycle at `odrive.rate_hz` (checked against the link budget at
//! load) the session (`stack_odrive::session`) sends the newest actuator command as two `c` lines
//! (clamped to `odrive.torque_limit_nm`), asks `f` of both axes and turns the encoders into the
//! wheelchair's state by odometry, published on `plant/state`; a few times a second it reads the
//! axes' error and state. No fresh command for `odrive.command_watchdog_ms`: the axes are set
//! idle (zero torque). An axis error other than the watchdog's, or a frozen encoder, latches a
//! fault: axes idle until the driver restarts. When the port drops the state goes stale (nothing
//! is published) and the driver reopens the port every `odrive.reconnect_ms`.

use stack_config::{AnyConfig, OdriveSection, WheelchairParams};
use stack_ipc::{ActuatorCommand, DriverCounters, PlantState, WheelchairState, clock, signals};
use stack_odrive::command::CommandGate;
use stack_odrive::odometry::{Geometry, Odometry};
use stack_odrive::port::{PortError, SerialPort};
use stack_odrive::session::Session;
use stack_shell::{Joined, Loop, join, newest_valid};

const BIN: &str = "stack-odrive-driver";
/// No valid feedback for this long on an open port: close it and reopen (a hung drive), ns.
const STALL_NS: u64 = 500_000_000;
/// How long a stopping driver keeps reporting the braking chair, ns.
const SHUTDOWN_NS: u64 = 1_500_000_000;

fn main() {
    let j = join(BIN);
    match &j.scenario {
        AnyConfig::Wheelchair(c) => match &c.odrive {
            Some(o) => Driver::new(o, &c.model, c.plant.initial_pose).run(&j),
            None => j.fail("no [odrive] section in the graph config (odrive.port)"),
        },
        AnyConfig::FlexibleArm(_) => j.not_in("flexible-arm"),
    }
}

struct Driver {
    o: OdriveSection,
    port: Option<SerialPort>,
    ever_connected: bool,
    next_try_ns: u64,
    gate: CommandGate,
    session: Session,
    c: DriverCounters,
    last_good_ns: u64,
    last_open_error: Option<String>,
    fault_reported: bool,
}

impl Driver {
    /// The driver of `[odrive]` on the chair `model`, its odometry starting at `start`.
    fn new(o: &OdriveSection, model: &WheelchairParams, start: [f64; 3]) -> Self {
        let geo = Geometry {
            wheel_radius: model.wheel_radius,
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
        Self {
            o: o.clone(),
            port: None,
            ever_connected: false,
            next_try_ns: 0,
            gate: CommandGate::new(o.command_watchdog_ms, o.torque_limit_nm),
            session: Session::new(o, Odometry::new(geo, start)),
            c: DriverCounters {
                rate_mhz: (o.rate_hz * 1e3) as u64,
                baud: o.baud as u64,
                ..DriverCounters::default()
            },
            last_good_ns: 0,
            last_open_error: None,
            fault_reported: false,
        }
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), PortError> {
        if let Some(p) = self.port.as_mut() {
            p.write_all(bytes, self.o.reply_timeout_ms.ceil() as i32)?;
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
        self.c.connected = 0;
        self.session.lost();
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
                let setup = self.session.connected();
                if let Err(e) = self.send(&setup) {
                    self.drop_port(&e.to_string());
                }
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

    /// One cycle on an open port; Err when the port failed.
    fn cycle(&mut self, now_ns: u64) -> Result<Option<[f64; 5]>, PortError> {
        let mut buf = [0u8; 1024];
        // Late bytes of an earlier cycle would be taken for this cycle's replies: drop them.
        if let Some(p) = self.port.as_mut() {
            loop {
                let n = p.read(&mut buf, 0)?;
                if n == 0 {
                    break;
                }
                self.c.rx_bytes += n as u64;
            }
        }
        let want = self.gate.torques(now_ns);
        let out = self.session.begin(want);
        self.send(&out)?;
        // Replies, in the order asked, until all are in or the timeout.
        let until = now_ns + (self.o.reply_timeout_ms * 1e6) as u64;
        while self.session.waiting() {
            let left_ms = until
                .saturating_sub(clock::monotonic_ns())
                .div_ceil(1_000_000);
            let Some(p) = self.port.as_mut().filter(|_| left_ms > 0) else {
                break;
            };
            let n = p.read(&mut buf, left_ms as i32)?;
            self.c.rx_bytes += n as u64;
            self.session.receive(&buf[..n]);
        }
        let (state, out) = self.session.finish();
        self.send(&out)?;
        if state.is_some() {
            self.last_good_ns = now_ns;
        }
        if now_ns.saturating_sub(self.last_good_ns) > STALL_NS {
            return Err(PortError {
                port: self.o.port.clone(),
                what: "feedback",
                reason: format!("no valid reply for {} ms", STALL_NS / 1_000_000),
            });
        }
        Ok(state)
    }

    fn counters(&mut self) -> DriverCounters {
        let s = self.session.c;
        self.c.tx_lines = s.tx_lines;
        self.c.rx_lines = s.rx_lines;
        self.c.line_errors = s.line_errors;
        self.c.timeouts = s.timeouts;
        self.c.faults = s.faults;
        self.c.fault_code = s.fault_code;
        self.c.drive_watchdog_recoveries = s.drive_watchdog_recoveries;
        self.c.states = s.states;
        self.c.command_watchdog_stops = self.gate.stops;
        self.c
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
                match self.cycle(tick.now_ns) {
                    Ok(Some(x)) => {
                        let mut s = PlantState {
                            watchdog_braking: (!self.session.armed()) as u8,
                            ..PlantState::default()
                        };
                        WheelchairState::from_array(&x).write(&mut s);
                        s.header.stamp_ns = tick.now_ns;
                        if let Err(e) = state_out.publish(s) {
                            eprintln!("{BIN}: {e}");
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        self.drop_port(&e.to_string());
                        self.next_try_ns = tick.now_ns + (self.o.reconnect_ms * 1e6) as u64;
                    }
                }
            }
            if let (Some((_, why)), false) = (&self.session.fault, self.fault_reported) {
                eprintln!("{BIN}: drive fault: {why}; axes idle until the driver restarts");
                self.fault_reported = true;
            }
            // Stop: the cycle above has set the axes idle (no command: the chair's brakes hold);
            // the state is published until the chair is at rest, so the graph sees it stop.
            let x = self.session.odo.state;
            let at_rest = x[0].abs() < 0.01 && x[1].abs() < 0.01;
            let go_on = stop_at.is_none_or(|at| {
                self.port.is_some()
                    && (self.session.armed() || !at_rest)
                    && clock::monotonic_ns().saturating_sub(at) < SHUTDOWN_NS
            });
            (self.counters(), go_on)
        });
        let c = self.counters();
        eprintln!(
            "{BIN}: link {}: {} lines / {} bytes out, {} lines / {} bytes in, {} line errors, \
             {} timeouts, {} reconnects, {} faults; {report}",
            self.o.port,
            c.tx_lines,
            c.tx_bytes,
            c.rx_lines,
            c.rx_bytes,
            c.line_errors,
            c.timeouts,
            c.reconnects,
            c.faults
        );
    }
}
