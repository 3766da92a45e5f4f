//! Faults injected into the running stack, each checked on what the fake Go1 actually does (its true
//! velocity), and the recovery afterwards.

use crate::common;

use std::time::Duration;

use crate::common::Hil;
use obqac_core::sim::Scenario;
use obqac_ipc::{ControllerState, ControllerStatus, CtlCommand, CtlOutcome, mono_ns};

/// No actuator lag, so the fake robot's true velocity is its commanded velocity.
const NO_LAG: &str = "[fake_go1]\nvelocity_tau_s = 0.0\n";

fn launch(name: &str, extra: &str) -> Hil {
    let mut h = common::launch(name, Scenario::FieldCircle, &[NO_LAG, extra], 5);
    h.start_tracking();
    walking(&mut h);
    h
}

/// Time from `t0_ns` until the robot's true velocity is zero (in ground-truth time).
pub(crate) fn time_to_standstill(h: &mut Hil, t0_ns: u64, timeout: Duration) -> Duration {
    h.wait_for(timeout, "the robot to stand still", |o| {
        o.truth().is_some_and(|t| t.t_ns > t0_ns && t.u_true.iter().all(|v| v.abs() < 1e-9))
    });
    let t = h.obs.truth().unwrap();
    Duration::from_nanos(t.t_ns - t0_ns)
}

pub(crate) fn wait_state(h: &mut Hil, state: ControllerState, timeout: Duration) -> ControllerStatus {
    h.wait_for(timeout, &format!("state {}", state.name()), |o| {
        o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == state)
    });
    *h.obs.last_status().unwrap()
}

/// Operator resume (retried until the inputs are healthy long enough), then walking again.
fn resume_and_walk(h: &mut Hil) {
    h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(15));
    wait_state(h, ControllerState::Tracking, Duration::from_secs(2));
    walking(h);
}

pub(crate) fn walking(h: &mut Hil) {
    h.wait_for(Duration::from_secs(10), "the robot walking", |o| {
        o.truth().is_some_and(|t| t.u_true[1].abs() > 0.05)
    });
}

pub(crate) fn finish(mut h: Hil) {
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

#[test]
fn controller_kill9_zeroes_the_robot_within_the_command_timeout_and_a_restart_recovers() {
    let _x = common::exclusive();
    let mut h = launch("kill_ctrl", "");
    let others: Vec<u32> = ["obqac-fake-go1", "obqac-bridge", "obqac-gps", "obqac-imu"]
        .iter()
        .map(|p| h.stack.proc(p).unwrap().pid())
        .collect();
    let t_kill = mono_ns();
    assert!(h.stack.kill("obqac-controller"));
    let dt = time_to_standstill(&mut h, t_kill, Duration::from_secs(2));
    // bridge command timeout 0.1 s + 2 periods at 500 Hz, plus 2 ms for the fake robot's physics step
    assert!(dt <= Duration::from_millis(106), "robot still moving {dt:?} after kill -9 of the controller");
    h.stack.start("obqac-controller").unwrap();
    h.obs.statuses.clear();
    h.start_tracking();
    walking(&mut h);
    let now: Vec<u32> = ["obqac-fake-go1", "obqac-bridge", "obqac-gps", "obqac-imu"]
        .iter()
        .map(|p| h.stack.proc(p).unwrap().pid())
        .collect();
    assert_eq!(others, now, "the other processes were not touched");
    finish(h);
}

#[test]
fn gps_kill9_holds_within_the_freshness_limit_and_tracking_resumes_after_restart() {
    let _x = common::exclusive();
    let mut h = launch("kill_gps", "[controller]\ngnss_max_age_s = 0.3\n");
    let t_kill = mono_ns();
    assert!(h.stack.kill("obqac-gps"));
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(2));
    // freshness limit + one cycle (+ the GPS period the last fix may already have aged)
    let dt = Duration::from_nanos(s.t_ns - t_kill);
    assert!(dt <= Duration::from_millis(300 + 50 + 20 + 20), "hold {dt:?} after the GPS died");
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_POSE_STALE, 0);
    time_to_standstill(&mut h, s.t_ns, Duration::from_secs(1));
    h.stack.start("obqac-gps").unwrap();
    resume_and_walk(&mut h);
    finish(h);
}

