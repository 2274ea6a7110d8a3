//! The SocketCAN transport (Linux `PF_CAN` raw sockets through the `socketcan` crate): open an
//! interface by name (`can0`, `vcan0`), send and receive classical frames. Frames with an
//! extended id, remote frames and error frames are not CANopen's and come back as
//! [`BusError::NotCanOpen`], never a panic.

use std::io::ErrorKind;
use std::time::Duration;

use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Id, Socket, StandardId};

use crate::bus::{Bus, BusError};
use crate::frame::Frame;

/// A raw CAN socket bound to one interface.
pub struct SocketCanBus {
    socket: CanSocket,
    interface: String,
}

impl SocketCanBus {
    /// Opens `interface` (it must exist and be up: `ip link set can0 up type can bitrate
    /// 1000000`, or a `vcan` device).
    pub fn open(interface: &str) -> Result<Self, BusError> {
        let open_err = |reason: String| BusError::Open {
            interface: interface.to_string(),
            reason,
        };
        let socket = CanSocket::open(interface).map_err(|e| open_err(e.to_string()))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| open_err(e.to_string()))?;
        Ok(Self {
            socket,
            interface: interface.to_string(),
        })
    }

    /// The interface name.
    pub fn interface(&self) -> &str {
        &self.interface
    }

    fn io(&self, what: &'static str, e: std::io::Error) -> BusError {
        BusError::Io {
            interface: self.interface.clone(),
            what,
            reason: e.to_string(),
        }
    }

    fn convert(&self, f: CanFrame) -> Result<Frame, BusError> {
        let not = |found: String| BusError::NotCanOpen {
            interface: self.interface.clone(),
            found,
        };
        match f {
            CanFrame::Data(d) => match d.id() {
                Id::Standard(id) => {
                    Frame::new(id.as_raw() as u32, d.data()).map_err(|e| not(e.to_string()))
                }
                Id::Extended(id) => Err(not(format!("extended id {:#x}", id.as_raw()))),
            },
            CanFrame::Remote(r) => Err(not(format!("a remote frame, id {:?}", r.id()))),
            CanFrame::Error(e) => Err(not(format!("an error frame ({e:?})"))),
        }
    }
}

impl Bus for SocketCanBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let id = StandardId::new(frame.id()).ok_or_else(|| BusError::Io {
            interface: self.interface.clone(),
            what: "send",
            reason: format!("id {:#x} is not 11 bits", frame.id()),
        })?;
        let f = CanFrame::new(id, frame.data()).ok_or_else(|| BusError::Io {
            interface: self.interface.clone(),
            what: "send",
            reason: format!("{} data bytes do not make a frame", frame.data().len()),
        })?;
        self.socket
            .write_frame_insist(&f)
            .map_err(|e| self.io("send", e))
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let got = if timeout.is_zero() {
            self.socket.read_frame()
        } else {
            self.socket.read_frame_timeout(timeout)
        };
        match got {
            Ok(f) => self.convert(f).map(Some),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => Ok(None),
            Err(e) => Err(self.io("receive", e)),
        }
    }
}
