//! A study's report figure as SVG and PNG: on the left the family of mount-amplitude curves
//! coloured along the varied parameter with a colour bar, on the right every case's maxima
//! against the parameter (peak frequency above, peak amplitude below), one series per mode;
//! under both the key: the modes' colours and, for a grid, the other fields' dash patterns.

use crate::figure::study::StudyFigure;
use crate::figure::{colour, colour_along};
use crate::sinks::files::plot::{svg_to_png_bytes, PlotError};
use std::fmt::Write;
use std::path::Path;

/// The image size without the key rows (each adds [`KEY_ROW`]).
pub const SIZE: (u32, u32) = (1500, 640);
const KEY_ROW: f64 = 24.0;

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

/// Ticks of a log axis: 1, 2 and 5 x 10^k inside `range` (only 1 x 10^k where those are
/// many); a range narrower than that gets [`ticks`].
pub fn log_ticks(range: [f64; 2]) -> Vec<f64> {
    if !(range[0] > 0.0 && range[1] > range[0] && range[1].is_finite()) {
        return ticks(range);
    }
    let (lo, hi) = (range[0] * (1.0 - 1e-9), range[1] * (1.0 + 1e-9));
    let decades = range[0].log10().floor() as i32..=range[1].log10().ceil() as i32;
    let all: Vec<f64> =
        decades.flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e))).filter(|v| (lo..=hi).contains(v)).collect();
    if all.len() < 2 {
        return ticks(range);
    }
    if all.len() > 7 {
        let ones: Vec<f64> = all.iter().copied().filter(|v| (v.log10() - v.log10().round()).abs() < 1e-9).collect();
        if ones.len() >= 2 {
            return ones;
        }
    }
    all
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
fn family(svg: &mut String, fig: &StudyFigure, others: &[&str]) {
    let f = Frame { px: [100.0, 70.0, 800.0, 560.0], x: fig.freq_range_hz, y: fig.x_range_pp_mm, log_x: false };
    axes(svg, &f, "frequency (Hz)", "mount amplitude X (mm p-p)", &ticks(f.x));
    let _ = writeln!(
        svg,
        r#"<svg x="100" y="70" width="700" height="490" overflow="hidden"><g transform="translate(-100 -70)">"#
    );
    for c in &fig.curves {
        let stroke = rgb(colour_along(c.t));
        let dashed = format!("{stroke}\" stroke-dasharray=\"{}", dash_of(others, &c.others));
        for piece in &c.pieces {
            polyline(svg, &f, piece.iter().map(|p| (p[0], p[1])), &dashed, 1.6);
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
    let values: Vec<f64> = if fig.log { log_ticks(fig.value_range) } else { ticks(fig.value_range) };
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
        xml_escape(&fig.parameter_label)
    );
}

/// Dash patterns of the maxima lines of a grid's combinations of the other fields.
const DASHES: [&str; 5] = ["none", "7 4", "2 3", "9 3 2 3", "12 6"];

/// The dash pattern of a grid's combination `o` of the other fields.
fn dash_of(others: &[&str], o: &str) -> &'static str {
    DASHES[others.iter().position(|x| *x == o).unwrap_or(0) % DASHES.len()]
}

/// A grid's combinations of the other fields with their labels, in the cases' order (one: no
/// dashes).
fn others_of(fig: &StudyFigure) -> Vec<(&str, &str)> {
    let mut others: Vec<(&str, &str)> = Vec::new();
    for c in &fig.curves {
        if !others.iter().any(|o| o.0 == c.others) {
            let label = fig.maxima.iter().find(|s| s.others == c.others).map_or("", |s| s.others_label.as_str());
            others.push((c.others.as_str(), label));
        }
    }
    others
}

