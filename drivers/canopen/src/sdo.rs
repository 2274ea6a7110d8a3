//! CiA 301 SDO: expedited transfers (§7.2.4.3: initiate download/upload with the data in the
//! initiate frame, at most 4 bytes) and segmented ones (§7.2.4.3.4-7: an initiate with the size,
//! then segments of up to 7 bytes with a toggle bit), with the abort transfer service
//! (§7.2.4.3.17) and its abort codes (Table 22); no block transfer. Every SDO frame has 8 data
//! bytes. An initiate or abort frame has byte 0 the command specifier, bytes 1-2 the index
//! (little endian), byte 3 the sub-index, bytes 4-7 the data, the size or the abort code; a
//! segment frame has byte 0 the command specifier and bytes 1-7 the segment's data.
//!
//! Command specifier byte: bits 7-5 = ccs/scs; for an initiate bits 3-2 = n (bytes not holding
//! data), bit 1 = e (expedited), bit 0 = s (size indicated); for a segment bit 4 = t (toggle),
//! bits 3-1 = n (bytes of the 7 not holding data), bit 0 = c (no more segments).

use std::time::Duration;

use thiserror::Error;

use crate::frame::{Frame, NodeId, cob};

/// An object's address in the object dictionary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Address {
    /// Index (0x1000 communication profile, 0x6000 device profile, ...).
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#06x}:{:02x}", self.index, self.sub)
    }
}

/// Shorthand for an [`Address`].
pub const fn addr(index: u16, sub: u8) -> Address {
    Address { index, sub }
}

/// An SDO abort code (CiA 301 Table 22), a u32 in bytes 4-7 of an abort frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const INVALID_COMMAND: AbortCode = AbortCode(0x0504_0001);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: AbortCode = AbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: AbortCode = AbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_LENGTH: AbortCode = AbortCode(0x0604_0042);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Sub-index does not exist.
    pub const NO_SUBINDEX: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// General error.
    pub const GENERAL: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);

    /// CiA 301 Table 22's text for the code, or `None` for a code the table does not define.
    pub fn describe(self) -> Option<&'static str> {
        Some(match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0504_0002 => "invalid block size",
            0x0504_0003 => "invalid sequence number",
            0x0504_0004 => "CRC error",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write only object",
            0x0601_0002 => "attempt to write a read only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => {
                "the number and length of the objects to be mapped would exceed PDO length"
            }
            0x0604_0043 => "general parameter incompatibility reason",
            0x0604_0047 => "general internal incompatibility in the device",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0607_0012 => "data type does not match, length of service parameter too high",
            0x0607_0013 => "data type does not match, length of service parameter too low",
            0x0609_0011 => "sub-index does not exist",
            0x0609_0030 => "invalid value for parameter (download only)",
            0x0609_0031 => "value of parameter written too high (download only)",
            0x0609_0032 => "value of parameter written too low (download only)",
            0x0609_0036 => "maximum value is less than minimum value",
            0x060A_0023 => "resource not available: SDO connection",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => {
                "data cannot be transferred or stored to the application because of local control"
            }
            0x0800_0022 => {
                "data cannot be transferred or stored to the application because of the present device state"
            }
            0x0800_0023 => {
                "object dictionary dynamic generation fails or no object dictionary is present"
            }
            0x0800_0024 => "no data available",
            _ => return None,
        })
    }
}

impl std::fmt::Display for AbortCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.describe() {
            Some(text) => write!(f, "{:#010x} ({text})", self.0),
            None => write!(f, "{:#010x} (not a CiA 301 abort code)", self.0),
        }
    }
}

/// Up to 4 data bytes of an expedited transfer.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Value {
    len: u8,
    bytes: [u8; 4],
}

impl Value {
    /// A value of 1 to 4 bytes.
    pub fn new(data: &[u8]) -> Option<Self> {
        if data.is_empty() || data.len() > 4 {
            return None;
        }
        let mut bytes = [0u8; 4];
        bytes[..data.len()].copy_from_slice(data);
        Some(Self {
            len: data.len() as u8,
            bytes,
        })
    }

    /// An UNSIGNED8.
    pub fn u8(v: u8) -> Self {
        Self::new(&[v]).expect("1 byte")
    }
    /// An UNSIGNED16 / INTEGER16 (little endian).
    pub fn u16(v: u16) -> Self {
        Self::new(&v.to_le_bytes()).expect("2 bytes")
    }
    /// An UNSIGNED32 / INTEGER32 (little endian).
    pub fn u32(v: u32) -> Self {
        Self::new(&v.to_le_bytes()).expect("4 bytes")
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..self.len as usize]
    }

    /// The value as an unsigned little-endian integer of its length.
    pub fn as_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }
}