#[test]
fn a_degrading_fix_holds_and_tracking_resumes_after_recovery_and_an_operator_resume() {
    let _x = common::shared();
    // RTK fixed, then float at 6 s, none at 8 s, fixed again at 14 s (times from the fake's start)
    let mut h = launch(
        "fix_quality",
        "[fake_sensors]\ngps_quality_script = [[0.0, 4.0], [6.0, 5.0], [8.0, 0.0], [14.0, 4.0]]\n",
    );
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(12));
    let t_hold = std::time::Instant::now();
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_GNSS_QUALITY, 0, "hold causes {:#x}", s.hold_causes);
    time_to_standstill(&mut h, s.t_ns, Duration::from_secs(1));
    // No resume while the fix is bad: refused, and the robot keeps holding (the hold came at 6 s
    // of the script at the latest, so the fix is bad for 8 s more; asked within 4 s of the hold).
    let refused = h.obs.ctl(CtlCommand::Resume).expect("the controller answers");
    assert!(t_hold.elapsed() < Duration::from_secs(4), "the test itself was too slow to ask in time");
    assert_ne!(CtlOutcome::from_u8(refused.outcome), CtlOutcome::Accepted, "resume accepted on a bad fix");
    h.run_for(Duration::from_millis(300));
    assert_eq!(h.state(), Some(ControllerState::Hold), "left hold while the fix is bad");
    // accepted once RTK fixed is back
    resume_and_walk(&mut h);
    finish(h);
}

#[test]
fn a_garbled_imu_and_a_vanished_port_hold_while_stale_and_recover() {
    let _x = common::shared();
    let mut h = launch(
        "imu_faults",
        "[controller]\nimu_max_age_s = 0.1\n[fake_sensors]\nimu_garbage_script = [[5.0, 5.5]]\nimu_vanish = [[7.0, 8.5]]\n",
    );
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(12));
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_IMU, 0, "hold causes {:#x}", s.hold_causes);
    time_to_standstill(&mut h, s.t_ns, Duration::from_secs(1));
    // wait past the vanish window, then resume
    h.run_for(Duration::from_secs(3));
    resume_and_walk(&mut h);
    finish(h);
}

#[test]
fn a_lossy_corrupting_link_still_tracks_and_foreign_state_is_ignored() {
    let _x = common::exclusive();
    let mut h = launch(
        "lossy",
        "[fake_go1]\nloss_rate = 0.2\ncorrupt_crc_rate = 0.05\n[controller]\nrobot_max_age_s = 0.5\n",
    );
    // A stranger sends HighState-sized datagrams to the bridge.
    let bridge = format!("127.0.0.1:{}", h.stack.spec.bridge_port);
    let rogue = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    for _ in 0..20 {
        rogue.send_to(&[0xfe; 1087], &bridge).unwrap();
    }
    h.run_for(Duration::from_secs(12));
    let s = *h.obs.last_status().unwrap();
    assert_eq!(
        ControllerState::from_u8(s.state),
        ControllerState::Tracking,
        "hold causes {:#x}",
        s.hold_causes
    );
    let errs: Vec<f64> = h.obs.records.iter().rev().take(40).map(|r| r.pos_err()).collect();
    let worst = errs.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 0.15, "tracking error {worst} m over the last 2 s on a lossy link");
    let r = h.obs.robot_state.unwrap();
    assert!(r.crc_errors > 0, "no corrupted CRC was counted");
    assert!(r.wrong_source_drops >= 20, "wrong-source drops {}", r.wrong_source_drops);
    finish(h);
}

