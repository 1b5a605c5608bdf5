//! PNG plots of run diagnostics, convergence and work–precision data (plotters'
//! bitmap back end).
//!
//! Text is drawn with DejaVu Sans, embedded in the binary from `assets/DejaVuSans.ttf`
//! (Bitstream Vera licence, `assets/DejaVuSans-LICENSE.txt`), so plots render the same
//! on machines without system fonts (plotters' `ab_glyph` back end has no font
//! discovery). Every image is rendered to a temporary file in the destination directory
//! and renamed into place, so a reader never sees a half-written PNG.
//!
//! Non-finite values are never plotted: a line is broken where a value is missing or
//! non-finite (and, on a log axis, where it is not positive).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::atomic::{IoError, TempFile};

/// Image width in pixels of every plot.
pub const WIDTH: u32 = 1024;
/// Image height in pixels of every plot.
pub const HEIGHT: u32 = 768;

/// DejaVu Sans (Bitstream Vera licence), the font of all plot text.
static FONT_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/DejaVuSans.ttf"
));

/// One named curve: `y[i]` over `x[i]` (`x.len() == y.len()`).
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// Legend text.
    pub label: &'a str,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates.
    pub y: &'a [f64],
}

/// Registers the embedded font with plotters once per process.
fn ensure_font(path: &Path) -> Result<(), IoError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        ["sans-serif", "serif", "monospace"]
            .iter()
            .all(|name| plotters::style::register_font(name, FontStyle::Normal, FONT_BYTES).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(plot_err(path, "the embedded font could not be loaded"))
    }
}

/// An [`IoError::Plot`] for `path`.
fn plot_err(path: &Path, msg: impl std::fmt::Display) -> IoError {
    IoError::Plot {
        path: path.to_path_buf(),
        msg: msg.to_string(),
    }
}

