//! The ROS 2 face against the whole stack: `obqac-ros2` started beside the HIL stack, a ROS 2 node
//! of the test's own (ros2-client) on the same DDS domain, on loopback, sees the odometry, the
//! fix, the path, the transform and the diagnostics of the running stack, and starts it through
//! the `start` service when `ros2.accept_commands` is on; with it off there is no service and the
//! controller stays idle.

use crate::common;

use std::time::{Duration, Instant};

use obqac_core::sim::Scenario;
use obqac_ipc::ControllerState;
use obqac_ros2::msgs::{
    DiagnosticArray, NavSatFix, Odometry, Path, RosType, TfMessage, TriggerRequest, TriggerResponse,
};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Client, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile, ServiceMapping,
    ServiceTypeName, Subscription,
};
use serde::de::DeserializeOwned;

/// A DDS domain id no other test or stack on this machine holds, while the lease lives.
fn domain() -> obqac_ipc::dds_domain::DomainLease {
    obqac_ipc::dds_domain::DomainLease::take().expect("a free DDS domain id")
}

/// The test's own ROS 2 node on `domain`.
fn node(domain: u16) -> Node {
    let participant = DomainParticipantBuilder::new(domain).build().expect("a DDS participant on loopback");
    let context = Context::from_domain_participant(participant).unwrap();
    context.new_node(NodeName::new("/", "obqac_test_peer").unwrap(), NodeOptions::new()).unwrap()
}

fn subscribe<T: DeserializeOwned + RosType + 'static>(
    node: &mut Node,
    ns: &str,
    name: &str,
    latched: bool,
) -> Subscription<T> {
    let qos = QosProfile::subscription_default()
        .reliability(if latched {
            Reliability::Reliable { when_full: WhenFull::DEFAULT }
        } else {
            Reliability::BestEffort
        })
        .durability(if latched { Durability::TransientLocal } else { Durability::Volatile })
        .history(History::KeepLast { depth: 5 });
    let topic = node
        .create_topic(&Name::new(ns, name).unwrap(), MessageTypeName::new(T::PACKAGE, T::NAME), &qos)
        .unwrap();
    node.create_subscription(&topic, Some(qos)).unwrap()
}

fn start_client(node: &mut Node) -> Client<TriggerRequest, TriggerResponse> {
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 10 });
    node.create_client(
        ServiceMapping::Enhanced,
        &Name::new("/obqac", "start").unwrap(),
        &ServiceTypeName::new("std_srvs", "Trigger"),
        qos.clone(),
        qos,
    )
    .unwrap()
}

fn take_newest<T>(s: &Subscription<T>) -> Option<T>
where
    T: DeserializeOwned + 'static,
{
    let mut newest = None;
    while let Ok(Some((m, _))) = s.take() {
        newest = Some(m);
    }
    newest
}

fn launch(name: &str, domain: u16, commands: bool) -> common::Hil {
    let extra =
        format!("[ros2]\ndomain_id = {domain}\nnetwork_interface = \"lo\"\naccept_commands = {commands}\n");
    let mut h = common::launch(name, Scenario::FieldCircle, &[&extra], 5);
    h.stack.start("obqac-ros2").expect("obqac-ros2 starts");
    h.wait_for(Duration::from_secs(30), "the first controller status", |o| o.last_status().is_some());
    h
}

