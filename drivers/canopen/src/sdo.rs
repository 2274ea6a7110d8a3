//! CiA 301 SDO, expedited transfers only (§7.2.4.3: initiate download/upload with the data in
//! the initiate frame, at most 4 bytes; no segments, so no toggle bit), with the abort transfer
//! service (§7.2.4.3.17) and its abort codes (Table 22). Every SDO frame has 8 data bytes:
//! byte 0 the command specifier, bytes 1-2 the index (little endian), byte 3 the sub-index,
//! bytes 4-7 the data or the abort code.
//!
//! Command specifier byte: bits 7-5 = ccs/scs, for expedited initiate bits 3-2 = n (bytes not
//! holding data), bit 1 = e (expedited), bit 0 = s (size indicated).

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

/// What a client sends to a server (COB-ID 0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Initiate upload (read).
    Upload(Address),
    /// Expedited initiate download (write) with the size indicated.
    Download(Address, Value),
    /// Abort the transfer.
    Abort(Address, AbortCode),
}

/// What a server answers (COB-ID 0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    /// Expedited upload response with the data (size indicated, or 4 bytes if not).
    Uploaded(Address, Value),
    /// Download confirmed.
    Downloaded(Address),
    /// Abort the transfer.
    Abort(Address, AbortCode),
}

/// A frame on an SDO channel that this expedited-only codec does not accept.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SdoError {
    /// SDO frames have 8 data bytes.
    #[error("sdo frame {id:#05x}: expected 8 data bytes, found {len}")]
    Length { id: u16, len: usize },
    /// A command specifier this codec does not know or does not implement (segmented, block).
    #[error("sdo frame {id:#05x}: expected an expedited command specifier, found {cs:#04x}")]
    Command { id: u16, cs: u8 },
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

impl Request {
    /// The frame to `node`.
    pub fn frame(&self, node: NodeId) -> Frame {
        let id = cob::SDO_RX + node.get() as u16;
        match *self {
            Request::Upload(a) => pack(id, 0x40, a, [0; 4]),
            Request::Download(a, v) => pack(id, expedited_cs(0x20, &v), a, v.bytes),
            Request::Abort(a, c) => pack(id, 0x80, a, c.0.to_le_bytes()),
        }
    }

    /// Decodes a request frame (the server's side). Segmented and block requests are
    /// [`SdoError::Command`]; the server answers those with abort 0x05040001.
    pub fn decode(frame: &Frame) -> Result<Request, SdoError> {
        let (cs, a, data) = unpack(frame)?;
        let bad = SdoError::Command { id: frame.id(), cs };
        match cs >> 5 {
            1 if cs & 0x02 != 0 => Ok(Request::Download(a, expedited_value(cs, data))),
            2 => Ok(Request::Upload(a)),
            4 => Ok(Request::Abort(a, AbortCode(u32::from_le_bytes(data)))),
            _ => Err(bad),
        }
    }

    /// The object the request is about.
    pub fn address(&self) -> Address {
        match *self {
            Request::Upload(a) | Request::Download(a, _) | Request::Abort(a, _) => a,
        }
    }
}

impl Response {
    /// The frame from `node`.
    pub fn frame(&self, node: NodeId) -> Frame {
        let id = cob::SDO_TX + node.get() as u16;
        match *self {
            Response::Uploaded(a, v) => pack(id, expedited_cs(0x40, &v), a, v.bytes),
            Response::Downloaded(a) => pack(id, 0x60, a, [0; 4]),
            Response::Abort(a, c) => pack(id, 0x80, a, c.0.to_le_bytes()),
        }
    }

    /// Decodes a response frame (the client's side). A segmented upload response is
    /// [`SdoError::Command`].
    pub fn decode(frame: &Frame) -> Result<Response, SdoError> {
        let (cs, a, data) = unpack(frame)?;
        match cs >> 5 {
            2 if cs & 0x02 != 0 => Ok(Response::Uploaded(a, expedited_value(cs, data))),
            3 => Ok(Response::Downloaded(a)),
            4 => Ok(Response::Abort(a, AbortCode(u32::from_le_bytes(data)))),
            _ => Err(SdoError::Command { id: frame.id(), cs }),
        }
    }
}

