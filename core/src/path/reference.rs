//! The constant-speed reference: a path resampled by arc length so that consecutive references
//! are `v_r * Ts` apart, with a heading per sample and a height.

use super::shapes::Polyline;
use crate::model::{State, wrap_angle};

/// How the reference heading is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Heading {
    /// Direction of travel, `atan2` of `P_{k+1} - P_k`, kept continuous.
    Tangent,
    /// Face a fixed point (the paper's section IV-B-1 field experiment).
    FacePoint([f64; 2]),
    /// A constant heading.
    Constant(f64),
    /// The heading column of a waypoint file, interpolated along the path.
    FromFile,
}

/// What happens at the end of the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The reference stays at the last point.
    Stop,
    /// The reference runs round a closed path this many times.
    Loop(u32),
}

/// A sampled reference trajectory `P_0 .. P_K`, plus look-ahead samples for predictive controllers.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    poses: Vec<State>,
    /// Index of the last reference of the run (`K`): the end of the last lap, or the end point.
    pub last_index: usize,
    /// Length of one lap (or of the open path), metres.
    pub length_m: f64,
    /// Reference steps per lap.
    pub steps_per_lap: f64,
    /// Spacing of consecutive references, metres (`v_r * Ts`).
    pub spacing_m: f64,
    /// What happens at the end.
    pub end: End,
}

/// Cumulative arc length of a polyline's vertices.
fn cumulative(xy: &[[f64; 2]]) -> Vec<f64> {
    let mut s = Vec::with_capacity(xy.len());
    let mut acc = 0.0;
    s.push(0.0);
    for w in xy.windows(2) {
        acc += ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        s.push(acc);
    }
    s
}

/// Walks a polyline by increasing arc length, interpolating linearly.
struct Walker<'a> {
    line: &'a Polyline,
    s: Vec<f64>,
    seg: usize,
}

impl<'a> Walker<'a> {
    fn new(line: &'a Polyline) -> Self {
        Self { s: cumulative(&line.xy), line, seg: 0 }
    }

    fn length(&self) -> f64 {
        *self.s.last().unwrap_or(&0.0)
    }

    /// Interpolated (x, y, z, file heading) at arc length `at`, for non-decreasing `at` (restarts
    /// from the beginning when `at` goes back, e.g. at a lap seam).
    fn at(&mut self, at: f64) -> (f64, f64, Option<f64>, Option<f64>) {
        let n = self.s.len();
        if self.seg + 1 >= n || at < self.s[self.seg] {
            self.seg = 0;
        }
        while self.seg + 2 < n && self.s[self.seg + 1] < at {
            self.seg += 1;
        }
        let (i, j) = (self.seg, (self.seg + 1).min(n - 1));
        let span = self.s[j] - self.s[i];
        let t = if span > 0.0 { ((at - self.s[i]) / span).clamp(0.0, 1.0) } else { 0.0 };
        let lerp = |a: f64, b: f64| a + (b - a) * t;
        let (p, q) = (self.line.xy[i], self.line.xy[j]);
        let z = self.line.z.as_ref().map(|z| lerp(z[i], z[j]));
        let h = self.line.heading.as_ref().map(|h| h[i] + wrap_angle(h[j] - h[i]) * t);
        (lerp(p[0], q[0]), lerp(p[1], q[1]), z, h)
    }
}

impl Reference {
    /// `(last_index, stored samples)` of a reference of a path `length` long: `K` and
    /// `K + 1 + pad`, as [`Self::build`] lays them. In f64 so that absurd inputs do not overflow.
    fn layout(length: f64, speed: f64, ts: f64, end: End, pad: usize) -> (f64, f64) {
        let steps_per_lap = length / (speed * ts);
        let last_index = match end {
            End::Loop(laps) => (steps_per_lap * laps as f64).round(),
            End::Stop => (steps_per_lap - 1e-9).ceil(),
        };
        (last_index, last_index + 1.0 + pad as f64)
    }

    /// How many samples [`Self::build`] would store (checked before building; see
    /// `path::MAX_REFERENCE_POINTS`).
    pub fn points_for(length: f64, speed: f64, ts: f64, end: End, pad: usize) -> f64 {
        Self::layout(length, speed, ts, end, pad).1
    }

    /// Resamples `line` at spacing `speed * ts`. `pad` extra samples follow the last reference
    /// (further along a looped path, or repeating the end point) so that a controller with a
    /// preview of `pad` steps always has data. Allocates the samples once (32 B each); the caller
    /// bounds their number with [`Self::points_for`].
    pub fn build(
        line: &Polyline,
        speed: f64,
        ts: f64,
        heading: Heading,
        z_default: f64,
        end: End,
        pad: usize,
    ) -> Self {
        let spacing = speed * ts;
        let mut walker = Walker::new(line);
        let length = walker.length();
        let steps_per_lap = length / spacing;
        let (last_index, n) = Self::layout(length, speed, ts, end, pad);
        let (last_index, n) = (last_index as usize, n as usize);
        let total = match end {
            End::Loop(_) => None,
            End::Stop => Some(length),
        };
        let mut sample = |i: usize| {
            let s = i as f64 * spacing;
            walker.at(match total {
                Some(l) => s.min(l),
                None => s.rem_euclid(length),
            })
        };
        let mut poses = Vec::with_capacity(n);
        let mut prev_heading: Option<f64> = None;
        let mut here = sample(0);
        for i in 0..n {
            let next = sample(i + 1);
            let (x, y, z, file_h) = here;
            let raw = match heading {
                Heading::Tangent => {
                    let (nx, ny, ..) = next;
                    if (nx - x).hypot(ny - y) > 1e-9 { Some((ny - y).atan2(nx - x)) } else { None }
                }
                Heading::FacePoint(f) => Some((f[1] - y).atan2(f[0] - x)),
                Heading::Constant(h) => Some(h),
                Heading::FromFile => file_h,
            };
            // Keep the heading continuous; at the end of an open path keep the last direction.
            let theta = match (raw, prev_heading) {
                (Some(r), Some(p)) => p + wrap_angle(r - p),
                (Some(r), None) => r,
                (None, Some(p)) => p,
                (None, None) => 0.0,
            };
            prev_heading = Some(theta);
            poses.push(State::new(theta, x, y, z.unwrap_or(z_default)));
            here = next;
        }
        Self { poses, last_index, length_m: length, steps_per_lap, spacing_m: spacing, end }
    }

