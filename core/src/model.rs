//! The kinematic model of the paper's eq. 1 and the frame conventions every controller shares.
//!
//! State `q = (theta, x, y, z)` in the world ENU frame (theta CCW from east), command
//! `u = (omega_z, v_x, v_y, v_z)` with `(v_x, v_y)` in the body frame, forward-left (REP-103).

#![forbid(unsafe_code)]

use nalgebra::{Matrix4, Vector4};

/// A pose `(theta, x, y, z)`.
pub type State = Vector4<f64>;
/// A command `(omega_z, v_x, v_y, v_z)`.
pub type Control = Vector4<f64>;

/// Index of the heading in a [`State`] and of the yaw rate in a [`Control`].
pub const THETA: usize = 0;

pub use crate::angle::wrap as wrap_angle;

/// `target - q` with the heading difference wrapped: the error every controller uses.
pub fn state_error(target: &State, q: &State) -> State {
    let mut e = target - q;
    e[THETA] = wrap_angle(e[THETA]);
    e
}

/// The matrix `F(theta)` of eq. 1: maps a body-frame command to the world-frame state rate.
/// It is orthogonal, so its inverse is its transpose.
pub fn f_matrix(theta: f64) -> Matrix4<f64> {
    let (s, c) = theta.sin_cos();
    Matrix4::new(1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// World-frame rate `F(theta) u`.
pub fn body_to_world(theta: f64, u: &Control) -> State {
    let (s, c) = theta.sin_cos();
    Vector4::new(u[0], c * u[1] - s * u[2], s * u[1] + c * u[2], u[3])
}

/// Body-frame command `F(theta)^T d` of a world-frame rate `d`.
pub fn world_to_body(theta: f64, d: &State) -> Control {
    let (s, c) = theta.sin_cos();
    Vector4::new(d[0], c * d[1] + s * d[2], -s * d[1] + c * d[2], d[3])
}

/// One step of eq. 1: `q + F(theta) u Ts`. The heading is integrated, not wrapped, so it stays
/// continuous like the references it is compared with (differences are wrapped instead).
pub fn step(q: &State, u: &Control, ts: f64) -> State {
    q + body_to_world(q[THETA], u) * ts
}

/// Planar distance between two poses.
pub fn planar_distance(a: &State, b: &State) -> f64 {
    ((a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn heading_error_takes_the_short_way_round() {
        let target = State::new(PI - 0.1, 0.0, 0.0, 0.0);
        let q = State::new(-PI + 0.1, 0.0, 0.0, 0.0);
        assert!((state_error(&target, &q)[0] + 0.2).abs() < 1e-12);
    }

    #[test]
    fn forward_velocity_moves_along_heading_and_left_is_positive_y_body() {
        let q = State::new(FRAC_PI_2, 1.0, 2.0, 0.29);
        let forward = step(&q, &Control::new(0.0, 1.0, 0.0, 0.0), 0.1);
        assert!((forward[1] - 1.0).abs() < 1e-12 && (forward[2] - 2.1).abs() < 1e-12);
        // facing north, "left" is west (-x)
        let left = step(&q, &Control::new(0.0, 0.0, 1.0, 0.0), 0.1);
        assert!((left[1] - 0.9).abs() < 1e-12 && (left[2] - 2.0).abs() < 1e-12);
        let turn = step(&q, &Control::new(0.5, 0.0, 0.0, -0.1), 0.1);
        assert!((turn[0] - (FRAC_PI_2 + 0.05)).abs() < 1e-12 && (turn[3] - 0.28).abs() < 1e-12);
    }

    #[test]
    fn f_is_orthogonal_and_matches_the_helpers() {
        let f = f_matrix(0.7);
        assert!((f * f.transpose() - Matrix4::identity()).norm() < 1e-12);
        let u = Control::new(0.1, 0.2, -0.3, 0.4);
        assert!((f * u - body_to_world(0.7, &u)).norm() < 1e-12);
        assert!((world_to_body(0.7, &body_to_world(0.7, &u)) - u).norm() < 1e-12);
    }
}
