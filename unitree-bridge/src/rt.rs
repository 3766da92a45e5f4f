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

/// Best-effort real-time setup: 1 ns timer slack (the 50 us default would show up as send jitter),
/// and optionally `mlockall`, CPU pinning and `SCHED_FIFO`. Each step that fails is returned as a
/// warning; the process keeps running without it (ros2_control does the same).
pub fn setup_realtime(lock_memory: bool, cpu: Option<usize>, fifo_priority: Option<i32>) -> Vec<String> {
    let mut warnings = Vec::new();
    // SAFETY: prctl/mlockall/sched_* only change this process's settings.
    unsafe {
        if libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) != 0 {
            warnings.push(format!("PR_SET_TIMERSLACK: {}", io::Error::last_os_error()));
        }
        if lock_memory && libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            warnings.push(format!("mlockall: {}", io::Error::last_os_error()));
        }
        if let Some(cpu) = cpu {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                warnings.push(format!("pin to cpu {cpu}: {}", io::Error::last_os_error()));
            }
        }
        if let Some(prio) = fifo_priority {
            let param = libc::sched_param { sched_priority: prio };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                warnings.push(format!("SCHED_FIFO {prio}: {}", io::Error::last_os_error()));
            }
        }
    }
    warnings
}

/// Moves the calling thread back to `SCHED_OTHER` (priority 0). A thread inherits the scheduling
/// policy of the thread that spawned it, so a helper thread spawned by a `SCHED_FIFO` loop would
/// otherwise compete with that loop at real-time priority. Lowering is always permitted; the CPU
/// affinity is left as it is.
pub fn demote_this_thread() -> io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; param lives for the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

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
