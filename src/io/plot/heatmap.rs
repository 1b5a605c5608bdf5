//! Heatmaps: values on a grid of cells (linear or logarithmic axes), coloured with
//! viridis on a linear or logarithmic scale, with a colour bar.

use std::path::Path;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{lin_label, lin_ticks, value_label, with_coords, Axis, Ticked};
use super::{framed_chart, min_max, pe, render_png, Area, Labels, WIDTH};
use crate::io::atomic::IoError;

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
/// as [`line_plot`](super::line_plot).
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
    let mut chart = framed_chart(area, labels, (ax, ay), (xc, yc), false)?;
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

#[cfg(test)]
mod tests {
    use super::*;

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
