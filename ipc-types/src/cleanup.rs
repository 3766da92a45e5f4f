//! Removing what the processes of one iceoryx2 prefix left behind, and a test guard that fails a test
//! which leaves anything.
//!
//! Not for the real-time path: [`cleanup`] lists directories, reads files and may wait up to a second
//! per dead node. It is for tests ([`PrefixGuard`]) and for operators (a stale-stack cleanup after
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
//! `…_1` and `…_12` in `ipc-types/tests/cleanup.rs`) every such file was resolved by the node and port
//! ids; none stayed ambiguous.
//!
//! # The test guard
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

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::config::{IpcConfig, Validate};
use crate::services::Svc;

/// How long [`cleanup`] waits for another cleaner of the same dead node (another thread or process).
const DEAD_NODE_TIMEOUT: Duration = Duration::from_secs(1);

/// Length of iceoryx2's SHA-1 names (hex).
const HASH_LEN: usize = 40;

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

fn std_path(p: &iceoryx2::prelude::Path) -> PathBuf {
    PathBuf::from(OsStr::from_bytes(p.as_bytes()))
}

/// Where iceoryx2 keeps the files, and the configured names.
struct Layout {
    shm: PathBuf,
    root: PathBuf,
    services: PathBuf,
    nodes: PathBuf,
    service_suffix: Vec<u8>,
    details_name: Vec<u8>,
    service_tag_suffix: Vec<u8>,
    monitor_suffix: Vec<u8>,
}

impl Layout {
    fn of(config: &Config) -> Self {
        let shm = OsStr::from_bytes(iceoryx2_pal_configuration::SHARED_MEMORY_DIRECTORY);
        let mut details_name = b"node".to_vec();
        details_name.extend_from_slice(config.global.node.static_config_suffix.as_bytes());
        Self {
            shm: PathBuf::from(shm),
            root: std_path(config.global.root_path()),
            services: std_path(&config.global.service_dir()),
            nodes: std_path(&config.global.node_dir()),
            service_suffix: config.global.service.static_config_storage_suffix.as_bytes().to_vec(),
            details_name,
            service_tag_suffix: config.global.node.service_tag_suffix.as_bytes().to_vec(),
            monitor_suffix: config.global.node.monitor_suffix.as_bytes().to_vec(),
        }
    }
}

/// What belongs to one prefix.
#[derive(Debug, Default)]
struct Scan {
    ours: BTreeSet<PathBuf>,
    ambiguous: BTreeSet<PathBuf>,
    node_dirs: BTreeSet<PathBuf>,
}

impl Scan {
    fn files(&self) -> Vec<PathBuf> {
        self.ours.iter().cloned().collect()
    }
}

/// A directory's entries: (name, is_dir). Missing directory: none.
fn list(dir: &std::path::Path) -> Result<Vec<(Vec<u8>, bool)>, CleanupError> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(error) => return Err(CleanupError::Read { dir: dir.to_path_buf(), error }),
    };
    // Entries may vanish while we read (other stacks come and go): skip what fails.
    Ok(rd
        .filter_map(Result::ok)
        .map(|e| (e.file_name().as_bytes().to_vec(), e.file_type().is_ok_and(|t| t.is_dir())))
        .collect())
}

fn is_hash(s: &[u8]) -> bool {
    s.len() == HASH_LEN && s.iter().all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(c))
}

/// `H _…` after the prefix: a dynamic storage or shared memory segment (`/dev/shm`).
fn is_typed_rest(rest: &[u8]) -> bool {
    rest.len() > HASH_LEN + 1 && is_hash(&rest[..HASH_LEN]) && rest[HASH_LEN] == b'_'
}

/// The prefix of a `P H _…` name: the one place where 40 hex digits are followed by `_` (ids are at
/// most 39 digits, so the first such place is the hash).
fn typed_owner(name: &[u8]) -> Option<&[u8]> {
    (1..name.len().saturating_sub(HASH_LEN)).find(|&i| is_typed_rest(&name[i..])).map(|i| &name[..i])
}

/// The prefix of a `P H<suffix>` name (service static config, service tag).
fn hash_suffix_owner<'a>(name: &'a [u8], suffix: &[u8]) -> Option<&'a [u8]> {
    let stem = name.strip_suffix(suffix)?;
    let split = stem.len().checked_sub(HASH_LEN).filter(|&i| i > 0)?;
    is_hash(&stem[split..]).then_some(&stem[..split])
}

