//! Does a route fit the limits? The turn radius along the route and what the reference speed
//! needs there (turn rate, lateral acceleration), against `[limits]`, per heading mode: what
//! `obqac path check` prints before anyone walks out.
//!
//! The radius at a sample is that of the circle through the route's points half a window
//! ([`RADIUS_WINDOW_M`]) before and after it, on the reference as the controller builds it
//! (resampled at `speed_mps * period_s`): a vertex of a recorded route is not a zero-radius turn,
//! a corner of a rectangle is a tight one.
//!
//! What a heading mode needs at radius `r` and speed `v`: `"tangent"` turns the body with the
//! path, `omega = v / r` against `limits.velocity_max[0]`; `"constant"` keeps the body still and
//! swings the velocity through its x and y axes, `a = v^2 / r` against the smaller of
//! `limits.accel_max[1]` and `[2]`; `"face_point"` and `"file"` need both, the turn rate from the
//! reference heading.

use super::{HeadingMode, PathConfig, PathError};
use crate::model::wrap_angle;
use crate::path::reference::{End, Reference};
use crate::setup::LimitsConfig;

/// Length of route the turn radius is measured over, m.
pub const RADIUS_WINDOW_M: f64 = 0.5;

/// The most stretches over the limits a report lists (the rest are counted).
pub const MAX_STRETCHES: usize = 50;

/// A place on the route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// Reference sample index.
    pub index: usize,
    /// Distance along the route, m.
    pub s_m: f64,
    /// East, north, m.
    pub enu: [f64; 2],
}

/// One requirement of the route and its limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Need {
    /// What is needed, in words ("turn rate", "lateral acceleration").
    pub what: &'static str,
    /// The limit's key.
    pub key: &'static str,
    /// Unit of `needed` and `limit`.
    pub unit: &'static str,
    /// The largest value needed along the route.
    pub needed: f64,
    /// The limit.
    pub limit: f64,
    /// Where the largest value is needed.
    pub at: Place,
}

/// A stretch of route where a requirement exceeds its limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    /// The requirement ([`Need::what`]).
    pub what: &'static str,
    /// Start and end along the route, m.
    pub from_m: f64,
    /// End along the route, m.
    pub to_m: f64,
    /// The largest value needed in it, and where.
    pub worst: f64,
    /// The limit.
    pub limit: f64,
    /// Where the largest value is needed.
    pub at: Place,
}

/// The route's figures and whether it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteFit {
    /// Vertices of the route (after any transform).
    pub points: usize,
    /// Samples of one pass of the reference.
    pub samples: usize,
    /// Length, m.
    pub length_m: f64,
    /// First point = last point.
    pub closed: bool,
    /// One pass at `speed_mps`, s.
    pub lap_time_s: f64,
    /// Bounding box `[min east, min north, max east, max north]`, m.
    pub bbox_enu: [f64; 4],
    /// The farthest point from the datum (the ENU origin), m, and where.
    pub farthest: (f64, Place),
    /// The smallest turn radius (infinite on a straight route), m, and where.
    pub min_turn_radius: (f64, Place),
    /// The requirements of the heading mode, each at its worst place.
    pub needs: Vec<Need>,
    /// Stretches over a limit, in route order (at most [`MAX_STRETCHES`]).
    pub over: Vec<Stretch>,
    /// Stretches over a limit beyond those listed.
    pub more_over: usize,
}

impl RouteFit {
    /// True when no requirement exceeds its limit.
    pub fn fits(&self) -> bool {
        self.over.is_empty()
    }
}

/// One requirement as it is evaluated: its words, its limit, and what sample `i` needs.
struct Check<'a> {
    what: &'static str,
    key: &'static str,
    unit: &'static str,
    limit: f64,
    need: Box<dyn Fn(usize) -> f64 + 'a>,
}

