//! Teach and repeat: a route from the positions of a walk (`obqac path record`,
//! `obqac path from-recording`).
//!
//! RTK noise (a centimetre) and a wobbly walk must not become heading noise, and a robot standing
//! still must not pile up points. Positions closer than [`MIN_STEP_M`] (5 cm) to the last kept
//! one are dropped (the walk's last position is kept); each remaining position is replaced by the mean of the positions within half a
//! spacing of it along the walk (a window symmetric about it, so the ends are kept); then a point
//! is kept every `spacing` metres along the smoothed walk. On an arc of radius `r` the mean pulls
//! the route inward by about `spacing^2 / (24 r)` (1.3 mm for 0.25 m on a 2 m circle); a right
//! angle is rounded off: the route passes inside the corner by a third to half a spacing (the
//! mean, then the chord between two kept points across it: 9 cm at the default 0.25 m, 4.6 cm
//! at 0.1 m). A walk that
//! ends within `2 x spacing` of its start is closed (its first point repeated at the end), so the
//! route can be looped.

/// Positions closer than this to the previous kept one are dropped, m: RTK noise is about a
/// centimetre, so a robot standing still moves by less than this.
pub const MIN_STEP_M: f64 = 0.05;

/// The smallest spacing a route is taught with, m (twice [`MIN_STEP_M`]).
pub const MIN_SPACING_M: f64 = 0.1;

/// The most positions one teaching keeps (at 50 Hz, 11 hours of walking; 32 MB).
pub const MAX_TEACH_POSITIONS: usize = 2_000_000;

/// The walk so far.
#[derive(Debug, Clone, Default)]
pub struct Teach {
    xy: Vec<[f64; 2]>,
    /// Distance walked to each position, m.
    s: Vec<f64>,
    /// The newest position, kept or not (the walk ends there).
    newest: Option<[f64; 2]>,
}

/// A taught route.
#[derive(Debug, Clone, PartialEq)]
pub struct Taught {
    /// East, north, m; the first point repeated at the end when `closed`.
    pub points: Vec<[f64; 2]>,
    /// The walk ended near its start and the route was closed.
    pub closed: bool,
}

impl Teach {
    /// An empty walk.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a position; false (and nothing added) once [`MAX_TEACH_POSITIONS`] are kept or when
    /// it is not finite.
    pub fn push(&mut self, p: [f64; 2]) -> bool {
        if !(p[0].is_finite() && p[1].is_finite()) || self.xy.len() >= MAX_TEACH_POSITIONS {
            return false;
        }
        self.newest = Some(p);
        match self.xy.last() {
            None => {
                self.xy.push(p);
                self.s.push(0.0);
            }
            Some(q) => {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d >= MIN_STEP_M {
                    let s = self.s[self.s.len() - 1] + d;
                    self.xy.push(p);
                    self.s.push(s);
                }
            }
        }
        true
    }

    /// Positions kept.
    pub fn len(&self) -> usize {
        self.xy.len()
    }

    /// True before the first position.
    pub fn is_empty(&self) -> bool {
        self.xy.is_empty()
    }

    /// Distance walked, m.
    pub fn length_m(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }

    /// The route, a point every `spacing` metres (at least [`MIN_SPACING_M`]; see the module's
    /// doc); empty when the walk is shorter than one spacing.
    pub fn route(&self, spacing: f64) -> Taught {
        let spacing = spacing.max(MIN_SPACING_M);
        let mut walk = self.clone();
        if let (Some(p), Some(q)) = (self.newest, self.xy.last().copied())
            && p != q
        {
            walk.xy.push(p);
            walk.s.push(self.length_m() + (p[0] - q[0]).hypot(p[1] - q[1]));
        }
        let open = Taught { points: vec![], closed: false };
        if walk.xy.len() < 2 || walk.length_m() < spacing {
            return open;
        }
        let smooth = walk.smoothed(spacing / 2.0);
        let mut points = vec![smooth[0]];
        let mut since = 0.0;
        for w in smooth.windows(2) {
            since += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if since >= spacing {
                points.push(w[1]);
                since = 0.0;
            }
        }
        let last = smooth[smooth.len() - 1];
        if since >= spacing / 2.0 {
            points.push(last);
        } else if points.len() > 1 {
            // Too close to the last kept point: the end replaces it, so the route ends where the walk did.
            *points.last_mut().expect("not empty") = last;
        }
        let (first, end) = (points[0], points[points.len() - 1]);
        let closed = points.len() > 3
            && (end[0] - first[0]).hypot(end[1] - first[1]) <= 2.0 * spacing
            && walk.length_m() > 4.0 * spacing;
        if closed {
            points.push(first);
        }
        Taught { points, closed }
    }

