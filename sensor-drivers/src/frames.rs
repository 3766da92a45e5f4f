//! The one place where sensor frames become the stack's frames: VectorNav/NMEA attitude is NED
//! world with an FRD body (yaw clockwise from north); the stack uses ENU world with an FLU body
//! (REP-103, heading counter-clockwise from east, wrapped to (-pi, pi]).
//!
//! `R_enu_flu = R_enu_ned * R_ned_frd * R_frd_flu`, with `R_enu_ned = [[0,1,0],[1,0,0],[0,0,-1]]`
//! and `R_frd_flu = diag(1,-1,-1)`. The old "swap x/y, negate z" quaternion shortcut is wrong
//! (dawonn/vectornav #121/#137); body vectors never get the world swap.

use core::f64::consts::FRAC_PI_2;

/// 3x3 rotation matrix, row major.
pub type Mat3 = [[f64; 3]; 3];

/// Wraps an angle to (-pi, pi]: the workspace's one wrap ([`obqac_core::angle::wrap`]).
pub use obqac_core::angle::wrap as wrap_pi;

/// ENU heading (CCW from east) of a NED yaw (CW from north), both radians.
pub fn heading_enu_from_yaw_ned(yaw_ned: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_ned)
}

/// NED yaw of an ENU heading (the inverse of [`heading_enu_from_yaw_ned`]).
pub fn yaw_ned_from_heading_enu(heading_enu: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - heading_enu)
}

/// An FRD body vector (rates, accelerations) in FLU.
pub fn frd_to_flu(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn transpose(a: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[j][i];
        }
    }
    r
}