/// Converts any displayable plotting error to a message.
fn pe<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The drawing area type all plots draw on.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Renders a `WIDTH`×`HEIGHT` PNG at `path` via a temporary file and an atomic rename.
fn render_png(
    path: &Path,
    draw: impl FnOnce(&Area<'_>) -> Result<(), String>,
) -> Result<(), IoError> {
    ensure_font(path)?;
    let is_png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(IoError::invalid(path, "plot file name must end in .png"));
    }
    let tmp = TempFile::new(path)?;
    {
        let root = BitMapBackend::new(tmp.path(), (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        draw(&root).map_err(|m| plot_err(path, m))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    tmp.commit()
}

/// The plotted pieces of a series: maximal runs of points that pass the filter.
struct Prepared {
    label: String,
    segments: Vec<Vec<(f64, f64)>>,
}

impl Prepared {
    fn points(&self) -> impl Iterator<Item = &(f64, f64)> {
        self.segments.iter().flatten()
    }
}

/// Splits every series into runs of finite points accepted by `keep`.
fn prepare(
    path: &Path,
    series: &[Series],
    keep: impl Fn(f64, f64) -> bool,
) -> Result<Vec<Prepared>, IoError> {
    let mut out = Vec::with_capacity(series.len());
    for s in series {
        if s.x.len() != s.y.len() {
            return Err(IoError::invalid(
                path,
                format!(
                    "series '{}': x has {} values but y has {}",
                    s.label,
                    s.x.len(),
                    s.y.len()
                ),
            ));
        }
        let mut segments = Vec::new();
        let mut cur = Vec::new();
        for (&x, &y) in s.x.iter().zip(s.y) {
            if x.is_finite() && y.is_finite() && keep(x, y) {
                cur.push((x, y));
            } else if !cur.is_empty() {
                segments.push(std::mem::take(&mut cur));
            }
        }
        if !cur.is_empty() {
            segments.push(cur);
        }
        out.push(Prepared {
            label: s.label.to_string(),
            segments,
        });
    }
    Ok(out)
}

/// Min and max of an iterator of finite values (`None` if empty).
fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A padded linear axis range around `[lo, hi]`; never empty.
fn lin_range(mm: Option<(f64, f64)>) -> (f64, f64) {
    match mm {
        None => (0.0, 1.0),
        Some((lo, hi)) => {
            let scale = lo.abs().max(hi.abs());
            if hi - lo > 1e-12 * scale {
                let pad = 0.05 * (hi - lo);
                if (lo - pad).is_finite() && (hi + pad).is_finite() {
                    (lo - pad, hi + pad)
                } else {
                    (lo, hi)
                }
            } else {
                let d = if scale == 0.0 { 1.0 } else { 0.1 * scale };
                (lo - d, hi + d)
            }
        }
    }
}

/// A padded logarithmic axis range around positive `[lo, hi]`; never empty.
fn log_range(mm: Option<(f64, f64)>) -> (f64, f64) {
    match mm {
        None => (1.0, 10.0),
        Some((lo, hi)) => {
            if hi > lo * 1.0001 {
                let f = (hi / lo).powf(0.04);
                (lo / f, hi * f)
            } else {
                (lo / 2.0, hi * 2.0)
            }
        }
    }
}

/// Shortens `1.50e-3` to `1.5e-3`.
fn tidy_sci(s: String) -> String {
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            let m = m.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{e}")
        }
        _ => s,
    }
}

/// Tick label for a linear axis whose ticks are `step` apart, with just enough digits
/// to tell neighbouring ticks apart.
fn lin_label(v: f64, step: f64) -> String {
    if v == 0.0 || v.abs() < step * 1e-6 {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor();
    let res = step.log10().floor();
    if !(-3.0..5.0).contains(&mag) {
        let sig = ((mag - res) as i64 + 1).clamp(1, 15) as usize;
        tidy_sci(format!("{:.*e}", sig - 1, v))
    } else {
        let decimals = (-res).clamp(0.0, 15.0) as usize;
        format!("{v:.decimals$}")
    }
}

/// A value rounded to `sig` significant digits: plain in [1e-3, 1e4), else scientific.
fn value_label(v: f64, sig: usize) -> String {
    let sci = format!("{:.*e}", sig.saturating_sub(1), v);
    let r: f64 = sci.parse().unwrap_or(v);
    if r == 0.0 || (1e-3..1e4).contains(&r.abs()) {
        format!("{r}")
    } else {
        tidy_sci(sci)
    }
}

/// Tick label for a logarithmic axis (two significant digits).
fn log_label(v: f64) -> String {
    value_label(v, 2)
}

/// "Nice" linear ticks (steps of 1, 2 or 5 × 10^k) in `[lo, hi]`, at most about
/// `max_n` of them: `(step, major ticks, minor ticks)`.
fn lin_ticks(lo: f64, hi: f64, max_n: usize) -> (f64, Vec<f64>, Vec<f64>) {
    let span = hi - lo;
    let raw = span / max_n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let (mut step, mut minor_div) = (10.0 * mag, 5.0);
    for (m, div) in [(1.0, 5.0), (2.0, 4.0), (5.0, 5.0)] {
        if span / (m * mag) <= max_n as f64 {
            (step, minor_div) = (m * mag, div);
            break;
        }
    }
    let along = |step: f64| -> Vec<f64> {
        let (k0, k1) = ((lo / step).ceil(), (hi / step).floor());
        if !(k0.is_finite() && k1.is_finite()) || k1 - k0 > 1000.0 {
            return Vec::new();
        }
        let mut v = Vec::new();
        let mut k = k0;
        while k <= k1 {
            v.push(k * step);
            k += 1.0;
        }
        v
    };
    (step, along(step), along(step / minor_div))
}

/// Logarithmic ticks in `[lo, hi]` (positive): `(major ticks, minor ticks)`. Majors are
/// powers of ten (every few decades over a wide range), with 2 and 5 added when the
/// range spans less than about two decades.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let decades = (d1 - d0).max(1);
    let every = (decades + 9) / 10;
    let inside = |v: f64| v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12);
    let mut major: Vec<f64> = (d0..=d1)
        .filter(|d| d.rem_euclid(every) == 0)
        .map(|d| 10f64.powi(d))
        .filter(|&v| inside(v))
        .collect();
    let mut minor = Vec::new();
    if decades <= 30 {
        for d in d0..=d1 {
            for m in 1..10 {
                let v = m as f64 * 10f64.powi(d);
                if inside(v) {
                    minor.push(v);
                }
            }
        }
    }
    if major.len() < 3 && decades <= 3 {
        for d in d0..=d1 {
            for m in [2.0, 5.0] {
                let v = m * 10f64.powi(d);
                if inside(v) {
                    major.push(v);
                }
            }
        }
        major.sort_by(f64::total_cmp);
    }
    (major, minor)
}

