//! The scripted motion the simulated sensors follow when the fake Go1 publishes no ground truth.

use crate::config::{FakeSensorsConfig, Trajectory};
use crate::frames::wrap_pi;

/// The robot's true state at one instant (ENU world, FLU body).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Pose `(theta, x, y, z)`.
    pub q: [f64; 4],
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// Forward speed, m/s.
    pub v: f64,
}

/// The truth of the configured trajectory `t_s` seconds after start.
pub fn scripted(cfg: &FakeSensorsConfig, t_s: f64) -> Truth {
    let [th0, x0, y0, z0] = cfg.start_pose;
    match cfg.trajectory {
        Trajectory::Static => Truth { q: [wrap_pi(th0), x0, y0, z0], omega: 0.0, v: 0.0 },
        Trajectory::Line => {
            let d = cfg.speed_mps * t_s;
            Truth {
                q: [wrap_pi(th0), x0 + d * th0.cos(), y0 + d * th0.sin(), z0],
                omega: 0.0,
                v: cfg.speed_mps,
            }
        }
        Trajectory::Circle => {
            let r = cfg.circle_radius_m;
            let omega = cfg.speed_mps / r;
            let (cx, cy) = circle_center(cfg);
            let th = th0 + omega * t_s;
            Truth { q: [wrap_pi(th), cx + r * th.sin(), cy - r * th.cos(), z0], omega, v: cfg.speed_mps }
        }
    }
}

/// Centre of the counter-clockwise circle: `circle_radius_m` to the left of the start pose.
pub fn circle_center(cfg: &FakeSensorsConfig) -> (f64, f64) {
    let [th0, x0, y0, _] = cfg.start_pose;
    (x0 - cfg.circle_radius_m * th0.sin(), y0 + cfg.circle_radius_m * th0.cos())
}

/// Antenna position (ENU) of a body pose with the lever arm `[forward, left, up]` (level ground).
pub fn antenna_position(q: [f64; 4], lever_arm: [f64; 3]) -> [f64; 3] {
    let (s, c) = q[0].sin_cos();
    let [f, l, u] = lever_arm;
    [q[1] + c * f - s * l, q[2] + s * f + c * l, q[3] + u]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_starts_at_the_start_pose_and_stays_on_the_circle() {
        let cfg = FakeSensorsConfig {
            trajectory: Trajectory::Circle,
            start_pose: [0.7, 1.0, 2.0, 0.3],
            circle_radius_m: 4.0,
            speed_mps: 0.8,
            ..Default::default()
        };
        let t0 = scripted(&cfg, 0.0);
        assert!(
            (t0.q[1] - 1.0).abs() < 1e-12 && (t0.q[2] - 2.0).abs() < 1e-12 && (t0.q[0] - 0.7).abs() < 1e-12
        );
        let (cx, cy) = circle_center(&cfg);
        for t in [1.0, 10.0, 33.3] {
            let s = scripted(&cfg, t);
            assert!(((s.q[1] - cx).hypot(s.q[2] - cy) - 4.0).abs() < 1e-9);
            // Heading is tangent, counter-clockwise.
            let radial = (s.q[2] - cy).atan2(s.q[1] - cx);
            assert!(wrap_pi(s.q[0] - radial - core::f64::consts::FRAC_PI_2).abs() < 1e-9);
        }
        assert!((t0.omega - 0.2).abs() < 1e-12);
    }

    #[test]
    fn lever_arm_rotates_with_heading() {
        let p = antenna_position([core::f64::consts::FRAC_PI_2, 1.0, 2.0, 0.0], [0.5, 0.2, 0.3]);
        assert!((p[0] - 0.8).abs() < 1e-12 && (p[1] - 2.5).abs() < 1e-12 && (p[2] - 0.3).abs() < 1e-12);
    }
}
