//! The reopen schedule of a serial driver: after a failure (the port could not be opened, or it
//! was lost) the next attempt waits `reopen_min_s`, doubling after each further failure up to
//! `reopen_max_s`; a successful open starts again at `reopen_min_s`.
//!
//! Pure: the time is passed in (monotonic nanoseconds), nothing here reads a clock, sleeps or
//! touches a port. [`crate::serial::SerialLink`] owns the I/O.

#![forbid(unsafe_code)]

use crate::config::Backoff;

/// When the next open attempt is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReopenSchedule {
    min_ns: u64,
    max_ns: u64,
    /// The wait after the next failure.
    delay_ns: u64,
    /// No attempt before this time (0: at once).
    next_try_ns: u64,
}

fn ns(s: f64) -> u64 {
    // Validated configs give 0.01..60 s; anything else saturates (NaN: 0).
    (s * 1e9) as u64
}

impl ReopenSchedule {
    /// A schedule whose first attempt is due at once.
    pub fn new(backoff: Backoff) -> Self {
        let (min_ns, max_ns) = (ns(backoff.min_s), ns(backoff.max_s));
        Self { min_ns, max_ns: max_ns.max(min_ns), delay_ns: min_ns, next_try_ns: 0 }
    }

    /// True when an open attempt may be made at `now_ns`.
    pub fn due(&self, now_ns: u64) -> bool {
        now_ns >= self.next_try_ns
    }

    /// When the next attempt is due (monotonic ns).
    pub fn next_try_ns(&self) -> u64 {
        self.next_try_ns
    }

    /// Nanoseconds from `now_ns` until the next attempt (0 when due).
    pub fn wait_ns(&self, now_ns: u64) -> u64 {
        self.next_try_ns.saturating_sub(now_ns)
    }

    /// An attempt failed, or the open port was lost, at `now_ns`: the next attempt waits the
    /// current delay, and the delay after that doubles (up to the maximum). Returns the wait.
    pub fn failed(&mut self, now_ns: u64) -> u64 {
        let wait = self.delay_ns;
        self.next_try_ns = now_ns.saturating_add(wait);
        self.delay_ns = self.delay_ns.saturating_mul(2).min(self.max_ns);
        wait
    }

    /// The port opened: the next failure waits the minimum again.
    pub fn opened(&mut self) {
        self.delay_ns = self.min_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn schedule(min_s: f64, max_s: f64) -> ReopenSchedule {
        ReopenSchedule::new(Backoff { min_s, max_s })
    }

    #[test]
    fn the_first_attempt_is_due_at_once() {
        let s = schedule(0.1, 2.0);
        assert!(s.due(0));
        assert_eq!(s.wait_ns(0), 0);
    }

    #[test]
    fn waits_double_from_the_minimum_up_to_the_maximum() {
        let mut s = schedule(0.05, 0.3);
        let mut now = 1_000 * MS;
        let mut waits = vec![];
        for _ in 0..6 {
            let w = s.failed(now);
            assert!(!s.due(now) && !s.due(now + w - 1) && s.due(now + w), "due exactly after {w} ns");
            assert_eq!(s.next_try_ns(), now + w);
            waits.push(w / MS);
            now += w;
        }
        assert_eq!(waits, [50, 100, 200, 300, 300, 300]);
    }

    #[test]
    fn an_open_port_starts_the_schedule_again_at_the_minimum() {
        let mut s = schedule(0.1, 2.0);
        for t in 0..5 {
            s.failed(t * 3_000 * MS);
        }
        s.opened();
        // The port is lost: the first reopen waits the minimum, then doubles again.
        assert_eq!(s.failed(20_000 * MS), 100 * MS);
        assert_eq!(s.failed(20_100 * MS), 200 * MS);
        assert_eq!(s.wait_ns(20_150 * MS), 150 * MS);
    }

    #[test]
    fn equal_minimum_and_maximum_give_a_fixed_period() {
        let mut s = schedule(0.2, 0.2);
        assert!((0..4).all(|i| s.failed(i) == 200 * MS));
    }
}