/// What a finished transfer gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Done {
    /// The uploaded value.
    Uploaded(Address, Value),
    /// The download was confirmed.
    Downloaded(Address),
}

/// The SDO client of one server node: one expedited transfer at a time, with a timeout after
/// which it aborts with 0x05040000 (CiA 301 §7.2.4.3.17).
#[derive(Debug, Clone)]
pub struct SdoClient {
    node: NodeId,
    timeout: Duration,
    pending: Option<(Request, Duration)>,
}

impl SdoClient {
    /// A client for `node` that waits `timeout` for each response.
    pub fn new(node: NodeId, timeout: Duration) -> Self {
        Self {
            node,
            timeout,
            pending: None,
        }
    }

    /// The server node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// True while a transfer waits for its response.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Starts a transfer: the request frame to send.
    pub fn start(&mut self, request: Request, now: Duration) -> Result<Frame, SdoError> {
        if let Some((p, _)) = self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address(),
            });
        }
        if !matches!(request, Request::Abort(..)) {
            self.pending = Some((request, now));
        }
        Ok(request.frame(self.node))
    }

    /// Feeds a frame from the bus: `None` if it is not this server's SDO response or nothing
    /// is pending, else the transfer's result (which ends it).
    pub fn on_frame(&mut self, frame: &Frame) -> Option<Result<Done, SdoError>> {
        if frame.id() != cob::SDO_TX + self.node.get() as u16 {
            return None;
        }
        let (request, _) = self.pending?;
        self.pending = None;
        let node = self.node.get();
        let expected = request.address();
        let response = match Response::decode(frame) {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        let found = match response {
            Response::Uploaded(a, _) | Response::Downloaded(a) | Response::Abort(a, _) => a,
        };
        if found != expected {
            return Some(Err(SdoError::Mismatch {
                node,
                expected,
                found,
            }));
        }
        Some(match (request, response) {
            (_, Response::Abort(address, code)) => Err(SdoError::Aborted {
                node,
                address,
                code,
            }),
            (Request::Upload(_), Response::Uploaded(a, v)) => Ok(Done::Uploaded(a, v)),
            (Request::Download(..), Response::Downloaded(a)) => Ok(Done::Downloaded(a)),
            (Request::Upload(_), found) => Err(SdoError::Kind {
                node,
                address: expected,
                expected: "upload",
                found,
            }),
            (_, found) => Err(SdoError::Kind {
                node,
                address: expected,
                expected: "download",
                found,
            }),
        })
    }

    /// At `now`: if the pending transfer has timed out, ends it and returns the error and the
    /// abort frame to send.
    pub fn poll(&mut self, now: Duration) -> Option<(SdoError, Frame)> {
        let (request, since) = self.pending?;
        if now.saturating_sub(since) <= self.timeout {
            return None;
        }
        self.pending = None;
        let address = request.address();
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
        // A segmented upload response (e = 0) and an unknown scs.
        for cs in [0x41u8, 0x00, 0xA0, 0xE0] {
            let f = Frame::new(0x585, &[cs, 0x40, 0x60, 0, 0, 0, 0, 0]).unwrap();
            assert!(
                matches!(Response::decode(&f), Err(SdoError::Command { .. })),
                "{cs:#x}"
            );
        }
        // A segmented download initiate (e = 0) is not accepted by the server side.
        let f = Frame::new(0x605, &[0x21, 0x40, 0x60, 0, 8, 0, 0, 0]).unwrap();
        assert!(matches!(Request::decode(&f), Err(SdoError::Command { .. })));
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
        assert_eq!(c.on_frame(&other), None);
        let abort = Response::Abort(a, AbortCode(0x0606_0000)).frame(node());
        let err = c.on_frame(&abort).unwrap().unwrap_err();
        assert!(err.to_string().contains("hardware error"), "{err}");
        c.start(Request::Upload(a), ms(0)).unwrap();
        let wrong = Response::Uploaded(addr(0x6064, 0), Value::u32(1)).frame(node());
        assert!(matches!(
            c.on_frame(&wrong),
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
