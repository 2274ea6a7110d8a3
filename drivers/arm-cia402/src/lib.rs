//! The flexible arm's two drives over CANopen CiA 402 as graph processes: the pure driver core
//! (`driver`: actuator commands to torque set points with the driver's own watchdog, bring-up
//! and recovery, feedback to the arm's measurement z = [q_m; q̈]) and the bus a process opens
//! (`transport`: SocketCAN by interface name, or the datagram bus between processes).

/// One line to stderr in one write (lines of the graph's processes share the launcher's stderr
/// and must not interleave mid-line).
#[macro_export]
macro_rules! say {
    ($($a:tt)*) => {{
        use std::io::Write as _;
        let _ = std::io::stderr().write_all(format!("{}\n", format_args!($($a)*)).as_bytes());
    }};
}

pub mod driver;
pub mod transport;
