//! One connection's protocol session, without I/O: the lines each cycle sends (arming, torques,
//! feedback requests, register polls), the replies matched to the requests in order, the axis
//! registers mapped to a fault, a frozen encoder detected, and the odometry advanced. The binary
//! moves the bytes; tests run a session against the simulated drive in process.
//!
//! Replies carry no request id, so after a lost, garbled or cut reply the rest of that cycle's
//! replies are ignored and the next cycle asks nothing (its torque lines need no reply): a late
//! reply is never taken for the answer to another request.

use crate::axis::{self, Health, STATE_CLOSED_LOOP, STATE_IDLE};
use crate::codec::{self, LineSplitter};
use crate::odometry::Odometry;
use stack_config::OdriveSection;

/// Torque above which an encoder that reports the same position cycle after cycle is frozen, N m.
pub const FROZEN_TORQUE_NM: f64 = 2.0;
/// How long an encoder may repeat itself under that torque, s.
pub const FROZEN_S: f64 = 0.3;
/// The fault code of a frozen encoder (above the 32 axis error bits).
pub const FAULT_ENCODER_FROZEN: u64 = 1 << 32;

/// What a reply answers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    Feedback(usize),
    Error(usize),
    State(usize),
}

/// The session's counters (the link's byte counts are the port's).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SessionCounters {
    /// Lines sent.
    pub tx_lines: u64,
    /// Lines received.
    pub rx_lines: u64,
    /// Lines refused (garbled, cut, over-long, bad checksum, unexpected).
    pub line_errors: u64,
    /// Cycles whose replies did not all arrive.
    pub timeouts: u64,
    /// Faults latched.
    pub faults: u64,
    /// The latched fault's code.
    pub fault_code: u64,
    /// Expired drive watchdogs cleared.
    pub drive_watchdog_recoveries: u64,
    /// Cycles that produced a state.
    pub states: u64,
}

/// A protocol session over one connection (the fault and the pose outlive a reconnect).
#[derive(Debug, Clone)]
pub struct Session {
    axes: [u8; 2],
    checksum: bool,
    drive_watchdog_s: f64,
    motor_torque_lim: f64,
    poll_every: u64,
    frozen_cycles: u32,
    splitter: LineSplitter,
    expect: std::collections::VecDeque<Expect>,
    fb: [Option<(f64, f64)>; 2],
    regs: [(Option<u32>, Option<u32>); 2],
    resync: bool,
    armed: bool,
    cycle: u64,
    last_error: [Option<u32>; 2],
    last_pos: [Option<(f64, u32)>; 2],
    out: Vec<u8>,
    commanded: Option<[f64; 2]>,
    /// The latched fault and why.
    pub fault: Option<(u64, String)>,
    /// The odometry.
    pub odo: Odometry,
    /// Counters.
    pub c: SessionCounters,
}

impl Session {
    /// A session for `o` with odometry `odo`.
    pub fn new(o: &OdriveSection, odo: Odometry) -> Self {
        Self {
            axes: [o.right_axis, o.left_axis],
            checksum: o.checksum,
            drive_watchdog_s: o.drive_watchdog_ms * 1e-3,
            motor_torque_lim: o.torque_limit_nm / o.gear_ratio,
            poll_every: ((o.rate_hz / o.error_poll_hz).round() as u64).max(1),
            frozen_cycles: (FROZEN_S * o.rate_hz).ceil() as u32,
            splitter: LineSplitter::default(),
            expect: Default::default(),
            fb: [None; 2],
            regs: [(None, None); 2],
            resync: false,
            armed: false,
            cycle: 0,
            last_error: [None; 2],
            last_pos: [None; 2],
            out: Vec::new(),
            commanded: None,
            fault: None,
            odo,
            c: SessionCounters::default(),
        }
    }

    /// True while the axes are (believed) in closed loop.
    pub fn armed(&self) -> bool {
        self.armed
    }

    fn line(&mut self, body: &str) {
        self.out
            .extend_from_slice(codec::frame(body, self.checksum).as_bytes());
        self.c.tx_lines += 1;
    }

    fn both(&mut self, f: impl Fn(u8) -> String) {
        for a in self.axes {
            let l = f(a);
            self.line(&l);
        }
    }

    fn request_state(&mut self, s: u32) {
        self.both(|a| codec::write(&format!("axis{a}.requested_state"), &s.to_string()));
    }

    /// A (re)opened port: forget the old connection's replies and encoder origin, and configure
    /// the axes: idle, the drive's watchdog, torque control, the torque limit. Returns the bytes.
    pub fn connected(&mut self) -> Vec<u8> {
        self.lost();
        self.request_state(STATE_IDLE);
        let wd = format!("{}", self.drive_watchdog_s);
        let lim = format!("{}", self.motor_torque_lim);
        self.both(|a| codec::write(&format!("axis{a}.config.watchdog_timeout"), &wd));
        self.both(|a| codec::write(&format!("axis{a}.config.enable_watchdog"), "1"));
        let mode = axis::CONTROL_MODE_TORQUE.to_string();
        self.both(|a| codec::write(&format!("axis{a}.controller.config.control_mode"), &mode));
        self.both(|a| codec::write(&format!("axis{a}.motor.config.torque_lim"), &lim));
        std::mem::take(&mut self.out)
    }

