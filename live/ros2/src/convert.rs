//! The stack's samples as ROS 2 messages: pure functions, so every field's source and unit is
//! tested without DDS. Frames as REP-105 names them: `map` is the stack's ENU world (the site
//! datum's tangent plane), `base_link` the body (forward, left, up), `gps` the antenna.

use obqac_ipc::{ControllerState, ControllerStatus, GnssFix, RobotState};

use crate::msgs::{
    Covariance6, DiagnosticArray, DiagnosticStatus, Header, KeyValue, NavSatFix, NavSatStatus, Odometry,
    Path, Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Time, TransformStamped, Twist,
    TwistStamped, TwistWithCovariance, Vector3,
};

/// The world frame (ENU about the site datum).
pub const MAP_FRAME: &str = "map";
/// The body frame.
pub const BODY_FRAME: &str = "base_link";
/// The GNSS antenna's frame.
pub const GPS_FRAME: &str = "gps";

/// Variance that says "not known" where a message has no flag for it (REP-145 practice), m^2 or
/// rad^2.
pub const UNKNOWN_VARIANCE: f64 = 1e6;

fn header(frame: &str, stamp_ns: u64) -> Header {
    Header { stamp: Time::from_unix_ns(stamp_ns), frame_id: frame.into() }
}

fn pose_of(q: [f64; 4]) -> Pose {
    Pose { position: Point { x: q[1], y: q[2], z: q[3] }, orientation: Quaternion::from_yaw(q[0]) }
}

/// A pose `(theta, x, y, z)` in `map`.
pub fn pose_stamped(q: [f64; 4], stamp_ns: u64) -> PoseStamped {
    PoseStamped { header: header(MAP_FRAME, stamp_ns), pose: pose_of(q) }
}

/// The route as poses in `map` (the controller's reference, see `obqac_daemon::view::path_poses`).
pub fn path(poses: &[[f64; 4]], stamp_ns: u64) -> Path {
    Path {
        header: header(MAP_FRAME, stamp_ns),
        poses: poses.iter().map(|q| pose_stamped(*q, stamp_ns)).collect(),
    }
}

/// The position variances (east, north, up) of a fix: the receiver's GST sigmas when it sent them.
fn fix_variances(fix: Option<&GnssFix>) -> Option<[f64; 3]> {
    let s = fix?.sigma_enu;
    s.iter().all(|v| v.is_finite() && *v >= 0.0).then(|| s.map(|v| v * v))
}

/// `nav_msgs/Odometry` of the controller's pose (in `map`) and the robot's reported body velocity
/// (in `base_link`); covariances from the fix's sigmas where the receiver sent them, otherwise
/// [`UNKNOWN_VARIANCE`]. Roll and pitch are not estimated (a level body): unknown.
pub fn odometry(
    status: &ControllerStatus,
    robot: Option<&RobotState>,
    fix: Option<&GnssFix>,
    stamp_ns: u64,
) -> Odometry {
    let [ve, vn, vu] = fix_variances(fix).unwrap_or([UNKNOWN_VARIANCE; 3]);
    let u = UNKNOWN_VARIANCE;
    let pose_cov = Covariance6::diagonal([ve, vn, vu, u, u, u]);
    let velocity = robot.map(|r| [r.odom_velocity[0], r.odom_velocity[1], r.odom_velocity[2], r.yaw_speed]);
    let (twist, twist_cov) = match velocity.filter(|v| v.iter().all(|x| x.is_finite())) {
        Some([vx, vy, vz, wz]) => (
            Twist { linear: Vector3 { x: vx, y: vy, z: vz }, angular: Vector3 { x: 0.0, y: 0.0, z: wz } },
            // the robot reports no uncertainty of its own velocity estimate
            Covariance6::diagonal([0.01, 0.01, 0.01, u, u, 0.01]),
        ),
        None => (Twist::default(), Covariance6::diagonal([u; 6])),
    };
    Odometry {
        header: header(MAP_FRAME, stamp_ns),
        child_frame_id: BODY_FRAME.into(),
        pose: PoseWithCovariance { pose: pose_of(status.pose), covariance: pose_cov },
        twist: TwistWithCovariance { twist, covariance: twist_cov },
    }
}

