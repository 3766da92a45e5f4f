//! Every message of the face against golden bytes from an independent encoder (rosbags, from
//! the ROS 2 message definitions of Humble and Jazzy): `tests/golden/messages.txt`, written by
//! `tests/golden/encode.py` from the same values as below. Under `CI` the script runs again and
//! must print exactly the committed file.

use std::collections::BTreeMap;
use std::path::PathBuf;

use obqac_ros2::msgs::*;
use serde::Serialize;

const Q: Quaternion = Quaternion { x: 0.0, y: 0.0, z: 0.24740395925452294, w: 0.9689124217106447 };

fn header(frame: &str) -> Header {
    Header { stamp: Time { sec: 1_700_000_000, nanosec: 500_000_000 }, frame_id: frame.into() }
}

fn pose(x: f64, y: f64, z: f64) -> Pose {
    Pose { position: Point { x, y, z }, orientation: Q }
}

fn pose_stamped(x: f64, y: f64) -> PoseStamped {
    PoseStamped { header: header("map"), pose: pose(x, y, 0.28) }
}

fn twist() -> Twist {
    Twist { linear: Vector3 { x: 0.35, y: -0.05, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: 0.175 } }
}

fn hex<T: Serialize>(msg: &T) -> String {
    to_cdr(msg).unwrap().iter().map(|b| format!("{b:02x}")).collect()
}

/// The messages of `encode.py`, by name.
fn ours() -> BTreeMap<&'static str, String> {
    let mut cov = [0.0; 9];
    for (i, v) in [1e-4, 1e-4, 4e-4].into_iter().enumerate() {
        cov[i * 4] = v;
    }
    BTreeMap::from([
        ("PoseStamped", hex(&pose_stamped(1.5, -2.25))),
        (
            "Path",
            hex(&Path {
                header: header("map"),
                poses: vec![pose_stamped(1.5, -2.25), pose_stamped(1.75, -2.0)],
            }),
        ),
        ("EmptyPath", hex(&Path { header: header("map"), poses: vec![] })),
        (
            "Odometry",
            hex(&Odometry {
                header: header("map"),
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance {
                    pose: pose(1.5, -2.25, 0.28),
                    covariance: Covariance6::diagonal([4e-4, 4e-4, 9e-4, 1e6, 1e6, 2.5e-5]),
                },
                twist: TwistWithCovariance {
                    twist: twist(),
                    covariance: Covariance6::diagonal([0.01, 0.01, 0.01, 1e6, 1e6, 0.01]),
                },
            }),
        ),
        (
            "NavSatFix",
            hex(&NavSatFix {
                header: header("gps"),
                status: NavSatStatus { status: 2, service: 1 },
                latitude: 48.1351253,
                longitude: 11.5819806,
                altitude: 567.25,
                position_covariance: cov,
                position_covariance_type: 2,
            }),
        ),
        (
            "TFMessage",
            hex(&TfMessage {
                transforms: vec![TransformStamped {
                    header: header("map"),
                    child_frame_id: "base_link".into(),
                    transform: Transform { translation: Vector3 { x: 1.5, y: -2.25, z: 0.28 }, rotation: Q },
                }],
            }),
        ),
        ("TwistStamped", hex(&TwistStamped { header: header("base_link"), twist: twist() })),
        (
            "DiagnosticArray",
            hex(&DiagnosticArray {
                header: header(""),
                status: vec![
                    DiagnosticStatus {
                        level: 1,
                        name: "obqac: controller".into(),
                        message: "hold: gnss_quality".into(),
                        hardware_id: "obqac-controller".into(),
                        values: vec![
                            KeyValue { key: "state".into(), value: "hold".into() },
                            KeyValue { key: "lateness_ms".into(), value: "0.042".into() },
                        ],
                    },
                    DiagnosticStatus {
                        level: 0,
                        name: "obqac: robot".into(),
                        message: "ok".into(),
                        hardware_id: String::new(),
                        values: vec![],
                    },
                ],
            }),
        ),
        ("String", hex(&RosString { data: "accepted: 42 points, generation 3".into() })),
        ("TriggerRequest", hex(&TriggerRequest::default())),
        (
            "TriggerResponse",
            hex(&TriggerResponse { success: false, message: "start: rejected: inputs not healthy".into() }),
        ),
    ])
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// `distro -> name -> hex` of a `messages.txt`.
fn parse(text: &str) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let mut it = line.split_whitespace();
        let (Some(d), Some(n), Some(h)) = (it.next(), it.next(), it.next()) else {
            panic!("bad line {line:?}")
        };
        out.entry(d.into()).or_default().insert(n.into(), h.into());
    }
    out
}

#[test]
fn every_message_encodes_as_rosbags_does_for_humble_and_jazzy() {
    let golden = parse(&std::fs::read_to_string(golden_dir().join("messages.txt")).unwrap());
    let ours = ours();
    assert_eq!(golden.keys().collect::<Vec<_>>(), ["humble", "jazzy"]);
    for (distro, messages) in &golden {
        assert_eq!(
            messages.keys().map(String::as_str).collect::<Vec<_>>(),
            ours.keys().copied().collect::<Vec<_>>()
        );
        for (name, want) in messages {
            assert_eq!(&ours[name.as_str()], want, "{distro} {name}");
        }
    }
}

#[test]
fn every_message_decodes_back() {
    let p = Path { header: header("map"), poses: vec![pose_stamped(1.5, -2.25), pose_stamped(1.75, -2.0)] };
    assert_eq!(from_cdr::<Path>(&to_cdr(&p).unwrap()).unwrap(), p);
    let o = Odometry { header: header("map"), child_frame_id: "base_link".into(), ..Default::default() };
    assert_eq!(from_cdr::<Odometry>(&to_cdr(&o).unwrap()).unwrap(), o);
    // truncated bytes are an error, not a panic
    let bytes = to_cdr(&p).unwrap();
    for n in 0..bytes.len() {
        let _ = from_cdr::<Path>(&bytes[..n]);
    }
}

/// The committed golden file is what the independent encoder prints now (needs Python with
/// rosbags: `pip install rosbags==0.11.9`; `OBQAC_PYTHON` names the interpreter). Required under
/// `CI`; elsewhere a missing rosbags only skips the regeneration, the comparison above still runs.
#[test]
fn the_golden_file_is_what_rosbags_prints() {
    let python = std::env::var("OBQAC_PYTHON").unwrap_or_else(|_| "python3".into());
    let has_rosbags = std::process::Command::new(&python)
        .args(["-c", "import rosbags"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_rosbags {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: {python} has no rosbags (pip install rosbags==0.11.9)"
        );
        eprintln!("SKIP: {python} has no rosbags");
        return;
    }
    let out = std::process::Command::new(&python).arg(golden_dir().join("encode.py")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let committed = std::fs::read_to_string(golden_dir().join("messages.txt")).unwrap();
    assert_eq!(parse(&String::from_utf8(out.stdout).unwrap()), parse(&committed));
}
