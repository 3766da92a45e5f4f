//! The small pieces of Linux the loops need: an absolute-deadline periodic timer (`timerfd` on
//! `CLOCK_MONOTONIC` with `TFD_TIMER_ABSTIME`, so the send grid never drifts and missed periods are
//! counted, not replayed), a `ppoll` over a few descriptors, and best-effort real-time setup.

use std::io;
use std::os::fd::RawFd;

/// A periodic timer on an absolute `CLOCK_MONOTONIC` grid.
#[derive(Debug)]
pub struct PeriodicTimer {
    fd: RawFd,
    period_ns: u64,
}

fn timespec(ns: u64) -> libc::timespec {
    libc::timespec { tv_sec: (ns / 1_000_000_000) as libc::time_t, tv_nsec: (ns % 1_000_000_000) as _ }
}

impl PeriodicTimer {
    /// Starts a timer whose first expiry is at `first_ns` (monotonic) and then every `period_ns`.
    pub fn new(first_ns: u64, period_ns: u64) -> io::Result<Self> {
        // SAFETY: plain syscalls on values we own; the fd is closed in Drop.
        let fd =
            unsafe { libc::timerfd_create(libc::CLOCK_MONOTONIC, libc::TFD_NONBLOCK | libc::TFD_CLOEXEC) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        let timer = Self { fd, period_ns };
        let spec = libc::itimerspec { it_interval: timespec(period_ns), it_value: timespec(first_ns.max(1)) };
        // SAFETY: fd is a timerfd we created; spec lives for the call.
        let rc = unsafe { libc::timerfd_settime(fd, libc::TFD_TIMER_ABSTIME, &spec, std::ptr::null_mut()) };
        if rc < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(timer)
    }

    /// The descriptor, for [`poll`].
    pub fn fd(&self) -> RawFd {
        self.fd
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Takes the number of expiries since the last call (0 when none; more than 1 means overrun).
    pub fn take_expirations(&self) -> u64 {
        let mut n = 0u64;
        // SAFETY: reading 8 bytes into a u64 we own from our timerfd.
        let rc = unsafe { libc::read(self.fd, (&mut n as *mut u64).cast(), 8) };
        if rc == 8 { n } else { 0 }
    }
}

impl Drop for PeriodicTimer {
    fn drop(&mut self) {
        // SAFETY: we own the fd.
        unsafe { libc::close(self.fd) };
    }
}

/// Waits until one of `fds` is readable or `timeout_ns` passes (`None` = no timeout). Returns the
/// readiness per descriptor; all false on timeout or when a signal interrupted the wait.
pub fn poll<const N: usize>(fds: [RawFd; N], timeout_ns: Option<u64>) -> [bool; N] {
    let mut pfds = fds.map(|fd| libc::pollfd { fd, events: libc::POLLIN, revents: 0 });
    let ts = timeout_ns.map(timespec);
    let ts_ptr = ts.as_ref().map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: pfds and ts outlive the call; a null sigmask keeps the current mask.
    let rc = unsafe { libc::ppoll(pfds.as_mut_ptr(), N as libc::nfds_t, ts_ptr, std::ptr::null()) };
    if rc <= 0 {
        return [false; N];
    }
    pfds.map(|p| p.revents & (libc::POLLIN | libc::POLLERR | libc::POLLHUP) != 0)
}

pub use obqac_ipc::rt_thread::demote_this_thread;

/// Registers SIGTERM and SIGINT to set the returned flag (iceoryx2's own handling is disabled by
/// `obqac_ipc::create_node`).
pub fn termination_flag() -> io::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, flag.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, flag.clone())?;
    Ok(flag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timer_fires_on_an_absolute_grid_and_counts_missed_periods() {
        let start = obqac_ipc::mono_ns();
        let t = PeriodicTimer::new(start + 1_000_000, 1_000_000).unwrap();
        assert_eq!(poll([t.fd()], Some(500_000_000)), [true]);
        assert!(obqac_ipc::mono_ns() >= start + 1_000_000);
        assert!(t.take_expirations() >= 1);
        // Asleep on purpose, not waiting for anything: the periods missed meanwhile must be counted.
        std::thread::sleep(std::time::Duration::from_millis(5));
        assert!(t.take_expirations() >= 4, "periods missed while asleep are counted");
        assert_eq!(t.take_expirations(), 0);
    }

    #[test]
    fn a_demoted_thread_runs_under_sched_other() {
        let policy = std::thread::spawn(|| {
            // SCHED_BATCH is allowed without privileges: start from something that is not OTHER.
            let param = libc::sched_param { sched_priority: 0 };
            // SAFETY: changes only this test thread's policy.
            assert_eq!(unsafe { libc::sched_setscheduler(0, libc::SCHED_BATCH, &param) }, 0);
            // SAFETY: reads this thread's policy.
            assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_BATCH);
            demote_this_thread().unwrap();
            // SAFETY: as above.
            unsafe { libc::sched_getscheduler(0) }
        })
        .join()
        .unwrap();
        assert_eq!(policy, libc::SCHED_OTHER);
    }

    #[test]
    fn poll_times_out_with_nothing_ready() {
        let t = PeriodicTimer::new(obqac_ipc::mono_ns() + 10_000_000_000, 1_000_000_000).unwrap();
        assert_eq!(poll([t.fd()], Some(1_000_000)), [false]);
    }
}
