//! The non-real-time side of the daemon: reloads (read, validate and build off the loop thread,
//! hand over at a cycle boundary), the recorder, and every log line of the loop's events
//! (deadline misses rate-limited).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use obqac_ipc::{ConfigFile, ControllerState, ControllerStatus};

use super::prepared::{DaemonConfig, PrepareError, Prepared};
use super::recorder::{EventRecord, Recorder};
use super::telemetry::{Event, Shared, Telemetry};
use obqac_ipc::sd_notify::SdNotify;

/// A successfully prepared reload.
pub struct Reloaded {
    /// Ready for the loop.
    pub prepared: Box<Prepared>,
    /// Changed keys that only take effect after a restart (their running values were kept).
    pub restart_only: Vec<&'static str>,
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
    sd: SdNotify,
    pending: Option<(u64, String)>,
    last_deadline_log_ns: u64,
    suppressed_deadlines: u64,
    last_flush_ns: u64,
    last_cycle_t_ns: u64,
    pool_fallbacks: u64,
}

impl Supervisor {
    /// The supervisor of a loop started with `running` (generation 1).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config_path: PathBuf,
        running: DaemonConfig,
        shared: Arc<Shared>,
        to_loop: rtrb::Producer<Box<Prepared>>,
        retired: rtrb::Consumer<Box<Prepared>>,
        telemetry: rtrb::Consumer<Telemetry>,
        recorder: Option<Recorder>,
        sd: SdNotify,
    ) -> Self {
        Self {
            config_path,
            running,
            generation: 1,
            shared,
            to_loop,
            retired,
            telemetry,
            recorder,
            sd,
            pending: None,
            last_deadline_log_ns: 0,
            suppressed_deadlines: 0,
            last_flush_ns: 0,
            last_cycle_t_ns: 0,
            pool_fallbacks: 0,
        }
    }

    /// Handles one reload request (SIGHUP or `ctl reload`).
    pub fn reload(&mut self) {
        self.sd.reloading();
        let next = self.generation + 1;
        let result = prepare_reload(&self.config_path, &self.running, next);
        match result {
            Ok(r) => {
                for key in &r.restart_only {
                    tracing::warn!(
                        "reload: {key} changed in {} but needs a restart; keeping the running value",
                        self.config_path.display()
                    );
                }
                let toml = r.prepared.toml.clone();
                let cfg = r.prepared.cfg.clone();
                match self.to_loop.push(r.prepared) {
                    Ok(()) => {
                        self.generation = next;
                        self.running = cfg;
                        self.pending = Some((next, toml));
                        tracing::info!(
                            "reload: {} is valid; generation {next} handed to the loop",
                            self.config_path.display()
                        );
                    }
                    Err(_) => {
                        self.shared.reload_failures.fetch_add(1, Ordering::Relaxed);
                        tracing::error!(
                            "reload: the loop has not taken the previous configuration yet; try again"
                        );
                        self.sd.ready("running (reload refused: busy)");
                    }
                }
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
                        tracing::error!("recorder: {e}; recording stops");
                        self.recorder = None;
                    }
                }
                Telemetry::Event(e) => self.event(e),
            }
        }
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
        let now = obqac_ipc::mono_ns();
        if now.saturating_sub(self.last_flush_ns) > 1_000_000_000 {
            self.last_flush_ns = now;
            if let Some(rec) = self.recorder.as_mut() {
                let _ = rec.flush();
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
                self.sd.status(&format!("{} (generation {})", to.name(), self.generation));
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
    fn cause_names_are_joined() {
        assert_eq!(cause_names(0), "none");
        assert_eq!(
            cause_names(ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_DEADLINE),
            "pose_stale+deadline"
        );
    }
}