/// The `sensor_msgs/NavSatStatus` of a GGA fix quality (0 none, 1 GPS, 2 DGPS, 4 RTK fixed,
/// 5 RTK float, 9 SBAS, others: a fix of unknown augmentation).
pub fn nav_sat_status(quality: u8) -> NavSatStatus {
    let status = match quality {
        0 => NavSatStatus::STATUS_NO_FIX,
        2 | 4 | 5 => NavSatStatus::STATUS_GBAS_FIX,
        9 => NavSatStatus::STATUS_SBAS_FIX,
        _ => NavSatStatus::STATUS_FIX,
    };
    NavSatStatus { status, service: NavSatStatus::SERVICE_GPS }
}

/// `sensor_msgs/NavSatFix` of a fix: the antenna's position, the altitude above the WGS 84
/// ellipsoid (`alt_msl_m + geoid_sep_m`, as the message defines it), the GST sigmas as a diagonal
/// covariance or, without them, an approximation from the HDOP (`(hdop * 1 m)^2` horizontal,
/// twice that vertical).
pub fn nav_sat_fix(fix: &GnssFix, stamp_ns: u64) -> NavSatFix {
    let (cov, kind) = match fix_variances(Some(fix)) {
        Some(v) => (v, NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN),
        None if fix.hdop.is_finite() && fix.hdop > 0.0 => {
            let h = fix.hdop * fix.hdop;
            ([h, h, 4.0 * h], NavSatFix::COVARIANCE_TYPE_APPROXIMATED)
        }
        None => ([0.0; 3], NavSatFix::COVARIANCE_TYPE_UNKNOWN),
    };
    let mut position_covariance = [0.0; 9];
    for (i, v) in cov.into_iter().enumerate() {
        position_covariance[i * 4] = v;
    }
    let geoid = if fix.geoid_sep_m.is_finite() { fix.geoid_sep_m } else { 0.0 };
    NavSatFix {
        header: header(GPS_FRAME, stamp_ns),
        status: nav_sat_status(fix.quality),
        latitude: fix.lat_deg,
        longitude: fix.lon_deg,
        altitude: fix.alt_msl_m + geoid,
        position_covariance,
        position_covariance_type: kind,
    }
}

/// The `map -> base_link` transform of the controller's pose.
pub fn map_to_body(q: [f64; 4], stamp_ns: u64) -> TransformStamped {
    let p = pose_of(q);
    TransformStamped {
        header: header(MAP_FRAME, stamp_ns),
        child_frame_id: BODY_FRAME.into(),
        transform: crate::msgs::Transform {
            translation: Vector3 { x: p.position.x, y: p.position.y, z: p.position.z },
            rotation: p.orientation,
        },
    }
}

