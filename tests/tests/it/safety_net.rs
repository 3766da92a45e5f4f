//! The field safety net through the whole stack: each fault scripted in the fake Go1 or the
//! simulated sensors, the robot's true velocity zero within two control periods of the input that
//! brought the fault, the cause named in the status, resume refused while the fault stands and
//! accepted after it clears.

use crate::common;

use std::time::Duration;

use crate::common::Hil;
use obqac::stack::Observer;
use obqac_core::sim::Scenario;
use obqac_ipc::{ControllerState, ControllerStatus, CtlCommand, CtlOutcome, RobotState};

/// No actuator lag: the fake robot's true velocity is its commanded velocity.
const NO_LAG: &str = "[fake_go1]\nvelocity_tau_s = 0.0\n";
/// The controller's period in these tests, ns.
const PERIOD_NS: u64 = 50_000_000;

fn launch(name: &str, extra: &str) -> Hil {
    let mut h = common::launch(name, Scenario::FieldCircle, &[NO_LAG, extra], 5);
    h.start_tracking();
    h.wait_for(Duration::from_secs(10), "the robot walking", |o| {
        o.truth().is_some_and(|t| t.u_true[1].abs() > 0.05)
    });
    h
}

/// Receive time of the first robot state kept that shows the fault.
fn first_state(o: &Observer, faulty: impl Fn(&RobotState) -> bool) -> Option<u64> {
    o.robot_history.iter().find(|r| faulty(r)).map(|r| r.t_rx_ns)
}

/// Receive time of the first GNSS fix kept that moved more than `m` from the fix before it.
/// How long after its wake-up a cycle may still read an input: far less than a period, so a hold
/// that came before the fault is still caught.
const READ_WINDOW_NS: u64 = 5_000_000;

fn first_jump(o: &Observer, m: f64) -> Option<u64> {
    let f = &o.fixes;
    let jumped =
        f.iter().zip(f.iter().skip(1)).find(|(a, b)| (b.enu[0] - a.enu[0]).hypot(b.enu[1] - a.enu[1]) > m);
    jumped.map(|(_, b)| b.t_rx_ns)
}

/// Waits for a hold with `cause`; asserts that the robot stands still within two control periods
/// (plus the bridge's send period and one physics step) of the receipt of the input that brought
/// the fault (`fault_at`: its receive time, found among the inputs the observer kept), that the
/// status names the cause and that the trip is counted.
fn hold_with(
    h: &mut Hil,
    cause: u32,
    timeout: Duration,
    fault_at: impl Fn(&Observer) -> Option<u64>,
) -> ControllerStatus {
    h.wait_for(timeout, "a hold with the cause", |o| {
        o.last_status().is_some_and(|s| {
            ControllerState::from_u8(s.state) == ControllerState::Hold && s.hold_causes & cause != 0
        })
    });
    let s =
        *h.obs.statuses.iter().find(|s| s.hold_causes & cause != 0).unwrap_or(h.obs.last_status().unwrap());
    let t_fault = fault_at(&h.obs).expect("the input that brought the fault was seen");
    // A cycle drains its inputs just after taking its wake-up time (the status's `t_ns`), so the
    // input that brought the fault can arrive a little after that time and still be this cycle's.
    assert!(t_fault <= s.t_ns + READ_WINDOW_NS, "the hold ({}) before the fault ({t_fault})", s.t_ns);
    let still = |t: &obqac_ipc::GroundTruth| t.t_ns > t_fault && t.u_true.iter().all(|v| v.abs() < 1e-9);
    h.wait_for(Duration::from_secs(1), "the robot to stand still", |o| o.truths().any(still));
    let t = *h.obs.truths().find(|t| still(t)).unwrap();
    let dt = t.t_ns - t_fault;
    assert!(dt <= 2 * PERIOD_NS + 6_000_000, "robot still moving {} ms after the fault", dt / 1_000_000);
    let reply = h.obs.ctl(CtlCommand::Status).expect("the controller answers");
    assert_ne!(
        reply.status.hold_causes & cause,
        0,
        "ctl status names the cause: {:#x}",
        reply.status.hold_causes
    );
    let counted = ControllerStatus::HOLD_CAUSE_NAMES[12..].iter().position(|(bit, _)| *bit == cause);
    let i = counted.expect("a safety-net cause");
    assert!(reply.safety_trips[i] >= 1, "the trip is counted: {:?}", reply.safety_trips);
    s
}

fn resume_refused(h: &mut Hil) {
    let r = h.obs.ctl(CtlCommand::Resume).expect("the controller answers");
    assert_eq!(CtlOutcome::from_u8(r.outcome), CtlOutcome::SafetyFault, "resume while the fault stands");
    h.run_for(Duration::from_millis(200));
    assert_eq!(h.state(), Some(ControllerState::Hold));
}

fn resume_accepted(h: &mut Hil) {
    h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(15));
    h.wait_for(Duration::from_secs(2), "tracking again", |o| {
        o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == ControllerState::Tracking)
    });
}

