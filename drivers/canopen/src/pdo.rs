//! CiA 301 PDO mapping (§7.4.8: mapping parameter 0x1600/0x1A00 + n, each entry a u32
//! `index << 16 | sub << 8 | bit length`; communication parameter 0x1400/0x1800 + n with the
//! COB-ID in sub 1, bit 31 = PDO not valid, and the transmission type in sub 2), and the drive
//! profile's mapping this stack uses: RPDO1 = controlword 0x6040 + target torque 0x6071,
//! TPDO1 = statusword 0x6041 + position actual value 0x6064, TPDO2 = velocity actual value
//! 0x606C (the three TPDO objects are 80 bits, more than one 8-byte PDO holds).
//!
//! Only byte-aligned entries of 8, 16 or 32 bits are supported.

use thiserror::Error;

use crate::frame::{Frame, NodeId, cob};
use crate::sdo::{Address, Request, Value, addr};

/// Controlword (UNSIGNED16).
pub const CONTROLWORD: Address = addr(0x6040, 0);
/// Statusword (UNSIGNED16).
pub const STATUSWORD: Address = addr(0x6041, 0);
/// Modes of operation (INTEGER8).
pub const MODES_OF_OPERATION: Address = addr(0x6060, 0);
/// Modes of operation display (INTEGER8).
pub const MODES_OF_OPERATION_DISPLAY: Address = addr(0x6061, 0);
/// Position actual value (INTEGER32, increments).
pub const POSITION_ACTUAL: Address = addr(0x6064, 0);
/// Velocity actual value (INTEGER32, increments/s).
pub const VELOCITY_ACTUAL: Address = addr(0x606C, 0);
/// Target torque (INTEGER16, per mille of the rated torque 0x6076).
pub const TARGET_TORQUE: Address = addr(0x6071, 0);
/// Motor rated torque (UNSIGNED32, mN m).
pub const RATED_TORQUE: Address = addr(0x6076, 0);
/// Following error window (UNSIGNED32, increments).
pub const FOLLOWING_ERROR_WINDOW: Address = addr(0x6065, 0);
/// Error code (UNSIGNED16).
pub const ERROR_CODE: Address = addr(0x603F, 0);
/// Producer heartbeat time (UNSIGNED16, ms).
pub const PRODUCER_HEARTBEAT: Address = addr(0x1017, 0);
/// Manufacturer device name (CiA 301 0x1008, VISIBLE_STRING, optional).
pub const DEVICE_NAME: Address = addr(0x1008, 0);
/// Link acceleration (manufacturer-specific, INTEGER32, µrad/s²): the load-side accelerometer
/// of seed 001's arm, z = [q_m; q̈], read by the drive's analog input.
pub const LINK_ACCELERATION: Address = addr(0x2100, 0);
/// Cyclic synchronous torque mode (CiA 402 mode 10).
pub const MODE_CST: i8 = 10;

/// One mapped object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    /// The object.
    pub object: Address,
    /// Its length in bits (8, 16 or 32).
    pub bits: u8,
}

impl Entry {
    /// The mapping parameter's u32 for this entry.
    pub fn encode(self) -> u32 {
        (self.object.index as u32) << 16 | (self.object.sub as u32) << 8 | self.bits as u32
    }

    /// The entry of a mapping parameter's u32.
    pub fn decode(v: u32) -> Result<Self, PdoError> {
        let bits = (v & 0xFF) as u8;
        if !matches!(bits, 8 | 16 | 32) {
            return Err(PdoError::Bits(bits));
        }
        Ok(Entry {
            object: addr((v >> 16) as u16, (v >> 8) as u8),
            bits,
        })
    }
}

/// A bad mapping or a PDO frame that does not fit its mapping.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PdoError {
    /// An entry's length is not 8, 16 or 32 bits.
    #[error("pdo mapping: expected an entry of 8, 16 or 32 bits, found {0} bits")]
    Bits(u8),
    /// The entries exceed 64 bits.
    #[error("pdo mapping: expected at most 64 bits, found {0}")]
    TooLong(u32),
    /// A PDO frame whose length differs from its mapping's.
    #[error("pdo {id:#05x}: expected {expected} data bytes for its mapping, found {found}")]
    Length {
        id: u16,
        expected: usize,
        found: usize,
    },
}

