//! `obqac doctor` against the fake Go1 and the simulated sensors on pseudo-terminals (the stack
//! running without its drivers, bridge and controller, as on a field day before `systemctl start`),
//! and against what goes wrong: the bridge holding the port, a wrong `level_flag`, a silent robot,
//! a serial port sending garbage and one sending nothing. Each verdict is read from doctor's
//! output, one line per check.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use obqac_core::sim::Scenario;
use obqac_ipc::ConfigFile;
use obqac_sensors::pty::Pty;

/// Runs doctor on `config` with `extra` arguments: (exit success, the lines).
fn doctor_with(config: &Path, extra: &[&std::ffi::OsStr]) -> (bool, Vec<String>) {
    let out = Command::new(obqac::stack::test_binary("obqac"))
        .args(["doctor", "--timeout-s", "1.5", "--config"])
        .arg(config)
        .args(extra)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    (out.status.success(), text.lines().map(str::to_string).collect())
}

/// The login name of the user running the tests.
fn me() -> String {
    let out = Command::new("id").arg("-un").output().unwrap();
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

/// Runs doctor on `config` as the services would run as the user running the tests (no unit
/// installed: an empty units folder).
fn doctor(config: &Path) -> (bool, Vec<String>) {
    let none = config.with_file_name("no-units");
    std::fs::create_dir_all(&none).unwrap();
    let me = me();
    doctor_with(config, &["--service-user".as_ref(), me.as_ref(), "--units-dir".as_ref(), none.as_os_str()])
}

/// The first line of check `name`.
fn line<'a>(lines: &'a [String], name: &str) -> &'a str {
    lines
        .iter()
        .find(|l| l.contains(&format!("{name}:")))
        .unwrap_or_else(|| panic!("no line for {name} in\n{}", lines.join("\n")))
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
    let _x = common::shared();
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
        "gps device access",
        "gps device",
        "gnss fix",
        "imu device access",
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
    let me = me();
    assert!(line(&lines, "gps device access").contains(&format!("{me} (uid ")), "{all}");
    // both processes with a priority are checked, each line naming the user
    for p in ["obqac-controller", "obqac-bridge"] {
        assert!(
            lines.iter().any(|l| l.contains(&format!("sched_fifo: {p}:"))
                && (l.contains(&me) || l.contains("priority = 0"))),
            "{p}:\n{all}"
        );
    }

    service_users(&config);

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

/// The service user's checks: the user of an installed unit (a units folder of the test's own),
/// the default `obqac`, and the real-time grants of each unit, for the controller's and the
/// bridge's priorities. Runs without privileges: another user's access is judged from the mode
/// bits, its real-time rights from its unit.
fn service_users(config: &Path) {
    let nobody = Command::new("id").args(["-u", "nobody"]).output();
    if !nobody.is_ok_and(|o| o.status.success()) || me() == "nobody" {
        // The checks need a user other than the one running the test: Debian always has
        // `nobody`, so under CI its absence is a failure, not a pass.
        assert!(std::env::var_os("CI").is_none(), "no user `nobody` other than the tests' under CI");
        println!("SKIP: the service-user checks need a user `nobody` other than the one running the tests");
        return;
    }
    let with_priorities = variant(
        config,
        "priorities",
        &[
            ("controller", "priority", toml::Value::Integer(80)),
            ("bridge", "priority", toml::Value::Integer(70)),
        ],
    );
    let units = config.with_file_name("units-nobody");
    std::fs::create_dir_all(&units).unwrap();
    let unit = |name: &str, extra: &str| {
        std::fs::write(
            units.join(name),
            format!("[Unit]\nDescription=test\n[Service]\nUser=nobody\n{extra}"),
        )
        .unwrap();
    };
    unit("obqac-gps.service", "");
    unit("obqac-imu.service", "");
    unit("obqac-controller.service", "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK\nLimitRTPRIO=90\n");
    unit("obqac-bridge.service", "LimitRTPRIO=50\nLimitMEMLOCK=infinity\n");
    let (ok, lines) = doctor_with(&with_priorities, &["--units-dir".as_ref(), units.as_os_str()]);
    let all = lines.join("\n");
    assert!(!ok, "{all}");
    // the pseudo-terminals belong to the user running the test, mode 0620: not nobody's
    let gps = line(&lines, "gps device access");
    assert!(gps.starts_with("FAIL") && gps.contains("nobody (uid ") && gps.contains("User= of "), "{all}");
    assert!(gps.contains("nobody may not read it"), "{all}");
    assert_eq!(verdict(&lines, "gps device"), "ok", "doctor itself still reads the port:\n{all}");
    let sched = |p: &str| {
        lines
            .iter()
            .find(|l| l.contains(&format!("sched_fifo: {p}:")))
            .unwrap_or_else(|| panic!("no sched_fifo line of {p}:\n{all}"))
            .clone()
    };
    let controller = sched("obqac-controller");
    assert!(
        controller.starts_with("ok")
            && controller.contains("priority 80")
            && controller.contains("CAP_SYS_NICE"),
        "{all}"
    );
    let bridge = sched("obqac-bridge");
    assert!(
        bridge.starts_with("FAIL") && bridge.contains("priority 70") && bridge.contains("LimitRTPRIO >= 70"),
        "{all}"
    );
    assert!(bridge.contains("nobody"), "{all}");

    // no unit, no flag: the shipped units' user, obqac, named in the line whether it exists or not
    let none = config.with_file_name("no-units");
    let (_, lines) = doctor_with(config, &["--units-dir".as_ref(), none.as_os_str()]);
    let gps = line(&lines, "gps device access");
    assert!(gps.contains("obqac"), "{}", lines.join("\n"));
    let exists = Command::new("id").arg("obqac").output().is_ok_and(|o| o.status.success());
    if !exists {
        assert!(
            gps.starts_with("FAIL") && gps.contains("no such user") && gps.contains("install.sh"),
            "{gps}"
        );
    }
}
