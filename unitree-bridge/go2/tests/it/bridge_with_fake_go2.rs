//! The Go2 bridge and the fake Go2 as separate processes, talking DDS (rustdds on both ends) on
//! loopback, driven through iceoryx2 as the controller drives them.

use std::time::{Duration, Instant};

use obqac_ipc::services::{GROUND_TRUTH, ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{GroundTruth, RobotState, TopicPublisher, TopicSubscriber, VelocityCommand, create_node};

use crate::common::{Stack, command, wait_for};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Publishes `u` every 10 ms until `done` returns Some (or `timeout`).
fn drive_until<T>(
    publisher: &TopicPublisher<VelocityCommand>,
    seq: &mut u64,
    u: [f64; 4],
    timeout: Duration,
    mut done: impl FnMut() -> Option<T>,
) -> Option<T> {
    let mut next_pub = Instant::now();
    wait_for(timeout, || {
        if Instant::now() >= next_pub {
            *seq += 1;
            publisher.publish(command(*seq, u)).unwrap();
            next_pub += Duration::from_millis(10);
        }
        done()
    })
}

/// The fake's pose turned into a RobotState by the bridge, once the link is up.
fn first_state(states: &TopicSubscriber<RobotState>) -> RobotState {
    wait_for(Duration::from_secs(10), || {
        states.latest().unwrap().filter(|s| s.link_lost == 0 && s.t_rx_ns != 0)
    })
    .expect("no RobotState with the link up: the bridge never received rt/sportmodestate")
}

#[test]
fn go2_a_command_on_iceoryx2_moves_the_fake_go2_and_its_state_arrives_as_robot_state() {
    let stack = Stack::new(
        "moves",
        "",
        "[fake_go2]\nvelocity_tau_s = 0.02\ninitial_pose = [1.5707963267948966, 10.0, 20.0, 0.32]\ninitial_soc_pct = 77.0\n",
    );
    let _fake = stack.fake_go2();
    let _bridge = stack.bridge();
    let node = create_node(&stack.ipc, "test_go2_moves").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();

    first_state(&states);
    let s = wait_for(Duration::from_secs(2), || states.latest().unwrap().filter(|s| s.battery_soc != 0))
        .expect("no rt/lowstate reached RobotState");
    assert!(
        close(s.odom_position[0], 10.0, 1e-3) && close(s.odom_position[1], 20.0, 1e-3),
        "{:?}",
        s.odom_position
    );
    assert!(close(s.imu_rpy[2], std::f64::consts::FRAC_PI_2, 1e-3), "heading {}", s.imu_rpy[2]);
    assert_eq!(s.battery_soc, 77);
    assert!(s.battery_power_w() > 0.0, "power {}", s.battery_power_w());

    // Facing north: forward 0.4 m/s is +y (north), left 0.1 m/s is -x (west).
    let mut seq = 0;
    let u = [0.0, 0.4, 0.1, 0.0];
    let at_speed = drive_until(&publisher, &mut seq, u, Duration::from_secs(5), || {
        gt.latest().unwrap().filter(|g| close(g.u_true[1], 0.4, 1e-3) && close(g.u_true[2], 0.1, 1e-3))
    })
    .expect("the fake Go2 never reached the commanded velocity");
    let mut later: Option<GroundTruth> = None;
    drive_until(&publisher, &mut seq, u, Duration::from_millis(300), || {
        later = gt.latest().unwrap().or(later);
        None::<()>
    });
    let later = later.unwrap();
    let dt = (later.t_ns - at_speed.t_ns) as f64 * 1e-9;
    let (vx_world, vy_world) = ((later.q[1] - at_speed.q[1]) / dt, (later.q[2] - at_speed.q[2]) / dt);
    assert!(close(vx_world, -0.1, 0.01) && close(vy_world, 0.4, 0.01), "world rates {vx_world} {vy_world}");
    let moving = wait_for(Duration::from_secs(1), || {
        states
            .latest()
            .unwrap()
            .filter(|s| close(s.odom_velocity[0], 0.4, 0.01) && s.odom_position[1] > 20.05)
    });
    assert!(moving.is_some(), "RobotState does not report the walk: {:?}", states.latest().unwrap());
}

#[test]
fn go2_a_stale_command_stops_a_fake_go2_that_would_keep_walking() {
    // keep_last: the fake walks on at its last Move forever, so only the bridge can stop it.
    let stack =
        Stack::new("stale", "", "[fake_go2]\nvelocity_tau_s = 0.02\non_command_loss = \"keep_last\"\n");
    let _fake = stack.fake_go2();
    let _bridge = stack.bridge();
    let node = create_node(&stack.ipc, "test_go2_stale").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    first_state(&states);
    let mut seq = 0;
    drive_until(&publisher, &mut seq, [0.3, 0.5, 0.0, 0.0], Duration::from_secs(5), || {
        gt.latest().unwrap().filter(|g| close(g.u_true[1], 0.5, 1e-3))
    })
    .expect("the fake Go2 never walked");
    let last_command = Instant::now();
    // No more commands: 0.1 s command timeout, then StopMove and zero Move.
    let stopped = wait_for(Duration::from_secs(2), || {
        gt.latest().unwrap().filter(|g| g.u_true[..3].iter().all(|v| v.abs() < 0.01))
    });
    assert!(stopped.is_some(), "the fake Go2 still walks: {:?}", gt.latest().unwrap());
    // 0.1 s timeout + 4 tau of lag (0.08 s) + DDS and scheduling slack on a loaded machine
    assert!(
        last_command.elapsed() < Duration::from_millis(800),
        "stopped after {:?}",
        last_command.elapsed()
    );
}

#[test]
fn go2_sigterm_stops_the_robot_and_the_bridge_exits_0() {
    let stack =
        Stack::new("sigterm", "", "[fake_go2]\nvelocity_tau_s = 0.02\non_command_loss = \"keep_last\"\n");
    let fake = stack.fake_go2();
    let mut bridge = stack.bridge();
    let node = create_node(&stack.ipc, "test_go2_sigterm").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    first_state(&states);
    let mut seq = 0;
    drive_until(&publisher, &mut seq, [0.0, 0.5, 0.0, 0.0], Duration::from_secs(5), || {
        gt.latest().unwrap().filter(|g| close(g.u_true[1], 0.5, 1e-3))
    })
    .expect("the fake Go2 never walked");
    // Commands keep coming: only the shutdown can stop the robot.
    bridge.signal(libc::SIGTERM);
    let status = drive_until(&publisher, &mut seq, [0.0, 0.5, 0.0, 0.0], Duration::from_secs(3), || {
        bridge.wait_exit(Duration::ZERO)
    })
    .expect("the bridge did not exit on SIGTERM");
    assert!(status.success(), "{status:?}\n{}", bridge.log_text());
    let stopped =
        wait_for(Duration::from_secs(1), || gt.latest().unwrap().filter(|g| g.u_true[1].abs() < 0.01));
    assert!(stopped.is_some(), "the fake Go2 still walks after the bridge stopped:\n{}", fake.log_text());
}

#[test]
fn go2_link_loss_is_reported_when_the_robot_goes_away() {
    let stack = Stack::new("link", "link_loss_timeout_s = 0.3", "");
    let mut fake = stack.fake_go2();
    let _bridge = stack.bridge();
    let node = create_node(&stack.ipc, "test_go2_link").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    first_state(&states);
    fake.signal(libc::SIGKILL);
    fake.wait_exit(Duration::from_secs(2)).expect("the fake Go2 did not die");
    let lost = wait_for(Duration::from_secs(2), || states.latest().unwrap().filter(|s| s.link_lost == 1));
    assert!(lost.is_some(), "link loss not reported: {:?}", states.latest().unwrap());
}
