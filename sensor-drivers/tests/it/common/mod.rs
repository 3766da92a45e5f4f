//! Shared helpers of the process-level tests: a temp dir with a config file and a unique
//! iceoryx2 prefix, spawned binaries killed on drop, and polling with deadlines.
//!
//! Each [`Stack`] guards its prefix ([`PrefixGuard`]): after it has killed and reaped its children
//! it cleans up what the prefix left in `/dev/shm` and `/tmp/iceoryx2`, and fails the test if
//! anything stays. The test's own iceoryx2 nodes in the prefix must drop first: declare them after
//! the stack.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use obqac_ipc::cleanup::PrefixGuard;

/// A test's processes and files. Children are killed and reaped on drop, even on panic; then the
/// prefix is cleaned and checked for leftovers.
pub struct Stack {
    pub dir: tempfile::TempDir,
    pub config: PathBuf,
    pub prefix: String,
    children: Vec<(String, Child)>,
    /// Last field: fields drop after `Drop::drop` (which reaps the children), in this order.
    _guard: PrefixGuard,
}

impl Stack {
    /// A temp dir with `config.toml` = `[ipc] prefix = "t_sens_<name>_<pid>"` + `extra`, where
    /// `@DIR@` in `extra` is replaced by the temp dir.
    pub fn new(name: &str, extra: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let prefix = format!("t_sens_{name}_{}", std::process::id());
        let text = format!(
            "[ipc]\nprefix = \"{prefix}\"\n{}",
            extra.replace("@DIR@", &dir.path().display().to_string())
        );
        let config = dir.path().join("config.toml");
        std::fs::write(&config, text).unwrap();
        let _guard = PrefixGuard::new(prefix.as_str());
        Self { dir, config, prefix, children: vec![], _guard }
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Spawns `exe --config <config> args...`, stderr to `<name>.log` in the temp dir.
    pub fn spawn(&mut self, name: &str, exe: &str, args: &[&str]) {
        self.spawn_env(name, exe, args, &[]);
    }

    /// [`Stack::spawn`] with extra environment variables.
    pub fn spawn_env(&mut self, name: &str, exe: &str, args: &[&str], env: &[(&str, &str)]) {
        let log = std::fs::File::create(self.path(&format!("{name}.log"))).unwrap();
        let child = Command::new(exe)
            .arg("--config")
            .arg(&self.config)
            .args(args)
            .env("RUST_LOG", "info")
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {exe}: {e}"));
        self.children.push((name.to_string(), child));
    }

    /// The pid of the child named `name`.
    pub fn pid(&self, name: &str) -> u32 {
        self.children.iter().find(|(n, _)| n == name).map(|(_, c)| c.id()).expect(name)
    }

    /// Waits up to `timeout` for the child named `name` to exit; its status if it did.
    pub fn wait_exit(&mut self, name: &str, timeout: Duration) -> Option<std::process::ExitStatus> {
        let end = Instant::now() + timeout;
        let (_, c) = self.children.iter_mut().find(|(n, _)| n == name).expect(name);
        while Instant::now() < end {
            if let Some(st) = c.try_wait().unwrap() {
                return Some(st);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }

    /// Panics (with the logs) if a child exited.
    pub fn assert_alive(&mut self) {
        for (name, c) in &mut self.children {
            if let Some(status) = c.try_wait().unwrap() {
                panic!(
                    "{name} exited with {status}; log:\n{}",
                    read_log(&self.dir.path().join(format!("{name}.log")))
                );
            }
        }
    }

    /// All logs, for failure messages.
    pub fn logs(&self) -> String {
        self.children
            .iter()
            .map(|(n, _)| format!("--- {n}\n{}", read_log(&self.dir.path().join(format!("{n}.log")))))
            .collect()
    }
}

fn read_log(p: &Path) -> String {
    let s = std::fs::read_to_string(p).unwrap_or_default();
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(40)..].join("\n")
}

impl Drop for Stack {
    fn drop(&mut self) {
        for (_, c) in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Polls `f` until it returns true or `timeout` passes; returns whether it succeeded.
pub fn poll_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    f()
}

/// Wrapped angle difference.
pub fn ang_diff(a: f64, b: f64) -> f64 {
    obqac_sensors::frames::wrap_pi(a - b)
}