    /// The port is gone: nothing is armed, nothing expected; the pose is kept.
    pub fn lost(&mut self) {
        self.armed = false;
        self.odo.rebase();
        self.last_pos = [None; 2];
        self.splitter.reset();
        self.expect.clear();
        self.out.clear();
        self.resync = false;
        self.last_error = [None; 2];
        self.cycle = 0;
    }

    /// Starts a cycle with the wheel torques to apply (None: no fresh command, set the axes
    /// idle); returns the bytes to send. Bytes still unread from earlier cycles must have been
    /// discarded by the caller.
    pub fn begin(&mut self, want: Option<[f64; 2]>) -> Vec<u8> {
        self.splitter.reset();
        self.fb = [None; 2];
        self.regs = [(None, None); 2];
        let want = want.filter(|_| self.fault.is_none());
        self.commanded = want;
        match (want, self.armed) {
            (Some(_), false) => {
                self.request_state(STATE_CLOSED_LOOP);
                self.armed = true;
            }
            (None, true) => {
                self.both(|a| codec::torque(a, 0.0));
                self.request_state(STATE_IDLE);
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
        let ask = !std::mem::take(&mut self.resync);
        if ask {
            for (i, a) in self.axes.into_iter().enumerate() {
                self.line(&codec::feedback(a));
                self.expect.push_back(Expect::Feedback(i));
            }
            if self.cycle.is_multiple_of(self.poll_every) {
                for (i, a) in self.axes.into_iter().enumerate() {
                    self.line(&codec::read(&format!("axis{a}.error")));
                    self.expect.push_back(Expect::Error(i));
                    self.line(&codec::read(&format!("axis{a}.current_state")));
                    self.expect.push_back(Expect::State(i));
                }
            }
        }
        self.cycle += 1;
        std::mem::take(&mut self.out)
    }

    /// True while replies of this cycle are outstanding.
    pub fn waiting(&self) -> bool {
        !self.expect.is_empty()
    }

    /// Bytes that arrived from the drive.
    pub fn receive(&mut self, bytes: &[u8]) {
        for line in self.splitter.push(bytes) {
            self.c.rx_lines += 1;
            let Some(e) = self.expect.pop_front() else {
                // Nothing asked (a reply after a loss, or a message the driver did not ask for).
                self.c.line_errors += 1;
                continue;
            };
            let body = line
                .ok()
                .and_then(|l| codec::unframe(&l, self.checksum).ok().map(str::to_owned));
            let ok = match (e, body) {
                (Expect::Feedback(i), Some(b)) => codec::parse_feedback(&b)
                    .map(|v| self.fb[i] = Some(v))
                    .is_ok(),
                (Expect::Error(i), Some(b)) => codec::parse_uint(&b)
                    .map(|v| self.regs[i].0 = Some(v))
                    .is_ok(),
                (Expect::State(i), Some(b)) => codec::parse_uint(&b)
                    .map(|v| self.regs[i].1 = Some(v))
                    .is_ok(),
                (_, None) => false,
            };
            if !ok {
                self.c.line_errors += 1;
                self.resync = true;
                self.expect.clear();
                self.fb = [None; 2];
                self.regs = [(None, None); 2];
                return;
            }
        }
    }

    /// Ends the cycle (its replies are in, or the time is up): registers, faults, odometry.
    /// Returns the state `[v, omega, x, y, theta]` when both feedbacks arrived, and the bytes to
    /// send now (a clear of an expired drive watchdog).
    pub fn finish(&mut self) -> (Option<[f64; 5]>, Vec<u8>) {
        if !self.expect.is_empty() {
            self.c.timeouts += 1;
            self.expect.clear();
            self.resync = true;
        }
        self.registers();
        let mut state = None;
        if let [Some(r), Some(l)] = self.fb {
            self.check_frozen([r, l]);
            self.odo.update([r.0, l.0], [r.1, l.1]);
            self.c.states += 1;
            state = Some(self.odo.state);
        }
        (state, std::mem::take(&mut self.out))
    }

    fn latch(&mut self, code: u64, why: String) {
        if self.fault.is_none() {
            self.fault = Some((code, why));
            self.c.faults += 1;
            self.c.fault_code = code;
        }
    }

    /// An axis error other than the watchdog's, read twice in a row, latches a fault; an expired
    /// watchdog is cleared (`sc`) and the axes re-armed next cycle.
    fn registers(&mut self) {
        let mut expired = false;
        for (i, (err, state)) in self.regs.into_iter().enumerate() {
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
                self.armed = false;
            }
        }
        if expired && self.fault.is_none() {
            self.line(codec::CLEAR_ERRORS);
            self.c.drive_watchdog_recoveries += 1;
            self.armed = false;
        }
    }

    fn check_frozen(&mut self, fb: [(f64, f64); 2]) {
        for i in 0..2 {
            let pushing = self.armed
                && self
                    .commanded
                    .is_some_and(|u| u[i].abs() > FROZEN_TORQUE_NM);
            let n = match self.last_pos[i] {
                Some((p, n)) if p == fb[i].0 && pushing => n + 1,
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
}
