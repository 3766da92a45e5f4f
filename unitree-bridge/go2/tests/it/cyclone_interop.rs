//! Interop against a DDS implementation that is not ours: CycloneDDS (its Python binding, the
//! robot's own DDS stack in a newer version) plays the robot against our bridge, and plays
//! Unitree's SDK client against our fake Go2, on loopback.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use obqac_ipc::services::{GROUND_TRUTH, ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{TopicPublisher, TopicSubscriber, create_node};

use crate::common::{Stack, command, wait_for};
use crate::peer::Peer;

fn script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("interop").join(name)
}

fn api(v: &serde_json::Value) -> i64 {
    v["api_id"].as_i64().unwrap_or(-1)
}

fn move_of(v: &serde_json::Value) -> Option<[f64; 3]> {
    obqac_go2::sport::parse_move(v["parameter"].as_str()?)
}

#[test]
fn cyclone_robot_gets_stop_move_then_move_from_the_bridge_and_its_state_becomes_robot_state() {
    let stack = Stack::new("cyc_robot", "", "");
    let mut robot = Peer::spawn(&script("robot_peer.py"), stack.domain.id, &[]);
    let _bridge = stack.bridge();
    let node = create_node(&stack.ipc, "test_cyc_robot").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();

    // Zero until the first command: the robot, new to the bridge, gets StopMove (with a reply)
    // 0.1 s and again 0.5 s after the match, and Move zero, noreply, between.
    let stop = robot.expect("request", Duration::from_secs(10), |v| api(v) == 1003).expect("no StopMove");
    assert_eq!(
        (stop["noreply"].as_bool(), stop["lease"].as_i64(), stop["priority"].as_i64()),
        (Some(false), Some(0), Some(0))
    );
    let zero = robot.expect("request", Duration::from_secs(2), |v| api(v) == 1008).expect("no zero Move");
    assert_eq!((move_of(&zero), zero["noreply"].as_bool()), (Some([0.0; 3]), Some(true)));
    robot.expect("request", Duration::from_secs(2), |v| api(v) == 1003).expect("no second StopMove");

    // The robot's state, as the bridge publishes it.
    let s = wait_for(Duration::from_secs(5), || {
        states.latest().unwrap().filter(|s| s.link_lost == 0 && s.battery_soc == 66)
    })
    .expect("Cyclone's SportModeState_/LowState_ never became RobotState");
    assert!(
        (s.odom_position[0] - 12.5).abs() < 1e-6 && (s.odom_position[1] + 3.25).abs() < 1e-6,
        "{:?}",
        s.odom_position
    );
    assert!((s.imu_rpy[2] - 0.5).abs() < 1e-6 && s.battery_current_ma == -2500);

    // A command: Move (x, y, z) = (v_x, v_y, omega_z), at the move rate while fresh.
    let mut seq = 0;
    let mut next_pub = Instant::now();
    let first = wait_for(Duration::from_secs(3), || {
        if Instant::now() >= next_pub {
            seq += 1;
            publisher.publish(command(seq, [0.3, 0.5, -0.2, 0.0])).unwrap();
            next_pub += Duration::from_millis(10);
        }
        robot.expect("request", Duration::from_millis(1), |v| move_of(v) == Some([0.5, -0.2, 0.3]))
    })
    .expect("the command never reached the robot as Move");
    let mut ids = vec![first["id"].as_i64().unwrap()];
    // Stale from here: one StopMove and zero Moves follow, request ids still increasing.
    let stop = robot.expect("request", Duration::from_secs(2), |v| {
        ids.push(v["id"].as_i64().unwrap());
        api(v) == 1003
    });
    assert!(stop.is_some(), "no StopMove after the command went stale");
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "request ids not increasing: {ids:?}");
    let zero = robot
        .expect("request", Duration::from_secs(1), |v| api(v) == 1008)
        .expect("no zero Move after the stop");
    assert_eq!(move_of(&zero), Some([0.0; 3]));
    // and zero Move at the move rate (50 Hz) from then on
    let later = robot.collect_for(Duration::from_millis(400));
    let zeros = later.iter().filter(|v| api(v) == 1008 && move_of(v) == Some([0.0; 3])).count();
    assert!(zeros >= 10, "{zeros} zero Moves in 0.4 s");
    assert!(
        later.iter().all(|v| v["event"] != "request" || move_of(v) == Some([0.0; 3])),
        "walks again: {later:?}"
    );
    let posture: Vec<_> =
        robot.seen.iter().filter(|v| v["event"] == "request" && ![1003, 1008].contains(&api(v))).collect();
    assert!(posture.is_empty(), "the bridge sent other calls than Move and StopMove: {posture:?}");
}

#[test]
fn cyclone_client_drives_our_fake_go2_and_reads_its_state() {
    let stack = Stack::new("cyc_client", "", "[fake_go2]\nvelocity_tau_s = 0.02\ninitial_soc_pct = 55.0\n");
    let fake = stack.fake_go2();
    let node = create_node(&stack.ipc, "test_cyc_client").unwrap();
    let gt = TopicSubscriber::new(&node, GROUND_TRUTH).unwrap();
    let mut client = Peer::spawn(&script("bridge_peer.py"), stack.domain.id, &["0.3", "2.0"]);

    let stand = client
        .expect("response", Duration::from_secs(10), |v| api(v) == 1002)
        .expect("no BalanceStand response");
    assert_eq!(stand["code"].as_i64(), Some(0));
    let walking = client.expect("state", Duration::from_secs(5), |v| {
        v["velocity"][0].as_f64().is_some_and(|vx| (vx - 0.3).abs() < 0.01) && v["mode"].as_i64() == Some(3)
    });
    assert!(walking.is_some(), "Cyclone never read the fake walking at 0.3 m/s:\n{}", fake.log_text());
    assert_eq!(walking.unwrap()["soc"].as_i64(), Some(55), "LowState_ battery");
    let g = gt.latest().unwrap().expect("GroundTruth");
    assert!((g.u_true[1] - 0.3).abs() < 0.01, "true speed {}", g.u_true[1]);
    let down =
        client.expect("response", Duration::from_secs(5), |v| api(v) == 1005).expect("no StandDown response");
    assert_eq!(
        down["code"].as_i64(),
        Some(obqac_go2::fake_go2::run::CODE_REFUSED as i64),
        "a posture change is refused"
    );
    let stop =
        client.expect("response", Duration::from_secs(5), |v| api(v) == 1003).expect("no StopMove response");
    assert_eq!(stop["code"].as_i64(), Some(0));
    let done = client.expect("done", Duration::from_secs(5), |_| true).expect("the client did not finish");
    assert_eq!(done["unanswered"], serde_json::json!([]));
    let still =
        wait_for(Duration::from_secs(1), || gt.latest().unwrap().filter(|g| g.u_true[1].abs() < 0.01));
    assert!(still.is_some(), "the fake Go2 walks on after StopMove");
}