impl<'a> Check<'a> {
    fn turn_rate(limit: f64, need: Box<dyn Fn(usize) -> f64 + 'a>) -> Self {
        Self { what: "turn rate", key: "limits.velocity_max[0]", unit: "rad/s", limit, need }
    }
}

/// The figures of `path` at period `ts` against `limits`.
pub fn route_fit(path: &PathConfig, limits: &LimitsConfig, ts: f64) -> Result<RouteFit, PathError> {
    let line = path.polyline()?;
    path.check_size(line.length(), ts, 0)?;
    let r = Reference::build(&line, path.speed_mps, ts, path.reference_heading(), path.z_m, End::Stop, 0);
    let poses = r.poses();
    let closed = line.is_closed();
    let spacing = path.speed_mps * ts;
    let place = |i: usize| Place { index: i, s_m: i as f64 * spacing, enu: [poses[i][1], poses[i][2]] };
    let n = poses.len();
    // Closed routes wrap (their last sample is their first); open ones stop at their ends.
    let lap = if closed { n.saturating_sub(1).max(1) } else { n };
    let half = ((RADIUS_WINDOW_M / 2.0 / spacing).round() as usize).clamp(1, lap.max(2) / 2);
    let at = |i: isize| -> usize {
        if closed { i.rem_euclid(lap as isize) as usize } else { i.clamp(0, n as isize - 1) as usize }
    };
    let radius = |i: usize| {
        let (a, b, c) = (at(i as isize - half as isize), i, at((i + half) as isize));
        circumradius(xy(poses, a), xy(poses, b), xy(poses, c))
    };
    let turn_rate = |i: usize| {
        let (a, c) = (at(i as isize - half as isize), at((i + half) as isize));
        let steps = if closed { 2 * half } else { c - a };
        if steps == 0 { 0.0 } else { wrap_angle(poses[c][0] - poses[a][0]).abs() / (steps as f64 * ts) }
    };
    let v = path.speed_mps;
    let omega_max = limits.velocity_max[0];
    let lateral = || Check {
        what: "lateral acceleration",
        key: "limits.accel_max[1], [2]",
        unit: "m/s^2",
        limit: limits.accel_max[1].min(limits.accel_max[2]),
        need: Box::new(move |i| v * v / radius(i)),
    };
    let checks = match path.heading {
        HeadingMode::Tangent => vec![Check::turn_rate(omega_max, Box::new(move |i| v / radius(i)))],
        HeadingMode::Constant => vec![lateral()],
        HeadingMode::FacePoint | HeadingMode::File => {
            vec![Check::turn_rate(omega_max, Box::new(turn_rate)), lateral()]
        }
    };
    let mut needs = Vec::new();
    let mut over = Vec::new();
    let mut more_over = 0;
    for Check { what, key, unit, limit, need } in &checks {
        let mut worst = (0.0_f64, 0usize);
        let mut open: Option<Stretch> = None;
        for i in 0..lap {
            let x = need(i);
            if x > worst.0 {
                worst = (x, i);
            }
            match (&mut open, x > *limit) {
                (None, true) => {
                    open = Some(Stretch {
                        what,
                        from_m: place(i).s_m,
                        to_m: place(i).s_m,
                        worst: x,
                        limit: *limit,
                        at: place(i),
                    })
                }
                (Some(st), true) => {
                    st.to_m = place(i).s_m;
                    if x > st.worst {
                        (st.worst, st.at) = (x, place(i));
                    }
                }
                (Some(_), false) => push_stretch(&mut over, &mut more_over, open.take()),
                (None, false) => {}
            }
        }
        push_stretch(&mut over, &mut more_over, open.take());
        needs.push(Need { what, key, unit, needed: worst.0, limit: *limit, at: place(worst.1) });
    }
    over.sort_by(|a, b| a.from_m.total_cmp(&b.from_m));
    let mut min_r = (f64::INFINITY, place(0));
    let mut farthest = (0.0, place(0));
    let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for i in 0..lap {
        let r = radius(i);
        if r < min_r.0 {
            min_r = (r, place(i));
        }
        let [e, nn] = xy(poses, i);
        let d = e.hypot(nn);
        if d > farthest.0 {
            farthest = (d, place(i));
        }
        bbox = [bbox[0].min(e), bbox[1].min(nn), bbox[2].max(e), bbox[3].max(nn)];
    }
    Ok(RouteFit {
        points: line.xy.len(),
        samples: lap,
        length_m: line.length(),
        closed,
        lap_time_s: line.length() / v,
        bbox_enu: bbox,
        farthest,
        min_turn_radius: min_r,
        needs,
        over,
        more_over,
    })
}

