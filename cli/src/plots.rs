//! Figures like the paper's, drawn with `plotters` as PNG and SVG: the XY path against the
//! trajectory with the robot's pose every second (Fig. 7), the running metrics Pi, Xi and psi
//! (Figs. 2-4), velocity and acceleration profiles with the limits (Fig. 5), distributions over
//! Monte Carlo trials, and controller comparisons (including a Pareto plot of accuracy against
//! compute time).
//!
//! No system font is assumed: the DejaVu Sans face embedded by the `dejavu` crate is registered
//! with plotters as "sans-serif" on first use, so PNGs render the same on a bare machine.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{BoldPoints, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use obqac_core::analysis::metrics;
use obqac_core::control::Limits;
use obqac_core::model::Control;
use obqac_core::path::Reference;
use obqac_core::sim::RunResult;

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output directory could not be created.
    #[error("cannot create the plot directory {path}: {source}")]
    Dir {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// plotters rejected the embedded font (a build problem, not a user one).
    #[error("the embedded DejaVu Sans font could not be registered with plotters")]
    Font,
    /// A backend failed while drawing or writing a file.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// There was no data for a figure that needs some.
    #[error("nothing to plot: {0}")]
    Empty(&'static str),
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(e.to_string())
    }
}

const FONT: &str = "sans-serif";
const AXES: [&str; 4] = ["ω_z", "v_x", "v_y", "v_z"];
const VEL_UNITS: [&str; 4] = ["rad/s", "m/s", "m/s", "m/s"];
const ACC_UNITS: [&str; 4] = ["rad/s²", "m/s²", "m/s²", "m/s²"];
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
const OBQAC_BLUE: RGBColor = PALETTE[0];
const LQR_RED: RGBColor = PALETTE[1];
const LIMIT: RGBColor = RGBColor(90, 90, 90);
/// The paper's Fig. 5 shows accelerations over the first 150 samples only, where they differ.
const ACCEL_WINDOW: usize = 150;

fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// A figure that can be drawn on any backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

/// Writes `name.png` and `name.svg` into `dir`.
fn save(dir: &Path, name: &str, fig: &impl Figure) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Dir { path: dir.to_path_buf(), source })?;
    let (png, svg) = (dir.join(format!("{name}.png")), dir.join(format!("{name}.svg")));
    {
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    Ok(vec![png, svg])
}

/// Tick labels a side when a figure does not choose (plotters' own default).
const DEFAULT_LABELS: usize = 11;
/// Decimals tried at most before giving up on distinct labels.
const MAX_DIGITS: usize = 9;

/// How an axis writes its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Notation {
    /// Plain decimals; scientific below 0.01 or from 1e5, where decimals get long.
    Auto,
    /// Scientific: log axes span decades.
    Scientific,
    /// Nanoseconds in s, ms, µs or ns.
    Duration,
}

impl Notation {
    /// `v` with `digits` decimals (of the mantissa when scientific, of the unit for durations).
    fn write(self, v: f64, digits: usize, scientific: bool) -> String {
        match self {
            Notation::Duration => duration_label(v, digits),
            _ if scientific && v == 0.0 => "0".to_string(),
            _ if scientific => format!("{v:.digits$e}"),
            _ => format!("{v:.digits$}"),
        }
    }
}

/// The labels of one axis: `n` ticks, written with the fewest digits that tell every tick from
/// its neighbours (a fixed count of decimals repeats one label over a small range).
struct Ticks {
    n: usize,
    label: Box<dyn Fn(&f64) -> String>,
}

