//! The lines of a layer for the rasteriser: a run of lines of one stroke (the dashes of a curve,
//! thousands in a figure) drawn as a few `<path>` elements of many subpaths instead of one
//! `<polyline>` each, with the same pixels. resvg pays per element (parsing, bounding boxes, a
//! fill set up per stroke) about as much as for the pixels of a dash.
//!
//! Why the pixels stay the same: a stroke is filled from its outline, each subpath's outline
//! stroked on its own; where no pixel is touched by two subpaths, filling them together gives
//! every pixel the coverage it gets from its one subpath, and painting that once is painting it
//! alone. Lines that may touch a common pixel keep their order: each line goes into the group
//! after the last group holding a line it may touch ([`groups`]), and the groups are painted in
//! order, so two such lines are painted one after the other as before.

use plotters::style::RGBColor;
use std::fmt::Write;

/// A line of a layer as the rasteriser gets it: its points (moved into the image as plotters
/// moves them), its bounding box and the distance from them within which its stroke lies.
struct Line {
    points: Vec<(i32, i32)>,
    bounds: [f64; 4],
    reach: f64,
}

impl Line {
    /// The line through `points` stroked `width` wide.
    fn new(points: Vec<(i32, i32)>, width: u32) -> Line {
        let xs = points.iter().map(|q| q.0 as f64);
        let ys = points.iter().map(|q| q.1 as f64);
        let bounds = [
            xs.clone().fold(f64::INFINITY, f64::min),
            ys.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
            ys.fold(f64::NEG_INFINITY, f64::max),
        ];
        let reach = reach(&points, width);
        Line { points, bounds, reach }
    }
}

/// How far from its points a stroke of `width` reaches: half the width, or at a join the miter's
/// tip (SVG's default miter joins with limit 4; a sharper join is bevelled, within half the
/// width); at least one pixel, the reach of a hairline's antialiasing.
fn reach(points: &[(i32, i32)], width: u32) -> f64 {
    let half = width as f64 / 2.0;
    let mut reach = half.max(1.0);
    let distinct: Vec<(f64, f64)> = points
        .iter()
        .enumerate()
        .filter(|&(k, p)| k == 0 || points[k - 1] != *p)
        .map(|(_, &(x, y))| (x as f64, y as f64))
        .collect();
    for w in distinct.windows(3) {
        let (a, b) = ((w[0].0 - w[1].0, w[0].1 - w[1].1), (w[2].0 - w[1].0, w[2].1 - w[1].1));
        let cos = (a.0 * b.0 + a.1 * b.1) / (a.0.hypot(a.1) * b.0.hypot(b.1));
        // The miter's length over half the width is 1 / sin(angle / 2) at the join's angle.
        let sin_half = ((1.0 - cos.clamp(-1.0, 1.0)) / 2.0).sqrt();
        let ratio = 1.0 / sin_half;
        if ratio <= 4.0 {
            reach = reach.max(half * ratio);
        }
    }
    reach
}

fn segment_point(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 == 0.0 { 0.0 } else { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0) };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

fn segments_cross(a: (f64, f64), b: (f64, f64), c: (f64, f64), d: (f64, f64)) -> bool {
    let side = |o: (f64, f64), p: (f64, f64), q: (f64, f64)| (p.0 - o.0) * (q.1 - o.1) - (p.1 - o.1) * (q.0 - o.0);
    side(c, d, a) * side(c, d, b) < 0.0 && side(a, b, c) * side(a, b, d) < 0.0
}

/// The distance between two polylines (0 where they cross).
fn distance(p: &[(i32, i32)], q: &[(i32, i32)]) -> f64 {
    let f = |&(x, y): &(i32, i32)| (x as f64, y as f64);
    let mut best = f64::INFINITY;
    for s in p.windows(2) {
        let (a, b) = (f(&s[0]), f(&s[1]));
        for t in q.windows(2) {
            let (c, d) = (f(&t[0]), f(&t[1]));
            if segments_cross(a, b, c, d) {
                return 0.0;
            }
            let m = segment_point(a, c, d)
                .min(segment_point(b, c, d))
                .min(segment_point(c, a, b))
                .min(segment_point(d, a, b));
            best = best.min(m);
        }
    }
    best
}

/// Whether two lines may touch a common pixel: their strokes come within a pixel's diagonal
/// (and a margin for the rasteriser's fixed point) of each other.
fn may_touch(a: &Line, b: &Line) -> bool {
    let gap = a.reach + b.reach + 1.5;
    let apart = a.bounds[0] - gap > b.bounds[2]
        || b.bounds[0] - gap > a.bounds[2]
        || a.bounds[1] - gap > b.bounds[3]
        || b.bounds[1] - gap > a.bounds[3];
    !apart && distance(&a.points, &b.points) <= gap
}

