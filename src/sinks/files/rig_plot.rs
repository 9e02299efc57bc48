//! A rig comparison as SVG and PNG: one column per measured response; above, the record's
//! points over the model's stepped prediction for each sweep direction (the model's jumps as
//! dashed verticals, the record's as dotted ones), below, the residual `20 log10(model /
//! measured)` in dB.

use crate::analysis::rig::compare::Comparison;
use crate::analysis::rig::predict::RigJump;
use crate::sinks::files::plot::{svg_to_png_bytes, PlotError};
use crate::sinks::files::study_plot::ticks;
use std::fmt::Write;
use std::path::{Path, PathBuf};

const PANEL_W: f64 = 640.0;
const TOP_H: f64 = 380.0;
const BOTTOM_H: f64 = 190.0;

fn colour(up: bool) -> &'static str {
    if up {
        "#0072b2"
    } else {
        "#d55e00"
    }
}

struct Frame {
    px: [f64; 4],
    x: [f64; 2],
    y: [f64; 2],
}

impl Frame {
    fn to(&self, x: f64, y: f64) -> (f64, f64) {
        let tx = (x - self.x[0]) / (self.x[1] - self.x[0]);
        let ty = (y - self.y[0]) / (self.y[1] - self.y[0]);
        (self.px[0] + tx * (self.px[2] - self.px[0]), self.px[3] - ty * (self.px[3] - self.px[1]))
    }

    fn axes(&self, svg: &mut String, x_title: &str, y_title: &str) {
        let [x0, y0, x1, y1] = self.px;
        let _ = writeln!(
            svg,
            r##"<rect x="{x0}" y="{y0}" width="{}" height="{}" fill="none" stroke="#888"/>"##,
            x1 - x0,
            y1 - y0
        );
        for t in ticks(self.x) {
            let (x, _) = self.to(t, self.y[0]);
            let _ = writeln!(
                svg,
                r##"<line x1="{x:.1}" y1="{y1}" x2="{x:.1}" y2="{}" stroke="#888"/><text x="{x:.1}" y="{}" font-size="12" text-anchor="middle">{}</text>"##,
                y1 + 5.0,
                y1 + 19.0,
                fmt(t)
            );
        }
        for t in ticks(self.y) {
            let (_, y) = self.to(self.x[0], t);
            let _ = writeln!(
                svg,
                r##"<line x1="{}" y1="{y:.1}" x2="{x0}" y2="{y:.1}" stroke="#888"/><line x1="{x0}" y1="{y:.1}" x2="{x1}" y2="{y:.1}" stroke="#eee"/><text x="{}" y="{:.1}" font-size="12" text-anchor="end">{}</text>"##,
                x0 - 5.0,
                x0 - 8.0,
                y + 4.0,
                fmt(t)
            );
        }
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{}" font-size="13" text-anchor="middle">{}</text>"#,
            0.5 * (x0 + x1),
            y1 + 36.0,
            esc(x_title)
        );
        let _ = writeln!(svg, r#"<text x="{x0}" y="{}" font-size="13">{}</text>"#, y0 - 8.0, esc(y_title));
    }
}

