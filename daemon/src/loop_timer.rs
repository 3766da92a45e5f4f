//! The loop's clock: an absolute time grid on `CLOCK_MONOTONIC` slept on with `clock_nanosleep`
//! and `TIMER_ABSTIME` (relative sleeps drift), skipping missed slots while keeping the phase
//! (the ros2_control overrun policy). Also the real-time set-up of the loop thread.

/// An absolute grid `t0 + n * period`.
#[derive(Debug, Clone, Copy)]
pub struct LoopTimer {
    period_ns: u64,
    next_ns: u64,
}

/// Sleeps until the absolute monotonic time `t_ns`; a signal (EINTR) only makes it sleep again.
pub fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as _,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut())
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

impl LoopTimer {
    /// A grid whose first slot is `first_ns`.
    pub fn new(first_ns: u64, period_ns: u64) -> Self {
        Self { period_ns, next_ns: first_ns }
    }

    /// The intended start of the next cycle.
    pub fn next_ns(&self) -> u64 {
        self.next_ns
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Sleeps until the next slot and returns its intended time.
    pub fn wait(&self) -> u64 {
        sleep_until(self.next_ns);
        self.next_ns
    }

    /// Advances to the slot after the current one; if `now_ns` is already past it, skips the missed
    /// slots (keeping the phase) and returns how many were skipped.
    pub fn advance(&mut self, now_ns: u64) -> u64 {
        self.next_ns += self.period_ns;
        if now_ns <= self.next_ns {
            return 0;
        }
        let missed = (now_ns - self.next_ns).div_ceil(self.period_ns);
        self.next_ns += missed * self.period_ns;
        missed
    }
}

/// What the real-time set-up of the loop thread achieved (reported once, by the non-RT thread).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtSetup {
    /// Pinned to this core, or why not.
    pub pinned: Option<Result<usize, String>>,
    /// SCHED_FIFO at this priority, or why not.
    pub fifo: Option<Result<i32, String>>,
    /// mlockall succeeded, or why not.
    pub mlock: Result<(), String>,
}

fn errno_text(what: &str) -> String {
    let e = std::io::Error::last_os_error();
    let hint = match e.raw_os_error() {
        Some(libc::EPERM) => " (needs CAP_SYS_NICE / CAP_IPC_LOCK or LimitRTPRIO / LimitMEMLOCK)",
        Some(libc::ENOMEM) => " (RLIMIT_MEMLOCK too small)",
        _ => "",
    };
    format!("{what}: {e}{hint}")
}

/// Pins the calling thread, switches it to SCHED_FIFO and locks the process memory, each only when
/// configured and permitted. Call on the loop thread after all ports exist, before the loop.
pub fn setup_realtime(core: Option<usize>, priority: i32) -> RtSetup {
    let pinned = core.map(|id| {
        if core_affinity::set_for_current(core_affinity::CoreId { id }) {
            Ok(id)
        } else {
            Err(format!("cannot pin the loop thread to core {id} (not in the process's CPU mask?)"))
        }
    });
    let fifo = (priority > 0).then(|| {
        let param = libc::sched_param { sched_priority: priority };
        // SAFETY: plain syscall on the calling thread (pid 0) with a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            Ok(priority)
        } else {
            Err(errno_text("sched_setscheduler(SCHED_FIFO)"))
        }
    });
    // SAFETY: mlockall has no memory-safety preconditions.
    let mlock = if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(errno_text("mlockall"))
    };
    prefault_stack();
    RtSetup { pinned, fifo, mlock }
}

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 64 * 1024];
    for b in buf.iter_mut().step_by(4096) {
        // SAFETY: writing to our own stack buffer; volatile so the touch is not optimised away.
        unsafe { std::ptr::write_volatile(b, 1) };
    }
    std::hint::black_box(&buf);
}

/// Blocks SIGHUP, SIGTERM and SIGINT on the calling thread, so they are delivered to the non-RT
/// thread and never interrupt the loop's sleep.
pub fn block_signals_on_this_thread() {
    // SAFETY: sigset manipulation on a local set; pthread_sigmask on the calling thread.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGHUP, libc::SIGTERM, libc::SIGINT] {
            libc::sigaddset(&mut set, s);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::mono_ns;

    #[test]
    fn advance_keeps_the_phase_and_counts_skipped_slots() {
        let mut t = LoopTimer::new(1_000, 100);
        assert_eq!(t.advance(1_050), 0);
        assert_eq!(t.next_ns(), 1_100);
        // woke at 1_100, finished at 1_350: slots 1_200 and 1_300 are gone, next is 1_400
        assert_eq!(t.advance(1_350), 2);
        assert_eq!(t.next_ns(), 1_400);
        // finishing exactly on the next slot is not a miss
        assert_eq!(t.advance(1_500), 0);
        assert_eq!(t.next_ns(), 1_500);
        assert_eq!(t.advance(1_601), 1);
        assert_eq!(t.next_ns(), 1_700);
        assert_eq!((t.next_ns() - 1_000) % 100, 0);
    }

    #[test]
    fn sleeping_on_the_grid_does_not_drift() {
        let period = 2_000_000;
        let start = mono_ns() + period;
        let mut t = LoopTimer::new(start, period);
        let mut worst = 0;
        for _ in 0..20 {
            let slot = t.wait();
            let now = mono_ns();
            assert!(now >= slot);
            worst = worst.max(now - slot);
            t.advance(mono_ns());
        }
        // the grid keeps its phase whatever the lateness was (a very late wake-up skips slots, it
        // never shifts the grid)
        assert!(t.next_ns() >= start + 20 * period);
        assert_eq!((t.next_ns() - start) % period, 0, "the grid drifted");
        assert!(worst < 50 * period, "lateness {worst} ns");
    }
}
