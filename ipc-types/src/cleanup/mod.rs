//! Removing what the processes of one iceoryx2 prefix left behind, and (with the `test-support`
//! feature) a test guard that fails a test which leaves anything.
//!
//! Not for the real-time path: [`cleanup`] lists directories, reads files and may wait up to a second
//! per dead node. It is for tests (`PrefixGuard`) and for operators (a stale-stack cleanup after
//! every process of a stack has stopped).
//!
//! # What iceoryx2 0.10 creates for a prefix `P`
//!
//! Found by running the bridge and the fake Go1 in prefix `t_exp_1`, killing both with SIGKILL and
//! listing the directories, and by reading iceoryx2's `config_scheme.rs`, `naming_scheme.rs` and the
//! `iceoryx2-cal` naming code. Every name is `P` followed *directly* by iceoryx2's own name (no
//! separator), then a suffix; `H` is a 40-character lower-case hex SHA-1, `N` a decimal `u128` id
//! (node, port or service id, written by `u128::to_string`, so never with a leading zero):
//!
//! | where | name | what |
//! |---|---|---|
//! | `/dev/shm` | `P H _N.dynamic` | a service's dynamic config (`H` hashes the stored Rust type) |
//! | `/dev/shm` | `P H _N.data` | a publisher's (server's, client's) data segment |
//! | `/dev/shm` | `P H _N_N.connection` | a sender-receiver connection |
//! | `/dev/shm` | `P H _N.event_mgmt` | a listener's event management segment |
//! | `/dev/shm` | `P H _node.0_10_0.global_mgmt` | the prefix's node counter (16 bytes); iceoryx2 never removes it, so one stays for every prefix that ever created a node, even after clean exits |
//! | `/tmp/iceoryx2/services` | `P H.service` | a service's static config (`H` hashes pattern and service name) |
//! | `/tmp/iceoryx2` | `P N.event` | a listener's Unix datagram socket |
//! | `/tmp/iceoryx2/nodes` | `P N.node_monitor`, `P N.node_monitor_owner_lock`, `P N.node_monitor_context` | a node's liveness lock and its companions |
//! | `/tmp/iceoryx2/nodes/N/` | `P node.details`, `P H.service_tag`, `P N.port_tag` | a node's details and the tags of its services and ports; the directory itself is named by the node id without the prefix |
//!
//! `/dev/shm` is iceoryx2's POSIX shared-memory directory (`iceoryx2_pal_configuration`), the rest
//! lies under the root path of iceoryx2's [`Config`] (`global.root-path`, default `/tmp/iceoryx2/`).
//! Names and suffixes come from that configuration where it has them (`.service`, `.details`,
//! `.service_tag`, `.port_tag`, the `services` and `nodes` directories); the rest are iceoryx2
//! internals of 0.10 and are matched by shape.
//!
//! After a SIGKILL of a process iceoryx2 leaves all of its files. The dead-node cleanup
//! ([`DeadNodeView`](iceoryx2::node::DeadNodeView)) removes the node, its ports and every service no
//! live node uses any more; what remains after that is the `global_mgmt` segment (and whatever a
//! crash in the middle of a creation left half-made). [`cleanup`] removes those files too.
//!
//! # One prefix can be the start of another
//!
//! `t_a_1` is the start of `t_a_12`, so the file `t_a_12345.event` can be `t_a_1` with id `2345` or
//! `t_a_12` with id `345`. Names containing `H _` (`/dev/shm`) or `H.service` are unambiguous: a
//! longer prefix would shift the 40 hex digits, and the character after them is `_` or `.`, never
//! hex. Names of the form `P N…` are not. They are attributed this way:
//!
//! 1. the prefixes present on the machine are collected from the unambiguous names (and from the
//!    `node.details` and `.service_tag` files, which also tell whose a node directory is);
//! 2. a `P N…` file is `P`'s when no other present prefix `Q` (one that starts with `P`, or that `P`
//!    starts with) could also have made that name; otherwise it is `P`'s if its id is a node or port id of `P` (node directories, port tags),
//!    `Q`'s if its id is one of `Q`'s, and *ambiguous* if neither (left alone and reported in
//!    [`CleanupReport::ambiguous`], never counted as a leftover).
//!
//! Two prefixes can only be confused when one is the other followed by digits only
//! (`t_bridge_moves_4242` and `t_bridge_moves_42423`, two runs of one test binary at the same time);
//! prefixes that all end in a non-digit never are. In the tests of this repository (measured with
//! `…_1` and `…_12` in `ipc-types/tests/it/cleanup.rs`) every such file was resolved by the node and port
//! ids; none stayed ambiguous.

#[cfg(feature = "test-support")]
mod guard;
mod names;
mod scan;

use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

#[cfg(feature = "test-support")]
pub use self::guard::PrefixGuard;
use self::scan::{Layout, Scan, scan};
use crate::config::{IpcConfig, Validate};
use crate::services::Svc;