impl std::fmt::Debug for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Value({:02x?})", self.bytes())
    }
}

/// One segment of a segmented transfer: up to 7 data bytes, its toggle bit, and whether it is
/// the last.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// The toggle bit t: 0 in the first segment, alternating after.
    pub toggle: bool,
    /// c: no more segments follow.
    pub last: bool,
    len: u8,
    bytes: [u8; 7],
}

impl Segment {
    /// A segment of 0 to 7 bytes (`None` for more).
    pub fn new(toggle: bool, last: bool, data: &[u8]) -> Option<Self> {
        if data.len() > 7 {
            return None;
        }
        let mut bytes = [0u8; 7];
        bytes[..data.len()].copy_from_slice(data);
        Some(Self {
            toggle,
            last,
            len: data.len() as u8,
            bytes,
        })
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.bytes[..self.len as usize]
    }

    fn cs(&self, base: u8) -> u8 {
        base | (self.toggle as u8) << 4 | (7 - self.len) << 1 | self.last as u8
    }

    fn decode(cs: u8, d: &[u8]) -> Self {
        let len = 7 - ((cs >> 1) & 0x07);
        Self::new(cs & 0x10 != 0, cs & 0x01 != 0, &d[1..1 + len as usize]).expect("<= 7 bytes")
    }
}

impl std::fmt::Debug for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Segment(t={}, c={}, {:02x?})",
            self.toggle as u8,
            self.last as u8,
            self.data()
        )
    }
}

/// What a client sends to a server (COB-ID 0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Initiate upload (read).
    Upload(Address),
    /// Expedited initiate download (write) with the size indicated.
    Download(Address, Value),
    /// Segmented initiate download with the size indicated (the data follows in segments).
    DownloadInitiate(Address, u32),
    /// Download segment.
    DownloadSegment(Segment),
    /// Upload segment request with its toggle bit.
    UploadSegment(bool),
    /// Abort the transfer.
    Abort(Address, AbortCode),
}

/// What a server answers (COB-ID 0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    /// Expedited upload response with the data (size indicated, or 4 bytes if not).
    Uploaded(Address, Value),
    /// Segmented initiate upload response, with the size if indicated (the data follows in
    /// segments).
    UploadInitiated(Address, Option<u32>),
    /// Upload segment.
    UploadSegment(Segment),
    /// Download confirmed (expedited, or the initiate of a segmented download).
    Downloaded(Address),
    /// Download segment confirmed, with the toggle bit of the segment.
    DownloadSegmentAck(bool),
    /// Abort the transfer.
    Abort(Address, AbortCode),
}

/// Largest object a segmented upload accepts, bytes (a longer one is aborted with
/// 0x05040005, out of memory): the objects of a drive's bring-up are names and versions.
pub const MAX_SEGMENTED: usize = 4096;

/// A frame on an SDO channel that this codec does not accept.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SdoError {
    /// SDO frames have 8 data bytes.
    #[error("sdo frame {id:#05x}: expected 8 data bytes, found {len}")]
    Length { id: u16, len: usize },
    /// A command specifier this codec does not know or does not implement (block transfer).
    #[error(
        "sdo frame {id:#05x}: expected an expedited or segmented command specifier, found {cs:#04x}"
    )]
    Command { id: u16, cs: u8 },
    /// A segment whose toggle bit did not alternate (the client sent abort 0x05030000).
    #[error(
        "sdo {address} on node {node}: expected a segment with toggle {expected}, found the other"
    )]
    Toggle {
        node: u8,
        address: Address,
        expected: u8,
    },
    /// A segmented transfer longer than it may be (the client sent abort 0x05040005), or one
    /// whose data did not add up to the size indicated.
    #[error("sdo {address} on node {node}: expected {expected}, found {found} bytes")]
    Size {
        node: u8,
        address: Address,
        expected: String,
        found: usize,
    },
    /// The server aborted the transfer.
    #[error("sdo {address} on node {node}: aborted with {code}")]
    Aborted {
        node: u8,
        address: Address,
        code: AbortCode,
    },
    /// No response within the client's timeout (the client sent abort 0x05040000).
    #[error("sdo {address} on node {node}: expected a response within {timeout:?}, found none")]
    Timeout {
        node: u8,
        address: Address,
        timeout: Duration,
    },
    /// A response for another object than the pending request's.
    #[error("sdo on node {node}: expected a response for {expected}, found one for {found}")]
    Mismatch {
        node: u8,
        expected: Address,
        found: Address,
    },
    /// A response of the wrong kind (an upload response to a download, ...).
    #[error("sdo {address} on node {node}: expected a {expected} response, found {found:?}")]
    Kind {
        node: u8,
        address: Address,
        expected: &'static str,
        found: Response,
    },
    /// A new transfer was started while one is pending.
    #[error("sdo on node {node}: a transfer of {pending} is still pending")]
    Busy { node: u8, pending: Address },
}