/// One canonical `u128` in decimal (as `u128::to_string` writes it): its value and length.
fn canonical_id(s: &[u8]) -> Option<(u128, usize)> {
    let n = s.iter().take_while(|c| c.is_ascii_digit()).count();
    if n == 0 || (n > 1 && s[0] == b'0') {
        return None;
    }
    let v = std::str::from_utf8(&s[..n]).ok()?.parse::<u128>().ok()?;
    Some((v, n))
}

/// `N(_N|__N)*.suffix`: the rest of an id-named file; returns its first id.
fn decimal_rest(rest: &[u8]) -> Option<u128> {
    let (first, mut at) = canonical_id(rest)?;
    loop {
        let seps = rest[at..].iter().take_while(|&&c| c == b'_').count();
        if seps == 0 {
            break;
        }
        if seps > 2 {
            return None;
        }
        let (_, n) = canonical_id(&rest[at + seps..])?;
        at += seps + n;
    }
    let tail = rest[at..].strip_prefix(b".")?;
    let ok = !tail.is_empty() && tail.iter().all(|c| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.'));
    ok.then_some(first)
}

/// A node directory and who owns it.
struct NodeDir {
    path: PathBuf,
    files: Vec<Vec<u8>>,
    owner: Option<Vec<u8>>,
}

fn scan(prefix: &str, layout: &Layout) -> Result<Scan, CleanupError> {
    let p = prefix.as_bytes();
    let shm: Vec<Vec<u8>> = list(&layout.shm)?.into_iter().filter(|(_, d)| !d).map(|(n, _)| n).collect();
    let root: Vec<Vec<u8>> = list(&layout.root)?.into_iter().filter(|(_, d)| !d).map(|(n, _)| n).collect();
    let services: Vec<Vec<u8>> = list(&layout.services)?.into_iter().map(|(n, _)| n).collect();
    let mut monitors = vec![];
    let mut dirs = vec![];
    for (name, is_dir) in list(&layout.nodes)? {
        if !is_dir {
            monitors.push(name);
            continue;
        }
        let path = layout.nodes.join(OsStr::from_bytes(&name));
        let files: Vec<Vec<u8>> = list(&path)?.into_iter().map(|(n, _)| n).collect();
        let owner = files.iter().find_map(|f| {
            f.strip_suffix(layout.details_name.as_slice())
                .filter(|x| !x.is_empty())
                .or_else(|| hash_suffix_owner(f, &layout.service_tag_suffix))
                .map(<[u8]>::to_vec)
        });
        dirs.push((name, NodeDir { path, files, owner }));
    }

    // Prefixes present on the machine, and the node and port ids of each (from its node directories).
    let mut known: BTreeSet<Vec<u8>> = BTreeSet::new();
    known.extend(shm.iter().chain(&root).filter_map(|n| typed_owner(n)).map(<[u8]>::to_vec));
    known.extend(
        services.iter().filter_map(|n| hash_suffix_owner(n, &layout.service_suffix)).map(<[u8]>::to_vec),
    );
    // (prefix, is a node id) -> ids; monitors are named by node ids, the rest by port ids.
    let mut ids: BTreeSet<(Vec<u8>, bool, u128)> = BTreeSet::new();
    for (name, dir) in &dirs {
        let Some(owner) = &dir.owner else { continue };
        known.insert(owner.clone());
        if let Some((id, n)) = canonical_id(name)
            && n == name.len()
        {
            ids.insert((owner.clone(), true, id));
        }
        for f in &dir.files {
            if let Some(first) = f.strip_prefix(owner.as_slice()).and_then(decimal_rest) {
                ids.insert((owner.clone(), false, first));
            }
        }
    }

    let mut out = Scan::default();
    // `P N…` names: ours, someone else's, or ambiguous.
    let is_monitor = |name: &[u8]| {
        name.windows(layout.monitor_suffix.len()).any(|w| w == layout.monitor_suffix.as_slice())
    };
    // Some(true): ours, Some(false): another prefix's, None: ambiguous.
    let decide = |name: &[u8], first: u128| -> Option<bool> {
        // Another present prefix that starts with ours, or that ours starts with, and that could
        // also have made this name.
        let rivals: Vec<(&Vec<u8>, u128)> = known
            .iter()
            .filter(|q| q.as_slice() != p && (q.starts_with(p) || p.starts_with(q)) && name.starts_with(q))
            .filter_map(|q| decimal_rest(&name[q.len()..]).map(|id| (q, id)))
            .collect();
        if rivals.is_empty() {
            return Some(true);
        }
        let node = is_monitor(name);
        let mine = |q: &[u8], id: u128| ids.contains(&(q.to_vec(), node, id));
        match (mine(p, first), rivals.iter().any(|(q, id)| mine(q, *id))) {
            (true, false) => Some(true),
            (false, true) => Some(false),
            _ => None,
        }
    };
    let id_named = |out: &mut Scan, path: PathBuf, name: &[u8], first: u128| match decide(name, first) {
        Some(true) => {
            out.ours.insert(path);
        }
        Some(false) => {}
        None => {
            out.ambiguous.insert(path);
        }
    };
    for (dir, names) in [(&layout.shm, &shm), (&layout.root, &root)] {
        for name in names {
            let Some(rest) = name.strip_prefix(p) else { continue };
            let path = dir.join(OsStr::from_bytes(name));
            if is_typed_rest(rest) {
                out.ours.insert(path);
            } else if let Some(first) = decimal_rest(rest) {
                id_named(&mut out, path, name, first);
            }
        }
    }
    for name in &services {
        if hash_suffix_owner(name, &layout.service_suffix) == Some(p) {
            out.ours.insert(layout.services.join(OsStr::from_bytes(name)));
        }
    }
    for name in &monitors {
        if let Some(first) = name.strip_prefix(p).and_then(decimal_rest) {
            id_named(&mut out, layout.nodes.join(OsStr::from_bytes(name)), name, first);
        }
    }
    for (_, dir) in &dirs {
        match &dir.owner {
            Some(owner) if owner.as_slice() == p => {
                out.node_dirs.insert(dir.path.clone());
                for f in dir.files.iter().filter(|f| f.starts_with(p)) {
                    out.ours.insert(dir.path.join(OsStr::from_bytes(f)));
                }
            }
            Some(_) => {}
            // Details already gone: port tags are `P N.port_tag`, attributed like any id name.
            None => {
                for f in &dir.files {
                    if let Some(first) = f.strip_prefix(p).and_then(decimal_rest) {
                        id_named(&mut out, dir.path.join(OsStr::from_bytes(f)), f, first);
                    }
                }
            }
        }
    }
    // Node directories that held any of our files are emptied by the cleanup: remove them too.
    let in_node_dir: Vec<PathBuf> = out
        .ours
        .iter()
        .filter_map(|f| f.parent())
        .filter(|d| d.parent() == Some(layout.nodes.as_path()))
        .map(std::path::Path::to_path_buf)
        .collect();
    out.node_dirs.extend(in_node_dir);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "0354a209029e7d094a819e2d4030ea331e6caaf0";

    #[test]
    fn typed_names_are_unambiguous() {
        let a = format!("t_a_1{H}_237684901971401113543896990830.data");
        assert!(is_typed_rest(&a.as_bytes()[5..]));
        assert_eq!(typed_owner(a.as_bytes()), Some(&b"t_a_1"[..]));
        // a longer prefix shifts the hash: `t_a_1` sees "2" + 39 hex digits, then a hex digit
        let b = format!("t_a_12{H}_5.dynamic");
        assert!(!is_typed_rest(&b.as_bytes()[5..]));
        assert_eq!(typed_owner(b.as_bytes()), Some(&b"t_a_12"[..]));
        let g = format!("t_a_1{H}_node.0_10_0.global_mgmt");
        assert_eq!(typed_owner(g.as_bytes()), Some(&b"t_a_1"[..]));
        // a prefix that ends in hex digits
        let c = format!("t_abc{H}_1.data");
        assert_eq!(typed_owner(c.as_bytes()), Some(&b"t_abc"[..]));
    }

    #[test]
    fn service_names_need_exactly_the_hash() {
        let s = format!("t_a_1{H}.service");
        assert_eq!(hash_suffix_owner(s.as_bytes(), b".service"), Some(&b"t_a_1"[..]));
        let t = format!("t_a_12{H}.service");
        assert_eq!(hash_suffix_owner(t.as_bytes(), b".service"), Some(&b"t_a_12"[..]));
        assert_eq!(hash_suffix_owner(format!("{H}.service").as_bytes(), b".service"), None);
    }

    #[test]
    fn id_names_follow_u128_to_string() {
        assert_eq!(
            decimal_rest(b"316913064504083719492078666862.event"),
            Some(316913064504083719492078666862)
        );
        assert_eq!(
            decimal_rest(b"414446961791046202164334.node_monitor_owner_lock"),
            Some(414446961791046202164334)
        );
        assert_eq!(decimal_rest(b"12_34.connection"), Some(12));
        assert_eq!(decimal_rest(b"12__3.data"), Some(12));
        assert_eq!(decimal_rest(b"0.port_tag"), Some(0));
        for bad in
            [&b"012.event"[..], b"12.", b"12", b"_12.event", b"12___3.data", b"12_03.connection", b"x1.event"]
        {
            assert_eq!(decimal_rest(bad), None, "{}", String::from_utf8_lossy(bad));
        }
        // more than u128
        assert_eq!(decimal_rest(b"999999999999999999999999999999999999999999.event"), None);
    }

    #[test]
    fn scan_attributes_digit_extended_prefixes() {
        let tmp = std::env::temp_dir().join(format!("obqac_cleanup_unit_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        let layout = Layout {
            shm: tmp.join("shm"),
            root: tmp.join("root"),
            services: tmp.join("root/services"),
            nodes: tmp.join("root/nodes"),
            service_suffix: b".service".to_vec(),
            details_name: b"node.details".to_vec(),
            service_tag_suffix: b".service_tag".to_vec(),
            monitor_suffix: b".node_monitor".to_vec(),
        };
        for d in [&layout.shm, &layout.services, &layout.nodes.join("77"), &layout.nodes.join("345")] {
            std::fs::create_dir_all(d).unwrap();
        }
        let touch = |dir: &PathBuf, name: &str| std::fs::write(dir.join(name), b"").unwrap();
        // prefix t_a_1 with node 77 and port 2345, prefix t_a_12 with node 345 and port 999
        touch(&layout.shm, &format!("t_a_1{H}_node.0_10_0.global_mgmt"));
        touch(&layout.shm, &format!("t_a_12{H}_node.0_10_0.global_mgmt"));
        touch(&layout.nodes.join("77"), "t_a_1node.details");
        touch(&layout.nodes.join("77"), "t_a_12345.port_tag");
        touch(&layout.nodes.join("345"), "t_a_12node.details");
        touch(&layout.nodes.join("345"), "t_a_12999.port_tag");
        touch(&layout.nodes, "t_a_177.node_monitor");
        touch(&layout.nodes, "t_a_12345.node_monitor"); // node 345 of t_a_12 (t_a_1 has no node 2345)
        touch(&layout.root, "t_a_12345.event"); // port 2345 of t_a_1 (t_a_12 has no port 345)
        touch(&layout.root, "t_a_12999.event"); // port 999 of t_a_12 (t_a_1 has no port 2999)
        touch(&layout.root, "t_a_12555.event"); // nobody's id: t_a_1 2555 or t_a_12 555
        touch(&layout.root, "t_a_1555.event"); // t_a_12 cannot make this name
        touch(&layout.root, "t_a_108.event"); // t_a_1 with id 08? ids have no leading zero
        touch(&layout.root, "t_a_1x.event"); // not an iceoryx2 name of t_a_1

        let names = |s: &BTreeSet<PathBuf>| -> Vec<String> {
            s.iter().map(|p| p.strip_prefix(&tmp).unwrap().display().to_string()).collect()
        };
        let a = scan("t_a_1", &layout).unwrap();
        assert_eq!(
            names(&a.ours),
            [
                "root/nodes/77/t_a_12345.port_tag",
                "root/nodes/77/t_a_1node.details",
                "root/nodes/t_a_177.node_monitor",
                "root/t_a_12345.event",
                "root/t_a_1555.event",
                &format!("shm/t_a_1{H}_node.0_10_0.global_mgmt"),
            ]
        );
        assert_eq!(names(&a.ambiguous), ["root/t_a_12555.event"]);
        assert_eq!(names(&a.node_dirs), ["root/nodes/77"]);
        let b = scan("t_a_12", &layout).unwrap();
        assert_eq!(
            names(&b.ours),
            [
                "root/nodes/345/t_a_12999.port_tag",
                "root/nodes/345/t_a_12node.details",
                "root/nodes/t_a_12345.node_monitor",
                "root/t_a_12999.event",
                &format!("shm/t_a_12{H}_node.0_10_0.global_mgmt"),
            ]
        );
        assert_eq!(names(&b.ambiguous), ["root/t_a_12555.event"]);
        assert_eq!(names(&b.node_dirs), ["root/nodes/345"]);
        std::fs::remove_dir_all(&tmp).unwrap();
    }
}