/// How an axis labels its ticks.
#[derive(Clone, Copy)]
enum TickLabels {
    /// Linear ticks `step` apart.
    Linear(f64),
    /// Logarithmic ticks.
    Log,
    /// Ticks at data coordinates (heatmap grids): three significant digits.
    Values,
}

/// A coordinate axis: linear or logarithmic over `range`, with its ticks.
#[derive(Clone)]
struct Axis {
    log: bool,
    range: (f64, f64),
    major: Vec<f64>,
    minor: Vec<f64>,
    labels: TickLabels,
}

impl Axis {
    /// A linear (`log == false`) or logarithmic axis over `range` with automatic ticks.
    fn new(log: bool, range: (f64, f64)) -> Self {
        if log {
            let (major, minor) = log_ticks(range.0, range.1);
            Axis {
                log,
                range,
                major,
                minor,
                labels: TickLabels::Log,
            }
        } else {
            let (step, major, minor) = lin_ticks(range.0, range.1, 10);
            Axis {
                log,
                range,
                major,
                minor,
                labels: TickLabels::Linear(step),
            }
        }
    }

    /// An axis whose labelled ticks are the grid coordinates `at` (thinned out when there
    /// are many), without minor ticks.
    fn at_values(log: bool, range: (f64, f64), at: &[f64]) -> Self {
        let every = at.len().div_ceil(15).max(1);
        Axis {
            log,
            range,
            major: at.iter().step_by(every).copied().collect(),
            minor: Vec::new(),
            labels: TickLabels::Values,
        }
    }

    fn label(&self, v: f64) -> String {
        match self.labels {
            TickLabels::Linear(step) => lin_label(v, step),
            TickLabels::Log => log_label(v),
            TickLabels::Values => value_label(v, 3),
        }
    }
}

/// A linear or logarithmic coordinate with our own tick positions. (plotters'
/// `WithKeyPoints` loses the default value formatter that mesh drawing requires.)
struct Ticked<R> {
    inner: R,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl<R: Ranged<ValueType = f64>> Ranged for Ticked<R> {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.inner.range()
    }

    fn axis_pixel_range(&self, limit: (i32, i32)) -> Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

impl Axis {
    fn linear(&self) -> Ticked<RangedCoordf64> {
        Ticked {
            inner: RangedCoordf64::from(self.range.0..self.range.1),
            major: self.major.clone(),
            minor: self.minor.clone(),
        }
    }

    fn logarithmic(&self) -> Ticked<LogCoord<f64>> {
        Ticked {
            inner: LogCoord::from((self.range.0..self.range.1).log_scale()),
            major: self.major.clone(),
            minor: self.minor.clone(),
        }
    }
}

/// Evaluates `$body` with `$xc`/`$yc` bound to the coordinates of the axes `$ax`/`$ay`
/// (each linear or logarithmic): plotters needs the concrete types.
macro_rules! with_coords {
    ($ax:expr, $ay:expr, |$xc:ident, $yc:ident| $body:expr) => {{
        let (ax, ay): (&Axis, &Axis) = (&$ax, &$ay);
        match (ax.log, ay.log) {
            (false, false) => {
                let ($xc, $yc) = (ax.linear(), ay.linear());
                $body
            }
            (false, true) => {
                let ($xc, $yc) = (ax.linear(), ay.logarithmic());
                $body
            }
            (true, false) => {
                let ($xc, $yc) = (ax.logarithmic(), ay.linear());
                $body
            }
            (true, true) => {
                let ($xc, $yc) = (ax.logarithmic(), ay.logarithmic());
                $body
            }
        }
    }};
}

/// Line colours (the "tab10" palette: distinct, readable on white).
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colours and dash lengths (pixels) of reference lines.
const REF_STYLES: [(RGBColor, u32); 4] = [
    (RGBColor(0, 0, 0), 10),
    (RGBColor(100, 100, 100), 4),
    (RGBColor(0, 0, 140), 16),
    (RGBColor(140, 0, 0), 7),
];

/// A dashed reference power law `y = c·x^slope`, already clipped to the axes.
struct RefLine {
    label: String,
    points: [(f64, f64); 2],
}

/// Titles of one chart.
struct Labels<'a> {
    title: &'a str,
    x: &'a str,
    y: &'a str,
}

/// Draws a line chart on `area`, dispatching on the axis kinds.
fn draw_lines(
    area: &Area<'_>,
    labels: &Labels,
    ax: &Axis,
    ay: &Axis,
    series: &[Prepared],
    refs: &[RefLine],
) -> Result<(), String> {
    with_coords!(ax, ay, |xc, yc| draw_lines_in(
        area,
        labels,
        (ax, ay),
        xc,
        yc,
        series,
        refs
    ))
}