fn mul_vec(a: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// `Rz(yaw) Ry(pitch) Rx(roll)`: the 3-2-1 Euler rotation (radians).
pub fn euler_zyx(yaw: f64, pitch: f64, roll: f64) -> Mat3 {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// `(yaw, pitch, roll)` of a rotation matrix, 3-2-1 convention, radians.
pub fn zyx_of(r: &Mat3) -> (f64, f64, f64) {
    let yaw = r[1][0].atan2(r[0][0]);
    let pitch = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let roll = r[2][1].atan2(r[2][2]);
    (yaw, pitch, roll)
}

/// Rotation body FRD -> NED of a scalar-last quaternion (x, y, z, w); normalises it.
pub fn quat_xyzw_to_mat(q: [f64; 4]) -> Mat3 {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [x, y, z, w] = q.map(|v| v / n);
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

const R_ENU_NED: Mat3 = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
const R_FRD_FLU: Mat3 = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

/// Attitude of the robot body in the stack's frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAttitude {
    /// Heading, CCW from east, wrapped to (-pi, pi].
    pub heading_enu: f64,
    /// Roll about the body forward axis (FLU), rad.
    pub roll_flu: f64,
    /// Pitch about the body left axis (FLU), rad; positive is nose down.
    pub pitch_flu: f64,
}

/// How the sensor sits on the robot: rotated about the vertical by `yaw_offset` (rad), so that
/// `body heading = sensor heading + yaw_offset`. Zero offset is the exact closed form
/// `heading = pi/2 - yaw`, `roll = roll`, `pitch = -pitch`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mounting {
    /// Mounting yaw offset, rad.
    pub yaw_offset: f64,
    r_sensor_body: Mat3,
    r_body_sensor: Mat3,
}

impl Mounting {
    /// A sensor rotated by `yaw_offset` about the body's vertical axis.
    pub fn new(yaw_offset: f64) -> Self {
        let r = rot_z(yaw_offset);
        Self { yaw_offset, r_sensor_body: r, r_body_sensor: transpose(&r) }
    }

    /// Body attitude from the sensor's rotation FRD -> NED.
    pub fn attitude_from_ned_frd(&self, r_ned_frd: &Mat3) -> BodyAttitude {
        let r_enu_flu = mul(&mul(&R_ENU_NED, r_ned_frd), &R_FRD_FLU);
        let r_enu_body = mul(&r_enu_flu, &self.r_sensor_body);
        let (yaw, pitch, roll) = zyx_of(&r_enu_body);
        BodyAttitude { heading_enu: wrap_pi(yaw), roll_flu: roll, pitch_flu: pitch }
    }

    /// Body attitude from the sensor's yaw, pitch, roll (degrees, NED/FRD, 3-2-1).
    pub fn attitude_from_ypr_deg(&self, ypr_deg: [f64; 3]) -> BodyAttitude {
        let [y, p, r] = ypr_deg.map(f64::to_radians);
        if self.yaw_offset == 0.0 {
            // Exact closed form; avoids the matrix round trip's last-bit noise.
            return BodyAttitude { heading_enu: heading_enu_from_yaw_ned(y), roll_flu: r, pitch_flu: -p };
        }
        self.attitude_from_ned_frd(&euler_zyx(y, p, r))
    }

    /// A sensor-FRD body vector (angular rate, acceleration) in the robot's FLU frame.
    pub fn body_vector(&self, v_frd: [f64; 3]) -> [f64; 3] {
        mul_vec(&self.r_body_sensor, frd_to_flu(v_frd))
    }

    /// The sensor's yaw, pitch, roll (degrees, NED/FRD) for a body attitude: the inverse, used by
    /// the simulated sensor.
    pub fn ypr_deg_from_body(&self, heading_enu: f64, pitch_flu: f64, roll_flu: f64) -> [f64; 3] {
        let r_enu_body = euler_zyx(heading_enu, pitch_flu, roll_flu);
        let r_enu_flu_sensor = mul(&r_enu_body, &self.r_body_sensor);
        // R_ned_frd = R_enu_ned^T * R_enu_flu * R_frd_flu^T (both are their own inverses).
        let r_ned_frd = mul(&mul(&R_ENU_NED, &r_enu_flu_sensor), &R_FRD_FLU);
        let (y, p, r) = zyx_of(&r_ned_frd);
        [y.to_degrees(), p.to_degrees(), r.to_degrees()]
    }

    /// A body FLU vector as the sensor reports it (FRD): the inverse of [`Self::body_vector`].
    pub fn sensor_vector(&self, v_flu_body: [f64; 3]) -> [f64; 3] {
        frd_to_flu(mul_vec(&self.r_sensor_body, v_flu_body))
    }
}

/// `(yaw, pitch, roll)` in degrees (NED/FRD) of a scalar-last quaternion, body FRD -> NED.
pub fn ypr_deg_of_quat_xyzw(q: [f64; 4]) -> [f64; 3] {
    let (y, p, r) = zyx_of(&quat_xyzw_to_mat(q));
    [y.to_degrees(), p.to_degrees(), r.to_degrees()]
}

/// Scalar-last quaternion (x, y, z, w) of yaw, pitch, roll in degrees (NED/FRD, 3-2-1), with w >= 0.
pub fn quat_xyzw_of_ypr_deg(ypr_deg: [f64; 3]) -> [f64; 4] {
    let [y, p, r] = ypr_deg.map(|d| d.to_radians() / 2.0);
    let (sy, cy) = y.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sr, cr) = r.sin_cos();
    let q = [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ];
    if q[3] < 0.0 { q.map(|v| -v) } else { q }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{PI, TAU};

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn wrap_is_half_open_at_minus_pi() {
        assert_eq!(wrap_pi(PI), PI);
        assert!(close(wrap_pi(-PI), PI, 1e-15));
        assert!(close(wrap_pi(3.0 * PI / 2.0), -PI / 2.0, 1e-15));
        assert!(close(wrap_pi(-7.0), -7.0 + TAU, 1e-15));
        assert_eq!(wrap_pi(0.0), 0.0);
    }

    #[test]
    fn heading_hand_cases() {
        // North is +pi/2, east 0, south -pi/2, west pi, north-east pi/4.
        for (yaw_deg, heading) in
            [(0.0, FRAC_PI_2), (90.0, 0.0), (180.0, -FRAC_PI_2), (270.0, PI), (45.0, PI / 4.0)]
        {
            let h = heading_enu_from_yaw_ned(f64::to_radians(yaw_deg));
            assert!(close(h, heading, 1e-12), "yaw {yaw_deg} -> {h}");
            assert!(close(wrap_pi(yaw_ned_from_heading_enu(h) - f64::to_radians(yaw_deg)), 0.0, 1e-12));
        }
        assert!(close(heading_enu_from_yaw_ned(f64::to_radians(-90.0)), PI, 1e-12));
    }

    #[test]
    fn notes_attitude_case_closed_form_and_matrix_agree() {
        // (yaw, pitch, roll) = (-120, 5, -7) NED -> ROS (roll, pitch, yaw) = (-7, -5, -150) deg.
        let m = Mounting::new(0.0);
        let a = m.attitude_from_ypr_deg([-120.0, 5.0, -7.0]);
        assert!(close(a.roll_flu.to_degrees(), -7.0, 1e-9));
        assert!(close(a.pitch_flu.to_degrees(), -5.0, 1e-9));
        assert!(close(a.heading_enu.to_degrees(), -150.0, 1e-9));
        let b = m.attitude_from_ned_frd(&euler_zyx(
            f64::to_radians(-120.0),
            f64::to_radians(5.0),
            f64::to_radians(-7.0),
        ));
        assert!(close(a.heading_enu, b.heading_enu, 1e-12));
        assert!(close(a.roll_flu, b.roll_flu, 1e-12) && close(a.pitch_flu, b.pitch_flu, 1e-12));
    }

    #[test]
    fn nose_up_is_negative_flu_pitch_and_right_roll_stays() {
        let a = Mounting::new(0.0).attitude_from_ypr_deg([0.0, 10.0, 20.0]);
        assert!(close(a.pitch_flu, -f64::to_radians(10.0), 1e-12));
        assert!(close(a.roll_flu, f64::to_radians(20.0), 1e-12));
    }

    #[test]
    fn body_rates_frd_to_flu() {
        // Turning right (CW from above) is +z in FRD, -z in FLU; nose-up rate is +y FRD, -y FLU.
        assert_eq!(Mounting::new(0.0).body_vector([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3]);
    }

    #[test]
    fn mounting_offset_rotates_heading_and_vectors() {
        // Sensor x points to the robot's right: the robot heads 90 deg CCW of the sensor.
        let m = Mounting::new(FRAC_PI_2);
        let a = m.attitude_from_ypr_deg([90.0, 0.0, 0.0]); // sensor faces east
        assert!(close(a.heading_enu, FRAC_PI_2, 1e-12), "{a:?}"); // robot faces north
        // Sensor forward (FRD x) is the robot's right: -y in body FLU.
        let v = m.body_vector([1.0, 0.0, 0.0]);
        assert!(close(v[0], 0.0, 1e-12) && close(v[1], -1.0, 1e-12), "{v:?}");
        // A sensor roll (about its x, the robot's lateral axis) is a robot pitch.
        let a = m.attitude_from_ypr_deg([90.0, 0.0, 10.0]);
        assert!(
            close(a.roll_flu, 0.0, 1e-9) && close(a.pitch_flu.abs(), f64::to_radians(10.0), 1e-9),
            "{a:?}"
        );
    }

    #[test]
    fn inverse_for_the_simulator_round_trips() {
        for off in [0.0, 0.3, -2.0] {
            let m = Mounting::new(off);
            for (h, p, r) in [(0.5, 0.05, -0.1), (-3.0, -0.2, 0.3), (3.1, 0.0, 0.0)] {
                let ypr = m.ypr_deg_from_body(h, p, r);
                let a = m.attitude_from_ypr_deg(ypr);
                assert!(close(wrap_pi(a.heading_enu - h), 0.0, 1e-9), "{off} {h} -> {a:?}");
                assert!(close(a.pitch_flu, p, 1e-9) && close(a.roll_flu, r, 1e-9));
                let v = m.body_vector(m.sensor_vector([0.1, -0.2, 0.7]));
                assert!(close(v[0], 0.1, 1e-12) && close(v[1], -0.2, 1e-12) && close(v[2], 0.7, 1e-12));
            }
        }
    }

    #[test]
    fn quaternion_of_euler_round_trips() {
        for ypr in [[30.0, 0.0, 0.0], [-120.0, 5.0, -7.0], [179.0, -30.0, 60.0]] {
            let back = ypr_deg_of_quat_xyzw(quat_xyzw_of_ypr_deg(ypr));
            for k in 0..3 {
                assert!(close(back[k], ypr[k], 1e-9), "{ypr:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn quaternion_matches_euler() {
        // yaw 30 deg about NED down: q = (0, 0, sin 15, cos 15).
        let h = f64::to_radians(15.0);
        let ypr = ypr_deg_of_quat_xyzw([0.0, 0.0, h.sin(), h.cos()]);
        assert!(close(ypr[0], 30.0, 1e-9) && close(ypr[1], 0.0, 1e-9) && close(ypr[2], 0.0, 1e-9));
        // Matrix of a general quaternion equals the Euler matrix of its angles.
        let q = [0.1, -0.2, 0.3, 0.9];
        let ypr = ypr_deg_of_quat_xyzw(q);
        let r1 = quat_xyzw_to_mat(q);
        let r2 = euler_zyx(ypr[0].to_radians(), ypr[1].to_radians(), ypr[2].to_radians());
        for i in 0..3 {
            for j in 0..3 {
                assert!(close(r1[i][j], r2[i][j], 1e-12));
            }
        }
    }
}