impl Ticks {
    /// The labels of `axis` with `n` ticks, the values plotters will label.
    fn new<R: Ranged<ValueType = f64>>(axis: &R, n: usize, notation: Notation) -> Self {
        let values = axis.key_points(BoldPoints(n));
        // Ticks a rounding error away from zero are zero.
        let gap = values.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        let snap = move |v: f64| if v.abs() <= 1e-9 * gap { 0.0 } else { v };
        let top = values.iter().map(|v| snap(*v).abs()).fold(0.0, f64::max);
        let scientific = match notation {
            Notation::Scientific => true,
            Notation::Auto => top > 0.0 && !(1e-2..1e5).contains(&top),
            Notation::Duration => false,
        };
        let write = move |v: f64, digits: usize| notation.write(snap(v), digits, scientific);
        // Durations keep one decimal at least ("1.5 µs").
        let first = if notation == Notation::Duration { 1 } else { 0 };
        let digits = (first..=MAX_DIGITS)
            .find(|&d| {
                let mut seen = std::collections::BTreeSet::new();
                values.iter().all(|v| seen.insert(write(*v, d)))
            })
            .unwrap_or(MAX_DIGITS);
        Self { n, label: Box::new(move |v| write(*v, digits)) }
    }

    /// Both axes of `chart`, each given as `(label count, notation)`.
    fn of<DB: DrawingBackend, X, Y>(
        chart: &ChartContext<'_, DB, Cartesian2d<X, Y>>,
        x: (usize, Notation),
        y: (usize, Notation),
    ) -> (Self, Self)
    where
        X: Ranged<ValueType = f64>,
        Y: Ranged<ValueType = f64>,
    {
        let spec = chart.as_coord_spec();
        (Self::new(spec.x_spec(), x.0, x.1), Self::new(spec.y_spec(), y.0, y.1))
    }
}

/// Labels both axes of `mesh` with `x` and `y`.
fn label_axes<'b, DB: DrawingBackend, X, Y>(
    mesh: &mut MeshStyle<'_, 'b, X, Y, DB>,
    (x, y): &'b (Ticks, Ticks),
) where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    mesh.x_labels(x.n).x_label_formatter(&*x.label).y_labels(y.n).y_label_formatter(&*y.label);
}

/// One line of a line panel.
struct Line {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

/// A line panel: several lines, optional symmetric limits drawn dashed.
struct Panel {
    title: String,
    x_desc: String,
    y_desc: String,
    lines: Vec<Line>,
    limit: Option<f64>,
    log_y: bool,
}

fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// `[lo, hi]` widened by 5 % (and made non-empty).
fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = hi - lo;
    let pad = if span > 0.0 { 0.05 * span } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

impl Panel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let xs = min_max(self.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0))).unwrap_or((0.0, 1.0));
        let (x0, x1) = if xs.1 > xs.0 { xs } else { (xs.0, xs.0 + 1.0) };
        let ys = self.lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
        let mut builder = ChartBuilder::on(area);
        builder.caption(&self.title, (FONT, 18)).margin(8).x_label_area_size(36).y_label_area_size(62);
        if self.log_y {
            let (lo, hi) = min_max(ys.filter(|v| *v > 0.0)).unwrap_or((1e-6, 1.0));
            let (lo, hi) = if hi > lo { (lo / 1.5, hi * 1.5) } else { (lo / 10.0, lo * 10.0) };
            let chart = builder.build_cartesian_2d(x0..x1, (lo..hi).log_scale())?;
            self.finish(chart, x0, x1)
        } else {
            let limit = self.limit.into_iter().flat_map(|l| [l, -l]);
            let (lo, hi) = padded(min_max(ys.chain(limit)).unwrap_or((0.0, 1.0)));
            let chart = builder.build_cartesian_2d(x0..x1, lo..hi)?;
            self.finish(chart, x0, x1)
        }
    }

    fn finish<'a, DB: DrawingBackend + 'a, Y>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
        x0: f64,
        x1: f64,
    ) -> Result<(), PlotError>
    where
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let y = if self.log_y { (6, Notation::Scientific) } else { (DEFAULT_LABELS, Notation::Auto) };
        let ticks = Ticks::of(&chart, (7, Notation::Auto), y);
        let mut mesh = chart.configure_mesh();
        label_axes(&mut mesh, &ticks);
        mesh.x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()?;
        if let Some(l) = self.limit {
            let dashed = |y: f64| DashedLineSeries::new([(x0, y), (x1, y)], 8, 5, LIMIT.stroke_width(2));
            chart.draw_series(dashed(-l))?;
            chart
                .draw_series(dashed(l))?
                .label("limit")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], LIMIT.stroke_width(2)));
        }
        for line in &self.lines {
            let color = line.color;
            chart
                .draw_series(LineSeries::new(line.points.iter().copied(), color.stroke_width(2)))?
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3)));
        }
        if self.lines.len() > 1 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font((FONT, 13))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .draw()?;
        }
        Ok(())
    }
}

