//! The one driver loop of `obqac-gps` and `obqac-imu`: read the source, let the [`Device`]
//! decode, publish every sample (and print it with `--json`), drive the device's set-up after
//! each (re)open, publish a [`DriverStatus`] every `status_period_s` and whenever the port opens
//! or closes, keep the service manager informed, and stop on a signal, at `--exit-after`, at the
//! end of a replay or when the `--json` reader went away.
//!
//! Per sample nothing is formatted and nothing is logged: a failed publish is a
//! [`PublishError`] value, counted, and logged at most once a second with the number of failures
//! it stands for.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use obqac_ipc::{IpcConfig, mono_ns};

use obqac_ipc::DriverKind;

use super::device::{Device, IpcPorts, Publish, PublishError, driver_log};
use super::service::{ServiceManager, stop_flag, stopped};
use super::source::{Pacer, Source};
use super::status::{Latency, StatusTracker};
use crate::cli::{self, DriverArgs, JsonOut};
use crate::config::Backoff;
use crate::ratelog::RateLimit;
use crate::serial::ReadOutcome;

/// Bytes per read.
const READ_BUF: usize = 4096;
/// Latency samples kept by `--latency-report`.
const LATENCY_CAP: usize = 1 << 20;

/// The port a driver reads, from its config section after the command-line overrides.
#[derive(Debug, Clone, Copy)]
pub struct PortSettings<'a> {
    /// Serial device.
    pub device: &'a Path,
    /// Baud rate (also the pace of a `--realtime` replay without a sample clock).
    pub baud: u32,
    /// Reopen back-off.
    pub backoff: Backoff,
    /// Period of the status sample, s.
    pub status_period_s: f64,
}

/// Runs a driver until it stops: sets up the source, iceoryx2, the signals and the service
/// manager from the command line, runs the loop, then reports (frame counts, latency) and
/// flushes the `--json` output. What `obqac-gps` and `obqac-imu` do after reading their
/// configuration.
pub fn drive<D: Device>(
    device: D,
    args: &DriverArgs,
    port: &PortSettings<'_>,
    ipc: &IpcConfig,
) -> anyhow::Result<()> {
    let stop = stop_flag().context("installing signal handlers")?;
    let source = args.open_source(port.device, port.baud, port.backoff)?;
    let publish = if args.publishes() { Some(IpcPorts::open(ipc, &D::ID)?) } else { None };
    let json = args.json.then(|| JsonOut::stdout(source.is_live()));
    let options = LoopOptions {
        status_period_s: port.status_period_s,
        latency_report: args.latency_report,
        deadline_ns: args.exit_after.map(|s| mono_ns() + (s * 1e9) as u64),
    };
    let mut manager = ServiceManager::from_env();
    manager.ready(if source.is_live() { "running; opening the port" } else { "replaying" });
    device.log_running(port.device);
    let mut driver = DriverLoop::new(device, source, publish, json, options);
    driver.run(&stop, &mut manager);
    if stopped(&stop) {
        manager.stopping();
    }
    driver.finish()
}

/// What the loop does besides reading and decoding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOptions {
    /// Period of the status sample, s.
    pub status_period_s: f64,
    /// Record receive-to-publish latencies (`--latency-report`).
    pub latency_report: bool,
    /// Stop at this monotonic time (`--exit-after`).
    pub deadline_ns: Option<u64>,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// SIGTERM or SIGINT.
    Stopped,
    /// `--exit-after` passed.
    Deadline,
    /// The replay reached its end.
    EndOfReplay,
    /// The `--json` reader went away.
    OutputClosed,
}

/// Failed publishes: counted, logged at most once a second.
#[derive(Debug)]
pub struct PublishFailures {
    limit: RateLimit,
    /// Failures so far.
    pub count: u64,
    /// Log lines written about them.
    pub logged: u64,
    /// The newest failure.
    pub last: Option<PublishError>,
}

impl PublishFailures {
    fn new() -> Self {
        Self { limit: RateLimit::new(1_000_000_000), count: 0, logged: 0, last: None }
    }

