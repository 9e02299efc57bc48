//! The axes a panel is drawn with: sane ranges, log axes narrowed to the data (to 1, 2 or
//! 5 x 10^k), and one axis for plotters with the ticks chosen here.

use super::ticks::{degree_ticks, linear_ticks, log_ticks, multiples};
use crate::figure::{Axis, Figure, Panel};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, KeyPointWeight, Ranged};

fn is_degrees(axis: &Axis) -> bool {
    let u = axis.unit.trim().to_lowercase();
    u == "deg" || u == "°" || u == "degree" || u == "degrees"
}

/// A usable range: finite, ordered, positive for log axes, not empty.
pub(super) fn sane_range(axis: &Axis) -> (f64, f64) {
    let (mut lo, mut hi) = (axis.range[0].min(axis.range[1]), axis.range[0].max(axis.range[1]));
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = if axis.log { (1e-9, 1.0) } else { (0.0, 1.0) };
    }
    if axis.log {
        if hi <= 0.0 {
            hi = 1.0;
        }
        if lo <= 0.0 {
            lo = hi * 1e-6;
        }
        if lo == hi {
            (lo, hi) = (lo / 10.0, hi * 10.0);
        }
    } else if lo == hi {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo, hi) = (lo - d, hi + d);
    }
    (lo, hi)
}

/// The largest of 1, 2, 5 x 10^k not above `v` (`up`: the smallest not below).
fn round_125(v: f64, up: bool) -> f64 {
    let e = v.log10().floor();
    let p = 10f64.powf(e);
    let m = v / p;
    let steps = [1.0, 2.0, 5.0, 10.0];
    let k = if up {
        steps.iter().copied().find(|&s| s >= m * (1.0 - 1e-9)).unwrap_or(10.0)
    } else {
        steps.iter().copied().rev().find(|&s| s <= m * (1.0 + 1e-9)).unwrap_or(1.0)
    };
    k * p
}

/// The points of a panel inside the ranges `(lo, hi, log)` (positive on log axes), walked where
/// they lie.
fn points_inside(
    p: &Panel,
    (x0, x1, x_log): (f64, f64, bool),
    (y0, y1, y_log): (f64, f64, bool),
) -> impl Iterator<Item = [f64; 2]> + '_ {
    let inside = |v: f64, lo: f64, hi: f64, log: bool| v.is_finite() && (!log || v > 0.0) && v >= lo && v <= hi;
    p.series
        .iter()
        .flat_map(|s| s.pieces.iter().flatten().copied())
        .filter(move |q| inside(q[0], x0, x1, x_log) && inside(q[1], y0, y1, y_log))
}

/// The axes a panel is drawn with. A log axis is narrowed to its data, padded to the next
/// 1, 2 or 5 x 10^k, so that no empty decade is left (the range given stays the outer limit);
/// linear axes keep their range. The flags say whether every value on the axis is a whole
/// number (a polynomial order, a count), which then gets whole-number ticks. Panels of the
/// figure with the same axes as this one (Fig. 6's two amplitudes) are narrowed together, so
/// that they stay comparable.
pub(super) fn view_axes(fig: &Figure, panel: &Panel) -> (Axis, Axis, bool, bool) {
    let (x0, x1) = sane_range(&panel.x);
    let (y0, y1) = sane_range(&panel.y);
    let same = |a: &Axis, b: &Axis| a.label == b.label && a.unit == b.unit && a.log == b.log && a.range == b.range;
    let points_of = |p| points_inside(p, (x0, x1, panel.x.log), (y0, y1, panel.y.log));
    // The extent of the points of every panel with the same axes as this one (this one included).
    let (mut dmin, mut dmax) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut shared_any = false;
    for q in fig
        .panels
        .iter()
        .filter(|p| std::ptr::eq(*p, panel) || (same(&p.x, &panel.x) && same(&p.y, &panel.y)))
        .flat_map(points_of)
    {
        shared_any = true;
        for k in 0..2 {
            dmin[k] = dmin[k].min(q[k]);
            dmax[k] = dmax[k].max(q[k]);
        }
    }
    let narrowed = |axis: &Axis, (lo, hi): (f64, f64), k: usize| {
        let mut a = Axis { range: [lo, hi], ..axis.clone() };
        if axis.log && shared_any {
            let (dmin, dmax) = (dmin[k], dmax[k]);
            // A little room so that curves do not run along the frame.
            let (nlo, nhi) = (round_125(dmin * 0.97, false).max(lo), round_125(dmax * 1.03, true).min(hi));
            if nlo < nhi && nlo <= dmin && nhi >= dmax {
                a.range = [nlo, nhi];
            }
        }
        a
    };
    // At least two points, all whole numbers (below 10^6), not all the same.
    let whole = |k: usize| {
        let mut points = points_of(panel);
        let Some(first) = points.next() else { return false };
        let integral = |v: f64| (v - v.round()).abs() < 1e-9 && v.abs() < 1e6;
        let (mut all, mut differ) = (integral(first[k]), false);
        for q in points {
            all &= integral(q[k]);
            differ |= q[k] != first[k];
        }
        all && differ
    };
    (narrowed(&panel.x, (x0, x1), 0), narrowed(&panel.y, (y0, y1), 1), whole(0), whole(1))
}

/// One axis for plotters: linear or log, with the ticks chosen here (nice steps, powers of ten,
/// multiples of 45 degrees for phases).
#[derive(Clone, Debug)]
pub(super) struct AxisCoord {
    pub(super) lo: f64,
    pub(super) hi: f64,
    log: bool,
    ticks: Vec<f64>,
    light: Vec<f64>,
}

impl AxisCoord {
    pub(super) fn new(axis: &Axis, whole: bool) -> Self {
        let (lo, hi) = sane_range(axis);
        let (ticks, light) = if axis.log {
            log_ticks(lo, hi)
        } else if is_degrees(axis) {
            match degree_ticks([lo, hi]) {
                Some(t) => {
                    let step = if t.len() > 1 { t[1] - t[0] } else { 90.0 };
                    let minor = if step == 45.0 {
                        15.0
                    } else if step == 90.0 {
                        30.0
                    } else {
                        45.0
                    };
                    (t, multiples(lo, hi, minor))
                }
                None => linear_ticks(lo, hi),
            }
        } else {
            let (t, l) = linear_ticks(lo, hi);
            if whole && t.len() > 1 && t[1] - t[0] < 1.0 {
                // Polynomial orders 1 ... 4: no ticks at 1.5.
                (multiples(lo, hi, 1.0), Vec::new())
            } else {
                (t, l)
            }
        };
        AxisCoord { lo, hi, log: axis.log, ticks, light }
    }

    fn u(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }
}

impl Ranged for AxisCoord {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (self.u(*value) - self.u(self.lo)) / (self.u(self.hi) - self.u(self.lo));
        let p = limit.0 as f64 + t * (limit.1 - limit.0) as f64;
        if p.is_finite() {
            p.clamp(-1e7, 1e7).round() as i32
        } else {
            limit.0
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        match hint.weight() {
            KeyPointWeight::Bold => self.ticks.clone(),
            KeyPointWeight::Any => self.light.clone(),
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ranges_round_to_1_2_5() {
        assert_eq!(round_125(9.1e-8, false), 5e-8);
        assert!((round_125(5.6e-6, true) - 1e-5).abs() < 1e-20);
        assert!((round_125(1.2e-4, true) - 2e-4).abs() < 1e-18);
    }
}
