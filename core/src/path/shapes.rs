//! The built-in paths, as dense polylines, with the authors' sizes (their `gen_path`).

use std::f64::consts::{PI, TAU};

/// Samples per built-in curve; dense enough that chord and arc length agree to ~1e-8 relative.
const DENSE_SAMPLES: usize = 20_000;

/// A polyline in the plane with optional per-vertex height and heading (from CSV files).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Polyline {
    /// Vertices `(x, y)`, metres.
    pub xy: Vec<[f64; 2]>,
    /// Height per vertex, when the source gave one.
    pub z: Option<Vec<f64>>,
    /// Heading per vertex, when the source gave one.
    pub heading: Option<Vec<f64>>,
}

impl Polyline {
    fn from_fn(n: usize, f: impl Fn(f64) -> [f64; 2]) -> Self {
        let xy = (0..=n).map(|i| f(TAU * i as f64 / n as f64)).collect();
        Self { xy, z: None, heading: None }
    }

    /// Length along the vertices, m.
    pub fn length(&self) -> f64 {
        self.xy.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
    }

    /// True when the first and last vertices coincide (within 1 cm), so the path can be looped.
    pub fn is_closed(&self) -> bool {
        match (self.xy.first(), self.xy.last()) {
            (Some(a), Some(b)) if self.xy.len() > 2 => {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() < 0.01
            }
            _ => false,
        }
    }

    /// Scales about the origin, rotates by `rotation` and then translates by `offset`.
    pub fn transform(&mut self, scale: f64, rotation: f64, offset: [f64; 2]) {
        let (s, c) = rotation.sin_cos();
        for p in &mut self.xy {
            let (x, y) = (p[0] * scale, p[1] * scale);
            *p = [c * x - s * y + offset[0], s * x + c * y + offset[1]];
        }
        if let Some(h) = &mut self.heading {
            h.iter_mut().for_each(|a| *a += rotation);
        }
    }
}

/// Lemniscate of eq. 21 (the authors' `infinity`, a = 1.75, c = 4): about 20.07 m long, starting
/// at (2.475, 0) heading north, centred at the origin.
pub fn lemniscate() -> Polyline {
    let (a, c) = (1.75_f64, 4.0_f64);
    Polyline::from_fn(DENSE_SAMPLES, |t| {
        let d = t.sin().powi(2) + 1.0;
        [a * 2f64.sqrt() * t.cos() / d, c * 2f64.sqrt() * t.cos() * t.sin() / d]
    })
}

/// Circle of radius 2 m about the origin, counter-clockwise from (2, 0).
pub fn circle() -> Polyline {
    Polyline::from_fn(DENSE_SAMPLES, |t| [2.0 * t.cos(), 2.0 * t.sin()])
}

/// Axis-aligned 5 m x 4 m rectangle about the origin, clockwise from the north-east corner
/// (the authors' `rectangular`).
pub fn rectangle() -> Polyline {
    let (w, h) = (2.5, 2.0);
    let xy = vec![[w, h], [w, -h], [-w, -h], [-w, h], [w, h]];
    Polyline { xy, z: None, heading: None }
}

/// Straight line of 100 m from the origin towards +x (the authors' `rect`).
pub fn line() -> Polyline {
    Polyline { xy: vec![[0.0, 0.0], [100.0, 0.0]], z: None, heading: None }
}

/// Heading of the lemniscate at its start, for documentation and tests.
pub const LEMNISCATE_START_HEADING: f64 = PI / 2.0;
