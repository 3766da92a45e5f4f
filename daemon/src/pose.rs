//! Pose assembly for the loop: from the newest GNSS fix, IMU sample and robot state to the pose
//! `(theta, x, y, z)` the controller sees, with the freshness limits, the GNSS quality gate and the
//! antenna lever-arm correction. Pure functions: no I/O, no allocation.

use obqac_ipc::{ControllerStatus, GnssFix, ImuSample, NEVER, RobotState, age_ns};

use obqac_core::gnss;
use obqac_core::setup::{ControllerConfig, PoseSource, ZSource};

/// The pose-related settings of `[controller]` (and `[gps] antenna_lever_arm_m`) in loop units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseConfig {
    /// Pose source.
    pub source: PoseSource,
    /// Freshness limits, ns.
    pub gnss_max_age_ns: u64,
    /// IMU freshness limit, ns.
    pub imu_max_age_ns: u64,
    /// Robot-state freshness limit, ns.
    pub robot_max_age_ns: u64,
    /// Require a fresh robot state with a live link in `gnss_imu` mode too.
    pub require_robot_state: bool,
    /// Lowest accepted GGA quality code, compared by [`gnss::passes`].
    pub min_gnss_quality: u8,
    /// GPS antenna position in the body frame (forward, left, up), m.
    pub lever_arm_flu: [f64; 3],
    /// Source of z.
    pub z_source: ZSource,
    /// Constant z, m.
    pub z_constant_m: f64,
}

fn secs_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

impl PoseConfig {
    /// Loop units of the validated `[controller]` section and the lever arm.
    pub fn new(c: &ControllerConfig, lever_arm_flu: [f64; 3]) -> Self {
        Self {
            source: c.pose_source,
            gnss_max_age_ns: secs_to_ns(c.gnss_max_age_s),
            imu_max_age_ns: secs_to_ns(c.imu_max_age_s),
            robot_max_age_ns: secs_to_ns(c.robot_max_age_s),
            require_robot_state: c.require_robot_state,
            min_gnss_quality: c.min_gnss_quality,
            lever_arm_flu,
            z_source: c.z_source,
            z_constant_m: c.z_constant_m,
        }
    }
}

/// The newest sample of each input (None until the first arrives).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// Newest GNSS fix.
    pub gnss: Option<GnssFix>,
    /// Newest IMU sample.
    pub imu: Option<ImuSample>,
    /// Newest robot state.
    pub robot: Option<RobotState>,
}

/// The assembled pose and why it may not be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `(theta, x, y, z)`; NaN components when unavailable.
    pub q: [f64; 4],
    /// Hold-cause bits (`ControllerStatus::HOLD_*`) of the inputs; 0 when the pose may be used.
    pub causes: u32,
    /// Ages of the newest GNSS fix, IMU sample and robot state, ns ([`NEVER`] when none).
    pub ages_ns: [u64; 3],
}

impl Pose {
    /// True when the pose may be used for control.
    pub fn healthy(&self) -> bool {
        self.causes == 0
    }
}

/// Body-frame (FLU) vector rotated into ENU by yaw `theta`, pitch and roll (ZYX). Non-finite roll or
/// pitch are treated as zero (heading-only correction).
pub fn body_to_enu(v: [f64; 3], theta: f64, roll: f64, pitch: f64) -> [f64; 3] {
    let roll = if roll.is_finite() { roll } else { 0.0 };
    let pitch = if pitch.is_finite() { pitch } else { 0.0 };
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = theta.sin_cos();
    // R = Rz(yaw) Ry(pitch) Rx(roll); pitch about the left axis, positive nose down.
    let r = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ];
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

fn fresh(stamp_ns: u64, now_ns: u64, max_age_ns: u64) -> (bool, u64) {
    let age = age_ns(stamp_ns, now_ns);
    (age != NEVER && age <= max_age_ns, age)
}

