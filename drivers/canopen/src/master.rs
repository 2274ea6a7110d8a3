//! The CANopen master of the arm's drives: per axis, brings the node up (reset communication,
//! wait for its boot-up, configure by SDO: heartbeat time, the profile's PDO mapping, cyclic
//! synchronous torque mode, read back the mode and the rated torque; NMT start), walks the
//! CiA 402 state machine to Operation enabled, then every cycle sends RPDO1 (controlword,
//! target torque) and one SYNC and reads TPDO1-2 (statusword, position, velocity). Each step
//! has a timeout; the heartbeat consumer catches a dead drive. Sans-IO like the drive:
//! [`Master::step`] takes received frames and returns frames to send.

use std::collections::VecDeque;
use std::time::Duration;

use thiserror::Error;

use crate::bus::{Bus, BusError};
use crate::cia402::{self, Command, State};
use crate::frame::{Frame, NodeId, cob};
use crate::nmt::{self, HeartbeatMonitor, Liveness, NmtCommand, NmtState};
use crate::pdo::{self, Pdo};
use crate::sdo::{AbortCode, Done, Request, SdoClient, SdoError, Value};

/// What the master needs to know about one axis.
#[derive(Debug, Clone)]
pub struct AxisSetup {
    /// The drive's node id.
    pub node: NodeId,
    /// Encoder increments per motor radian.
    pub counts_per_rad: f64,
    /// Torque limit, N m (commands are clamped to it and to the rated torque's i16 range).
    pub torque_limit: f64,
    /// Map the link acceleration 0x2100 into TPDO2 (the flexible arm's drives).
    pub link_acceleration: bool,
}

/// Timeouts of the bring-up and of the running bus.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Heartbeat producer time written to the drive (0x1017).
    pub heartbeat: Duration,
    /// Heartbeat consumer time: a node silent this long is lost.
    pub heartbeat_timeout: Duration,
    /// Each SDO response.
    pub sdo_timeout: Duration,
    /// The boot-up message after reset communication.
    pub boot_timeout: Duration,
    /// Each CiA 402 state change while enabling, and the first TPDO after NMT start.
    pub state_timeout: Duration,
    /// Fault resets tried while enabling before giving up.
    pub max_fault_resets: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            heartbeat: Duration::from_millis(20),
            heartbeat_timeout: Duration::from_millis(100),
            sdo_timeout: Duration::from_millis(50),
            boot_timeout: Duration::from_millis(500),
            state_timeout: Duration::from_millis(200),
            max_fault_resets: 1,
        }
    }
}

/// Why an axis stopped being usable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MasterError {
    /// No boot-up message after reset communication.
    #[error(
        "node {node}: expected a boot-up message within {timeout:?} of reset communication, found none"
    )]
    NoBootUp { node: u8, timeout: Duration },
    /// An SDO transfer failed (abort, timeout, malformed response).
    #[error("node {node}: configuration failed: {error}")]
    Sdo { node: u8, error: SdoError },
    /// The drive does not run the mode the master asked for.
    #[error("node {node}: expected modes of operation display 0x6061 = {expected}, found {found}")]
    Mode { node: u8, expected: i8, found: i8 },
    /// Rated torque 0x6076 read as zero.
    #[error("node {node}: expected a non-zero motor rated torque 0x6076, found 0")]
    RatedTorque { node: u8 },
    /// No state change within the timeout while enabling.
    #[error(
        "node {node}: expected to leave {state} within {timeout:?} towards OPERATION ENABLED, found it still there"
    )]
    Stuck {
        node: u8,
        state: &'static str,
        timeout: Duration,
    },
    /// The drive faulted again after the allowed fault resets.
    #[error(
        "node {node}: expected OPERATION ENABLED after {resets} fault reset(s), found FAULT (error code {code:#06x})"
    )]
    Fault { node: u8, resets: u32, code: u16 },
    /// The heartbeat stopped.
    #[error("node {node}: expected a heartbeat every {timeout:?}, found none for {silent:?}")]
    HeartbeatLost {
        node: u8,
        timeout: Duration,
        silent: Duration,
    },
    /// A statusword with no CiA 402 state, or a PDO that does not fit its mapping.
    #[error("node {node}: {what}")]
    BadFrame { node: u8, what: String },
}

