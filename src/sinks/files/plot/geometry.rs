//! Pixel geometry: rectangles, polylines clipped to the plot, points rounded to pixels.

#[derive(Clone, Debug)]
pub(super) struct Rect {
    pub(super) x: i32,
    pub(super) y: i32,
    pub(super) w: u32,
    pub(super) h: u32,
}

/// Clips the segment `a-b` to the rectangle (Liang–Barsky); `None` when outside.
fn clip_segment(a: (f64, f64), b: (f64, f64), r: [f64; 4]) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r[0]), (dx, r[1] - a.0), (-dy, a.1 - r[2]), (dy, r[3] - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    Some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

/// Clips a pixel polyline (gaps as `None`) to the rectangle: the visible runs.
pub(super) fn clip_polyline(points: &[Option<(f64, f64)>], r: [f64; 4]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let inside = |p: (f64, f64)| p.0 >= r[0] && p.0 <= r[1] && p.1 >= r[2] && p.1 <= r[3];
    if points.len() == 1 {
        if let Some(p) = points[0] {
            if inside(p) {
                out.push(vec![p]);
            }
        }
        return out;
    }
    for w in points.windows(2) {
        match (w[0], w[1]) {
            (Some(a), Some(b)) => match clip_segment(a, b, r) {
                Some((ca, cb)) => {
                    if cur.is_empty() {
                        cur.push(ca);
                    } else if cur.last() != Some(&ca) {
                        out.push(std::mem::take(&mut cur));
                        cur.push(ca);
                    }
                    cur.push(cb);
                    if cb != b {
                        out.push(std::mem::take(&mut cur));
                    }
                }
                None => {
                    if !cur.is_empty() {
                        out.push(std::mem::take(&mut cur));
                    }
                }
            },
            _ => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

pub(super) fn to_int(points: &[(f64, f64)]) -> Vec<(i32, i32)> {
    let mut v: Vec<(i32, i32)> = Vec::with_capacity(points.len());
    for p in points {
        let q = (p.0.round() as i32, p.1.round() as i32);
        if v.last() != Some(&q) {
            v.push(q);
        }
    }
    if v.len() == 1 {
        // A dot: keep it visible as a tiny segment.
        v.push((v[0].0 + 1, v[0].1));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_keeps_the_inside() {
        let r = [0.0, 10.0, 0.0, 10.0];
        let runs = clip_polyline(
            &[Some((-5.0, 5.0)), Some((5.0, 5.0)), Some((15.0, 5.0)), None, Some((1.0, 1.0)), Some((2.0, 2.0))],
            r,
        );
        assert_eq!(runs, vec![vec![(0.0, 5.0), (5.0, 5.0), (10.0, 5.0)], vec![(1.0, 1.0), (2.0, 2.0)]]);
    }
}
