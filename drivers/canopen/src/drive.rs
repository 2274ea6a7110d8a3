//! A simulated CiA 402 servo drive with one CANopen node per axis: the NMT slave (boot-up,
//! pre-operational, operational, stopped, resets), the heartbeat producer (0x1017), an SDO
//! server over a small object dictionary, RPDO1 / TPDO1-2 with mapping written by SDO
//! (CiA 301 §7.5.2.35-36), SYNC-driven TPDOs, the CiA 402 state machine of [`crate::cia402`]
//! in cyclic synchronous torque mode (0x6060 = 10), and its faults: overspeed, RPDO timeout
//! (the master stopped commanding), and injected ones; a fault sends an EMCY frame.
//!
//! The drive is sans-IO: [`SimDrive::step`] takes the frames received in a tick and returns
//! the frames to send; [`SimDrive::step_on`] does that over a [`Bus`].

use std::time::Duration;

use crate::bus::{Bus, BusError};
use crate::cia402::{Machine, QuickStopOption, State};
use crate::frame::{Frame, NodeId, cob};
use crate::nmt::{self, NmtCommand, NmtState};
use crate::pdo::{self, Entry};
use crate::plant::Plant;
use crate::sdo::{AbortCode, Address, Request, Response, Segment, Value};

/// EMCY / 0x603F error code: velocity too high (CiA 402 0x8400, velocity speed controller).
pub const ERROR_OVERSPEED: u16 = 0x8400;
/// EMCY error code: RPDO timeout (CiA 301 0x8250).
pub const ERROR_RPDO_TIMEOUT: u16 = 0x8250;
/// EMCY error code of an injected fault: generic error (0x1000).
pub const ERROR_INJECTED: u16 = 0x1000;

/// Position, velocity and link acceleration of an axis.
type Kinematics = (f64, f64, f64);

/// One axis's drive parameters.
#[derive(Debug, Clone)]
pub struct AxisConfig {
    /// The axis's node id.
    pub node: NodeId,
    /// Encoder increments per motor radian (0x6064, 0x606C units).
    pub counts_per_rad: f64,
    /// Motor rated torque 0x6076, mN m (the unit of 0x6071 is per mille of it).
    pub rated_torque_mnm: u32,
    /// Overspeed fault threshold, rad/s.
    pub max_velocity: f64,
    /// Fault when Operation enabled and no RPDO for this long (`None`: never).
    pub rpdo_timeout: Option<Duration>,
    /// Quick stop option code 0x605A.
    pub quick_stop: QuickStopOption,
    /// Braking gain of the quick stop and fault reactions, N m s/rad (clamped to rated).
    pub brake_gain: f64,
    /// Below this speed, rad/s, the motor counts as stopped.
    pub stopped_below: f64,
    /// A holding brake that holds the motor wherever the drive gives no torque: outside
    /// Operation enabled, the quick stop ramp and the fault reaction.
    pub holding_brake: bool,
    /// Manufacturer device name 0x1008 (VISIBLE_STRING, read by segmented upload when longer
    /// than 4 bytes); empty: the drive has no 0x1008 (it is optional in CiA 301).
    pub device_name: String,
}

impl AxisConfig {
    /// Defaults for node `node`: 2^20 counts per revolution, 10 N m rated, 50 rad/s overspeed,
    /// 100 ms RPDO timeout, quick stop to Switch on disabled, braking 2 N m s/rad (stable for
    /// motor inertias above 0.001 kg m² at 1 ms ticks).
    pub fn new(node: NodeId) -> Self {
        Self {
            node,
            counts_per_rad: (1u32 << 20) as f64 / std::f64::consts::TAU,
            rated_torque_mnm: 10_000,
            max_velocity: 50.0,
            rpdo_timeout: Some(Duration::from_millis(100)),
            quick_stop: QuickStopOption::ToSwitchOnDisabled,
            brake_gain: 2.0,
            stopped_below: 0.05,
            holding_brake: false,
            device_name: DEVICE_NAME.to_string(),
        }
    }
}