/// Where an axis is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Reset communication sent; waiting for the boot-up.
    Booting,
    /// SDO configuration in progress.
    Configuring,
    /// NMT start sent; waiting for the first TPDO.
    Starting,
    /// Walking the state machine.
    Enabling,
    /// Operation enabled: torque is streamed.
    Running,
    /// The drive left Operation enabled while running (fault, quick stop); torque is zero
    /// until [`Master::recover`].
    Dropped(State),
    /// Unusable.
    Failed(MasterError),
}

/// The newest feedback of an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// CiA 402 state from the statusword.
    pub state: Option<State>,
    /// The raw statusword.
    pub statusword: u16,
    /// Motor angle, rad.
    pub position: f64,
    /// Motor velocity, rad/s.
    pub velocity: f64,
    /// Link acceleration, rad/s² (0 unless mapped).
    pub link_acceleration: f64,
    /// When TPDO1 last arrived.
    pub at: Duration,
}

struct Axis {
    setup: AxisSetup,
    timing: Timing,
    phase: Phase,
    since: Duration,
    sdo: SdoClient,
    script: VecDeque<Request>,
    heartbeat: HeartbeatMonitor,
    pdos: [Pdo; 3],
    rated_nm: f64,
    controlword: u16,
    torque_nm: f64,
    feedback: Option<Feedback>,
    state_since: (Option<State>, Duration),
    resets: u32,
    emcy: Option<u16>,
    last_reset: Option<Duration>,
    bad_frames: u64,
    device_name: Option<String>,
}

/// While booting, reset communication is sent again this often.
pub const BOOT_RETRY: Duration = Duration::from_millis(100);

/// The master of a set of axes on one bus.
pub struct Master {
    axes: Vec<Axis>,
    timing: Timing,
}

fn configuration(node: NodeId, timing: &Timing, pdos: &[Pdo; 3]) -> VecDeque<Request> {
    let ms = timing.heartbeat.as_millis().min(u16::MAX as u128) as u16;
    let mut s = VecDeque::new();
    // Which drive this is, for the log (optional in CiA 301; a long name is a segmented upload).
    s.push_back(Request::Upload(pdo::DEVICE_NAME));
    s.push_back(Request::Download(pdo::PRODUCER_HEARTBEAT, Value::u16(ms)));
    for p in pdos {
        s.extend(p.configuration(node));
    }
    s.push_back(Request::Download(
        pdo::MODES_OF_OPERATION,
        Value::u8(pdo::MODE_CST as u8),
    ));
    s.push_back(Request::Upload(pdo::MODES_OF_OPERATION_DISPLAY));
    s.push_back(Request::Upload(pdo::RATED_TORQUE));
    s
}

impl Master {
    /// A master for `axes`; the bring-up starts at the first [`Master::step`].
    pub fn new(axes: Vec<AxisSetup>, timing: Timing, now: Duration) -> Self {
        let axes = axes
            .into_iter()
            .map(|setup| Axis {
                sdo: SdoClient::new(setup.node, timing.sdo_timeout),
                heartbeat: HeartbeatMonitor::new(setup.node, timing.heartbeat_timeout, now),
                script: VecDeque::new(),
                pdos: pdo::drive_profile_with(setup.link_acceleration),
                phase: Phase::Booting,
                since: now,
                rated_nm: 0.0,
                controlword: 0,
                torque_nm: 0.0,
                feedback: None,
                state_since: (None, now),
                resets: 0,
                emcy: None,
                last_reset: None,
                bad_frames: 0,
                device_name: None,
                timing,
                setup,
            })
            .collect();
        let mut m = Self { axes, timing };
        m.restart_all(now);
        m
    }

    fn restart_all(&mut self, now: Duration) {
        for a in &mut self.axes {
            a.phase = Phase::Booting;
            a.since = now;
            a.last_reset = None;
        }
    }

    /// An axis's phase.
    pub fn phase(&self, axis: usize) -> Option<&Phase> {
        self.axes.get(axis).map(|a| &a.phase)
    }

    /// True when every axis is running.
    pub fn all_running(&self) -> bool {
        self.axes.iter().all(|a| a.phase == Phase::Running)
    }

    /// An axis's newest feedback.
    pub fn feedback(&self, axis: usize) -> Option<Feedback> {
        self.axes.get(axis).and_then(|a| a.feedback)
    }