fn pack(id: u16, cs: u8, a: Address, data: [u8; 4]) -> Frame {
    let [lo, hi] = a.index.to_le_bytes();
    Frame::new(
        id as u32,
        &[cs, lo, hi, a.sub, data[0], data[1], data[2], data[3]],
    )
    .expect("8 bytes, 11-bit id")
}

fn unpack(frame: &Frame) -> Result<(u8, Address, [u8; 4]), SdoError> {
    let d = frame.data();
    if d.len() != 8 {
        return Err(SdoError::Length {
            id: frame.id(),
            len: d.len(),
        });
    }
    let a = addr(u16::from_le_bytes([d[1], d[2]]), d[3]);
    Ok((d[0], a, [d[4], d[5], d[6], d[7]]))
}

fn expedited_cs(base: u8, v: &Value) -> u8 {
    base | ((4 - v.len) << 2) | 0x02 | 0x01
}

fn expedited_value(cs: u8, data: [u8; 4]) -> Value {
    let len = if cs & 0x01 != 0 {
        4 - ((cs >> 2) & 0x03)
    } else {
        4
    };
    Value::new(&data[..len as usize]).expect("1..=4 bytes")
}

fn segment_frame(id: u16, cs: u8, data: &[u8]) -> Frame {
    let mut d = [0u8; 8];
    d[0] = cs;
    d[1..1 + data.len()].copy_from_slice(data);
    Frame::new(id as u32, &d).expect("8 bytes, 11-bit id")
}

fn eight_bytes(frame: &Frame) -> Result<&[u8], SdoError> {
    let d = frame.data();
    if d.len() != 8 {
        return Err(SdoError::Length {
            id: frame.id(),
            len: d.len(),
        });
    }
    Ok(d)
}

impl Request {
    /// The frame to `node`.
    pub fn frame(&self, node: NodeId) -> Frame {
        let id = cob::SDO_RX + node.get() as u16;
        match *self {
            Request::Upload(a) => pack(id, 0x40, a, [0; 4]),
            Request::Download(a, v) => pack(id, expedited_cs(0x20, &v), a, v.bytes),
            Request::DownloadInitiate(a, size) => pack(id, 0x21, a, size.to_le_bytes()),
            Request::DownloadSegment(g) => segment_frame(id, g.cs(0x00), g.data()),
            Request::UploadSegment(t) => segment_frame(id, 0x60 | (t as u8) << 4, &[]),
            Request::Abort(a, c) => pack(id, 0x80, a, c.0.to_le_bytes()),
        }
    }

    /// Decodes a request frame (the server's side). Block requests and unknown specifiers are
    /// [`SdoError::Command`]; the server answers those with abort 0x05040001.
    pub fn decode(frame: &Frame) -> Result<Request, SdoError> {
        let d = eight_bytes(frame)?;
        let cs = d[0];
        if cs >> 5 == 0 {
            return Ok(Request::DownloadSegment(Segment::decode(cs, d)));
        }
        if cs >> 5 == 3 {
            return Ok(Request::UploadSegment(cs & 0x10 != 0));
        }
        let (cs, a, data) = unpack(frame)?;
        let bad = SdoError::Command { id: frame.id(), cs };
        match cs >> 5 {
            1 if cs & 0x02 != 0 => Ok(Request::Download(a, expedited_value(cs, data))),
            1 if cs & 0x01 != 0 => Ok(Request::DownloadInitiate(a, u32::from_le_bytes(data))),
            2 => Ok(Request::Upload(a)),
            4 => Ok(Request::Abort(a, AbortCode(u32::from_le_bytes(data)))),
            _ => Err(bad),
        }
    }

    /// The object the request is about (`None` for a segment, which carries no address).
    pub fn address(&self) -> Option<Address> {
        match *self {
            Request::Upload(a)
            | Request::Download(a, _)
            | Request::DownloadInitiate(a, _)
            | Request::Abort(a, _) => Some(a),
            Request::DownloadSegment(_) | Request::UploadSegment(_) => None,
        }
    }
}

