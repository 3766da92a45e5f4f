//! Shared harness: a private stack (config file, iceoryx2 prefix, DDS domain) and the processes.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use obqac_ipc::cleanup::PrefixGuard;
use obqac_ipc::{IpcConfig, VelocityCommand, mono_ns};

use crate::peer::DomainLease;

pub const BRIDGE: &str = env!("CARGO_BIN_EXE_obqac-go2-bridge");
pub const FAKE_GO2: &str = env!("CARGO_BIN_EXE_obqac-fake-go2");
pub const MS: u64 = 1_000_000;

/// A private stack: a config file with its own iceoryx2 prefix and DDS domain on `lo`. Declare it
/// before the stack's processes and nodes (it cleans the prefix when it drops, last).
pub struct Stack {
    pub name: String,
    pub ipc: IpcConfig,
    pub config: PathBuf,
    pub domain: DomainLease,
    _guard: PrefixGuard,
}

impl Stack {
    /// `sections` is TOML appended after `[ipc]` and `[go2]` (more `[go2]` keys go in `go2`).
    pub fn new(name: &str, go2: &str, sections: &str) -> Self {
        let pid = std::process::id();
        let guard = PrefixGuard::new(format!("t_go2_{name}_{pid}"));
        let ipc = guard.ipc();
        let domain = DomainLease::take();
        let config = std::env::temp_dir().join(format!("obqac_go2_{name}_{pid}.toml"));
        let text = format!(
            "[ipc]\nprefix = \"{}\"\n\n[go2]\ndomain_id = {}\nnetwork_interface = \"lo\"\n{go2}\n\n{sections}\n",
            ipc.prefix, domain.id
        );
        std::fs::write(&config, text).unwrap();
        Self { name: name.to_string(), ipc, config, domain, _guard: guard }
    }

    fn log_path(&self, what: &str) -> PathBuf {
        std::env::temp_dir().join(format!("obqac_go2_{}_{}_{what}.log", self.name, std::process::id()))
    }

    pub fn bridge(&self) -> Proc {
        Proc::spawn(BRIDGE, &self.config, self.log_path("bridge"))
    }

    pub fn fake_go2(&self) -> Proc {
        Proc::spawn(FAKE_GO2, &self.config, self.log_path("fake_go2"))
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.config);
    }
}

/// A spawned binary, stopped (SIGTERM, then SIGKILL) when dropped.
pub struct Proc {
    child: Option<Child>,
    pub log: PathBuf,
}

impl Proc {
    /// Starts `bin --config config` and waits for its `ready on ...` line.
    pub fn spawn(bin: &str, config: &Path, log: PathBuf) -> Self {
        let mut child = Command::new(bin)
            .arg("--config")
            .arg(config)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let proc = Self { child: Some(child), log };
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(line) if line.starts_with("ready on ") => proc,
            other => panic!("{bin} did not get ready ({other:?}); log:\n{}", proc.log_text()),
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(self.pid(), sig) };
    }

    /// Waits up to `timeout` for the exit status.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        wait_for(timeout, || self.child.as_mut().unwrap().try_wait().unwrap())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let Some(mut child) = self.child.take() else { return };
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        if wait_for(Duration::from_secs(2), || child.try_wait().ok().flatten()).is_none() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Calls `f` every millisecond until it returns `Some` or `timeout` passes.
pub fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A fresh command `u = (omega_z, v_x, v_y, v_z)`, valid for a second.
pub fn command(seq: u64, u: [f64; 4]) -> VelocityCommand {
    let now = mono_ns();
    VelocityCommand {
        seq,
        t_computed_ns: now,
        valid_until_ns: now + 1_000 * MS,
        u,
        body_height_m: f64::NAN,
        ..VelocityCommand::default()
    }
}