/// A grid of panels under a title.
struct Grid {
    title: String,
    size: (u32, u32),
    shape: (usize, usize),
    panels: Vec<Panel>,
}

impl Figure for Grid {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let root = root.titled(&self.title, (FONT, 24))?;
        for (area, panel) in root.split_evenly(self.shape).iter().zip(&self.panels) {
            panel.draw(area)?;
        }
        Ok(())
    }
}

/// The commands of a log and their finite-difference accelerations `(u_k - u_{k-1}) / Ts`
/// (`u_{-1} = 0`: runs start at rest).
fn commands_and_accels(run: &RunResult, ts: f64) -> (Vec<Control>, Vec<Control>) {
    let u: Vec<Control> = run.log.iter().map(|r| Control::from(r.u)).collect();
    let mut prev = Control::zeros();
    let a = u
        .iter()
        .map(|u| {
            let a = (u - prev) / ts;
            prev = *u;
            a
        })
        .collect();
    (u, a)
}

fn axis_lines(values: &[Control], axis: usize, take: usize, label: &str, color: RGBColor) -> Line {
    let points = values.iter().take(take).enumerate().map(|(k, v)| (k as f64, v[axis])).collect();
    Line { label: label.to_string(), color, points }
}

fn velocity_panel(lines: Vec<Line>, axis: usize, limits: &Limits) -> Panel {
    Panel {
        title: format!("{} velocity", AXES[axis]),
        x_desc: "k".into(),
        y_desc: format!("{} ({})", AXES[axis], VEL_UNITS[axis]),
        lines,
        limit: Some(limits.velocity_max[axis]),
        log_y: false,
    }
}

fn accel_panel(title: String, lines: Vec<Line>, axis: usize, limits: &Limits) -> Panel {
    Panel {
        title,
        x_desc: "k".into(),
        y_desc: format!("a({}) ({})", AXES[axis], ACC_UNITS[axis]),
        lines,
        limit: Some(limits.accel_max[axis]),
        log_y: false,
    }
}

/// The XY plane: reference path, trajectory, the path's start and the robot's pose every second.
struct XyFigure<'a> {
    run: &'a RunResult,
    reference: &'a Reference,
    ts: f64,
}

impl XyFigure<'_> {
    const SIZE: (u32, u32) = (1100, 900);
    // Plot-area size in pixels, for an equal x/y scale (margins and label areas subtracted).
    const AREA: (f64, f64) = (1100.0 - 70.0 - 30.0, 900.0 - 50.0 - 50.0 - 30.0);

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let n = self.reference.last_index.min(self.reference.poses().len() - 1);
        let pts = self.reference.poses()[..=n]
            .iter()
            .map(|p| (p[1], p[2]))
            .chain(self.run.log.iter().map(|r| (r.q[1], r.q[2])))
            .chain([(self.run.start[1], self.run.start[2])]);
        let pts: Vec<(f64, f64)> = pts.collect();
        let (x0, x1) = padded(min_max(pts.iter().map(|p| p.0)).unwrap_or((0.0, 1.0)));
        let (y0, y1) = padded(min_max(pts.iter().map(|p| p.1)).unwrap_or((0.0, 1.0)));
        let scale = ((x1 - x0) / Self::AREA.0).max((y1 - y0) / Self::AREA.1);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (hx, hy) = (scale * Self::AREA.0 / 2.0, scale * Self::AREA.1 / 2.0);
        ((cx - hx, cx + hx), (cy - hy, cy + hy))
    }
}

