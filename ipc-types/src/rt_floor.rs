//! The platform's floor: how late a bare thread wakes up on this machine, today.
//!
//! A thread with the same real-time set-up as the loop it stands for (priority, core, memory lock,
//! CPU latency request), sleeping on the same kind of absolute grid for the same period, doing
//! nothing else. What it measures is the kernel's and the hardware's share of a wake-up (timer,
//! idle exit, scheduling); what a loop measures beyond it is ours. `examples/bench_loop` and
//! `obqac-bridge --measure` run it before and after their run and print the ratio, so a figure is
//! read against the limit of the day instead of on its own. [`cyclictest`] runs Debian's
//! cyclictest with the same set-up, the reference the floor is checked against
//! (`examples/floor_vs_cyclictest`, and `bench_loop` prints both).

use crate::mono_ns;
use crate::rt_thread::{RtRequest, setup_this_thread};

/// Most samples one measurement keeps (at 500 Hz: 2.2 hours), bounding its memory (64 MiB).
pub const MAX_SAMPLES: u64 = 4_000_000;

/// Sleeps until the absolute monotonic time `t_ns` (`clock_nanosleep`, `TIMER_ABSTIME`: relative
/// sleeps drift); a signal (EINTR) only makes it sleep again.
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

/// Count, median, p99, p99.9 and max of a sample, ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Percentiles {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Maximum.
    pub max: u64,
}

impl Percentiles {
    /// Sorts `v` and takes the nearest-rank percentiles.
    pub fn of(v: &mut [u64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_unstable();
        let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self { n: v.len(), p50: at(0.5), p99: at(0.99), p999: at(0.999), max: v[v.len() - 1] }
    }
}

/// `ours / floor`, the figure a target is stated in (infinite when the floor is 0).
pub fn ratio(ours: u64, floor: u64) -> f64 {
    if floor == 0 { f64::INFINITY } else { ours as f64 / floor as f64 }
}

/// Why a floor could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum FloorError {
    /// The period or duration is zero, or implies more than [`MAX_SAMPLES`] samples.
    #[error("floor measurement: period {period_ns} ns for {duration_ns} ns: {why}")]
    Size {
        /// Period asked for.
        period_ns: u64,
        /// Duration asked for.
        duration_ns: u64,
        /// What is wrong with them.
        why: &'static str,
    },
    /// The measuring thread could not be started, or panicked.
    #[error("floor measurement thread: {0}")]
    Thread(String),
    /// cyclictest could not be run, or failed.
    #[error("cyclictest: {0}")]
    Cyclictest(String),
}

/// Raw samples of one floor run: wake-up lateness against the grid, and period jitter
/// (|interval between two consecutive wake-ups - period|), ns, in the order taken.
#[derive(Debug, Clone, Default)]
pub struct FloorSamples {
    /// Wake-up time minus its grid instant.
    pub lateness_ns: Vec<u64>,
    /// Consecutive-slot period error (a skipped slot adds no sample).
    pub jitter_ns: Vec<u64>,
}

/// A floor measurement: its samples and what the real-time set-up achieved.
#[derive(Debug, Clone)]
pub struct Floor {
    /// The grid's period, ns.
    pub period_ns: u64,
    /// The samples.
    pub samples: FloorSamples,
    /// Set-up steps asked for that failed, in words (a floor without SCHED_FIFO is not the floor
    /// of a SCHED_FIFO loop: readers must see it).
    pub setup_failures: Vec<String>,
    /// The CPU latency request during the run, in words.
    pub cpu_latency: String,
}

impl Floor {
    /// Wake-up lateness percentiles.
    pub fn lateness(&self) -> Percentiles {
        Percentiles::of(&mut self.samples.lateness_ns.clone())
    }

    /// Period jitter percentiles.
    pub fn jitter(&self) -> Percentiles {
        Percentiles::of(&mut self.samples.jitter_ns.clone())
    }

    /// Two runs (before and after) pooled into one reference.
    pub fn pooled(&self, other: &Floor) -> Floor {
        let mut samples = self.samples.clone();
        samples.lateness_ns.extend_from_slice(&other.samples.lateness_ns);
        samples.jitter_ns.extend_from_slice(&other.samples.jitter_ns);
        let mut setup_failures = self.setup_failures.clone();
        setup_failures
            .extend(other.setup_failures.iter().filter(|f| !self.setup_failures.contains(f)).cloned());
        Floor { period_ns: self.period_ns, samples, setup_failures, cpu_latency: self.cpu_latency.clone() }
    }
}

impl std::fmt::Display for Floor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let us = |ns: u64| ns as f64 / 1000.0;
        let (l, j) = (self.lateness(), self.jitter());
        write!(
            f,
            "{:.0} Hz, {} wake-ups: lateness p50 {:.1} us p99 {:.1} us p99.9 {:.1} us max {:.1} us; \
             period jitter p50 {:.1} us p99 {:.1} us max {:.1} us; CPU latency request {}",
            1e9 / self.period_ns as f64,
            l.n,
            us(l.p50),
            us(l.p99),
            us(l.p999),
            us(l.max),
            us(j.p50),
            us(j.p99),
            us(j.max),
            self.cpu_latency
        )?;
        for w in &self.setup_failures {
            write!(f, "; NOT the real-time floor: {w}")?;
        }
        Ok(())
    }
}