#[test]
fn a_ros2_node_sees_the_stack_and_starts_it_through_the_start_service() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let mut h = launch("ros2", d, true);
    let mut peer = node(d);
    let odom = subscribe::<Odometry>(&mut peer, "/obqac", "odom", false);
    let fix = subscribe::<NavSatFix>(&mut peer, "/obqac", "fix", false);
    let path = subscribe::<Path>(&mut peer, "/obqac", "path", true);
    let tf = subscribe::<TfMessage>(&mut peer, "/", "tf", false);
    let diagnostics = subscribe::<DiagnosticArray>(&mut peer, "/obqac", "diagnostics", false);
    let start = start_client(&mut peer);

    let (mut o, mut f, mut p, mut t, mut g) = (None, None, None, None, None);
    let t0 = Instant::now();
    while [o.is_none(), f.is_none(), p.is_none(), t.is_none(), g.is_none()].iter().any(|x| *x) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "ROS 2 messages missing: odom {} fix {} path {} tf {} diagnostics {}",
            o.is_some(),
            f.is_some(),
            p.is_some(),
            t.is_some(),
            g.is_some()
        );
        h.run_for(Duration::from_millis(100));
        o = take_newest(&odom).or(o);
        f = take_newest(&fix).or(f);
        p = take_newest(&path).or(p);
        t = take_newest(&tf).or(t);
        g = take_newest(&diagnostics).or(g);
    }
    let (o, f, p, t, g): (Odometry, NavSatFix, Path, TfMessage, DiagnosticArray) =
        (o.unwrap(), f.unwrap(), p.unwrap(), t.unwrap(), g.unwrap());
    let pose = h.obs.last_status().unwrap().pose;
    assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), ("map", "base_link"));
    let dx = (o.pose.pose.position.x - pose[1]).hypot(o.pose.pose.position.y - pose[2]);
    assert!(dx < 0.2, "odometry {dx} m from the controller's pose (the robot stands)");
    assert!((o.pose.pose.orientation.yaw() - pose[0]).abs() < 0.05);
    assert_eq!(t.transforms[0].child_frame_id, "base_link");
    assert!(f.status.status >= 0 && f.latitude.abs() > 0.0, "a fix: {f:?}");
    assert!(p.poses.len() > 20, "the circle's path: {} poses", p.poses.len());
    let r: Vec<f64> = p.poses.iter().map(|q| q.pose.position.x.hypot(q.pose.position.y)).collect();
    let c = &p.poses[0].pose.position;
    assert!(
        p.poses.iter().all(|q| (q.pose.position.x - c.x).hypot(q.pose.position.y - c.y) < 4.01),
        "radius 2 m: {r:?}"
    );
    assert_eq!(g.status[0].name, "obqac: controller");
    assert!(g.status[0].values.iter().any(|kv| kv.key == "state" && kv.value == "idle"), "{:?}", g.status[0]);

    // start through the service, repeated until the controller accepts (inputs healthy long enough)
    let t0 = Instant::now();
    let mut replies = Vec::new();
    'outer: loop {
        assert!(t0.elapsed() < Duration::from_secs(40), "start never accepted: {replies:?}");
        let _ = start.send_request(TriggerRequest::default());
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_millis(700) {
            h.run_for(Duration::from_millis(50));
            if let Ok(Some((_, r))) = start.receive_response() {
                replies.push(r.message.clone());
                if r.success {
                    break 'outer;
                }
            }
        }
    }
    h.wait_for(Duration::from_secs(5), "tracking after the ROS 2 start", |o| {
        o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == ControllerState::Tracking)
    });
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

#[test]
fn without_accept_commands_there_is_no_start_service_and_the_stack_stays_idle() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let mut h = launch("ros2_off", d, false);
    let mut peer = node(d);
    let odom = subscribe::<Odometry>(&mut peer, "/obqac", "odom", false);
    let start = start_client(&mut peer);
    h.wait_for(Duration::from_secs(30), "healthy inputs", |o| {
        o.last_status().is_some_and(|s| s.hold_causes == 0 || s.input_age_ns[0] < 300_000_000)
    });
    let t0 = Instant::now();
    let mut seen_odom = false;
    while t0.elapsed() < Duration::from_secs(8) {
        let _ = start.send_request(TriggerRequest::default());
        h.run_for(Duration::from_millis(500));
        seen_odom |= take_newest(&odom).is_some();
        assert!(start.receive_response().ok().flatten().is_none(), "a start service answered");
    }
    assert!(seen_odom, "the face publishes (it is on the domain), it only serves nothing");
    assert_eq!(h.state(), Some(ControllerState::Idle));
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

/// The resident set of `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("obqac-ros2 runs");
    let line = status.lines().find_map(|l| l.strip_prefix("VmRSS:")).expect("a VmRSS line");
    line.split_whitespace().next().and_then(|v| v.parse().ok()).expect("a number of KiB")
}

