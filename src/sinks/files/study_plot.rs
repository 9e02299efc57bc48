//! A study's report figure as SVG and PNG: on the left the family of mount-amplitude curves
//! coloured along the varied parameter with a colour bar, on the right every case's maxima
//! against the parameter (peak frequency above, peak amplitude below), one series per mode.

use crate::figure::study::StudyFigure;
use crate::figure::{colour, colour_along};
use crate::sinks::files::plot::{svg_to_png_bytes, PlotError};
use std::fmt::Write;
use std::path::Path;

pub const SIZE: (u32, u32) = (1500, 640);

/// A plot frame in pixels and the data range it shows.
#[derive(Clone, Copy)]
struct Frame {
    px: [f64; 4],
    x: [f64; 2],
    y: [f64; 2],
    log_x: bool,
}

impl Frame {
    fn to(&self, x: f64, y: f64) -> (f64, f64) {
        let tx = if self.log_x {
            (x / self.x[0]).ln() / (self.x[1] / self.x[0]).ln()
        } else {
            (x - self.x[0]) / (self.x[1] - self.x[0])
        };
        let ty = (y - self.y[0]) / (self.y[1] - self.y[0]);
        (self.px[0] + tx * (self.px[2] - self.px[0]), self.px[3] - ty * (self.px[3] - self.px[1]))
    }
}