/// Assembles the pose at `now_ns` from the newest inputs.
pub fn assemble(cfg: &PoseConfig, inputs: &Inputs, now_ns: u64) -> Pose {
    let mut causes = 0u32;
    let mut q = [f64::NAN; 4];
    let (gnss_ok, gnss_age) = match &inputs.gnss {
        Some(f) => fresh(f.t_rx_ns, now_ns, cfg.gnss_max_age_ns),
        None => (false, NEVER),
    };
    let (imu_ok, imu_age) = match &inputs.imu {
        Some(s) => fresh(s.t_rx_ns, now_ns, cfg.imu_max_age_ns),
        None => (false, NEVER),
    };
    let (robot_fresh, robot_age) = match &inputs.robot {
        Some(r) => fresh(r.t_rx_ns, now_ns, cfg.robot_max_age_ns),
        None => (false, NEVER),
    };
    let robot_ok = robot_fresh && inputs.robot.is_some_and(|r| r.link_lost == 0);

    match cfg.source {
        PoseSource::GnssImu => {
            let attitude = inputs.imu.filter(|s| {
                imu_ok
                    && s.flags & ImuSample::FLAG_HAS_ATTITUDE != 0
                    && s.flags & ImuSample::FLAG_SENSOR_ERROR == 0
                    && s.heading_enu_rad.is_finite()
            });
            if attitude.is_none() {
                causes |= ControllerStatus::HOLD_IMU;
            }
            if !gnss_ok {
                causes |= ControllerStatus::HOLD_POSE_STALE;
            }
            let fix = inputs.gnss.filter(|f| {
                f.position_valid()
                    && gnss::passes(f.quality, cfg.min_gnss_quality)
                    && f.enu.iter().all(|v| v.is_finite())
            });
            if gnss_ok && fix.is_none() {
                causes |= ControllerStatus::HOLD_GNSS_QUALITY;
            }
            if let Some(s) = attitude {
                q[0] = s.heading_enu_rad;
                if let Some(f) = fix {
                    let arm = body_to_enu(cfg.lever_arm_flu, s.heading_enu_rad, s.roll_rad, s.pitch_rad);
                    q[1] = f.enu[0] - arm[0];
                    q[2] = f.enu[1] - arm[1];
                }
            }
            if cfg.require_robot_state && !robot_ok {
                causes |= ControllerStatus::HOLD_ROBOT_LINK;
            }
        }
        PoseSource::Odometry => match inputs.robot {
            Some(r) if robot_fresh => {
                if r.link_lost != 0 {
                    causes |= ControllerStatus::HOLD_ROBOT_LINK;
                }
                q[0] = r.imu_rpy[2];
                q[1] = r.odom_position[0];
                q[2] = r.odom_position[1];
            }
            _ => causes |= ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_ROBOT_LINK,
        },
    }
    q[3] = match (cfg.z_source, inputs.robot) {
        (ZSource::Robot, Some(r)) if robot_ok && r.body_height.is_finite() && r.body_height > 0.0 => {
            r.body_height
        }
        _ => cfg.z_constant_m,
    };
    if causes == 0 && q.iter().any(|v| !v.is_finite()) {
        causes |= ControllerStatus::HOLD_POSE_STALE;
    }
    Pose { q, causes, ages_ns: [gnss_age, imu_age, robot_age] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const NOW: u64 = 10_000_000_000;

    fn cfg(source: PoseSource) -> PoseConfig {
        let c = ControllerConfig { pose_source: source, ..ControllerConfig::default() };
        PoseConfig::new(&c, [0.2, 0.1, 0.3])
    }

    fn fix(age_ns: u64, quality: u8, enu: [f64; 3]) -> GnssFix {
        GnssFix {
            t_rx_ns: NOW - age_ns,
            quality,
            flags: GnssFix::FLAG_POSITION_VALID,
            enu,
            ..GnssFix::default()
        }
    }

    fn imu(age_ns: u64, heading: f64) -> ImuSample {
        ImuSample {
            t_rx_ns: NOW - age_ns,
            heading_enu_rad: heading,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            flags: ImuSample::FLAG_HAS_ATTITUDE,
            ..ImuSample::default()
        }
    }

    fn robot(age_ns: u64) -> RobotState {
        RobotState {
            t_rx_ns: NOW - age_ns,
            odom_position: [1.0, 2.0, 0.0],
            imu_rpy: [0.0, 0.0, 0.5],
            body_height: 0.31,
            ..RobotState::default()
        }
    }

    fn healthy_inputs() -> Inputs {
        Inputs {
            gnss: Some(fix(50_000_000, 4, [10.0, 20.0, 1.0])),
            imu: Some(imu(5_000_000, FRAC_PI_2)),
            robot: Some(robot(5_000_000)),
        }
    }

    #[test]
    fn lever_arm_is_removed_with_the_current_heading() {
        // Facing north, the antenna 0.2 m forward and 0.1 m left sits at (-0.1, +0.2) from the body.
        let p = assemble(&cfg(PoseSource::GnssImu), &healthy_inputs(), NOW);
        assert_eq!(p.causes, 0);
        assert!((p.q[0] - FRAC_PI_2).abs() < 1e-12);
        assert!((p.q[1] - 10.1).abs() < 1e-12, "{:?}", p.q);
        assert!((p.q[2] - 19.8).abs() < 1e-12, "{:?}", p.q);
        assert_eq!(p.q[3], 0.31);
        assert_eq!(p.ages_ns, [50_000_000, 5_000_000, 5_000_000]);
    }

    #[test]
    fn lever_arm_uses_roll_and_pitch() {
        // Facing east, pitched nose down by 0.1 rad: the mast (0.3 m up) leans forward by 0.3 sin 0.1.
        let mut i = healthy_inputs();
        i.imu = Some(ImuSample { pitch_rad: 0.1, ..imu(0, 0.0) });
        let c = PoseConfig { lever_arm_flu: [0.0, 0.0, 0.3], ..cfg(PoseSource::GnssImu) };
        let p = assemble(&c, &i, NOW);
        assert!((p.q[1] - (10.0 - 0.3 * 0.1f64.sin())).abs() < 1e-12, "{:?}", p.q);
        assert!((p.q[2] - 20.0).abs() < 1e-12);
        let up = body_to_enu([0.0, 0.0, 1.0], 0.0, 0.0, 0.1);
        assert!((up[2] - 0.1f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn stale_or_missing_gnss_is_pose_stale() {
        let mut i = healthy_inputs();
        i.gnss = Some(fix(300_000_001, 4, [0.0; 3]));
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_POSE_STALE);
        i.gnss = None;
        let p = assemble(&cfg(PoseSource::GnssImu), &i, NOW);
        assert_eq!(p.causes, ControllerStatus::HOLD_POSE_STALE);
        assert_eq!(p.ages_ns[0], NEVER);
        // exactly at the limit is still fresh
        i.gnss = Some(fix(300_000_000, 4, [0.0; 3]));
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, 0);
        // a stamp a moment after the cycle's clock read (another core) is fresh
        i.gnss = Some(GnssFix { t_rx_ns: NOW + 1, ..fix(0, 4, [0.0; 3]) });
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, 0);
        // a stamp far in the future is not
        i.gnss = Some(GnssFix { t_rx_ns: NOW + 2_000_000_000, ..fix(0, 4, [0.0; 3]) });
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_POSE_STALE);
    }

    #[test]
    fn quality_gate_ranks_rtk_fixed_above_float() {
        let mut i = healthy_inputs();
        for (q, ok) in [(4u8, true), (5, false), (2, false), (1, false), (0, false), (6, false)] {
            i.gnss = Some(fix(0, q, [0.0; 3]));
            let causes = assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes;
            assert_eq!(causes == 0, ok, "quality {q}");
            if !ok {
                assert_eq!(causes, ControllerStatus::HOLD_GNSS_QUALITY, "quality {q}");
            }
        }
        let c = PoseConfig { min_gnss_quality: 5, ..cfg(PoseSource::GnssImu) };
        i.gnss = Some(fix(0, 5, [0.0; 3]));
        assert_eq!(assemble(&c, &i, NOW).causes, 0);
        i.gnss = Some(fix(0, 2, [0.0; 3]));
        assert_eq!(assemble(&c, &i, NOW).causes, ControllerStatus::HOLD_GNSS_QUALITY);
        // the driver's own gate flag is required
        i.gnss = Some(GnssFix { flags: 0, ..fix(0, 4, [0.0; 3]) });
        assert_eq!(assemble(&c, &i, NOW).causes, ControllerStatus::HOLD_GNSS_QUALITY);
        // non-finite position
        i.gnss = Some(fix(0, 4, [f64::NAN, 0.0, 0.0]));
        assert_eq!(assemble(&c, &i, NOW).causes, ControllerStatus::HOLD_GNSS_QUALITY);
    }

    #[test]
    fn imu_stale_error_or_without_attitude_is_imu() {
        let mut i = healthy_inputs();
        i.imu = Some(imu(100_000_001, 0.0));
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_IMU);
        i.imu = Some(ImuSample {
            flags: ImuSample::FLAG_HAS_ATTITUDE | ImuSample::FLAG_SENSOR_ERROR,
            ..imu(0, 0.0)
        });
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_IMU);
        i.imu = Some(ImuSample { flags: 0, ..imu(0, 0.0) });
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_IMU);
        i.imu = Some(imu(0, f64::NAN));
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_IMU);
        i.imu = None;
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_IMU);
    }

    #[test]
    fn robot_link_is_required_unless_configured_otherwise() {
        let mut i = healthy_inputs();
        i.robot = Some(RobotState { link_lost: 1, ..robot(0) });
        assert_eq!(assemble(&cfg(PoseSource::GnssImu), &i, NOW).causes, ControllerStatus::HOLD_ROBOT_LINK);
        i.robot = Some(robot(200_000_001));
        let p = assemble(&cfg(PoseSource::GnssImu), &i, NOW);
        assert_eq!(p.causes, ControllerStatus::HOLD_ROBOT_LINK);
        assert_eq!(p.q[3], 0.29, "z falls back to the constant without a robot state");
        let c = PoseConfig { require_robot_state: false, ..cfg(PoseSource::GnssImu) };
        i.robot = None;
        assert_eq!(assemble(&c, &i, NOW).causes, 0);
    }

    #[test]
    fn odometry_uses_the_robot_state() {
        let c = cfg(PoseSource::Odometry);
        let i = Inputs { robot: Some(robot(1_000)), ..Inputs::default() };
        let p = assemble(&c, &i, NOW);
        assert_eq!(p.causes, 0);
        assert_eq!(p.q, [0.5, 1.0, 2.0, 0.31]);
        let i = Inputs { robot: Some(robot(200_000_001)), ..Inputs::default() };
        let p = assemble(&c, &i, NOW);
        assert_eq!(p.causes, ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_ROBOT_LINK);
        let i = Inputs { robot: Some(RobotState { link_lost: 1, ..robot(0) }), ..Inputs::default() };
        assert_eq!(assemble(&c, &i, NOW).causes, ControllerStatus::HOLD_ROBOT_LINK);
        assert_eq!(assemble(&c, &Inputs::default(), NOW).ages_ns, [NEVER; 3]);
        let c = PoseConfig { z_source: ZSource::Constant, ..c };
        let i = Inputs { robot: Some(robot(0)), ..Inputs::default() };
        assert_eq!(assemble(&c, &i, NOW).q[3], 0.29);
    }
}