/// The body of [`draw_lines`] for concrete coordinate types.
fn draw_lines_in<X, Y>(
    area: &Area<'_>,
    labels: &Labels,
    (ax, ay): (&Axis, &Axis),
    xc: X,
    yc: Y,
    series: &[Prepared],
    refs: &[RefLine],
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(labels.title, ("sans-serif", 28))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(100)
        .build_cartesian_2d(xc, yc)
        .map_err(pe)?;
    let xfmt = |v: &f64| ax.label(*v);
    let yfmt = |v: &f64| ay.label(*v);
    chart
        .configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(pe)?;

    let mut any = false;
    for (i, s) in series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let style = color.stroke_width(2);
        let has_data = !s.segments.is_empty();
        any |= has_data;
        let label = if has_data {
            s.label.clone()
        } else {
            format!("{} (no data)", s.label)
        };
        chart
            .draw_series(
                s.segments
                    .iter()
                    .map(|seg| PathElement::new(seg.clone(), style)),
            )
            .map_err(pe)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        // Isolated points would be invisible as paths.
        chart
            .draw_series(
                s.segments
                    .iter()
                    .filter(|seg| seg.len() == 1)
                    .map(|seg| Circle::new(seg[0], 3, color.filled())),
            )
            .map_err(pe)?;
    }
    for (i, r) in refs.iter().enumerate() {
        let (color, dash) = REF_STYLES[i % REF_STYLES.len()];
        let style = color.stroke_width(2);
        let gap = dash.min(6);
        chart
            .draw_series(DashedLineSeries::new(r.points, dash, gap, style))
            .map_err(pe)?
            .label(r.label.clone())
            .legend(move |(x, y)| {
                let d = dash.clamp(4, 10) as i32;
                let g = gap as i32;
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (d, 0)], style)
                    + PathElement::new(vec![(d + g, 0), (2 * d + g, 0)], style)
            });
    }
    if !series.is_empty() || !refs.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(pe)?;
    }
    if !any {
        let (w, h) = area.dim_in_pixel();
        area.draw(&Text::new(
            "no data",
            (w as i32 / 2, h as i32 / 2),
            TextStyle::from(("sans-serif", 32).into_font())
                .color(&RED)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(pe)?;
    }
    Ok(())
}

/// Writes a line plot of `series` (y over x) as a PNG at `path`, with a logarithmic y
/// axis if `log_y` (then non-positive y values are skipped). Non-finite points are
/// skipped and break the line. A plot whose series are all empty is still written,
/// marked "no data".
///
/// Errors: [`IoError::Invalid`] if a series' `x` and `y` lengths differ or `path` does
/// not end in `.png`; [`IoError::Plot`] / [`IoError::Io`] if rendering or writing fails.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<(), IoError> {
    let prepared = prepare(path, series, |_, y| !log_y || y > 0.0)?;
    let xs = min_max(prepared.iter().flat_map(|p| p.points().map(|q| q.0)));
    let ys = min_max(prepared.iter().flat_map(|p| p.points().map(|q| q.1)));
    let ax = Axis::new(false, lin_range(xs));
    let ay = Axis::new(log_y, if log_y { log_range(ys) } else { lin_range(ys) });
    let labels = Labels {
        title,
        x: x_label,
        y: y_label,
    };
    render_png(path, |area| {
        draw_lines(area, &labels, &ax, &ay, &prepared, &[])
    })
}

