//! The binaries' edge: exit status 2 and one line naming the key for a bad configuration or command
//! line (no backtrace even with `RUST_BACKTRACE=1`), 1 for a runtime failure, and output to a
//! reader that went away (broken pipe) ending quietly with status 0.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use crate::common::{BRIDGE, FAKE_GO1, Stack, wait_for};

/// Runs `bin args...` with backtraces requested, stdin closed.
fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .env("RUST_LIB_BACKTRACE", "1")
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Asserts exit status `code` and exactly one line on stderr, `<program>: ...` containing `needle`,
/// with nothing that looks like a backtrace or a panic.
fn assert_one_line_failure(what: &str, out: &Output, code: i32, program: &str, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{what}: status {:?}, stderr:\n{err}", out.status);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: one line expected on stderr, got:\n{err}");
    assert!(lines[0].starts_with(&format!("{program}: ")), "{what}: {err}");
    assert!(lines[0].contains(needle), "{what}: `{needle}` not named in: {err}");
    // what a panic, a backtrace or anyhow's `Error: ... Caused by:` report would print
    assert!(!err.to_lowercase().contains("backtrace"), "{what}: backtrace in stderr:\n{err}");
    for bad in ["panicked", "Caused by", "Error: "] {
        assert!(!err.contains(bad), "{what}: `{bad}` in stderr:\n{err}");
    }
    assert!(out.stdout.is_empty(), "{what}: stdout {:?}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn bad_configurations_of_the_bridge_exit_2_naming_the_key() {
    let cases: &[(&str, &str, &[&str], &str)] = &[
        ("unknown_key", "[bridge]\nrate_hzz = 1.0\n", &[], "rate_hzz"),
        ("out_of_range", "[bridge]\nmax_forward_mps = 2.0\n", &[], "bridge.max_forward_mps = 2"),
        ("bad_type", "[bridge]\nrate_hz = \"fast\"\n", &[], "rate_hz"),
        ("unknown_section", "[brigde]\nrate_hz = 100.0\n", &[], "[brigde]"),
        ("unparsable", "[bridge\nrate_hz = 100.0\n", &[], "TOML parse error"),
        ("override_rate", "", &["--rate-hz", "0"], "bridge.rate_hz = 0"),
        ("override_bind", "", &["--bind", ":8090"], "bridge.bind_addr"),
        ("measure_zero", "", &["--measure", "0"], "--measure 0"),
    ];
    for (name, sections, args, needle) in cases {
        let stack = Stack::new(&format!("exit_bridge_{name}"), sections);
        let mut all = vec!["--config", stack.config.to_str().unwrap()];
        all.extend_from_slice(args);
        assert_one_line_failure(name, &run(BRIDGE, &all), 2, "obqac-bridge", needle);
    }
    let missing = std::env::temp_dir().join(format!("obqac_no_such_config_{}.toml", std::process::id()));
    let out = run(BRIDGE, &["--config", missing.to_str().unwrap(), "--check-config"]);
    assert_one_line_failure("unreadable", &out, 2, "obqac-bridge", "cannot read config file");
}

#[test]
fn bad_configurations_of_the_fake_go1_exit_2_naming_the_key() {
    let cases: &[(&str, &str, &[&str], &str)] = &[
        ("unknown_key", "[fake_go1]\nlos_rate = 0.1\n", &[], "los_rate"),
        ("out_of_range", "[fake_go1]\nloss_rate = 2.0\n", &[], "fake_go1.loss_rate = 2"),
        ("unparsable", "[fake_go1]\nloss_rate = \n", &[], "TOML parse error"),
        ("override_physics", "", &["--physics-hz", "0"], "fake_go1.physics_rate_hz = 0"),
        ("override_crc", "", &["--reply-crc", "rot13"], "--reply-crc rot13"),
    ];
    for (name, sections, args, needle) in cases {
        let stack = Stack::new(&format!("exit_fake_{name}"), sections);
        let mut all = vec!["--config", stack.config.to_str().unwrap(), "--bind", "127.0.0.1:0"];
        all.extend_from_slice(args);
        assert_one_line_failure(name, &run(FAKE_GO1, &all), 2, "obqac-fake-go1", needle);
    }
    let missing = std::env::temp_dir().join(format!("obqac_no_such_config_{}.toml", std::process::id()));
    let out = run(FAKE_GO1, &["--config", missing.to_str().unwrap()]);
    assert_one_line_failure("unreadable", &out, 2, "obqac-fake-go1", "cannot read config file");
}

#[test]
fn a_runtime_failure_exits_1_with_one_line() {
    // 192.0.2.1 (TEST-NET-1) is not an address of this machine: bind fails after a valid config.
    let stack = Stack::new("exit_runtime", "");
    let args =
        ["--config", stack.config.to_str().unwrap(), "--robot", "127.0.0.1:9", "--bind", "192.0.2.1:0"];
    let out = run(BRIDGE, &args);
    assert_one_line_failure("bind", &out, 1, "obqac-bridge", "cannot bind bridge.bind_addr `192.0.2.1:0`");
}

/// A pipe whose reading end is already closed: every write to it fails with EPIPE.
fn closed_pipe() -> Stdio {
    let mut fds = [0; 2];
    // SAFETY: pipe2 fills the two descriptors we own; the read end is closed at once.
    assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
    // SAFETY: both descriptors were just created and are owned by nothing else.
    drop(unsafe { OwnedFd::from_raw_fd(fds[0]) });
    Stdio::from(unsafe { OwnedFd::from_raw_fd(fds[1]) })
}

#[test]
fn printing_to_a_closed_pipe_ends_quietly_with_status_0() {
    let stack = Stack::new("closed_pipe", "");
    let config = stack.config.to_str().unwrap();
    let cases: &[(&str, &[&str])] = &[
        (BRIDGE, &["--config", config, "--check-config"]),
        (BRIDGE, &["--help"]),
        (BRIDGE, &["--version"]),
        (FAKE_GO1, &["--help"]),
        (FAKE_GO1, &["--version"]),
    ];
    for (bin, args) in cases {
        let out = Command::new(bin)
            .args(*args)
            .env("RUST_BACKTRACE", "1")
            .stdin(Stdio::null())
            .stdout(closed_pipe())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{bin} {args:?}: {:?}\n{err}", out.status);
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{bin} {args:?}:\n{err}");
    }
}

#[test]
fn the_measure_report_ends_quietly_when_its_reader_went_away() {
    let stack = Stack::new("measure_pipe", "");
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let robot = sink.local_addr().unwrap().to_string();
    let log = std::env::temp_dir().join(format!("obqac_measure_pipe_{}.log", std::process::id()));
    let mut child = Command::new(BRIDGE)
        .args(["--config", stack.config.to_str().unwrap(), "--robot", &robot, "--bind", "127.0.0.1:0"])
        .args(["--measure", "0.5"])
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    // Read the first line, then go away: the report comes 0.5 s later, into a closed pipe.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.starts_with("listening on "), "{first:?}");
    drop(stdout);
    let status = wait_for(Duration::from_secs(20), || child.try_wait().unwrap());
    let err = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    let Some(status) = status else {
        let _ = child.kill();
        let _ = child.wait();
        panic!("the bridge did not exit after --measure 0.5; log:\n{err}");
    };
    assert_eq!(status.code(), Some(0), "{status:?}; log:\n{err}");
    assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "log:\n{err}");
}
