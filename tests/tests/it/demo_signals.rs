//! `obqac demo` stopped from outside, as `timeout`, `kill`, a CI job or a service manager stop it:
//! a signal to the demo's pid alone (SIGTERM, SIGINT, SIGHUP) or SIGKILL. Every process of its
//! stack must end, and the controller's MCAP recording must be finalised (its summary readable and
//! every message decodable by the official `mcap` reader). On a catchable signal the demo exits
//! with 128 + the signal's number once its children are stopped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use obqac::stack::wait_until;

use crate::common;

/// How long a stopped demo may take to stop its children and exit.
const STOP_TIMEOUT: Duration = Duration::from_secs(20);

/// Starts `obqac demo` with a long run into `out` and waits until it is tracking and recording.
fn start_demo(out: &Path) -> Child {
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out).unwrap();
    let mut demo = Command::new(obqac::stack::test_binary("obqac"))
        .args(["demo", "--no-build", "--scenario", "field-circle", "--duration", "120", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let recording = || mcap_file(out).is_some_and(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 0));
    let tracking =
        || std::fs::read_to_string(out.join("obqac-controller.log")).is_ok_and(|l| l.contains("-> tracking"));
    let ready = wait_until(Duration::from_secs(60), || {
        if let Ok(Some(status)) = demo.try_wait() {
            panic!("obqac demo ended ({status}) before tracking; logs in {}", out.display());
        }
        recording() && tracking()
    });
    assert!(ready, "obqac demo never tracked and recorded; logs in {}", out.display());
    demo
}

/// The controller's recording in the demo's folder.
fn mcap_file(out: &Path) -> Option<PathBuf> {
    std::fs::read_dir(out.join("recordings"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
}

/// The pids of processes whose command line names `dir` (every process of the stack is given
/// `--config <dir>/obqac.toml`).
fn processes_of(dir: &Path) -> Vec<(u32, String)> {
    let needle = dir.display().to_string();
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().filter_map(Result::ok) {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&raw).replace('\0', " ");
        // a zombie has an empty command line: it is gone but for its exit status
        if cmdline.contains(&needle) {
            found.push((pid, cmdline));
        }
    }
    found
}

/// Kills, when dropped, whatever process of a stack in `0` is still running: a failing check
/// leaves nothing behind for the tests after it.
struct KillLeftovers(PathBuf);

impl Drop for KillLeftovers {
    fn drop(&mut self) {
        for (pid, _) in processes_of(&self.0) {
            // SAFETY: kill(2) of a leftover process of this test's own stack.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
    }
}

/// Sends `sig` to the demo alone and checks what it leaves behind.
fn stop_with(sig: i32, name: &str) {
    let _one = common::shared();
    common::ensure_binaries();
    let out = std::env::temp_dir().join(format!("obqac-demo-signal-{name}-{}", std::process::id()));
    let _leftovers = KillLeftovers(out.clone());
    let mut demo = start_demo(&out);
    let guard = obqac_ipc::cleanup::PrefixGuard::new(format!("obqac_demo_{}", demo.id()));
    // SAFETY: kill(2) on our own child, not yet reaped.
    assert_eq!(unsafe { libc::kill(demo.id() as i32, sig) }, 0);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = demo.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > STOP_TIMEOUT {
            let _ = demo.kill();
            panic!("obqac demo did not exit within {STOP_TIMEOUT:?} of {name}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    use std::os::unix::process::ExitStatusExt;
    if sig == libc::SIGKILL {
        assert_eq!(status.signal(), Some(libc::SIGKILL), "{status}");
    } else {
        assert_eq!(status.code(), Some(128 + sig), "obqac demo after {name}: {status}");
    }
    let gone = wait_until(STOP_TIMEOUT, || processes_of(&out).is_empty());
    assert!(gone, "after {name} to obqac demo these processes remain: {:?}", processes_of(&out));
    let file = mcap_file(&out).expect("a recording");
    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()))
        .unwrap_or_else(|| panic!("{} has no summary: the recording was not finalised", file.display()));
    assert!(!summary.channels.is_empty(), "no channels in {}", file.display());
    let messages = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap_or_else(|e| panic!("{} does not read back: {e}", file.display()));
    assert!(!messages.is_empty(), "no messages in {}", file.display());
    drop(guard);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sigterm_to_the_demo_stops_the_whole_stack_and_finalises_the_recording() {
    stop_with(libc::SIGTERM, "sigterm");
}

#[test]
fn sigint_to_the_demo_alone_stops_the_whole_stack_and_finalises_the_recording() {
    stop_with(libc::SIGINT, "sigint");
}

#[test]
fn sighup_to_the_demo_stops_the_whole_stack_and_finalises_the_recording() {
    stop_with(libc::SIGHUP, "sighup");
}

#[test]
fn sigkill_of_the_demo_still_stops_the_whole_stack_and_finalises_the_recording() {
    stop_with(libc::SIGKILL, "sigkill");
}