/// The part of `log10 y = log10 yc + slope·(log10 x − log10 xc)` inside the box
/// `[x0, x1] × [y0, y1]` (all positive), as its two end points.
fn clip_power_law(
    (xc, yc): (f64, f64),
    slope: f64,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<[(f64, f64); 2]> {
    let (lxc, lyc) = (xc.log10(), yc.log10());
    let (mut a, mut b) = (x0.log10(), x1.log10());
    let (ly0, ly1) = (y0.log10(), y1.log10());
    if slope == 0.0 {
        if !(ly0..=ly1).contains(&lyc) {
            return None;
        }
    } else {
        // x where the line meets y0 and y1.
        let p = lxc + (ly0 - lyc) / slope;
        let q = lxc + (ly1 - lyc) / slope;
        a = a.max(p.min(q));
        b = b.min(p.max(q));
        if a >= b {
            return None;
        }
    }
    let y = |lx: f64| 10f64.powf(lyc + slope * (lx - lxc));
    Some([(10f64.powf(a), y(a)), (10f64.powf(b), y(b))])
}

/// Writes a log–log plot (convergence or work–precision diagram) as a PNG at `path`.
/// Points with a non-positive or non-finite coordinate are skipped.
///
/// Each `(slope, label)` in `reference_slopes` adds a dashed line `y ∝ x^slope`, anchored
/// a factor 2 below the last plotted point of the first non-empty series (so it runs
/// alongside the finest-resolution end of a convergence study), clipped to the axes.
///
/// Errors: as [`line_plot`].
pub fn loglog_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    reference_slopes: &[(f64, &str)],
) -> Result<(), IoError> {
    let prepared = prepare(path, series, |x, y| x > 0.0 && y > 0.0)?;
    let xs = min_max(prepared.iter().flat_map(|p| p.points().map(|q| q.0)));
    let ys = min_max(prepared.iter().flat_map(|p| p.points().map(|q| q.1)));
    let ax = Axis::new(true, log_range(xs));
    let ay = Axis::new(true, log_range(ys));
    let anchor = prepared
        .iter()
        .find_map(|p| p.points().last().copied())
        .map(|(x, y)| (x, y / 2.0));
    let mut refs = Vec::new();
    if let Some(anchor) = anchor {
        for &(slope, label) in reference_slopes {
            if !slope.is_finite() {
                continue;
            }
            if let Some(points) = clip_power_law(anchor, slope, ax.range, ay.range) {
                refs.push(RefLine {
                    label: label.to_string(),
                    points,
                });
            }
        }
    }
    let labels = Labels {
        title,
        x: x_label,
        y: y_label,
    };
    render_png(path, |area| {
        draw_lines(area, &labels, &ax, &ay, &prepared, &refs)
    })
}

/// Cell boundaries around the grid coordinates `c` (monotone), midway between
/// neighbours (geometric midpoints if `log`), extended by half a spacing at the ends.
fn cell_edges(c: &[f64], log: bool) -> Vec<f64> {
    let mid = |a: f64, b: f64| if log { (a * b).sqrt() } else { 0.5 * (a + b) };
    let mirror = |a: f64, m: f64| if log { a * a / m } else { 2.0 * a - m };
    match c.len() {
        0 => Vec::new(),
        1 => {
            let a = c[0];
            if log {
                vec![a / 2.0, a * 2.0]
            } else {
                let d = if a == 0.0 { 0.5 } else { 0.5 * a.abs() };
                vec![a - d, a + d]
            }
        }
        n => {
            let mut e = Vec::with_capacity(n + 1);
            e.push(mirror(c[0], mid(c[0], c[1])));
            for w in c.windows(2) {
                e.push(mid(w[0], w[1]));
            }
            e.push(mirror(c[n - 1], mid(c[n - 2], c[n - 1])));
            e
        }
    }
}

/// Checks heatmap grid coordinates: finite, strictly monotone, positive on log axes.
fn check_grid(path: &Path, name: &str, c: &[f64], log: bool) -> Result<(), IoError> {
    if c.is_empty() {
        return Err(IoError::invalid(path, format!("heatmap {name} is empty")));
    }
    if c.iter().any(|v| !v.is_finite() || (log && *v <= 0.0)) {
        return Err(IoError::invalid(
            path,
            format!(
                "heatmap {name} must be finite{}",
                if log { " and positive" } else { "" }
            ),
        ));
    }
    let inc = c.windows(2).all(|w| w[1] > w[0]);
    let dec = c.windows(2).all(|w| w[1] < w[0]);
    if !(inc || dec) {
        return Err(IoError::invalid(
            path,
            format!("heatmap {name} must be strictly monotone"),
        ));
    }
    Ok(())
}

