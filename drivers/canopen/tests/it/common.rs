//! A loopback bus with one simulated drive and the helpers the tests share: ticks of 1 ms on
//! a simulated clock, a raw SDO client over the bus, and reaching a CiA 402 state by commands.
#![allow(dead_code)]

use std::time::Duration;

use stack_canopen::bus::{Bus, Endpoint, LoopbackBus};
use stack_canopen::cia402::{QuickStopOption, State};
use stack_canopen::drive::{AxisConfig, SimDrive};
use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::master::Master;
use stack_canopen::pdo;
use stack_canopen::plant::Motors;
use stack_canopen::sdo::{Done, Request, SdoClient, SdoError, Value};

pub const DT: Duration = Duration::from_millis(1);

pub fn node(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}

pub struct Rig {
    pub bus: LoopbackBus,
    pub master_end: Endpoint,
    pub drive_end: Endpoint,
    pub drive: SimDrive<Motors>,
    pub now: Duration,
}

impl Rig {
    /// One axis, node 1, on a motor of 0.01 kg m², with `cfg` adjusted by the caller.
    pub fn new(adjust: impl FnOnce(&mut AxisConfig)) -> Self {
        let mut cfg = AxisConfig::new(node(1));
        adjust(&mut cfg);
        Self::with(SimDrive::new(Motors::new(1, 0.01, 0.001), vec![cfg]))
    }

    pub fn with(drive: SimDrive<Motors>) -> Self {
        let bus = LoopbackBus::new();
        let (master_end, drive_end) = (bus.endpoint(), bus.endpoint());
        Self {
            bus,
            master_end,
            drive_end,
            drive,
            now: Duration::ZERO,
        }
    }

    /// Frames the master side received this tick, after the drive stepped.
    pub fn tick(&mut self, sent: &[Frame]) -> Vec<Frame> {
        for f in sent {
            self.master_end.send(f).unwrap();
        }
        self.drive
            .step_on(&mut self.drive_end, self.now, DT.as_secs_f64())
            .unwrap();
        self.now += DT;
        let mut got = Vec::new();
        while let Some(f) = self.master_end.recv(Duration::ZERO).unwrap() {
            got.push(f);
        }
        got
    }

    /// Runs the master with the drive for `ticks` ms or until `done` says so; returns the
    /// ticks used.
    pub fn run(
        &mut self,
        m: &mut Master,
        ticks: u32,
        mut done: impl FnMut(&Master, &SimDrive<Motors>) -> bool,
    ) -> Option<u32> {
        for i in 0..ticks {
            m.step_on(&mut self.master_end, self.now).unwrap();
            self.drive
                .step_on(&mut self.drive_end, self.now, DT.as_secs_f64())
                .unwrap();
            self.now += DT;
            if done(m, &self.drive) {
                return Some(i + 1);
            }
        }
        None
    }

    /// One SDO transfer to node 1 over the bus, with a 50 ms timeout.
    pub fn sdo(&mut self, request: Request) -> Result<Done, SdoError> {
        let mut c = SdoClient::new(node(1), Duration::from_millis(50));
        let f = c.start(request, self.now).unwrap();
        self.sdo_with(&mut c, f)
    }

    /// A download of `data` to node 1 (segmented for more than 4 bytes).
    pub fn download(
        &mut self,
        a: stack_canopen::sdo::Address,
        data: &[u8],
    ) -> Result<Done, SdoError> {
        let mut c = SdoClient::new(node(1), Duration::from_millis(50));
        let f = c.start_download(a, data, self.now)?;
        self.sdo_with(&mut c, f)
    }

    /// Runs the transfer `c` started with `first` to its end, a segment per tick.
    pub fn sdo_with(&mut self, c: &mut SdoClient, first: Frame) -> Result<Done, SdoError> {
        let mut inbox = self.tick(&[first]);
        for _ in 0..200 {
            for f in &inbox {
                if let Some(r) = c.on_frame(f, self.now) {
                    if let Some(abort) = c.take_outgoing() {
                        self.tick(&[abort]);
                    }
                    return r;
                }
            }
            if let Some((e, abort)) = c.poll(self.now) {
                self.tick(&[abort]);
                return Err(e);
            }
            let next: Vec<Frame> = c.take_outgoing().into_iter().collect();
            inbox = self.tick(&next);
        }
        panic!("sdo client neither finished nor timed out");
    }

    pub fn write(&mut self, a: stack_canopen::sdo::Address, v: Value) -> Result<(), SdoError> {
        self.sdo(Request::Download(a, v)).map(|_| ())
    }

    pub fn controlword(&mut self, cw: u16) {
        self.write(pdo::CONTROLWORD, Value::u16(cw)).unwrap();
    }

    pub fn statusword(&mut self) -> u16 {
        match self.sdo(Request::Upload(pdo::STATUSWORD)).unwrap() {
            Done::Uploaded(_, v) => v.as_u32() as u16,
            d => panic!("expected an upload, found {d:?}"),
        }
    }

    pub fn state(&mut self) -> Option<State> {
        let sw = self.statusword();
        State::from_statusword(sw)
    }

    /// Drives the node into `target` by controlwords over SDO (FAULT by an injected fault).
    pub fn reach(&mut self, target: State) {
        self.tick(&[]);
        self.tick(&[]);
        assert_eq!(self.state(), Some(State::SwitchOnDisabled));
        let path: &[u16] = match target {
            State::SwitchOnDisabled => &[],
            State::ReadyToSwitchOn => &[0x06],
            State::SwitchedOn => &[0x06, 0x07],
            State::OperationEnabled => &[0x06, 0x07, 0x0F],
            State::QuickStopActive => &[0x06, 0x07, 0x0F, 0x02],
            State::Fault => &[],
            s => panic!("cannot reach {s:?} by command"),
        };
        for &cw in path {
            self.controlword(cw);
        }
        if target == State::Fault {
            self.drive.inject(0).unwrap().fault = true;
            for _ in 0..5 {
                self.tick(&[]);
            }
        }
        assert_eq!(self.state(), Some(target), "reaching {target:?}");
    }
}

/// A rig whose drive keeps quick stop active (option code 6) when `stay`, without RPDO timeout
/// (the raw tests command by SDO, not by RPDO).
pub fn raw_rig(stay: bool) -> Rig {
    Rig::new(|c| {
        c.rpdo_timeout = None;
        if stay {
            c.quick_stop = QuickStopOption::Stay;
        }
    })
}