/// The one fault software cannot catch: a robot that keeps its last velocity when commands stop,
/// with the bridge (the only process talking to it) killed. Documented in the README.
#[test]
fn a_keep_last_robot_keeps_walking_when_the_bridge_is_killed() {
    let _x = common::exclusive();
    let mut h = launch("keep_last", "[fake_go1]\non_command_loss = \"keep_last\"\n");
    assert!(h.stack.kill("obqac-bridge"));
    h.run_for(Duration::from_secs(1));
    assert!(h.robot_speed() > 0.05, "the fake robot stopped by itself");
    // the controller notices the lost link and holds
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(2));
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_ROBOT_LINK, 0);
    assert!(h.stack.kill("obqac-fake-go1"));
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "{bad:?}");
}

#[test]
fn sighup_applies_a_valid_new_speed_without_a_missed_deadline_and_keeps_running_on_a_broken_file() {
    let _x = common::exclusive();
    // Wake-up lateness from host preemption (~1 per minute on a shared VM) is not the reload's
    // doing: only a late wake-up of a whole period counts here, while the compute budget (where a
    // slow switch would show) stays at its default.
    let mut h = launch("reload", "[controller]\nmax_lateness_s = 0.05\n");
    let before = h.obs.ctl(CtlCommand::Status).unwrap();
    let path = h.stack.config_path.clone();
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("speed_mps = 0.35", "speed_mps = 0.25")).unwrap();
    h.stack.proc("obqac-controller").unwrap().signal(libc::SIGHUP);
    h.wait_for(Duration::from_secs(5), "the new config generation", |o| {
        o.ctl(CtlCommand::Status).is_ok_and(|r| r.config_generation > before.config_generation)
    });
    // A new path or speed moves the reference, so the daemon holds at the switch until the operator
    // resumes (HOLD_RELOAD); the switch itself misses no deadline.
    let s = wait_state(&mut h, ControllerState::Hold, Duration::from_secs(2));
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_RELOAD, 0, "hold causes {:#x}", s.hold_causes);
    h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(10));
    wait_state(&mut h, ControllerState::Tracking, Duration::from_secs(2));
    h.run_for(Duration::from_secs(2));
    let after = h.obs.ctl(CtlCommand::Status).unwrap();
    assert_eq!(after.status.overruns, before.status.overruns, "a deadline was missed around the reload");
    assert_eq!(ControllerState::from_u8(after.status.state), ControllerState::Tracking);
    // reference steps are now 0.25 * Ts apart
    let refs: Vec<[f64; 4]> = h.obs.statuses.iter().rev().take(20).map(|s| s.reference).collect();
    let step = refs.windows(2).map(|w| (w[0][1] - w[1][1]).hypot(w[0][2] - w[1][2])).sum::<f64>() / 19.0;
    assert!((step - 0.25 * 0.05).abs() < 0.002, "reference step {step} m");
    // a broken file is refused and the daemon keeps going on the old one
    std::fs::write(&path, "[controller]\nperiod_s = -1\n").unwrap();
    h.stack.proc("obqac-controller").unwrap().signal(libc::SIGHUP);
    h.wait_for(Duration::from_secs(5), "the reload failure", |o| {
        o.ctl(CtlCommand::Status).is_ok_and(|r| r.reload_failures > after.reload_failures)
    });
    let last = h.obs.ctl(CtlCommand::Status).unwrap();
    assert_eq!(last.config_generation, after.config_generation);
    assert_eq!(ControllerState::from_u8(last.status.state), ControllerState::Tracking);
    // values each in range that together imply an astronomical reference: refused, not fatal
    let good = text.replace("speed_mps = 0.35", "speed_mps = 0.25");
    let astro =
        good.replace("speed_mps = 0.25", "speed_mps = 0.00001\nlaps = 1000\nend = \"loop\"\nscale = 10000.0");
    std::fs::write(&path, &astro).unwrap();
    h.stack.proc("obqac-controller").unwrap().signal(libc::SIGHUP);
    h.wait_for(Duration::from_secs(5), "the second reload failure", |o| {
        o.ctl(CtlCommand::Status).is_ok_and(|r| r.reload_failures > last.reload_failures)
    });
    let r = h.obs.ctl(CtlCommand::Status).unwrap();
    assert_eq!(r.config_generation, after.config_generation);
    assert_eq!(ControllerState::from_u8(r.status.state), ControllerState::Tracking);
    // three valid files 12 ms apart: none is dropped, the newest runs
    for lateness in ["0.049", "0.048", "0.047"] {
        std::fs::write(&path, good.replace("max_lateness_s = 0.05", &format!("max_lateness_s = {lateness}")))
            .unwrap();
        h.stack.proc("obqac-controller").unwrap().signal(libc::SIGHUP);
        std::thread::sleep(Duration::from_millis(12));
    }
    let newest = obqac_ipc::config::fnv1a64(&std::fs::read(&path).unwrap());
    h.wait_for(Duration::from_secs(5), "the newest file running", |o| {
        o.ctl(CtlCommand::Status)
            .is_ok_and(|r| r.config_digest == newest && r.config_generation == r.accepted_generation)
    });
    let r = h.obs.ctl(CtlCommand::Status).unwrap();
    assert_eq!(r.reload_failures, last.reload_failures + 1, "a valid reload was refused");
    assert_eq!(ControllerState::from_u8(r.status.state), ControllerState::Tracking);
    finish(h);
}

