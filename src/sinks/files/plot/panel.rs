//! One panel: its frame (heading, axes, grid, tick labels) drawn by plotters, data mapped to
//! its pixels, and each series as a layer (bands, lines clipped to the plot, markers).

use super::axes::{sane_range, view_axes, AxisCoord};
use super::font::{font, SIZE_AXIS_TITLE, SIZE_PANEL_TITLE, SIZE_TICK};
use super::geometry::clip_polyline;
use super::lines::{arrow_heads, line_ops, marker_op, Layer, Op};
use super::style::palette;
use super::text::{role_name, svg_id};
use super::ticks::{log_tick_label, tick_label};
use crate::figure::{Axis, Figure, Panel, Series, SeriesRole};
use plotters::coord::Shift;
use plotters::prelude::*;

/// What a panel's frame pass found: where its plot lies in pixels, and the axes it drew.
pub(super) struct PlotBox {
    /// Left, right, top, bottom (px): where the axis ranges' ends fall.
    pub(super) rect: [f64; 4],
    /// The axes of [`view_axes`] (log axes narrowed to the data), which the data are mapped by.
    x_axis: Axis,
    y_axis: Axis,
}

pub(super) fn frame_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    panel: &Panel,
    heading: &str,
) -> Result<PlotBox, String> {
    let (x_axis, y_axis, x_whole, y_whole) = view_axes(fig, panel);
    let xc = AxisCoord::new(&x_axis, x_whole);
    let yc = AxisCoord::new(&y_axis, y_whole);
    let corners = ([xc.lo, yc.lo], [xc.hi, yc.hi]);
    // A log frequency axis reads as plain hertz (0.5, 1, 2, 5, 10), not powers of ten.
    let x_log = panel.x.log && panel.x.unit != "Hz";
    let y_log = panel.y.log && panel.y.unit != "Hz";
    let mut chart = ChartBuilder::on(area)
        .margin_top(6)
        .margin_right(22)
        .margin_left(4)
        .x_label_area_size(58)
        .y_label_area_size(86)
        .caption(heading, font(SIZE_PANEL_TITLE))
        .build_cartesian_2d(xc, yc)
        .map_err(|e| e.to_string())?;
    let xf = move |v: &f64| if x_log { log_tick_label(*v) } else { tick_label(*v) };
    let yf = move |v: &f64| if y_log { log_tick_label(*v) } else { tick_label(*v) };
    chart
        .configure_mesh()
        .x_desc(panel.x.title())
        .y_desc(panel.y.title())
        .axis_desc_style(font(SIZE_AXIS_TITLE))
        .label_style(font(SIZE_TICK))
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .bold_line_style(RGBColor(200, 200, 200).stroke_width(1))
        .light_line_style(RGBColor(238, 238, 238).stroke_width(1))
        .axis_style(RGBColor(60, 60, 60).stroke_width(1))
        .draw()
        .map_err(|e| e.to_string())?;
    let (l, b) = chart.backend_coord(&(corners.0[0], corners.0[1]));
    let (r, t) = chart.backend_coord(&(corners.1[0], corners.1[1]));
    Ok(PlotBox { rect: [l as f64, r as f64, t as f64, b as f64], x_axis, y_axis })
}

/// Maps data to pixels like the panel's axes (affine in `x` or `log10 x`).
pub(super) struct Mapper {
    rect: [f64; 4],
    x: (f64, f64, bool),
    y: (f64, f64, bool),
}

impl Mapper {
    pub(super) fn new(panel: &Panel, plot: &PlotBox) -> Self {
        let (x0, x1) = sane_range(&plot.x_axis);
        let (y0, y1) = sane_range(&plot.y_axis);
        let u = |v: f64, log: bool| if log { v.log10() } else { v };
        Mapper {
            rect: plot.rect,
            x: (u(x0, panel.x.log), u(x1, panel.x.log), panel.x.log),
            y: (u(y0, panel.y.log), u(y1, panel.y.log), panel.y.log),
        }
    }

    fn map(&self, p: [f64; 2]) -> Option<(f64, f64)> {
        let u = |v: f64, log: bool| {
            if log {
                if v > 0.0 {
                    Some(v.log10())
                } else {
                    None
                }
            } else {
                Some(v)
            }
        };
        let ux = u(p[0], self.x.2)?;
        let uy = u(p[1], self.y.2)?;
        if !ux.is_finite() || !uy.is_finite() {
            return None;
        }
        let [l, r, t, b] = self.rect;
        let px = l + (ux - self.x.0) / (self.x.1 - self.x.0) * (r - l);
        let py = b - (uy - self.y.0) / (self.y.1 - self.y.0) * (b - t);
        // Far-away points stay finite for the clipper.
        Some((px.clamp(-1e7, 1e7), py.clamp(-1e7, 1e7)))
    }
}

/// The shaded area between a band's lower and upper piece, in its colour a quarter strong.
fn band_ops(series: &Series, mapper: &Mapper, colour: RGBColor) -> Vec<Op> {
    let (Some(lower), Some(upper)) = (series.pieces.first(), series.pieces.get(1)) else { return Vec::new() };
    let [l, r, t, b] = mapper.rect;
    let clip = |q: (f64, f64)| ((q.0.clamp(l, r)).round() as i32, (q.1.clamp(t, b)).round() as i32);
    let mut points: Vec<(i32, i32)> = lower.iter().filter_map(|&p| mapper.map(p)).map(clip).collect();
    points.extend(upper.iter().rev().filter_map(|&p| mapper.map(p)).map(clip));
    let light = |c: u8| (c as f64 * 0.25 + 255.0 * 0.75).round() as u8;
    let shade = RGBColor(light(colour.0), light(colour.1), light(colour.2));
    if points.len() < 3 {
        return Vec::new();
    }
    vec![Op::Polygon { points, colour: shade }]
}

pub(super) fn series_layer(panel: &Panel, series: &Series, mapper: &Mapper) -> Layer {
    let colour = palette(series.colour);
    let mut ops = Vec::new();
    if series.role == SeriesRole::Band {
        ops = band_ops(series, mapper, colour);
    } else if series.role.is_markers() {
        let [l, r, t, b] = mapper.rect;
        for piece in &series.pieces {
            for &p in piece {
                if let Some(q) = mapper.map(p) {
                    if q.0 >= l - 0.5 && q.0 <= r + 0.5 && q.1 >= t - 0.5 && q.1 <= b + 0.5 {
                        ops.push(marker_op(q, series.role, colour));
                    }
                }
            }
        }
    } else {
        for piece in &series.pieces {
            let pix: Vec<Option<(f64, f64)>> = piece.iter().map(|&p| mapper.map(p)).collect();
            let runs = clip_polyline(&pix, mapper.rect);
            line_ops(&runs, series.style, series.role, colour, &mut ops);
            if series.role == SeriesRole::Jump {
                arrow_heads(&runs, colour, &mut ops);
            }
        }
    }
    Layer {
        id: format!("series-{}-{}", svg_id(&panel.id), svg_id(&series.name)),
        class: format!("series role-{}", role_name(series.role)),
        ops,
    }
}