/// A triangle pointing along `theta`, `len` long (data units).
fn pose_triangle(x: f64, y: f64, theta: f64, len: f64) -> Vec<(f64, f64)> {
    let (s, c) = theta.sin_cos();
    let (back, half) = (0.45 * len, 0.35 * len);
    vec![
        (x + 0.55 * len * c, y + 0.55 * len * s),
        (x - back * c - half * s, y - back * s + half * c),
        (x - back * c + half * s, y - back * s - half * c),
    ]
}

impl Figure for XyFigure<'_> {
    fn size(&self) -> (u32, u32) {
        Self::SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{}: path (black) and trajectory (blue), pose every 1 s", self.run.controller),
                (FONT, 22),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let ticks = Ticks::of(&chart, (DEFAULT_LABELS, Notation::Auto), (DEFAULT_LABELS, Notation::Auto));
        let mut mesh = chart.configure_mesh();
        label_axes(&mut mesh, &ticks);
        mesh.x_desc("x east (m)")
            .y_desc("y north (m)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let n = self.reference.last_index.min(self.reference.poses().len() - 1);
        let path = self.reference.poses()[..=n].iter().map(|p| (p[1], p[2]));
        chart
            .draw_series(LineSeries::new(path, BLACK.stroke_width(2)))?
            .label("reference path")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        let light_blue = RGBColor(80, 170, 235);
        let traj = std::iter::once((self.run.start[1], self.run.start[2]))
            .chain(self.run.log.iter().map(|r| (r.q[1], r.q[2])));
        chart
            .draw_series(LineSeries::new(traj, light_blue.stroke_width(2)))?
            .label("trajectory")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], light_blue.stroke_width(3)));
        let len = 0.035 * (x1 - x0).max(y1 - y0);
        let every = ((1.0 / self.ts).round() as usize).max(1);
        let poses = std::iter::once(self.run.start.into())
            .chain(self.run.log.iter().skip(every - 1).step_by(every).map(|r| r.q));
        let orange = RGBColor(230, 120, 20);
        chart
            .draw_series(poses.map(|q: [f64; 4]| {
                Polygon::new(pose_triangle(q[1], q[2], q[0], len), orange.mix(0.85).filled())
            }))?
            .label("robot pose (every 1 s)")
            .legend(move |(x, y)| Polygon::new(vec![(x, y - 6), (x + 14, y), (x, y + 6)], orange.filled()));
        let p0 = self.reference.at(0);
        chart
            .draw_series([Circle::new((p0[1], p0[2]), 8, RED.filled())])?
            .label("path start P_0")
            .legend(|(x, y)| Circle::new((x + 8, y), 6, RED.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()?;
        Ok(())
    }
}

/// Running Pi, Xi, psi of one run, one panel each.
fn metrics_panels(runs: &[(String, &RunResult)], ts: f64, log_psi: bool) -> Vec<Panel> {
    let running: Vec<(String, Vec<[f64; 3]>)> =
        runs.iter().map(|(name, r)| (name.clone(), metrics::running(&r.log, ts))).collect();
    let panel = |idx: usize, title: &str, y: &str, log_y: bool| Panel {
        title: title.into(),
        x_desc: "k".into(),
        y_desc: y.into(),
        lines: running
            .iter()
            .enumerate()
            .map(|(i, (name, v))| Line {
                label: name.clone(),
                color: PALETTE[i % PALETTE.len()],
                points: v.iter().enumerate().map(|(k, m)| ((k + 1) as f64, m[idx])).collect(),
            })
            .collect(),
        limit: None,
        log_y,
    };
    vec![
        panel(2, "real-time factor ψ (running)", "ψ", log_psi),
        panel(0, "control effort Π (running, eq. 22)", "Π", false),
        panel(1, "deviation Ξ (running, eq. 22)", "Ξ", false),
    ]
}

