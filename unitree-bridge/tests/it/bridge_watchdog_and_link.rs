//! The bridge process against a test socket that plays the robot: exact datagrams, exact counters.

use crate::common;

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use crate::common::{FakeRobotSocket, Stack, is_zero, realtime_ns, wait_for};
use obqac_ipc::services::{ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    ControllerState, RobotState, TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};
use obqac_unitree::codec::high_state::field;
use obqac_unitree::codec::{Header, HighCmd, HighState, WireCrc};

const MS: u64 = 1_000_000;

fn command(seq: u64, u: [f64; 4], valid_ms: u64) -> VelocityCommand {
    let now = mono_ns();
    VelocityCommand {
        seq,
        t_computed_ns: now,
        valid_until_ns: now + valid_ms * MS,
        u,
        body_height_m: f64::NAN,
        ..VelocityCommand::default()
    }
}

fn robot_state(height: f32) -> HighState {
    HighState { header: Header::high_level(), mode: 2, body_height: height, ..HighState::default() }
}

/// Starts a bridge towards `robot` and returns it with its address as seen from the robot.
fn bridge_for(stack: &Stack, robot: &FakeRobotSocket, extra: &[&str]) -> (common::Proc, SocketAddr) {
    let addr = robot.addr.to_string();
    let mut args = vec!["--robot", addr.as_str(), "--bind", "127.0.0.1:0"];
    args.extend_from_slice(extra);
    let bridge = stack.bridge(&args);
    let (_, _, from, _) = robot.recv_cmd().expect("no HighCmd from the bridge");
    assert_eq!(from, bridge.addr, "the bridge sends from its bound address");
    (bridge, from)
}

/// Waits, without a fixed sleep, until the bridge acts on `publisher`'s samples: publishes a
/// short-lived marker command every 2 ms until the robot sees it on the wire, then waits until the
/// marker has expired and the bridge is back to zero velocity, and drains what is queued. The bridge
/// is then in the state it starts in (zero velocity, nothing fresh), with this publisher connected.
fn wait_until_the_bridge_hears(publisher: &TopicPublisher<VelocityCommand>, robot: &FakeRobotSocket) {
    const MARKER: f32 = 0.0625; // exact in f32, used by no test
    const MARKER_VALID_MS: u64 = 20; // shorter than every command timeout used here
    let mut last_publish: Option<Instant> = None;
    wait_for(Duration::from_secs(5), || {
        if last_publish.is_none_or(|t| t.elapsed() >= Duration::from_millis(2)) {
            publisher.publish(command(0, [0.0, MARKER as f64, 0.0, 0.0], MARKER_VALID_MS)).unwrap();
            last_publish = Some(Instant::now());
        }
        robot.recv_cmd().filter(|(c, ..)| c.velocity[0] == MARKER)
    })
    .expect("the bridge never sent the marker command: its subscriber is not connected");
    // Datagrams arrive in send order: the first zero after a marker comes after the newest marker
    // expired, and nothing is published any more.
    wait_for(Duration::from_secs(1), || robot.recv_cmd().filter(|(c, ..)| is_zero(c)))
        .expect("the marker command never expired");
    robot.drain();
}

/// Sends `n` copies of a datagram.
fn send_n(socket: &UdpSocket, bytes: &[u8], to: SocketAddr, n: usize) {
    for _ in 0..n {
        socket.send_to(bytes, to).unwrap();
    }
}

#[test]
fn zero_velocity_until_the_first_command_at_the_configured_rate() {
    let stack = Stack::new("startup_zero", "");
    let robot = FakeRobotSocket::new();
    let (_bridge, _) = bridge_for(&stack, &robot, &[]);
    let start = Instant::now();
    let mut n = 0;
    robot.drain();
    while start.elapsed() < Duration::from_millis(300) {
        let (c, crc, _, _) = robot.recv_cmd().unwrap();
        assert!(is_zero(&c), "moving without a command: {c:?}");
        assert_eq!(
            (c.mode, c.gait_type, c.header.level_flag, crc, c.bms.off),
            (2, 1, 0xEE, WireCrc::Plain, 0)
        );
        n += 1;
    }
    // 500 Hz for 0.3 s is 150 datagrams; allow for a loaded machine but not for a slow loop.
    assert!(n >= 100, "only {n} datagrams in 300 ms");
}

