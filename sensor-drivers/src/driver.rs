//! What both driver binaries share: the byte source (serial port or replay file), the periodic
//! driver-status sample, replay pacing, the latency statistics, the stop flag and the systemd
//! notifications.

use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use obqac_ipc::sd_notify::{SdNotify, WatchdogPacer};
use obqac_ipc::{DriverKind, DriverStatus, NEVER, age_ns, mono_ns};

use crate::config::Backoff;
use crate::framing::RejectCounts;
use crate::serial::{ReadOutcome, SerialLink};

/// Where the bytes come from.
pub enum Source {
    /// A serial device (or pseudo-terminal), reopened on failure.
    Serial(SerialLink),
    /// A recorded byte stream.
    Replay(Replay),
}

/// A recorded byte stream, read in chunks; paced to real time when asked.
pub struct Replay {
    file: File,
    chunk: usize,
    /// Replay pacing, if `--realtime`.
    pub pacer: Option<Pacer>,
    done: bool,
}

impl Replay {
    /// Opens a recording; `realtime` paces it at `baud` or by the samples' sensor time.
    pub fn open(path: &Path, realtime: bool, baud: u32) -> std::io::Result<Self> {
        Ok(Self {
            file: File::open(path)?,
            chunk: if realtime { 64 } else { 1 << 16 },
            pacer: realtime.then(|| Pacer::new(baud)),
            done: false,
        })
    }
}

impl Source {
    /// A serial link.
    pub fn serial(device: &Path, baud: u32, backoff: Backoff) -> Self {
        Source::Serial(SerialLink::new(device, baud, backoff))
    }

    /// Reads the next bytes.
    pub fn read(&mut self, buf: &mut [u8]) -> ReadOutcome {
        match self {
            Source::Serial(s) => s.read(buf),
            Source::Replay(r) => {
                if r.done {
                    return ReadOutcome::Closed;
                }
                let n = r.chunk.min(buf.len());
                match r.file.read(&mut buf[..n]) {
                    Ok(0) | Err(_) => {
                        r.done = true;
                        ReadOutcome::Closed
                    }
                    Ok(n) => {
                        if let Some(p) = r.pacer.as_mut() {
                            p.bytes(n);
                        }
                        ReadOutcome::Data(n)
                    }
                }
            }
        }
    }

    /// True for a replay that reached its end.
    pub fn finished(&self) -> bool {
        matches!(self, Source::Replay(r) if r.done)
    }

    /// True while bytes can arrive.
    pub fn is_open(&self) -> bool {
        match self {
            Source::Serial(s) => s.is_open(),
            Source::Replay(r) => !r.done,
        }
    }

    /// Times the port was opened.
    pub fn open_count(&self) -> u64 {
        match self {
            Source::Serial(s) => s.open_count,
            Source::Replay(_) => 1,
        }
    }

    /// The replay pacer, if any.
    pub fn pacer(&mut self) -> Option<&mut Pacer> {
        match self {
            Source::Replay(r) => r.pacer.as_mut(),
            Source::Serial(_) => None,
        }
    }
}

/// Paces a replay: by the samples' own clock when they have one, else by the line rate.
#[derive(Debug)]
pub struct Pacer {
    start: Instant,
    /// The clock pacing follows (the first one seen) and its reading at `start`.
    origin: Option<(u8, f64)>,
    last_offset: f64,
    bytes: u64,
    baud: u32,
}

impl Pacer {
    /// A pacer starting now.
    pub fn new(baud: u32) -> Self {
        Self { start: Instant::now(), origin: None, last_offset: 0.0, bytes: 0, baud }
    }

    fn bytes(&mut self, n: usize) {
        self.bytes += n as u64;
        if self.origin.is_none() {
            // 10 bits per byte on an 8N1 line.
            let due = Duration::from_secs_f64(self.bytes as f64 * 10.0 / self.baud as f64);
            sleep_until(self.start + due);
        }
    }

    /// Waits until a sample stamped `t_s` on clock `clock` (an id: a stream may carry several,
    /// e.g. VectorNav TimeStartup and GPS time of week; only the first one seen paces) is due.
    /// A jump back or a gap of more than a minute (midnight, a new recording) restarts the pacing.
    pub fn sample(&mut self, clock: u8, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        let (c, first) = *self.origin.get_or_insert((clock, t_s));
        if c != clock {
            return;
        }
        let mut offset = t_s - first;
        if offset < self.last_offset - 1e-6 || offset > self.last_offset + 60.0 {
            self.origin = Some((clock, t_s));
            self.start = Instant::now();
            offset = 0.0;
        }
        self.last_offset = offset;
        sleep_until(self.start + Duration::from_secs_f64(offset));
    }
}

fn sleep_until(t: Instant) {
    let now = Instant::now();
    if t > now {
        std::thread::sleep(t - now);
    }
}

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

/// The driver's side of the systemd protocol: `READY=1` once the services are open (the port may
/// still be absent: it is reopened with back-off), `WATCHDOG=1` from the loop, `STATUS=` when the
/// port opens or closes and `STOPPING=1` on a stop request. Without `NOTIFY_SOCKET` every call is
/// a branch; nothing allocates either way.
#[derive(Debug)]
pub struct ServiceManager {
    sd: SdNotify,
    pacer: WatchdogPacer,
    port_open: Option<bool>,
}

impl ServiceManager {
    /// Connects to `$NOTIFY_SOCKET`, if set.
    pub fn from_env() -> Self {
        Self::new(SdNotify::from_env())
    }

    /// Wraps a notifier.
    pub fn new(sd: SdNotify) -> Self {
        let pacer = WatchdogPacer::new(&sd);
        Self { sd, pacer, port_open: None }
    }

    /// `READY=1` with a status line.
    pub fn ready(&self, status: &str) {
        self.sd.ready(status);
    }

    /// Called once per loop iteration (the loop wakes at least every serial read timeout).
    #[inline]
    pub fn tick(&mut self, now_ns: u64, port_open: bool) {
        self.pacer.tick(&self.sd, now_ns);
        if self.port_open != Some(port_open) {
            self.port_open = Some(port_open);
            self.sd.status(if port_open { "port open" } else { "port closed; reopening with back-off" });
        }
    }

    /// `STOPPING=1`.
    pub fn stopping(&self) {
        self.sd.stopping();
        self.sd.status("stopping");
    }
}

/// The stop flag, set by SIGTERM and SIGINT (iceoryx2's own handling is disabled by
/// `obqac_ipc::create_node`, so the process owns these signals).
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
    }
    Ok(stop)
}

/// True once a stop was requested.
pub fn stopped(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Logging to stderr, level from `RUST_LOG` (default `info`).
pub fn init_logging() {
    obqac_ipc::logging::init("info");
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