/// Figures of one run: `xy`, `metrics` and `profiles` (PNG and SVG each).
pub fn plot_run(
    dir: &Path,
    run: &RunResult,
    reference: &Reference,
    limits: &Limits,
    ts: f64,
) -> Result<Vec<PathBuf>, PlotError> {
    if run.log.is_empty() {
        return Err(PlotError::Empty("the run has no steps"));
    }
    let mut files = save(dir, "xy", &XyFigure { run, reference, ts })?;
    let metrics = Grid {
        title: format!("{}: running metrics", run.controller),
        size: (1100, 1000),
        shape: (3, 1),
        panels: metrics_panels(&[(run.controller.clone(), run)], ts, false),
    };
    files.extend(save(dir, "metrics", &metrics)?);
    let (u, a) = commands_and_accels(run, ts);
    let n = u.len();
    let mut panels: Vec<Panel> =
        (0..4).map(|i| velocity_panel(vec![axis_lines(&u, i, n, "u", OBQAC_BLUE)], i, limits)).collect();
    panels.extend((0..4).map(|i| {
        let title = format!("{} acceleration", AXES[i]);
        accel_panel(title, vec![axis_lines(&a, i, n, "a", OBQAC_BLUE)], i, limits)
    }));
    let profiles = Grid {
        title: format!("{}: velocities (top) and accelerations (bottom), limits dashed", run.controller),
        size: (1600, 800),
        shape: (2, 4),
        panels,
    };
    files.extend(save(dir, "profiles", &profiles)?);
    Ok(files)
}

/// Histogram panel with bins computed here (plotters' histogram wants discrete x).
struct Histogram {
    title: String,
    x_desc: String,
    values: Vec<f64>,
    note: Option<String>,
}

impl Histogram {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (lo, hi) = min_max(self.values.iter().copied()).unwrap_or((0.0, 1.0));
        let (lo, hi) = if hi > lo { (lo, hi) } else { padded((lo, hi)) };
        let bins = ((self.values.len() as f64).sqrt().ceil() as usize).clamp(5, 40);
        let width = (hi - lo) / bins as f64;
        let mut counts = vec![0u32; bins];
        for v in self.values.iter().filter(|v| v.is_finite()) {
            counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.15;
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo - 0.5 * width..hi + 0.5 * width, 0.0..top)?;
        let y = ((top as usize).clamp(2, 10), Notation::Auto);
        let ticks = Ticks::of(&chart, (DEFAULT_LABELS, Notation::Auto), y);
        let mut mesh = chart.configure_mesh();
        label_axes(&mut mesh, &ticks);
        mesh.x_desc(self.x_desc.as_str())
            .y_desc("trials")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart.draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x = lo + i as f64 * width;
            Rectangle::new([(x, 0.0), (x + width, *c as f64)], OBQAC_BLUE.mix(0.75).filled())
        }))?;
        chart.draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x = lo + i as f64 * width;
            Rectangle::new([(x, 0.0), (x + width, *c as f64)], BLACK.stroke_width(1))
        }))?;
        if let Some(note) = &self.note {
            let (w, _) = area.dim_in_pixel();
            area.draw(&Text::new(note.clone(), (w as i32 - 230, 40), (FONT, 15)))?;
        }
        Ok(())
    }
}

struct HistogramRow {
    title: String,
    panels: Vec<Histogram>,
}

impl Figure for HistogramRow {
    fn size(&self) -> (u32, u32) {
        (1500, 550)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let root = root.titled(&self.title, (FONT, 24))?;
        for (area, h) in root.split_evenly((1, self.panels.len())).iter().zip(&self.panels) {
            h.draw(area)?;
        }
        Ok(())
    }
}