/// Viridis colour map (piecewise linear through 9 samples), `t` in [0, 1].
fn viridis(t: f64) -> RGBColor {
    const C: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * 8.0;
    let i = (s.floor() as usize).min(7);
    let f = s - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (C[i], C[i + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// The colour scale of a heatmap.
#[derive(Clone, Copy)]
struct ColorScale {
    log: bool,
    lo: f64,
    hi: f64,
}

impl ColorScale {
    fn t(&self, v: f64) -> f64 {
        let v = if self.log { v.log10() } else { v };
        if self.hi > self.lo {
            (v - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        }
    }
}

/// Writes a heatmap PNG at `path`: `values[iy * xs.len() + ix]` coloured over the grid
/// `xs` × `ys` (each cell centred on its coordinates), with logarithmic axes if
/// `log_axes`. `None` and non-finite values are drawn grey. The colour scale (viridis,
/// with a colour bar) is logarithmic when all values are positive and span more than
/// three decades, linear otherwise. Cells large enough get their value written in.
///
/// Errors: [`IoError::Invalid`] if `values.len() != xs.len() * ys.len()`, or `xs`/`ys`
/// are empty, non-finite, not strictly monotone, or not positive on log axes; otherwise
/// as [`line_plot`].
#[allow(clippy::too_many_arguments)]
pub fn heatmap(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Option<f64>],
    log_axes: bool,
) -> Result<(), IoError> {
    check_grid(path, "xs", xs, log_axes)?;
    check_grid(path, "ys", ys, log_axes)?;
    if values.len() != xs.len() * ys.len() {
        return Err(IoError::invalid(
            path,
            format!(
                "heatmap has {} values, expected ys × xs = {} × {}",
                values.len(),
                ys.len(),
                xs.len()
            ),
        ));
    }
    let finite = || values.iter().flatten().copied().filter(|v| v.is_finite());
    let scale = match min_max(finite()) {
        None => None,
        Some((lo, hi)) => {
            let log = lo > 0.0 && hi / lo > 1e3;
            Some(if log {
                ColorScale {
                    log,
                    lo: lo.log10(),
                    hi: hi.log10(),
                }
            } else {
                ColorScale { log, lo, hi }
            })
        }
    };
    let xe = cell_edges(xs, log_axes);
    let ye = cell_edges(ys, log_axes);
    let range = |e: &[f64]| min_max(e.iter().copied()).unwrap_or((1.0, 10.0));
    let ax = Axis::at_values(log_axes, range(&xe), xs);
    let ay = Axis::at_values(log_axes, range(&ye), ys);
    let labels = Labels {
        title,
        x: x_label,
        y: y_label,
    };
    let grid = HeatGrid {
        xe: &xe,
        ye: &ye,
        nx: xs.len(),
        values,
        scale,
    };
    render_png(path, |area| {
        let (main, bar) = area.split_horizontally(WIDTH - 150);
        with_coords!(ax, ay, |xc, yc| draw_heat_in(
            &main,
            &labels,
            (&ax, &ay),
            xc,
            yc,
            &grid
        ))?;
        draw_color_bar(&bar, scale)
    })
}

/// The cells of a heatmap.
struct HeatGrid<'a> {
    xe: &'a [f64],
    ye: &'a [f64],
    nx: usize,
    values: &'a [Option<f64>],
    scale: Option<ColorScale>,
}

/// Draws the heatmap cells on `area` for concrete coordinate types.
fn draw_heat_in<X, Y>(
    area: &Area<'_>,
    labels: &Labels,
    (ax, ay): (&Axis, &Axis),
    xc: X,
    yc: Y,
    g: &HeatGrid,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(labels.title, ("sans-serif", 28))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(100)
        .build_cartesian_2d(xc, yc)
        .map_err(pe)?;
    let xfmt = |v: &f64| ax.label(*v);
    let yfmt = |v: &f64| ay.label(*v);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(pe)?;
    let grey = RGBColor(200, 200, 200);
    let color_of = |v: Option<f64>| match (v, g.scale) {
        (Some(v), Some(s)) if v.is_finite() => viridis(s.t(v)),
        _ => grey,
    };
    let ny = g.ye.len() - 1;
    let cells = (0..ny).flat_map(|iy| (0..g.nx).map(move |ix| (ix, iy)));
    chart
        .draw_series(cells.clone().map(|(ix, iy)| {
            let c = color_of(g.values[iy * g.nx + ix]);
            Rectangle::new(
                [(g.xe[ix], g.ye[iy]), (g.xe[ix + 1], g.ye[iy + 1])],
                c.filled(),
            )
        }))
        .map_err(pe)?;
    // Write the values into cells that are big enough to hold them.
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    if g.nx > 0 && ny > 0 && pw as usize / g.nx >= 64 && ph as usize / ny >= 24 {
        let centre = |e: &[f64], i: usize, log: bool| {
            if log {
                (e[i] * e[i + 1]).sqrt()
            } else {
                0.5 * (e[i] + e[i + 1])
            }
        };
        for (ix, iy) in cells {
            let Some(v) = g.values[iy * g.nx + ix].filter(|v| v.is_finite()) else {
                continue;
            };
            let c = color_of(Some(v));
            let lum = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
            let text_color = if lum > 140.0 { BLACK } else { WHITE };
            let style = TextStyle::from(("sans-serif", 14).into_font())
                .color(&text_color)
                .pos(Pos::new(HPos::Center, VPos::Center));
            chart
                .draw_series(std::iter::once(Text::new(
                    value_label(v, 3),
                    (centre(g.xe, ix, ax.log), centre(g.ye, iy, ay.log)),
                    style,
                )))
                .map_err(pe)?;
        }
    }
    Ok(())
}

/// Draws the vertical colour bar of a heatmap.
fn draw_color_bar(area: &Area<'_>, scale: Option<ColorScale>) -> Result<(), String> {
    let Some(s) = scale else {
        return Ok(());
    };
    let (lo, hi) = if s.hi > s.lo {
        (s.lo, s.hi)
    } else {
        (s.lo - 0.5, s.lo + 0.5)
    };
    let caption = if s.log { "log10(value)" } else { "value" };
    let (step, major, _) = lin_ticks(lo, hi, 8);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin_top(60)
        .margin_bottom(75)
        .margin_right(10)
        .y_label_area_size(80)
        .build_cartesian_2d(
            0.0..1.0,
            Ticked {
                inner: RangedCoordf64::from(lo..hi),
                major,
                minor: Vec::new(),
            },
        )
        .map_err(pe)?;
    let span = hi - lo;
    let yfmt = |v: &f64| lin_label(*v, step);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(pe)?;
    let n = 200;
    chart
        .draw_series((0..n).map(|i| {
            let a = lo + span * i as f64 / n as f64;
            let b = lo + span * (i + 1) as f64 / n as f64;
            let t = if s.hi > s.lo {
                (i as f64 + 0.5) / n as f64
            } else {
                0.5
            };
            Rectangle::new([(0.0, a), (1.0, b)], viridis(t).filled())
        }))
        .map_err(pe)?;
    Ok(())
}

/// A numeric CSV table read column-wise (see [`read_csv`]).
#[derive(Debug, Clone, Default)]
pub struct CsvTable {
    /// Column names from the header line, trimmed.
    pub columns: Vec<String>,
    /// `data[j][i]` is row `i` of column `j`; cells that are empty, missing or not a
    /// number are NaN.
    pub data: Vec<Vec<f64>>,
}

impl CsvTable {
    /// The values of the column called `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|j| self.data[j].as_slice())
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }
}

/// Reads a comma-separated file whose first non-empty, non-`#` line names the columns
/// and whose other lines hold numbers. Blank lines and `#` comment lines are skipped;
/// short rows are padded with NaN, extra cells ignored.
///
/// Errors: [`IoError::Io`] if the file cannot be read, [`IoError::Parse`] if it has no
/// header line.
pub fn read_csv(path: &Path) -> Result<CsvTable, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let header = lines
        .next()
        .ok_or_else(|| IoError::parse(path, "no header line"))?;
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let mut data = vec![Vec::new(); columns.len()];
    for line in lines {
        let mut cells = line.split(',');
        for col in data.iter_mut() {
            let v = cells
                .next()
                .and_then(|c| c.trim().parse::<f64>().ok())
                .unwrap_or(f64::NAN);
            col.push(v);
        }
    }
    Ok(CsvTable { columns, data })
}