    /// Counts a failure of `kind`'s driver to publish a `what` at `now_ns`; logs it unless one
    /// was logged within the last second.
    fn record(&mut self, now_ns: u64, kind: DriverKind, what: &'static str, e: PublishError) {
        self.count += 1;
        self.last = Some(e);
        if let Some(suppressed) = self.limit.allow(now_ns) {
            self.logged += 1;
            driver_log!(kind, error, suppressed, "publishing {what}: {e}");
        }
    }
}

/// Where decoded samples go (publisher, `--json`, latency, status); apart from the device so
/// that the device can decode while they are borrowed.
struct Outputs<P, W: Write> {
    publish: Option<P>,
    json: Option<JsonOut<W>>,
    latency: Option<Latency>,
    failures: PublishFailures,
    status: StatusTracker,
}

impl<P, W: Write> Outputs<P, W> {
    fn sample<D: Device>(&mut self, mut s: D::Sample, extra: D::Extra, pacer: Option<&mut Pacer>)
    where
        P: Publish<D::Sample>,
    {
        if let Some(p) = pacer {
            if let Some((clock, t_s)) = D::replay_clock(&s, &extra) {
                p.sample(clock, t_s);
            }
            *D::rx_time(&mut s) = mono_ns();
        }
        if let Some(publish) = &mut self.publish
            && let Err(e) = publish.sample(s)
        {
            self.failures.record(mono_ns(), D::ID.kind, D::ID.sample_type, e);
        }
        let t_rx_ns = *D::rx_time(&mut s);
        if let Some(l) = &mut self.latency {
            l.record(mono_ns().saturating_sub(t_rx_ns));
        }
        if D::is_valid(&s) {
            self.status.last_valid_ns = t_rx_ns;
        }
        if let Some(out) = &mut self.json {
            out.write(&D::json(&s, &extra));
        }
    }
}

/// A driver's state between reads: the device, its source and its outputs.
pub struct DriverLoop<D: Device, P, W: Write = std::io::StdoutLock<'static>> {
    device: D,
    source: Source,
    outputs: Outputs<P, W>,
    deadline_ns: Option<u64>,
    opens_seen: u64,
    buf: [u8; READ_BUF],
}

impl<D: Device, P: Publish<D::Sample>, W: Write> DriverLoop<D, P, W> {
    /// A loop over `source`. The buffers are allocated here; per sample only `--json` allocates.
    pub fn new(
        device: D,
        source: Source,
        publish: Option<P>,
        json: Option<JsonOut<W>>,
        options: LoopOptions,
    ) -> Self {
        Self {
            device,
            source,
            outputs: Outputs {
                publish,
                json,
                latency: options.latency_report.then(|| Latency::new(LATENCY_CAP)),
                failures: PublishFailures::new(),
                status: StatusTracker::new(D::ID.kind, options.status_period_s),
            },
            deadline_ns: options.deadline_ns,
            opens_seen: 0,
            buf: [0; READ_BUF],
        }
    }

    /// Reads, decodes and publishes until a stop, the deadline, the end of a replay or a closed
    /// `--json` output.
    pub fn run(&mut self, stop: &AtomicBool, manager: &mut ServiceManager) -> LoopEnd {
        loop {
            if stopped(stop) {
                return LoopEnd::Stopped;
            }
            if self.deadline_ns.is_some_and(|d| mono_ns() >= d) {
                return LoopEnd::Deadline;
            }
            manager.tick(mono_ns(), self.source.is_open());
            if let Some(end) = self.step() {
                return end;
            }
        }
    }