/// How long [`cleanup`] waits for another cleaner of the same dead node (another thread or process).
const DEAD_NODE_TIMEOUT: Duration = Duration::from_secs(1);

/// Why a cleanup did not run or did not finish.
#[derive(Debug, thiserror::Error)]
pub enum CleanupError {
    /// The prefix is not a valid `ipc.prefix`.
    #[error("{0}")]
    BadPrefix(#[from] crate::config::ConfigError),
    /// Nodes of the prefix are alive (or cannot be checked): no file was removed.
    #[error("prefix `{prefix}` still has live nodes, no file was removed: {}", nodes.join("; "))]
    Alive {
        /// The prefix.
        prefix: String,
        /// Each live node: name, pid, executable, id.
        nodes: Vec<String>,
    },
    /// iceoryx2 could not list the nodes of the prefix.
    #[error("cannot list the iceoryx2 nodes of prefix `{prefix}`: {reason}")]
    NodeList {
        /// The prefix.
        prefix: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// A directory could not be listed.
    #[error("cannot list {}: {error}", dir.display())]
    Read {
        /// The directory.
        dir: PathBuf,
        /// OS error (in the message, so not also a `source()`).
        error: std::io::Error,
    },
    /// A file of the prefix could not be removed.
    #[error("cannot remove {}: {error}", path.display())]
    Remove {
        /// The file.
        path: PathBuf,
        /// OS error (in the message, so not also a `source()`).
        error: std::io::Error,
    },
}

/// What [`cleanup`] found and did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// The prefix.
    pub prefix: String,
    /// The prefix's files before anything was done.
    pub initial: Vec<PathBuf>,
    /// Dead nodes whose resources iceoryx2 removed.
    pub dead_nodes_cleaned: usize,
    /// Dead nodes iceoryx2 could not clean (node and iceoryx2's reason); their files are removed below.
    pub dead_nodes_failed: Vec<String>,
    /// The prefix's files left after iceoryx2's dead-node cleanup.
    pub found: Vec<PathBuf>,
    /// Of those, what was removed (files, then emptied node directories).
    pub removed: Vec<PathBuf>,
    /// Files that may belong to this prefix or to a longer one (see the module doc); left alone.
    pub ambiguous: Vec<PathBuf>,
}

impl std::fmt::Display for CleanupReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "prefix `{}`: {} files; iceoryx2 cleaned {} dead nodes ({} failed); {} files left, {} removed",
            self.prefix,
            self.initial.len(),
            self.dead_nodes_cleaned,
            self.dead_nodes_failed.len(),
            self.found.len(),
            self.removed.len()
        )?;
        for n in &self.dead_nodes_failed {
            writeln!(f, "  dead node not cleaned by iceoryx2: {n}")?;
        }
        for p in &self.removed {
            writeln!(f, "  removed {}", p.display())?;
        }
        for p in &self.ambiguous {
            writeln!(f, "  ambiguous (left alone) {}", p.display())?;
        }
        Ok(())
    }
}

