//! `obqac_ipc::cleanup` against real litter: a child process (this test binary, re-run as
//! [`child_holding_services`]) creates a node, ports and services in a prefix and is killed with
//! SIGKILL; the cleanup must remove everything of that prefix and nothing of another prefix, even one
//! that starts with the same characters (`…_1` and `…_12`).

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use obqac_ipc::cleanup::{CleanupError, PrefixGuard, cleanup, leftovers};
use obqac_ipc::services::{GNSS_FIX, VELOCITY_COMMAND};
use obqac_ipc::{CtlServer, GnssFix, IpcConfig, TopicPublisher, TopicSubscriber, create_node};

const CHILD_ENV: &str = "OBQAC_CLEANUP_TEST_CHILD_PREFIX";
const READY: &str = "cleanup child ready";

/// Not a test of its own: the body of the child process when [`CHILD_ENV`] is set (a no-op otherwise).
/// Holds a publisher and two subscribers (one connected), a listener and a server, says `ready`,
/// and waits to be killed (it exits by itself when its parent goes away).
#[test]
fn child_holding_services() {
    let Ok(prefix) = std::env::var(CHILD_ENV) else { return };
    let ipc = IpcConfig { prefix };
    let node = create_node(&ipc, "cleanup_child").unwrap();
    let publisher = TopicPublisher::new(&node, GNSS_FIX).unwrap();
    let fixes = TopicSubscriber::new(&node, GNSS_FIX).unwrap();
    let _commands = TopicSubscriber::new(&node, VELOCITY_COMMAND).unwrap();
    let _server = CtlServer::new(&node).unwrap();
    publisher.publish(GnssFix { seq: 1, ..GnssFix::default() }).unwrap();
    assert!(fixes.next().unwrap().is_some(), "the connection exists");
    // libtest has printed `test child_holding_services ... ` without a newline before this.
    println!("\n{READY}");
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    while unsafe { libc::getppid() } == parent {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The child process, killed with SIGKILL and reaped when dropped.
struct Holder(Child);

impl Holder {
    fn spawn(prefix: &str) -> Self {
        // libtest names a test by its module path without the crate: `cleanup::child_...`.
        let module = module_path!().split_once("::").map_or("", |(_, m)| m);
        let test = format!("{module}::child_holding_services");
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", &test, "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, prefix)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let holder = Self(child);
        loop {
            match rx.recv_timeout(Duration::from_secs(30)) {
                Ok(line) if line == READY => return holder,
                Ok(_) => {}
                Err(e) => panic!("the child in `{prefix}` never got ready: {e}"),
            }
        }
    }

    fn pid(&self) -> u32 {
        self.0.id()
    }
}

impl Drop for Holder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Every file in iceoryx2's directories whose name starts with `text`.
fn starting_with(text: &str) -> Vec<PathBuf> {
    let mut dirs = vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from("/tmp/iceoryx2"),
        PathBuf::from("/tmp/iceoryx2/services"),
    ];
    let nodes = PathBuf::from("/tmp/iceoryx2/nodes");
    dirs.push(nodes.clone());
    dirs.extend(
        std::fs::read_dir(&nodes).unwrap().filter_map(Result::ok).map(|e| e.path()).filter(|p| p.is_dir()),
    );
    let mut out = vec![];
    for d in dirs {
        for e in std::fs::read_dir(&d).into_iter().flatten().filter_map(Result::ok) {
            if e.file_name().to_string_lossy().starts_with(text) && !e.path().is_dir() {
                out.push(e.path());
            }
        }
    }
    out
}

fn names(files: &[PathBuf]) -> String {
    files.iter().map(|f| format!("\n  {}", f.display())).collect()
}