/// Peak frequency and amplitude of every mode against the parameter.
fn maxima(svg: &mut String, fig: &StudyFigure, others: &[&str]) {
    let pad = |r: [f64; 2]| {
        let d = (r[1] - r[0]).abs().max(r[1].abs() * 0.05).max(1e-9);
        [r[0] - 0.05 * d, r[1] + 0.05 * d]
    };
    let range = |k: usize| {
        let vals = fig.maxima.iter().flat_map(|s| s.points.iter().map(move |p| p[k]));
        pad(vals.fold([f64::INFINITY, f64::NEG_INFINITY], |a, v| [a[0].min(v), a[1].max(v)]))
    };
    let xr = if fig.value_range[1] > fig.value_range[0] { fig.value_range } else { pad(fig.value_range) };
    let x_ticks: Vec<f64> = if fig.log { log_ticks(xr) } else { ticks(xr) };
    let x_title = xml_escape(&fig.parameter_label);
    let panels = [
        (1, [1080.0, 70.0, 1470.0, 290.0], "peak frequency (Hz)", ""),
        (2, [1080.0, 370.0, 1470.0, 560.0], "peak X (mm p-p)", x_title.as_str()),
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
            let dash = dash_of(others, &s.others);
            polyline(svg, &f, pts.iter().copied(), &format!("{stroke}\" stroke-dasharray=\"{dash}"), 1.2);
            for (x, y) in pts {
                let (x, y) = f.to(x, y);
                let _ = writeln!(svg, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="{stroke}"/>"#);
            }
        }
    }
}

/// One entry of the key: a mode's colour or a combination's dash pattern, and its text.
enum KeyEntry {
    Mode([u8; 3], String),
    Dash(&'static str, String),
}

/// The key under the panels: the modes (every one plotted), then a grid's dash patterns, each
/// group flowed onto rows of the image's width; returns the rows' SVG and their count.
fn key(fig: &StudyFigure, others: &[(&str, &str)]) -> (String, usize) {
    let mut modes: Vec<Option<usize>> = fig.maxima.iter().map(|s| s.mode).collect();
    modes.sort();
    modes.dedup();
    let mode_entries = modes.iter().map(|m| {
        let name = m.map_or("mode ?".to_string(), |m| format!("mode {m}"));
        KeyEntry::Mode(colour(m.unwrap_or(0).saturating_sub(1)), name)
    });
    let dash_entries =
        others.iter().enumerate().map(|(i, (_, label))| KeyEntry::Dash(DASHES[i % DASHES.len()], label.to_string()));
    let groups: Vec<(&str, Vec<KeyEntry>)> = vec![
        ("modes:", mode_entries.collect()),
        ("line style:", if others.len() > 1 { dash_entries.collect() } else { Vec::new() }),
    ];
    let (mut svg, mut rows) = (String::new(), 0usize);
    let (left, right) = (100.0, SIZE.0 as f64 - 16.0);
    // A rough width of DejaVu Sans at 15 px, enough to keep entries apart.
    let width_of = |t: &str| 8.6 * t.chars().count() as f64;
    for (title, entries) in groups.iter().filter(|(_, e)| !e.is_empty()) {
        let mut y = SIZE.1 as f64 + rows as f64 * KEY_ROW;
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}" font-size="15" text-anchor="end">{title}</text>"#,
            left - 8.0,
            y + 5.0
        );
        rows += 1;
        let mut x = left;
        for e in entries {
            let (mark, text) = match e {
                KeyEntry::Mode(_, t) => (12.0, t),
                KeyEntry::Dash(_, t) => (34.0, t),
            };
            let w = mark + width_of(text) + 24.0;
            if x > left && x + w > right {
                (x, y, rows) = (left, y + KEY_ROW, rows + 1);
            }
            match e {
                KeyEntry::Mode(c, _) => {
                    let _ = write!(svg, r#"<circle cx="{}" cy="{y}" r="4" fill="{}"/>"#, x + 4.0, rgb(*c));
                }
                KeyEntry::Dash(d, _) => {
                    let _ = write!(
                        svg,
                        r#"<line x1="{x}" y1="{y}" x2="{}" y2="{y}" stroke="black" stroke-width="1.4" stroke-dasharray="{d}"/>"#,
                        x + 28.0
                    );
                }
            }
            let _ =
                writeln!(svg, r#"<text x="{}" y="{}" font-size="15">{}</text>"#, x + mark, y + 5.0, xml_escape(text));
            x += w;
        }
    }
    (svg, rows)
}

/// The image size of `fig`: [`SIZE`] and its key's rows.
pub fn size_of(fig: &StudyFigure) -> (u32, u32) {
    let rows = key(fig, &others_of(fig)).1;
    (SIZE.0, SIZE.1 + (rows as f64 * KEY_ROW) as u32 + if rows > 0 { 8 } else { 0 })
}

/// The figure as an SVG document of [`size_of`].
pub fn render_svg(fig: &StudyFigure) -> String {
    let (w, h) = size_of(fig);
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, sans-serif">
<rect width="{w}" height="{h}" fill="white"/>
<text x="16" y="34" font-size="21" font-weight="bold">{}</text>
"#,
        xml_escape(&fig.title)
    );
    let others = others_of(fig);
    let keys: Vec<&str> = others.iter().map(|o| o.0).collect();
    family(&mut svg, fig, &keys);
    maxima(&mut svg, fig, &keys);
    svg.push_str(&key(fig, &others).0);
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
    write(&png_path, &svg_to_png_bytes(&svg, size_of(fig), &png_path)?)?;
    Ok(vec![svg_path, png_path])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::study::{MaximaSeries, StudyCurve};

