//! A reload that changes the path (or its speed) while a run is under way, driven through the
//! engine: the robot holds until the operator resumes, and the resume continues from the new
//! path's reference nearest the robot, within the lap the robot was in.

use obqac_daemon::engine::Engine;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::telemetry::Shared;
use obqac_ipc::{ConfigFile, ControllerState, ControllerStatus, CtlCommand, CtlRequest, RobotState};

const TS_NS: u64 = 50_000_000;
const BASE: &str = "[controller]\npose_source = \"odometry\"\nhealthy_before_resume_s = 0.0\n\
                    [path]\nkind = \"circle\"\nanchor = \"start_pose\"\nend = \"loop\"\nlaps = 3\n";

fn prepared(text: &str, generation: u64) -> Box<Prepared> {
    let mut p = Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap();
    p.generation = generation;
    Box::new(p)
}

/// Drives cycles with the robot's odometry at `pose` (theta, x, y, z).
struct Drive {
    e: Engine,
    now: u64,
}

impl Drive {
    fn new(text: &str) -> Self {
        Self { e: Engine::new(prepared(text, 1)), now: 1_000_000_000 }
    }

    fn cycle(&mut self, pose: [f64; 4], cmd: Option<CtlCommand>) -> ControllerStatus {
        self.now += TS_NS;
        let now = self.now;
        self.e.inputs.robot = Some(RobotState {
            t_rx_ns: now - 1_000_000,
            odom_position: [pose[1], pose[2], 0.0],
            imu_rpy: [0.0, 0.0, pose[0]],
            body_height: pose[3],
            ..RobotState::default()
        });
        self.e.begin_cycle(now);
        if let Some(c) = cmd {
            let r = self.e.handle_request(
                &CtlRequest { seq: 1, command: c as u8, _pad: [0; 7] },
                now,
                &Shared::default(),
            );
            assert_eq!(r.outcome, 0, "{c:?}");
        }
        self.e.end_cycle(now, now, obqac_ipc::mono_ns).status
    }

    /// Starts at the origin and follows the reference exactly for `n` cycles; returns the pose.
    fn track(&mut self, n: usize) -> [f64; 4] {
        let mut pose = [0.0, 0.0, 0.0, 0.29];
        self.cycle(pose, None);
        let mut s = self.cycle(pose, Some(CtlCommand::Start));
        for _ in 0..n {
            pose = s.reference;
            s = self.cycle(pose, None);
        }
        assert_eq!(ControllerState::from_u8(s.state), ControllerState::Tracking);
        pose
    }

    /// Swaps in `text`, checks the reload hold, resumes, and returns the first tracking status.
    fn reload_and_resume(&mut self, text: &str, pose: [f64; 4]) -> ControllerStatus {
        let _old = self.e.swap_prepared(prepared(text, 2));
        let held = self.cycle(pose, None);
        assert_eq!(ControllerState::from_u8(held.state), ControllerState::Hold);
        assert_ne!(held.hold_causes & ControllerStatus::HOLD_RELOAD, 0);
        self.cycle(pose, Some(CtlCommand::Resume))
    }
}

fn planar(a: [f64; 4], b: [f64; 4]) -> f64 {
    (a[1] - b[1]).hypot(a[2] - b[2])
}

#[test]
fn a_slower_speed_resumes_where_the_robot_is_not_where_the_old_index_points() {
    let mut d = Drive::new(BASE);
    let pose = d.track(300);
    let before = d.e.prepared().reference.spacing_m;
    let s = d.reload_and_resume(&BASE.replace("[path]\n", "[path]\nspeed_mps = 0.2\n"), pose);
    assert_eq!(ControllerState::from_u8(s.state), ControllerState::Tracking);
    let spacing = d.e.prepared().reference.spacing_m;
    assert!(spacing < before);
    // the reference is where the robot stands (one step ahead at most), not 300 new steps in
    assert!(planar(s.reference, pose) <= 1.5 * spacing + 1e-9, "{:?} vs {pose:?}", s.reference);
    let expected = 300.0 * before / spacing;
    assert!((s.ref_index as f64 - expected).abs() <= 3.0, "index {} vs {expected:.0}", s.ref_index);
    assert_eq!(s.lap, 0);
}

#[test]
fn a_new_shape_resumes_at_its_point_nearest_the_robot_in_the_same_lap() {
    // in world coordinates, so that the test can compute the nearest point itself
    let base = BASE.replace("start_pose", "absolute");
    let mut d = Drive::new(&base);
    // one and a bit laps of the 2 m circle at 0.35 m/s (718 steps per lap)
    let pose = d.track(900);
    assert_eq!(d.e.prepared().reference.lap(900), 1);
    let s = d.reload_and_resume(&base.replace("kind = \"circle\"", "kind = \"rectangle\""), pose);
    let r = &d.e.prepared().reference;
    let k = s.ref_index as usize;
    assert_eq!(r.lap(k), 1, "the resume stays in the lap the robot was in");
    assert_eq!(s.reference, <[f64; 4]>::from(r.at(k)));
    let lap = (r.steps_per_lap.round() as usize)..=((2.0 * r.steps_per_lap).round() as usize);
    let nearest = lap.map(|i| planar(r.at(i).into(), pose)).fold(f64::INFINITY, f64::min);
    assert!(planar(s.reference, pose) <= nearest + 1e-12, "a nearer reference exists in the lap");
    // the kept index would have sent the robot back into the first lap of the new path
    assert_eq!(r.lap(902), 0);
}

#[test]
fn an_unchanged_path_keeps_the_index_and_does_not_hold() {
    let mut d = Drive::new(BASE);
    let pose = d.track(100);
    let before = d.cycle(pose, None).ref_index;
    let _old = d.e.swap_prepared(prepared(&BASE.replace("[path]", "[obqac]\nk = 0.95\n[path]"), 2));
    let s = d.cycle(pose, None);
    assert_eq!(ControllerState::from_u8(s.state), ControllerState::Tracking);
    assert_eq!(s.ref_index, before + 1);
}