#[test]
fn a_subscriber_that_never_reads_neither_grows_the_face_nor_slows_the_others() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let mut h = launch("ros2_slow", d, false);
    let pid = h.stack.proc("obqac-ros2").unwrap().pid();
    let mut stuck = node(d);
    // reliable readers that are never read: their queues fill, the face's writers keep the last few
    let _never: Vec<Subscription<TfMessage>> =
        (0..4).map(|_| subscribe::<TfMessage>(&mut stuck, "/", "tf", true)).collect();
    let _never_diag = subscribe::<DiagnosticArray>(&mut stuck, "/obqac", "diagnostics", true);
    let mut reader = node(d);
    let odom = subscribe::<Odometry>(&mut reader, "/obqac", "odom", false);
    h.run_for(Duration::from_secs(5));
    while let Ok(Some(_)) = odom.take() {}
    let before = rss_kib(pid);
    let mut counted = 0usize;
    let mut stamps = std::collections::BTreeSet::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(15) {
        h.run_for(Duration::from_millis(100));
        while let Ok(Some((m, _))) = odom.take() {
            counted += 1;
            stamps.insert((m.header.stamp.sec, m.header.stamp.nanosec));
        }
    }
    let after = rss_kib(pid);
    let rate = counted as f64 / t0.elapsed().as_secs_f64();
    println!(
        "obqac-ros2 RSS {before} -> {after} KiB over 15 s with stuck readers; odometry at {rate:.1} Hz, {} distinct",
        stamps.len()
    );
    assert!(after <= before + 2048, "obqac-ros2 grew from {before} KiB to {after} KiB in 15 s");
    assert!(rate > 15.0, "the reading subscriber got {rate:.1} odometry messages per second (20 expected)");
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

/// A circle of radius `r` about `(cx, cy)` as waypoints, and as a ROS 2 path in `map`.
fn circle(cx: f64, cy: f64, r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|i| i as f64 / n as f64 * std::f64::consts::TAU)
        .map(|a| (cx + r * a.cos(), cy + r * a.sin()))
        .collect()
}

fn route_msg(frame: &str, xy: &[(f64, f64)]) -> Path {
    use obqac_ros2::msgs::{Header, PoseStamped};
    let mut p = Path { header: Header { frame_id: frame.into(), ..Header::default() }, poses: vec![] };
    for (x, y) in xy {
        let mut q = PoseStamped { header: p.header.clone(), ..PoseStamped::default() };
        q.pose.position.x = *x;
        q.pose.position.y = *y;
        p.poses.push(q);
    }
    p
}

/// The radius of a closed circular path about the mean of its poses, if all poses agree to 5 cm.
fn radius_about_centre(p: &Path) -> Option<f64> {
    let n = p.poses.len().max(1) as f64;
    let cx = p.poses.iter().map(|q| q.pose.position.x).sum::<f64>() / n;
    let cy = p.poses.iter().map(|q| q.pose.position.y).sum::<f64>() / n;
    let r: Vec<f64> =
        p.poses.iter().map(|q| (q.pose.position.x - cx).hypot(q.pose.position.y - cy)).collect();
    let mean = r.iter().sum::<f64>() / n;
    r.iter().all(|x| (x - mean).abs() < 0.05).then_some(mean)
}

/// A stack whose route is the waypoint file `route.csv` (the field circle's own, 2 m about the
/// origin), with `obqac-ros2` accepting routes into it or not.
fn launch_with_route_file(name: &str, domain: u16, accept: bool) -> (common::Hil, std::path::PathBuf) {
    launch_with_route_file_and(name, domain, accept, "")
}

/// [`launch_with_route_file`] with more `[ros2]` keys.
fn launch_with_route_file_and(
    name: &str,
    domain: u16,
    accept: bool,
    more_ros2: &str,
) -> (common::Hil, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("obqac-ros2-route-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("route.csv");
    let text: String = circle(0.0, 0.0, 2.0, 72).iter().map(|(x, y)| format!("{x},{y}\n")).collect();
    std::fs::write(&file, text).unwrap();
    let extra = format!(
        "[path]\nkind = \"csv\"\ncsv_file = \"{f}\"\n[ros2]\ndomain_id = {domain}\nnetwork_interface = \"lo\"\n\
         accept_routes = {accept}\nroute_file = \"{f}\"\n{more_ros2}",
        f = file.display()
    );
    let mut h = common::launch(name, Scenario::FieldCircle, &[&extra], 5);
    h.stack.start("obqac-ros2").expect("obqac-ros2 starts");
    h.wait_for(Duration::from_secs(30), "the first controller status", |o| o.last_status().is_some());
    (h, file)
}

fn route_writer(node: &mut Node) -> ros2_client::Publisher<Path> {
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 1 });
    let topic = node
        .create_topic(&Name::new("/obqac", "route").unwrap(), MessageTypeName::new("nav_msgs", "Path"), &qos)
        .unwrap();
    node.create_publisher(&topic, Some(qos)).unwrap()
}

