//! A geofence in the local ENU frame: one simple polygon (no holes) with a safety margin, indexed
//! at build time so that the per-cycle question "is this point inside the fence and at least the
//! margin away from every edge?" costs a few microseconds at [`super::MAX_POLYGON_VERTICES`].
//!
//! Two indexes are built once, off the real-time thread:
//! - y-slabs: the fence's y-range cut into rows, each listing the edges whose y-range overlaps
//!   it. The crossing-number test only walks the edges of the point's row.
//! - a uniform grid over the bounding box grown by the margin: each cell lists the edges that
//!   pass within the margin of it, so the distance test only walks the point's cell.
//!
//! Both are flat arrays (offsets + edge indices). [`Fence::clear`], [`Fence::contains`] and
//! [`Fence::near_edge`] never allocate.

/// Why a polygon cannot be a fence.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FenceError {
    /// Fewer than three vertices.
    #[error("a fence needs at least 3 vertices, found {0}")]
    TooFewVertices(usize),
    /// More than the vertex limit.
    #[error("a fence may have at most {limit} vertices, found {found}")]
    TooManyVertices {
        /// Vertices given.
        found: usize,
        /// [`super::MAX_POLYGON_VERTICES`].
        limit: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("vertex {0} is not finite")]
    NotFinite(usize),
    /// Two non-adjacent edges cross or touch (or two adjacent ones overlap).
    #[error("the polygon intersects itself: edge {a} (from vertex {a}) and edge {b} (from vertex {b})")]
    SelfIntersecting {
        /// First edge (its start vertex).
        a: usize,
        /// Second edge (its start vertex).
        b: usize,
    },
    /// The margin is negative or not finite.
    #[error("the margin {0} m must be a finite number >= 0")]
    BadMargin(f64),
    /// The polygon has no area.
    #[error("the polygon has no area")]
    Degenerate,
}

/// An indexed fence (see the module's doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Fence {
    verts: Vec<[f64; 2]>,
    margin: f64,
    /// Bounding box of the vertices: min x, min y, max x, max y.
    bbox: [f64; 4],
    slab_y0: f64,
    slab_h: f64,
    slab_start: Vec<u32>,
    slab_edges: Vec<u32>,
    /// Grid origin (the bounding box grown by the margin), cell size and dimensions.
    grid_x0: f64,
    grid_y0: f64,
    cell_w: f64,
    cell_h: f64,
    nx: usize,
    ny: usize,
    cell_start: Vec<u32>,
    cell_edges: Vec<u32>,
}

fn edge(v: &[[f64; 2]], i: usize) -> ([f64; 2], [f64; 2]) {
    (v[i], v[(i + 1) % v.len()])
}

/// Squared distance from `p` to the segment `a`-`b`.
fn dist2_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    ex * ex + ey * ey
}

/// The segment `a`-`b` meets the rectangle `[x0, x1] x [y0, y1]` (Liang-Barsky clipping).
fn segment_meets_rect(a: [f64; 2], b: [f64; 2], x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [(-dx, a[0] - x0), (dx, x1 - a[0]), (-dy, a[1] - y0), (dy, y1 - a[1])] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    p[0] >= a[0].min(b[0]) && p[0] <= a[0].max(b[0]) && p[1] >= a[1].min(b[1]) && p[1] <= a[1].max(b[1])
}

/// The closed segments `p1`-`p2` and `p3`-`p4` share a point.
fn segments_meet(p1: [f64; 2], p2: [f64; 2], p3: [f64; 2], p4: [f64; 2]) -> bool {
    let (d1, d2) = (orient(p3, p4, p1), orient(p3, p4, p2));
    let (d3, d4) = (orient(p1, p2, p3), orient(p1, p2, p4));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(p3, p4, p1))
        || (d2 == 0.0 && on_segment(p3, p4, p2))
        || (d3 == 0.0 && on_segment(p1, p2, p3))
        || (d4 == 0.0 && on_segment(p1, p2, p4))
}

/// Flattens per-bucket lists into offsets + entries.
fn flatten(buckets: Vec<Vec<u32>>) -> (Vec<u32>, Vec<u32>) {
    let mut start = Vec::with_capacity(buckets.len() + 1);
    let mut all = Vec::with_capacity(buckets.iter().map(Vec::len).sum());
    for b in buckets {
        start.push(all.len() as u32);
        all.extend(b);
    }
    start.push(all.len() as u32);
    (start, all)
}