/// Lines merged together at most: a longer run is cut into pieces (each merged on its own, in
/// order), so that lines crowded into a few cells of [`groups`] stay cheap to compare.
const PIECE: usize = 4096;

/// The side of the square cells (px) in which [`groups`] looks for the lines that may touch.
const CELL: f64 = 32.0;

/// The group of each line: one after the last group of an earlier line it may touch. The earlier
/// lines are looked up in the cells their bounds (widened by their reach and half the margin of
/// [`may_touch`]) cover: two lines that may touch share a cell.
fn groups(lines: &[Line]) -> Vec<usize> {
    let mut group: Vec<usize> = Vec::with_capacity(lines.len());
    let mut cells: std::collections::HashMap<(i32, i32), Vec<usize>> = std::collections::HashMap::new();
    // The line each earlier line was last compared with: each pair is compared once.
    let mut seen: Vec<usize> = vec![usize::MAX; lines.len()];
    for (i, line) in lines.iter().enumerate() {
        let wide = line.reach + 0.75;
        let cell = |v: f64| (v / CELL).floor() as i32;
        let (x0, x1) = (cell(line.bounds[0] - wide), cell(line.bounds[2] + wide));
        let (y0, y1) = (cell(line.bounds[1] - wide), cell(line.bounds[3] + wide));
        let mut g = 0;
        for cx in x0..=x1 {
            for cy in y0..=y1 {
                let members = cells.entry((cx, cy)).or_default();
                for &j in members.iter() {
                    if seen[j] != i {
                        seen[j] = i;
                        if group[j] >= g && may_touch(&lines[j], line) {
                            g = group[j] + 1;
                        }
                    }
                }
                members.push(i);
            }
        }
        group.push(g);
    }
    group
}

/// Appends `v` in decimal, as `{v}` would.
pub(super) fn push_int(out: &mut String, v: i32) {
    out.push_str(itoa::Buffer::new().format(v));
}

/// Writes a run of lines of one stroke (`colour`, `width`, each line's points already moved into
/// the image) as the fewest `<path>` elements that paint the pixels of one `<polyline>` each.
/// Lines of fewer than two distinct points draw nothing (resvg skips them) and are left out.
pub(super) fn write_merged(out: &mut String, run: &[Vec<(i32, i32)>], colour: RGBColor, width: u32) {
    let lines: Vec<Line> =
        run.iter().filter(|p| p.iter().any(|q| *q != p[0])).map(|p| Line::new(p.clone(), width)).collect();
    let RGBColor(r, g, b) = colour;
    for piece in lines.chunks(PIECE) {
        let group = groups(piece);
        let count = group.iter().max().map_or(0, |m| m + 1);
        for k in 0..count {
            let _ = write!(
                out,
                "<path fill=\"none\" opacity=\"1\" stroke=\"#{r:02X}{g:02X}{b:02X}\" stroke-width=\"{width}\" d=\""
            );
            for (line, _) in piece.iter().zip(&group).filter(|(_, &g)| g == k) {
                for (n, &(x, y)) in line.points.iter().enumerate() {
                    out.push(if n == 0 { 'M' } else { 'L' });
                    push_int(out, x);
                    out.push(' ');
                    push_int(out, y);
                }
            }
            out.push_str("\"/>\n");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(points: &[(i32, i32)], width: u32) -> Line {
        Line::new(points.to_vec(), width)
    }

    #[test]
    fn a_sharp_join_reaches_as_far_as_its_miter() {
        assert_eq!(reach(&[(0, 0), (10, 0), (20, 0)], 3), 1.5);
        // A right angle: the miter's tip is sqrt(2) half widths from the corner.
        assert!((reach(&[(0, 0), (10, 0), (10, 10)], 4) - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        // Sharper than the limit: bevelled, half the width.
        assert_eq!(reach(&[(0, 0), (10, 0), (0, 1)], 4), 2.0);
        assert_eq!(reach(&[(0, 0), (0, 0), (5, 0)], 1), 1.0);
    }

    #[test]
    fn lines_that_may_touch_go_into_later_groups() {
        let a = line(&[(0, 0), (10, 0)], 3);
        let near = line(&[(14, 0), (24, 0)], 3);
        let far = line(&[(17, 0), (27, 0)], 3);
        let crossing = line(&[(5, -5), (5, 5)], 3);
        assert!(may_touch(&a, &near));
        assert!(!may_touch(&a, &far));
        assert!(may_touch(&a, &crossing));
        assert_eq!(groups(&[a, far, crossing]), vec![0, 0, 1]);
    }
}
