//! CANopen for the flexible arm's servo drives: the CiA 301 codec (frames, NMT and heartbeat,
//! expedited SDO with abort codes, PDO mapping) and the CiA 402 drive profile's state machine
//! as a pure core, a master that brings drives to Operation enabled and streams torque, a
//! simulated CiA 402 drive, and the transports: an in-process loopback bus and SocketCAN.
//!
//! References: CiA 301 v4.2 (application layer and communication profile), CiA 402 / IEC
//! 61800-7-201 (drive profile); the Python `canopen` package (tools/reference/, pinned) is the
//! independent cross-check of the state tables and the SDO bytes in `tests/it/reference.rs`.

pub mod bus;
pub mod cia402;
pub mod datagram;
pub mod drive;
pub mod frame;
pub mod master;
pub mod nmt;
pub mod pdo;
pub mod plant;
pub mod sdo;
pub mod socketcan;