impl Response {
    /// The frame from `node`.
    pub fn frame(&self, node: NodeId) -> Frame {
        let id = cob::SDO_TX + node.get() as u16;
        match *self {
            Response::Uploaded(a, v) => pack(id, expedited_cs(0x40, &v), a, v.bytes),
            Response::UploadInitiated(a, size) => pack(
                id,
                0x40 | size.is_some() as u8,
                a,
                size.unwrap_or(0).to_le_bytes(),
            ),
            Response::UploadSegment(g) => segment_frame(id, g.cs(0x00), g.data()),
            Response::Downloaded(a) => pack(id, 0x60, a, [0; 4]),
            Response::DownloadSegmentAck(t) => segment_frame(id, 0x20 | (t as u8) << 4, &[]),
            Response::Abort(a, c) => pack(id, 0x80, a, c.0.to_le_bytes()),
        }
    }

    /// Decodes a response frame (the client's side).
    pub fn decode(frame: &Frame) -> Result<Response, SdoError> {
        let d = eight_bytes(frame)?;
        let cs = d[0];
        match cs >> 5 {
            0 => return Ok(Response::UploadSegment(Segment::decode(cs, d))),
            1 => return Ok(Response::DownloadSegmentAck(cs & 0x10 != 0)),
            _ => {}
        }
        let (cs, a, data) = unpack(frame)?;
        match cs >> 5 {
            2 if cs & 0x02 != 0 => Ok(Response::Uploaded(a, expedited_value(cs, data))),
            2 => Ok(Response::UploadInitiated(
                a,
                (cs & 0x01 != 0).then(|| u32::from_le_bytes(data)),
            )),
            3 => Ok(Response::Downloaded(a)),
            4 => Ok(Response::Abort(a, AbortCode(u32::from_le_bytes(data)))),
            _ => Err(SdoError::Command { id: frame.id(), cs }),
        }
    }

    /// The object the response is about (`None` for a segment).
    pub fn address(&self) -> Option<Address> {
        match *self {
            Response::Uploaded(a, _)
            | Response::UploadInitiated(a, _)
            | Response::Downloaded(a)
            | Response::Abort(a, _) => Some(a),
            Response::UploadSegment(_) | Response::DownloadSegmentAck(_) => None,
        }
    }
}

/// What a finished transfer gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Done {
    /// The uploaded value (an expedited upload).
    Uploaded(Address, Value),
    /// The uploaded bytes (a segmented upload).
    UploadedBytes(Address, Vec<u8>),
    /// The download was confirmed.
    Downloaded(Address),
}

/// Where a pending transfer is.
#[derive(Debug, Clone)]
enum Phase {
    /// The initiate was sent; its response is awaited.
    Initiated,
    /// Segmented upload: the segment request with this toggle was sent.
    Uploading { toggle: bool, size: Option<u32> },
    /// Segmented download: the segment with this toggle was sent, `sent` bytes so far.
    Downloading { toggle: bool, sent: usize },
}

#[derive(Debug, Clone)]
struct Transfer {
    request: Request,
    address: Address,
    phase: Phase,
    /// When the last frame of the transfer was sent (each response has the full timeout).
    since: Duration,
    /// Segmented upload: the bytes so far; segmented download: all the bytes to send.
    data: Vec<u8>,
}

/// The SDO client of one server node: one transfer at a time, expedited or segmented, with a
/// timeout on every response after which it aborts with 0x05040000 (CiA 301 §7.2.4.3.17).
#[derive(Debug, Clone)]
pub struct SdoClient {
    node: NodeId,
    timeout: Duration,
    pending: Option<Transfer>,
    /// The next frame of a segmented transfer, sent by the owner ([`SdoClient::take_outgoing`]).
    outgoing: Option<Frame>,
}

impl SdoClient {
    /// A client for `node` that waits `timeout` for each response.
    pub fn new(node: NodeId, timeout: Duration) -> Self {
        Self {
            node,
            timeout,
            pending: None,
            outgoing: None,
        }
    }

    /// The server node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// True while a transfer waits for a response.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Starts a transfer: the request frame to send. An upload becomes segmented when the
    /// server answers so; the next segment requests come from [`SdoClient::take_outgoing`].
    pub fn start(&mut self, request: Request, now: Duration) -> Result<Frame, SdoError> {
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        match request {
            Request::Upload(a) | Request::Download(a, _) => {
                self.pending = Some(Transfer {
                    request,
                    address: a,
                    phase: Phase::Initiated,
                    since: now,
                    data: Vec::new(),
                });
            }
            Request::Abort(..) => {}
            Request::DownloadInitiate(..)
            | Request::DownloadSegment(_)
            | Request::UploadSegment(_) => {
                // The segments belong to a transfer the client runs itself
                // ([`SdoClient::start_download`] for a segmented download).
                let f = request.frame(self.node);
                return Err(SdoError::Command {
                    id: f.id(),
                    cs: f.data()[0],
                });
            }
        }
        Ok(request.frame(self.node))
    }

