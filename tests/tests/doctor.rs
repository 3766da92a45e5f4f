//! `obqac doctor` against the fake Go1 and the simulated sensors on pseudo-terminals (the stack
//! running without its drivers, bridge and controller, as on a field day before `systemctl start`),
//! and against what goes wrong: the bridge holding the port, a wrong `level_flag`, a silent robot,
//! a serial port sending garbage and one sending nothing. Each verdict is read from doctor's
//! output, one line per check.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use obqac_core::sim::Scenario;
use obqac_ipc::ConfigFile;
use obqac_sensors::pty::Pty;

/// Runs doctor on `config`: (exit success, the lines).
fn doctor(config: &Path) -> (bool, Vec<String>) {
    let out = Command::new(obqac::stack::test_binary("obqac"))
        .args(["doctor", "--timeout-s", "1.5", "--config"])
        .arg(config)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    (out.status.success(), text.lines().map(str::to_string).collect())
}

/// The verdict word of check `name` (the first line naming it).
fn verdict<'a>(lines: &'a [String], name: &str) -> &'a str {
    let line = lines
        .iter()
        .find(|l| {
            l.split_once("  ").is_some_and(|(_, rest)| rest.trim_start().starts_with(&format!("{name}:")))
        })
        .unwrap_or_else(|| panic!("no line for {name} in\n{}", lines.join("\n")));
    line.split_whitespace().next().unwrap()
}

/// The stack's file with `section.key = value` changed, written beside it.
fn variant(base: &Path, name: &str, changes: &[(&str, &str, toml::Value)]) -> PathBuf {
    let mut f = ConfigFile::load(base).unwrap();
    for (s, k, v) in changes {
        f.set(s, k, v.clone());
    }
    let path = base.with_file_name(format!("{name}.toml"));
    std::fs::write(&path, f.to_toml()).unwrap();
    path
}

#[test]
fn doctor_passes_the_simulated_robot_and_sensors_and_names_each_fault() {
    let _x = common::exclusive();
    let mut h = common::launch("doctor", Scenario::FieldCircle, &[], 3);
    h.wait_for(Duration::from_secs(30), "the first controller status", |o| o.last_status().is_some());
    let config = h.stack.config_path.clone();

    // the bridge still holds bridge.bind_addr: refused clearly
    let (ok, lines) = doctor(&config);
    assert!(!ok, "{}", lines.join("\n"));
    let link = lines.iter().find(|l| l.contains("robot link:")).unwrap();
    assert!(
        link.starts_with("FAIL") && link.contains("in use") && link.contains("stop the bridge"),
        "{link}"
    );

    // doctor runs while the stack is stopped: only the fake robot and the simulated sensors stay
    for p in ["obqac-controller", "obqac-bridge", "obqac-gps", "obqac-imu"] {
        assert!(h.stack.kill(p), "{p}");
    }
    let (ok, lines) = doctor(&config);
    let all = lines.join("\n");
    // exit 0 exactly when no line failed (the machine's own checks, real-time rights and systemd
    // units, may fail or warn where the test runs; the robot's and the sensors' must pass)
    assert_eq!(ok, !lines.iter().any(|l| l.starts_with("FAIL")), "{all}");
    let systemd = std::fs::read_to_string("/proc/1/comm").is_ok_and(|c| c.trim() == "systemd");
    let mut names = vec![
        "config",
        "robot link",
        "level flag",
        "robot identity",
        "battery",
        "gps device",
        "gnss fix",
        "imu device",
    ];
    if !systemd {
        names.push("systemd units");
    }
    for name in names {
        assert_eq!(verdict(&lines, name), "ok", "{name}:\n{all}");
    }
    assert!(lines.iter().any(|l| l.contains("imu device:") && l.contains("Hz")), "{all}");
    assert!(lines.iter().any(|l| l.contains("gps device:") && l.contains("GGA")), "{all}");

    // a level_flag that does not fit what the robot sends
    let wrong = variant(&config, "wrong_level", &[("bridge", "level_flag", toml::Value::Integer(0))]);
    let (ok, lines) = doctor(&wrong);
    assert!(!ok);
    assert_eq!(verdict(&lines, "level flag"), "FAIL", "{}", lines.join("\n"));
    assert!(lines.iter().any(|l| l.contains("set bridge.level_flag = 0xee")), "{}", lines.join("\n"));

    // a silent robot: nothing listens at robot_addr
    let port = obqac::stack::free_udp_port().unwrap();
    let silent =
        variant(&config, "silent_robot", &[("bridge", "robot_addr", format!("127.0.0.1:{port}").into())]);
    let (ok, lines) = doctor(&silent);
    assert!(!ok);
    let link = lines.iter().find(|l| l.contains("robot link:")).unwrap();
    assert!(link.starts_with("FAIL") && link.contains("no valid HighState"), "{link}");

    // a port that sends garbage (IMU) and one that sends nothing (GPS)
    let dir = h.stack.spec.run_dir.clone();
    let garbage = Pty::create(&dir.join("garbage.pty")).unwrap();
    let quiet = Pty::create(&dir.join("quiet.pty")).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut x = 0x2545_f491_u32;
            while !stop.load(Ordering::Relaxed) {
                let bytes: Vec<u8> = (0..64)
                    .map(|_| {
                        x ^= x << 13;
                        x ^= x >> 17;
                        x ^= x << 5;
                        // never a sync byte or '$': no frame can start
                        match x as u8 {
                            0xFA | b'$' => 0x55,
                            b => b,
                        }
                    })
                    .collect();
                let _ = garbage.write(&bytes);
                std::thread::sleep(Duration::from_millis(5));
            }
        })
    };
    let ports = variant(
        &config,
        "bad_ports",
        &[
            ("imu", "device", dir.join("garbage.pty").display().to_string().into()),
            ("gps", "device", dir.join("quiet.pty").display().to_string().into()),
        ],
    );
    let (ok, lines) = doctor(&ports);
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    drop(quiet);
    assert!(!ok);
    let all = lines.join("\n");
    let imu = lines.iter().find(|l| l.contains("imu device:")).unwrap();
    assert!(imu.starts_with("FAIL") && imu.contains("no VectorNav frame"), "{all}");
    let gps = lines.iter().find(|l| l.contains("gps device:")).unwrap();
    assert!(gps.starts_with("FAIL") && gps.contains("no byte"), "{all}");
    assert_eq!(verdict(&lines, "robot link"), "ok", "{all}");
}