/// A PDO's mapping: the objects in frame order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mapping {
    entries: Vec<Entry>,
}

impl Mapping {
    /// A mapping, if its entries are 8/16/32 bits and at most 64 bits in all.
    pub fn new(entries: Vec<Entry>) -> Result<Self, PdoError> {
        let mut total = 0u32;
        for e in &entries {
            Entry::decode(e.encode())?;
            total += e.bits as u32;
        }
        if total > 64 {
            return Err(PdoError::TooLong(total));
        }
        Ok(Self { entries })
    }

    /// The entries.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The frame length in bytes.
    pub fn len(&self) -> usize {
        self.entries.iter().map(|e| e.bits as usize / 8).sum()
    }

    /// True for an empty mapping.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Packs one value per entry (each truncated to its entry's length) into a frame.
    pub fn pack(&self, id: u16, values: &[u32]) -> Frame {
        let mut data = Vec::with_capacity(8);
        for (e, v) in self.entries.iter().zip(values) {
            data.extend_from_slice(&v.to_le_bytes()[..e.bits as usize / 8]);
        }
        Frame::new(id as u32, &data).expect("a mapping holds at most 8 bytes")
    }

    /// Unpacks a frame into one value per entry (zero-extended).
    pub fn unpack(&self, frame: &Frame) -> Result<Vec<(Address, Value)>, PdoError> {
        let d = frame.data();
        if d.len() != self.len() {
            return Err(PdoError::Length {
                id: frame.id(),
                expected: self.len(),
                found: d.len(),
            });
        }
        let mut at = 0;
        let mut out = Vec::with_capacity(self.entries.len());
        for e in &self.entries {
            let n = e.bits as usize / 8;
            out.push((e.object, Value::new(&d[at..at + n]).expect("1..=4 bytes")));
            at += n;
        }
        Ok(out)
    }
}

/// Receive or transmit (seen from the drive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// RPDO: master to drive.
    Receive,
    /// TPDO: drive to master.
    Transmit,
}

/// One configured PDO: which (1..=4), direction, mapping and transmission type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pdo {
    /// RPDO or TPDO.
    pub direction: Direction,
    /// PDO number 1..=4 (predefined connection set COB-IDs).
    pub number: u8,
    /// The mapping.
    pub mapping: Mapping,
    /// Transmission type: 1 = on every SYNC, 0xFF = event driven (applied on receipt).
    pub transmission: u8,
}

impl Pdo {
    /// The COB-ID in the predefined connection set.
    pub fn cob_id(&self, node: NodeId) -> u16 {
        let i = (self.number.clamp(1, 4) - 1) as usize;
        let base = match self.direction {
            Direction::Receive => cob::RPDO[i],
            Direction::Transmit => cob::TPDO[i],
        };
        base + node.get() as u16
    }

    fn parameter_indices(&self) -> (u16, u16) {
        let n = (self.number.clamp(1, 4) - 1) as u16;
        match self.direction {
            Direction::Receive => (0x1400 + n, 0x1600 + n),
            Direction::Transmit => (0x1800 + n, 0x1A00 + n),
        }
    }

    /// The SDO downloads that configure this PDO on `node` (CiA 301 §7.5.2.35's procedure):
    /// invalidate the PDO, clear the mapping, write the entries, set their number, the
    /// transmission type, and validate the COB-ID.
    pub fn configuration(&self, node: NodeId) -> Vec<Request> {
        let (comm, map) = self.parameter_indices();
        let cob = self.cob_id(node) as u32;
        let mut r = vec![
            Request::Download(addr(comm, 1), Value::u32(cob | 0x8000_0000)),
            Request::Download(addr(map, 0), Value::u8(0)),
        ];
        for (i, e) in self.mapping.entries().iter().enumerate() {
            r.push(Request::Download(
                addr(map, i as u8 + 1),
                Value::u32(e.encode()),
            ));
        }
        r.push(Request::Download(
            addr(map, 0),
            Value::u8(self.mapping.entries().len() as u8),
        ));
        r.push(Request::Download(
            addr(comm, 2),
            Value::u8(self.transmission),
        ));
        r.push(Request::Download(addr(comm, 1), Value::u32(cob)));
        r
    }
}

