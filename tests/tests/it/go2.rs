//! The Go1's HIL checks on the Go2: the same stack with `[robot] kind = "go2"`, i.e. the fake Go2
//! and `obqac-go2-bridge` talking DDS on loopback (a domain of the stack's own) in the places of
//! the fake Go1 and `obqac-bridge`. Only the bridge knows the robot; everything else is unchanged.

use crate::common;

use std::time::Duration;

use crate::common::Hil;
use crate::faults::{finish, wait_state, walking};
use crate::remote::{PAUSE, Remote, standing, state, wait_buttons_seen, wait_status};
use obqac_core::sim::Scenario;
use obqac_ipc::{ControllerState, ControllerStatus};

/// The Go2 stack with no actuator lag (the true velocity is the commanded one).
const GO2: &str = "[robot]\nkind = \"go2\"\n[fake_go2]\nvelocity_tau_s = 0.0\n";

pub(crate) fn launch(name: &str, extra: &str) -> Hil {
    let mut h = common::launch(name, Scenario::FieldCircle, &[GO2, extra], 5);
    assert_eq!(h.stack.spec.processes()[4], "obqac-go2-bridge");
    h.start_tracking();
    walking(&mut h);
    h
}

#[test]
fn go2_tracks_the_circle_like_the_simulator() {
    let lag = "[robot]\nkind = \"go2\"\n[fake_go2]\nvelocity_tau_s = 0.1\n[go2]\nlink_loss_timeout_s = 1.0\n";
    crate::tracking::track_and_compare("go2_circle", Scenario::FieldCircle, lag);
}

#[test]
fn go2_link_loss_holds() {
    let _x = common::shared();
    let mut h = launch("go2_link", "[go2]\nlink_loss_timeout_s = 0.3\n");
    assert!(h.stack.kill("obqac-fake-go2"));
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(3));
    assert_eq!(s.u, [0.0; 4], "a hold commands zero");
    // the bridge is still up and says the link is lost
    h.wait_for(Duration::from_secs(2), "RobotState with link loss", |o| {
        o.robot_state.is_some_and(|r| r.link_lost == 1)
    });
    h.alive();
}

#[test]
fn go2_remote_pause_holds_and_the_robot_stands() {
    let _x = common::shared();
    let mut h = launch("go2_remote_pause", "");
    let mut remote = Remote::new(&h);
    remote.release();
    wait_buttons_seen(&mut h, 0);
    remote.buttons(PAUSE);
    let s = wait_status(&mut h, "a remote pause hold", Duration::from_secs(3), |s| {
        state(s) == ControllerState::Hold
    });
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_REMOTE_PAUSE, 0, "causes {:#x}", s.hold_causes);
    standing(&mut h, s.t_ns);
    remote.release();
    // The remote's node goes before the stack's prefix guard checks the prefix.
    drop(remote);
    finish(h);
}

#[test]
fn go2_doctor_hears_the_fake_go2_over_dds_and_reads_its_mode_and_battery() {
    let _x = common::shared();
    let h = common::launch(
        "go2_doctor",
        Scenario::FieldCircle,
        &[GO2, "[fake_go2]\ninitial_soc_pct = 64.0\n"],
        5,
    );
    let out = std::process::Command::new(obqac::stack::test_binary("obqac"))
        .args(["doctor", "--timeout-s", "3", "--config"])
        .arg(&h.stack.config_path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let line = |name: &str| {
        text.lines()
            .find(|l| l.contains(&format!("{name}:")))
            .unwrap_or_else(|| panic!("no {name} in\n{text}"))
            .to_string()
    };
    let link = line("robot link");
    assert!(link.trim_start().starts_with("ok") && link.contains("sport state"), "{link}");
    assert!(line("robot mode").trim_start().starts_with("ok"), "{text}");
    let battery = line("battery");
    assert!(battery.trim_start().starts_with("ok") && battery.contains("64 %"), "{battery}");

    // On a domain where no robot is, doctor fails the link and says what to check.
    let empty = obqac_ipc::dds_domain::DomainLease::take().unwrap();
    let mut file = obqac_ipc::ConfigFile::load(&h.stack.config_path).unwrap();
    file.set("go2", "domain_id", i64::from(empty.id));
    let silent = h.stack.config_path.with_file_name("silent.toml");
    std::fs::write(&silent, file.to_toml()).unwrap();
    let out = std::process::Command::new(obqac::stack::test_binary("obqac"))
        .args(["doctor", "--timeout-s", "1", "--config"])
        .arg(&silent)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let link = text.lines().find(|l| l.contains("robot link:")).unwrap_or_default();
    assert!(link.trim_start().starts_with("FAIL") && link.contains("Go2 EDU"), "{text}");
    assert!(!out.status.success());
}

#[test]
fn go2_demo_runs_a_lap_on_the_fake_go2_and_exits_0() {
    let _x = common::shared();
    let out = std::env::temp_dir().join(format!("obqac-demo-go2-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = std::process::Command::new(obqac::stack::test_binary("obqac"))
        .args([
            "demo",
            "--no-build",
            "--robot",
            "go2",
            "--scenario",
            "field-circle",
            "--duration",
            "12",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "obqac demo --robot go2 exited {status}; logs in {}", out.display());
    let metrics = std::fs::read_to_string(out.join("metrics.json")).expect("the demo wrote its metrics");
    assert!(metrics.contains("\"bounded\""), "{metrics}");
    assert!(
        out.join("obqac-go2-bridge.log").is_file() && out.join("obqac-fake-go2.log").is_file(),
        "the Go2's processes ran"
    );
    let _ = std::fs::remove_dir_all(&out);
}
