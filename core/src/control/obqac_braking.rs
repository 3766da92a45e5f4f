//! The braking-aware correction of OBQAC (`[obqac] law = "braking"`): the same single-step QP,
//! with the authors' linear correction `(1 - k) e / Ts` replaced near the path by two things, and
//! a hand-over between the two laws.
//!
//! - A square-root-controller shape (the one flight controllers use for acceleration-limited
//!   position control): linear with gain `p` near the path and, far from it, on the exact
//!   discrete-time braking curve ([`discrete_braking_speed`]: the fastest speed from which the
//!   rate box, applied step by step with period `Ts`, still stops at the target; about
//!   `sqrt(2 a |e|) - a Ts / 2`), so the robot approaches as fast as it can still brake from.
//!   `a` is a fraction of the acceleration the rate box allows in the error's body-frame
//!   direction (position) or about the yaw axis (heading).
//! - An intercept: the earliest preview point `P_{k+j}` the robot can reach in `j` steps given
//!   its speed and acceleration limits. The law then tracks the virtual point
//!   `P_{k+j-1} - (j - 1) Ts nu_j` moving with the reference velocity `nu_j` there, i.e. it aims
//!   to be at `P_{k+j}` at step `k + j` with the reference's velocity (cutting across a curve
//!   instead of chasing it, and arriving matched, not overshooting). With `j = 1` this is the
//!   chase of `P_k` with feed-forward `P_{k+1} - P_k`, the authors' form.
//!
//! - A hand-over: the braking correction applies within `near_m` of `P_k`; beyond `2 near_m` the
//!   law is the authors' linear correction, and between the two a linear blend of both
//!   ([`near_weight`]). Far from the path the authors' low gain asks for more than the rate box
//!   gives on both body axes (so it accelerates on the box's corner) and turns the body gently,
//!   which is what the whole-run optimum (`obqac bound`) does too; the braking curve's gain is
//!   in the last half metre, where the authors' law creeps in at 0.4 m/s per metre of error.
//!   Measured: braking everywhere lowered the mean Xi more but was worse than the authors' law
//!   on 28 of 100 paper-sim starts; with the hand-over it is lower on all of them.
//!
//! The authors' two integrators are kept; every constraint stays exact because the QP clamps.
//! One step is a closed form plus a scan of at most `intercept_steps` preview points: no
//! allocation, no solver.

use crate::model::{Control, State, THETA, world_to_body, wrap_angle};

use super::Limits;

/// Parameters of the braking-aware correction. Serialized under their `[obqac]` key names, as
/// `obqac tune --json` prints them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BrakingParams {
    /// Linear gain of the position correction near the path, 1/s.
    #[serde(rename = "brake_gain_pos")]
    pub gain_pos: f64,
    /// Linear gain of the heading correction near the path, 1/s.
    #[serde(rename = "brake_gain_heading")]
    pub gain_heading: f64,
    /// Fraction of the acceleration limits the braking curves assume, (0, 1].
    #[serde(rename = "brake_accel_fraction")]
    pub accel_fraction: f64,
    /// Preview points scanned for the intercept (0 or 1: always track `P_k`).
    pub intercept_steps: usize,
    /// Fraction of the velocity limit the intercept assumes the robot can reach, (0, 1].
    pub intercept_speed_fraction: f64,
    /// Position error (m) within which the braking correction applies in full; beyond twice
    /// it the authors' correction does, blended linearly between.
    #[serde(rename = "brake_near_m")]
    pub near_m: f64,
}

impl Default for BrakingParams {
    fn default() -> Self {
        Self {
            gain_pos: 1.5,
            gain_heading: 0.5,
            accel_fraction: 0.6,
            intercept_steps: 0,
            intercept_speed_fraction: 0.9,
            near_m: 0.5,
        }
    }
}

/// The share of the braking correction at a position error `dist`: 1 within `near_m`, 0 beyond
/// `2 near_m`, linear between (so the command is continuous in the state).
pub fn near_weight(dist: f64, near_m: f64) -> f64 {
    if dist <= near_m {
        1.0
    } else if dist >= 2.0 * near_m {
        0.0
    } else {
        (2.0 * near_m - dist) / near_m
    }
}

