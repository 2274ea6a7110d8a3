//! The simulated drive's end of the serial line: a pseudo-terminal master, its slave set raw, and
//! a symlink at the configured port path so the driver's `odrive.port` stays the same across a
//! simulated disconnect (which closes the pty and opens a new one).

use std::ffi::CStr;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

/// An open pseudo-terminal with its link.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    // Held open so the master never reads EIO while no driver has the port open.
    _slave: OwnedFd,
    /// The slave device (`/dev/pts/N`).
    pub slave_path: PathBuf,
    link: PathBuf,
}

/// A pty that cannot be opened or linked; the message names the call or the path.
#[derive(Debug, thiserror::Error)]
pub enum PtyError {
    /// A libc call failed (`what`: the call, with its device).
    #[error("{what}: {source}")]
    Os {
        /// The call.
        what: String,
        /// The OS reason.
        source: std::io::Error,
    },
    /// The device name has a NUL byte.
    #[error("pty name")]
    Name,
    /// The port path exists and is not a symlink.
    #[error("{0}: exists and is not a symlink (odrive.port); refusing to replace it")]
    NotALink(String),
    /// The old link cannot be removed or the new one made (`what`: path and action).
    #[error("{what}: {source}")]
    Link {
        /// The path, and what was tried.
        what: String,
        /// The OS reason.
        source: std::io::Error,
    },
}

/// The last OS error of call `what`.
fn os(what: &str) -> PtyError {
    PtyError::Os {
        what: what.to_string(),
        source: std::io::Error::last_os_error(),
    }
}

impl Pty {
    /// Opens a pty and points `link` at its slave (replacing an earlier symlink; refusing to
    /// replace anything else).
    pub fn open(link: &Path) -> Result<Self, PtyError> {
        // SAFETY: plain libc calls on a fresh fd, checked one by one.
        let m = unsafe { libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC) };
        if m < 0 {
            return Err(os("posix_openpt"));
        }
        // SAFETY: m was just opened.
        let master = unsafe { OwnedFd::from_raw_fd(m) };
        // SAFETY: master is a pty master.
        if unsafe { libc::grantpt(m) } != 0 || unsafe { libc::unlockpt(m) } != 0 {
            return Err(os("grantpt/unlockpt"));
        }
        let mut buf = [0 as libc::c_char; 128];
        // SAFETY: buf is valid for its length.
        if unsafe { libc::ptsname_r(m, buf.as_mut_ptr(), buf.len()) } != 0 {
            return Err(os("ptsname_r"));
        }
        // SAFETY: ptsname_r NUL-terminated it.
        let name = unsafe { CStr::from_ptr(buf.as_ptr()) }
            .to_string_lossy()
            .into_owned();
        let c = std::ffi::CString::new(name.clone()).map_err(|_| PtyError::Name)?;
        // SAFETY: c is a valid path.
        let s = unsafe { libc::open(c.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC) };
        if s < 0 {
            return Err(os(&format!("open {name}")));
        }
        // SAFETY: s was just opened.
        let slave = unsafe { OwnedFd::from_raw_fd(s) };
        stack_odrive::port::make_raw(slave.as_raw_fd(), None).map_err(|source| PtyError::Os {
            what: format!("termios on {name}"),
            source,
        })?;
        // SAFETY: F_SETFL on the master we own.
        unsafe {
            let fl = libc::fcntl(m, libc::F_GETFL);
            libc::fcntl(m, libc::F_SETFL, fl | libc::O_NONBLOCK);
        }
        match std::fs::symlink_metadata(link) {
            Ok(md) if md.file_type().is_symlink() => {
                std::fs::remove_file(link).map_err(|source| PtyError::Link {
                    what: link.display().to_string(),
                    source,
                })?
            }
            Ok(_) => {
                return Err(PtyError::NotALink(link.display().to_string()));
            }
            Err(_) => {}
        }
        std::os::unix::fs::symlink(&name, link).map_err(|source| PtyError::Link {
            what: format!("{}: cannot link to {name}", link.display()),
            source,
        })?;
        Ok(Self {
            master,
            _slave: slave,
            slave_path: PathBuf::from(name),
            link: link.to_path_buf(),
        })
    }

    /// Reads what is there (non-blocking); None when nothing is.
    pub fn read(&mut self, buf: &mut [u8]) -> Option<usize> {
        // SAFETY: buf valid for its length; fd open.
        let n = unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        (n > 0).then_some(n as usize)
    }

    /// Writes as much of `bytes` as fits; returns how much.
    pub fn write(&mut self, bytes: &[u8]) -> usize {
        // SAFETY: bytes valid for its length; fd open.
        let n = unsafe { libc::write(self.master.as_raw_fd(), bytes.as_ptr().cast(), bytes.len()) };
        n.max(0) as usize
    }
}

impl Drop for Pty {
    fn drop(&mut self) {
        // The link goes with the pty, only if it still points at ours.
        if std::fs::read_link(&self.link).ok().as_deref() == Some(self.slave_path.as_path()) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}