    /// One read and what follows from it.
    fn step(&mut self) -> Option<LoopEnd> {
        let Self { device, source, outputs, opens_seen, buf, .. } = self;
        let outcome = source.read(&mut buf[..]);
        if let Source::Serial(link) = source
            && link.open_count != *opens_seen
        {
            *opens_seen = link.open_count;
            device.opened();
        }
        match outcome {
            ReadOutcome::Data(n) => {
                outputs.status.bytes(n);
                device.decode(&buf[..n], mono_ns(), |s, extra| {
                    outputs.sample::<D>(s, extra, source.pacer());
                });
            }
            ReadOutcome::Idle => {}
            ReadOutcome::Closed => {
                device.reset();
                if source.finished() {
                    return Some(LoopEnd::EndOfReplay);
                }
            }
        }
        if let Source::Serial(link) = source
            && link.is_open()
            && let Some(line) = device.poll_setup(mono_ns())
        {
            link.write_all(line);
        }
        if outputs.json.as_ref().is_some_and(JsonOut::closed) {
            return Some(LoopEnd::OutputClosed); // the --json reader went away (`| head`): stop quietly
        }
        if let Some(s) = outputs.status.due(mono_ns(), source.is_open(), device.counts(), source.open_count())
        {
            if let Some(publish) = &mut outputs.publish
                && let Err(e) = publish.status(s)
            {
                outputs.failures.record(mono_ns(), D::ID.kind, "DriverStatus", e);
            }
            if let Some(l) = &outputs.latency
                && source.is_live()
            {
                driver_log!(D::ID.kind, info, "{}", l.report(D::ID.name));
            }
        }
        None
    }

    /// The publisher, if the loop publishes.
    pub fn publisher(&self) -> Option<&P> {
        self.outputs.publish.as_ref()
    }