    /// The device name 0x1008 an axis's drive reported at bring-up (`None`: it has none, or
    /// the bring-up has not read it yet).
    pub fn device_name(&self, axis: usize) -> Option<&str> {
        self.axes.get(axis).and_then(|a| a.device_name.as_deref())
    }

    /// Malformed heartbeat frames an axis has seen (ignored).
    pub fn bad_frames(&self, axis: usize) -> u64 {
        self.axes.get(axis).map_or(0, |a| a.bad_frames)
    }

    /// The last EMCY error code an axis sent (0 = error reset).
    pub fn emcy(&self, axis: usize) -> Option<u16> {
        self.axes.get(axis).and_then(|a| a.emcy)
    }

    /// Sets an axis's torque command, N m (clamped to its limit; zero unless running).
    pub fn set_torque(&mut self, axis: usize, torque: f64) {
        if let Some(a) = self.axes.get_mut(axis) {
            let lim = a.setup.torque_limit;
            a.torque_nm = if torque.is_finite() {
                torque.clamp(-lim, lim)
            } else {
                0.0
            };
        }
    }

    /// Sends quick stop to an axis (it leaves Running for `Dropped`).
    pub fn quick_stop(&mut self, axis: usize) {
        if let Some(a) = self.axes.get_mut(axis) {
            a.controlword = Command::QuickStop.controlword();
        }
    }

    /// Starts the enable walk again for an axis that dropped out or failed in running (fault
    /// reset included); a failed bring-up starts over from reset communication.
    pub fn recover(&mut self, axis: usize, now: Duration) {
        if let Some(a) = self.axes.get_mut(axis) {
            a.resets = 0;
            a.last_reset = None;
            a.state_since = (None, now);
            a.phase = match a.phase {
                Phase::Dropped(_) | Phase::Running => Phase::Enabling,
                _ => Phase::Booting,
            };
            a.since = now;
        }
    }

    /// One cycle at `now`: handles received frames, advances each axis, returns the frames to
    /// send (SYNC last, once per cycle when any axis is past NMT start).
    pub fn step(&mut self, now: Duration, inbox: &[Frame]) -> Vec<Frame> {
        let mut out = Vec::new();
        let timing = self.timing;
        for a in &mut self.axes {
            for f in inbox {
                a.receive(f, now);
            }
            a.advance(now, &timing, &mut out);
        }
        if self.axes.iter().any(|a| {
            matches!(
                a.phase,
                Phase::Starting | Phase::Enabling | Phase::Running | Phase::Dropped(_)
            )
        }) {
            out.push(Frame::new(cob::SYNC as u32, &[]).expect("empty SYNC"));
        }
        out
    }

    /// One cycle over a bus.
    pub fn step_on(&mut self, bus: &mut dyn Bus, now: Duration) -> Result<(), BusError> {
        let mut inbox = Vec::new();
        while let Some(f) = bus.recv(Duration::ZERO)? {
            inbox.push(f);
        }
        for f in self.step(now, &inbox) {
            bus.send(&f)?;
        }
        Ok(())
    }
}

impl Axis {
    fn node(&self) -> u8 {
        self.setup.node.get()
    }

    fn fail(&mut self, e: MasterError) {
        self.phase = Phase::Failed(e);
    }