/// Faults the test or the simulator process injects into one axis.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injection {
    /// Raise a fault now (generic error 0x1000); cleared when the fault is raised.
    pub fault: bool,
    /// Stop producing heartbeats (a dead node's heartbeat).
    pub silent_heartbeat: bool,
    /// Do not answer SDO requests.
    pub silent_sdo: bool,
}

#[derive(Debug, Clone)]
struct PdoSlot {
    cob: u32,
    transmission: u8,
    count: u8,
    entries: [u32; 8],
    direction: pdo::Direction,
}

impl PdoSlot {
    fn valid(&self) -> bool {
        self.cob & 0x8000_0000 == 0
    }
    fn mapping(&self) -> Vec<Entry> {
        self.entries[..self.count as usize]
            .iter()
            .filter_map(|&e| Entry::decode(e).ok())
            .collect()
    }
}

/// One axis's node.
#[derive(Debug, Clone)]
struct Node {
    cfg: AxisConfig,
    nmt: Option<NmtState>,
    machine: Machine,
    controlword: u16,
    target_torque: i16,
    pending_rpdo: Option<Frame>,
    mode: i8,
    heartbeat_ms: u16,
    rated_torque: u32,
    error_code: u16,
    rpdo: PdoSlot,
    tpdo: [PdoSlot; 2],
    last_heartbeat: Duration,
    last_rpdo: Option<Duration>,
    syncs: u32,
    sync_seen: bool,
    inject: Injection,
    /// The axis label 0x2001 (VISIBLE_STRING, read-write).
    label: Vec<u8>,
    /// The segmented SDO transfer in progress, if any.
    server: Option<ServerTransfer>,
}

/// A segmented SDO transfer the drive serves (CiA 301 §7.2.4.3.4-7).
#[derive(Debug, Clone)]
enum ServerTransfer {
    /// An upload of `data`, `sent` bytes so far; the next request must carry `toggle`.
    Up {
        address: Address,
        data: Vec<u8>,
        sent: usize,
        toggle: bool,
    },
    /// A download of `size` bytes, `data` so far; the next segment must carry `toggle`.
    Down {
        address: Address,
        size: usize,
        data: Vec<u8>,
        toggle: bool,
    },
}

/// The simulated drive's device name 0x1008.
pub const DEVICE_NAME: &str = "stack-sim-cia402 torque drive";
/// Its manufacturer software version 0x100A.
pub const SOFTWARE_VERSION: &str = concat!("stack-canopen ", env!("CARGO_PKG_VERSION"));
/// The axis label 0x2001, manufacturer-specific: a VISIBLE_STRING of up to this many bytes.
pub const LABEL_MAX: usize = 64;
/// SDO abort code: toggle bit not alternated.
const TOGGLE_ERROR: AbortCode = AbortCode(0x0503_0000);

fn slot(cob: u32, direction: pdo::Direction, transmission: u8, entries: &[u32]) -> PdoSlot {
    let mut e = [0u32; 8];
    e[..entries.len()].copy_from_slice(entries);
    PdoSlot {
        cob,
        transmission,
        count: entries.len() as u8,
        entries: e,
        direction,
    }
}

impl Node {
    fn new(cfg: AxisConfig) -> Self {
        let id = cfg.node.get() as u32;
        let rated = cfg.rated_torque_mnm;
        let option = cfg.quick_stop;
        let mut n = Self {
            cfg,
            nmt: None,
            machine: Machine::new(option),
            controlword: 0,
            target_torque: 0,
            pending_rpdo: None,
            mode: 0,
            heartbeat_ms: 0,
            rated_torque: rated,
            error_code: 0,
            rpdo: slot(0, pdo::Direction::Receive, 0xFF, &[]),
            tpdo: [
                slot(0, pdo::Direction::Transmit, 1, &[]),
                slot(0, pdo::Direction::Transmit, 1, &[]),
            ],
            last_heartbeat: Duration::ZERO,
            last_rpdo: None,
            syncs: 0,
            sync_seen: false,
            inject: Injection::default(),
            label: format!("axis {id}").into_bytes(),
            server: None,
        };
        n.reset_communication(id);
        n
    }

