//! The non-real-time side of the daemon: reloads (read, validate and build off the loop thread,
//! hand over at a cycle boundary), the recorder, and every log line of the loop's events
//! (deadline misses rate-limited).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use obqac_ipc::{ConfigFile, ControllerState, ControllerStatus, RecorderState};

use super::driver_watch::DriverWatch;
use super::prepared::{DaemonConfig, PrepareError, Prepared};
use super::recorder::{EventRecord, Recorder};
use super::telemetry::{Event, RemoteAction, Shared, Telemetry};
use obqac_ipc::sd_notify::SdNotify;

/// A successfully prepared reload.
pub struct Reloaded {
    /// Ready for the loop.
    pub prepared: Box<Prepared>,
    /// Changed keys that only take effect after a restart (their running values were kept).
    pub restart_only: Vec<String>,
}

/// Reads `path`, validates it completely and builds the next configuration; the restart-only keys
/// keep the `running` values.
pub fn prepare_reload(
    path: &Path,
    running: &DaemonConfig,
    generation: u64,
) -> Result<Reloaded, PrepareError> {
    let mut file = ConfigFile::load(path)?;
    let candidate = DaemonConfig::from_file(&file)?;
    let restart_only = running.restart_only_changes(&candidate);
    running.pin_restart_only(&mut file);
    let mut prepared = Box::new(Prepared::from_file(&file, None)?);
    prepared.generation = generation;
    Ok(Reloaded { prepared, restart_only })
}

/// Publishes "the recorder stopped" (and its OS error) to the loop's replies; returns the reason
/// in words.
fn stop_reason(shared: &Shared, e: &super::recorder::RecorderError) -> String {
    let errno = e.os_error().unwrap_or(0);
    shared.recorder_errno.store(errno, Ordering::Relaxed);
    shared.recorder_state.store(RecorderState::Stopped as u8, Ordering::Relaxed);
    e.to_string()
}