impl Fence {
    /// Builds the fence from its vertices (east, north, m; a closing repeat of the first vertex is
    /// dropped) and the margin, m. Refuses fewer than 3 or more than
    /// [`super::MAX_POLYGON_VERTICES`] vertices, non-finite values and self-intersections.
    pub fn new(vertices: &[[f64; 2]], margin_m: f64) -> Result<Self, FenceError> {
        let mut verts = vertices.to_vec();
        if verts.len() >= 2 && verts.first() == verts.last() {
            verts.pop();
        }
        if verts.len() < 3 {
            return Err(FenceError::TooFewVertices(verts.len()));
        }
        if verts.len() > super::MAX_POLYGON_VERTICES {
            return Err(FenceError::TooManyVertices {
                found: verts.len(),
                limit: super::MAX_POLYGON_VERTICES,
            });
        }
        if let Some(i) = verts.iter().position(|v| !v[0].is_finite() || !v[1].is_finite()) {
            return Err(FenceError::NotFinite(i));
        }
        if !margin_m.is_finite() || margin_m < 0.0 {
            return Err(FenceError::BadMargin(margin_m));
        }
        let n = verts.len();
        let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for v in &verts {
            bbox = [bbox[0].min(v[0]), bbox[1].min(v[1]), bbox[2].max(v[0]), bbox[3].max(v[1])];
        }
        let area2: f64 = (0..n)
            .map(|i| {
                let (a, b) = edge(&verts, i);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        if bbox[2] <= bbox[0] || bbox[3] <= bbox[1] {
            return Err(FenceError::Degenerate);
        }
        // y-slabs: about two edges' worth of rows per sqrt(n), at most 4096 rows.
        let rows = ((n as f64).sqrt() * 4.0).ceil().clamp(1.0, 4096.0) as usize;
        let slab_h = (bbox[3] - bbox[1]) / rows as f64;
        let mut slabs = vec![Vec::new(); rows];
        let row_of = |y: f64| (((y - bbox[1]) / slab_h).floor().max(0.0) as usize).min(rows - 1);
        for i in 0..n {
            let (a, b) = edge(&verts, i);
            for slab in &mut slabs[row_of(a[1].min(b[1]))..=row_of(a[1].max(b[1]))] {
                slab.push(i as u32);
            }
        }
        // The grid over the box grown by the margin: about one edge per cell, at most 256 x 256.
        let (gx0, gy0) = (bbox[0] - margin_m, bbox[1] - margin_m);
        let (w, h) = (bbox[2] - bbox[0] + 2.0 * margin_m, bbox[3] - bbox[1] + 2.0 * margin_m);
        let side = (w * h / n as f64).sqrt();
        let nx = (w / side).ceil().clamp(1.0, 256.0) as usize;
        let ny = (h / side).ceil().clamp(1.0, 256.0) as usize;
        let (cell_w, cell_h) = (w / nx as f64, h / ny as f64);
        let mut cells = vec![Vec::new(); nx * ny];
        let col = |x: f64| (((x - gx0) / cell_w).floor().max(0.0) as usize).min(nx - 1);
        let row = |y: f64| (((y - gy0) / cell_h).floor().max(0.0) as usize).min(ny - 1);
        for i in 0..n {
            let (a, b) = edge(&verts, i);
            let (c0, c1) = (col(a[0].min(b[0]) - margin_m), col(a[0].max(b[0]) + margin_m));
            let (r0, r1) = (row(a[1].min(b[1]) - margin_m), row(a[1].max(b[1]) + margin_m));
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let x0 = gx0 + c as f64 * cell_w - margin_m;
                    let y0 = gy0 + r as f64 * cell_h - margin_m;
                    let (x1, y1) = (x0 + cell_w + 2.0 * margin_m, y0 + cell_h + 2.0 * margin_m);
                    if segment_meets_rect(a, b, x0, y0, x1, y1) {
                        cells[r * nx + c].push(i as u32);
                    }
                }
            }
        }
        check_simple(&verts, &cells)?;
        if area2 == 0.0 {
            return Err(FenceError::Degenerate);
        }
        let (slab_start, slab_edges) = flatten(slabs);
        let (cell_start, cell_edges) = flatten(cells);
        Ok(Self {
            verts,
            margin: margin_m,
            bbox,
            slab_y0: bbox[1],
            slab_h,
            slab_start,
            slab_edges,
            grid_x0: gx0,
            grid_y0: gy0,
            cell_w,
            cell_h,
            nx,
            ny,
            cell_start,
            cell_edges,
        })
    }

