//! Child processes of a launched stack: spawned with their output in a log file, signalled, reaped,
//! and stopped on drop so that nothing outlives the launcher.
//!
//! Each child runs in a process group of its own (a terminal's Ctrl-C reaches the launcher only,
//! which then stops the stack in order) and asks the kernel for SIGTERM when the launcher dies
//! (`PR_SET_PDEATHSIG`), so even a SIGKILLed launcher leaves no process behind and each child
//! still closes its files. The death signal follows the thread that spawned the child: spawn
//! from a thread that outlives the stack (the main thread, or the test's own thread).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A running child process of the stack.
pub struct Proc {
    name: String,
    child: std::process::Child,
    log: PathBuf,
    status: Option<ExitStatus>,
}

/// Where the stack's executables are: next to the running executable (the `obqac` binary, or a test
/// binary in `target/<profile>/deps/`, whose parent holds the package binaries).
pub fn find_binary(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [dir.join(name), dir.parent()?.join(name)].into_iter().find(|p| p.is_file())
}

/// A `cargo` command for building more of the workspace from a program `cargo run` started. It
/// drops the variables `cargo run` sets for that program (`CARGO_PKG_*`, `CARGO_BIN_NAME`, ...):
/// crates that read such a variable at compile time would otherwise see it change and be
/// compiled again, with everything that depends on them.
pub fn cargo_command() -> Command {
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    const SET_FOR_THE_PROGRAM: [&str; 5] =
        ["CARGO_PKG_", "CARGO_BIN_", "CARGO_CRATE_", "CARGO_MANIFEST_", "CARGO_PRIMARY_PACKAGE"];
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        if SET_FOR_THE_PROGRAM.iter().any(|p| k.starts_with(p)) {
            cmd.env_remove(&key);
        }
    }
    cmd
}

/// For tests: the path of the stack's executable `name` ([`find_binary`]). `cargo test
/// --workspace` builds every binary before any test runs; a test of one package alone (`cargo test
/// -p obqac`) finds some missing, and then the workspace's binaries are built here, once.
pub fn test_binary(name: &str) -> PathBuf {
    static BUILD: std::sync::Once = std::sync::Once::new();
    if find_binary(name).is_none() {
        BUILD.call_once(|| {
            let status = cargo_command()
                .args(["build", "--workspace", "--bins"])
                .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
                .status()
                .expect("running cargo build");
            assert!(status.success(), "cargo build of the stack's binaries failed");
        });
    }
    find_binary(name).unwrap_or_else(|| panic!("{name} not found next to the test binary"))
}

impl Proc {
    /// Spawns `exe args...` with stdout and stderr appended to `log_dir/<name>.log`.
    pub fn spawn(
        name: &str,
        exe: &Path,
        args: &[String],
        log_dir: &Path,
        env: &[(&str, &str)],
    ) -> std::io::Result<Self> {
        let log = log_dir.join(format!("{name}.log"));
        let out = File::create(&log)?;
        let err = out.try_clone()?;
        let mut cmd = Command::new(exe);
        cmd.args(args).stdin(Stdio::null()).stdout(out).stderr(err);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let launcher = std::process::id() as libc::pid_t;
        // SAFETY: only async-signal-safe calls (setpgid, prctl, getppid) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                if libc::setpgid(0, 0) != 0
                    || libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                // The launcher died before the request took effect: nobody will signal us.
                if libc::getppid() != launcher {
                    return Err(std::io::Error::other("the launcher exited during start-up"));
                }
                Ok(())
            });
        }
        let child = cmd.spawn()?;
        Ok(Self { name: name.to_string(), child, log, status: None })
    }

    /// The process name given at spawn.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Operating-system process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status if the process has ended (reaps it).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Sends a signal (e.g. `libc::SIGTERM`).
    pub fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own child's pid; the child is not reaped yet, so the pid is ours.
            unsafe { libc::kill(self.child.id() as i32, sig) };
        }
    }

    /// Waits up to `timeout` for the process to end.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.exited()
    }

    /// SIGTERM, then SIGKILL if it has not ended within `grace`. Returns the exit status.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        self.signal(libc::SIGTERM);
        if let Some(s) = self.wait_timeout(grace) {
            return Some(s);
        }
        self.kill();
        self.exited()
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        if self.exited().is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// The last `max_bytes` of the process's log.
    pub fn log_tail(&self, max_bytes: u64) -> String {
        let mut text = String::new();
        if let Ok(mut f) = File::open(&self.log) {
            let len = f.metadata().map(|m| m.len()).unwrap_or(0);
            let _ = f.seek(SeekFrom::Start(len.saturating_sub(max_bytes)));
            let _ = f.read_to_string(&mut text);
        }
        text
    }

    /// Path of the process's log file.
    pub fn log_path(&self) -> &Path {
        &self.log
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A free UDP port on 127.0.0.1 (bound and released; another process could take it in between, which
/// is unlikely enough for tests and demos).
pub fn free_udp_port() -> std::io::Result<u16> {
    let s = std::net::UdpSocket::bind("127.0.0.1:0")?;
    Ok(s.local_addr()?.port())
}

/// Polls `cond` every 5 ms until it holds or `timeout` passes.
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    loop {
        if cond() {
            return true;
        }
        if t0.elapsed() >= timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