/// One standard plot of a run directory.
struct RunPlot {
    file: &'static str,
    title: &'static str,
    y_label: &'static str,
    columns: &'static [&'static str],
    log_y: bool,
}

/// The standard plots written by [`plot_run_dir`].
const RUN_PLOTS: [RunPlot; 4] = [
    RunPlot {
        file: "energies.png",
        title: "Energies",
        y_label: "energy",
        columns: &["e_helfrich", "e_kinetic", "e_total"],
        log_y: false,
    },
    RunPlot {
        file: "conservation.png",
        title: "Area and volume conservation",
        y_label: "relative deviation",
        columns: &["d_area", "d_volume"],
        log_y: true,
    },
    RunPlot {
        file: "mesh_quality.png",
        title: "Mesh quality",
        y_label: "quality",
        columns: &["q_s", "q_t_max"],
        log_y: false,
    },
    RunPlot {
        file: "killing.png",
        title: "Rotation (Killing field) and distance to a sphere",
        y_label: "value",
        columns: &["omega", "d_sphere"],
        log_y: false,
    },
];

/// Reads `dir/diagnostics.csv` (header with column names such as
/// `step,t,area,volume,d_area,d_volume,e_helfrich,e_kinetic,e_total,div_error,q_s,
/// q_t_max,lambda,phi,omega,l_z,aspect_ratio,d_sphere,wall_s`, then numeric rows) and
/// writes the standard plots into `dir`, each 1024×768 over `t` (over `step` if there
/// is no `t` column):
///
/// * `energies.png`: `e_helfrich`, `e_kinetic`, `e_total`;
/// * `conservation.png`: `d_area`, `d_volume`, log y (non-positive values skipped);
/// * `mesh_quality.png`: `q_s`, `q_t_max`;
/// * `killing.png`: `omega`, `d_sphere`.
///
/// Columns missing from the file are left out; a plot none of whose columns exist is
/// not written. Non-finite values are skipped. Returns the paths written.
///
/// Errors: [`IoError::Io`] if the CSV cannot be read or a plot not written,
/// [`IoError::Parse`] if it has neither a `t` nor a `step` column.
pub fn plot_run_dir(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let csv_path = dir.join("diagnostics.csv");
    let table = read_csv(&csv_path)?;
    let (x_name, x) = match (table.column("t"), table.column("step")) {
        (Some(t), _) => ("t", t),
        (None, Some(s)) => ("step", s),
        (None, None) => {
            return Err(IoError::parse(
                &csv_path,
                "neither a 't' nor a 'step' column in the header",
            ))
        }
    };
    let mut written = Vec::new();
    for p in &RUN_PLOTS {
        let series: Vec<Series> = p
            .columns
            .iter()
            .filter_map(|&c| table.column(c).map(|y| Series { label: c, x, y }))
            .collect();
        if series.is_empty() {
            continue;
        }
        let out = dir.join(p.file);
        line_plot(&out, p.title, x_name, p.y_label, &series, p.log_y)?;
        written.push(out);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_distinct_and_short() {
        let (step, ticks, _) = lin_ticks(1000.0, 1000.0 + 1e-6, 10);
        let labels: Vec<String> = ticks.iter().map(|&v| lin_label(v, step)).collect();
        for w in labels.windows(2) {
            assert_ne!(w[0], w[1]);
        }
        let (step, ticks, _) = lin_ticks(-0.05, 0.95, 10);
        assert_eq!(step, 0.1);
        let labels: Vec<String> = ticks.iter().map(|&v| lin_label(v, step)).collect();
        assert_eq!(labels[0], "0");
        assert_eq!(labels[3], "0.3");
        assert_eq!(lin_label(2.5e-6, 1e-7), "2.5e-6");
        assert_eq!(log_label(1e-6), "1e-6");
        assert_eq!(log_label(0.02), "0.02");
        assert_eq!(value_label(0.5, 3), "0.5");
        assert_eq!(value_label(3.125e-10, 3), "3.13e-10");
        let (major, minor) = log_ticks(0.015, 0.26);
        assert_eq!(major, vec![0.02, 0.05, 0.1, 0.2]);
        assert_eq!(minor.len(), 8 + 2);
    }

    #[test]
    fn power_law_is_clipped_to_the_box() {
        let seg = clip_power_law((1.0, 1.0), 2.0, (0.1, 10.0), (0.1, 10.0));
        let Some([(xa, ya), (xb, yb)]) = seg else {
            panic!("expected a segment");
        };
        assert!((ya - 0.1).abs() < 1e-12 && (yb - 10.0).abs() < 1e-9);
        assert!((xa - 0.1f64.sqrt()).abs() < 1e-12 && (xb - 10f64.sqrt()).abs() < 1e-9);
        assert!(clip_power_law((1.0, 100.0), 0.0, (0.1, 10.0), (0.1, 10.0)).is_none());
    }

    #[test]
    fn edges_surround_centres() {
        assert_eq!(
            cell_edges(&[1.0, 2.0, 3.0], false),
            vec![0.5, 1.5, 2.5, 3.5]
        );
        let e = cell_edges(&[1.0, 100.0], true);
        assert!((e[0] - 0.1).abs() < 1e-12 && (e[1] - 10.0).abs() < 1e-12);
        assert!((e[2] - 1000.0).abs() < 1e-9);
    }
}