    /// Failed publishes so far.
    pub fn publish_failures(&self) -> &PublishFailures {
        &self.outputs.failures
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// Logs the frame counts, prints the latency report and flushes the `--json` output.
    pub fn finish(self) -> anyhow::Result<()> {
        driver_log!(D::ID.kind, info, "frames: {}", self.device.counts().summary());
        if let Some(l) = &self.outputs.latency {
            cli::report_line(&l.report(D::ID.name));
        }
        match self.outputs.json {
            Some(out) => out.finish(),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::time::Instant;

    use iceoryx2::port::SendError;
    use obqac_ipc::sd_notify::SdNotify;
    use obqac_ipc::services::TransferFailure;
    use obqac_ipc::{DriverStatus, GnssFix, ImuSample};

    use super::*;
    use crate::config::{GpsConfig, ImuConfig};
    use crate::driver::source::Replay;
    use crate::driver::{GpsDevice, ImuDevice};
    use crate::fake::output::{self, Epoch};
    use crate::geodesy::Datum;
    use crate::pty::Pty;
    use crate::vectornav::command::binary_output_setup;

    /// A publisher that keeps what it got, or refuses everything.
    struct Recorder<S> {
        fail: bool,
        samples: Vec<S>,
        statuses: Vec<DriverStatus>,
        status_calls: u64,
    }

    impl<S> Recorder<S> {
        fn new(fail: bool) -> Self {
            Self { fail, samples: vec![], statuses: vec![], status_calls: 0 }
        }
    }

    const BROKEN: PublishError = PublishError::Transfer {
        topic: "gnss/fix",
        failure: TransferFailure::Send(SendError::ConnectionCorrupted),
    };

    impl<S> Publish<S> for Recorder<S> {
        fn sample(&mut self, sample: S) -> Result<(), PublishError> {
            if self.fail {
                return Err(BROKEN);
            }
            self.samples.push(sample);
            Ok(())
        }

        fn status(&mut self, status: DriverStatus) -> Result<(), PublishError> {
            self.status_calls += 1;
            if self.fail {
                return Err(BROKEN);
            }
            self.statuses.push(status);
            Ok(())
        }
    }

    /// Counts every tracing event, at every level.
    struct CountEvents(Arc<AtomicUsize>);

    impl tracing::Subscriber for CountEvents {
        fn enabled(&self, _: &tracing::Metadata<'_>) -> bool {
            true
        }
        fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
            tracing::span::Id::from_u64(1)
        }
        fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
        fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
        fn event(&self, _: &tracing::Event<'_>) {
            self.0.fetch_add(1, Ordering::Relaxed);
        }
        fn enter(&self, _: &tracing::span::Id) {}
        fn exit(&self, _: &tracing::span::Id) {}
    }

    /// `f`'s result and the number of events it logged.
    fn logged<T>(f: impl FnOnce() -> T) -> (T, usize) {
        let n = Arc::new(AtomicUsize::new(0));
        let out = tracing::subscriber::with_default(CountEvents(Arc::clone(&n)), f);
        (out, n.load(Ordering::Relaxed))
    }

    fn config() -> GpsConfig {
        GpsConfig { datum_lat_deg: 47.3, datum_lon_deg: 8.5, datum_height_m: 400.0, ..GpsConfig::default() }
    }

    /// A recording of `epochs` RTK-fixed GGA+RMC epochs at 10 Hz, replayed as fast as it reads.
    fn replay(dir: &tempfile::TempDir, epochs: usize) -> Source {
        let datum = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let mut bytes = vec![];
        for i in 0..epochs {
            let e = Epoch::rtk_fixed_at(i, datum.to_geodetic([i as f64, 0.0, 0.0]));
            output::gga(&e, &mut bytes);
            output::rmc(&e, &mut bytes);
        }
        let path = dir.path().join("gps.nmea");
        std::fs::write(&path, bytes).unwrap();
        Source::Replay(Replay::open(&path, false, 57600).unwrap())
    }

    fn options() -> LoopOptions {
        LoopOptions { status_period_s: 1.0, latency_report: false, deadline_ns: None }
    }

    type GpsLoop<W = Vec<u8>> = DriverLoop<GpsDevice, Recorder<GnssFix>, W>;

    fn gps_loop(source: Source, publish: Recorder<GnssFix>) -> GpsLoop {
        DriverLoop::new(GpsDevice::new(&config()), source, Some(publish), None, options())
    }

    fn run<D: Device, P: Publish<D::Sample>, W: Write>(l: &mut DriverLoop<D, P, W>) -> LoopEnd {
        l.run(&AtomicBool::new(false), &mut ServiceManager::new(SdNotify::disabled()))
    }

    #[test]
    fn a_replay_publishes_every_fix_in_order_and_ends_at_its_end() {
        let dir = tempfile::tempdir().unwrap();
        let mut l = gps_loop(replay(&dir, 25), Recorder::new(false));
        let (end, events) = logged(|| run(&mut l));
        assert_eq!(end, LoopEnd::EndOfReplay);
        assert_eq!(events, 0, "nothing is logged per sample");
        let p = l.publisher().unwrap();
        assert_eq!(p.samples.iter().map(|f| f.seq).collect::<Vec<_>>(), (0..25).collect::<Vec<_>>());
        assert!(p.samples.iter().all(|f| f.position_valid()));
        assert!((p.samples[24].enu[0] - 24.0).abs() < 1e-3, "{:?}", p.samples[24].enu);
        // The first status goes out at once (the port state was unknown).
        assert!(!p.statuses.is_empty());
        assert_eq!(l.publish_failures().count, 0);
        assert_eq!(l.device().counts().ok, 50);
    }

    #[test]
    fn failed_publishes_are_counted_and_logged_at_most_once_a_second() {
        let dir = tempfile::tempdir().unwrap();
        let mut l = gps_loop(replay(&dir, 300), Recorder::new(true));
        // Every publish fails; the loop goes on to the end of the replay.
        let t = Instant::now();
        let (end, events) = logged(|| run(&mut l));
        let seconds = t.elapsed().as_secs() as usize;
        assert_eq!(end, LoopEnd::EndOfReplay);
        assert_eq!(l.device().counts().ok, 600, "every frame decoded");
        let statuses = l.publisher().unwrap().status_calls;
        assert!(statuses >= 1, "the first status is due at once");
        let f = l.publish_failures();
        assert_eq!(f.count, 300 + statuses, "every fix and every status");
        assert_eq!(f.last, Some(BROKEN));
        assert!(events >= 1 && events <= 1 + seconds, "{events} log lines in {seconds} s");
        assert_eq!(f.logged as usize, events);
    }

    #[test]
    fn a_stop_request_or_the_deadline_ends_the_loop_before_any_read() {
        let dir = tempfile::tempdir().unwrap();
        let mut l = gps_loop(replay(&dir, 5), Recorder::new(false));
        let mut manager = ServiceManager::new(SdNotify::disabled());
        assert_eq!(l.run(&AtomicBool::new(true), &mut manager), LoopEnd::Stopped);
        assert_eq!(l.device().counts().ok, 0);
        let options = LoopOptions { deadline_ns: Some(mono_ns()), ..options() };
        let device = GpsDevice::new(&config());
        let mut l: GpsLoop =
            DriverLoop::new(device, replay(&dir, 5), Some(Recorder::new(false)), None, options);
        assert_eq!(run(&mut l), LoopEnd::Deadline);
        assert_eq!(l.device().counts().ok, 0);
    }

    /// Accepts `lines` lines, then fails like a pipe whose reader went away.
    struct Pipe {
        lines: usize,
        got: Rc<RefCell<Vec<u8>>>,
    }

    impl Write for Pipe {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let mut got = self.got.borrow_mut();
            if got.iter().filter(|&&b| b == b'\n').count() >= self.lines {
                return Err(std::io::ErrorKind::BrokenPipe.into());
            }
            got.extend_from_slice(buf);
            Ok(buf.len())
        }

        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn json_lines_until_the_reader_goes_away_then_a_quiet_end() {
        let dir = tempfile::tempdir().unwrap();
        let got = Rc::new(RefCell::new(vec![]));
        let json = JsonOut::new(Pipe { lines: 3, got: Rc::clone(&got) }, true);
        let device = GpsDevice::new(&config());
        let mut l: GpsLoop<Pipe> = DriverLoop::new(device, replay(&dir, 50), None, Some(json), options());
        assert_eq!(run(&mut l), LoopEnd::OutputClosed);
        l.finish().expect("a reader that went away is no failure");
        let text = String::from_utf8(got.borrow().clone()).unwrap();
        let seqs: Vec<u64> = text
            .lines()
            .map(|line| serde_json::from_str::<serde_json::Value>(line).unwrap()["seq"].as_u64().unwrap())
            .collect();
        assert_eq!(seqs, [0, 1, 2]);
    }

    fn imu_config() -> ImuConfig {
        ImuConfig { configure_device: true, reply_timeout_s: 0.05, ..ImuConfig::default() }
    }

    type ImuLoop = DriverLoop<ImuDevice, Recorder<ImuSample>, Vec<u8>>;

    #[test]
    fn the_imu_set_up_is_written_after_the_port_opens_and_retried_without_replies() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("imu");
        let pty = Pty::create(&link).unwrap();
        let source = Source::serial(&link, 115200, Backoff { min_s: 0.01, max_s: 0.02 });
        // Long enough for both writes to be sent three times and given up (6 x 50 ms).
        let options = LoopOptions { deadline_ns: Some(mono_ns() + 500_000_000), ..options() };
        let mut l: ImuLoop = DriverLoop::new(ImuDevice::new(&imu_config()), source, None, None, options);
        assert_eq!(run(&mut l), LoopEnd::Deadline);
        let mut written = vec![];
        let mut buf = [0u8; 512];
        while let Ok(n @ 1..) = pty.read(&mut buf) {
            written.extend_from_slice(&buf[..n]);
        }
        let writes = binary_output_setup(1, 8, 0x1139);
        let lines: Vec<usize> = written
            .split_inclusive(|&b| b == b'\n')
            .map(|line| writes.iter().position(|w| w.line() == line).expect("only set-up lines"))
            .collect();
        // Under load fewer retries may fit in the time, never more, and always in this order.
        assert_eq!(lines.first(), Some(&0), "{}", String::from_utf8_lossy(&written));
        assert!(lines.windows(2).all(|w| w[0] <= w[1]), "{lines:?}");
        assert!(
            lines.iter().filter(|&&i| i == 0).count() <= 3 && lines.iter().filter(|&&i| i == 1).count() <= 3
        );
        if lines.contains(&1) {
            assert_eq!(lines.iter().filter(|&&i| i == 0).count(), 3, "the first was given up after 3 sends");
        }
    }

    #[test]
    fn the_imu_set_up_is_not_run_on_a_replay() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("imu.vn");
        std::fs::write(&path, b"$VNWRG,06,0*XX\r\n").unwrap();
        let source = Source::Replay(Replay::open(&path, false, 115200).unwrap());
        let mut l: ImuLoop = DriverLoop::new(ImuDevice::new(&imu_config()), source, None, None, options());
        assert_eq!(run(&mut l), LoopEnd::EndOfReplay);
        assert!(l.device().setup().unwrap().is_done(), "never restarted, nothing sent");
    }
}
