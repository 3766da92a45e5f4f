//! Pseudo-terminals for the simulated sensors: the simulator writes into the master side, the
//! real driver opens the slave through a symlink as an ordinary serial port.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

/// One pseudo-terminal with a symlink to its slave. Dropping it closes both sides (the driver
/// sees a hang-up) and removes the link if it still points at this slave.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    // Held open so the pty exists even while no driver has it open (a real port does too).
    _slave: OwnedFd,
    slave_path: PathBuf,
    link: PathBuf,
}

fn cvt(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 { Err(io::Error::last_os_error()) } else { Ok(r) }
}

impl Pty {
    /// Opens a pty in raw mode (no echo, no line editing, no CR/LF translation) with a
    /// non-blocking master, and points `link` at its slave (replacing an old link atomically).
    pub fn create(link: &Path) -> io::Result<Self> {
        let (mut m, mut s) = (-1, -1);
        // SAFETY: openpty writes two fds into the ints we own; the name/termios/winsize
        // pointers may be null.
        cvt(unsafe {
            libc::openpty(&mut m, &mut s, core::ptr::null_mut(), core::ptr::null(), core::ptr::null())
        })?;
        // SAFETY: both fds were just returned by openpty and are owned by nobody else.
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: the buffer is 128 bytes and we pass its length.
        let r = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        if r != 0 {
            return Err(io::Error::from_raw_os_error(r));
        }
        // SAFETY: ttyname_r NUL-terminated the buffer on success.
        let slave_path =
            PathBuf::from(unsafe { CStr::from_ptr(name.as_ptr()) }.to_string_lossy().into_owned());
        for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
            // SAFETY: plain termios calls on fds we own.
            unsafe {
                let mut t: libc::termios = core::mem::zeroed();
                cvt(libc::tcgetattr(fd, &mut t))?;
                libc::cfmakeraw(&mut t);
                cvt(libc::tcsetattr(fd, libc::TCSANOW, &t))?;
            }
        }
        // SAFETY: fcntl on an fd we own.
        unsafe {
            let fl = cvt(libc::fcntl(master.as_raw_fd(), libc::F_GETFL))?;
            cvt(libc::fcntl(master.as_raw_fd(), libc::F_SETFL, fl | libc::O_NONBLOCK))?;
        }
        if let Some(dir) = link.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = link.with_extension(format!("tmp{}", std::process::id()));
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&slave_path, &tmp)?;
        std::fs::rename(&tmp, link)?;
        Ok(Self { master, _slave: slave, slave_path, link: link.to_path_buf() })
    }

    /// The slave device, e.g. `/dev/pts/7`.
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// Writes what fits without blocking; like a real serial line, bytes nobody reads are lost.
    /// Returns the bytes written.
    pub fn write(&self, bytes: &[u8]) -> io::Result<usize> {
        let mut done = 0;
        while done < bytes.len() {
            // SAFETY: writing from a slice we own to an fd we own.
            let n = unsafe {
                libc::write(self.master.as_raw_fd(), bytes[done..].as_ptr().cast(), bytes.len() - done)
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                match e.kind() {
                    io::ErrorKind::WouldBlock => break,
                    io::ErrorKind::Interrupted => continue,
                    _ => return Err(e),
                }
            }
            done += n as usize;
        }
        Ok(done)
    }

    /// Reads what the driver wrote (commands), without blocking; 0 when nothing is there.
    pub fn read(&self, buf: &mut [u8]) -> io::Result<usize> {
        // SAFETY: reading into a slice we own from an fd we own.
        let n = unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(0),
                _ => Err(e),
            };
        }
        Ok(n as usize)
    }
}

impl Drop for Pty {
    fn drop(&mut self) {
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.slave_path) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn bytes_written_arrive_on_the_linked_slave_unmodified() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("gps");
        let pty = Pty::create(&link).unwrap();
        let mut port = serialport::new(link.to_string_lossy(), 115200)
            .timeout(std::time::Duration::from_millis(500))
            .open_native()
            .unwrap();
        let data = b"$GPGGA,1\r\n\x00\xfa\x0a\x0d";
        assert_eq!(pty.write(data).unwrap(), data.len());
        let mut got = vec![0u8; data.len()];
        port.read_exact(&mut got).unwrap();
        assert_eq!(&got, data);
        drop(pty);
        assert!(!link.exists());
        let mut buf = [0u8; 8];
        // The driver sees the hang-up as an error or end of file, never as data.
        assert!(matches!(port.read(&mut buf), Err(_) | Ok(0)));
    }
}
