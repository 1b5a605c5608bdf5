//! Coordinate axes of the plots: padded linear and logarithmic ranges, "nice" tick
//! positions and their labels, and the plotters coordinate types that carry them.

use std::ops::Range;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A padded linear axis range around `[lo, hi]`; never empty.
pub(super) fn lin_range(mm: Option<(f64, f64)>) -> (f64, f64) {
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
pub(super) fn log_range(mm: Option<(f64, f64)>) -> (f64, f64) {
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
pub(super) fn lin_label(v: f64, step: f64) -> String {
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
pub(super) fn value_label(v: f64, sig: usize) -> String {
    let sci = format!("{:.*e}", sig.saturating_sub(1), v);
    let r: f64 = sci.parse().unwrap_or(v);
    if r == 0.0 || (1e-3..1e4).contains(&r.abs()) {
        format!("{r}")
    } else {
        tidy_sci(sci)
    }
}

/// Tick label for a logarithmic axis (two significant digits).
pub(super) fn log_label(v: f64) -> String {
    value_label(v, 2)
}

/// "Nice" linear ticks (steps of 1, 2 or 5 × 10^k) in `[lo, hi]`, at most about
/// `max_n` of them: `(step, major ticks, minor ticks)`.
pub(super) fn lin_ticks(lo: f64, hi: f64, max_n: usize) -> (f64, Vec<f64>, Vec<f64>) {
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
pub(super) fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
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
pub(super) struct Axis {
    pub(super) log: bool,
    pub(super) range: (f64, f64),
    major: Vec<f64>,
    minor: Vec<f64>,
    labels: TickLabels,
}

impl Axis {
    /// A linear (`log == false`) or logarithmic axis over `range` with automatic ticks.
    pub(super) fn new(log: bool, range: (f64, f64)) -> Self {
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
    pub(super) fn at_values(log: bool, range: (f64, f64), at: &[f64]) -> Self {
        let every = at.len().div_ceil(15).max(1);
        Axis {
            log,
            range,
            major: at.iter().step_by(every).copied().collect(),
            minor: Vec::new(),
            labels: TickLabels::Values,
        }
    }

    pub(super) fn label(&self, v: f64) -> String {
        match self.labels {
            TickLabels::Linear(step) => lin_label(v, step),
            TickLabels::Log => log_label(v),
            TickLabels::Values => value_label(v, 3),
        }
    }
}

/// A linear or logarithmic coordinate with our own tick positions. (plotters'
/// `WithKeyPoints` loses the default value formatter that mesh drawing requires.)
pub(super) struct Ticked<R> {
    pub(super) inner: R,
    pub(super) major: Vec<f64>,
    pub(super) minor: Vec<f64>,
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
    pub(super) fn linear(&self) -> Ticked<RangedCoordf64> {
        Ticked {
            inner: RangedCoordf64::from(self.range.0..self.range.1),
            major: self.major.clone(),
            minor: self.minor.clone(),
        }
    }

    pub(super) fn logarithmic(&self) -> Ticked<LogCoord<f64>> {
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
pub(super) use with_coords;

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
}