    /// The vertices (no closing repeat).
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.verts
    }

    /// The margin, m.
    pub fn margin_m(&self) -> f64 {
        self.margin
    }

    /// The point is inside the polygon (crossing number; a point exactly on an edge may go either
    /// way).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        if !(p[0] >= self.bbox[0] && p[0] <= self.bbox[2] && p[1] >= self.bbox[1] && p[1] <= self.bbox[3]) {
            return false;
        }
        let rows = self.slab_start.len() - 1;
        let r = (((p[1] - self.slab_y0) / self.slab_h).floor().max(0.0) as usize).min(rows - 1);
        let (s, e) = (self.slab_start[r] as usize, self.slab_start[r + 1] as usize);
        let mut inside = false;
        for &i in &self.slab_edges[s..e] {
            let (a, b) = edge(&self.verts, i as usize);
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Some edge is within the margin of the point (always false with a zero margin, except on
    /// an edge).
    pub fn near_edge(&self, p: [f64; 2]) -> bool {
        let (fx, fy) = ((p[0] - self.grid_x0) / self.cell_w, (p[1] - self.grid_y0) / self.cell_h);
        if !(fx >= 0.0 && fy >= 0.0) || fx >= self.nx as f64 || fy >= self.ny as f64 {
            return false;
        }
        let c = (fy as usize).min(self.ny - 1) * self.nx + (fx as usize).min(self.nx - 1);
        let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
        let m2 = self.margin * self.margin;
        self.cell_edges[s..e].iter().any(|&i| {
            let (a, b) = edge(&self.verts, i as usize);
            dist2_to_segment(p, a, b) <= m2
        })
    }

    /// The point is inside the fence and farther than the margin from every edge: where the robot
    /// may be.
    pub fn clear(&self, p: [f64; 2]) -> bool {
        p[0].is_finite() && p[1].is_finite() && self.contains(p) && !self.near_edge(p)
    }
}

/// Refuses crossing or touching non-adjacent edges, and adjacent edges that fold back on each
/// other; only pairs sharing a grid cell can meet.
fn check_simple(v: &[[f64; 2]], cells: &[Vec<u32>]) -> Result<(), FenceError> {
    let n = v.len();
    for cell in cells {
        for (k, &i) in cell.iter().enumerate() {
            for &j in &cell[k + 1..] {
                let (i, j) = (i.min(j) as usize, i.max(j) as usize);
                let (a, b) = edge(v, i);
                let (c, d) = edge(v, j);
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let meet = if adjacent {
                    // Adjacent edges share one vertex; they must not overlap beyond it.
                    let (shared, far_i, far_j) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                    orient(far_i, shared, far_j) == 0.0
                        && (far_j[0] - shared[0]) * (far_i[0] - shared[0])
                            + (far_j[1] - shared[1]) * (far_i[1] - shared[1])
                            > 0.0
                } else {
                    segments_meet(a, b, c, d)
                };
                if meet {
                    return Err(FenceError::SelfIntersecting { a: i, b: j });
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Fence {
        Fence::new(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]], 0.5).unwrap()
    }

    #[test]
    fn a_square_holds_points_inside_and_the_margin_is_a_band_inside_the_edge() {
        let f = square();
        assert!(f.contains([5.0, 5.0]) && f.clear([5.0, 5.0]));
        assert!(f.contains([0.3, 5.0]) && !f.clear([0.3, 5.0]), "within the margin");
        assert!(f.clear([0.6, 5.0]));
        assert!(!f.contains([-0.3, 5.0]) && !f.clear([-0.3, 5.0]));
        assert!(!f.clear([50.0, 50.0]) && !f.clear([f64::NAN, 1.0]));
        assert!(!f.clear([9.7, 9.7]));
    }

    #[test]
    fn a_concave_fence_excludes_its_notch() {
        // a U shape: the notch x in (4, 6), y > 2 is outside
        let u = [
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [6.0, 10.0],
            [6.0, 2.0],
            [4.0, 2.0],
            [4.0, 10.0],
            [0.0, 10.0],
        ];
        let f = Fence::new(&u, 0.25).unwrap();
        assert!(!f.contains([5.0, 6.0]));
        assert!(f.clear([2.0, 6.0]) && f.clear([8.0, 6.0]) && f.clear([5.0, 1.0]));
        assert!(!f.clear([5.0, 1.9]), "near the notch's floor");
    }

    #[test]
    fn bad_polygons_are_refused() {
        let bow = [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]];
        assert!(matches!(Fence::new(&bow, 0.5), Err(FenceError::SelfIntersecting { .. })));
        assert_eq!(Fence::new(&[[0.0, 0.0], [1.0, 0.0]], 0.5), Err(FenceError::TooFewVertices(2)));
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]];
        assert!(Fence::new(&line, 0.5).is_err());
        assert_eq!(
            Fence::new(&[[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]], 0.5),
            Err(FenceError::NotFinite(1))
        );
        assert_eq!(Fence::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], -1.0), Err(FenceError::BadMargin(-1.0)));
        let too_many: Vec<[f64; 2]> = (0..10_001)
            .map(|i| {
                let a = i as f64 / 10_001.0 * std::f64::consts::TAU;
                [a.cos(), a.sin()]
            })
            .collect();
        assert!(matches!(Fence::new(&too_many, 0.0), Err(FenceError::TooManyVertices { found: 10_001, .. })));
    }

    #[test]
    fn a_closing_repeat_is_dropped() {
        let f = Fence::new(&[[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [0.0, 0.0]], 0.1).unwrap();
        assert_eq!(f.vertices().len(), 3);
        assert!(f.clear([1.0, 1.0]));
    }

    #[test]
    fn ten_thousand_vertices_agree_with_a_brute_force_test() {
        let n = 10_000;
        let star: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                let r = if i % 2 == 0 { 100.0 } else { 95.0 };
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let f = Fence::new(&star, 0.5).unwrap();
        let mut rng = 12345_u64;
        let mut next = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 220.0 - 110.0
        };
        for _ in 0..2000 {
            let p = [next(), next()];
            let mut inside = false;
            let mut near = false;
            for i in 0..n {
                let (a, b) = edge(&star, i);
                if (a[1] > p[1]) != (b[1] > p[1])
                    && p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
                {
                    inside = !inside;
                }
                near |= dist2_to_segment(p, a, b) <= 0.25;
            }
            assert_eq!((f.contains(p), f.near_edge(p)), (inside, near), "{p:?}");
        }
    }

    /// A random simple polygon: star-shaped about the origin (sorted distinct angles, random
    /// radii), 3 to 60 vertices.
    fn star_polygon() -> impl proptest::strategy::Strategy<Value = Vec<[f64; 2]>> {
        use proptest::prelude::*;
        proptest::collection::vec((0.0..1.0f64, 1.0..50.0f64), 3..60).prop_filter_map(
            "distinct angles",
            |mut v| {
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                v.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-3);
                (v.len() >= 3).then(|| {
                    v.iter()
                        .map(|(a, r)| {
                            let t = a * std::f64::consts::TAU;
                            [r * t.cos(), r * t.sin()]
                        })
                        .collect()
                })
            },
        )
    }

    proptest::proptest! {
        /// The crossing-number test over the y-slabs agrees with the `geo` crate's on random
        /// simple polygons and points (points within 1e-6 m of an edge are skipped: on the
        /// boundary either answer is right).
        #[test]
        fn point_in_polygon_agrees_with_the_geo_crate(
            poly in star_polygon(),
            points in proptest::collection::vec((-60.0..60.0f64, -60.0..60.0f64), 50),
        ) {
            use geo::Contains;
            let Ok(f) = Fence::new(&poly, 0.0) else { return Ok(()) };
            let ring: Vec<geo::Coord<f64>> = poly.iter().map(|p| geo::coord! { x: p[0], y: p[1] }).collect();
            let g = geo::Polygon::new(geo::LineString::new(ring), vec![]);
            for (x, y) in points {
                let near = (0..poly.len()).any(|i| {
                    let (a, b) = edge(&poly, i);
                    dist2_to_segment([x, y], a, b) < 1e-12
                });
                if !near {
                    proptest::prop_assert_eq!(f.contains([x, y]), g.contains(&geo::Point::new(x, y)), "({}, {})", x, y);
                }
            }
        }
    }
}