/// Milliseconds between two realtime stamps.
fn ms(from: u64, to: u64) -> f64 {
    (to as f64 - from as f64) / 1e6
}

#[test]
fn a_new_command_is_sent_at_once_and_hold_or_expiry_zeroes_at_once() {
    // 50 Hz: a periodic send would come 10 ms after the sample on average, the immediate one within
    // a fraction of a millisecond. Times are the kernel's arrival stamps.
    let stack = Stack::new("immediate", "[bridge]\nrate_hz = 50.0\ncommand_timeout_s = 1.0\n");
    let robot = FakeRobotSocket::new();
    let (_bridge, _) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_immediate").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    wait_until_the_bridge_hears(&publisher, &robot);
    let first = |robot: &FakeRobotSocket, pred: &dyn Fn(&HighCmd) -> bool| -> u64 {
        let t0 = Instant::now();
        loop {
            let (c, _, _, t) = robot.recv_cmd().expect("no HighCmd");
            if pred(&c) {
                return t;
            }
            assert!(t0.elapsed() < Duration::from_secs(1), "expected datagram never sent");
        }
    };
    for (i, v) in [0.1f32, 0.2, 0.3, 0.4, 0.5].into_iter().enumerate() {
        // Not a wait for anything: moves each sample to another phase of the 20 ms send grid.
        std::thread::sleep(Duration::from_millis(3 + 3 * i as u64));
        robot.drain();
        let t_pub = realtime_ns();
        publisher.publish(command(i as u64 + 1, [0.0, v as f64, 0.0, 0.0], 1000)).unwrap();
        let t = first(&robot, &|c| c.velocity[0] == v);
        assert!(ms(t_pub, t) < 5.0, "command {v} reached the wire {:.2} ms after publish", ms(t_pub, t));
    }

    robot.drain();
    let t_pub = realtime_ns();
    publisher.publish(VelocityCommand::hold(10, mono_ns(), 1000 * MS, ControllerState::Hold)).unwrap();
    let t = first(&robot, &is_zero);
    assert!(ms(t_pub, t) < 5.0, "hold zeroed {:.2} ms after publish", ms(t_pub, t));

    // valid for 30 ms: walks, then expires to zero without any further sample
    robot.drain();
    let t_pub = realtime_ns();
    publisher.publish(command(11, [0.0, 0.7, 0.0, 0.0], 30)).unwrap();
    first(&robot, &|c| c.velocity[0] == 0.7);
    let t = first(&robot, &is_zero);
    assert!(ms(t_pub, t) >= 29.9, "zero before valid_until: {:.2} ms", ms(t_pub, t));
    assert!(ms(t_pub, t) < 35.0, "expiry zeroed after {:.2} ms, not at once", ms(t_pub, t));
}

#[test]
fn a_stale_command_is_zeroed_within_the_command_timeout_plus_two_periods() {
    let stack = Stack::new("stale", "[bridge]\ncommand_timeout_s = 0.05\nrate_hz = 500.0\n");
    let robot = FakeRobotSocket::new();
    let (_bridge, _) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_stale").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    wait_until_the_bridge_hears(&publisher, &robot);
    let t_cmd = realtime_ns();
    publisher.publish(command(1, [0.2, 0.5, -0.1, 0.0], 10_000)).unwrap();
    let mut walked = 0;
    let zero = wait_for(Duration::from_secs(1), || {
        let (h, _, _, t) = robot.recv_cmd()?;
        if is_zero(&h) && walked > 0 {
            return Some(t);
        }
        if !is_zero(&h) {
            assert_eq!((h.mode, h.velocity, h.yaw_speed), (2, [0.5, -0.1], 0.2));
            walked += 1;
        }
        None
    })
    .expect("never zeroed");
    assert!(walked >= 10, "walked for only {walked} datagrams");
    let after = ms(t_cmd, zero);
    eprintln!("stale command zeroed {after:.2} ms after publish");
    assert!(
        (50.0..=54.0).contains(&after),
        "stale command zeroed after {after:.2} ms (timeout 50 ms + 2 x 2 ms)"
    );
}