#[test]
fn overrun_injection_holds_in_the_same_cycle_and_latches_a_fault_after_the_burst() {
    let _x = common::exclusive();
    let mut h = launch("overrun", "[controller]\noverrun_burst = 3\n");
    let path = h.stack.config_path.clone();
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("[controller]\n", "[controller]\ndebug_extra_compute_s = 0.03\n"))
        .unwrap();
    h.stack.proc("obqac-controller").unwrap().signal(libc::SIGHUP);
    let s = wait_state(&mut h, ControllerState::Fault, Duration::from_secs(5));
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_OVERRUN, 0);
    // every overrunning cycle published zero velocity
    let overran: Vec<ControllerStatus> = h
        .obs
        .statuses
        .iter()
        .filter(|s| s.hold_causes & ControllerStatus::HOLD_DEADLINE != 0)
        .copied()
        .collect();
    assert!(overran.len() >= 3, "{} overrunning cycles seen", overran.len());
    assert!(overran.iter().all(|s| s.u == [0.0; 4]), "an overrunning cycle published motion");
    time_to_standstill(&mut h, overran[0].t_ns, Duration::from_secs(1));
    finish(h);
}

#[test]
fn sigterm_stops_every_process_cleanly_and_the_robot_stands() {
    let _x = common::exclusive();
    let mut h = launch("sigterm", "");
    let t0 = mono_ns();
    let st = h.stack.terminate("obqac-controller", Duration::from_secs(3));
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    time_to_standstill(&mut h, t0, Duration::from_secs(1));
    for p in ["obqac-bridge", "obqac-imu", "obqac-gps", "obqac-fake-sensors", "obqac-fake-go1"] {
        let st = h.stack.terminate(p, Duration::from_secs(3));
        assert!(st.is_some_and(|s| s.success()), "{p} exit {st:?}");
    }
}

/// The Go2's bridge zeroes the robot as the Go1's does (here with the fault tests: it needs the
/// machine to itself).
#[test]
fn go2_controller_kill9_zeroes_the_robot_within_200_ms() {
    let _x = common::exclusive();
    let mut h = crate::go2::launch("go2_kill_ctrl", "");
    let t_kill = mono_ns();
    assert!(h.stack.kill("obqac-controller"));
    let dt = time_to_standstill(&mut h, t_kill, Duration::from_secs(2));
    // command timeout 0.1 s, then StopMove and zero Move at once (the schedule wakes when the
    // command goes stale), plus DDS delivery and the fake's 2 ms physics step
    assert!(dt <= Duration::from_millis(200), "robot still moving {dt:?} after kill -9 of the controller");
    finish(h);
}
