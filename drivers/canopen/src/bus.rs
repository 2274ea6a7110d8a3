//! The transport a CANopen node or master talks through, and an in-process loopback bus:
//! every frame one endpoint sends is received by every other endpoint (as on a CAN bus, and as
//! SocketCAN delivers it to the other sockets of an interface), never by the sender itself.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use thiserror::Error;

use crate::frame::Frame;

/// A transport failure, naming the interface.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum BusError {
    /// The interface could not be opened.
    #[error("can interface {interface}: expected to open it, found {reason}")]
    Open { interface: String, reason: String },
    /// Sending or receiving failed.
    #[error("can interface {interface}: {what} failed: {reason}")]
    Io {
        interface: String,
        what: &'static str,
        reason: String,
    },
    /// A received frame that is not a CANopen frame (extended id, remote, error frame).
    #[error("can interface {interface}: expected a data frame with an 11-bit id, found {found}")]
    NotCanOpen { interface: String, found: String },
}

/// A CAN transport: send a frame, receive the next one.
pub trait Bus {
    /// Sends one frame.
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;
    /// The next received frame, waiting at most `timeout` (zero: do not wait); `Ok(None)` if
    /// none arrived.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError>;
}

/// What [`drain`] read: the frames, and the errors met between them.
#[derive(Debug, Default)]
pub struct Drained {
    /// The frames received, oldest first.
    pub frames: Vec<Frame>,
    /// The receive errors met (a foreign frame, a failing read), in order.
    pub errors: Vec<BusError>,
}

/// Everything `bus` has received now, without waiting: reads until it reports nothing, or
/// `max_reads` reads at most, so neither a flood of frames nor an error that repeats on every
/// read holds the caller's loop (the next call goes on).
pub fn drain(bus: &mut (impl Bus + ?Sized), max_reads: usize) -> Drained {
    let mut out = Drained::default();
    for _ in 0..max_reads {
        match bus.recv(Duration::ZERO) {
            Ok(Some(f)) => out.frames.push(f),
            Ok(None) => break,
            Err(e) => out.errors.push(e),
        }
    }
    out
}

#[derive(Default)]
struct Shared {
    queues: Vec<VecDeque<Frame>>,
    sent: u64,
}

/// An in-process bus; [`LoopbackBus::endpoint`] attaches a node or a master.
#[derive(Clone, Default)]
pub struct LoopbackBus {
    shared: Arc<(Mutex<Shared>, Condvar)>,
}

/// One attachment to a [`LoopbackBus`].
pub struct Endpoint {
    bus: LoopbackBus,
    index: usize,
}

/// Frames queued per endpoint before the oldest is dropped (a real controller's receive FIFO
/// overflows too).
pub const QUEUE_LIMIT: usize = 4096;

impl LoopbackBus {
    /// An empty bus.
    pub fn new() -> Self {
        Self::default()
    }

    /// Attaches a new endpoint; it receives the frames sent after this call.
    pub fn endpoint(&self) -> Endpoint {
        let mut s = self.shared.0.lock().unwrap_or_else(|p| p.into_inner());
        s.queues.push(VecDeque::new());
        Endpoint {
            bus: self.clone(),
            index: s.queues.len() - 1,
        }
    }

    /// Frames sent on the bus so far.
    pub fn frames_sent(&self) -> u64 {
        self.shared.0.lock().unwrap_or_else(|p| p.into_inner()).sent
    }
}

impl Bus for Endpoint {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let (lock, cv) = &*self.bus.shared;
        let mut s = lock.lock().unwrap_or_else(|p| p.into_inner());
        s.sent += 1;
        for (i, q) in s.queues.iter_mut().enumerate() {
            if i != self.index {
                if q.len() >= QUEUE_LIMIT {
                    q.pop_front();
                }
                q.push_back(*frame);
            }
        }
        cv.notify_all();
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let (lock, cv) = &*self.bus.shared;
        let mut s = lock.lock().unwrap_or_else(|p| p.into_inner());
        if s.queues[self.index].is_empty() && !timeout.is_zero() {
            s = cv
                .wait_timeout_while(s, timeout, |s| s.queues[self.index].is_empty())
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        Ok(s.queues[self.index].pop_front())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_other_endpoint_receives_and_the_sender_does_not() {
        let bus = LoopbackBus::new();
        let (mut a, mut b, mut c) = (bus.endpoint(), bus.endpoint(), bus.endpoint());
        let f = Frame::new(0x181, &[1, 2]).unwrap();
        a.send(&f).unwrap();
        assert_eq!(b.recv(Duration::ZERO).unwrap(), Some(f));
        assert_eq!(c.recv(Duration::ZERO).unwrap(), Some(f));
        assert_eq!(a.recv(Duration::ZERO).unwrap(), None);
        assert_eq!(b.recv(Duration::from_millis(5)).unwrap(), None);
        assert_eq!(bus.frames_sent(), 1);
    }

    /// A bus that fails every read after `frames` good ones.
    struct Failing {
        frames: usize,
    }

    impl Bus for Failing {
        fn send(&mut self, _: &Frame) -> Result<(), BusError> {
            Ok(())
        }
        fn recv(&mut self, _: Duration) -> Result<Option<Frame>, BusError> {
            if self.frames == 0 {
                return Err(BusError::Io {
                    interface: "test".into(),
                    what: "read",
                    reason: "down".into(),
                });
            }
            self.frames -= 1;
            Ok(Some(Frame::new(0x181, &[1]).unwrap()))
        }
    }

    #[test]
    fn draining_ends_on_an_empty_bus_and_on_an_error_that_repeats() {
        let bus = LoopbackBus::new();
        let (mut a, mut b) = (bus.endpoint(), bus.endpoint());
        for i in 0..3u8 {
            a.send(&Frame::new(0x181, &[i]).unwrap()).unwrap();
        }
        let d = drain(&mut b, 100);
        assert_eq!((d.frames.len(), d.errors.len()), (3, 0));
        assert_eq!(d.frames[2].data(), &[2]);
        // A read that fails for ever does not hold the caller: the reads are bounded.
        let d = drain(&mut Failing { frames: 2 }, 50);
        assert_eq!((d.frames.len(), d.errors.len()), (2, 48));
    }
}