/// The exact discrete-time braking curve: the fastest speed toward a target `|e|` away from
/// which, with the speed applied for one step of `ts` and then lowered by `a ts` per step (the
/// rate box, step by step), the robot still stops at the target, never beyond it. Signed like
/// `e`. Closed form: with the speed `x a ts`, the distance covered is `a ts^2 S(x)`,
/// `S(x) = (m + 1) x - m (m + 1) / 2` for `m <= x < m + 1`, inverted here.
pub fn discrete_braking_speed(e: f64, a: f64, ts: f64) -> f64 {
    if a <= 0.0 || ts <= 0.0 {
        return 0.0;
    }
    let dv = a * ts;
    let big_e = e.abs() / (dv * ts);
    let mut m = ((8.0 * big_e + 1.0).sqrt() - 1.0) / 2.0;
    m = m.floor();
    if m * (m + 1.0) / 2.0 > big_e {
        m -= 1.0;
    } else if (m + 1.0) * (m + 2.0) / 2.0 <= big_e {
        m += 1.0;
    }
    let x = (big_e + m * (m + 1.0) / 2.0) / (m + 1.0);
    e.signum() * x * dv
}

/// The correction speed for an error `e`: the linear `p e` near the target, else the exact
/// discrete braking curve, whichever is slower.
pub fn braking_correction(e: f64, p: f64, a: f64, ts: f64) -> f64 {
    let lin = p.max(0.0) * e;
    let brake = discrete_braking_speed(e, a, ts);
    if lin.abs() <= brake.abs() { lin } else { brake }
}

/// Distance covered in `t` seconds from speed `s0` towards a point, accelerating at `a` up to `v`.
fn reach_distance(s0: f64, a: f64, v: f64, t: f64) -> f64 {
    let s0 = s0.clamp(-v, v);
    let t1 = (v - s0) / a;
    if t <= t1 { s0 * t + 0.5 * a * t * t } else { (v * v - s0 * s0) / (2.0 * a) + v * (t - t1) }
}

/// The largest acceleration along the world-frame unit direction `(dx, dy)` that the body-frame
/// rate box allows at heading `theta`.
fn accel_along(theta: f64, dx: f64, dy: f64, limits: &Limits) -> f64 {
    let d = world_to_body(theta, &State::new(0.0, dx, dy, 0.0));
    let ax = limits.accel_max[1] / d[1].abs().max(1e-9);
    let ay = limits.accel_max[2] / d[2].abs().max(1e-9);
    ax.min(ay)
}

/// Same for the velocity box.
fn speed_along(theta: f64, dx: f64, dy: f64, limits: &Limits) -> f64 {
    let d = world_to_body(theta, &State::new(0.0, dx, dy, 0.0));
    let vx = limits.velocity_max[1] / d[1].abs().max(1e-9);
    let vy = limits.velocity_max[2] / d[2].abs().max(1e-9);
    vx.min(vy)
}

/// The intercept index `j >= 1`: the first preview point the robot can reach in `j` steps, or 1
/// (the chase) when none is.
/// `v_world` is the robot's current world-frame velocity.
fn intercept(
    q: &State,
    v_world: &State,
    reference: &[State],
    p: &BrakingParams,
    limits: &Limits,
    ts: f64,
) -> usize {
    let last = reference.len() - 1;
    let max_j = p.intercept_steps.min(last);
    for (j, r) in reference.iter().enumerate().take(max_j + 1).skip(1) {
        let (dx, dy) = (r[1] - q[1], r[2] - q[2]);
        let d = dx.hypot(dy);
        if d < 1e-9 {
            return j;
        }
        let (ux, uy) = (dx / d, dy / d);
        let a = accel_along(q[THETA], ux, uy, limits) * p.accel_fraction;
        let v = speed_along(q[THETA], ux, uy, limits) * p.intercept_speed_fraction;
        let s0 = v_world[1] * ux + v_world[2] * uy;
        if d <= reach_distance(s0, a, v, j as f64 * ts) {
            return j;
        }
    }
    // Out of reach within the preview: chase (aiming at a far point it cannot meet only drags the
    // robot off the path it is about to join).
    1
}