    fn receive(&mut self, f: &Frame, now: Duration) {
        let node = self.node();
        if let Phase::Failed(_) = self.phase {
            return;
        }
        match self.heartbeat.observe(f, now) {
            Ok(true) => {
                if self.phase == Phase::Booting
                    && nmt::decode_heartbeat(f) == Ok(Some((self.setup.node, NmtState::BootUp)))
                {
                    self.phase = Phase::Configuring;
                    self.last_reset = None;
                    self.script = configuration(self.setup.node, &self.timing, &self.pdos);
                    self.since = now;
                }
                return;
            }
            Ok(false) => {}
            // A malformed heartbeat is counted, not fatal (another node's is none of this
            // axis's business; this node's own silence is caught by the consumer time).
            Err(_) => {
                self.bad_frames += 1;
                return;
            }
        }
        if f.id() == cob::EMCY + node as u16 && f.data().len() >= 2 {
            self.emcy = Some(u16::from_le_bytes([f.data()[0], f.data()[1]]));
            return;
        }
        if let Some(result) = self.sdo.on_frame(f, now) {
            return self.on_sdo(result, now);
        }
        let cpr = self.setup.counts_per_rad;
        let id = self.setup.node;
        let Some(p) = self.pdos[1..].iter().find(|p| p.cob_id(id) == f.id()) else {
            return;
        };
        {
            let values = match p.mapping.unpack(f) {
                Ok(v) => v,
                Err(e) => {
                    // Before configuration the drive's own mapping is on the bus: ignore.
                    if matches!(self.phase, Phase::Running | Phase::Enabling) {
                        self.fail(MasterError::BadFrame {
                            node,
                            what: e.to_string(),
                        });
                    }
                    return;
                }
            };
            let fb = self.feedback.get_or_insert(Feedback {
                state: None,
                statusword: 0,
                position: 0.0,
                velocity: 0.0,
                link_acceleration: 0.0,
                at: now,
            });
            for (a, v) in values {
                match a {
                    pdo::STATUSWORD => {
                        fb.statusword = v.as_u32() as u16;
                        fb.state = State::from_statusword(fb.statusword);
                        fb.at = now;
                    }
                    pdo::POSITION_ACTUAL => fb.position = v.as_u32() as i32 as f64 / cpr,
                    pdo::VELOCITY_ACTUAL => fb.velocity = v.as_u32() as i32 as f64 / cpr,
                    pdo::LINK_ACCELERATION => {
                        fb.link_acceleration = v.as_u32() as i32 as f64 * 1e-6
                    }
                    _ => {}
                }
            }
        }
    }

    fn on_sdo(&mut self, result: Result<Done, SdoError>, now: Duration) {
        let node = self.node();
        match result {
            // 0x1008 is optional: a drive without it answers with an abort.
            Err(SdoError::Aborted {
                address: pdo::DEVICE_NAME,
                code: AbortCode::NO_OBJECT | AbortCode::NO_SUBINDEX,
                ..
            }) => self.device_name = None,
            Err(error) => self.fail(MasterError::Sdo { node, error }),
            Ok(Done::Uploaded(pdo::DEVICE_NAME, v)) => {
                self.device_name = Some(printable(v.bytes()));
            }
            Ok(Done::UploadedBytes(pdo::DEVICE_NAME, b)) => {
                self.device_name = Some(printable(&b));
            }
            Ok(Done::Uploaded(pdo::MODES_OF_OPERATION_DISPLAY, v)) => {
                let found = v.as_u32() as u8 as i8;
                if found != pdo::MODE_CST {
                    self.fail(MasterError::Mode {
                        node,
                        expected: pdo::MODE_CST,
                        found,
                    });
                }
            }
            Ok(Done::Uploaded(pdo::RATED_TORQUE, v)) => {
                if v.as_u32() == 0 {
                    self.fail(MasterError::RatedTorque { node });
                } else {
                    self.rated_nm = v.as_u32() as f64 / 1000.0;
                }
            }
            Ok(_) => {}
        }
        let _ = now;
    }