#[test]
fn sigterm_sends_zero_velocity_for_at_least_50_ms_then_exits_0() {
    let stack = Stack::new("sigterm", "");
    let robot = FakeRobotSocket::new();
    let (mut bridge, _) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_sigterm").unwrap();
    let publisher = TopicPublisher::new(&node, VELOCITY_COMMAND).unwrap();
    let mut seq = 0;
    // The controller keeps commanding throughout: only the signal may stop the robot.
    let publish = |seq: &mut u64| {
        *seq += 1;
        publisher.publish(command(*seq, [0.0, 0.6, 0.0, 0.0], 1000)).unwrap();
    };
    wait_for(Duration::from_secs(2), || {
        publish(&mut seq);
        robot.recv_cmd().filter(|(c, ..)| c.velocity[0] == 0.6)
    })
    .expect("never walking");
    let t_sig = realtime_ns();
    bridge.sigterm();
    let mut first_zero: Option<u64> = None;
    let mut last_zero = t_sig;
    robot.socket.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let started = Instant::now();
    let status = loop {
        publish(&mut seq);
        if let Some((c, _, _, t)) = robot.recv_cmd() {
            if is_zero(&c) {
                first_zero.get_or_insert(t);
                last_zero = t;
            } else {
                assert!(first_zero.is_none(), "walking again after the stop began");
            }
        } else if let Some(st) = bridge.try_exit() {
            break st;
        }
        assert!(started.elapsed() < Duration::from_secs(3), "bridge did not exit");
    };
    let first_zero = first_zero.expect("no zero-velocity datagram after SIGTERM");
    assert!(ms(t_sig, first_zero) < 10.0, "stop began {:.2} ms after the signal", ms(t_sig, first_zero));
    assert!(ms(first_zero, last_zero) >= 50.0, "zero only for {:.2} ms", ms(first_zero, last_zero));
    assert_eq!(status.code(), Some(0), "exit status {status:?}");
}

#[test]
fn datagrams_from_a_wrong_source_port_are_ignored_and_counted() {
    let stack = Stack::new("wrong_source", "");
    let robot = FakeRobotSocket::new();
    let (_bridge, bridge_addr) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_wrong_source").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    let intruder = UdpSocket::bind("127.0.0.1:0").unwrap();
    // Valid HighState, right IP, wrong port.
    send_n(&intruder, &robot_state(0.11).encode(WireCrc::Encrypted), bridge_addr, 25);
    let mut seen_intruder = false;
    let last: RobotState = wait_for(Duration::from_secs(3), || {
        robot.send_state(&robot_state(0.30), bridge_addr);
        let mut done = None;
        states
            .drain(|s| {
                seen_intruder |= s.body_height == 0.11f32 as f64;
                if s.wrong_source_drops == 25 && s.packets_received >= 5 {
                    done = Some(s);
                }
            })
            .unwrap();
        done
    })
    .expect("the wrong-source datagrams were not counted");
    assert!(!seen_intruder, "a state from the wrong source was published");
    assert_eq!(last.body_height, 0.30f32 as f64);
    assert_eq!((last.crc_errors, last.malformed, last.link_lost), (0, 0, 0));
}