/// Sends `route` (again every 300 ms, until discovery matched) until a route status other than
/// `previous` arrives; returns it.
fn send_until_status(
    h: &mut common::Hil,
    writer: &ros2_client::Publisher<Path>,
    status: &Subscription<obqac_ros2::msgs::RosString>,
    route: &Path,
    previous: Option<&str>,
) -> String {
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < Duration::from_secs(30), "no new route status after {previous:?}");
        let _ = writer.publish(route.clone());
        h.run_for(Duration::from_millis(300));
        if let Some(s) = take_newest(status).map(|s| s.data).filter(|s| Some(s.as_str()) != previous) {
            return s;
        }
    }
}

#[test]
fn routes_from_ros2_are_checked_like_a_reload_and_only_a_good_one_replaces_the_running_route() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let (mut h, file) = launch_with_route_file("ros2_route", d, true);
    let original = std::fs::read_to_string(&file).unwrap();
    let mut peer = node(d);
    let writer = route_writer(&mut peer);
    let status = subscribe::<obqac_ros2::msgs::RosString>(&mut peer, "/obqac", "route_status", true);
    let path = subscribe::<Path>(&mut peer, "/obqac", "path", true);

    let mut last: Option<String> = None;
    for (bad, want) in [
        (route_msg("map", &[]), "0 poses"),
        (route_msg("map", &[(0.0, 0.0), (f64::NAN, 1.0), (1.0, 1.0)]), "pose 1"),
        (route_msg("map", &[(0.0, 0.0), (2.0e5, 0.0)]), "within 100000 m"),
        (route_msg("odom", &circle(0.5, 0.5, 1.5, 36)), "frame_id"),
    ] {
        let s = send_until_status(&mut h, &writer, &status, &bad, last.as_deref());
        assert!(s.starts_with("refused: ") && s.contains(want), "{want}: {s}");
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            original,
            "a refused route left the file as it was"
        );
        last = Some(s);
    }
    let good = circle(0.5, 0.5, 1.5, 36);
    let s = send_until_status(&mut h, &writer, &status, &route_msg("map", &good), last.as_deref());
    assert!(s.starts_with("accepted: 37 points, generation 2"), "{s}");
    let reply = h.obs.ctl(obqac_ipc::CtlCommand::Status).unwrap();
    assert_eq!(reply.config_generation, 2, "the controller runs the new route");
    // the face publishes the path the controller now runs: the new circle's points
    let t0 = Instant::now();
    let new_path = loop {
        assert!(t0.elapsed() < Duration::from_secs(10), "the new path was not published");
        h.run_for(Duration::from_millis(100));
        // the new circle (radius 1.5 m about its own centre; [path] centre moves a waypoint file)
        if let Some(p) =
            take_newest(&path).filter(|p| radius_about_centre(p).is_some_and(|r| (r - 1.5).abs() < 0.05))
        {
            break p;
        }
    };
    assert!(new_path.poses.len() > 10);
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
}

#[test]
fn without_accept_routes_a_route_sent_changes_nothing() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let (mut h, file) = launch_with_route_file("ros2_noroute", d, false);
    let original = std::fs::read_to_string(&file).unwrap();
    let mut peer = node(d);
    let writer = route_writer(&mut peer);
    let status = subscribe::<obqac_ros2::msgs::RosString>(&mut peer, "/obqac", "route_status", true);
    let odom = subscribe::<Odometry>(&mut peer, "/obqac", "odom", false);
    let t0 = Instant::now();
    let mut seen_odom = false;
    while t0.elapsed() < Duration::from_secs(6) {
        let _ = writer.publish(route_msg("map", &circle(0.5, 0.5, 1.5, 36)));
        h.run_for(Duration::from_millis(300));
        seen_odom |= take_newest(&odom).is_some();
        assert!(take_newest(&status).is_none(), "a route status was published");
    }
    assert!(seen_odom, "the face is on the domain");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), original);
    assert_eq!(h.obs.ctl(obqac_ipc::CtlCommand::Status).unwrap().config_generation, 1, "no reload");
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
}