/// Round tick values inside `range` (about five).
pub fn ticks(range: [f64; 2]) -> Vec<f64> {
    let span = range[1] - range[0];
    if !(span.is_finite() && span > 0.0) {
        return vec![range[0]];
    }
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|k| k * mag).find(|s| span / s <= 6.0).unwrap_or(10.0 * mag);
    let first = (range[0] / step).ceil() as i64;
    let last = (range[1] / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A value with at most four significant digits (`47568.285` -> `47570`).
fn label(v: f64) -> String {
    let v = if v == 0.0 {
        0.0
    } else {
        let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
        (v * scale).round() / scale
    };
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-2) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn rgb(c: [u8; 3]) -> String {
    format!("rgb({},{},{})", c[0], c[1], c[2])
}

/// Frame, ticks, grid and axis titles of one panel.
fn axes(svg: &mut String, f: &Frame, x_title: &str, y_title: &str, x_ticks: &[f64]) {
    let [l, t, r, b] = f.px;
    let _ = writeln!(
        svg,
        r#"<rect x="{l}" y="{t}" width="{}" height="{}" fill="none" stroke="black" stroke-width="1"/>"#,
        r - l,
        b - t
    );
    for &x in x_ticks {
        let (px, _) = f.to(x, f.y[0]);
        let _ = writeln!(
            svg,
            r##"<line x1="{px:.1}" y1="{t}" x2="{px:.1}" y2="{b}" stroke="#ddd"/><text x="{px:.1}" y="{}" font-size="15" text-anchor="middle">{}</text>"##,
            b + 20.0,
            label(x)
        );
    }
    for y in ticks(f.y) {
        let (_, py) = f.to(f.x[0], y);
        let _ = writeln!(
            svg,
            r##"<line x1="{l}" y1="{py:.1}" x2="{r}" y2="{py:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" font-size="15" text-anchor="end">{}</text>"##,
            l - 6.0,
            py + 5.0,
            label(y)
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="17" text-anchor="middle">{x_title}</text>"#,
        (l + r) / 2.0,
        b + 44.0
    );
    let (cx, cy) = (l - 62.0, (t + b) / 2.0);
    let _ = writeln!(
        svg,
        r#"<text x="{cx}" y="{cy}" font-size="17" text-anchor="middle" transform="rotate(-90 {cx} {cy})">{y_title}</text>"#
    );
}

fn polyline(svg: &mut String, f: &Frame, pts: impl Iterator<Item = (f64, f64)>, stroke: &str, width: f64) {
    let d: Vec<String> = pts.map(|(x, y)| f.to(x, y)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
    if d.len() > 1 {
        let _ = writeln!(
            svg,
            r#"<polyline points="{}" fill="none" stroke="{stroke}" stroke-width="{width}" stroke-linejoin="round"/>"#,
            d.join(" ")
        );
    }
}

/// The family of curves with the colour bar.
fn family(svg: &mut String, fig: &StudyFigure) {
    let f = Frame { px: [100.0, 70.0, 800.0, 560.0], x: fig.freq_range_hz, y: fig.x_range_pp_mm, log_x: false };
    axes(svg, &f, "frequency (Hz)", "mount amplitude X (mm p-p)", &ticks(f.x));
    let _ = writeln!(
        svg,
        r#"<svg x="100" y="70" width="700" height="490" overflow="hidden"><g transform="translate(-100 -70)">"#
    );
    for c in &fig.curves {
        let stroke = rgb(colour_along(c.t));
        for piece in &c.pieces {
            polyline(svg, &f, piece.iter().map(|p| (p[0], p[1])), &stroke, 1.6);
        }
        for m in &c.maxima {
            let (x, y) = f.to(m[0], m[1]);
            let _ = writeln!(
                svg,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="none" stroke="{stroke}" stroke-width="1.2"/>"#
            );
        }
    }
    let _ = writeln!(svg, "</g></svg>");
    // The colour bar: the parameter from bottom (low) to top (high).
    let (l, t, w, h) = (830.0, 70.0, 22.0, 490.0);
    let _ = writeln!(svg, r#"<defs><linearGradient id="bar" x1="0" y1="1" x2="0" y2="0">"#);
    for k in 0..=10 {
        let _ = writeln!(
            svg,
            r#"<stop offset="{}" stop-color="{}"/>"#,
            k as f64 / 10.0,
            rgb(colour_along(k as f64 / 10.0))
        );
    }
    let _ = writeln!(
        svg,
        r#"</linearGradient></defs><rect x="{l}" y="{t}" width="{w}" height="{h}" fill="url(#bar)" stroke="black"/>"#
    );
    let bar = Frame { px: [l, t, l + w, t + h], x: [0.0, 1.0], y: fig.value_range, log_x: false };
    let values: Vec<f64> = if fig.log {
        (0..=4).map(|k| fig.value_range[0] * (fig.value_range[1] / fig.value_range[0]).powf(k as f64 / 4.0)).collect()
    } else {
        ticks(fig.value_range)
    };
    for v in values {
        let y = if fig.log {
            t + h - h * (v / fig.value_range[0]).ln() / (fig.value_range[1] / fig.value_range[0]).ln()
        } else {
            bar.to(0.0, v).1
        };
        let _ = writeln!(
            svg,
            r#"<line x1="{}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="black"/><text x="{}" y="{:.1}" font-size="15">{}</text>"#,
            l + w,
            l + w + 5.0,
            l + w + 8.0,
            y + 5.0,
            label(v)
        );
    }
    let (cx, cy) = (l + w + 100.0, t + h / 2.0);
    let _ = writeln!(
        svg,
        r#"<text x="{cx}" y="{cy}" font-size="17" text-anchor="middle" transform="rotate(-90 {cx} {cy})">{}</text>"#,
        fig.parameter
    );
}

/// Dash patterns of the maxima lines of a grid's combinations of the other fields.
const DASHES: [&str; 5] = ["none", "7 4", "2 3", "9 3 2 3", "12 6"];

/// Peak frequency and amplitude of every mode against the parameter.
fn maxima(svg: &mut String, fig: &StudyFigure) {
    let pad = |r: [f64; 2]| {
        let d = (r[1] - r[0]).abs().max(r[1].abs() * 0.05).max(1e-9);
        [r[0] - 0.05 * d, r[1] + 0.05 * d]
    };
    let range = |k: usize| {
        let vals = fig.maxima.iter().flat_map(|s| s.points.iter().map(move |p| p[k]));
        pad(vals.fold([f64::INFINITY, f64::NEG_INFINITY], |a, v| [a[0].min(v), a[1].max(v)]))
    };
    let xr = if fig.value_range[1] > fig.value_range[0] { fig.value_range } else { pad(fig.value_range) };
    let x_ticks: Vec<f64> =
        if fig.log { (0..=3).map(|k| xr[0] * (xr[1] / xr[0]).powf(k as f64 / 3.0)).collect() } else { ticks(xr) };
    // A grid's other fields: one dash pattern per combination, keyed below the modes.
    let mut others: Vec<&str> = fig.maxima.iter().map(|s| s.others.as_str()).collect();
    others.sort();
    others.dedup();
    let panels = [
        (1, [1080.0, 70.0, 1470.0, 290.0], "peak frequency (Hz)", ""),
        (2, [1080.0, 370.0, 1470.0, 560.0], "peak X (mm p-p)", fig.parameter.as_str()),
    ];
    for (k, px, y_title, x_title) in panels {
        if fig.maxima.is_empty() {
            continue;
        }
        let f = Frame { px, x: xr, y: range(k), log_x: fig.log };
        axes(svg, &f, x_title, y_title, &x_ticks);
        for s in &fig.maxima {
            let stroke = rgb(colour(s.mode.unwrap_or(0).saturating_sub(1)));
            let mut pts: Vec<(f64, f64)> = s.points.iter().map(|p| (p[0], p[k])).collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let dash = DASHES[others.iter().position(|o| *o == s.others).unwrap_or(0) % DASHES.len()];
            polyline(svg, &f, pts.iter().copied(), &format!("{stroke}\" stroke-dasharray=\"{dash}"), 1.2);
            for (x, y) in pts {
                let (x, y) = f.to(x, y);
                let _ = writeln!(svg, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="{stroke}"/>"#);
            }
        }
    }
    // Mode key.
    let mut modes: Vec<Option<usize>> = fig.maxima.iter().map(|s| s.mode).collect();
    modes.dedup();
    for (i, m) in modes.iter().enumerate() {
        let x = 1090.0 + 110.0 * i as f64;
        let stroke = rgb(colour(m.unwrap_or(0).saturating_sub(1)));
        let name = m.map_or("mode ?".to_string(), |m| format!("mode {m}"));
        let _ = writeln!(
            svg,
            r#"<circle cx="{x}" cy="318" r="4" fill="{stroke}"/><text x="{}" y="323" font-size="15">{name}</text>"#,
            x + 9.0
        );
    }
    if others.len() > 1 {
        for (i, o) in others.iter().enumerate().take(DASHES.len()) {
            let x = 1090.0 + 250.0 * i as f64;
            let _ = writeln!(
                svg,
                r#"<line x1="{x}" y1="343" x2="{}" y2="343" stroke="black" stroke-dasharray="{}"/><text x="{}" y="348" font-size="14">{}</text>"#,
                x + 28.0,
                DASHES[i],
                x + 33.0,
                xml_escape(o)
            );
        }
    }
}

/// The figure as an SVG document of [`SIZE`].
pub fn render_svg(fig: &StudyFigure) -> String {
    let (w, h) = SIZE;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, sans-serif">
<rect width="{w}" height="{h}" fill="white"/>
<text x="16" y="34" font-size="21" font-weight="bold">{}</text>
"#,
        xml_escape(&fig.title)
    );
    family(&mut svg, fig);
    maxima(&mut svg, fig);
    svg.push_str("</svg>\n");
    svg
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Writes `DIR/<id>.svg` and `DIR/<id>.png`; returns their paths.
pub fn write_files(fig: &StudyFigure, dir: &Path) -> Result<Vec<std::path::PathBuf>, PlotError> {
    let svg = render_svg(fig);
    let (svg_path, png_path) = (dir.join(format!("{}.svg", fig.id)), dir.join(format!("{}.png", fig.id)));
    let write = |p: &Path, bytes: &[u8]| {
        super::atomic::write_atomic(p, bytes).map_err(|source| PlotError::Write { path: p.to_path_buf(), source })
    };
    write(&svg_path, svg.as_bytes())?;
    write(&png_path, &svg_to_png_bytes(&svg, SIZE, &png_path)?)?;
    Ok(vec![svg_path, png_path])
}