fn push_stretch(over: &mut Vec<Stretch>, more: &mut usize, s: Option<Stretch>) {
    if let Some(s) = s {
        if over.len() < MAX_STRETCHES { over.push(s) } else { *more += 1 }
    }
}

fn xy(poses: &[crate::model::State], i: usize) -> [f64; 2] {
    [poses[i][1], poses[i][2]]
}

/// Radius of the circle through three points (infinite when they are on a line or coincide).
pub fn circumradius(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if cross.abs() < 1e-12 {
        return f64::INFINITY;
    }
    d(a, b) * d(b, c) * d(c, a) / (2.0 * cross.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::PathKind;

    #[test]
    fn the_circumradius_of_three_points_on_a_circle_is_its_radius() {
        let on = |t: f64| [3.0 * t.cos(), 3.0 * t.sin()];
        assert!((circumradius(on(0.1), on(0.7), on(2.0)) - 3.0).abs() < 1e-9);
        assert!(circumradius([0.0, 0.0], [1.0, 1.0], [2.0, 2.0]).is_infinite());
    }

    #[test]
    fn the_circle_fits_and_its_radius_is_measured() {
        let path = PathConfig { kind: PathKind::Circle, ..PathConfig::default() };
        let f = route_fit(&path, &LimitsConfig::default(), 0.05).unwrap();
        assert!((f.min_turn_radius.0 - 2.0).abs() < 0.01, "{:?}", f.min_turn_radius);
        assert!(f.closed && f.fits(), "{f:?}");
        let omega = &f.needs[0];
        assert!((omega.needed - 0.35 / 2.0).abs() < 0.01, "{omega:?}");
        assert!((f.lap_time_s - 2.0 * std::f64::consts::PI * 2.0 / 0.35).abs() < 0.05);
    }

    #[test]
    fn a_small_fast_circle_does_not_fit_and_the_stretch_is_named() {
        // r = 0.2 m at 0.45 m/s: 2.25 rad/s > pi/2; held at constant heading: 1.0 m/s^2 > 0.25.
        let path =
            PathConfig { kind: PathKind::Circle, scale: 0.1, speed_mps: 0.45, ..PathConfig::default() };
        let f = route_fit(&path, &LimitsConfig::default(), 0.05).unwrap();
        assert!(!f.fits() && f.over.len() == 1 && f.over[0].what == "turn rate", "{:?}", f.over);
        let path = PathConfig { heading: HeadingMode::Constant, ..path };
        let f = route_fit(&path, &LimitsConfig::default(), 0.05).unwrap();
        assert!(!f.fits() && f.over[0].what == "lateral acceleration", "{:?}", f.over);
        assert!((f.over[0].worst - 0.45 * 0.45 / 0.2).abs() < 0.05, "{:?}", f.over[0]);
    }

    #[test]
    fn a_straight_line_has_no_turn() {
        let path = PathConfig { kind: PathKind::Line, ..PathConfig::default() };
        let f = route_fit(&path, &LimitsConfig::default(), 0.05).unwrap();
        assert!(f.min_turn_radius.0.is_infinite() && f.fits() && !f.closed);
        assert!((f.farthest.0 - 100.0).abs() < 0.05 && (f.length_m - 100.0).abs() < 1e-6);
    }
}
