//! The loop's clock: an absolute time grid on `CLOCK_MONOTONIC` slept on with `clock_nanosleep`
//! and `TIMER_ABSTIME` (relative sleeps drift), skipping missed slots while keeping the phase
//! (the ros2_control overrun policy). Also the real-time set-up of the loop thread.

/// An absolute grid `t0 + n * period`.
#[derive(Debug, Clone, Copy)]
pub struct LoopTimer {
    period_ns: u64,
    next_ns: u64,
}

pub use obqac_ipc::rt_floor::sleep_until;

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

/// What the real-time set-up of the loop thread achieved (the stack's one set-up).
pub use obqac_ipc::rt_thread::RtSetup;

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

    /// What `wait` adds to `advance`'s arithmetic: it sleeps to the slot itself (never returns
    /// before it, the absolute `clock_nanosleep`), and returns the slot it slept to, the one the
    /// grid named, so the cycle is stamped with its grid instant and not with its wake-up time.
    #[test]
    fn wait_sleeps_to_the_named_slot_and_never_wakes_early() {
        let period = 2_000_000;
        let start = mono_ns() + period;
        let mut t = LoopTimer::new(start, period);
        for _ in 0..20 {
            let named = t.next_ns();
            let slot = t.wait();
            let woke = mono_ns();
            assert_eq!(slot, named, "wait returned another slot than the grid's next");
            assert!(woke >= slot, "woke {} ns before its slot", slot - woke);
            t.advance(mono_ns());
        }
    }
}
