//! Time as the core sees it: passed in by the caller, never read from the system. The daemon hands
//! the controllers its monotonic clock, the simulator whatever clock measures its compute times,
//! and a test a [`ManualClock`] it moves by hand, so a controller's time-dependent decisions (the
//! NMPC's wall-time cap) are deterministic under test.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// A monotonic clock: `now` never decreases. The epoch is the implementer's.
pub trait Clock: Sync {
    /// The time since the clock's epoch.
    fn now(&self) -> Duration;
}

/// A clock that moves only when told to, and optionally by a fixed step at every reading (a
/// controller that reads it in a loop then sees time pass as fast as the test wants).
#[derive(Debug, Default)]
pub struct ManualClock {
    now_ns: AtomicU64,
    step_ns: AtomicU64,
}

impl ManualClock {
    /// Starts at 0; readings do not advance it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts at 0; every reading returns the current time and then advances it by `step`.
    pub fn stepping(step: Duration) -> Self {
        let c = Self::default();
        c.step_ns.store(step.as_nanos() as u64, Ordering::Relaxed);
        c
    }

    /// Moves the clock forward by `d`.
    pub fn advance(&self, d: Duration) {
        self.now_ns.fetch_add(d.as_nanos() as u64, Ordering::Relaxed);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        let step = self.step_ns.load(Ordering::Relaxed);
        Duration::from_nanos(self.now_ns.fetch_add(step, Ordering::Relaxed))
    }
}

/// A clock that never moves: for callers with no time budget to enforce (a closed-form
/// controller ignores time; an NMPC under it never runs out of time, as with an unbounded cap).
#[derive(Debug, Default, Clone, Copy)]
pub struct FrozenClock;

impl Clock for FrozenClock {
    fn now(&self) -> Duration {
        Duration::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stepping_clock_advances_per_reading_and_by_hand() {
        let c = ManualClock::stepping(Duration::from_millis(2));
        assert_eq!(c.now(), Duration::ZERO);
        assert_eq!(c.now(), Duration::from_millis(2));
        c.advance(Duration::from_millis(10));
        assert_eq!(c.now(), Duration::from_millis(14));
        assert_eq!(FrozenClock.now(), FrozenClock.now());
    }
}