fn fmt(v: f64) -> String {
    let s = format!("{:.3}", (v * 1e6).round() / 1e6);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn range(values: impl Iterator<Item = f64>, zero: bool) -> [f64; 2] {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let lo = if zero { lo.min(0.0) } else { lo };
    let d = (hi - lo).max(1e-9);
    [lo - 0.04 * d, hi + 0.06 * d]
}

fn polyline(svg: &mut String, f: &Frame, pts: &[(f64, f64)], stroke: &str, width: f64) {
    let p: Vec<String> = pts.iter().map(|&(x, y)| f.to(x, y)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
    if p.len() > 1 {
        let _ = writeln!(
            svg,
            r#"<polyline points="{}" fill="none" stroke="{stroke}" stroke-width="{width}"/>"#,
            p.join(" ")
        );
    }
}

fn jump_marks(svg: &mut String, f: &Frame, jumps: &[RigJump], dash: &str) {
    for j in jumps {
        let up = j.sweep.label() != "down";
        let (x, _) = f.to(j.freq_hz, f.y[0]);
        let _ = writeln!(
            svg,
            r#"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="{}" stroke-dasharray="{dash}" stroke-width="1.2"/>"#,
            f.px[1],
            f.px[3],
            colour(up)
        );
    }
}

/// The figure as SVG, and its size.
pub fn render_svg(title: &str, c: &Comparison) -> (String, (u32, u32)) {
    let mut names: Vec<(String, &str)> = Vec::new();
    for r in &c.responses {
        if !names.iter().any(|(n, _)| *n == r.name) {
            names.push((r.name.clone(), r.unit));
        }
    }
    let width = (90.0 + names.len() as f64 * (PANEL_W + 90.0)) as u32;
    let height = (70.0 + TOP_H + 70.0 + BOTTOM_H + 90.0) as u32;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="DejaVu Sans, sans-serif">
<rect width="{width}" height="{height}" fill="white"/>
<text x="16" y="30" font-size="19" font-weight="bold">{}</text>
<text x="16" y="52" font-size="13">points: record; lines: model's stepped prediction; blue up, orange down; dashed: model's jumps, dotted: record's</text>
"#,
        esc(title)
    );
    let freq = range(c.steps.iter().flat_map(|s| s.freq_hz.iter().copied()), false);
    for (ci, (name, unit)) in names.iter().enumerate() {
        let x0 = 90.0 + ci as f64 * (PANEL_W + 90.0);
        let values = c.steps.iter().flat_map(|s| s.measured[ci].iter().chain(&s.model[ci]).flatten().copied());
        let top = Frame { px: [x0, 90.0, x0 + PANEL_W, 90.0 + TOP_H], x: freq, y: range(values, true) };
        top.axes(&mut svg, "frequency (Hz)", &format!("{name} ({unit})"));
        let res = c.steps.iter().flat_map(|s| s.residual_db[ci].iter().flatten().copied());
        let bottom = Frame {
            px: [x0, 90.0 + TOP_H + 70.0, x0 + PANEL_W, 90.0 + TOP_H + 70.0 + BOTTOM_H],
            x: freq,
            y: range(res, true),
        };
        bottom.axes(&mut svg, "frequency (Hz)", &format!("{name}: 20 log10(model / measured) (dB)"));
        for s in &c.steps {
            let up = s.freq_hz.first() <= s.freq_hz.last();
            let model: Vec<(f64, f64)> =
                s.freq_hz.iter().zip(&s.model[ci]).filter_map(|(f, v)| v.map(|v| (*f, v))).collect();
            polyline(&mut svg, &top, &model, colour(up), 1.6);
            for (f, v) in s.freq_hz.iter().zip(&s.measured[ci]).filter_map(|(f, v)| v.map(|v| (*f, v))) {
                let (x, y) = top.to(f, v);
                let _ =
                    writeln!(svg, r#"<circle cx="{x:.1}" cy="{y:.1}" r="2.2" fill="none" stroke="{}"/>"#, colour(up));
            }
            for (f, v) in s.freq_hz.iter().zip(&s.residual_db[ci]).filter_map(|(f, v)| v.map(|v| (*f, v))) {
                let (x, y) = bottom.to(f, v);
                let _ = writeln!(svg, r#"<circle cx="{x:.1}" cy="{y:.1}" r="1.8" fill="{}"/>"#, colour(up));
            }
        }
        jump_marks(&mut svg, &top, &c.model_jumps, "6 4");
        jump_marks(&mut svg, &top, &c.measured_jumps, "2 3");
        let (_, zero) = bottom.to(freq[0], 0.0);
        let _ =
            writeln!(svg, r##"<line x1="{x0}" y1="{zero:.1}" x2="{}" y2="{zero:.1}" stroke="#444"/>"##, x0 + PANEL_W);
    }
    svg.push_str("</svg>\n");
    (svg, (width, height))
}

/// Writes `DIR/rig.svg` and `DIR/rig.png`; returns their paths.
pub fn write_files(title: &str, c: &Comparison, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let (svg, size) = render_svg(title, c);
    let (svg_path, png_path) = (dir.join("rig.svg"), dir.join("rig.png"));
    let write = |p: &Path, bytes: &[u8]| {
        super::atomic::write_atomic(p, bytes).map_err(|source| PlotError::Write { path: p.to_path_buf(), source })
    };
    write(&svg_path, svg.as_bytes())?;
    write(&png_path, &svg_to_png_bytes(&svg, size, &png_path)?)?;
    Ok(vec![svg_path, png_path])
}
