//! A virtual CAN bus between processes of one machine without a kernel CAN module: every
//! endpoint binds a Unix datagram socket in one directory, and a frame sent is written to
//! every other socket in it (a broadcast medium, like CAN; not the sender itself, like
//! SocketCAN's default). A frame is 16 bytes in SocketCAN's `struct can_frame` layout: the id
//! (u32, little endian), the length, 3 pad bytes, 8 data bytes. A socket file nobody has bound
//! any more (a peer that died) refuses the write and is removed. Peers are listed from the
//! directory every [`PEER_REFRESH`], and a sender not yet listed is added when its first frame
//! arrives.

use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use crate::bus::{Bus, BusError};
use crate::frame::Frame;

/// How often the list of peers is read from the directory again.
pub const PEER_REFRESH: Duration = Duration::from_millis(50);

/// Wire size of one frame.
pub const WIRE: usize = 16;

static SEQ: AtomicU32 = AtomicU32::new(0);

/// One endpoint of a directory bus.
pub struct DatagramBus {
    socket: UnixDatagram,
    dir: PathBuf,
    own: PathBuf,
    peers: Vec<PathBuf>,
    refreshed: Option<Instant>,
}

/// Encodes a frame in the 16-byte wire layout.
pub fn encode(f: &Frame) -> [u8; WIRE] {
    let mut b = [0u8; WIRE];
    b[..4].copy_from_slice(&(f.id() as u32).to_le_bytes());
    b[4] = f.data().len() as u8;
    b[8..8 + f.data().len()].copy_from_slice(f.data());
    b
}

/// A datagram that is not one CAN frame in the wire layout; the message says what was found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Not 16 bytes.
    #[error("a datagram of {0} bytes (expected {WIRE})")]
    Size(usize),
    /// A data length over 8.
    #[error("a frame of length {0}")]
    Length(usize),
    /// The id or data do not make a frame.
    #[error(transparent)]
    Frame(#[from] crate::frame::FrameError),
}

/// Decodes the 16-byte wire layout; anything else is an error naming what was found.
pub fn decode(b: &[u8]) -> Result<Frame, DecodeError> {
    if b.len() != WIRE {
        return Err(DecodeError::Size(b.len()));
    }
    let id = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let len = b[4] as usize;
    if len > 8 {
        return Err(DecodeError::Length(len));
    }
    Ok(Frame::new(id, &b[8..8 + len])?)
}

impl DatagramBus {
    /// Joins the bus in `dir` (created, mode 0700, if missing).
    pub fn open(dir: &Path) -> Result<Self, BusError> {
        let err = |reason: String| BusError::Open {
            interface: dir.display().to_string(),
            reason,
        };
        std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        let _ = std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700));
        let name = format!(
            "{}.{}.sock",
            std::process::id(),
            SEQ.fetch_add(1, Ordering::Relaxed)
        );
        let own = dir.join(name);
        let _ = std::fs::remove_file(&own);
        let socket =
            UnixDatagram::bind(&own).map_err(|e| err(format!("{}: {e}", own.display())))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| err(e.to_string()))?;
        Ok(Self {
            socket,
            dir: dir.to_path_buf(),
            own,
            peers: Vec::new(),
            refreshed: None,
        })
    }

    fn refresh(&mut self) {
        if self.refreshed.is_some_and(|t| t.elapsed() < PEER_REFRESH) {
            return;
        }
        self.refreshed = Some(Instant::now());
        self.peers = std::fs::read_dir(&self.dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "sock") && *p != self.own)
                    .collect()
            })
            .unwrap_or_default();
    }

    fn io(&self, what: &'static str, e: std::io::Error) -> BusError {
        BusError::Io {
            interface: self.dir.display().to_string(),
            what,
            reason: e.to_string(),
        }
    }
}

impl Drop for DatagramBus {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.own);
    }
}