/// `[geofence]`: where the robot may go. No `file` and no `polygon_enu`: no fence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeofenceConfig {
    /// A GeoJSON Polygon (alone, in a Feature, or the one of a FeatureCollection), lat/lon,
    /// converted about the site datum. No holes.
    pub file: Option<String>,
    /// The polygon in the ENU frame, `[[east, north], ...]`, m.
    pub polygon_enu: Option<Vec<[f64; 2]>>,
    /// The robot holds when it comes this close to the fence from inside, m.
    pub margin_m: f64,
}

impl Default for GeofenceConfig {
    fn default() -> Self {
        Self { file: None, polygon_enu: None, margin_m: 0.5 }
    }
}

impl crate::config::Validate for GeofenceConfig {
    fn validate(&self) -> Result<(), crate::config::ConfigError> {
        GEOFENCE_KEYS.number("margin_m", self.margin_m)?;
        if self.file.is_some() && self.polygon_enu.is_some() {
            return Err(crate::config::ConfigError::invalid(
                "geofence.polygon_enu",
                "(set)",
                "give either geofence.file or geofence.polygon_enu, not both",
            ));
        }
        if let Some(p) = &self.polygon_enu {
            if p.len() > super::MAX_POLYGON_VERTICES {
                return Err(GEOFENCE_KEYS.broken("polygon_enu", format!("{} vertices", p.len())));
            }
            if let Some(i) = p.iter().position(|v| !v.iter().all(|x| x.is_finite() && x.abs() <= 1e7)) {
                return Err(crate::config::ConfigError::invalid(
                    format!("geofence.polygon_enu[{i}]"),
                    format!("{:?}", p[i]),
                    "must be [east, north] in metres, each finite and within +-1e7",
                ));
            }
        }
        Ok(())
    }
}

