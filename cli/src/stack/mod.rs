//! Launches the whole stack as separate processes from the same build (fake Go1, simulated sensors
//! on pseudo-terminals, GPS and IMU drivers, the bridge over loopback UDP, the controller) inside a
//! private iceoryx2 prefix, for `obqac demo` and the hardware-in-the-loop tests. With `[robot] kind =
//! "go2"` the fake Go2 and the Go2 bridge take the Go1's places, over DDS on loopback in a domain
//! of the stack's own.

pub mod config;
pub mod interrupt;
pub mod observe;
pub mod process;
pub mod remote;

use std::path::PathBuf;
use std::time::Duration;

pub use config::{DEMO_DATUM, RobotConfig, RobotKind, StackSpec};
pub use interrupt::Interrupt;
pub use observe::Observer;
pub use process::{Proc, cargo_command, find_binary, free_udp_port, test_binary, wait_until};
pub use remote::FakeRemote;

/// The processes of a stack, in start order.
pub const PROCESSES: [&str; 6] =
    ["obqac-fake-go1", "obqac-fake-sensors", "obqac-gps", "obqac-imu", "obqac-bridge", "obqac-controller"];

/// The processes of a Go2 stack, in start order (the robot first and the bridge fifth, as above).
pub const GO2_PROCESSES: [&str; 6] = [
    "obqac-fake-go2",
    "obqac-fake-sensors",
    "obqac-gps",
    "obqac-imu",
    "obqac-go2-bridge",
    "obqac-controller",
];

/// A problem launching or running the stack.
#[derive(Debug, thiserror::Error)]
pub enum StackError {
    /// A binary of the stack was not found next to this executable.
    #[error(
        "cannot find {0} next to this executable: build the workspace first (cargo build --release --workspace)"
    )]
    MissingBinary(String),
    /// A process could not be spawned.
    #[error("cannot start {name}: {reason}")]
    Spawn {
        /// Process.
        name: String,
        /// OS error.
        reason: String,
    },
    /// A process ended while the stack was running.
    #[error("{name} exited unexpectedly ({status}); last log lines:\n{log}")]
    Died {
        /// Process.
        name: String,
        /// Exit status.
        status: String,
        /// Tail of its log.
        log: String,
    },
    /// I/O on the run folder.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// How long each process may take to exit on SIGTERM when a stack is dropped (its recording closed).
pub const DROP_GRACE: Duration = Duration::from_secs(3);

/// A running stack; dropping it stops every process (SIGTERM in reverse start order, SIGKILL after
/// [`DROP_GRACE`]) and removes the prefix's shared memory, on a panic too.
pub struct Stack {
    /// The specification it was started from.
    pub spec: StackSpec,
    /// The configuration file every process reads.
    pub config_path: PathBuf,
    procs: Vec<Proc>,
}

impl Stack {
    /// Writes the configuration into `spec.run_dir` and starts the processes in order.
    pub fn launch(spec: StackSpec) -> Result<Self, StackError> {
        std::fs::create_dir_all(&spec.run_dir)?;
        let config_path = spec.run_dir.join("obqac.toml");
        std::fs::write(&config_path, spec.toml())?;
        let mut stack = Self { spec, config_path, procs: Vec::new() };
        for name in stack.spec.processes() {
            stack.start(name)?;
        }
        Ok(stack)
    }

    /// Starts (or restarts) one process of the stack.
    pub fn start(&mut self, name: &str) -> Result<(), StackError> {
        let exe = find_binary(name).ok_or_else(|| StackError::MissingBinary(name.to_string()))?;
        let args = vec!["--config".to_string(), self.config_path.display().to_string()];
        let log_env = [("RUST_LOG", "info")];
        let p = Proc::spawn(name, &exe, &args, &self.spec.run_dir, &log_env)
            .map_err(|e| StackError::Spawn { name: name.to_string(), reason: e.to_string() })?;
        self.procs.retain(|q| q.name() != name);
        self.procs.push(p);
        Ok(())
    }

    /// SIGKILLs the process called `name` and forgets it (a fault injection: the rest keeps running,
    /// and [`Stack::check_alive`] no longer reports it). Returns false if it was not running.
    pub fn kill(&mut self, name: &str) -> bool {
        let before = self.procs.len();
        self.procs.retain(|p| p.name() != name);
        before != self.procs.len()
    }

    /// SIGTERMs the process called `name`, waits up to `grace` and forgets it; returns its exit status.
    pub fn terminate(&mut self, name: &str, grace: Duration) -> Option<std::process::ExitStatus> {
        let idx = self.procs.iter().position(|p| p.name() == name)?;
        let mut p = self.procs.remove(idx);
        p.stop(grace)
    }

    /// The process called `name`, if started.
    pub fn proc(&mut self, name: &str) -> Option<&mut Proc> {
        self.procs.iter_mut().find(|p| p.name() == name)
    }

    /// Fails with the first process that has ended.
    pub fn check_alive(&mut self) -> Result<(), StackError> {
        for p in &mut self.procs {
            if let Some(status) = p.exited() {
                return Err(StackError::Died {
                    name: p.name().to_string(),
                    status: status.to_string(),
                    log: p.log_tail(2000),
                });
            }
        }
        Ok(())
    }

    /// Stops every process in reverse start order with SIGTERM (SIGKILL after `grace`); returns the
    /// processes that did not exit with status 0.
    pub fn shutdown(&mut self, grace: Duration) -> Vec<(String, String)> {
        let mut bad = Vec::new();
        while let Some(mut p) = self.procs.pop() {
            match p.stop(grace) {
                Some(s) if s.success() => {}
                s => bad.push((p.name().to_string(), s.map_or("killed".to_string(), |s| s.to_string()))),
            }
        }
        remove_shared_memory(&self.spec.prefix);
        bad
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        self.shutdown(DROP_GRACE);
    }
}

/// Removes what iceoryx2 may leave of a prefix once all its processes are gone (iceoryx2's own
/// dead-node cleanup, then the files it leaves; see `obqac_ipc::cleanup`). Best effort: nothing
/// is removed while a node of the prefix is still alive (e.g. an observer still open).
pub fn remove_shared_memory(prefix: &str) {
    if let Err(e) = obqac_ipc::cleanup::cleanup(prefix) {
        tracing::debug!("iceoryx2 cleanup of prefix `{prefix}`: {e}");
    }
}