    /// Each position replaced by the mean of those within `half` metres of walk on both sides
    /// (the window shrinks symmetrically near the ends).
    fn smoothed(&self, half: f64) -> Vec<[f64; 2]> {
        let n = self.xy.len();
        let total = self.length_m();
        // Prefix sums make each mean O(1); the window bounds only move forward.
        let mut sum = vec![[0.0_f64; 2]; n + 1];
        for i in 0..n {
            sum[i + 1] = [sum[i][0] + self.xy[i][0], sum[i][1] + self.xy[i][1]];
        }
        // Both ends of the window, s_i - h and s_i + h, only grow with i: two forward pointers.
        let (mut lo, mut hi) = (0usize, 0usize);
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let h = half.min(self.s[i]).min(total - self.s[i]);
            while self.s[lo] < self.s[i] - h - 1e-12 {
                lo += 1;
            }
            hi = hi.max(i);
            while hi + 1 < n && self.s[hi + 1] <= self.s[i] + h + 1e-12 {
                hi += 1;
            }
            let k = (hi + 1 - lo) as f64;
            out.push([(sum[hi + 1][0] - sum[lo][0]) / k, (sum[hi + 1][1] - sum[lo][1]) / k]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle_walk(r: f64, step: f64, noise: f64) -> Teach {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut t = Teach::new();
        let n = (std::f64::consts::TAU * r / step) as usize;
        for i in 0..=n {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let e: [f64; 2] = [rng.gen_range(-noise..noise), rng.gen_range(-noise..noise)];
            t.push([r * a.cos() + e[0], r * a.sin() + e[1]]);
        }
        t
    }

    #[test]
    fn a_noisy_circle_walk_becomes_a_closed_route_on_the_circle() {
        let t = circle_walk(2.0, 0.0175, 0.01);
        let route = t.route(0.25);
        assert!(route.closed, "{route:?}");
        let n = route.points.len();
        assert!((45..=55).contains(&n), "{n} points for 12.6 m at 0.25 m");
        for p in &route.points {
            let off = p[0].hypot(p[1]) - 2.0;
            assert!(off.abs() < 0.01, "{p:?} is {off} m off the circle");
        }
        for w in route.points.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!(d < 0.5 + 1e-9, "gap of {d} m");
        }
    }

    #[test]
    fn standing_still_adds_nothing_and_a_short_walk_gives_no_route() {
        let mut t = Teach::new();
        for _ in 0..1000 {
            assert!(t.push([1.0, 2.0]));
        }
        assert_eq!(t.len(), 1);
        t.push([1.1, 2.0]);
        assert!(t.route(0.25).points.is_empty());
        assert!(!t.push([f64::NAN, 0.0]));
    }

    #[test]
    fn a_straight_walk_stays_open_and_keeps_its_ends() {
        let mut t = Teach::new();
        for i in 0..=1000 {
            t.push([i as f64 * 0.01, 0.0]);
        }
        let r = t.route(0.25);
        assert!(!r.closed);
        assert_eq!(r.points[0], [0.0, 0.0]);
        assert!((r.points.last().unwrap()[0] - 10.0).abs() < 1e-9, "{:?}", r.points.last());
        assert!(r.points.iter().all(|p| p[1] == 0.0));
    }

    #[test]
    fn a_right_angle_is_cut_by_at_most_half_a_spacing() {
        for spacing in [0.1, 0.25, 0.5] {
            let mut t = Teach::new();
            for i in 0..=500 {
                t.push([i as f64 * 0.01, 0.0]);
            }
            for i in 1..=500 {
                t.push([5.0, i as f64 * 0.01]);
            }
            let r = t.route(spacing);
            let cut = r
                .points
                .windows(2)
                .map(|w| segment_distance([5.0, 0.0], w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(cut <= spacing / 2.0, "spacing {spacing}: the route passes {cut} m from the corner");
            assert!(cut >= spacing / 8.0, "spacing {spacing}: {cut} m: the corner was not smoothed");
        }
    }

    fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
    }
}