#[test]
fn sigkill_litter_is_removed_and_a_longer_prefix_is_left_alone() {
    let pid = std::process::id();
    let (a, b) = (format!("t_ipccln_{pid}_1"), format!("t_ipccln_{pid}_12"));
    // The guards drop last: by then both children are dead and everything must be gone.
    let _guard_a = PrefixGuard::new(a.as_str());
    let _guard_b = PrefixGuard::new(b.as_str());
    let child_a = Holder::spawn(&a);
    let child_b = Holder::spawn(&b);
    drop(child_a); // SIGKILL: iceoryx2 gets no chance to remove anything

    let litter = leftovers(&a);
    let has = |end: &str| litter.iter().any(|f| f.to_string_lossy().ends_with(end));
    for end in [
        ".dynamic",
        ".data",
        ".connection",
        ".event_mgmt",
        ".global_mgmt",
        ".service",
        ".event",
        ".node_monitor",
        "node.details",
        ".service_tag",
        ".port_tag",
    ] {
        assert!(has(end), "no `{end}` file among the litter of the killed child:{}", names(&litter));
    }
    let files_b = leftovers(&b);
    assert!(files_b.len() > 20, "the live child in `{b}` has files:{}", names(&files_b));
    // Every file whose name starts with `a` (so every file of `b` too) is attributed to exactly one.
    let shared: Vec<PathBuf> = litter.iter().filter(|f| files_b.contains(f)).cloned().collect();
    assert!(shared.is_empty(), "counted for both prefixes:{}", names(&shared));
    let unattributed: Vec<PathBuf> =
        starting_with(&a).into_iter().filter(|f| !litter.contains(f) && !files_b.contains(f)).collect();
    assert!(unattributed.is_empty(), "files of neither prefix:{}", names(&unattributed));

    let report = cleanup(&a).unwrap();
    assert_eq!(report.dead_nodes_cleaned, 1, "{report}");
    assert!(report.ambiguous.is_empty(), "{report}");
    assert!(report.initial.len() >= litter.len(), "{report}");
    assert!(leftovers(&a).is_empty(), "left after cleanup:{}", names(&leftovers(&a)));
    let gone: Vec<PathBuf> = files_b.iter().filter(|f| !f.exists()).cloned().collect();
    assert!(gone.is_empty(), "cleaning `{a}` removed files of `{b}`:{}", names(&gone));

    // A live node blocks the removal, and names its process.
    match cleanup(&b) {
        Err(CleanupError::Alive { nodes, .. }) => {
            assert!(nodes.iter().any(|n| n.contains(&format!("pid {}", child_b.pid()))), "{nodes:?}")
        }
        other => panic!("cleanup of a live prefix: {other:?}"),
    }
    assert!(files_b.iter().all(|f| f.exists()), "a refused cleanup removed files");
    drop(child_b);
    let report = cleanup(&b).unwrap();
    assert_eq!(report.dead_nodes_cleaned, 1, "{report}");
    assert!(leftovers(&b).is_empty(), "left after cleanup:{}", names(&leftovers(&b)));
}

#[test]
fn the_guard_fails_a_test_whose_process_is_still_running() {
    let prefix = format!("t_ipcguard_{}", std::process::id());
    let guard = PrefixGuard::new(prefix.as_str());
    let child = Holder::spawn(&prefix);
    // Wrong drop order: the guard goes before the process.
    let failure = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(guard)))
        .expect_err("the guard let a live process pass");
    let msg = failure.downcast_ref::<String>().cloned().unwrap_or_default();
    assert!(msg.contains(&prefix) && msg.contains("still has live nodes"), "{msg}");
    assert!(msg.contains(&format!("pid {}", child.pid())), "{msg}");
    assert!(!leftovers(&prefix).is_empty(), "nothing may be removed while the process runs");

    // Right order: process killed and reaped first, then the guard cleans and passes.
    let guard = PrefixGuard::new(prefix.as_str());
    drop(child);
    let report = guard.finish().unwrap();
    assert_eq!(report.dead_nodes_cleaned, 1, "{report}");
    assert!(leftovers(&prefix).is_empty());
}

#[test]
fn a_clean_exit_leaves_only_the_global_segment_which_the_guard_removes() {
    let guard = PrefixGuard::new(format!("t_ipcclean_{}", std::process::id()));
    {
        let node = create_node(&guard.ipc(), "short_lived").unwrap();
        let _p = TopicPublisher::new(&node, GNSS_FIX).unwrap();
    }
    let left = leftovers(guard.prefix());
    assert_eq!(left.len(), 1, "{}", names(&left));
    assert!(left[0].to_string_lossy().ends_with("_node.0_10_0.global_mgmt"), "{}", names(&left));
    let report = guard.finish().unwrap();
    assert_eq!((report.dead_nodes_cleaned, report.removed.len()), (0, 1), "{report}");
}

#[test]
fn an_invalid_prefix_is_an_error() {
    assert!(matches!(cleanup("a/b"), Err(CleanupError::BadPrefix(_))));
    assert_eq!(leftovers("").len(), 1);
}