/// Distributions of Xi, Pi and the reach step over Monte Carlo trials: `trials` (PNG and SVG).
pub fn plot_trials(dir: &Path, trials: &[RunResult]) -> Result<Vec<PathBuf>, PlotError> {
    if trials.is_empty() {
        return Err(PlotError::Empty("no trials"));
    }
    let reach: Vec<f64> = trials.iter().filter_map(|t| t.metrics.reach_step.map(|s| s as f64)).collect();
    let never = trials.len() - reach.len();
    let fig = HistogramRow {
        title: format!("{}: {} trials", trials[0].controller, trials.len()),
        panels: vec![
            Histogram {
                title: "deviation Ξ (eq. 22)".into(),
                x_desc: "Ξ".into(),
                values: trials.iter().map(|t| t.metrics.xi).collect(),
                note: None,
            },
            Histogram {
                title: "control effort Π (eq. 22)".into(),
                x_desc: "Π".into(),
                values: trials.iter().map(|t| t.metrics.pi).collect(),
                note: None,
            },
            Histogram {
                title: "reach step".into(),
                x_desc: "step".into(),
                values: reach,
                note: (never > 0).then(|| format!("never reached: {never}")),
            },
        ],
    };
    save(dir, "trials", &fig)
}

/// Mean Xi against median compute time per controller, log time axis.
struct Pareto<'a> {
    points: &'a [(String, f64, f64)],
}

impl Figure for Pareto<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let xs = min_max(self.points.iter().map(|p| p.2.max(1.0))).unwrap_or((1.0, 1e6));
        let (x0, x1) = (xs.0 / 3.0, xs.1 * 3.0);
        let (y0, y1) = padded(min_max(self.points.iter().map(|p| p.1).chain([0.0])).unwrap_or((0.0, 1.0)));
        let mut chart = ChartBuilder::on(root)
            .caption("accuracy against compute time", (FONT, 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), y0.max(0.0)..y1)?;
        let ticks = Ticks::of(&chart, (DEFAULT_LABELS, Notation::Duration), (DEFAULT_LABELS, Notation::Auto));
        let mut mesh = chart.configure_mesh();
        label_axes(&mut mesh, &ticks);
        mesh.x_desc("median compute time per step (log scale)")
            .y_desc("mean Ξ")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart.draw_series(self.points.iter().enumerate().map(|(i, (name, xi, ns))| {
            let color = PALETTE[i % PALETTE.len()];
            EmptyElement::at((ns.max(1.0), *xi))
                + Circle::new((0, 0), 7, color.filled())
                + Text::new(name.clone(), (10, -18), (FONT, 16))
        }))?;
        Ok(())
    }
}

/// `1500` ns as "1.5 µs" (one decimal), and so on; decimals that are all zero are dropped.
fn duration_label(ns: f64, digits: usize) -> String {
    let (v, unit) = match ns {
        n if n >= 1e9 => (n / 1e9, "s"),
        n if n >= 1e6 => (n / 1e6, "ms"),
        n if n >= 1e3 => (n / 1e3, "µs"),
        n => (n, "ns"),
    };
    let v = format!("{v:.digits$}");
    let v = match v.split_once('.') {
        Some((whole, decimals)) if decimals.bytes().all(|c| c == b'0') => whole.to_string(),
        _ => v,
    };
    format!("{v} {unit}")
}

