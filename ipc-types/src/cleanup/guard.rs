//! The test guard: cleans up a test's prefix when it drops and fails the test when anything is
//! left. Test code only (feature `test-support`), so shipped binaries never carry a panicking drop.
//!
//! ```no_run
//! use obqac_ipc::cleanup::PrefixGuard;
//!
//! struct Stack {
//!     children: Vec<std::process::Child>,
//!     // Fields drop in declaration order, after `Drop::drop` of the struct: keep the guard last.
//!     guard: PrefixGuard,
//! }
//!
//! impl Drop for Stack {
//!     fn drop(&mut self) {
//!         for c in &mut self.children {
//!             let _ = c.kill();
//!             let _ = c.wait(); // reaped: its node is dead, not alive
//!         }
//!         // the guard (a field) drops after this: cleanup, then the leftovers check
//!     }
//! }
//! ```
//!
//! or, in a test without a harness, as the *first* local (locals drop in reverse order):
//!
//! ```no_run
//! # use obqac_ipc::{IpcConfig, cleanup::PrefixGuard, create_node};
//! let guard = PrefixGuard::new(format!("t_demo_{}", std::process::id()));
//! let ipc: IpcConfig = guard.ipc();
//! let node = create_node(&ipc, "test").unwrap(); // dropped before `guard`
//! ```
//!
//! Rules: every process of the prefix must have exited and been waited for (`Child::wait`) and every
//! node, port and service handle of the test process itself must be dropped before the guard drops;
//! bind it to a name (`let guard` or `let _guard`; `let _ = PrefixGuard::new(..)` drops it at once).

use super::{CleanupReport, cleanup, leftovers};
use crate::config::IpcConfig;

/// Cleans up a test's iceoryx2 prefix when dropped and fails the test when anything is left.
///
/// On drop it runs [`cleanup`] and then [`leftovers`]; if a node of the prefix is still alive, a
/// file cannot be removed or anything is left, it panics with the list (only prints it when the
/// thread is already panicking, so a failing test keeps its own message and does not abort).
///
/// **Drop order**: every process of the prefix must have exited *and been waited for*, and every
/// iceoryx2 node, port and service handle of the test process in this prefix must be dropped, before
/// the guard drops. Locals drop in reverse order of declaration: create the guard first (or make it
/// the last field of the harness struct whose `Drop` kills and waits for the children; fields drop
/// after the struct's own `drop`). Bind it to a name: `let _ = PrefixGuard::new(..)` drops it at once.
///
/// ```no_run
/// use obqac_ipc::cleanup::PrefixGuard;
/// let guard = PrefixGuard::new(format!("t_mine_{}", std::process::id()));
/// let ipc = guard.ipc(); // [ipc] prefix for the config file of the processes
/// // ... spawn processes, kill and wait for them, drop nodes ...
/// drop(guard); // or at the end of the scope: cleanup, then panics if anything is left
/// ```
#[must_use = "the guard checks when it drops: bind it to a name (`let _guard = ..`), `let _ = ..` drops it at once"]
#[derive(Debug)]
pub struct PrefixGuard {
    prefix: String,
    armed: bool,
}

impl PrefixGuard {
    /// A guard for `prefix` (an `ipc.prefix`). Nothing happens until it drops.
    pub fn new(prefix: impl Into<String>) -> Self {
        Self { prefix: prefix.into(), armed: true }
    }

    /// The guarded prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `[ipc]` with the guarded prefix.
    pub fn ipc(&self) -> IpcConfig {
        IpcConfig { prefix: self.prefix.clone() }
    }

    /// Runs the drop-time check now: the cleanup's report, or the message the drop would panic with.
    pub fn finish(mut self) -> Result<CleanupReport, String> {
        self.armed = false;
        check(&self.prefix)
    }
}

impl Drop for PrefixGuard {
    fn drop(&mut self) {
        if !self.armed {
            return;
        }
        match check(&self.prefix) {
            Ok(report) => {
                if !report.ambiguous.is_empty() {
                    eprintln!("note: {report}");
                }
            }
            Err(msg) if std::thread::panicking() => eprintln!("{msg}"),
            Err(msg) => panic!("{msg}"),
        }
    }
}

fn check(prefix: &str) -> Result<CleanupReport, String> {
    let report = cleanup(prefix).map_err(|e| format!("iceoryx2 litter check of prefix `{prefix}`: {e}"))?;
    let left = leftovers(prefix);
    if left.is_empty() {
        return Ok(report);
    }
    let list: Vec<String> = left.iter().map(|p| format!("  {}", p.display())).collect();
    Err(format!(
        "iceoryx2 prefix `{prefix}` left {} files after its cleanup:\n{}\n{report}",
        left.len(),
        list.join("\n")
    ))
}
