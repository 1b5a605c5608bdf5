//! Line plots: curves over a linear or logarithmic y axis, and log–log plots
//! (convergence and work–precision diagrams) with dashed reference slopes `y ∝ x^p`.

use std::path::Path;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{lin_range, log_range, with_coords, Axis};
use super::{framed_chart, min_max, pe, prepare, render_png, Area, Labels, Prepared, Series};
use crate::io::atomic::IoError;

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
    let mut chart = framed_chart(area, labels, (ax, ay), (xc, yc), true)?;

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
