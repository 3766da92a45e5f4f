//! The simulated body: eq. 1 of the paper, `theta' = omega`, `[x', y'] = R(theta) [v_x, v_y]`,
//! `z` following the commanded height, driven through a first-order lag and the Go1 limits.
//! Pure and deterministic (no clock, no I/O), so it is unit-tested directly.

use crate::codec::{HighCmd, gait, limits, mode};

/// Body height when lying down (stand down / damping), m.
pub const LYING_HEIGHT_M: f64 = 0.08;
/// Standard gravity, m/s^2.
const G: f64 = 9.80665;

/// Velocity and height the body is driven towards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// `(omega_z, v_x, v_y)`, rad/s and m/s in the body frame.
    pub u: [f64; 3],
    /// Body height, m.
    pub z: f64,
}

fn finite_or_zero(v: f32) -> f64 {
    if v.is_finite() { v as f64 } else { 0.0 }
}

/// The Go1's own limits per gait: (vx_min, vx_max, vy_max, yaw_max).
pub fn gait_limits(gait_type: u8) -> (f64, f64, f64, f64) {
    let l = match gait_type {
        gait::TROT_RUNNING => limits::TROT_RUNNING_LIMITS,
        gait::CLIMB_STAIR => limits::STAIR_LIMITS,
        _ => limits::TROT_LIMITS,
    };
    (-l.backward, l.forward, l.lateral, l.yaw)
}

/// What the robot does for a command (`None` = no command: idle stand). Returns the target and the
/// mode the robot reports.
pub fn target_from_cmd(cmd: Option<&HighCmd>, default_height_m: f64) -> (Target, u8) {
    let stand = |z| Target { u: [0.0; 3], z };
    let Some(c) = cmd else { return (stand(default_height_m), mode::IDLE) };
    let (lo, hi) = limits::BODY_HEIGHT_DELTA_RANGE;
    let height = default_height_m + finite_or_zero(c.body_height).clamp(lo, hi);
    let t = match c.mode {
        mode::WALK => {
            let (vx_min, vx_max, vy_max, yaw_max) = gait_limits(c.gait_type);
            Target {
                u: [
                    finite_or_zero(c.yaw_speed).clamp(-yaw_max, yaw_max),
                    finite_or_zero(c.velocity[0]).clamp(vx_min, vx_max),
                    finite_or_zero(c.velocity[1]).clamp(-vy_max, vy_max),
                ],
                z: height,
            }
        }
        mode::FORCE_STAND => stand(height),
        mode::STAND_DOWN | mode::DAMPING => stand(LYING_HEIGHT_M),
        _ => stand(default_height_m),
    };
    (t, c.mode)
}

/// True pose and velocity of the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// `(theta, x, y, z)`, world ENU, theta wrapped to (-pi, pi].
    pub q: [f64; 4],
    /// `(omega_z, v_x, v_y, v_z)` after the lag, body frame.
    pub u: [f64; 4],
    /// Specific force in the body frame (what an accelerometer reads), m/s^2.
    pub accel: [f64; 3],
    tau_s: f64,
}

/// Wraps an angle to (-pi, pi]: the workspace's one wrap ([`obqac_core::angle::wrap`]).
pub use obqac_core::angle::wrap;

impl Body {
    /// At rest at `q0` with lag time constant `tau_s`.
    pub fn new(q0: [f64; 4], tau_s: f64) -> Self {
        Self { q: [wrap(q0[0]), q0[1], q0[2], q0[3]], u: [0.0; 4], accel: [0.0, 0.0, G], tau_s }
    }

    /// Advances by `dt` seconds towards `t`.
    pub fn step(&mut self, t: &Target, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let alpha = if self.tau_s <= 0.0 { 1.0 } else { 1.0 - (-dt / self.tau_s).exp() };
        let [w0, vx0, vy0, _] = self.u;
        let w = w0 + (t.u[0] - w0) * alpha;
        let vx = vx0 + (t.u[1] - vx0) * alpha;
        let vy = vy0 + (t.u[2] - vy0) * alpha;
        let z_new = self.q[3] + (t.z - self.q[3]) * alpha;
        let vz = (z_new - self.q[3]) / dt;
        // Midpoint heading: second-order accurate for turning at constant rates.
        let mid = self.q[0] + 0.5 * w * dt;
        let (s, c) = mid.sin_cos();
        self.q[1] += (c * vx - s * vy) * dt;
        self.q[2] += (s * vx + c * vy) * dt;
        self.q[0] = wrap(self.q[0] + w * dt);
        self.q[3] = z_new;
        let vz0 = self.u[3];
        self.accel = [(vx - vx0) / dt - w * vy, (vy - vy0) / dt + w * vx, (vz - vz0) / dt + G];
        self.u = [w, vx, vy, vz];
    }

    /// IMU quaternion (w, x, y, z) of a level body with heading `theta`.
    pub fn quaternion(&self) -> [f64; 4] {
        let h = 0.5 * self.q[0];
        [h.cos(), 0.0, 0.0, h.sin()]
    }
}

/// A very simple battery: constant capacity, current growing with speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// State of charge, percent.
    pub soc_pct: f64,
    /// Present current, mA (negative: discharging).
    pub current_ma: f64,
}

impl Battery {
    /// Capacity, mAh.
    pub const CAPACITY_MAH: f64 = 6000.0;
    /// Series cells reported.
    pub const CELLS: usize = 6;

    /// Full-ish battery at `soc_pct`.
    pub fn new(soc_pct: f64) -> Self {
        Self { soc_pct, current_ma: 0.0 }
    }

