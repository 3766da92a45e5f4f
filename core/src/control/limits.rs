//! The command constraints of the paper: the velocity box `U_c` (eq. 5) and the acceleration
//! limits (eq. 6), which on a sampled controller become a rate box around the previous command.

use serde::{Deserialize, Serialize};

use crate::model::Control;

/// Symmetric velocity and acceleration limits, in command order `(omega_z, v_x, v_y, v_z)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// `|u_i| <= velocity_max[i]` (rad/s, m/s).
    pub velocity_max: [f64; 4],
    /// `|u_i(k) - u_i(k-1)| <= accel_max[i] * Ts` (rad/s^2, m/s^2).
    pub accel_max: [f64; 4],
}

impl Default for Limits {
    /// The field experiments' limits (the authors' code): +-pi/2 rad/s and +-0.5 m/s, with
    /// pi/2 rad/s^2 and 0.25 m/s^2.
    fn default() -> Self {
        use std::f64::consts::FRAC_PI_2;
        Self { velocity_max: [FRAC_PI_2, 0.5, 0.5, 0.5], accel_max: [FRAC_PI_2, 0.25, 0.25, 0.25] }
    }
}

/// Per-axis bounds `lo <= u <= hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower bounds.
    pub lo: Control,
    /// Upper bounds.
    pub hi: Control,
}

impl Bounds {
    /// Clamps every axis into the bounds.
    pub fn clamp(&self, u: &Control) -> Control {
        Control::from_fn(|i, _| u[i].clamp(self.lo[i], self.hi[i]))
    }

    /// True when `u` is inside the bounds up to `tol`.
    pub fn contains(&self, u: &Control, tol: f64) -> bool {
        (0..4).all(|i| u[i] >= self.lo[i] - tol && u[i] <= self.hi[i] + tol)
    }
}

impl Limits {
    /// The admissible set of one step: the velocity box intersected with the rate box
    /// `[u_prev - Ts*A, u_prev + Ts*A]`.
    ///
    /// If `u_prev` lies outside the velocity box (only after the limits were lowered at run
    /// time) the intersection can be empty; the axis is then pinned to the point of the rate box
    /// nearest to the velocity box, so the command returns to the box as fast as the rate allows.
    pub fn admissible(&self, u_prev: &Control, ts: f64) -> Bounds {
        let mut lo = Control::zeros();
        let mut hi = Control::zeros();
        for i in 0..4 {
            let (vmax, du) = (self.velocity_max[i], self.accel_max[i] * ts);
            let (rlo, rhi) = (u_prev[i] - du, u_prev[i] + du);
            let (l, h) = (rlo.max(-vmax), rhi.min(vmax));
            if l <= h {
                (lo[i], hi[i]) = (l, h);
            } else {
                let p = if rhi < -vmax { rhi } else { rlo };
                (lo[i], hi[i]) = (p, p);
            }
        }
        Bounds { lo, hi }
    }

    /// The velocity box alone.
    pub fn velocity_box(&self) -> Bounds {
        let hi = Control::from(self.velocity_max);
        Bounds { lo: -hi, hi }
    }

    /// Counts the axes of `u` outside the velocity box and of `u - u_prev` outside the rate box.
    pub fn violations(&self, u: &Control, u_prev: &Control, ts: f64, tol: f64) -> Violations {
        let mut v = Violations::default();
        for i in 0..4 {
            if u[i].abs() > self.velocity_max[i] + tol {
                v.velocity += 1;
            }
            if (u[i] - u_prev[i]).abs() > self.accel_max[i] * ts + tol {
                v.rate += 1;
            }
        }
        v
    }
}

/// Constraint violations, counted per axis and step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Violations {
    /// Axis-steps outside the velocity box.
    pub velocity: u64,
    /// Axis-steps outside the rate box.
    pub rate: u64,
}

impl std::ops::AddAssign for Violations {
    fn add_assign(&mut self, o: Self) {
        self.velocity += o.velocity;
        self.rate += o.rate;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admissible_is_the_intersection_of_both_boxes() {
        let l = Limits { velocity_max: [1.0; 4], accel_max: [2.0; 4] };
        let b = l.admissible(&Control::new(0.95, 0.0, -0.95, 0.5), 0.1);
        assert_eq!(b.lo, Control::new(0.75, -0.2, -1.0, 0.3));
        assert_eq!(b.hi, Control::new(1.0, 0.2, -0.75, 0.7));
    }

    #[test]
    fn empty_intersection_pins_to_the_nearest_reachable_point() {
        let l = Limits { velocity_max: [1.0; 4], accel_max: [1.0; 4] };
        let b = l.admissible(&Control::new(2.0, -2.0, 0.0, 0.0), 0.1);
        assert!((b.lo[0] - 1.9).abs() < 1e-12 && (b.hi[0] - 1.9).abs() < 1e-12);
        assert!((b.lo[1] + 1.9).abs() < 1e-12 && (b.hi[1] + 1.9).abs() < 1e-12);
    }

    #[test]
    fn violations_are_counted_per_axis() {
        let l = Limits { velocity_max: [1.0; 4], accel_max: [1.0; 4] };
        let v = l.violations(&Control::new(1.5, 0.2, 0.0, 0.0), &Control::new(1.5, 0.0, 0.0, 0.0), 0.1, 1e-9);
        assert_eq!(v, Violations { velocity: 1, rate: 1 });
    }
}