/// The world-frame velocity the braking law wants (before the integrators), as a state rate
/// `(omega, vx, vy, vz)`. `reference[0] = P_k`; at least two points.
pub fn desired_rate(
    q: &State,
    u_prev: &Control,
    reference: &[State],
    p: &BrakingParams,
    limits: &Limits,
    ts: f64,
) -> State {
    let v_world = crate::model::body_to_world(q[THETA], u_prev);
    let j = intercept(q, &v_world, reference, p, limits, ts);
    // The reference velocity at the intercept and the virtual point moving with it.
    let nu = (reference[j] - reference[j - 1]) / ts;
    let virt = reference[j - 1] - nu * ((j - 1) as f64 * ts);
    let (ex, ey) = (virt[1] - q[1], virt[2] - q[2]);
    let dist = ex.hypot(ey);
    let (cx, cy) = if dist > 1e-12 {
        let a = accel_along(q[THETA], ex / dist, ey / dist, limits) * p.accel_fraction;
        let s = braking_correction(dist, p.gain_pos, a, ts) / dist;
        (s * ex, s * ey)
    } else {
        (0.0, 0.0)
    };
    // Heading: chase P_k's heading with the reference yaw rate as feed-forward.
    let nu0 = (reference[1] - reference[0]) / ts;
    let e_theta = wrap_angle(reference[0][THETA] - q[THETA]);
    let c_theta = braking_correction(e_theta, p.gain_heading, limits.accel_max[0] * p.accel_fraction, ts);
    let ez = reference[0][3] - q[3];
    let cz = braking_correction(ez, p.gain_pos, limits.accel_max[3] * p.accel_fraction, ts);
    State::new(nu0[THETA] + c_theta, nu[1] + cx, nu[2] + cy, nu0[3] + cz)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Simulates the rate-limited braking from speed `v` at distance `e`: the speed is applied for
    /// one step, then lowered by `a ts` per step; returns the distance covered until it stops.
    fn braking_distance(v: f64, a: f64, ts: f64) -> f64 {
        let (mut s, mut v) = (0.0, v);
        while v > 0.0 {
            s += v * ts;
            v -= a * ts;
        }
        s
    }

    #[test]
    fn the_discrete_braking_speed_stops_exactly_at_the_target() {
        let (a, ts) = (0.25, 0.05);
        for &e in &[0.0, 1e-5, 6.25e-4, 1e-3, 0.01, 0.1, 0.5, 1.0, 3.0, 7.3] {
            let v = discrete_braking_speed(e, a, ts);
            let d = braking_distance(v, a, ts);
            assert!(d <= e + 1e-12, "e {e}: v {v} covers {d}");
            // The fastest such speed: a little more overshoots.
            if e > 0.0 {
                assert!(braking_distance(v + 1e-6, a, ts) > e, "e {e}: v {v} is not the fastest");
            }
            assert!((discrete_braking_speed(-e, a, ts) + v).abs() < 1e-15);
        }
        // Close to the continuous curve, below it.
        let v = discrete_braking_speed(3.0, a, ts);
        let c = (2.0 * a * 3.0f64).sqrt();
        assert!(v < c && v > c - a * ts, "{v} vs {c}");
        // The braking correction is the slower of the linear law and the curve.
        assert!((braking_correction(0.01, 1.5, a, ts) - 0.015).abs() < 1e-12);
        assert!((braking_correction(3.0, 1.5, a, ts) - v).abs() < 1e-12);
    }

    #[test]
    fn the_hand_over_is_full_braking_near_the_path_and_none_far_from_it() {
        assert_eq!(near_weight(0.0, 0.5), 1.0);
        assert_eq!(near_weight(0.5, 0.5), 1.0);
        assert!((near_weight(0.75, 0.5) - 0.5).abs() < 1e-12);
        assert_eq!(near_weight(1.0, 0.5), 0.0);
        assert_eq!(near_weight(7.0, 0.5), 0.0);
        // Continuous across both ends.
        assert!((near_weight(0.5 + 1e-9, 0.5) - 1.0).abs() < 1e-8);
        assert!(near_weight(1.0 - 1e-9, 0.5) < 1e-8);
    }

    #[test]
    fn on_a_straight_line_the_intercept_is_the_chase() {
        let ts = 0.05;
        let refs: Vec<State> = (0..40).map(|i| State::new(0.0, 0.5 * ts * i as f64, 0.0, 0.0)).collect();
        let q = refs[0];
        let u_prev = Control::new(0.0, 0.5, 0.0, 0.0);
        let r = desired_rate(&q, &u_prev, &refs, &BrakingParams::default(), &Limits::default(), ts);
        assert!((r - State::new(0.0, 0.5, 0.0, 0.0)).norm() < 1e-9, "{r}");
    }

    #[test]
    fn far_from_a_curve_the_law_aims_ahead() {
        // A circle of radius 1 at 0.35 m/s; the robot at its centre, at rest.
        let ts = 0.05;
        let w = 0.35;
        let refs: Vec<State> = (0..100)
            .map(|i| {
                let t = w * ts * i as f64;
                State::new(t + std::f64::consts::FRAC_PI_2, t.cos(), t.sin(), 0.0)
            })
            .collect();
        let q = State::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
        let p = BrakingParams { intercept_steps: 99, ..BrakingParams::default() };
        let r = desired_rate(&q, &Control::zeros(), &refs, &p, &Limits::default(), ts);
        // Aims at a point ahead of P_k = (1, 0): positive y component.
        assert!(r[2] > 0.05 && r[1] > 0.0, "{r}");
        let chase = BrakingParams { intercept_steps: 0, ..p };
        let c = desired_rate(&q, &Control::zeros(), &refs, &chase, &Limits::default(), ts);
        assert!(r[2] > c[2], "{r} vs {c}");
    }
}