    fn advance(&mut self, now: Duration, t: &Timing, out: &mut Vec<Frame>) {
        let node = self.node();
        if let Some(f) = self.sdo.take_outgoing() {
            out.push(f);
        }
        if let Phase::Failed(_) = self.phase {
            return;
        }
        if let Liveness::Lost { silent_for } = self.heartbeat.liveness(now)
            && !matches!(self.phase, Phase::Booting)
        {
            return self.fail(MasterError::HeartbeatLost {
                node,
                timeout: t.heartbeat_timeout,
                silent: silent_for,
            });
        }
        if let Some((error, abort)) = self.sdo.poll(now) {
            out.push(abort);
            return self.fail(MasterError::Sdo { node, error });
        }
        match self.phase.clone() {
            Phase::Booting => {
                // Reset communication, again every BOOT_RETRY (a drive that powers up later
                // than the master, or a boot-up lost on the way) until the boot-up arrives.
                let resend = self
                    .last_reset
                    .is_none_or(|at| now.saturating_sub(at) >= BOOT_RETRY);
                if now.saturating_sub(self.since) > t.boot_timeout {
                    self.last_reset = None;
                    self.fail(MasterError::NoBootUp {
                        node,
                        timeout: t.boot_timeout,
                    });
                } else if resend {
                    self.last_reset = Some(now);
                    out.push(NmtCommand::ResetCommunication.frame(Some(self.setup.node)));
                }
            }
            Phase::Configuring => {
                if self.sdo.busy() {
                    return;
                }
                if let Some(r) = self.script.front().copied() {
                    match self.sdo.start(r, now) {
                        Ok(f) => {
                            self.script.pop_front();
                            out.push(f);
                        }
                        Err(error) => self.fail(MasterError::Sdo { node, error }),
                    }
                } else {
                    out.push(NmtCommand::Start.frame(Some(self.setup.node)));
                    self.phase = Phase::Starting;
                    self.since = now;
                    self.feedback = None;
                }
            }
            Phase::Starting => {
                if self.feedback.is_some() {
                    self.phase = Phase::Enabling;
                    self.state_since = (None, now);
                    self.resets = 0;
                } else if now.saturating_sub(self.since) > t.state_timeout {
                    self.fail(MasterError::Stuck {
                        node,
                        state: "NMT start (no TPDO1)",
                        timeout: t.state_timeout,
                    });
                }
                self.controlword = Command::DisableVoltage.controlword();
                self.send_rpdo(0.0, out);
            }
            Phase::Enabling => self.enable(now, t, out),
            Phase::Running => {
                let state = self.feedback.and_then(|f| f.state);
                if state != Some(State::OperationEnabled)
                    || self.controlword != Command::EnableOperation.controlword()
                {
                    self.phase = Phase::Dropped(state.unwrap_or(State::NotReadyToSwitchOn));
                    self.send_rpdo(0.0, out);
                } else {
                    let torque = self.torque_nm;
                    self.send_rpdo(torque, out);
                }
            }
            Phase::Dropped(_) => {
                if let Some(s) = self.feedback.and_then(|f| f.state) {
                    self.phase = Phase::Dropped(s);
                }
                self.send_rpdo(0.0, out);
            }
            Phase::Failed(_) => {}
        }
    }

    fn enable(&mut self, now: Duration, t: &Timing, out: &mut Vec<Frame>) {
        let node = self.node();
        let Some(fb) = self.feedback else { return };
        let Some(state) = fb.state else {
            return self.fail(MasterError::BadFrame {
                node,
                what: format!(
                    "expected a statusword of a CiA 402 state, found {:#06x}",
                    fb.statusword
                ),
            });
        };
        if self.state_since.0 != Some(state) {
            self.state_since = (Some(state), now);
        } else if now.saturating_sub(self.state_since.1) > t.state_timeout {
            return self.fail(MasterError::Stuck {
                node,
                state: state.name(),
                timeout: t.state_timeout,
            });
        }
        if state == State::OperationEnabled {
            self.phase = Phase::Running;
            self.controlword = Command::EnableOperation.controlword();
            self.send_rpdo(0.0, out);
            return;
        }
        if state == State::Fault && self.controlword & 0x80 == 0 {
            if self.resets >= t.max_fault_resets {
                return self.fail(MasterError::Fault {
                    node,
                    resets: self.resets,
                    code: self.emcy.unwrap_or(0),
                });
            }
            self.resets += 1;
        }
        if let Some(cw) = cia402::towards_operation_enabled(state, self.controlword) {
            self.controlword = cw;
        }
        self.send_rpdo(0.0, out);
    }

    fn send_rpdo(&mut self, torque_nm: f64, out: &mut Vec<Frame>) {
        let permille = if self.rated_nm > 0.0 {
            (torque_nm / self.rated_nm * 1000.0)
                .round()
                .clamp(i16::MIN as f64, i16::MAX as f64) as i16
        } else {
            0
        };
        let rpdo = &self.pdos[0];
        out.push(rpdo.mapping.pack(
            rpdo.cob_id(self.setup.node),
            &[self.controlword as u32, permille as u16 as u32],
        ));
    }
}

/// A drive's string as one printable line: UTF-8 (lossy), without trailing NULs, control
/// characters replaced, at most 64 characters.
fn printable(b: &[u8]) -> String {
    String::from_utf8_lossy(b)
        .trim_end_matches('\0')
        .chars()
        .map(|c| if c.is_control() { '?' } else { c })
        .take(64)
        .collect()
}