fn finish(mut h: Hil) {
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

#[test]
fn leaving_the_geofence_holds_and_resume_waits_until_the_robot_is_back_inside() {
    let _x = common::shared();
    // the fix moves 60 m east from 12 s to 16 s of the sensors' script: outside the fence
    let mut h = launch(
        "geofence",
        "[geofence]\npolygon_enu = [[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]]\n\
         [gps]\nmax_jump_m = 0.0\n[fake_sensors]\ngps_jump_windows = [[12.0, 16.0]]\ngps_jump_m = 60.0\n",
    );
    hold_with(&mut h, ControllerStatus::HOLD_GEOFENCE, Duration::from_secs(20), |o| first_jump(o, 30.0));
    resume_refused(&mut h);
    h.wait_for(Duration::from_secs(8), "the pose back inside", |o| {
        o.last_status().is_some_and(|s| s.pose[1].abs() < 20.0)
    });
    resume_accepted(&mut h);
    finish(h);
}

#[test]
fn an_off_path_error_holds_until_an_operator_resume_from_the_nearest_point() {
    let _x = common::shared();
    let mut h = launch(
        "off_path",
        "[controller]\nmax_path_error_m = 1.0\n[gps]\nmax_jump_m = 0.0\n\
         [fake_sensors]\ngps_jump_windows = [[12.0, 13.0]]\ngps_jump_m = 1.6\n",
    );
    hold_with(&mut h, ControllerStatus::HOLD_OFF_PATH, Duration::from_secs(20), |o| first_jump(o, 0.8));
    h.run_for(Duration::from_secs(2));
    assert_eq!(h.state(), Some(ControllerState::Hold), "off_path is latched");
    resume_accepted(&mut h);
    finish(h);
}

#[test]
fn a_draining_battery_warns_then_holds_and_resume_waits_for_a_charged_one() {
    let _x = common::shared();
    // 26 % at start, 1 %/s: below the warning (25 %) at once, below the minimum (15 %) after
    // about 12 s; a fresh battery at 17 s
    let mut h = launch(
        "battery",
        "[fake_go1]\ninitial_soc_pct = 26.0\nbattery_drain_pct_per_s = 1.0\nbattery_swap_at_s = 17.0\n",
    );
    h.wait_for(Duration::from_secs(10), "the low-battery warning", |o| {
        o.last_status().is_some_and(|s| s.warnings & ControllerStatus::WARN_BATTERY != 0)
    });
    assert_eq!(h.state(), Some(ControllerState::Tracking), "a warning does not hold");
    let low = |o: &Observer| first_state(o, |r| r.battery_soc < 15);
    hold_with(&mut h, ControllerStatus::HOLD_BATTERY_LOW, Duration::from_secs(20), low);
    resume_refused(&mut h);
    h.wait_for(Duration::from_secs(8), "a charged battery", |o| {
        o.robot_state.is_some_and(|r| r.battery_soc > 15)
    });
    resume_accepted(&mut h);
    finish(h);
}

#[test]
fn a_tilted_robot_holds_until_it_is_upright() {
    let _x = common::shared();
    let mut h = launch("tilt", "[fake_go1]\ntilt_windows = [[12.0, 15.0]]\ntilt_rad = 0.8\n");
    let tilted = |o: &Observer| first_state(o, |r| r.imu_rpy[1].abs() > 0.6);
    hold_with(&mut h, ControllerStatus::HOLD_TILT, Duration::from_secs(20), tilted);
    resume_refused(&mut h);
    h.wait_for(Duration::from_secs(6), "upright", |o| {
        o.robot_state.is_some_and(|r| r.imu_rpy[1].abs() < 0.1)
    });
    resume_accepted(&mut h);
    finish(h);
}

#[test]
fn a_robot_leaving_the_walking_modes_holds_until_it_walks_again() {
    let _x = common::shared();
    let mut h = launch("robot_mode", "[fake_go1]\nmode_windows = [[12.0, 15.0]]\nfault_mode = 7\n");
    let damped = |o: &Observer| first_state(o, |r| r.mode == 7);
    hold_with(&mut h, ControllerStatus::HOLD_ROBOT_MODE, Duration::from_secs(20), damped);
    resume_refused(&mut h);
    h.wait_for(Duration::from_secs(6), "a walking mode", |o| o.robot_state.is_some_and(|r| r.mode != 7));
    resume_accepted(&mut h);
    finish(h);
}

#[test]
fn a_gnss_jump_holds_and_clears_by_itself_once_the_fixes_settle() {
    let _x = common::shared();
    let mut h = launch(
        "gnss_jump",
        "[gps]\nmax_jump_m = 0.3\njump_settle_s = 2.0\n[controller]\nmax_path_error_m = 0.0\n\
         [fake_sensors]\ngps_jump_windows = [[12.0, 60.0]]\ngps_jump_m = 0.8\n",
    );
    let s =
        hold_with(&mut h, ControllerStatus::HOLD_GNSS_JUMP, Duration::from_secs(20), |o| first_jump(o, 0.4));
    resume_refused(&mut h);
    h.wait_for(Duration::from_secs(4), "tracking again by itself", |o| {
        o.last_status().is_some_and(|x| ControllerState::from_u8(x.state) == ControllerState::Tracking)
    });
    let back = *h.obs.last_status().unwrap();
    let settled_s = (back.t_ns - s.t_ns) as f64 * 1e-9;
    assert!(settled_s >= 1.9, "cleared after {settled_s} s, before gps.jump_settle_s");
    finish(h);
}