/// Cleans up after the processes of `prefix`: first iceoryx2's own dead-node cleanup (each dead node
/// of the prefix, with [`DeadNodeView::blocking_remove_stale_resources`](iceoryx2::node::DeadNodeView::blocking_remove_stale_resources)),
/// then, when no node of the prefix is alive, removes every file still belonging to the prefix
/// (see the module doc for what belongs to it) and the emptied node directories.
///
/// The caller guarantees that no process of the prefix runs or starts meanwhile (a process that has
/// not created its node yet cannot be seen). A live node is detected and makes this return
/// [`CleanupError::Alive`] without removing any file (dead nodes are still cleaned by iceoryx2, which
/// is always safe).
pub fn cleanup(prefix: &str) -> Result<CleanupReport, CleanupError> {
    let config = prefix_config(prefix)?;
    let layout = Layout::of(&config);
    let before = scan(prefix, &layout)?;
    let (alive, dead) = list_nodes(prefix, &config, &layout, &before)?;

    let mut report =
        CleanupReport { prefix: prefix.to_string(), initial: before.files(), ..Default::default() };
    for view in dead {
        // Without its details iceoryx2 would clean with the global config (another prefix).
        if view.details().is_none() {
            continue;
        }
        let who = describe(&view);
        match view.blocking_remove_stale_resources(DEAD_NODE_TIMEOUT) {
            Ok(()) => report.dead_nodes_cleaned += 1,
            Err(e) => report.dead_nodes_failed.push(format!("{who}: {e:?}")),
        }
    }
    if !alive.is_empty() {
        return Err(CleanupError::Alive { prefix: prefix.to_string(), nodes: alive });
    }

    let after = scan(prefix, &layout)?;
    report.found = after.files();
    report.ambiguous = after.ambiguous.iter().cloned().collect();
    let mut first_error = None;
    for path in &report.found {
        match std::fs::remove_file(path) {
            Ok(()) => report.removed.push(path.clone()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(error) => {
                first_error.get_or_insert(CleanupError::Remove { path: path.clone(), error });
            }
        }
    }
    for dir in before.node_dirs.union(&after.node_dirs) {
        // Only empty ones: a directory still holding files is reported by `leftovers`.
        if std::fs::remove_dir(dir).is_ok() {
            report.removed.push(dir.clone());
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(report),
    }
}

/// The nodes of `prefix`: descriptions of the live ones (or those that cannot be told dead) and
/// the views of the dead ones.
fn list_nodes(
    prefix: &str,
    config: &Config,
    layout: &Layout,
    before: &Scan,
) -> Result<(Vec<String>, Vec<iceoryx2::node::DeadNodeView<Svc>>), CleanupError> {
    let mut alive = vec![];
    let mut dead = vec![];
    let monitor_suffix = config.global.node.monitor_suffix.as_bytes().to_vec();
    let ours = |id: u128| {
        let mut name = prefix.as_bytes().to_vec();
        name.extend_from_slice(id.to_string().as_bytes());
        name.extend_from_slice(&monitor_suffix);
        before.ours.contains(&layout.nodes.join(OsStr::from_bytes(&name)))
    };
    Node::<Svc>::list(config, |state| {
        match state {
            NodeState::Alive(v) if ours(v.id().value()) => alive.push(describe(&v)),
            NodeState::Dead(v) if ours(v.id().value()) => dead.push(v),
            NodeState::Inaccessible(id) if ours(id.value()) => {
                alive.push(format!("node {} (inaccessible: cannot tell whether it is alive)", id.value()))
            }
            // A monitor iceoryx2 cannot read (a crash while it was being made): alive only if the
            // process that made it still exists; otherwise its files are removed below.
            NodeState::Undefined(id) if ours(id.value()) => {
                if let Ok(pid) = id.pid::<Svc>()
                    && process_exists(pid.value())
                {
                    alive.push(format!(
                        "node {} of pid {} (unreadable state, the process exists)",
                        id.value(),
                        pid.value()
                    ))
                }
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| CleanupError::NodeList { prefix: prefix.to_string(), reason: format!("{e:?}") })?;
    Ok((alive, dead))
}

/// What lives in a prefix, looked at without changing anything (`obqac doctor`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Survey {
    /// Live nodes (a running stack or tool of this prefix), described.
    pub alive: Vec<String>,
    /// Dead nodes whose resources are still there (a crashed process).
    pub dead: usize,
    /// Files of the prefix in `/dev/shm` and the iceoryx2 directory.
    pub files: usize,
}

/// Lists the live and dead nodes and the files of `prefix`; removes nothing.
pub fn survey(prefix: &str) -> Result<Survey, CleanupError> {
    let config = prefix_config(prefix)?;
    let layout = Layout::of(&config);
    let before = scan(prefix, &layout)?;
    let (alive, dead) = list_nodes(prefix, &config, &layout, &before)?;
    Ok(Survey { alive, dead: dead.len(), files: before.files().len() })
}

/// The files that still belong to `prefix`, sorted. Ambiguous files (see the
/// module doc) are not included. A missing directory holds nothing; a directory that cannot be
/// listed is itself returned, so a check based on this never passes without looking. An invalid
/// prefix is returned as the single entry `<invalid prefix …>`.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    let config = match prefix_config(prefix) {
        Ok(c) => c,
        Err(e) => return vec![PathBuf::from(format!("<invalid prefix: {e}>"))],
    };
    match scan(prefix, &Layout::of(&config)) {
        Ok(s) => s.files(),
        Err(CleanupError::Read { dir, .. }) => vec![dir],
        Err(e) => vec![PathBuf::from(format!("<{e}>"))],
    }
}
/// iceoryx2's configuration for `prefix` (as `create_node` builds it).
fn prefix_config(prefix: &str) -> Result<Config, CleanupError> {
    IpcConfig { prefix: prefix.to_string() }.validate()?;
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = Config::global_config().clone();
    // validate() allows only [A-Za-z0-9_.-], 1..64 characters: always a valid FileName.
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| {
        crate::config::ConfigError::invalid("ipc.prefix", prefix, "a valid iceoryx2 file name")
    })?;
    Ok(config)
}

/// True when a process with this pid exists (signal 0 is delivered or refused for permission).
fn process_exists(pid: i32) -> bool {
    // SAFETY: kill with signal 0 sends nothing; it only checks that the pid exists.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

fn describe<V: NodeView>(v: &V) -> String {
    let id = v.id().value();
    match v.details() {
        Some(d) => format!(
            "node `{}` of pid {} ({}), id {id}",
            d.name().as_str(),
            d.process_id().value(),
            String::from_utf8_lossy(d.executable().as_bytes())
        ),
        None => format!("node {id} (no details)"),
    }
}
