//! Time as the core sees it: passed in by the caller, never read from the system. The daemon hands
//! the controllers its monotonic clock, the simulator whatever clock measures its compute times,
//! and a test a [`ManualClock`] it moves by hand, so a controller's time-dependent decisions (the
//! NMPC's wall-time cap) are deterministic under test. Also the calendar of a day count, for the
//! callers that name a date (recording files, the GPS driver's dates).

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

/// The proleptic Gregorian date `(year, month, day)` of a count of days since 1970-01-01
/// (Howard Hinnant's `civil_from_days`).
pub const fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y, m as u32, d as u32)
}

/// Days since 1970-01-01 of the proleptic Gregorian date `year-month-day`: the inverse of
/// [`civil_from_days`] (Hinnant's `days_from_civil`).
pub const fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let (m, d) = (month as i64, day as i64);
    let y = if m <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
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

    #[test]
    fn calendar_dates_of_known_days_and_back() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(19_675), (2023, 11, 14));
        assert_eq!(civil_from_days(days_from_civil(2020, 2, 28) + 1), (2020, 2, 29));
        assert_eq!(civil_from_days(days_from_civil(2100, 2, 28) + 1), (2100, 3, 1), "no leap day in 2100");
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        for days in (-800_000..800_000).step_by(97) {
            let (y, m, d) = civil_from_days(days);
            assert!((1..=12).contains(&m) && (1..=31).contains(&d), "{days}");
            assert_eq!(days_from_civil(y, m, d), days);
        }
    }
}