    /// Power-on communication objects: the drive's own default mapping (statusword only in
    /// TPDO1, controlword only in RPDO1), so a master must write the profile's mapping.
    fn reset_communication(&mut self, id: u32) {
        self.rpdo = slot(0x200 + id, pdo::Direction::Receive, 0xFF, &[0x6040_0010]);
        self.tpdo = [
            slot(0x180 + id, pdo::Direction::Transmit, 1, &[0x6041_0010]),
            slot(0x8000_0280 + id, pdo::Direction::Transmit, 1, &[]),
        ];
        self.heartbeat_ms = 0;
        self.nmt = None;
        self.last_rpdo = None;
        self.pending_rpdo = None;
    }

    fn statusword(&self) -> u16 {
        // Bit 9 remote (the controlword is obeyed), bit 7 warning unused.
        self.machine.statusword_bits() | 0x0200
    }

    fn torque_nm(&self, velocity: f64) -> f64 {
        let rated = self.rated_torque as f64 / 1000.0;
        match self.machine.state() {
            State::OperationEnabled if self.mode == pdo::MODE_CST => {
                self.target_torque as f64 / 1000.0 * rated
            }
            State::QuickStopActive | State::FaultReactionActive => {
                (-self.cfg.brake_gain * velocity).clamp(-rated, rated)
            }
            _ => 0.0,
        }
    }

    fn read(&self, a: Address, (pos, vel, acc): Kinematics) -> Result<Value, AbortCode> {
        let counts = |x: f64| (x * self.cfg.counts_per_rad).round() as i64 as i32 as u32;
        let comm = |s: &PdoSlot, sub: u8| match sub {
            0 => Ok(Value::u8(2)),
            1 => Ok(Value::u32(s.cob)),
            2 => Ok(Value::u8(s.transmission)),
            _ => Err(AbortCode::NO_SUBINDEX),
        };
        let map = |s: &PdoSlot, sub: u8| match sub {
            0 => Ok(Value::u8(s.count)),
            1..=8 => Ok(Value::u32(s.entries[sub as usize - 1])),
            _ => Err(AbortCode::NO_SUBINDEX),
        };
        let sub0 = |v: Value| {
            if a.sub == 0 {
                Ok(v)
            } else {
                Err(AbortCode::NO_SUBINDEX)
            }
        };
        match a.index {
            0x1000 => sub0(Value::u32(0x0002_0192)),
            0x1017 => sub0(Value::u16(self.heartbeat_ms)),
            0x1400 => comm(&self.rpdo, a.sub),
            0x1600 => map(&self.rpdo, a.sub),
            0x1800 | 0x1801 => comm(&self.tpdo[(a.index - 0x1800) as usize], a.sub),
            0x1A00 | 0x1A01 => map(&self.tpdo[(a.index - 0x1A00) as usize], a.sub),
            0x603F => sub0(Value::u16(self.error_code)),
            0x6040 => sub0(Value::u16(self.controlword)),
            0x6041 => sub0(Value::u16(self.statusword())),
            0x605A => sub0(Value::u16(match self.cfg.quick_stop {
                QuickStopOption::ToSwitchOnDisabled => 2,
                QuickStopOption::Stay => 6,
            })),
            0x6060 | 0x6061 => sub0(Value::u8(self.mode as u8)),
            0x6064 => sub0(Value::u32(counts(pos))),
            0x606C => sub0(Value::u32(counts(vel))),
            0x6071 => sub0(Value::u16(self.target_torque as u16)),
            0x6076 => sub0(Value::u32(self.rated_torque)),
            0x2100 => sub0(Value::u32(
                (acc * 1e6).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32 as u32,
            )),
            _ => Err(AbortCode::NO_OBJECT),
        }
    }