/// The command the controller published, `(omega_z, vx, vy, vz)` in `base_link`.
pub fn command(u: [f64; 4], stamp_ns: u64) -> TwistStamped {
    TwistStamped {
        header: header(BODY_FRAME, stamp_ns),
        twist: Twist {
            linear: Vector3 { x: u[1], y: u[2], z: u[3] },
            angular: Vector3 { x: 0.0, y: 0.0, z: u[0] },
        },
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue { key: key.into(), value: value.to_string() }
}

fn age_s(ns: u64) -> String {
    if ns == obqac_ipc::NEVER { "never".into() } else { format!("{:.3}", ns as f64 * 1e-9) }
}

/// The controller's diagnostics: level OK while tracking without a hold, WARN in a hold or idle
/// with a cause, ERROR in a fault; the message names the state and the hold causes; values: the
/// state, the causes, the warnings, the input ages, lateness, overruns, missed cycles; and the
/// robot's battery when a robot state is known.
pub fn diagnostics(status: &ControllerStatus, robot: Option<&RobotState>, stamp_ns: u64) -> DiagnosticArray {
    let state = ControllerState::from_u8(status.state);
    let causes = ControllerStatus::hold_cause_names(status.hold_causes);
    let warnings = ControllerStatus::warning_names(status.warnings);
    let level = match state {
        ControllerState::Fault => DiagnosticStatus::ERROR,
        ControllerState::Tracking if status.hold_causes == 0 => DiagnosticStatus::OK,
        _ if status.hold_causes == 0 && warnings.is_empty() => DiagnosticStatus::OK,
        _ => DiagnosticStatus::WARN,
    };
    let message = if causes.is_empty() {
        state.name().to_string()
    } else {
        format!("{}: {}", state.name(), causes.join("+"))
    };
    let [gnss, imu, robot_age] = status.input_age_ns;
    let mut out = vec![DiagnosticStatus {
        level,
        name: "obqac: controller".into(),
        message,
        hardware_id: "obqac-controller".into(),
        values: vec![
            kv("state", state.name()),
            kv("hold_causes", if causes.is_empty() { "none".into() } else { causes.join("+") }),
            kv("warnings", if warnings.is_empty() { "none".into() } else { warnings.join("+") }),
            kv("gnss_age_s", age_s(gnss)),
            kv("imu_age_s", age_s(imu)),
            kv("robot_age_s", age_s(robot_age)),
            kv("lateness_ms", format!("{:.3}", status.lateness_ns as f64 * 1e-6)),
            kv("overruns", status.overruns),
            kv("missed_cycles", status.missed_cycles),
            kv("lap", status.lap),
        ],
    }];
    if let Some(r) = robot {
        let low = status.warnings & ControllerStatus::WARN_BATTERY != 0;
        out.push(DiagnosticStatus {
            level: if low { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: "obqac: robot battery".into(),
            message: format!("state of charge {} %", r.battery_soc),
            hardware_id: "robot".into(),
            values: vec![kv("soc_pct", r.battery_soc), kv("current_ma", r.battery_current_ma)],
        });
    }
    DiagnosticArray { header: header("", stamp_ns), status: out }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status() -> ControllerStatus {
        ControllerStatus {
            pose: [0.5, 1.0, 2.0, 0.28],
            reference: [0.6, 1.1, 2.1, 0.28],
            u: [0.1, 0.3, -0.05, 0.0],
            state: ControllerState::Tracking as u8,
            ..ControllerStatus::default()
        }
    }

    fn fix() -> GnssFix {
        GnssFix {
            quality: 4,
            lat_deg: 48.1,
            lon_deg: 11.5,
            alt_msl_m: 520.0,
            geoid_sep_m: 47.5,
            hdop: 0.8,
            sigma_enu: [0.01, 0.02, 0.03],
            ..GnssFix::default()
        }
    }

    #[test]
    fn the_pose_is_in_map_and_the_twist_in_base_link_with_the_fix_variances() {
        let robot = RobotState { odom_velocity: [0.3, -0.05, 0.0], yaw_speed: 0.1, ..RobotState::default() };
        let o = odometry(&status(), Some(&robot), Some(&fix()), 1_700_000_000_250_000_000);
        assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), (MAP_FRAME, BODY_FRAME));
        assert_eq!(o.header.stamp, Time { sec: 1_700_000_000, nanosec: 250_000_000 });
        assert_eq!((o.pose.pose.position.x, o.pose.pose.position.y), (1.0, 2.0));
        assert!((o.pose.pose.orientation.yaw() - 0.5).abs() < 1e-12);
        assert!(
            (o.pose.covariance.0[0] - 1e-4).abs() < 1e-15 && (o.pose.covariance.0[7] - 4e-4).abs() < 1e-15
        );
        assert_eq!(o.pose.covariance.0[35], UNKNOWN_VARIANCE, "no heading variance is known");
        assert_eq!(
            (o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.angular.z),
            (0.3, -0.05, 0.1)
        );
        let blind = odometry(&status(), None, None, 0);
        assert_eq!(blind.twist.twist, Twist::default());
        assert!(blind.twist.covariance.0.iter().step_by(7).all(|v| *v == UNKNOWN_VARIANCE));
        assert_eq!(blind.pose.covariance.0[0], UNKNOWN_VARIANCE);
    }

    #[test]
    fn a_fix_has_the_ellipsoidal_altitude_and_its_status_from_the_quality() {
        let f = nav_sat_fix(&fix(), 0);
        assert_eq!(
            (f.header.frame_id.as_str(), f.latitude, f.longitude, f.altitude),
            (GPS_FRAME, 48.1, 11.5, 567.5)
        );
        assert_eq!(f.status.status, NavSatStatus::STATUS_GBAS_FIX);
        assert_eq!(f.position_covariance_type, NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN);
        assert!((f.position_covariance[8] - 9e-4).abs() < 1e-15);
        let no_gst = nav_sat_fix(&GnssFix { sigma_enu: [f64::NAN; 3], ..fix() }, 0);
        assert_eq!(no_gst.position_covariance_type, NavSatFix::COVARIANCE_TYPE_APPROXIMATED);
        assert!((no_gst.position_covariance[0] - 0.64).abs() < 1e-12);
        let nothing = nav_sat_fix(&GnssFix { sigma_enu: [f64::NAN; 3], hdop: f64::NAN, ..fix() }, 0);
        assert_eq!(nothing.position_covariance_type, NavSatFix::COVARIANCE_TYPE_UNKNOWN);
        for (q, want) in [(0, -1), (1, 0), (2, 2), (4, 2), (5, 2), (9, 1), (6, 0)] {
            assert_eq!(nav_sat_status(q).status, want, "quality {q}");
        }
    }

    #[test]
    fn the_command_is_the_body_twist_and_the_transform_the_pose() {
        let c = command(status().u, 0);
        assert_eq!(c.header.frame_id, BODY_FRAME);
        assert_eq!((c.twist.linear.x, c.twist.linear.y, c.twist.angular.z), (0.3, -0.05, 0.1));
        let t = map_to_body(status().pose, 0);
        assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), (MAP_FRAME, BODY_FRAME));
        assert_eq!((t.transform.translation.x, t.transform.translation.z), (1.0, 0.28));
        let p = path(&[[0.0, 0.0, 0.0, 0.28], [1.0, 1.0, 0.0, 0.28]], 0);
        assert_eq!(p.poses.len(), 2);
        assert!((p.poses[1].pose.orientation.yaw() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn diagnostics_grade_the_state_and_name_the_causes() {
        let ok = diagnostics(&status(), None, 0);
        assert_eq!(
            (ok.status.len(), ok.status[0].level, ok.status[0].message.as_str()),
            (1, DiagnosticStatus::OK, "tracking")
        );
        let held = ControllerStatus {
            state: ControllerState::Hold as u8,
            hold_causes: ControllerStatus::HOLD_GNSS_QUALITY | ControllerStatus::HOLD_TILT,
            ..status()
        };
        let robot = RobotState { battery_soc: 20, ..RobotState::default() };
        let d = diagnostics(
            &ControllerStatus { warnings: ControllerStatus::WARN_BATTERY, ..held },
            Some(&robot),
            0,
        );
        assert_eq!(d.status[0].level, DiagnosticStatus::WARN);
        assert_eq!(d.status[0].message, "hold: gnss_quality+tilt");
        assert!(d.status[0].values.iter().any(|kv| kv.key == "warnings" && kv.value == "battery_low_warn"));
        assert_eq!(
            (d.status[1].level, d.status[1].message.as_str()),
            (DiagnosticStatus::WARN, "state of charge 20 %")
        );
        let fault =
            diagnostics(&ControllerStatus { state: ControllerState::Fault as u8, ..status() }, None, 0);
        assert_eq!(fault.status[0].level, DiagnosticStatus::ERROR);
    }
}