/// Checks the size a run implies before anything is allocated.
fn samples_for(period_ns: u64, duration_ns: u64) -> Result<usize, FloorError> {
    let size = |why| FloorError::Size { period_ns, duration_ns, why };
    if period_ns == 0 || duration_ns == 0 {
        return Err(size("both must be positive"));
    }
    let n = duration_ns / period_ns;
    if n > MAX_SAMPLES {
        return Err(size("more wake-ups than the 4,000,000 one measurement keeps"));
    }
    Ok(n as usize + 1)
}

/// How often the floor's companion thread wakes, ns: as cyclictest's main thread does (its status
/// loop sleeps 10 ms at a time, on the measured core: `-a` pins it there too).
pub const COMPANION_PERIOD_NS: u64 = 10_000_000;

/// Measures the floor on a new thread set up with `request`, for `duration_ns` on a grid of
/// `period_ns` whose first slot is one period from now. Blocks until done.
///
/// Beside it runs a companion, as cyclictest's main thread runs beside its measuring thread: an
/// ordinary thread on the same core waking every [`COMPANION_PERIOD_NS`]. Without it, on a 2-vCPU
/// KVM guest, the bare thread's median was 1.11-1.53 x cyclictest's in five alternating runs
/// (its p99 1.05-1.39 x); with it, the two agree (docs/performance.md). A core that something
/// wakes often answers its timer sooner; the controller's core is never that quiet either.
pub fn measure(request: RtRequest, period_ns: u64, duration_ns: u64) -> Result<Floor, FloorError> {
    let n = samples_for(period_ns, duration_ns)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let companion = {
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("obqac-floor-companion".into())
            .spawn(move || keep_company(request.core, &stop))
            .map_err(|e| FloorError::Thread(e.to_string()))?
    };
    let floor = measure_alone(request, period_ns, duration_ns, n);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = companion.join();
    floor
}

/// The companion's loop: on `core` (when given), at the default policy, a 10 ms sleep at a time
/// until told to stop.
fn keep_company(core: Option<usize>, stop: &std::sync::atomic::AtomicBool) {
    let _ = setup_this_thread(RtRequest { core, ..RtRequest::NOTHING });
    let mut t = mono_ns();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        t = t.max(mono_ns()) + COMPANION_PERIOD_NS;
        sleep_until(t);
    }
}

/// The measuring thread of [`measure`].
fn measure_alone(
    request: RtRequest,
    period_ns: u64,
    duration_ns: u64,
    n: usize,
) -> Result<Floor, FloorError> {
    let handle = std::thread::Builder::new()
        .name("obqac-floor".into())
        .spawn(move || {
            let setup = setup_this_thread(request);
            let samples = sleep_on_grid(period_ns, duration_ns, n);
            let floor = Floor {
                period_ns,
                samples,
                setup_failures: setup.failures(),
                cpu_latency: setup.cpu_latency_text(),
            };
            drop(setup);
            floor
        })
        .map_err(|e| FloorError::Thread(e.to_string()))?;
    handle.join().map_err(|_| FloorError::Thread("panicked".into()))
}

/// The bare loop: sleep to the next slot, read the clock, keep the sample. Missed slots are
/// skipped with the phase kept, as the controller's and the bridge's grids do.
fn sleep_on_grid(period_ns: u64, duration_ns: u64, n: usize) -> FloorSamples {
    let mut lateness_ns = Vec::with_capacity(n);
    let mut jitter_ns = Vec::with_capacity(n);
    let start = mono_ns();
    let end = start + duration_ns;
    let mut slot = start + period_ns;
    let mut previous: Option<(u64, u64)> = None;
    while slot <= end && lateness_ns.len() < n {
        sleep_until(slot);
        let wake = mono_ns();
        lateness_ns.push(wake.saturating_sub(slot));
        match previous {
            Some((prev_slot, prev_wake)) if slot == prev_slot + period_ns => {
                jitter_ns.push((wake - prev_wake).abs_diff(period_ns));
            }
            _ => {}
        }
        previous = Some((slot, wake));
        slot += period_ns;
        if slot <= wake {
            slot += (wake - slot) / period_ns * period_ns + period_ns;
        }
    }
    FloorSamples { lateness_ns, jitter_ns }
}

/// Histogram buckets asked of cyclictest, us: a wake-up later than this counts as an overflow.
const CYCLICTEST_BUCKETS_US: u64 = 20_000;