/// The interop peers' harness of the workspace (CycloneDDS's Python binding).
#[path = "../../interop/peer.rs"]
mod peer;

#[test]
fn a_cyclonedds_ros2_peer_reads_the_stack_sends_routes_and_starts_and_stops_it() {
    let _x = common::shared();
    let lease = domain();
    let d = lease.id;
    let (mut h, file) = launch_with_route_file_and("ros2_cyclone", d, true, "accept_commands = true\n");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../live/ros2/interop/ros2_peer.py");
    let mut cyc = peer::Peer::spawn(&script, d, &[]);
    // the first event named `event` that `pred` accepts, among those seen already (events of other
    // names arrive while the test waits for one) or to come
    let mut wait = |event: &str, h: &mut common::Hil, pred: &dyn Fn(&serde_json::Value) -> bool| {
        if let Some(v) = cyc.seen.iter().find(|v| v["event"] == event && pred(v)) {
            return v.clone();
        }
        let t0 = Instant::now();
        loop {
            h.alive();
            let _ = h.obs.poll();
            if let Some(v) = cyc.expect(event, Duration::from_millis(100), |v| pred(v)) {
                return v;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "Cyclone never got {event}; its events: {:?}",
                cyc.seen
            );
        }
    };
    let o = wait("odom", &mut h, &|_| true);
    assert_eq!((o["frame"].as_str(), o["child"].as_str()), (Some("map"), Some("base_link")));
    let pose = h.obs.last_status().unwrap().pose;
    let (x, y) = (o["x"].as_f64().unwrap(), o["y"].as_f64().unwrap());
    assert!((x - pose[1]).hypot(y - pose[2]) < 0.2, "odometry at ({x}, {y}), the controller at {pose:?}");
    let f = wait("fix", &mut h, &|_| true);
    assert_eq!(f["frame"].as_str(), Some("gps"));
    assert!(f["lat"].as_f64().unwrap().abs() > 0.0 && f["status"].as_i64().unwrap() >= 0, "{f}");
    let g = wait("diagnostics", &mut h, &|_| true);
    assert_eq!((g["name"].as_str(), g["state"].as_str()), (Some("obqac: controller"), Some("idle")));
    // the route file's circle (radius 2 m), transient local: Cyclone joined after it was sent
    let p = wait("path", &mut h, &|v| v["n"].as_u64().unwrap_or(0) > 20);
    assert!((p["r_max"].as_f64().unwrap() - 2.0).abs() < 0.05, "{p}");
    // a route with a NaN is refused by name, the circle of Cyclone's is accepted and becomes the path
    let refused =
        wait("route_status", &mut h, &|v| v["text"].as_str().is_some_and(|t| t.starts_with("refused")));
    assert!(refused["text"].as_str().unwrap().contains("pose 1"), "{refused}");
    let accepted =
        wait("route_status", &mut h, &|v| v["text"].as_str().is_some_and(|t| t.starts_with("accepted")));
    assert!(accepted["text"].as_str().unwrap().contains("37 points"), "{accepted}");
    let p = wait("path", &mut h, &|v| (v["r_max"].as_f64().unwrap_or(0.0) - 1.5).abs() < 0.05);
    assert!((p["r_min"].as_f64().unwrap() - 1.5).abs() < 0.05, "{p}");
    // start through the service, as a Fast DDS client calls it, until accepted
    wait("start", &mut h, &|v| v["success"].as_bool() == Some(true));
    h.wait_for(Duration::from_secs(5), "tracking after Cyclone's start", |o| {
        o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == ControllerState::Tracking)
    });
    wait("stop", &mut h, &|v| v["success"].as_bool() == Some(true));
    h.wait_for(Duration::from_secs(5), "idle after Cyclone's stop", |o| {
        o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == ControllerState::Idle)
    });
    drop(cyc);
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
    let _ = std::fs::remove_dir_all(file.parent().unwrap());
}