impl Bus for DatagramBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.refresh();
        let bytes = encode(frame);
        let mut gone = Vec::new();
        for (i, p) in self.peers.iter().enumerate() {
            match self.socket.send_to(&bytes, p) {
                Ok(_) => {}
                // Nobody bound there any more (a dead peer) or it vanished: drop it.
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::NotFound
                    ) =>
                {
                    gone.push(i);
                }
                // A full receive queue (a peer that does not read): the frame is lost for it,
                // as on a CAN controller whose FIFO overflows.
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(e) => return Err(self.io("send", e)),
            }
        }
        for i in gone.into_iter().rev() {
            let p = self.peers.remove(i);
            if let Err(e) = std::fs::remove_file(&p)
                && e.kind() != std::io::ErrorKind::NotFound
            {
                eprintln!(
                    "can bus {}: cannot remove {}: {e}",
                    self.dir.display(),
                    p.display()
                );
            }
        }
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 64];
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    // A sender this endpoint has not listed yet (it joined after the last
                    // refresh) is a peer from now on: its requests are answered at once.
                    if let Some(p) = from.as_pathname()
                        && !self.peers.iter().any(|q| q == p)
                        && p != self.own
                    {
                        self.peers.push(p.to_path_buf());
                    }
                    return decode(&buf[..n])
                        .map(Some)
                        .map_err(|e| BusError::NotCanOpen {
                            interface: self.dir.display().to_string(),
                            found: e.to_string(),
                        });
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    let now = Instant::now();
                    if now >= deadline {
                        return Ok(None);
                    }
                    std::thread::sleep((deadline - now).min(Duration::from_micros(100)));
                }
                Err(e) => return Err(self.io("receive", e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("stack-canopen-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn frames_reach_every_other_endpoint_and_bad_datagrams_are_errors() {
        let d = dir("dgram");
        let mut a = DatagramBus::open(&d).unwrap();
        let mut b = DatagramBus::open(&d).unwrap();
        let mut c = DatagramBus::open(&d).unwrap();
        let f = Frame::new(0x701, &[0x05]).unwrap();
        a.send(&f).unwrap();
        assert_eq!(b.recv(Duration::from_millis(100)).unwrap(), Some(f));
        assert_eq!(c.recv(Duration::from_millis(100)).unwrap(), Some(f));
        assert_eq!(a.recv(Duration::ZERO).unwrap(), None);
        // A stray datagram of the wrong size, and one with a length of 9: errors, no panic.
        let stray = UnixDatagram::unbound().unwrap();
        stray.send_to(&[1, 2, 3], &b.own).unwrap();
        assert!(matches!(
            b.recv(Duration::from_millis(100)),
            Err(BusError::NotCanOpen { .. })
        ));
        let mut bad = encode(&f);
        bad[4] = 9;
        stray.send_to(&bad, &b.own).unwrap();
        let e = b.recv(Duration::from_millis(100)).unwrap_err().to_string();
        assert!(e.contains("length 9"), "{e}");
        // A dead peer's socket file (bound, then closed) is removed at the next send; the
        // live peers still receive.
        let dead = d.join("dead.sock");
        drop(UnixDatagram::bind(&dead).unwrap());
        assert!(dead.exists());
        std::thread::sleep(PEER_REFRESH);
        a.send(&f).unwrap();
        assert!(!dead.exists());
        assert_eq!(b.recv(Duration::from_millis(100)).unwrap(), Some(f));
        assert_eq!(c.recv(Duration::from_millis(100)).unwrap(), Some(f));
        drop((a, b, c));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_peer_that_joins_later_is_heard_and_answered_at_once() {
        let d = dir("late");
        let mut a = DatagramBus::open(&d).unwrap();
        let f = Frame::new(0x080, &[]).unwrap();
        a.send(&f).unwrap(); // lists the directory now: no peer yet
        let mut b = DatagramBus::open(&d).unwrap();
        b.send(&f).unwrap();
        assert_eq!(a.recv(Duration::from_millis(100)).unwrap(), Some(f));
        // Within PEER_REFRESH of a's last listing, a still reaches b: learnt from its frame.
        a.send(&f).unwrap();
        assert_eq!(b.recv(Duration::from_millis(100)).unwrap(), Some(f));
        drop((a, b));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_wire_layout_is_socketcans_can_frame() {
        let f = Frame::new(0x181, &[1, 2, 3]).unwrap();
        assert_eq!(
            encode(&f),
            [0x81, 0x01, 0, 0, 3, 0, 0, 0, 1, 2, 3, 0, 0, 0, 0, 0]
        );
        assert_eq!(decode(&encode(&f)), Ok(f));
        assert!(decode(&[0xFF, 0x0F, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]).is_err());
    }
}