/// The drive-profile PDOs this stack configures and expects.
pub fn drive_profile() -> [Pdo; 3] {
    drive_profile_with(false)
}

/// The drive-profile PDOs, with the link acceleration 0x2100 after the velocity in TPDO2 when
/// `link_acceleration` (the flexible arm's drives).
pub fn drive_profile_with(link_acceleration: bool) -> [Pdo; 3] {
    let e = |object, bits| Entry { object, bits };
    let m = |v| Mapping::new(v).expect("the profile mapping fits");
    [
        Pdo {
            direction: Direction::Receive,
            number: 1,
            mapping: m(vec![e(CONTROLWORD, 16), e(TARGET_TORQUE, 16)]),
            transmission: 0xFF,
        },
        Pdo {
            direction: Direction::Transmit,
            number: 1,
            mapping: m(vec![e(STATUSWORD, 16), e(POSITION_ACTUAL, 32)]),
            transmission: 1,
        },
        Pdo {
            direction: Direction::Transmit,
            number: 2,
            mapping: m(if link_acceleration {
                vec![e(VELOCITY_ACTUAL, 32), e(LINK_ACCELERATION, 32)]
            } else {
                vec![e(VELOCITY_ACTUAL, 32)]
            }),
            transmission: 1,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_encode_as_index_sub_bits() {
        let e = Entry {
            object: CONTROLWORD,
            bits: 16,
        };
        assert_eq!(e.encode(), 0x6040_0010);
        assert_eq!(Entry::decode(0x6064_0020).unwrap().object, POSITION_ACTUAL);
        assert_eq!(Entry::decode(0x6064_0011), Err(PdoError::Bits(17)));
    }

    #[test]
    fn the_three_tpdo_objects_do_not_fit_one_pdo() {
        let e = |object, bits| Entry { object, bits };
        let all = vec![
            e(STATUSWORD, 16),
            e(POSITION_ACTUAL, 32),
            e(VELOCITY_ACTUAL, 32),
        ];
        assert_eq!(Mapping::new(all), Err(PdoError::TooLong(80)));
    }

    #[test]
    fn pack_and_unpack_round_trip_and_wrong_lengths_are_errors() {
        let [rpdo, tpdo1, _] = drive_profile();
        let node = NodeId::new(3).unwrap();
        assert_eq!((rpdo.cob_id(node), tpdo1.cob_id(node)), (0x203, 0x183));
        let f = rpdo.mapping.pack(0x203, &[0x000F, (-250i16) as u16 as u32]);
        assert_eq!(f.data(), &[0x0F, 0x00, 0x06, 0xFF]);
        let v = rpdo.mapping.unpack(&f).unwrap();
        assert_eq!(v[1], (TARGET_TORQUE, Value::u16((-250i16) as u16)));
        let short = Frame::new(0x203, &[0x0F, 0x00, 0x06]).unwrap();
        assert!(matches!(
            rpdo.mapping.unpack(&short),
            Err(PdoError::Length {
                expected: 4,
                found: 3,
                ..
            })
        ));
    }

    #[test]
    fn the_configuration_invalidates_first_and_validates_last() {
        let [rpdo, ..] = drive_profile();
        let r = rpdo.configuration(NodeId::new(1).unwrap());
        assert_eq!(
            r.first(),
            Some(&Request::Download(addr(0x1400, 1), Value::u32(0x8000_0201)))
        );
        assert_eq!(
            r.last(),
            Some(&Request::Download(addr(0x1400, 1), Value::u32(0x201)))
        );
        assert!(r.contains(&Request::Download(addr(0x1600, 2), Value::u32(0x6071_0010))));
        assert!(r.contains(&Request::Download(addr(0x1600, 0), Value::u8(2))));
    }
}