    /// Starts a download of `data`: expedited for 1-4 bytes, segmented for more (up to
    /// [`MAX_SEGMENTED`]). Returns the initiate frame.
    pub fn start_download(
        &mut self,
        address: Address,
        data: &[u8],
        now: Duration,
    ) -> Result<Frame, SdoError> {
        if let Some(v) = Value::new(data) {
            return self.start(Request::Download(address, v), now);
        }
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        if data.is_empty() || data.len() > MAX_SEGMENTED {
            return Err(SdoError::Size {
                node: self.node.get(),
                address,
                expected: format!("1..={MAX_SEGMENTED} bytes to download"),
                found: data.len(),
            });
        }
        let request = Request::DownloadInitiate(address, data.len() as u32);
        self.pending = Some(Transfer {
            request,
            address,
            phase: Phase::Initiated,
            since: now,
            data: data.to_vec(),
        });
        Ok(request.frame(self.node))
    }

    /// The next frame of a segmented transfer, if one is due.
    pub fn take_outgoing(&mut self) -> Option<Frame> {
        self.outgoing.take()
    }

    /// Feeds a frame from the bus at `now`: `None` if it is not this server's SDO response,
    /// nothing is pending, or a segmented transfer goes on (its next frame is then in
    /// [`SdoClient::take_outgoing`]); else the transfer's result (which ends it).
    pub fn on_frame(&mut self, frame: &Frame, now: Duration) -> Option<Result<Done, SdoError>> {
        if frame.id() != cob::SDO_TX + self.node.get() as u16 {
            return None;
        }
        let mut t = self.pending.take()?;
        let node = self.node.get();
        let response = match Response::decode(frame) {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        if let Response::Abort(found, code) = response {
            return Some(if found == t.address {
                Err(SdoError::Aborted {
                    node,
                    address: found,
                    code,
                })
            } else {
                Err(SdoError::Mismatch {
                    node,
                    expected: t.address,
                    found,
                })
            });
        }
        if let Some(found) = response.address()
            && found != t.address
        {
            return Some(Err(SdoError::Mismatch {
                node,
                expected: t.address,
                found,
            }));
        }
        let (address, me) = (t.address, self.node);
        let kind = |expected: &'static str| SdoError::Kind {
            node,
            address,
            expected,
            found: response,
        };
        let abort = |code: AbortCode| Request::Abort(address, code).frame(me);
        match (t.request, t.phase.clone(), response) {
            (Request::Upload(_), Phase::Initiated, Response::Uploaded(a, v)) => {
                Some(Ok(Done::Uploaded(a, v)))
            }
            (Request::Upload(_), Phase::Initiated, Response::UploadInitiated(_, size)) => {
                if size.is_some_and(|n| n as usize > MAX_SEGMENTED) {
                    self.outgoing = Some(abort(AbortCode(0x0504_0005)));
                    return Some(Err(SdoError::Size {
                        node,
                        address: t.address,
                        expected: format!("at most {MAX_SEGMENTED} bytes"),
                        found: size.unwrap_or(0) as usize,
                    }));
                }
                self.outgoing = Some(Request::UploadSegment(false).frame(self.node));
                t.phase = Phase::Uploading {
                    toggle: false,
                    size,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Upload(_), Phase::Uploading { toggle, size }, Response::UploadSegment(g)) => {
                if g.toggle != toggle {
                    self.outgoing = Some(abort(AbortCode(0x0503_0000)));
                    return Some(Err(SdoError::Toggle {
                        node,
                        address: t.address,
                        expected: toggle as u8,
                    }));
                }
                t.data.extend_from_slice(g.data());
                let over =
                    t.data.len() > MAX_SEGMENTED || size.is_some_and(|n| t.data.len() > n as usize);
                if over || (g.last && size.is_some_and(|n| t.data.len() != n as usize)) {
                    if over {
                        self.outgoing = Some(abort(AbortCode(0x0504_0005)));
                    }
                    return Some(Err(SdoError::Size {
                        node,
                        address: t.address,
                        expected: size.map_or(format!("at most {MAX_SEGMENTED} bytes"), |n| {
                            format!("the {n} bytes indicated")
                        }),
                        found: t.data.len(),
                    }));
                }
                if g.last {
                    return Some(Ok(Done::UploadedBytes(t.address, t.data)));
                }
                self.outgoing = Some(Request::UploadSegment(!toggle).frame(self.node));
                t.phase = Phase::Uploading {
                    toggle: !toggle,
                    size,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Download(..), Phase::Initiated, Response::Downloaded(a)) => {
                Some(Ok(Done::Downloaded(a)))
            }
            (Request::DownloadInitiate(..), Phase::Initiated, Response::Downloaded(_)) => {
                let n = t.data.len().min(7);
                let g = Segment::new(false, n == t.data.len(), &t.data[..n]).expect("<= 7");
                self.outgoing = Some(Request::DownloadSegment(g).frame(self.node));
                t.phase = Phase::Downloading {
                    toggle: false,
                    sent: n,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (
                Request::DownloadInitiate(..),
                Phase::Downloading { toggle, sent },
                Response::DownloadSegmentAck(acked),
            ) => {
                if acked != toggle {
                    self.outgoing = Some(abort(AbortCode(0x0503_0000)));
                    return Some(Err(SdoError::Toggle {
                        node,
                        address: t.address,
                        expected: toggle as u8,
                    }));
                }
                if sent == t.data.len() {
                    return Some(Ok(Done::Downloaded(t.address)));
                }
                let n = (t.data.len() - sent).min(7);
                let last = sent + n == t.data.len();
                let g = Segment::new(!toggle, last, &t.data[sent..sent + n]).expect("<= 7");
                self.outgoing = Some(Request::DownloadSegment(g).frame(self.node));
                t.phase = Phase::Downloading {
                    toggle: !toggle,
                    sent: sent + n,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Upload(_), ..) => Some(Err(kind("upload"))),
            _ => Some(Err(kind("download"))),
        }
    }

    /// At `now`: if the pending transfer has timed out, ends it and returns the error and the
    /// abort frame to send.
    pub fn poll(&mut self, now: Duration) -> Option<(SdoError, Frame)> {
        let t = self.pending.as_ref()?;
        if now.saturating_sub(t.since) <= self.timeout {
            return None;
        }
        let address = t.address;
        self.pending = None;
        self.outgoing = None;
        let abort = Request::Abort(address, AbortCode::TIMEOUT).frame(self.node);
        Some((
            SdoError::Timeout {
                node: self.node.get(),
                address,
                timeout: self.timeout,
            },
            abort,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node() -> NodeId {
        NodeId::new(5).unwrap()
    }

    #[test]
    fn expedited_command_bytes_are_cia_301s() {
        // Worked values: download of 1/2/3/4 bytes = 0x2F/0x2B/0x27/0x23, upload request 0x40,
        // upload response of 2 bytes 0x4B, download response 0x60, abort 0x80.
        let a = addr(0x6040, 0);
        for (v, cs) in [
            (Value::u8(1), 0x2F),
            (Value::u16(1), 0x2B),
            (Value::new(&[1, 2, 3]).unwrap(), 0x27),
            (Value::u32(1), 0x23),
        ] {
            let f = Request::Download(a, v).frame(node());
            assert_eq!((f.id(), f.data()[0]), (0x605, cs));
            assert_eq!(Request::decode(&f), Ok(Request::Download(a, v)));
        }
        let f = Request::Upload(a).frame(node());
        assert_eq!(f.data(), &[0x40, 0x40, 0x60, 0, 0, 0, 0, 0]);
        let f = Response::Uploaded(a, Value::u16(0x0237)).frame(node());
        assert_eq!(
            (f.id(), f.data()),
            (0x585, &[0x4B, 0x40, 0x60, 0, 0x37, 0x02, 0, 0][..])
        );
        assert_eq!(Response::Downloaded(a).frame(node()).data()[0], 0x60);
        let f = Response::Abort(a, AbortCode::NO_OBJECT).frame(node());
        assert_eq!(f.data(), &[0x80, 0x40, 0x60, 0, 0, 0, 0x02, 0x06]);
    }

    #[test]
    fn bad_sdo_frames_are_errors() {
        let short = Frame::new(0x585, &[0x60, 0x40, 0x60]).unwrap();
        assert!(matches!(
            Response::decode(&short),
            Err(SdoError::Length { len: 3, .. })
        ));
        // Block transfer (scs 5, 6) and an unknown scs 7 are not implemented.
        for cs in [0xA0u8, 0xC0, 0xE0] {
            let f = Frame::new(0x585, &[cs, 0x40, 0x60, 0, 0, 0, 0, 0]).unwrap();
            assert!(
                matches!(Response::decode(&f), Err(SdoError::Command { .. })),
                "{cs:#x}"
            );
        }
        // A block download initiate (ccs 6) is not accepted by the server side; neither is an
        // initiate download with neither e nor s.
        for cs in [0xC0u8, 0x20] {
            let f = Frame::new(0x605, &[cs, 0x40, 0x60, 0, 8, 0, 0, 0]).unwrap();
            assert!(
                matches!(Request::decode(&f), Err(SdoError::Command { .. })),
                "{cs:#x}"
            );
        }
    }

    #[test]
    fn segmented_command_bytes_are_cia_301s() {
        // CiA 301 §7.2.4.3.4-7: initiate download with size 0x21, segment t n c, upload
        // segment request 0x60 | t << 4, download segment response 0x20 | t << 4, segmented
        // initiate upload response 0x41 with the size in bytes 4-7.
        let a = addr(0x1008, 0);
        let f = Request::DownloadInitiate(a, 10).frame(node());
        assert_eq!(f.data(), &[0x21, 0x08, 0x10, 0, 10, 0, 0, 0]);
        let g = Segment::new(true, true, b"abc").unwrap();
        let f = Request::DownloadSegment(g).frame(node());
        assert_eq!(
            f.data(),
            &[0x10 | (4 << 1) | 1, b'a', b'b', b'c', 0, 0, 0, 0]
        );
        assert_eq!(Request::decode(&f), Ok(Request::DownloadSegment(g)));
        let full = Segment::new(false, false, b"1234567").unwrap();
        let f = Response::UploadSegment(full).frame(node());
        assert_eq!(f.data(), &[0x00, b'1', b'2', b'3', b'4', b'5', b'6', b'7']);
        assert_eq!(Response::decode(&f), Ok(Response::UploadSegment(full)));
        assert_eq!(Request::UploadSegment(true).frame(node()).data()[0], 0x70);
        assert_eq!(
            Response::DownloadSegmentAck(true).frame(node()).data()[0],
            0x30
        );
        let f = Response::UploadInitiated(a, Some(29)).frame(node());
        assert_eq!(f.data(), &[0x41, 0x08, 0x10, 0, 29, 0, 0, 0]);
        assert_eq!(
            Response::decode(&f),
            Ok(Response::UploadInitiated(a, Some(29)))
        );
        assert!(Segment::new(false, false, &[0; 8]).is_none());
    }

    /// A client against a scripted server: what it sends for each response.
    fn exchange(
        c: &mut SdoClient,
        responses: &[Response],
    ) -> (Vec<Frame>, Option<Result<Done, SdoError>>) {
        let mut sent = Vec::new();
        for (i, r) in responses.iter().enumerate() {
            let out = c.on_frame(&r.frame(node()), Duration::from_millis(i as u64));
            sent.extend(c.take_outgoing());
            if out.is_some() {
                return (sent, out);
            }
        }
        (sent, None)
    }

    #[test]
    fn a_segmented_upload_collects_its_segments_and_checks_toggle_and_size() {
        let a = addr(0x1008, 0);
        let seg = |t, c, d: &[u8]| Response::UploadSegment(Segment::new(t, c, d).unwrap());
        let mut c = SdoClient::new(node(), Duration::from_millis(50));
        c.start(Request::Upload(a), Duration::ZERO).unwrap();
        let (sent, done) = exchange(
            &mut c,
            &[
                Response::UploadInitiated(a, Some(10)),
                seg(false, false, b"0123456"),
                seg(true, true, b"789"),
            ],
        );
        assert_eq!(
            done,
            Some(Ok(Done::UploadedBytes(a, b"0123456789".to_vec())))
        );
        let cs: Vec<u8> = sent.iter().map(|f| f.data()[0]).collect();
        assert_eq!(cs, [0x60, 0x70]);
        assert!(!c.busy());
        // A toggle that does not alternate: abort 0x05030000.
        c.start(Request::Upload(a), Duration::ZERO).unwrap();
        let (sent, done) = exchange(
            &mut c,
            &[
                Response::UploadInitiated(a, Some(10)),
                seg(false, false, b"0123456"),
                seg(false, true, b"789"),
            ],
        );
        assert!(
            matches!(done, Some(Err(SdoError::Toggle { expected: 1, .. }))),
            "{done:?}"
        );
        assert_eq!(
            sent.last().unwrap().data(),
            &[0x80, 0x08, 0x10, 0, 0, 0, 0x03, 0x05]
        );
        // Fewer bytes than indicated, and an object over the limit (abort 0x05040005).
        c.start(Request::Upload(a), Duration::ZERO).unwrap();
        let (_, done) = exchange(
            &mut c,
            &[
                Response::UploadInitiated(a, Some(10)),
                seg(false, true, b"01"),
            ],
        );
        assert!(
            matches!(done, Some(Err(SdoError::Size { found: 2, .. }))),
            "{done:?}"
        );
        c.start(Request::Upload(a), Duration::ZERO).unwrap();
        let (sent, done) = exchange(
            &mut c,
            &[Response::UploadInitiated(a, Some(MAX_SEGMENTED as u32 + 1))],
        );
        assert!(matches!(done, Some(Err(SdoError::Size { .. }))), "{done:?}");
        assert_eq!(&sent[0].data()[4..], &[0x05, 0, 0x04, 0x05]);
        // A silent server mid-transfer: each response has its own timeout.
        c.start(Request::Upload(a), Duration::ZERO).unwrap();
        exchange(&mut c, &[Response::UploadInitiated(a, Some(10))]);
        assert!(c.poll(Duration::from_millis(50)).is_none());
        assert!(matches!(
            c.poll(Duration::from_millis(51)),
            Some((SdoError::Timeout { .. }, _))
        ));
    }

    #[test]
    fn a_segmented_download_sends_its_segments_in_turn() {
        let a = addr(0x2001, 0);
        let mut c = SdoClient::new(node(), Duration::from_millis(50));
        let f = c
            .start_download(a, b"left wheel 1", Duration::ZERO)
            .unwrap();
        assert_eq!(f.data(), &[0x21, 0x01, 0x20, 0, 12, 0, 0, 0]);
        let (sent, done) = exchange(
            &mut c,
            &[
                Response::Downloaded(a),
                Response::DownloadSegmentAck(false),
                Response::DownloadSegmentAck(true),
            ],
        );
        assert_eq!(done, Some(Ok(Done::Downloaded(a))));
        assert_eq!(
            sent[0].data(),
            &[0x00, b'l', b'e', b'f', b't', b' ', b'w', b'h']
        );
        assert_eq!(
            sent[1].data(),
            &[0x10 | (2 << 1) | 1, b'e', b'e', b'l', b' ', b'1', 0, 0]
        );
        // 1-4 bytes go expedited; an empty or oversized download is refused before sending.
        let f = c.start_download(a, b"ab", Duration::ZERO).unwrap();
        assert_eq!(f.data()[0], 0x2B);
        exchange(&mut c, &[Response::Downloaded(a)]);
        assert!(matches!(
            c.start_download(a, &[], Duration::ZERO),
            Err(SdoError::Size { .. })
        ));
        // A wrong toggle in the acknowledgement aborts.
        c.start_download(a, b"left wheel 1", Duration::ZERO)
            .unwrap();
        let (_, done) = exchange(
            &mut c,
            &[Response::Downloaded(a), Response::DownloadSegmentAck(true)],
        );
        assert!(
            matches!(done, Some(Err(SdoError::Toggle { .. }))),
            "{done:?}"
        );
    }

    #[test]
    fn the_client_reports_aborts_mismatches_and_timeouts() {
        let ms = Duration::from_millis;
        let a = addr(0x6041, 0);
        let mut c = SdoClient::new(node(), ms(50));
        c.start(Request::Upload(a), ms(0)).unwrap();
        assert!(matches!(
            c.start(Request::Upload(a), ms(1)),
            Err(SdoError::Busy { .. })
        ));
        // Another node's response is not ours.
        let other = Response::Uploaded(a, Value::u16(7)).frame(NodeId::new(6).unwrap());
        assert_eq!(c.on_frame(&other, ms(1)), None);
        let abort = Response::Abort(a, AbortCode(0x0606_0000)).frame(node());
        let err = c.on_frame(&abort, ms(1)).unwrap().unwrap_err();
        assert!(err.to_string().contains("hardware error"), "{err}");
        c.start(Request::Upload(a), ms(0)).unwrap();
        let wrong = Response::Uploaded(addr(0x6064, 0), Value::u32(1)).frame(node());
        assert!(matches!(
            c.on_frame(&wrong, ms(1)),
            Some(Err(SdoError::Mismatch { .. }))
        ));
        c.start(Request::Download(a, Value::u16(6)), ms(100))
            .unwrap();
        assert!(c.poll(ms(150)).is_none());
        let (e, f) = c.poll(ms(151)).unwrap();
        assert!(matches!(e, SdoError::Timeout { .. }));
        assert_eq!(f.data(), &[0x80, 0x41, 0x60, 0, 0, 0, 0x04, 0x05]);
        assert!(!c.busy());
        let unknown = AbortCode(0x1234_5678).to_string();
        assert!(unknown.contains("not a CiA 301 abort code"), "{unknown}");
    }
}
