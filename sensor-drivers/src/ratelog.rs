//! Rate limiting for per-frame log messages: a noisy link must not turn the log into the
//! bottleneck, but the first problem and a count of the rest are always visible.

/// Allows one message per `period_ns`, counting the ones it suppressed in between.
#[derive(Debug, Clone)]
pub struct RateLimit {
    period_ns: u64,
    last_ns: Option<u64>,
    suppressed: u64,
}

impl RateLimit {
    /// One message per `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self { period_ns, last_ns: None, suppressed: 0 }
    }

    /// `Some(suppressed_since_last)` when a message may be logged at `now_ns`.
    pub fn allow(&mut self, now_ns: u64) -> Option<u64> {
        match self.last_ns {
            Some(t) if now_ns.saturating_sub(t) < self.period_ns => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last_ns = Some(now_ns);
                Some(core::mem::take(&mut self.suppressed))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_per_period_with_count() {
        let mut r = RateLimit::new(1000);
        assert_eq!(r.allow(0), Some(0));
        assert_eq!(r.allow(10), None);
        assert_eq!(r.allow(20), None);
        assert_eq!(r.allow(1000), Some(2));
    }
}
