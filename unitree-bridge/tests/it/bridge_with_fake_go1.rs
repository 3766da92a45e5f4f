//! The bridge and the fake Go1 together, as separate processes on loopback, driven through
//! iceoryx2 like the controller would.

use std::time::{Duration, Instant};

use crate::common::{Stack, wait_for};
use obqac_ipc::services::{GROUND_TRUTH, ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    CrcForm, GroundTruth, RobotState, TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};

const MS: u64 = 1_000_000;

fn command(seq: u64, u: [f64; 4]) -> VelocityCommand {
    let now = mono_ns();
    VelocityCommand {
        seq,
        t_computed_ns: now,
        valid_until_ns: now + 1_000 * MS,
        u,
        body_height_m: f64::NAN,
        ..VelocityCommand::default()
    }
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

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn a_command_sample_makes_the_fake_robot_move_at_that_velocity() {
    let stack = Stack::new(
        "moves",
        "[fake_go1]\nvelocity_tau_s = 0.02\ninitial_pose = [1.5707963267948966, 10.0, 20.0, 0.28]\n",
    );
    let fake = stack.fake_go1(&[]);
    let robot = fake.addr.to_string();
    let _bridge = stack.bridge(&["--robot", &robot, "--bind", "127.0.0.1:0"]);
    let node = create_node(&stack.ipc, "test_moves").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    let mut seq = 0;

    // Facing north (theta = pi/2): forward 0.4 m/s is +y (north), left 0.1 m/s is -x (west).
    let u = [0.0, 0.4, 0.1, 0.0];
    let at_speed = drive_until(&publisher, &mut seq, u, Duration::from_secs(5), || {
        gt.latest().unwrap().filter(|g| close(g.u_true[1], 0.4, 1e-3) && close(g.u_true[2], 0.1, 1e-3))
    })
    .expect("the fake robot never reached the commanded velocity");
    let mut later: Option<GroundTruth> = None;
    drive_until(&publisher, &mut seq, u, Duration::from_millis(300), || {
        later = gt.latest().unwrap().or(later);
        None::<()>
    });
    let later = later.unwrap();
    let dt = (later.t_ns - at_speed.t_ns) as f64 * 1e-9;
    assert!(dt > 0.2, "window {dt}");
    let (vx_world, vy_world) = ((later.q[1] - at_speed.q[1]) / dt, (later.q[2] - at_speed.q[2]) / dt);
    assert!(close(vx_world, -0.1, 0.01), "world x rate {vx_world}");
    assert!(close(vy_world, 0.4, 0.01), "world y rate {vy_world}");
    assert!(close(later.q[0], std::f64::consts::FRAC_PI_2, 1e-9), "no yaw was commanded");

    // The bridge relays the robot's own view back.
    let rs: RobotState = wait_for(Duration::from_secs(2), || {
        states.latest().unwrap().filter(|s| s.link_lost == 0 && close(s.odom_velocity[0], 0.4, 1e-3))
    })
    .expect("no RobotState with the robot's velocity");
    assert!(close(rs.odom_velocity[1], 0.1, 1e-3));
    assert!(close(rs.imu_rpy[2], std::f64::consts::FRAC_PI_2, 1e-3));
    assert_eq!((rs.mode, rs.crc_form), (2, CrcForm::Encrypted as u8));
    assert!(rs.packets_sent > 0 && rs.packets_received > 0);
    assert_eq!((rs.crc_errors, rs.wrong_source_drops), (0, 0));

    // Yaw rate reaches the robot as CCW positive.
    drive_until(&publisher, &mut seq, [0.5, 0.2, 0.0, 0.0], Duration::from_secs(3), || {
        gt.latest().unwrap().filter(|g| close(g.u_true[0], 0.5, 1e-3) && close(g.u_true[1], 0.2, 1e-3))
    })
    .expect("the fake robot never reached the commanded yaw rate");
}

#[test]
fn with_keep_last_on_the_robot_stopping_the_commands_zeroes_velocity_within_timeout_plus_two_periods() {
    // No lag on the fake robot and 2 kHz physics, so what we time is the bridge's watchdog.
    let stack = Stack::new(
        "keep_last",
        "[bridge]\ncommand_timeout_s = 0.1\nrate_hz = 500.0\n\n\
         [fake_go1]\nvelocity_tau_s = 0.0\nphysics_rate_hz = 2000.0\non_command_loss = \"keep_last\"\n\
         command_loss_timeout_s = 0.01\n",
    );
    let fake = stack.fake_go1(&[]);
    let robot = fake.addr.to_string();
    let _bridge = stack.bridge(&["--robot", &robot, "--bind", "127.0.0.1:0"]);
    let node = create_node(&stack.ipc, "test_keep_last").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let mut seq = 0;
    drive_until(&publisher, &mut seq, [0.0, 0.3, 0.0, 0.0], Duration::from_secs(5), || {
        gt.latest().unwrap().filter(|g| g.u_true[1] == 0.3f32 as f64)
    })
    .expect("never moving");
    // Keep commanding a little longer, then stop the source: the last sample stays in the service,
    // it only gets old.
    drive_until(&publisher, &mut seq, [0.0, 0.3, 0.0, 0.0], Duration::from_millis(50), || None::<()>);
    let t_last = mono_ns();
    seq += 1;
    publisher
        .publish(VelocityCommand { t_computed_ns: t_last, ..command(seq, [0.0, 0.3, 0.0, 0.0]) })
        .unwrap();

    let timeout = 100 * MS;
    let two_periods = 2 * 2 * MS;
    let mut moving_late = None;
    let stopped = wait_for(Duration::from_secs(2), || {
        let mut first_zero = None;
        gt.drain(|g| {
            if g.t_ns > t_last && g.u_true[1] != 0.0 {
                moving_late = Some(g.t_ns - t_last);
            }
            if first_zero.is_none() && g.t_ns > t_last && g.u_true[1] == 0.0 {
                first_zero = Some(g.t_ns - t_last);
            }
        })
        .unwrap();
        first_zero
    })
    .expect("the robot kept walking: the bridge watchdog did not stop it");
    let moving_late = moving_late.unwrap_or(0);
    eprintln!(
        "stopped {:.2} ms after the last command; last moving sample at {:.2} ms",
        stopped as f64 / 1e6,
        moving_late as f64 / 1e6
    );
    // keep_last really kept the robot walking until the bridge's timeout: the zero came from the bridge.
    assert!(moving_late >= timeout - 2 * MS, "robot stopped before the command timeout ({moving_late} ns)");
    assert!(stopped >= timeout, "zero before the timeout ({stopped} ns)");
    assert!(
        stopped <= timeout + two_periods,
        "zero {:.2} ms after the last command, limit 104 ms",
        stopped as f64 / 1e6
    );
}

#[test]
fn corrupted_replies_from_the_fake_robot_are_counted_and_never_published() {
    let stack = Stack::new("corrupt_fake", "[fake_go1]\ncorrupt_crc_rate = 0.3\nseed = 7\n");
    let fake = stack.fake_go1(&[]);
    let robot = fake.addr.to_string();
    let _bridge = stack.bridge(&["--robot", &robot, "--bind", "127.0.0.1:0"]);
    let node = create_node(&stack.ipc, "test_corrupt_fake").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    let mut max_height = 0.0f64;
    let last = wait_for(Duration::from_secs(5), || {
        let mut done = None;
        states
            .drain(|s| {
                if s.body_height.is_finite() {
                    max_height = max_height.max(s.body_height);
                }
                if s.crc_errors >= 20 && s.packets_received >= 40 {
                    done = Some(s);
                }
            })
            .unwrap();
        done
    })
    .expect("no CRC errors counted");
    assert!(max_height < 1.0, "a corrupted state was published (body height {max_height})");
    assert_eq!(last.malformed, 0);
    // roughly 30 % of the replies are corrupted
    let ratio = last.crc_errors as f64 / (last.crc_errors + last.packets_received) as f64;
    assert!((0.15..0.45).contains(&ratio), "crc error ratio {ratio}");
}

#[test]
fn a_non_developer_robot_obeys_only_the_level_flag_and_crc_forms_the_sdk_accepts() {
    // developer = false: with levelFlag 0xEE only the encrypted CRC is accepted; levelFlag 0 needs plain.
    let cases = [
        ("ee_plain", "level_flag = 0xEE\nencrypt_crc = false", false),
        ("ee_encrypted", "level_flag = 0xEE\nencrypt_crc = true", true),
        ("zero_plain", "level_flag = 0x00\nencrypt_crc = false", true),
    ];
    for (name, bridge_keys, obeys) in cases {
        let stack = Stack::new(
            &format!("sdk_rule_{name}"),
            &format!("[bridge]\n{bridge_keys}\n\n[fake_go1]\ndeveloper = false\nvelocity_tau_s = 0.0\n"),
        );
        let fake = stack.fake_go1(&[]);
        let robot = fake.addr.to_string();
        let _bridge = stack.bridge(&["--robot", &robot, "--bind", "127.0.0.1:0"]);
        let node = create_node(&stack.ipc, "test_sdk_rule").unwrap();
        let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
        let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
        let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
        let mut seq = 0;
        let mut moved = false;
        let mut link_up = false;
        drive_until(&publisher, &mut seq, [0.0, 0.3, 0.0, 0.0], Duration::from_millis(600), || {
            moved |= gt.latest().unwrap().is_some_and(|g| g.u_true[1] > 0.0);
            link_up |= states.latest().unwrap().is_some_and(|s| s.packets_received > 50);
            (moved && obeys && link_up).then_some(())
        });
        assert!(link_up, "{name}: the robot must stream state to any client");
        assert_eq!(moved, obeys, "{name}");
    }
}

#[test]
fn the_fake_robot_delays_and_loses_replies_as_configured() {
    let stack = Stack::new("loss_delay", "[fake_go1]\nloss_rate = 0.3\nreply_delay_s = 0.2\nseed = 3\n");
    let fake = stack.fake_go1(&[]);
    let robot = fake.addr.to_string();
    let _bridge = stack.bridge(&["--robot", &robot, "--bind", "127.0.0.1:0"]);
    let node = create_node(&stack.ipc, "test_loss_delay").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    // Both times are upper/lower bounds in the safe direction: "seen sending" is after the first
    // send, the first reply's receive stamp is exact.
    wait_for(Duration::from_secs(3), || states.latest().unwrap().filter(|s| s.packets_sent > 0)).unwrap();
    let seen_sending = mono_ns();
    let first_rx =
        wait_for(Duration::from_secs(3), || states.latest().unwrap().filter(|s| s.packets_received > 0))
            .expect("no reply at all");
    let gap = (first_rx.t_rx_ns as f64 - seen_sending as f64) * 1e-9;
    assert!(
        (0.15..0.5).contains(&gap),
        "first reply {gap:.3} s after the bridge was seen sending, delay 0.2 s"
    );
    let later =
        wait_for(Duration::from_secs(5), || states.latest().unwrap().filter(|s| s.packets_received >= 400))
            .expect("too few replies");
    // replies are produced at the send rate once connected; 30 % are lost, the rest arrive 0.2 s late
    let expected = (later.packets_sent as f64 - 100.0) * 0.7;
    let ratio = later.packets_received as f64 / expected;
    assert!(
        (0.8..1.2).contains(&ratio),
        "received {} of {} sent",
        later.packets_received,
        later.packets_sent
    );
}