/// The same measurement by Debian's `cyclictest` (package `rt-tests`), as a reference for
/// [`measure`]: the set-up of `request` (`-a` core, `-p` priority, `-m`, the CPU latency request
/// as `--latency`, or `--laptop` for none) on a grid of `period_ns` for `duration_ns`. Returns its
/// wake-up latencies in ns, whole microseconds as cyclictest reports them; an overflow of its
/// histogram counts as the histogram's last bucket.
pub fn cyclictest(request: RtRequest, period_ns: u64, duration_ns: u64) -> Result<Vec<u64>, FloorError> {
    let n = samples_for(period_ns, duration_ns)? as u64 - 1;
    let mut cmd = std::process::Command::new("cyclictest");
    cmd.args(["-q", "-h", &CYCLICTEST_BUCKETS_US.to_string()])
        .args(["-p", &request.priority.to_string(), "-i", &(period_ns / 1000).max(1).to_string()])
        .args(["-l", &n.max(1).to_string()]);
    if let Some(core) = request.core {
        cmd.args(["-a", &core.to_string()]);
    }
    if request.lock_memory {
        cmd.arg("-m");
    }
    if request.cpu_latency_us >= 0 {
        cmd.arg(format!("--latency={}", request.cpu_latency_us));
    } else {
        cmd.arg("--laptop");
    }
    let out = cmd.output().map_err(|e| FloorError::Cyclictest(format!("{e} (apt-get install rt-tests)")))?;
    if !out.status.success() {
        return Err(FloorError::Cyclictest(format!(
            "{}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(cyclictest_histogram(&String::from_utf8_lossy(&out.stdout)))
}

/// The samples of one thread's cyclictest histogram (`BUCKET_US COUNT` lines, then `#` summary
/// lines, among them `# Histogram Overflows: N`), in ns.
fn cyclictest_histogram(text: &str) -> Vec<u64> {
    let mut v = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            let overflows = rest.split_whitespace().next().and_then(|n| n.parse::<usize>().ok());
            v.extend(std::iter::repeat_n(CYCLICTEST_BUCKETS_US * 1000, overflows.unwrap_or(0)));
            continue;
        }
        let mut f = line.split_whitespace().map(str::parse::<u64>);
        if let (Some(Ok(us)), Some(Ok(count)), None) = (f.next(), f.next(), f.next()) {
            v.extend(std::iter::repeat_n(us * 1000, count as usize));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let mut v: Vec<u64> = (1..=1000).rev().collect();
        let p = Percentiles::of(&mut v);
        assert_eq!((p.n, p.p50, p.p99, p.p999, p.max), (1000, 500, 990, 999, 1000));
        assert_eq!(Percentiles::of(&mut []), Percentiles::default());
    }

    #[test]
    fn sizes_are_bounded_before_allocating() {
        assert!(samples_for(0, 1).is_err());
        assert!(samples_for(1, 0).is_err());
        let e = samples_for(1, u64::MAX).unwrap_err().to_string();
        assert!(e.contains("4,000,000"), "{e}");
        assert_eq!(samples_for(2_000_000, 1_000_000_000).unwrap(), 501);
    }

    #[test]
    fn a_floor_run_samples_every_slot_of_its_duration() {
        // 200 Hz for 0.2 s, no real-time set-up: at most 40 wake-ups, each after its slot.
        let f = measure(RtRequest::NOTHING, 5_000_000, 200_000_000).unwrap();
        let l = f.lateness();
        assert!((10..=40).contains(&l.n), "{} wake-ups", l.n); // a busy machine skips slots
        assert!(f.samples.jitter_ns.len() < l.n);
        assert!(f.setup_failures.is_empty(), "{:?}", f.setup_failures);
        let text = f.to_string();
        assert!(text.starts_with("200 Hz,"), "{text}");
        let both = f.pooled(&f);
        assert_eq!(both.lateness().n, 2 * l.n);
    }

    #[test]
    fn the_companion_stops_when_told() {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let t0 = mono_ns();
        let h = std::thread::spawn(move || keep_company(Some(0), &flag));
        std::thread::sleep(std::time::Duration::from_millis(30));
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        h.join().unwrap();
        // it ends within one of its sleeps of being told (plus a loaded machine's margin)
        let ms = (mono_ns() - t0) / 1_000_000;
        assert!((30..500).contains(&ms), "{ms} ms");
    }

    #[test]
    fn a_cyclictest_histogram_reads_as_its_samples() {
        let text = "000000 000000\n000031 000002\n000045 000001\n# Total: 000000004\n\
                    # Min Latencies: 00031\n# Histogram Overflows: 00001\n# Histogram Overflow at cycle number:\n";
        assert_eq!(cyclictest_histogram(text), vec![31_000, 31_000, 45_000, 20_000_000]);
        assert!(cyclictest_histogram("garbage\n12 x\n").is_empty());
    }

    #[test]
    fn ratios_guard_a_zero_floor() {
        assert_eq!(ratio(150, 100), 1.5);
        assert!(ratio(1, 0).is_infinite());
    }
}