/// Comparison figures: `compare_metrics` (psi/Pi/Xi over k, a line per controller),
/// `compare_profiles` (velocities and accelerations of "obqac" against "lqr", when both are in
/// `runs`) and `pareto` (when `pareto` is not empty), PNG and SVG each.
pub fn plot_compare(
    dir: &Path,
    runs: &[(String, &RunResult)],
    limits: &Limits,
    ts: f64,
    pareto: &[(String, f64, f64)],
) -> Result<Vec<PathBuf>, PlotError> {
    if runs.is_empty() && pareto.is_empty() {
        return Err(PlotError::Empty("no runs to compare"));
    }
    let mut files = Vec::new();
    if !runs.is_empty() {
        let fig = Grid {
            title: "controllers compared on one trial (ψ on a log scale)".into(),
            size: (1100, 1000),
            shape: (3, 1),
            panels: metrics_panels(runs, ts, true),
        };
        files.extend(save(dir, "compare_metrics", &fig)?);
    }
    let find = |name: &str| runs.iter().find(|(n, _)| n == name).map(|(_, r)| *r);
    if let (Some(ob), Some(lqr)) = (find("obqac"), find("lqr")) {
        let ((u_ob, a_ob), (u_lqr, a_lqr)) = (commands_and_accels(ob, ts), commands_and_accels(lqr, ts));
        let mut panels: Vec<Panel> = (0..4)
            .map(|i| {
                let lines = vec![
                    axis_lines(&u_lqr, i, usize::MAX, "lqr", LQR_RED),
                    axis_lines(&u_ob, i, usize::MAX, "obqac", OBQAC_BLUE),
                ];
                velocity_panel(lines, i, limits)
            })
            .collect();
        for (name, a, color) in [("lqr", &a_lqr, LQR_RED), ("obqac", &a_ob, OBQAC_BLUE)] {
            panels.extend((0..4).map(|i| {
                let title = format!("{name}: {} acceleration, first {ACCEL_WINDOW} steps", AXES[i]);
                accel_panel(title, vec![axis_lines(a, i, ACCEL_WINDOW, name, color)], i, limits)
            }));
        }
        let fig = Grid {
            title: "obqac (blue) against lqr (red): velocities, then accelerations; limits dashed".into(),
            size: (1700, 1150),
            shape: (3, 4),
            panels,
        };
        files.extend(save(dir, "compare_profiles", &fig)?);
    }
    if !pareto.is_empty() {
        files.extend(save(dir, "pareto", &Pareto { points: pareto })?);
    }
    Ok(files)
}

/// One point of a sweep's figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// The swept value (start distance, m, or reference speed, m/s).
    pub x: f64,
    /// Share of the trials that stayed bounded, 0..=1.
    pub bounded_share: f64,
    /// Median over the trials of the tail error, m (NaN: no trial).
    pub tail_pos_err_m: f64,
}

/// One controller's points of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    /// Controller label.
    pub label: String,
    /// Its points, in sweep order.
    pub points: Vec<SweepPoint>,
}

/// A sweep of `obqac compare` (`name`.png/.svg): per controller, the share of bounded trials
/// (planar error within `within_m` over the last 75 % of the run) and the median tail error
/// against the swept value.
pub fn plot_sweep(
    dir: &Path,
    name: &str,
    x_desc: &str,
    within_m: f64,
    series: &[SweepSeries],
) -> Result<Vec<PathBuf>, PlotError> {
    if series.iter().all(|s| s.points.is_empty()) {
        return Err(PlotError::Empty("no sweep points"));
    }
    let lines = |pick: fn(&SweepPoint) -> f64| -> Vec<Line> {
        series
            .iter()
            .enumerate()
            .map(|(i, s)| Line {
                label: s.label.clone(),
                color: PALETTE[i % PALETTE.len()],
                points: s.points.iter().map(|p| (p.x, pick(p))).filter(|p| p.1.is_finite()).collect(),
            })
            .collect()
    };
    let panel = |title: String, y_desc: &str, lines: Vec<Line>| Panel {
        title,
        x_desc: x_desc.into(),
        y_desc: y_desc.into(),
        lines,
        limit: None,
        log_y: false,
    };
    let grid = Grid {
        title: format!("bounded-error criterion ({within_m} m over the last 75 % of the run)"),
        size: (1000, 900),
        shape: (2, 1),
        panels: vec![
            panel("share of trials bounded".into(), "share", lines(|p| p.bounded_share)),
            panel("tail error, median over trials".into(), "error (m)", lines(|p| p.tail_pos_err_m)),
        ],
    };
    save(dir, name, &grid)
}

