//! The main thread's duties besides waiting for signals: reloads ([`super::reload`], handed over at
//! a cycle boundary), the recorder, and every log line of the loop's events
//! ([`super::event_log`]; deadline misses rate-limited).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use obqac_core::path::Reference;
use obqac_ipc::RecorderState;

use super::driver_watch::DriverWatch;
use super::event_log;
use super::prepared::{DaemonConfig, Prepared};
use super::recorder::{EventRecord, Recorder, RecorderError};
use super::reload::prepare_reload;
use super::telemetry::{Event, Shared, Telemetry};
use obqac_ipc::sd_notify::SdNotify;

/// Deadline misses are logged at most this often (the rest are counted, then summed up), ns.
const DEADLINE_LOG_EVERY_NS: u64 = 1_000_000_000;

/// Publishes "the recorder stopped" (and its OS error) to the loop's replies; returns the reason
/// in words.
fn stop_reason(shared: &Shared, e: &RecorderError) -> String {
    let errno = e.os_error().unwrap_or(0);
    shared.recorder_errno.store(errno, Ordering::Relaxed);
    shared.recorder_state.store(RecorderState::Stopped as u8, Ordering::Relaxed);
    e.to_string()
}

/// The main thread's duties besides waiting for signals.
pub struct Supervisor {
    config_path: PathBuf,
    running: DaemonConfig,
    generation: u64,
    shared: Arc<Shared>,
    to_loop: rtrb::Producer<Box<Prepared>>,
    retired: rtrb::Consumer<Box<Prepared>>,
    telemetry: rtrb::Consumer<Telemetry>,
    recorder: Option<Recorder>,
    /// Why the recorder stopped (None while it records or when it is disabled).
    recorder_stopped: Option<String>,
    sd: SdNotify,
    /// A valid configuration waiting for the loop to take the previous one (the newest wins).
    queued: Option<Box<Prepared>>,
    /// The configuration handed to the loop last, until the loop runs it.
    pending: Option<Handed>,
    last_deadline_log_ns: u64,
    suppressed_deadlines: u64,
    last_flush_ns: u64,
    last_cycle_t_ns: u64,
    pool_fallbacks: u64,
    /// The drivers' status for the recording's drivers channel (None: not watched).
    drivers: Option<RecordedDrivers>,
}

/// What the recording needs of a configuration handed to the loop, once the loop runs it.
struct Handed {
    generation: u64,
    toml: String,
    reference: Reference,
}

/// The drivers watched for the recording: their subscribers, their node (dropped after them),
/// and what was last written (when, and the liveness bits then).
struct RecordedDrivers {
    watch: DriverWatch,
    _node: iceoryx2::node::Node<obqac_ipc::services::Svc>,
    written: Option<(u64, u8)>,
}

/// The recording's drivers channel is written this often, and at once when a driver's liveness,
/// port or link changes, ns.
pub const DRIVERS_RECORD_EVERY_NS: u64 = 1_000_000_000;

