//! The flexible arm's two drives over CANopen CiA 402 as graph processes: the pure driver core
//! (`driver`: actuator commands to torque set points with the driver's own watchdog, bring-up
//! and recovery, feedback to the arm's measurement z = [q_m; q̈]) and the bus a process opens
//! (`transport`: SocketCAN by interface name, or the datagram bus between processes).

pub mod driver;
pub mod transport;
