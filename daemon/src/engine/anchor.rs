//! Where on the reference the loop is: the `start_pose` anchor, the anchored preview window and the
//! resume index after a path change.

use obqac_core::model::{State, wrap_angle};
use obqac_core::path::Reference;

/// The rigid transform of `anchor = "start_pose"`: the path's first pose moved onto the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchorTransform {
    rot: f64,
    sin: f64,
    cos: f64,
    p0: [f64; 2],
    q0: [f64; 2],
}

impl AnchorTransform {
    /// The transform putting `reference.at(0)` onto `q0` with heading `q0.theta`.
    pub fn new(reference: &Reference, q0: &[f64; 4]) -> Self {
        let p0 = reference.at(0);
        let rot = wrap_angle(q0[0] - p0[0]);
        let (sin, cos) = rot.sin_cos();
        Self { rot, sin, cos, p0: [p0[1], p0[2]], q0: [q0[1], q0[2]] }
    }

    /// Applies the transform to one reference pose.
    pub fn apply(&self, p: &State) -> State {
        let (dx, dy) = (p[1] - self.p0[0], p[2] - self.p0[1]);
        State::new(
            p[0] + self.rot,
            self.q0[0] + self.cos * dx - self.sin * dy,
            self.q0[1] + self.sin * dx + self.cos * dy,
            p[3],
        )
    }
}

/// Fills `out` (preallocated) with the reference window `P_k .. P_{k+preview}`, anchored.
pub fn anchored_window(
    reference: &Reference,
    anchor: Option<&AnchorTransform>,
    k: usize,
    preview: usize,
    out: &mut Vec<State>,
) {
    out.clear();
    for p in reference.window(k, preview) {
        out.push(match anchor {
            Some(a) => a.apply(p),
            None => *p,
        });
    }
}

/// Where to resume on a new path: the reference nearest the robot (by position) within lap `lap`
/// of the new reference, so that a changed path or speed neither skips nor repeats laps and the
/// robot does not chase a reference that a kept index would put somewhere else. Ties go to the
/// earlier index. Allocates nothing; scans one lap's references once, in the resume cycle (a few
/// microseconds per thousand references).
pub fn resume_index(
    reference: &Reference,
    anchor: Option<&AnchorTransform>,
    lap: u32,
    q: &[f64; 4],
) -> usize {
    let last = reference.last_index;
    let start = ((lap as f64 * reference.steps_per_lap).round() as usize).min(last);
    let end = (((lap + 1) as f64 * reference.steps_per_lap).round() as usize).clamp(start, last);
    if !(q[1].is_finite() && q[2].is_finite()) {
        return start;
    }
    let mut best = (f64::INFINITY, start);
    for (i, p) in reference.poses().iter().enumerate().take(end + 1).skip(start) {
        let p = anchor.map_or(*p, |a| a.apply(p));
        let d = (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}