    #[test]
    fn log_ticks_fall_on_1_2_5() {
        assert_eq!(log_ticks([1e6, 5e6]), vec![1e6, 2e6, 5e6]);
        assert_eq!(log_ticks([1.3e4, 9e5]), vec![2e4, 5e4, 1e5, 2e5, 5e5]);
        assert_eq!(log_ticks([1e2, 1e7]), vec![1e2, 1e3, 1e4, 1e5, 1e6, 1e7]);
    }

    /// Six modes and two combinations of a second field: every mode in the key, inside the
    /// image; the combinations' curves drawn with different dashes and keyed by label.
    #[test]
    fn the_key_holds_every_mode_and_each_combination() {
        let curve = |index, others: &str| StudyCurve {
            index,
            value: 150.0 + 60.0 * index as f64,
            t: index as f64,
            pieces: vec![vec![[1.0, 0.1], [2.0, 0.2]]],
            maxima: vec![],
            label: String::new(),
            others: others.into(),
            backbones: vec![],
        };
        let series = |mode, others: &str, label: &str| MaximaSeries {
            mode: Some(mode),
            others: others.into(),
            others_label: label.into(),
            points: vec![[150.0, 1.0, 0.5], [210.0, 2.0, 0.6]],
        };
        let (a, b) = ("body.engine.inertia_kg_m2 = 7.0", "body.engine.inertia_kg_m2 = 11.0");
        let fig = StudyFigure {
            id: "study".into(),
            title: "t".into(),
            parameter: "body.engine.mass_kg".into(),
            parameter_label: "mass (kg)".into(),
            value_range: [150.0, 210.0],
            log: false,
            freq_range_hz: [1.0, 2.0],
            x_range_pp_mm: [0.0, 1.0],
            curves: vec![curve(0, a), curve(1, b)],
            maxima: (1..=6)
                .flat_map(|m| [series(m, a, "inertia = 7 kg m²"), series(m, b, "inertia = 11 kg m²")])
                .collect(),
        };
        let svg = render_svg(&fig);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        for m in 1..=6 {
            let name = format!("mode {m}");
            let node = doc.descendants().find(|n| n.text() == Some(name.as_str())).expect(&name);
            let x: f64 = node.attribute("x").unwrap().parse().unwrap();
            assert!(x + 60.0 < SIZE.0 as f64, "{name} at x = {x}");
        }
        assert!(svg.contains("inertia = 7 kg m²") && svg.contains("inertia = 11 kg m²"));
        let family_dashes: std::collections::BTreeSet<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke-width") == Some("1.6"))
            .filter_map(|n| n.attribute("stroke-dasharray"))
            .collect();
        assert_eq!(family_dashes.len(), 2, "{family_dashes:?}");
        assert!(size_of(&fig).1 > SIZE.1);
    }
}