    /// Drains for `dt` s at body speed `speed` (m/s) and yaw rate `yaw` (rad/s), plus
    /// `extra_pct_per_s` (a scripted fast discharge).
    pub fn step(&mut self, dt: f64, speed: f64, yaw: f64, extra_pct_per_s: f64) {
        self.current_ma = -(1500.0 + 2000.0 * speed.abs() + 300.0 * yaw.abs());
        let used_pct = -self.current_ma * dt / 3600.0 / Self::CAPACITY_MAH * 100.0 + extra_pct_per_s * dt;
        self.soc_pct = (self.soc_pct - used_pct).max(0.0);
    }

    /// Cell voltages in mV (3.3 V empty .. 4.2 V full), unused cells 0.
    pub fn cell_mv(&self) -> [u16; 10] {
        let mv = (3300.0 + 9.0 * self.soc_pct).round() as u16;
        core::array::from_fn(|i| if i < Self::CELLS { mv } else { 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn walk(vx: f32, vy: f32, yaw: f32) -> HighCmd {
        HighCmd { mode: 2, gait_type: 1, velocity: [vx, vy], yaw_speed: yaw, ..HighCmd::sdk_init() }
    }

    #[test]
    fn forward_walk_moves_along_the_heading_in_enu() {
        let (t, m) = target_from_cmd(Some(&walk(0.5, 0.0, 0.0)), 0.28);
        assert_eq!(m, 2);
        let mut b = Body::new([FRAC_PI_2, 1.0, 2.0, 0.28], 0.0);
        for _ in 0..500 {
            b.step(&t, 0.002);
        }
        // facing north: forward is +y
        assert!((b.q[1] - 1.0).abs() < 1e-9 && (b.q[2] - 2.5).abs() < 1e-9, "{:?}", b.q);
    }

    #[test]
    fn left_is_positive_vy_and_ccw_is_positive_yaw() {
        let (t, _) = target_from_cmd(Some(&walk(0.0, 0.3, 0.0)), 0.28);
        let mut b = Body::new([0.0, 0.0, 0.0, 0.28], 0.0);
        b.step(&t, 1.0);
        assert!((b.q[2] - 0.3).abs() < 1e-6, "facing east, left is north: {:?}", b.q);
        let (t, _) = target_from_cmd(Some(&walk(0.0, 0.0, 0.5)), 0.28);
        b.step(&t, 1.0);
        assert!((b.q[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn constant_turn_closes_a_circle() {
        let (t, _) = target_from_cmd(Some(&walk(0.5, 0.0, 1.0)), 0.28);
        let mut b = Body::new([0.0; 4], 0.0);
        let steps = (std::f64::consts::TAU / 0.002).round() as usize;
        for _ in 0..steps {
            b.step(&t, 0.002);
        }
        assert!(b.q[1].abs() < 1e-3 && b.q[2].abs() < 1e-3, "{:?}", b.q);
    }

    #[test]
    fn lag_reaches_63_percent_after_one_tau() {
        let (t, _) = target_from_cmd(Some(&walk(1.0, 0.0, 0.0)), 0.28);
        let mut b = Body::new([0.0; 4], 0.1);
        for _ in 0..50 {
            b.step(&t, 0.002);
        }
        assert!((b.u[1] - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
        assert!(b.accel[0] > 0.0);
    }

    #[test]
    fn limits_modes_and_bad_values() {
        let (t, _) = target_from_cmd(Some(&walk(9.0, -9.0, 9.0)), 0.28);
        assert_eq!(t.u, [4.0, 1.5, -1.0]);
        let (t, _) = target_from_cmd(Some(&HighCmd { gait_type: 2, ..walk(9.0, 0.0, 0.0) }), 0.28);
        assert_eq!(t.u[1], 3.5);
        let (t, _) = target_from_cmd(Some(&walk(f32::NAN, f32::INFINITY, 0.0)), 0.28);
        assert_eq!(t.u, [0.0; 3]);
        for m in [0u8, 1, 5, 6, 7, 8, 42] {
            let (t, mode) = target_from_cmd(Some(&HighCmd { mode: m, ..walk(1.0, 1.0, 1.0) }), 0.28);
            assert_eq!((t.u, mode), ([0.0; 3], m), "mode {m} does not walk");
        }
        let (t, _) = target_from_cmd(Some(&HighCmd { mode: 5, ..walk(0.0, 0.0, 0.0) }), 0.28);
        assert_eq!(t.z, LYING_HEIGHT_M);
        let (t, _) = target_from_cmd(Some(&HighCmd { body_height: -1.0, ..walk(0.0, 0.0, 0.0) }), 0.28);
        assert!((t.z - 0.15).abs() < 1e-9);
        let (t, m) = target_from_cmd(None, 0.28);
        assert_eq!((t.u, t.z, m), ([0.0; 3], 0.28, 0));
    }

    #[test]
    fn quaternion_and_heading_agree_and_battery_drains() {
        let b = Body::new([-3.0, 0.0, 0.0, 0.28], 0.0);
        let q = b.quaternion();
        assert!((2.0 * q[3].atan2(q[0]) - (-3.0)).abs() < 1e-12);
        assert!((wrap(3.5) - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
        let mut bat = Battery::new(50.0);
        bat.step(3600.0, 0.0, 0.0, 0.0);
        assert!((bat.soc_pct - 25.0).abs() < 1e-9, "1.5 A for an hour of 6 Ah");
        assert_eq!(bat.cell_mv()[0], 3525);
        assert_eq!(bat.cell_mv()[6], 0);
        bat.step(10.0, 0.0, 0.0, 1.0);
        assert!((bat.soc_pct - (25.0 - 10.0 - 1.5e4 / 3600.0 / 60.0)).abs() < 1e-9, "1 %/s on top");
        bat.step(100.0, 0.0, 0.0, 1.0);
        assert_eq!(bat.soc_pct, 0.0, "never below empty");
    }
}
