//! The classical CAN data frame that CANopen uses (CiA 301 §7.2, ISO 11898-1): an 11-bit
//! identifier and 0 to 8 data bytes. Extended (29-bit) and remote frames are not CANopen's.

use thiserror::Error;

/// The largest 11-bit identifier.
pub const MAX_ID: u16 = 0x7FF;

/// Why bytes or an identifier do not make a frame.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// The identifier does not fit in 11 bits.
    #[error("can id: expected an 11-bit identifier (0..=0x7FF), found {0:#x}")]
    Id(u32),
    /// More than 8 data bytes.
    #[error("can frame: expected at most 8 data bytes, found {0}")]
    Length(usize),
}

/// One CAN data frame with an 11-bit identifier.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

impl Frame {
    /// A frame from an identifier and up to 8 bytes.
    pub fn new(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        if id > MAX_ID as u32 {
            return Err(FrameError::Id(id));
        }
        if data.len() > 8 {
            return Err(FrameError::Length(data.len()));
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Ok(Self {
            id: id as u16,
            len: data.len() as u8,
            data: d,
        })
    }

    /// The 11-bit identifier (the COB-ID).
    pub fn id(&self) -> u16 {
        self.id
    }

    /// The data bytes (length 0 to 8).
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }
}

impl std::fmt::Debug for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:03X}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// The function codes of CiA 301's predefined connection set (§7.3.3): COB-ID = code + node id.
pub mod cob {
    /// NMT node control (master to all), id 0x000.
    pub const NMT: u16 = 0x000;
    /// SYNC, id 0x080.
    pub const SYNC: u16 = 0x080;
    /// EMCY base (0x080 + node).
    pub const EMCY: u16 = 0x080;
    /// TPDO1..4 bases (device to master).
    pub const TPDO: [u16; 4] = [0x180, 0x280, 0x380, 0x480];
    /// RPDO1..4 bases (master to device).
    pub const RPDO: [u16; 4] = [0x200, 0x300, 0x400, 0x500];
    /// SDO server to client (response) base.
    pub const SDO_TX: u16 = 0x580;
    /// SDO client to server (request) base.
    pub const SDO_RX: u16 = 0x600;
    /// NMT error control (heartbeat, boot-up) base.
    pub const HEARTBEAT: u16 = 0x700;
}

/// A CANopen node id (1..=127, CiA 301 §7.3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// A node id, if in 1..=127.
    pub fn new(id: u8) -> Option<Self> {
        (1..=127).contains(&id).then_some(Self(id))
    }

    /// The raw id.
    pub fn get(self) -> u8 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_hold_eleven_bits_and_eight_bytes() {
        let f = Frame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!((f.id(), f.data()), (0x7FF, &[1u8, 2, 3][..]));
        assert_eq!(Frame::new(0x800, &[]), Err(FrameError::Id(0x800)));
        assert_eq!(Frame::new(1, &[0; 9]), Err(FrameError::Length(9)));
        assert_eq!(
            format!("{:?}", Frame::new(0x605, &[0x40, 0x41]).unwrap()),
            "605#4041"
        );
    }

    #[test]
    fn node_ids_are_one_to_127() {
        assert!(NodeId::new(0).is_none() && NodeId::new(128).is_none());
        assert_eq!(NodeId::new(127).map(NodeId::get), Some(127));
    }
}
