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
//!
//! One file per piece: `axis` (linear and logarithmic axes, tick positions and labels),
//! `lines` (line plots and log–log plots with reference slopes), `heatmap`, `csv` (the
//! numeric CSV reader) and `run_plots` (the standard plots of a run directory); this file
//! holds the public entry points, the shared rendering and the series preparation.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::atomic::{IoError, TempFile};

mod axis;
mod csv;
mod heatmap;
mod lines;
mod run_plots;

pub use csv::{read_csv, CsvTable};
pub use heatmap::heatmap;
pub use lines::{line_plot, loglog_plot};
pub use run_plots::plot_run_dir;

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

/// The frame every line plot and heat map shares: title, margins, label areas, axis
/// descriptions and tick labels (`grid`: draw the mesh lines), drawn on `area`.
fn framed_chart<'a, 'b, X, Y>(
    area: &'a Area<'b>,
    labels: &Labels,
    (ax, ay): (&axis::Axis, &axis::Axis),
    (xc, yc): (X, Y),
    grid: bool,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>, String>
where
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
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
    let mut mesh = chart.configure_mesh();
    if !grid {
        mesh.disable_mesh();
    }
    mesh.x_desc(labels.x)
        .y_desc(labels.y)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(pe)?;
    Ok(chart)
}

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

/// Titles of one chart.
struct Labels<'a> {
    title: &'a str,
    x: &'a str,
    y: &'a str,
}