/// Names of the set hold-cause bits, joined by `+`.
pub fn cause_names(causes: u32) -> String {
    let names: Vec<&str> = ControllerStatus::HOLD_CAUSE_NAMES
        .iter()
        .filter(|(bit, _)| causes & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    if names.is_empty() { "none".into() } else { names.join("+") }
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
    pending: Option<(u64, String)>,
    last_deadline_log_ns: u64,
    suppressed_deadlines: u64,
    last_flush_ns: u64,
    last_cycle_t_ns: u64,
    pool_fallbacks: u64,
    /// The drivers' status for the recording's drivers channel (None: not watched).
    drivers: Option<RecordedDrivers>,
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
        recorder: Result<Option<Recorder>, super::recorder::RecorderError>,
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
        if let Some((generation, toml)) = self.pending.take() {
            if Shared::get(&self.shared.generation) >= generation {
                if let Some(rec) = self.recorder.as_mut() {
                    let _ = rec.config(generation, &toml);
                }
                self.sd.ready(&format!("running generation {generation}"));
            } else {
                self.pending = Some((generation, toml));
            }
        }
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
        let toml = prepared.toml.clone();
        match self.to_loop.push(prepared) {
            Ok(()) => {
                self.generation = next;
                self.pending = Some((next, toml));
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
            if let Some(rec) = self.recorder.as_mut()
                && let Err(e) = rec.flush()
            {
                self.recorder_failed(&e);
            }
            if self.suppressed_deadlines > 0 && now.saturating_sub(self.last_deadline_log_ns) > 1_000_000_000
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
    }

    fn event(&mut self, e: Event) {
        let (cycle, kind, text) = match e {
            Event::State { cycle, from, to, causes } => {
                let text =
                    format!("state {} -> {} (hold causes: {})", from.name(), to.name(), cause_names(causes));
                if to == ControllerState::Fault || to == ControllerState::Hold {
                    tracing::warn!("cycle {cycle}: {text}");
                } else {
                    tracing::info!("cycle {cycle}: {text}");
                }
                let recorder = match &self.recorder_stopped {
                    Some(why) => format!("; recording stopped: {why}"),
                    None => String::new(),
                };
                self.sd.status(&format!("{} (generation {}){recorder}", to.name(), self.generation));
                (cycle, "state", text)
            }
            Event::Ctl { cycle, command, outcome } => {
                let name = command.map_or("unknown", |c| c.name());
                let text = format!("operator {name}: {}", outcome.describe());
                tracing::info!("cycle {cycle}: {text}");
                (cycle, "ctl", text)
            }
            Event::Deadline { cycle, compute_ns, lateness_ns } => {
                let text = format!(
                    "deadline miss: compute {:.3} ms, lateness {:.3} ms; published hold",
                    compute_ns as f64 * 1e-6,
                    lateness_ns as f64 * 1e-6
                );
                let now = obqac_ipc::mono_ns();
                if now.saturating_sub(self.last_deadline_log_ns) >= 1_000_000_000 {
                    self.last_deadline_log_ns = now;
                    tracing::warn!("cycle {cycle}: {text}");
                } else {
                    self.suppressed_deadlines += 1;
                }
                (cycle, "deadline", text)
            }
            Event::Missed { cycle, slots } => {
                let text = format!("skipped {slots} grid slot(s) to keep the phase");
                tracing::warn!("cycle {cycle}: {text}");
                (cycle, "missed", text)
            }
            Event::Reloaded { cycle, generation, held } => {
                let text = if held {
                    format!(
                        "generation {generation} in use; the path changed, so tracking went to hold (resume to go on)"
                    )
                } else {
                    format!("generation {generation} in use")
                };
                tracing::info!("cycle {cycle}: {text}");
                (cycle, "reload", text)
            }
            Event::Stall { cycle, stalled_ns } => {
                let text = format!(
                    "the loop stalled for {:.3} s (more than controller.max_stall_s): hold until an operator resume",
                    stalled_ns as f64 * 1e-9
                );
                tracing::warn!("cycle {cycle}: {text}");
                (cycle, "stall", text)
            }
            Event::Remote { cycle, action, outcome } => {
                let text = match action {
                    RemoteAction::Resume => format!("remote: {}: {}", action.describe(), outcome.describe()),
                    _ => format!("remote: {}", action.describe()),
                };
                if action == RemoteAction::Resume && outcome == obqac_ipc::CtlOutcome::Accepted {
                    tracing::info!("cycle {cycle}: {text}");
                } else {
                    tracing::warn!("cycle {cycle}: {text}");
                }
                (cycle, "remote", text)
            }
            Event::PublishFailed { cycle } => {
                let text = "publishing the command failed".to_string();
                tracing::error!("cycle {cycle}: {text}");
                (cycle, "publish", text)
            }
        };
        if let Some(rec) = self.recorder.as_mut() {
            let _ = rec.event(self.last_cycle_t_ns, &EventRecord { cycle, kind: kind.into(), text });
        }
    }

    /// The recorder failed: it stops, and `ctl status` and STATUS= say why from now on.
    fn recorder_failed(&mut self, e: &super::recorder::RecorderError) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let p = dir.join("obqac.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn valid_reload_applies_reloadable_keys_and_names_restart_only_ones() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_{}", std::process::id()));
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        let p = write(&dir, "[controller]\nbudget_s = 0.01\ncore = 1\nperiod_s = 0.02\n[obqac]\nk = 0.5\n");
        let r = prepare_reload(&p, &running, 2).unwrap();
        assert_eq!(r.restart_only, ["controller.period_s", "controller.core"]);
        assert_eq!(r.prepared.generation, 2);
        assert_eq!(r.prepared.cfg.controller().budget_s, Some(0.01));
        assert_eq!(r.prepared.cfg.controller().period_s, 0.05, "period kept");
        assert_eq!(r.prepared.cfg.controller().core, None, "core kept");
        assert_eq!(r.prepared.period_ns(), 50_000_000);
        // the recorded effective config is the pinned one
        assert!(r.prepared.toml.contains("period_s = 0.05"), "{}", r.prepared.toml);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn invalid_reload_is_rejected_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_bad_{}", std::process::id()));
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        for (text, key) in [
            ("[obqac]\nk = 2.0\n", "obqac.k"),
            ("[controller]\nbudget_s = 1.0\n", "controller.budget_s"),
            ("[path]\nspeed_mps = 0.9\n", "path.speed_mps"),
            ("[bogus]\n", "unknown section [bogus]"),
            ("[controller\n", "TOML"),
        ] {
            let p = write(&dir, text);
            let e = prepare_reload(&p, &running, 2).err().expect(text).to_string();
            assert!(e.contains(key) || (key == "TOML" && e.contains("obqac.toml")), "{text}: {e}");
        }
        let e = prepare_reload(&dir.join("missing.toml"), &running, 2).err().unwrap().to_string();
        assert!(e.contains("cannot read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_rl_policy_is_rejected_naming_the_file_and_the_problem() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_rl_{}", std::process::id()));
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        // The shipped policy loads.
        let p = write(&dir, "[controller]\nkind = \"rl\"\n");
        assert_eq!(prepare_reload(&p, &running, 2).unwrap().prepared.controller.name(), "rl");
        let shipped = obqac_core::control::rl::policy::SHIPPED_TEXT;
        let truncated = &shipped[..shipped.len() / 2];
        let wrong_version = shipped.replacen("version = 1", "version = 7", 1);
        let short = shipped.replacen("b4 = [", "b4 = [0.5, ", 1);
        for (name, text, what) in [
            ("truncated.toml", truncated, "truncated.toml: "),
            ("version.toml", wrong_version.as_str(), "this build reads version 1"),
            ("short.toml", short.as_str(), "actor.b4 has 2 numbers, expected 1"),
        ] {
            let policy = dir.join(name);
            std::fs::write(&policy, text).unwrap();
            let p = write(&dir, &format!("[controller]\nkind = \"rl\"\n[rl]\npolicy = {:?}\n", policy));
            let e = prepare_reload(&p, &running, 2).err().expect(name).to_string();
            assert!(e.contains(&policy.display().to_string()) && e.contains(what), "{name}: {e}");
        }
        let p = write(&dir, "[controller]\nkind = \"rl\"\n[rl]\npolicy = \"/nonexistent/p.toml\"\n");
        let e = prepare_reload(&p, &running, 2).err().unwrap().to_string();
        assert!(e.contains("/nonexistent/p.toml: cannot be read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn cause_names_are_joined() {
        assert_eq!(cause_names(0), "none");
        assert_eq!(
            cause_names(ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_DEADLINE),
            "pose_stale+deadline"
        );
    }
}