#[test]
fn corrupted_crcs_and_malformed_datagrams_are_counted_and_dropped() {
    let stack = Stack::new("bad_crc", "");
    let robot = FakeRobotSocket::new();
    let (_bridge, bridge_addr) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_bad_crc").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    let mut bad = robot_state(0.30).encode(WireCrc::Plain);
    bad[field::BODY_HEIGHT].copy_from_slice(&99.0f32.to_le_bytes());
    send_n(&robot.socket, &bad, bridge_addr, 7);
    let good = robot_state(0.30).encode(WireCrc::Plain);
    send_n(&robot.socket, &good[..1000], bridge_addr, 3); // truncated
    send_n(&robot.socket, &HighCmd::sdk_init().encode(WireCrc::Plain), bridge_addr, 2); // wrong type
    let mut bad_head = good;
    bad_head[0] = 0xFF;
    send_n(&robot.socket, &bad_head, bridge_addr, 1);
    let mut seen_bad = false;
    let last = wait_for(Duration::from_secs(3), || {
        robot.socket.send_to(&good, bridge_addr).unwrap();
        let mut done = None;
        states
            .drain(|s| {
                seen_bad |= s.body_height > 1.0;
                if s.crc_errors == 7 && s.malformed == 6 && s.packets_received >= 5 {
                    done = Some(s);
                }
            })
            .unwrap();
        done
    })
    .expect("bad datagrams not counted exactly");
    assert!(!seen_bad, "a corrupted state was published");
    assert_eq!(last.crc_form, obqac_ipc::CrcForm::Plain as u8);
    assert_eq!(last.wrong_source_drops, 0);
}

#[test]
fn link_loss_is_flagged_when_the_robot_goes_silent_and_cleared_when_it_returns() {
    let stack = Stack::new("link_loss", "[bridge]\nlink_loss_timeout_s = 0.1\n");
    let robot = FakeRobotSocket::new();
    let (_bridge, bridge_addr) = bridge_for(&stack, &robot, &[]);
    let node = create_node(&stack.ipc, "test_link_loss").unwrap();
    let states = TopicSubscriber::new(&node, ROBOT_STATE).unwrap();
    let lost_at_start =
        wait_for(Duration::from_secs(2), || states.latest().unwrap().filter(|s| s.link_lost == 1)).is_some();
    assert!(lost_at_start, "no state reported link loss before the robot ever answered");
    wait_for(Duration::from_secs(2), || {
        robot.send_state(&robot_state(0.3), bridge_addr);
        states.latest().unwrap().filter(|s| s.link_lost == 0)
    })
    .expect("link never came up");
    let t = Instant::now();
    let s = wait_for(Duration::from_secs(2), || states.latest().unwrap().filter(|s| s.link_lost == 1))
        .expect("silence not flagged");
    assert!(t.elapsed() < Duration::from_millis(300), "flagged after {:?}", t.elapsed());
    assert!(s.last_rx_age_ns > 100 * MS);
}

#[test]
fn measure_mode_reports_send_jitter_and_command_latency() {
    let stack = Stack::new("measure", "");
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = sink.local_addr().unwrap().to_string();
    let out = std::process::Command::new(common::BRIDGE)
        .args(["--config", stack.config.to_str().unwrap(), "--robot", &addr, "--bind", "127.0.0.1:0"])
        .args(["--measure", "0.5"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for key in [
        "send_period_jitter: n=",
        "send_lateness: n=",
        "command_to_wire_latency: n=",
        "floor_period_jitter: n=",
        "floor_lateness: n=",
    ] {
        let line =
            text.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("{key} missing:\n{text}"));
        let n: usize = line[key.len()..].split_whitespace().next().unwrap().parse().unwrap();
        assert!(n >= 10, "{line}");
    }
    // The floor runs before and after, each as long as the run, and the ratio is printed.
    for key in ["floor_before: 500 Hz,", "floor_after: 500 Hz,", "send_period_jitter_vs_floor: p50 "] {
        assert!(text.lines().any(|l| l.starts_with(key)), "{key} missing:\n{text}");
    }
}

#[test]
fn an_invalid_config_is_refused_naming_the_key() {
    let stack = Stack::new("bad_config", "[bridge]\nmax_forward_mps = 2.0\n");
    let out = std::process::Command::new(common::BRIDGE)
        .args(["--config", stack.config.to_str().unwrap(), "--check-config"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bridge.max_forward_mps = 2"), "{err}");
}
