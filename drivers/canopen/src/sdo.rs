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

pub(crate) fn pack(id: u16, cs: u8, a: Address, data: [u8; 4]) -> Frame {
    let [lo, hi] = a.index.to_le_bytes();
    Frame::new(
        id as u32,
        &[cs, lo, hi, a.sub, data[0], data[1], data[2], data[3]],
    )
    .expect("8 bytes, 11-bit id")
}

pub(crate) fn unpack(frame: &Frame) -> Result<(u8, Address, [u8; 4]), SdoError> {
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

pub(crate) fn expedited_cs(base: u8, v: &Value) -> u8 {
    base | ((4 - v.len) << 2) | 0x02 | 0x01
}

pub(crate) fn expedited_value(cs: u8, data: [u8; 4]) -> Value {
    let len = if cs & 0x01 != 0 {
        4 - ((cs >> 2) & 0x03)
    } else {
        4
    };
    Value::new(&data[..len as usize]).expect("1..=4 bytes")
}

pub(crate) fn segment_frame(id: u16, cs: u8, data: &[u8]) -> Frame {
    let mut d = [0u8; 8];
    d[0] = cs;
    d[1..1 + data.len()].copy_from_slice(data);
    Frame::new(id as u32, &d).expect("8 bytes, 11-bit id")
}

pub(crate) fn eight_bytes(frame: &Frame) -> Result<&[u8], SdoError> {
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

mod client;

pub use client::*;

#[cfg(test)]
mod tests;
