//! Colours and strokes: the palette, the paper's dash patterns in pixels, line widths by role.

use crate::figure::{LineStyle, SeriesRole};
use plotters::prelude::*;

/// Colour index of the generic legend keys ("local maxima", "isolated branch").
pub(super) const KEY_GREY: usize = usize::MAX;

/// The colour of a series colour index.
pub fn palette(index: usize) -> RGBColor {
    if index == KEY_GREY {
        return RGBColor(60, 60, 60);
    }
    let [r, g, b] = crate::figure::colour(index);
    RGBColor(r, g, b)
}

/// Dash pattern in px (on, off, on, off ...) of a line style; empty for solid.
pub(super) fn dash_pattern(style: LineStyle) -> &'static [f64] {
    match style {
        LineStyle::Solid => &[],
        LineStyle::Dashed => &[11.0, 6.0],
        LineStyle::DashDot => &[13.0, 5.0, 2.5, 5.0],
        LineStyle::Dotted => &[2.5, 4.5],
        LineStyle::LongDash => &[24.0, 8.0],
        LineStyle::FineDashed => &[5.0, 4.0],
        LineStyle::DashDotDot => &[12.0, 4.0, 2.5, 4.0, 2.5, 4.0],
    }
}

pub(super) fn line_width(role: SeriesRole) -> u32 {
    match role {
        SeriesRole::Isolated | SeriesRole::Jump => 2,
        SeriesRole::Branch => 1,
        SeriesRole::Nonlinear | SeriesRole::Backbone | SeriesRole::Unstable | SeriesRole::Stepped => 3,
        _ => 2,
    }
}

/// A colour halfway to white.
pub(super) fn lighter(c: RGBColor) -> RGBColor {
    let half = |v: u8| ((v as u16 + 255) / 2) as u8;
    RGBColor(half(c.0), half(c.1), half(c.2))
}