/// The learning curve of `obqac train rl` (`learning_curve.png`/`.svg`): episode return and success
/// rate (moving averages over 100 episodes, and the greedy evaluations), and the critic's loss.
pub fn plot_learning_curve(
    dir: &Path,
    curve: &[crate::train::EpisodeRecord],
) -> Result<Vec<PathBuf>, PlotError> {
    if curve.is_empty() {
        return Err(PlotError::Empty("no episodes"));
    }
    let avg = |f: &dyn Fn(&crate::train::EpisodeRecord) -> f64| -> Vec<(f64, f64)> {
        let mut sum = 0.0;
        let mut out = Vec::with_capacity(curve.len());
        for (i, r) in curve.iter().enumerate() {
            sum += f(r);
            if i >= 100 {
                sum -= f(&curve[i - 100]);
            }
            out.push((r.episode as f64, sum / (i + 1).min(100) as f64));
        }
        out
    };
    let evals = |idx: usize| -> Vec<(f64, f64)> {
        curve
            .iter()
            .filter_map(|r| r.eval.map(|e| (r.episode as f64, if idx == 0 { e.0 } else { e.1 })))
            .collect()
    };
    let line =
        |label: &str, color: RGBColor, points: Vec<(f64, f64)>| Line { label: label.into(), color, points };
    let panel = |title: &str, y: &str, lines: Vec<Line>, log_y: bool| Panel {
        title: title.into(),
        x_desc: "episode".into(),
        y_desc: y.into(),
        lines,
        limit: None,
        log_y,
    };
    let loss: Vec<(f64, f64)> = curve
        .iter()
        .filter(|r| r.critic_loss.is_finite() && r.critic_loss > 0.0)
        .map(|r| (r.episode as f64, r.critic_loss))
        .collect();
    let grid = Grid {
        title: "RL baseline: DDPG learning curve".into(),
        size: (1000, 1100),
        shape: (3, 1),
        panels: vec![
            panel(
                "episode return",
                "return",
                vec![
                    line("training (mean of 100)", PALETTE[0], avg(&|r| r.ret)),
                    line("greedy evaluation", PALETTE[1], evals(1)),
                ],
                false,
            ),
            panel(
                "success rate (ends within 0.05 m)",
                "rate",
                vec![
                    line("training (mean of 100)", PALETTE[0], avg(&|r| f64::from(u8::from(r.success)))),
                    line("greedy evaluation", PALETTE[1], evals(0)),
                ],
                false,
            ),
            panel("critic loss (mean per episode)", "loss", vec![line("critic", PALETTE[2], loss)], true),
        ],
    };
    save(dir, "learning_curve", &grid)
}

/// The trade-off `obqac tune` found: mean Ξ against the median reach step of every candidate
/// it evaluated (the best one in red).
struct Tradeoff<'a> {
    /// `(mean Xi, median reach step, is the best)`.
    points: &'a [(f64, f64, bool)],
}

impl Figure for Tradeoff<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (x0, x1) = padded(min_max(self.points.iter().map(|p| p.1)).unwrap_or((0.0, 1.0)));
        let (y0, y1) = padded(min_max(self.points.iter().map(|p| p.0)).unwrap_or((0.0, 1.0)));
        let mut chart = ChartBuilder::on(root)
            .caption("obqac tune: every candidate (best in red)", (FONT, 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let ticks = Ticks::of(&chart, (DEFAULT_LABELS, Notation::Auto), (DEFAULT_LABELS, Notation::Auto));
        let mut mesh = chart.configure_mesh();
        label_axes(&mut mesh, &ticks);
        mesh.x_desc("median reach step")
            .y_desc("mean Ξ")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart.draw_series(
            self.points
                .iter()
                .filter(|p| !p.2)
                .map(|&(xi, reach, _)| Circle::new((reach, xi), 4, OBQAC_BLUE.filled())),
        )?;
        chart.draw_series(
            self.points
                .iter()
                .filter(|p| p.2)
                .map(|&(xi, reach, _)| Circle::new((reach, xi), 8, LQR_RED.filled())),
        )?;
        Ok(())
    }
}

/// `tune_tradeoff` (PNG and SVG): mean Ξ against the median reach step of `obqac tune`'s candidates.
pub fn plot_tradeoff(dir: &Path, points: &[(f64, f64, bool)]) -> Result<Vec<PathBuf>, PlotError> {
    if points.is_empty() {
        return Err(PlotError::Empty("no candidates"));
    }
    save(dir, "tune_tradeoff", &Tradeoff { points })
}
