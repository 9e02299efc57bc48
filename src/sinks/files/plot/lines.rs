//! Lines and marks as drawing operations kept as data, so one layer can become one SVG group:
//! dashed lines, the squares along isolated branches, arrowheads of jumps, circles and dots.

use super::font::font;
use super::geometry::to_int;
use super::style::{dash_pattern, lighter, line_width};
use crate::figure::{LineStyle, SeriesRole};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::Pos;

pub(super) enum Op {
    Path { points: Vec<(i32, i32)>, colour: RGBColor, width: u32 },
    Polygon { points: Vec<(i32, i32)>, colour: RGBColor },
    Circle { centre: (i32, i32), radius: u32, colour: RGBColor, width: u32, filled: bool },
    Square { centre: (i32, i32), half: i32, colour: RGBColor },
    Text { text: String, pos: (i32, i32), size: f64, colour: RGBColor, anchor: Pos },
}

pub(super) struct Layer {
    pub(super) id: String,
    pub(super) class: String,
    pub(super) ops: Vec<Op>,
}

pub(super) fn draw_ops<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ops: &[Op]) -> Result<(), String> {
    for op in ops {
        let r = match op {
            Op::Path { points, colour, width } => {
                root.draw(&PathElement::new(points.clone(), ShapeStyle::from(colour).stroke_width(*width)))
            }
            Op::Polygon { points, colour } => {
                root.draw(&Polygon::new(points.clone(), ShapeStyle::from(colour).filled()))
            }
            Op::Circle { centre, radius, colour, width, filled } => {
                let mut st = ShapeStyle::from(colour).stroke_width(*width);
                if *filled {
                    st = st.filled();
                }
                root.draw(&Circle::new(*centre, *radius, st))
            }
            Op::Square { centre, half, colour } => {
                // White inside, so the marks stay visible where the branch crosses other curves.
                let (x, y) = *centre;
                let corners = [(x - half, y - half), (x + half, y + half)];
                root.draw(&Rectangle::new(corners, ShapeStyle::from(&WHITE).filled()))
                    .and_then(|_| root.draw(&Rectangle::new(corners, ShapeStyle::from(colour).stroke_width(1))))
            }
            Op::Text { text, pos, size, colour, anchor } => {
                let st = TextStyle::from(font(*size)).color(colour).pos(*anchor);
                root.draw_text(text, &st, *pos)
            }
        };
        r.map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Cuts a pixel polyline into dashes of `pattern` (on, off, ...); solid when empty.
fn dash(points: &[(f64, f64)], pattern: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if pattern.is_empty() || points.len() < 2 {
        return vec![points.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = vec![points[0]];
    let (mut k, mut left, mut on) = (0usize, pattern[0], true);
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut t0 = 0.0;
        while len - t0 > left {
            t0 += left;
            let p = (a.0 + (b.0 - a.0) * t0 / len, a.1 + (b.1 - a.1) * t0 / len);
            if on {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            on = !on;
            k = (k + 1) % pattern.len();
            left = pattern[k];
        }
        left -= len - t0;
        if on {
            cur.push(b);
        }
    }
    if on && cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Points every `spacing` px along a pixel polyline (for the marks on isolated branches).
fn marks_along(points: &[(f64, f64)], spacing: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut next = spacing / 2.0;
    let mut run = 0.0;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        while run + len >= next {
            let t = (next - run) / len.max(1e-12);
            out.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
            next += spacing;
        }
        run += len;
    }
    out
}

/// Ops of a line sample (legend) or a whole line in pixels.
pub(super) fn line_ops(
    runs: &[Vec<(f64, f64)>],
    style: LineStyle,
    role: SeriesRole,
    colour: RGBColor,
    out: &mut Vec<Op>,
) {
    let width = line_width(role);
    // Unstable segments: the curve under them is covered in white, then drawn lighter.
    let colour = if role == SeriesRole::Unstable {
        for run in runs.iter().filter(|r| r.len() >= 2) {
            out.push(Op::Path { points: to_int(run), colour: WHITE, width: width + 2 });
        }
        lighter(colour)
    } else if role == SeriesRole::Branch {
        lighter(lighter(colour))
    } else {
        colour
    };
    for run in runs {
        for d in dash(run, dash_pattern(style)) {
            if d.len() >= 2 {
                out.push(Op::Path { points: to_int(&d), colour, width });
            }
        }
        if role == SeriesRole::Isolated {
            for m in marks_along(run, 26.0) {
                out.push(Op::Square { centre: (m.0.round() as i32, m.1.round() as i32), half: 4, colour });
            }
        }
    }
}

/// An arrowhead at the end of each run (a jump of a stepped-sine record points where it lands).
pub(super) fn arrow_heads(runs: &[Vec<(f64, f64)>], colour: RGBColor, out: &mut Vec<Op>) {
    for run in runs.iter().filter(|r| r.len() >= 2) {
        let (a, b) = (run[run.len() - 2], run[run.len() - 1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        let wing = |s: f64| (b.0 - 11.0 * ux + s * 5.0 * uy, b.1 - 11.0 * uy - s * 5.0 * ux);
        out.push(Op::Path { points: to_int(&[wing(1.0), b, wing(-1.0)]), colour, width: 2 });
    }
}

pub(super) fn marker_op(p: (f64, f64), role: SeriesRole, colour: RGBColor) -> Op {
    let centre = (p.0.round() as i32, p.1.round() as i32);
    if role == SeriesRole::Maxima {
        Op::Circle { centre, radius: 6, colour, width: 2, filled: false }
    } else {
        Op::Circle { centre, radius: 4, colour, width: 1, filled: true }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashes_cover_the_line_in_pattern() {
        let d = dash(&[(0.0, 0.0), (34.0, 0.0)], &[10.0, 6.0]);
        assert_eq!(d.len(), 3);
        assert_eq!(d[0], vec![(0.0, 0.0), (10.0, 0.0)]);
        assert_eq!(d[1], vec![(16.0, 0.0), (26.0, 0.0)]);
        assert_eq!(d[2], vec![(32.0, 0.0), (34.0, 0.0)]);
    }
}
