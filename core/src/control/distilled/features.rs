//! What the distilled law's network sees at step `k`, in SI units (the policy file's
//! normalisation scales them). Everything is in the body frame, so the law does not depend on
//! where the path lies or which way it faces:
//!
//! - per preview offset `j`: the body-frame position of `P_{k+j}` relative to `q_k` and the
//!   wrapped heading difference (the error, and the shape of the reference ahead);
//! - the applied command `u_{k-1}` on `omega_z, v_x, v_y` (with a rate box it is state);
//! - the reference's feed-forward `(P_{k+1} - P_k) / Ts` in the body frame;
//! - per axis, the discrete braking speed of the error minus the current speed: how much faster
//!   the robot may still go and stop on the target (negative: it must brake now). A time-optimal
//!   law switches where this crosses zero, so a smooth fit of it is a good approximation.

use crate::control::Limits;
use crate::control::obqac_braking::discrete_braking_speed;
use crate::model::{Control, State, THETA, wrap_angle};

/// Features besides the preview's three per offset.
const EXTRA: usize = 9;

/// Number of features for `n` preview offsets.
pub const fn count(n: usize) -> usize {
    3 * n + EXTRA
}

/// Body-frame `(forward, left)` of the world vector `(dx, dy)` for heading `theta`.
fn body(theta: f64, dx: f64, dy: f64) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    (c * dx + s * dy, -s * dx + c * dy)
}

/// Writes the features of `q` with the reference window `reference` (`reference[0] = P_k`; an
/// offset past its end takes the last point) and the applied command `u_prev` into `out`
/// (at least [`count`]`(preview.len())` long). Returns false if any is not finite.
pub fn compute(
    q: &State,
    reference: &[State],
    u_prev: &Control,
    limits: &Limits,
    ts: f64,
    preview: &[usize],
    out: &mut [f64],
) -> bool {
    let at = |j: usize| reference[j.min(reference.len() - 1)];
    let th = q[THETA];
    let mut n = 0;
    for &j in preview {
        let r = at(j);
        let (ex, ey) = body(th, r[1] - q[1], r[2] - q[2]);
        out[n] = ex;
        out[n + 1] = ey;
        out[n + 2] = wrap_angle(r[THETA] - th);
        n += 3;
    }
    out[n] = u_prev[0];
    out[n + 1] = u_prev[1];
    out[n + 2] = u_prev[2];
    n += 3;
    let (r0, r1) = (at(0), at(1));
    let (fx, fy) = body(th, r1[1] - r0[1], r1[2] - r0[2]);
    out[n] = wrap_angle(r1[THETA] - r0[THETA]) / ts;
    out[n + 1] = fx / ts;
    out[n + 2] = fy / ts;
    n += 3;
    let (ex, ey) = body(th, r0[1] - q[1], r0[2] - q[2]);
    let eth = wrap_angle(r0[THETA] - th);
    let a = limits.accel_max;
    out[n] = discrete_braking_speed(eth, a[0], ts) - u_prev[0];
    out[n + 1] = discrete_braking_speed(ex, a[1], ts) - u_prev[1];
    out[n + 2] = discrete_braking_speed(ey, a[2], ts) - u_prev[2];
    n += 3;
    out[..n].iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_features_are_in_the_body_frame() {
        use std::f64::consts::FRAC_PI_2;
        // Facing north, a point 1 m east is 1 m to the right (negative left).
        let q = State::new(FRAC_PI_2, 0.0, 0.0, 0.0);
        let reference = [State::new(FRAC_PI_2, 1.0, 0.0, 0.0), State::new(FRAC_PI_2, 1.0, 0.05, 0.0)];
        let mut f = [0.0; count(1)];
        assert!(compute(&q, &reference, &Control::zeros(), &Limits::default(), 0.05, &[0], &mut f));
        assert!(f[0].abs() < 1e-12 && (f[1] + 1.0).abs() < 1e-12 && f[2] == 0.0);
        // The reference moves north at 1 m/s: forward in the body frame.
        assert!((f[7] - 1.0).abs() < 1e-9 && f[8].abs() < 1e-9);
        // 1 m to the right with the robot at rest: it may speed up towards it.
        assert!(f[11] < 0.0 && f[10].abs() < 1e-9);
    }
}
