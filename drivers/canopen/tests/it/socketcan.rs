//! The SocketCAN transport. On a kernel with the vcan module and an interface `vcan0`
//! (`ip link add dev vcan0 type vcan && ip link set vcan0 up`) it carries frames between two
//! sockets and runs the master's bring-up against the simulated drive; where there is no
//! vcan0 the test says plainly that it skipped. Opening a missing interface is an error that
//! names it, everywhere.

use std::time::{Duration, Instant};

use stack_canopen::bus::{Bus, BusError};
use stack_canopen::cia402::State;
use stack_canopen::drive::{AxisConfig, SimDrive};
use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::master::{AxisSetup, Master, Timing};
use stack_canopen::plant::Motors;
use stack_canopen::socketcan::SocketCanBus;

#[test]
fn a_missing_interface_is_an_error_naming_it() {
    for name in ["nosuchcan7", "", "a-name-far-too-long-for-ifnamsiz"] {
        match SocketCanBus::open(name) {
            Err(e @ BusError::Open { .. }) => {
                let s = e.to_string();
                assert!(
                    s.starts_with(&format!("can interface {name}: expected to open it")),
                    "{s}"
                );
            }
            Err(e) => panic!("{name:?}: expected an open error, found {e}"),
            Ok(_) => panic!("{name:?}: opened an interface that should not exist"),
        }
    }
}

#[test]
fn frames_and_a_drive_bring_up_over_vcan0_where_the_kernel_has_it() {
    let (mut a, mut b) = match (SocketCanBus::open("vcan0"), SocketCanBus::open("vcan0")) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!(
                "SKIPPED: no vcan0 on this machine ({e}); create it with `ip link add dev vcan0 type vcan && ip link set vcan0 up`"
            );
            return;
        }
    };
    let f = Frame::new(0x601, &[0x40, 0x41, 0x60, 0, 0, 0, 0, 0]).unwrap();
    a.send(&f).unwrap();
    assert_eq!(b.recv(Duration::from_secs(1)).unwrap(), Some(f));
    assert_eq!(
        a.recv(Duration::ZERO).unwrap(),
        None,
        "the sender does not hear itself"
    );
    // Master on socket a, simulated drive on socket b, 1 ms ticks on the wall clock.
    let node = NodeId::new(1).unwrap();
    let mut drive = SimDrive::new(Motors::new(1, 0.01, 0.001), vec![AxisConfig::new(node)]);
    let setup = AxisSetup {
        node,
        counts_per_rad: AxisConfig::new(node).counts_per_rad,
        torque_limit: 1.0,
        link_acceleration: false,
    };
    let start = Instant::now();
    let mut m = Master::new(vec![setup], Timing::default(), Duration::ZERO);
    while !m.all_running() && start.elapsed() < Duration::from_secs(10) {
        let now = start.elapsed();
        m.step_on(&mut a, now).unwrap();
        std::thread::sleep(Duration::from_micros(200));
        drive.step_on(&mut b, now, 0.001).unwrap();
        std::thread::sleep(Duration::from_micros(800));
    }
    assert!(m.all_running(), "{:?}", m.phase(0));
    assert_eq!(drive.state(0), Some(State::OperationEnabled));
}
