//! Hostile configurations through the real `obqac config check`: values that are each in range
//! but together imply an astronomical reference, far or degenerate waypoints, a recorder that
//! would rotate every cycle, defaults made invalid by other keys, top-level keys and huge values.
//! Each is refused with exit status 2 and a message naming the keys, and never aborts the tool.

use std::path::PathBuf;
use std::process::Command;

use crate::scratch::Dir;

/// `obqac config check FILE`: (exit code, stderr + stdout).
fn check(file: &PathBuf) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_obqac")).args(["config", "check"]).arg(file).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
    (out.status.code().unwrap_or(-1), text)
}

fn refused(dir: &Dir, toml: &str, wanted: &[&str]) {
    let (code, text) = check(&dir.file("c.toml", toml));
    assert_eq!(code, 2, "{toml}\n{text}");
    for w in wanted {
        assert!(text.contains(w), "{toml}: `{w}` missing from:\n{text}");
    }
    assert!(!text.contains("memory allocation") && !text.contains("panicked"), "{text}");
}

#[test]
fn a_path_implying_an_astronomical_reference_is_refused_naming_its_keys() {
    let d = Dir::new("bounds", "astro");
    refused(
        &d,
        "[path]\nscale = 10000.0\nspeed_mps = 0.01\nend = \"loop\"\nlaps = 1000\n",
        &["path.*: the reference would have", "(limit 500000)", "path.scale = 10000", "path.laps = 1000"],
    );
    refused(&d, "[path]\nspeed_mps = 1e-9\n", &["the reference would have", "path.speed_mps = 0.000000001"]);
    // the period is one of the keys that imply the size
    refused(
        &d,
        "[controller]\nperiod_s = 0.001\nmax_lateness_s = 0.0005\n[path]\nkind = \"line\"\nspeed_mps = 0.001\n",
        &["the reference would have", "controller.period_s = 0.001"],
    );
}

#[test]
fn far_degenerate_or_oversized_waypoint_files_are_refused() {
    let d = Dir::new("bounds", "csv");
    let far = d.file("far.csv", "x,y\n0,0\n1e9,0\n");
    refused(
        &d,
        &format!("[path]\nkind = \"csv\"\ncsv_file = \"{}\"\n", far.display()),
        &["line 3", "x = 1.000e9 m is outside [-100000, 100000] m"],
    );
    let same = d.file("same.csv", "1,2\n1,2\n1,2\n");
    refused(&d, &format!("[path]\nkind = \"csv\"\ncsv_file = \"{}\"\n", same.display()), &["degenerate"]);
    let big = d.0.join("big.csv");
    std::fs::File::create(&big).unwrap().set_len(64 * 1024 * 1024).unwrap();
    refused(
        &d,
        &format!("[path]\nkind = \"csv\"\ncsv_file = \"{}\"\n", big.display()),
        &["larger than the limit"],
    );
    // a shape moved beyond the datum's tangent plane
    refused(
        &d,
        "[path]\ncentre = [99990.0, 0.0]\nscale = 100.0\n",
        &["path.centre", "farther than 100000 m"],
    );
    refused(&d, "[path]\ncentre = [1e7, 0.0]\n", &["path.centre[0] = 10000000", "[-100000, 100000]"]);
}

#[test]
fn a_recorder_that_would_rotate_every_cycle_is_refused() {
    let d = Dir::new("bounds", "rec");
    refused(&d, "[recorder]\nmax_file_mb = 1e-300\n", &["recorder.max_file_mb", "[1, 1000000]"]);
}

#[test]
fn messages_blame_the_key_that_was_set_not_a_default() {
    let d = Dir::new("bounds", "words");
    refused(
        &d,
        "[controller]\nperiod_s = 0.005\n",
        &["controller.max_lateness_s = 0.01 is its default (the file does not set it)", "period_s = 0.005"],
    );
    refused(&d, "speed_mps = 0.3\n", &["`speed_mps` is a top-level key"]);
    let (_, text) = check(&d.file("c.toml", "speed_mps = 0.3\n"));
    assert!(!text.contains("unknown section"), "{text}");
    let huge = "7".repeat(100_000);
    let (code, text) = check(&d.file("c.toml", &format!("[ipc]\nprefix = \"{huge}\"\n")));
    assert_eq!(code, 2);
    assert!(text.contains("ipc.prefix") && text.len() < 2000, "{} characters echoed", text.len());
}

#[test]
fn simulations_whose_logs_would_not_fit_in_memory_are_refused_before_running() {
    for sub in ["sim", "compare"] {
        let out = Command::new(env!("CARGO_BIN_EXE_obqac"))
            .args([sub, "--scenario", "paper-sim", "--trials", "100000"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{sub}: {err}");
        assert!(err.contains("--trials = 100000") && err.contains("(limit 10000000)"), "{sub}: {err}");
    }
}

#[test]
fn a_closed_stderr_does_not_turn_a_refused_configuration_into_a_crash() {
    let d = Dir::new("bounds", "stderr");
    let bad = d.file("c.toml", "[controller]\nperiod_s = 0\n");
    let mut child = Command::new(obqac::stack::test_binary("obqac-controller"))
        .arg("--config")
        .arg(&bad)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take()); // the log's reader is gone before the first line
    assert_eq!(child.wait().unwrap().code(), Some(2), "the error log line must not panic");
}