    /// Writes an object: it must exist (`read`), have the value's length and be writable.
    fn write(&mut self, a: Address, v: Value, k: Kinematics) -> Result<(), AbortCode> {
        let current = self.read(a, k)?;
        if current.bytes().len() != v.bytes().len() {
            return Err(AbortCode::LENGTH_MISMATCH);
        }
        let x = v.as_u32();
        match (a.index, a.sub) {
            (0x1017, 0) => self.heartbeat_ms = x as u16,
            (0x1400 | 0x1800 | 0x1801, 0) => return Err(AbortCode::READ_ONLY),
            (0x1600 | 0x1A00 | 0x1A01, 0..=8) => {
                let s = match a.index {
                    0x1600 => &mut self.rpdo,
                    0x1A00 => &mut self.tpdo[0],
                    _ => &mut self.tpdo[1],
                };
                write_mapping(s, a.sub, x)?;
            }
            (0x1400 | 0x1800 | 0x1801, 1..=2) => {
                let s = match a.index {
                    0x1400 => &mut self.rpdo,
                    0x1800 => &mut self.tpdo[0],
                    _ => &mut self.tpdo[1],
                };
                if a.sub == 1 {
                    s.cob = x;
                } else {
                    let tx = x as u8;
                    let ok = match s.direction {
                        pdo::Direction::Receive => tx <= 240 || tx >= 0xFE,
                        pdo::Direction::Transmit => (1..=240).contains(&tx),
                    };
                    if !ok {
                        return Err(AbortCode::INVALID_VALUE);
                    }
                    s.transmission = tx;
                }
            }
            (0x6040, 0) => self.apply_controlword(x as u16),
            (0x6060, 0) => {
                if x as u8 as i8 != pdo::MODE_CST {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.mode = x as u8 as i8;
            }
            (0x6071, 0) => self.target_torque = x as u16 as i16,
            (0x6076, 0) => {
                if x == 0 {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.rated_torque = x;
            }
            _ => return Err(AbortCode::READ_ONLY),
        }
        Ok(())
    }

    /// A string object (0x1008 device name, 0x100A software version, 0x2001 axis label):
    /// `None` for another object.
    fn string_object(&self, a: Address) -> Option<Result<Vec<u8>, AbortCode>> {
        let bytes = match a.index {
            0x1008 if self.cfg.device_name.is_empty() => return None,
            0x1008 => self.cfg.device_name.as_bytes().to_vec(),
            0x100A => SOFTWARE_VERSION.as_bytes().to_vec(),
            0x2001 => self.label.clone(),
            _ => return None,
        };
        Some(if a.sub == 0 {
            Ok(bytes)
        } else {
            Err(AbortCode::NO_SUBINDEX)
        })
    }

    /// Writes a string object (only the label is writable).
    fn write_string(&mut self, a: Address, data: &[u8]) -> Result<(), AbortCode> {
        self.string_object(a).unwrap_or(Err(AbortCode::NO_OBJECT))?;
        if a.index != 0x2001 {
            return Err(AbortCode::READ_ONLY);
        }
        if data.len() > LABEL_MAX {
            return Err(AbortCode(0x0607_0012));
        }
        self.label = data.to_vec();
        Ok(())
    }

    /// Answers one SDO request (`None`: no answer, for an abort), expedited or segmented. A
    /// request other than the next segment ends the segmented transfer in progress.
    fn serve(&mut self, r: Request, k: Kinematics) -> Option<Response> {
        Some(match (r, self.server.take()) {
            (Request::Abort(..), _) => return None,
            (Request::Upload(a), _) => self.serve_upload(a, k),
            (Request::Download(a, v), _) => {
                let written = if self.string_object(a).is_some() {
                    self.write_string(a, v.bytes())
                } else {
                    self.write(a, v, k)
                };
                match written {
                    Ok(()) => Response::Downloaded(a),
                    Err(code) => Response::Abort(a, code),
                }
            }
            (Request::DownloadInitiate(a, size), _) => self.serve_download_initiate(a, size, k),
            (
                Request::UploadSegment(t),
                Some(ServerTransfer::Up {
                    address,
                    data,
                    sent,
                    toggle,
                }),
            ) => self.serve_upload_segment(t, address, data, sent, toggle),
            (
                Request::DownloadSegment(g),
                Some(ServerTransfer::Down {
                    address,
                    size,
                    data,
                    toggle,
                }),
            ) => self.serve_download_segment(g, address, size, data, toggle),
            // A segment outside its transfer.
            (Request::UploadSegment(_) | Request::DownloadSegment(_), other) => {
                let a = match other {
                    Some(
                        ServerTransfer::Up { address, .. } | ServerTransfer::Down { address, .. },
                    ) => address,
                    None => crate::sdo::addr(0, 0),
                };
                Response::Abort(a, AbortCode::INVALID_COMMAND)
            }
        })
    }

    /// An upload of `a`: expedited for up to 4 bytes, else the initiate of a segmented upload.
    fn serve_upload(&mut self, a: Address, k: Kinematics) -> Response {
        match self.string_object(a) {
            Some(Ok(bytes)) => match Value::new(&bytes) {
                Some(v) => Response::Uploaded(a, v),
                None => {
                    let size = bytes.len() as u32;
                    self.server = Some(ServerTransfer::Up {
                        address: a,
                        data: bytes,
                        sent: 0,
                        toggle: false,
                    });
                    Response::UploadInitiated(a, Some(size))
                }
            },
            Some(Err(code)) => Response::Abort(a, code),
            None => match self.read(a, k) {
                Ok(v) => Response::Uploaded(a, v),
                Err(code) => Response::Abort(a, code),
            },
        }
    }

    /// The initiate of a segmented download of `size` bytes to `a`: accepted for the label.
    fn serve_download_initiate(&mut self, a: Address, size: u32, k: Kinematics) -> Response {
        let check = match self.string_object(a) {
            Some(Err(code)) => Err(code),
            Some(Ok(_)) if a.index != 0x2001 => Err(AbortCode::READ_ONLY),
            Some(Ok(_)) if size as usize > LABEL_MAX => Err(AbortCode(0x0607_0012)),
            Some(Ok(_)) => Ok(()),
            // Every other object is at most 4 bytes: a segmented download to it has
            // the wrong length.
            None => self.read(a, k).and(Err(AbortCode::LENGTH_MISMATCH)),
        };
        match check {
            Ok(()) => {
                self.server = Some(ServerTransfer::Down {
                    address: a,
                    size: size as usize,
                    data: Vec::new(),
                    toggle: false,
                });
                Response::Downloaded(a)
            }
            Err(code) => Response::Abort(a, code),
        }
    }

    /// The request with toggle `t` of the next segment of the upload of `data` from
    /// `address`, `sent` bytes so far, that awaits `toggle`.
    fn serve_upload_segment(
        &mut self,
        t: bool,
        address: Address,
        data: Vec<u8>,
        sent: usize,
        toggle: bool,
    ) -> Response {
        if t != toggle {
            return Response::Abort(address, TOGGLE_ERROR);
        }
        let n = (data.len() - sent).min(7);
        let last = sent + n == data.len();
        let g = Segment::new(t, last, &data[sent..sent + n]).expect("<= 7 bytes");
        if !last {
            self.server = Some(ServerTransfer::Up {
                address,
                data,
                sent: sent + n,
                toggle: !t,
            });
        }
        Response::UploadSegment(g)
    }

    /// Segment `g` of the download of `size` bytes to `address`, `data` so far, that awaits
    /// `toggle`: the last one writes the object.
    fn serve_download_segment(
        &mut self,
        g: Segment,
        address: Address,
        size: usize,
        mut data: Vec<u8>,
        toggle: bool,
    ) -> Response {
        if g.toggle != toggle {
            return Response::Abort(address, TOGGLE_ERROR);
        }
        data.extend_from_slice(g.data());
        if data.len() > size || (g.last && data.len() != size) {
            return Response::Abort(address, AbortCode::LENGTH_MISMATCH);
        }
        if g.last {
            if let Err(code) = self.write_string(address, &data) {
                return Response::Abort(address, code);
            }
        } else {
            self.server = Some(ServerTransfer::Down {
                address,
                size,
                data,
                toggle: !toggle,
            });
        }
        Response::DownloadSegmentAck(g.toggle)
    }

    fn apply_controlword(&mut self, cw: u16) {
        self.controlword = cw;
        let t = self.machine.on_controlword(cw);
        if t.contains(&15) {
            self.error_code = 0;
        }
    }

    fn apply_rpdo(&mut self, f: &Frame, now: Duration) {
        let Ok(mapping) = pdo::Mapping::new(self.rpdo.mapping()) else {
            return;
        };
        // A frame of the wrong length is dropped (CiA 301 would raise EMCY 0x8210).
        let Ok(values) = mapping.unpack(f) else {
            return;
        };
        self.last_rpdo = Some(now);
        for (a, v) in values {
            match a {
                pdo::CONTROLWORD => self.apply_controlword(v.as_u32() as u16),
                pdo::TARGET_TORQUE => self.target_torque = v.as_u32() as u16 as i16,
                _ => {}
            }
        }
    }

    fn tpdo_frames(&self, k: Kinematics, out: &mut Vec<Frame>) {
        for s in &self.tpdo {
            if !s.valid()
                || s.count == 0
                || !self.syncs.is_multiple_of(s.transmission.max(1) as u32)
            {
                continue;
            }
            let Ok(mapping) = pdo::Mapping::new(s.mapping()) else {
                continue;
            };
            let values: Vec<u32> = mapping
                .entries()
                .iter()
                .map(|e| self.read(e.object, k).map_or(0, |v| v.as_u32()))
                .collect();
            out.push(mapping.pack((s.cob & 0x7FF) as u16, &values));
        }
    }

    fn raise(&mut self, code: u16, out: &mut Vec<Frame>) {
        if self.machine.on_fault().is_some() {
            self.error_code = code;
            let [lo, hi] = code.to_le_bytes();
            let id = (cob::EMCY + self.cfg.node.get() as u16) as u32;
            if let Ok(f) = Frame::new(id, &[lo, hi, 0x01, 0, 0, 0, 0, 0]) {
                out.push(f);
            }
        }
    }
}

/// The bits an object's mapping entry may name, by direction.
fn mappable(e: Entry, direction: pdo::Direction) -> bool {
    let rx = [(pdo::CONTROLWORD, 16), (pdo::TARGET_TORQUE, 16)];
    let tx = [
        (pdo::STATUSWORD, 16),
        (pdo::POSITION_ACTUAL, 32),
        (pdo::VELOCITY_ACTUAL, 32),
        (pdo::ERROR_CODE, 16),
        (pdo::LINK_ACCELERATION, 32),
    ];
    let list: &[_] = match direction {
        pdo::Direction::Receive => &rx,
        pdo::Direction::Transmit => &tx,
    };
    list.contains(&(e.object, e.bits))
}

/// CiA 301 §7.5.2.36: entries may change only while the PDO is invalid and sub 0 is 0; writing
/// sub 0 = n checks the n entries (mappable: 0x06040041; at most 64 bits: 0x06040042).
fn write_mapping(s: &mut PdoSlot, sub: u8, x: u32) -> Result<(), AbortCode> {
    if s.valid() {
        return Err(AbortCode::DEVICE_STATE);
    }
    if sub == 0 {
        let n = x as u8;
        if n > 8 {
            return Err(AbortCode::PDO_LENGTH);
        }
        let mut bits = 0u32;
        for &raw in &s.entries[..n as usize] {
            let e = Entry::decode(raw).map_err(|_| AbortCode::NOT_MAPPABLE)?;
            if !mappable(e, s.direction) {
                return Err(AbortCode::NOT_MAPPABLE);
            }
            bits += e.bits as u32;
        }
        if bits > 64 {
            return Err(AbortCode::PDO_LENGTH);
        }
        s.count = n;
    } else {
        if s.count != 0 {
            return Err(AbortCode::DEVICE_STATE);
        }
        s.entries[sub as usize - 1] = x;
    }
    Ok(())
}

/// A multi-axis simulated drive over a [`Plant`].
pub struct SimDrive<P: Plant> {
    plant: P,
    nodes: Vec<Node>,
    now: Duration,
}

impl<P: Plant> SimDrive<P> {
    /// One node per axis config (as many as the plant has axes; extra configs are unused).
    pub fn new(plant: P, axes: Vec<AxisConfig>) -> Self {
        let nodes = axes.into_iter().take(plant.axes()).map(Node::new).collect();
        Self {
            plant,
            nodes,
            now: Duration::ZERO,
        }
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The plant, mutable (a simulator sets its scenario time, a test disturbs it).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// The CiA 402 state of an axis.
    pub fn state(&self, axis: usize) -> Option<State> {
        self.nodes.get(axis).map(|n| n.machine.state())
    }

    /// The error code 0x603F of an axis.
    pub fn error_code(&self, axis: usize) -> Option<u16> {
        self.nodes.get(axis).map(|n| n.error_code)
    }

    /// When an axis last received an RPDO (None: never since its last reset).
    pub fn last_rpdo(&self, axis: usize) -> Option<Duration> {
        self.nodes.get(axis).and_then(|n| n.last_rpdo)
    }

    /// The torque an axis applies now, N m.
    pub fn torque(&self, axis: usize) -> f64 {
        self.nodes
            .get(axis)
            .map_or(0.0, |n| n.torque_nm(self.plant.velocity(axis)))
    }

    /// Mutable access to an axis's fault injection.
    pub fn inject(&mut self, axis: usize) -> Option<&mut Injection> {
        self.nodes.get_mut(axis).map(|n| &mut n.inject)
    }

    /// One tick at time `now` of length `dt`: handles the received frames, advances the
    /// plant, runs the drive's own transitions and fault checks, returns the frames to send.
    pub fn step(&mut self, now: Duration, dt: f64, inbox: &[Frame]) -> Vec<Frame> {
        self.now = now;
        let mut out = Vec::new();
        for n in &mut self.nodes {
            if n.nmt.is_none() {
                n.nmt = Some(NmtState::PreOperational);
                n.last_heartbeat = now;
                out.push(nmt::heartbeat(n.cfg.node, NmtState::BootUp));
            }
        }
        for f in inbox {
            self.receive(f, now, &mut out);
        }
        let torques: Vec<f64> = (0..self.nodes.len()).map(|i| self.torque(i)).collect();
        let held: Vec<Option<f64>> = (0..self.nodes.len())
            .map(|i| {
                let n = &self.nodes[i];
                // Released while the drive gives torque; engaged again in a quick stop that
                // keeps its state (option codes 5-8) once the motor stands.
                let stopped = self.plant.velocity(i).abs() < n.cfg.stopped_below;
                let free = match n.machine.state() {
                    State::OperationEnabled | State::FaultReactionActive => true,
                    State::QuickStopActive => !stopped,
                    _ => false,
                };
                (n.cfg.holding_brake && !free).then(|| self.plant.position(i))
            })
            .collect();
        self.plant.step(&torques, dt);
        for (i, h) in held.into_iter().enumerate() {
            if let Some(p) = h {
                self.plant.hold(i, p);
            }
        }
        for (i, n) in self.nodes.iter_mut().enumerate() {
            let vel = self.plant.velocity(i);
            n.machine.on_tick(vel.abs() < n.cfg.stopped_below);
            if std::mem::take(&mut n.inject.fault) {
                n.raise(ERROR_INJECTED, &mut out);
            }
            if vel.abs() > n.cfg.max_velocity {
                n.raise(ERROR_OVERSPEED, &mut out);
            }
            if let (State::OperationEnabled, Some(limit)) = (n.machine.state(), n.cfg.rpdo_timeout)
            {
                let last = n.last_rpdo.unwrap_or(Duration::ZERO);
                if now.saturating_sub(last) > limit {
                    n.raise(ERROR_RPDO_TIMEOUT, &mut out);
                }
            }
            // The TPDOs of a SYNC received in this tick carry the state at its end (the
            // sample the master would otherwise get a tick later).
            if std::mem::take(&mut n.sync_seen) {
                let k = (self.plant.position(i), vel, self.plant.link_acceleration(i));
                n.tpdo_frames(k, &mut out);
            }
            let period = Duration::from_millis(n.heartbeat_ms as u64);
            if n.heartbeat_ms > 0
                && !n.inject.silent_heartbeat
                && now.saturating_sub(n.last_heartbeat) >= period
            {
                n.last_heartbeat = now;
                if let Some(s) = n.nmt {
                    out.push(nmt::heartbeat(n.cfg.node, s));
                }
            }
        }
        out
    }

    fn receive(&mut self, f: &Frame, now: Duration, out: &mut Vec<Frame>) {
        let id = f.id();
        if id == cob::NMT {
            let Ok((cmd, target)) = nmt::decode_command(f) else {
                return;
            };
            for n in &mut self.nodes {
                if target != 0 && target != n.cfg.node.get() {
                    continue;
                }
                match cmd {
                    NmtCommand::Start => n.nmt = Some(NmtState::Operational),
                    NmtCommand::Stop => n.nmt = Some(NmtState::Stopped),
                    NmtCommand::EnterPreOperational => n.nmt = Some(NmtState::PreOperational),
                    NmtCommand::ResetNode => {
                        let (cfg, inject) = (n.cfg.clone(), n.inject);
                        *n = Node::new(cfg);
                        n.inject = inject;
                    }
                    NmtCommand::ResetCommunication => {
                        let raw = n.cfg.node.get() as u32;
                        n.reset_communication(raw);
                    }
                }
            }
            return;
        }
        for (i, n) in self.nodes.iter_mut().enumerate() {
            let k = (
                self.plant.position(i),
                self.plant.velocity(i),
                self.plant.link_acceleration(i),
            );
            let node = n.cfg.node.get() as u16;
            let state = n.nmt;
            if id == cob::SYNC && f.data().len() <= 1 && state == Some(NmtState::Operational) {
                n.syncs = n.syncs.wrapping_add(1);
                if let Some(rp) = n.pending_rpdo.take() {
                    n.apply_rpdo(&rp, now);
                }
                n.sync_seen = true;
            } else if id == cob::SDO_RX + node
                && matches!(
                    state,
                    Some(NmtState::PreOperational | NmtState::Operational)
                )
                && !n.inject.silent_sdo
            {
                let response = match Request::decode(f) {
                    Ok(r) => match n.serve(r, k) {
                        Some(r) => r,
                        None => continue,
                    },
                    Err(_) => {
                        let d = f.data();
                        let a = if d.len() == 8 {
                            crate::sdo::addr(u16::from_le_bytes([d[1], d[2]]), d[3])
                        } else {
                            crate::sdo::addr(0, 0)
                        };
                        n.server = None;
                        Response::Abort(a, AbortCode::INVALID_COMMAND)
                    }
                };
                out.push(response.frame(n.cfg.node));
            } else if n.rpdo.valid()
                && id as u32 == n.rpdo.cob & 0x7FF
                && state == Some(NmtState::Operational)
            {
                if n.rpdo.transmission <= 240 {
                    n.pending_rpdo = Some(*f);
                } else {
                    n.apply_rpdo(f, now);
                }
            }
        }
    }

    /// One tick over a bus: drains what arrived, steps, sends.
    pub fn step_on(&mut self, bus: &mut dyn Bus, now: Duration, dt: f64) -> Result<(), BusError> {
        let mut inbox = Vec::new();
        while let Some(f) = bus.recv(Duration::ZERO)? {
            inbox.push(f);
        }
        for f in self.step(now, dt, &inbox) {
            bus.send(&f)?;
        }
        Ok(())
    }
}