/// The declared keys of `[geofence]`.
pub const GEOFENCE_KEYS: crate::config::schema::Keys = {
    use crate::config::schema::{Allowed, Apply, Keys, key};
    Keys {
        section: "geofence",
        keys: &[
            key(
                "file",
                None,
                Allowed::Rule(
                    "a path to a GeoJSON Polygon (lat/lon, no holes, at most 10000 vertices, not self-intersecting)",
                ),
                Apply::Reload,
                "The fence as a GeoJSON Polygon (alone, in a Feature, or the one of a FeatureCollection), converted about the site datum (absent: no fence file)",
            ),
            key(
                "polygon_enu",
                None,
                Allowed::Rule("[[east, north], ...] in metres: 3 to 10000 vertices, not self-intersecting"),
                Apply::Reload,
                "The fence in the ENU frame, m (absent: no fence unless file is set; no fence at all: the check is off)",
            ),
            key(
                "margin_m",
                Some("0.5"),
                Allowed::closed(0.0, 100.0),
                Apply::Reload,
                "The robot holds (cause \"geofence\") when it comes this close to the fence from inside, or is outside, m",
            ),
        ],
    }
};

/// The fence of `[geofence]` (None when none is configured), converted about `datum`.
pub fn from_config(
    file: &crate::config::ConfigFile,
    datum: &super::Datum,
) -> Result<Option<Fence>, crate::config::ConfigError> {
    use crate::config::ConfigError;
    let cfg: GeofenceConfig = file.section("geofence")?;
    let (key, vertices) = match (&cfg.file, &cfg.polygon_enu) {
        (Some(path), None) => {
            let poly = super::load_polygon(std::path::Path::new(path))
                .map_err(|e| ConfigError::invalid("geofence.file", path, e.to_string()))?;
            if !poly.holes.is_empty() {
                return Err(ConfigError::invalid(
                    "geofence.file",
                    path,
                    format!(
                        "the polygon has {} hole(s); a fence with holes is not supported",
                        poly.holes.len()
                    ),
                ));
            }
            ("geofence.file", poly.to_enu(datum).0)
        }
        (None, Some(v)) => ("geofence.polygon_enu", v.clone()),
        _ => return Ok(None),
    };
    Fence::new(&vertices, cfg.margin_m)
        .map(Some)
        .map_err(|e| ConfigError::invalid(key, "(the fence)", e.to_string()))
}
