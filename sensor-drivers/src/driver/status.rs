//! The driver's health and timing figures: the periodic [`DriverStatus`] sample and the
//! receive-to-publish latency statistics.

use obqac_ipc::{DriverKind, DriverStatus, NEVER, age_ns, mono_ns};

use crate::framing::RejectCounts;

/// Builds the periodic [`DriverStatus`] sample.
#[derive(Debug)]
pub struct StatusTracker {
    kind: DriverKind,
    period_ns: u64,
    last_publish_ns: u64,
    bytes_since: u64,
    seq: u64,
    /// Monotonic time of the newest valid sample (0 = never).
    pub last_valid_ns: u64,
    last_port_open: Option<bool>,
}

impl StatusTracker {
    /// A tracker publishing every `period_s`.
    pub fn new(kind: DriverKind, period_s: f64) -> Self {
        Self {
            kind,
            period_ns: (period_s * 1e9) as u64,
            last_publish_ns: mono_ns(),
            bytes_since: 0,
            seq: 0,
            last_valid_ns: 0,
            last_port_open: None,
        }
    }

    /// Counts received bytes.
    pub fn bytes(&mut self, n: usize) {
        self.bytes_since += n as u64;
    }

    /// A status sample when one is due (period elapsed or the port state changed).
    pub fn due(
        &mut self,
        now_ns: u64,
        port_open: bool,
        counts: &RejectCounts,
        open_count: u64,
    ) -> Option<DriverStatus> {
        let changed = self.last_port_open != Some(port_open);
        let elapsed = now_ns.saturating_sub(self.last_publish_ns);
        if !changed && elapsed < self.period_ns {
            return None;
        }
        self.last_port_open = Some(port_open);
        let s = DriverStatus {
            t_ns: now_ns,
            seq: self.seq,
            bytes_per_s: if elapsed > 0 { self.bytes_since as f64 * 1e9 / elapsed as f64 } else { 0.0 },
            frames_ok: counts.ok,
            frames_bad: counts.bad(),
            last_valid_age_ns: if self.last_valid_ns == 0 {
                NEVER
            } else {
                age_ns(self.last_valid_ns, now_ns)
            },
            reopen_count: open_count,
            kind: self.kind as u8,
            port_open: port_open as u8,
            _pad: [0; 6],
        };
        self.seq += 1;
        self.bytes_since = 0;
        self.last_publish_ns = now_ns;
        Some(s)
    }
}

/// Receive-to-publish latency samples, in nanoseconds (bounded; allocation only up front).
#[derive(Debug)]
pub struct Latency {
    samples: Vec<u32>,
}

impl Latency {
    /// Room for `cap` samples; later ones are dropped.
    pub fn new(cap: usize) -> Self {
        Self { samples: Vec::with_capacity(cap) }
    }

    /// Records one latency.
    pub fn record(&mut self, ns: u64) {
        if self.samples.len() < self.samples.capacity() {
            self.samples.push(ns.min(u32::MAX as u64) as u32);
        }
    }

    /// `(n, p50, p90, p99, max)` in microseconds.
    pub fn summary(&self) -> Option<(usize, f64, f64, f64, f64)> {
        if self.samples.is_empty() {
            return None;
        }
        let mut s = self.samples.clone();
        s.sort_unstable();
        let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
        Some((s.len(), q(0.5), q(0.9), q(0.99), *s.last().unwrap() as f64 / 1e3))
    }

    /// One-line report.
    pub fn report(&self, what: &str) -> String {
        match self.summary() {
            Some((n, p50, p90, p99, max)) => format!(
                "{what} receive-to-publish latency over {n} samples: p50 {p50:.1} us, p90 {p90:.1} us, p99 {p99:.1} us, max {max:.1} us"
            ),
            None => format!("{what} receive-to-publish latency: no samples"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_is_due_on_period_and_on_port_change() {
        let mut t = StatusTracker::new(DriverKind::Gnss, 1.0);
        let c = RejectCounts::default();
        let t0 = mono_ns();
        assert!(t.due(t0, false, &c, 0).is_some()); // first: state unknown -> changed
        assert!(t.due(t0 + 1000, false, &c, 0).is_none());
        let s = t.due(t0 + 2000, true, &c, 1).unwrap();
        assert_eq!((s.port_open, s.reopen_count, s.last_valid_age_ns), (1, 1, NEVER));
        t.bytes(500);
        let s = t.due(t0 + 2000 + 1_000_000_000, true, &c, 1).unwrap();
        assert!((s.bytes_per_s - 500.0).abs() < 1.0);
    }

    #[test]
    fn latency_percentiles() {
        let mut l = Latency::new(1000);
        for i in 1..=100 {
            l.record(i * 1000);
        }
        let (n, p50, _, p99, max) = l.summary().unwrap();
        assert_eq!((n, max), (100, 100.0));
        assert!((p50 - 50.0).abs() <= 1.0 && (p99 - 99.0).abs() <= 1.0);
    }
}