    /// `P_k, P_{k+1}, ..., P_{k+n}`; past the stored samples the last one repeats.
    pub fn window(&self, k: usize, n: usize) -> &[State] {
        let len = self.poses.len();
        let start = k.min(len - 1);
        let stop = (k + n + 1).min(len);
        if stop - start == n + 1 { &self.poses[start..stop] } else { &self.poses[len - (n + 1).min(len)..] }
    }

    /// `P_k` (the last sample past the end).
    pub fn at(&self, k: usize) -> State {
        self.poses[k.min(self.poses.len() - 1)]
    }

    /// All stored samples (including the look-ahead padding).
    pub fn poses(&self) -> &[State] {
        &self.poses
    }

    /// Lap the reference is in at step `k` (0-based).
    pub fn lap(&self, k: usize) -> u32 {
        (k as f64 / self.steps_per_lap).floor() as u32
    }

    /// The same reference moved rigidly so that `P_0` lies at `q0` with heading `q0.theta`
    /// (the `start_pose` anchoring: a path defined relative to wherever the robot starts).
    pub fn anchored_at(&self, q0: &State) -> Self {
        let p0 = self.poses[0];
        let rot = wrap_angle(q0[0] - p0[0]);
        let (s, c) = rot.sin_cos();
        let poses = self
            .poses
            .iter()
            .map(|p| {
                let (dx, dy) = (p[1] - p0[1], p[2] - p0[2]);
                State::new(p[0] + rot, q0[1] + c * dx - s * dy, q0[2] + s * dx + c * dy, p[3])
            })
            .collect();
        Self { poses, ..self.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::super::shapes;
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn lemniscate_reference_has_constant_speed() {
        let r = Reference::build(&shapes::lemniscate(), 0.75, 0.05, Heading::Tangent, 0.29, End::Loop(4), 20);
        assert!((r.length_m - 20.074).abs() < 0.01, "length {}", r.length_m);
        for w in r.poses().windows(2) {
            let d = ((w[1][1] - w[0][1]).powi(2) + (w[1][2] - w[0][2]).powi(2)).sqrt();
            assert!((d / 0.0375 - 1.0).abs() < 0.005, "spacing {d}");
        }
        assert_eq!(r.last_index, (4.0 * r.length_m / 0.0375).round() as usize);
    }

    #[test]
    fn tangent_heading_is_continuous_and_starts_north_on_the_lemniscate() {
        let r = Reference::build(&shapes::lemniscate(), 0.75, 0.05, Heading::Tangent, 0.29, End::Loop(2), 0);
        assert!((r.at(0)[0] - FRAC_PI_2).abs() < 0.05);
        for w in r.poses().windows(2) {
            assert!((w[1][0] - w[0][0]).abs() < 0.5);
        }
        assert!(r.poses().iter().all(|p| p[3] == 0.29));
    }

    #[test]
    fn circle_heading_grows_by_two_pi_per_lap() {
        let r = Reference::build(&shapes::circle(), 0.35, 0.05, Heading::Tangent, 0.29, End::Loop(1), 0);
        let k = r.last_index;
        assert!((r.at(k)[0] - r.at(0)[0] - 2.0 * PI).abs() < 0.05);
    }

    #[test]
    fn stop_end_holds_the_last_point() {
        let line = Polyline { xy: vec![[0.0, 0.0], [1.0, 0.0]], z: None, heading: None };
        let r = Reference::build(&line, 0.5, 0.1, Heading::Tangent, 0.3, End::Stop, 5);
        assert_eq!(r.last_index, 20);
        let last = r.at(r.last_index);
        assert!((last[1] - 1.0).abs() < 1e-12 && last[0].abs() < 1e-12);
        assert_eq!(r.at(r.last_index + 3), last);
        assert_eq!(r.window(r.last_index + 100, 2), &[last, last, last]);
    }

    #[test]
    fn face_point_and_constant_headings() {
        let line = Polyline { xy: vec![[0.0, 0.0], [2.0, 0.0]], z: None, heading: None };
        let r = Reference::build(&line, 1.0, 0.1, Heading::FacePoint([1.0, 1.0]), 0.3, End::Stop, 0);
        assert!((r.at(0)[0] - PI / 4.0).abs() < 1e-9);
        assert!((r.at(20)[0] - 3.0 * PI / 4.0).abs() < 1e-9);
        let r = Reference::build(&line, 1.0, 0.1, Heading::Constant(-1.0), 0.3, End::Stop, 0);
        assert!(r.poses().iter().all(|p| p[0] == -1.0));
    }

    #[test]
    fn anchoring_moves_the_start_onto_the_robot() {
        let r = Reference::build(&shapes::circle(), 0.35, 0.05, Heading::Tangent, 0.29, End::Loop(1), 0);
        let q0 = State::new(0.0, 10.0, -3.0, 0.29);
        let a = r.anchored_at(&q0);
        assert!((a.at(0) - q0).norm() < 1e-9);
        // spacing preserved
        let d = crate::model::planar_distance(&a.at(10), &a.at(11));
        assert!((d - 0.0175).abs() < 1e-4);
    }
}
