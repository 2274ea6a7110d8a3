//! A serial port as the driver uses it: raw 8N1 at a baud rate through termios, non-blocking,
//! read with a timeout through poll(2). A pseudo-terminal (the simulated drive) takes the same
//! calls; its baud setting is accepted and ignored by the kernel.

use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};

/// Why the port is unusable; the message names the port.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{port}: {what}: {reason}")]
pub struct PortError {
    /// The device path.
    pub port: String,
    /// What failed.
    pub what: &'static str,
    /// The OS reason.
    pub reason: String,
}

/// An open serial port.
#[derive(Debug)]
pub struct SerialPort {
    fd: OwnedFd,
    path: String,
}

fn baud_constant(baud: u32) -> Option<libc::speed_t> {
    Some(match baud {
        1200 => libc::B1200,
        2400 => libc::B2400,
        4800 => libc::B4800,
        9600 => libc::B9600,
        19200 => libc::B19200,
        38400 => libc::B38400,
        57600 => libc::B57600,
        115200 => libc::B115200,
        230400 => libc::B230400,
        460800 => libc::B460800,
        500000 => libc::B500000,
        921600 => libc::B921600,
        1000000 => libc::B1000000,
        2000000 => libc::B2000000,
        3000000 => libc::B3000000,
        4000000 => libc::B4000000,
        _ => return None,
    })
}

/// Sets `fd` raw (no echo, no line editing, no CR/NL translation), 8N1 at `baud` when given.
pub fn make_raw(fd: i32, baud: Option<u32>) -> Result<(), std::io::Error> {
    // SAFETY: termios is plain data; tcgetattr fills it for a valid fd.
    let mut t: libc::termios = unsafe { std::mem::zeroed() };
    // SAFETY: fd is open for the duration of the call.
    if unsafe { libc::tcgetattr(fd, &mut t) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: cfmakeraw only edits the struct.
    unsafe { libc::cfmakeraw(&mut t) };
    t.c_cflag |= libc::CLOCAL | libc::CREAD;
    if let Some(b) = baud {
        let Some(speed) = baud_constant(b) else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("no termios speed for {b} baud"),
            ));
        };
        // SAFETY: edits the struct only.
        unsafe {
            libc::cfsetispeed(&mut t, speed);
            libc::cfsetospeed(&mut t, speed);
        }
    }
    // SAFETY: fd is open; t was filled by tcgetattr.
    if unsafe { libc::tcsetattr(fd, libc::TCSANOW, &t) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

impl SerialPort {
    /// Opens `path` (following a symlink) raw at `baud`.
    pub fn open(path: &str, baud: u32) -> Result<Self, PortError> {
        let err = |what, reason: String| PortError {
            port: path.to_string(),
            what,
            reason,
        };
        let c = CString::new(path).map_err(|_| err("open", "a NUL byte in the path".into()))?;
        // SAFETY: c is a valid C string; the flags ask for no controlling terminal.
        let fd = unsafe {
            libc::open(
                c.as_ptr(),
                libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC,
            )
        };
        if fd < 0 {
            return Err(err("open", std::io::Error::last_os_error().to_string()));
        }
        // SAFETY: fd was just opened and is owned by nothing else.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        make_raw(fd.as_raw_fd(), Some(baud)).map_err(|e| err("termios", e.to_string()))?;
        Ok(Self {
            fd,
            path: path.to_string(),
        })
    }

    /// The device path.
    pub fn path(&self) -> &str {
        &self.path
    }

    fn error(&self, what: &'static str) -> PortError {
        PortError {
            port: self.path.clone(),
            what,
            reason: std::io::Error::last_os_error().to_string(),
        }
    }

    /// Writes all of `bytes` (waiting up to `timeout_ms` for room).
    pub fn write_all(&mut self, bytes: &[u8], timeout_ms: i32) -> Result<(), PortError> {
        let mut off = 0;
        while off < bytes.len() {
            // SAFETY: the slice is valid for its length; fd is open.
            let n = unsafe {
                libc::write(
                    self.fd.as_raw_fd(),
                    bytes[off..].as_ptr().cast(),
                    bytes.len() - off,
                )
            };
            if n > 0 {
                off += n as usize;
                continue;
            }
            let e = std::io::Error::last_os_error();
            if n < 0 && e.kind() == std::io::ErrorKind::WouldBlock {
                if !self.poll(libc::POLLOUT, timeout_ms)? {
                    return Err(PortError {
                        port: self.path.clone(),
                        what: "write",
                        reason: "timed out".into(),
                    });
                }
                continue;
            }
            if n < 0 && e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(self.error("write"));
        }
        Ok(())
    }

    /// Waits up to `timeout_ms` for `events`; true when ready. A hang-up is an error.
    fn poll(&self, events: i16, timeout_ms: i32) -> Result<bool, PortError> {
        let mut p = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        let n = unsafe { libc::poll(&mut p, 1, timeout_ms.max(0)) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            return if e.kind() == std::io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(self.error("poll"))
            };
        }
        if p.revents & (libc::POLLERR | libc::POLLNVAL) != 0
            || (p.revents & libc::POLLHUP != 0 && p.revents & libc::POLLIN == 0)
        {
            return Err(PortError {
                port: self.path.clone(),
                what: "poll",
                reason: "the port hung up".into(),
            });
        }
        Ok(n > 0 && p.revents & events != 0)
    }

    /// Reads what arrives within `timeout_ms` (0: only what is there); empty on a timeout.
    pub fn read(&mut self, buf: &mut [u8], timeout_ms: i32) -> Result<usize, PortError> {
        if !self.poll(libc::POLLIN, timeout_ms)? {
            return Ok(0);
        }
        // SAFETY: buf is valid for its length; fd is open.
        let n = unsafe { libc::read(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n > 0 {
            return Ok(n as usize);
        }
        let e = std::io::Error::last_os_error();
        if n < 0
            && matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
            )
        {
            return Ok(0);
        }
        Err(PortError {
            port: self.path.clone(),
            what: "read",
            reason: if n == 0 {
                "end of file (the port hung up)".into()
            } else {
                e.to_string()
            },
        })
    }
}
