//! DDS interop helpers for the Rust tests of any crate (included with `#[path]`): a DDS domain id
//! that no other test on this machine holds, and a peer process written with CycloneDDS's Python
//! binding (`dds_harness.py` beside this file) whose JSON-line events a test waits for.
//!
//! A peer script imports `dds_harness`, takes the domain id as its first argument, and prints
//! one JSON object per line with an `event` field (`ready` once its entities exist).

#![allow(dead_code)]

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// `tests/interop` of the workspace (the Python harness lives there).
pub fn interop_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .map(|a| a.join("tests/interop"))
        .find(|d| d.join("dds_harness.py").exists())
        .expect("tests/interop/dds_harness.py in a folder above the crate")
}

/// A DDS domain id held for this test alone (on drop it is free again).
pub struct DomainLease {
    pub id: u16,
    _lease: obqac_ipc::dds_domain::DomainLease,
}

impl DomainLease {
    pub fn take() -> Self {
        let lease = obqac_ipc::dds_domain::DomainLease::take().expect("every leased DDS domain id is held");
        Self { id: lease.id, _lease: lease }
    }
}

/// A CycloneDDS peer (a Python script), stopped (SIGTERM, then SIGKILL) when dropped.
pub struct Peer {
    child: Child,
    events: mpsc::Receiver<serde_json::Value>,
    pub log: PathBuf,
    /// Every event received so far.
    pub seen: Vec<serde_json::Value>,
}

impl Peer {
    /// Starts `python3 script domain args...` with `dds_harness` importable and the script's own
    /// folder on the path, and waits for its `ready` event.
    pub fn spawn(script: &Path, domain: u16, args: &[&str]) -> Self {
        let name = script.file_stem().unwrap().to_string_lossy().to_string();
        let log = std::env::temp_dir().join(format!("obqac_peer_{name}_{domain}_{}.log", std::process::id()));
        let path = format!("{}:{}", interop_dir().display(), script.parent().unwrap().display());
        let mut child = Command::new("python3")
            .arg(script)
            .arg(domain.to_string())
            .args(args)
            .env("PYTHONPATH", path)
            .env("PYTHONUNBUFFERED", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(File::create(&log).unwrap())
            .spawn()
            .expect("python3 runs");
        let stdout = child.stdout.take().unwrap();
        let (tx, events) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                    let _ = tx.send(v);
                }
            }
        });
        let mut peer = Self { child, events, log, seen: Vec::new() };
        if peer.expect("ready", Duration::from_secs(20), |_| true).is_none() {
            panic!("{name} never got ready (is `pip install cyclonedds` done?); stderr:\n{}", peer.stderr());
        }
        peer
    }

    /// The peer's stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits up to `timeout` for an event named `event` that `pred` accepts; an `error` event
    /// fails the test at once.
    pub fn expect(
        &mut self,
        event: &str,
        timeout: Duration,
        mut pred: impl FnMut(&serde_json::Value) -> bool,
    ) -> Option<serde_json::Value> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            let v = self.events.recv_timeout(left).ok()?;
            self.seen.push(v.clone());
            if v["event"] == "error" {
                panic!("peer failed: {v}\n{}", self.stderr());
            }
            if v["event"] == event && pred(&v) {
                return Some(v);
            }
        }
    }

    /// The events that arrived within `d` (waiting all of it).
    pub fn collect_for(&mut self, d: Duration) -> Vec<serde_json::Value> {
        let deadline = Instant::now() + d;
        let mut out = Vec::new();
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.events.recv_timeout(left) {
                Ok(v) => {
                    self.seen.push(v.clone());
                    out.push(v);
                }
                Err(_) => break,
            }
        }
        out
    }

    /// Sends SIGTERM and waits (up to 5 s) for the exit status.
    pub fn stop(&mut self) -> Option<std::process::ExitStatus> {
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() && self.stop().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