impl Supervisor {
    /// The supervisor of a loop started with `running` (generation 1). `recorder` is the
    /// recorder, or why it could not start (`None` inside: recording is disabled).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config_path: PathBuf,
        running: DaemonConfig,
        shared: Arc<Shared>,
        to_loop: rtrb::Producer<Box<Prepared>>,
        retired: rtrb::Consumer<Box<Prepared>>,
        telemetry: rtrb::Consumer<Telemetry>,
        recorder: Result<Option<Recorder>, RecorderError>,
        sd: SdNotify,
    ) -> Self {
        shared.accepted_generation.store(1, Ordering::Relaxed);
        let (recorder, recorder_stopped) = match recorder {
            Ok(Some(r)) => {
                shared.recorder_state.store(RecorderState::Recording as u8, Ordering::Relaxed);
                (Some(r), None)
            }
            Ok(None) => (None, None),
            Err(e) => (None, Some(stop_reason(&shared, &e))),
        };
        Self {
            config_path,
            running,
            generation: 1,
            shared,
            to_loop,
            retired,
            telemetry,
            recorder,
            recorder_stopped,
            sd,
            queued: None,
            pending: None,
            last_deadline_log_ns: 0,
            suppressed_deadlines: 0,
            last_flush_ns: 0,
            last_cycle_t_ns: 0,
            pool_fallbacks: 0,
            drivers: None,
        }
    }

    /// Subscribes (on a node of its own, on this thread) to the drivers' status, the GNSS fix and
    /// the robot state of `ipc`'s stack, so the recording gets its drivers channel. Without a
    /// recorder there is nothing to do; a failure is logged and recording goes on without it.
    pub fn watch_drivers(&mut self, ipc: &obqac_ipc::IpcConfig) {
        if self.recorder.is_none() {
            return;
        }
        let opened = obqac_ipc::create_node(ipc, "obqac_controller_recorder")
            .and_then(|node| DriverWatch::new(&node).map(|watch| (node, watch)));
        match opened {
            Ok((node, watch)) => self.drivers = Some(RecordedDrivers { watch, _node: node, written: None }),
            Err(e) => tracing::warn!("recorder: cannot watch the drivers ({e}); recording without them"),
        }
    }

    /// Writes the drivers channel when it is due.
    fn record_drivers(&mut self, now_ns: u64) {
        let (Some(d), Some(rec)) = (self.drivers.as_mut(), self.recorder.as_mut()) else { return };
        d.watch.poll(now_ns);
        let live = d.watch.drivers().liveness(now_ns);
        let due =
            d.written.is_none_or(|(t, l)| now_ns.saturating_sub(t) >= DRIVERS_RECORD_EVERY_NS || l != live);
        if !due {
            return;
        }
        d.written = Some((now_ns, live));
        let msg = super::view::drivers_message(d.watch.drivers(), now_ns);
        if let Err(e) = rec.view_message(&msg, now_ns) {
            self.recorder_failed(&e);
        }
    }

    /// Handles one reload request (SIGHUP or `ctl reload`): reads and builds the file; a valid
    /// one goes to the loop, or waits for it when the loop has not taken the previous one yet
    /// (then it replaces any configuration already waiting: the newest valid file wins).
    pub fn reload(&mut self) {
        self.sd.reloading();
        // A configuration still waiting never ran: the next valid file takes its generation.
        let next = self.generation + 1;
        match prepare_reload(&self.config_path, &self.running, next) {
            Ok(r) => {
                for key in &r.restart_only {
                    tracing::warn!(
                        "reload: {key} changed in {} but needs a restart; keeping the running value",
                        self.config_path.display()
                    );
                }
                self.running = r.prepared.cfg.clone();
                if self.queued.replace(r.prepared).is_some() {
                    tracing::info!("reload: a newer valid file replaces the one waiting for the loop");
                }
                self.shared.accepted_generation.store(next, Ordering::Relaxed);
                tracing::info!(
                    "reload: {} is valid; it runs as generation {next}",
                    self.config_path.display()
                );
                self.hand_over();
            }
            Err(e) => {
                self.shared.reload_failures.fetch_add(1, Ordering::Relaxed);
                tracing::error!(
                    "reload: {} is invalid, keeping generation {}: {e}",
                    self.config_path.display(),
                    self.generation
                );
                self.sd.ready(&format!("running generation {} (last reload rejected)", self.generation));
            }
        }
        self.shared.reloads_processed.fetch_add(1, Ordering::Relaxed);
    }

    /// Once the loop runs the generation handed to it last: records its configuration and tells
    /// systemd.
    fn ack_pending(&mut self) {
        let Some(h) = self.pending.take() else { return };
        if Shared::get(&self.shared.generation) < h.generation {
            self.pending = Some(h);
            return;
        }
        if let Some(rec) = self.recorder.as_mut() {
            let _ = rec.config(h.generation, &h.toml);
            rec.set_reference(h.reference);
        }
        self.sd.ready(&format!("running generation {}", h.generation));
    }

    /// Hands the waiting configuration to the loop once the ring has room (the loop takes at
    /// most one per cycle).
    fn hand_over(&mut self) {
        self.ack_pending();
        if self.to_loop.slots() == 0 || self.pending.is_some() {
            return;
        }
        let Some(prepared) = self.queued.take() else { return };
        let next = self.generation + 1;
        let (toml, reference) = (prepared.toml.clone(), prepared.reference.clone());
        match self.to_loop.push(prepared) {
            Ok(()) => {
                self.generation = next;
                self.pending = Some(Handed { generation: next, toml, reference });
                tracing::info!("reload: generation {next} handed to the loop");
            }
            Err(rtrb::PushError::Full(p)) => self.queued = Some(p),
        }
    }

    /// Drains the loop's telemetry into the recorder and the log, retires old configurations and
    /// acknowledges applied reloads. Call every few milliseconds.
    pub fn poll(&mut self) {
        while let Ok(old) = self.retired.pop() {
            drop(old);
        }
        while let Ok(item) = self.telemetry.pop() {
            match item {
                Telemetry::Cycle(r) => {
                    self.last_cycle_t_ns = r.t_wake_ns;
                    // The first record of a new generation: its configuration and reference go
                    // to the recorder first, so that its path channel draws the new path.
                    if self.pending.as_ref().is_some_and(|h| r.generation >= h.generation) {
                        self.ack_pending();
                    }
                    if let Some(rec) = self.recorder.as_mut()
                        && let Err(e) = rec.cycle(&r)
                    {
                        self.recorder_failed(&e);
                    }
                }
                Telemetry::Event(e) => self.event(e),
            }
        }
        self.ack_pending();
        self.hand_over();
        let now = obqac_ipc::mono_ns();
        self.record_drivers(now);
        if now.saturating_sub(self.last_flush_ns) > 1_000_000_000 {
            self.last_flush_ns = now;
            self.every_second(now);
        }
    }

    /// Flushes the recorder and logs what was counted instead of logged: the deadline misses not
    /// logged, the loop's allocations the pool could not serve.
    fn every_second(&mut self, now: u64) {
        if let Some(rec) = self.recorder.as_mut()
            && let Err(e) = rec.flush()
        {
            self.recorder_failed(&e);
        }
        if self.suppressed_deadlines > 0
            && now.saturating_sub(self.last_deadline_log_ns) > DEADLINE_LOG_EVERY_NS
        {
            tracing::warn!("{} more deadline misses in the last second", self.suppressed_deadlines);
            self.suppressed_deadlines = 0;
        }
        let fallbacks = obqac_ipc::pool_alloc::fallbacks();
        if fallbacks > self.pool_fallbacks {
            tracing::warn!(
                "loop thread: {} allocations went past the pool to the system allocator \
                 (largest so far {} B)",
                fallbacks - self.pool_fallbacks,
                obqac_ipc::pool_alloc::largest_fallback_bytes()
            );
            self.pool_fallbacks = fallbacks;
        }
    }

    /// Logs one event of the loop (a deadline miss at most once a second), records it, and tells
    /// systemd a new state.
    fn event(&mut self, e: Event) {
        let entry = event_log::entry(&e);
        if !matches!(e, Event::Deadline { .. }) || self.deadline_log_due() {
            event_log::log(&entry);
        }
        if let Event::State { to, causes, .. } = e {
            let recorder = match &self.recorder_stopped {
                Some(why) => format!("; recording stopped: {why}"),
                None => String::new(),
            };
            let held = matches!(to, obqac_ipc::ControllerState::Hold | obqac_ipc::ControllerState::Fault);
            let causes = if held {
                format!("; hold causes: {}", event_log::cause_names(causes))
            } else {
                String::new()
            };
            self.sd.status(&format!("{} (generation {}){causes}{recorder}", to.name(), self.generation));
        }
        if let Some(rec) = self.recorder.as_mut() {
            let record = EventRecord { cycle: entry.cycle, kind: entry.kind.into(), text: entry.text };
            let _ = rec.event(self.last_cycle_t_ns, &record);
        }
    }

    /// True when a deadline miss may be logged now; otherwise it is counted.
    fn deadline_log_due(&mut self) -> bool {
        let now = obqac_ipc::mono_ns();
        if now.saturating_sub(self.last_deadline_log_ns) >= DEADLINE_LOG_EVERY_NS {
            self.last_deadline_log_ns = now;
            true
        } else {
            self.suppressed_deadlines += 1;
            false
        }
    }

    /// The recorder failed: it stops, and `ctl status` and STATUS= say why from now on.
    fn recorder_failed(&mut self, e: &RecorderError) {
        let why = stop_reason(&self.shared, e);
        tracing::error!("recorder: {e}; recording stops");
        self.sd.status(&format!("running generation {}; recording stopped: {why}", self.generation));
        self.recorder_stopped = Some(why);
        self.recorder = None;
    }

    /// Closes the recorder (at exit).
    pub fn finish(&mut self) {
        self.poll();
        if let Some(mut rec) = self.recorder.take() {
            if let Err(e) = rec.close() {
                tracing::error!("recorder: {e}");
            }
            for f in rec.files() {
                tracing::info!("recorded {}", f.display());
            }
        }
    }

    /// The generation handed to the loop last.
    pub fn generation(&self) -> u64 {
        self.generation
    }
}
