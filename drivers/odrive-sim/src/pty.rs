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

fn os(what: &str) -> String {
    format!("{what}: {}", std::io::Error::last_os_error())
}

impl Pty {
    /// Opens a pty and points `link` at its slave (replacing an earlier symlink; refusing to
    /// replace anything else).
    pub fn open(link: &Path) -> Result<Self, String> {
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
        let c = std::ffi::CString::new(name.clone()).map_err(|_| "pty name".to_string())?;
        // SAFETY: c is a valid path.
        let s = unsafe { libc::open(c.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC) };
        if s < 0 {
            return Err(os(&format!("open {name}")));
        }
        // SAFETY: s was just opened.
        let slave = unsafe { OwnedFd::from_raw_fd(s) };
        stack_odrive::port::make_raw(slave.as_raw_fd(), None)
            .map_err(|e| format!("termios on {name}: {e}"))?;
        // SAFETY: F_SETFL on the master we own.
        unsafe {
            let fl = libc::fcntl(m, libc::F_GETFL);
            libc::fcntl(m, libc::F_SETFL, fl | libc::O_NONBLOCK);
        }
        match std::fs::symlink_metadata(link) {
            Ok(md) if md.file_type().is_symlink() => {
                std::fs::remove_file(link).map_err(|e| format!("{}: {e}", link.display()))?
            }
            Ok(_) => {
                return Err(format!(
                    "{}: exists and is not a symlink (odrive.port); refusing to replace it",
                    link.display()
                ));
            }
            Err(_) => {}
        }
        std::os::unix::fs::symlink(&name, link)
            .map_err(|e| format!("{}: cannot link to {name}: {e}", link.display()))?;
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
