//! The decoupling table of a mounting system as report files: `decoupling.svg` / `.png` (modes
//! as rows, coordinates as columns, each cell its kinetic-energy % shaded by size) and
//! `decoupling.csv` (`mode`, `freq_hz`, one column of energy fractions per coordinate).

use crate::analysis::decoupling::DecouplingTable;
use crate::sinks::files::plot::{svg_to_png_bytes, PlotError};
use std::fmt::Write;
use std::path::{Path, PathBuf};

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Words that wrap to lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split_whitespace() {
        let last = lines.last_mut().expect("one line");
        if !last.is_empty() && last.len() + 1 + word.len() > width {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    lines
}

/// The table as an SVG of `size` pixels.
pub fn render_svg(title: &str, t: &DecouplingTable) -> (String, (u32, u32)) {
    let (cell_w, cell_h, left, top) = (118.0, 40.0, 190.0, 120.0);
    let cols = t.coordinates.len();
    let w = (left + cell_w * cols as f64 + 30.0).max(760.0);
    let note = wrap(&format!("Kinetic energy % per coordinate; {}.", t.modes_at), ((w - 40.0) / 8.5) as usize);
    let h = top + cell_h * t.modes.len() as f64 + 30.0 + 20.0 * note.len() as f64;
    let (wi, hi) = (w.ceil() as u32, h.ceil() as u32);
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{wi}" height="{hi}" viewBox="0 0 {wi} {hi}" font-family="DejaVu Sans, sans-serif">
<rect width="{wi}" height="{hi}" fill="white"/>
<text x="16" y="34" font-size="21" font-weight="bold">{}</text>
<text x="16" y="{}" font-size="16" font-weight="bold">mode</text><text x="{}" y="{}" font-size="16" font-weight="bold" text-anchor="end">Hz</text>
"#,
        xml_escape(title),
        top - 14.0,
        left - 16.0,
        top - 14.0
    );
    for (j, c) in t.coordinates.iter().enumerate() {
        let x = left + cell_w * (j as f64 + 0.5);
        let _ = writeln!(
            svg,
            r#"<text x="{x:.1}" y="{:.1}" font-size="15" text-anchor="middle">{}</text>"#,
            top - 14.0,
            xml_escape(c)
        );
    }
    for (r, (m, row)) in t.modes.iter().zip(&t.energy).enumerate() {
        let y = top + cell_h * r as f64;
        let _ = writeln!(
            svg,
            r#"<text x="16" y="{:.1}" font-size="16">{}</text><text x="{:.1}" y="{:.1}" font-size="16" text-anchor="end">{:.2}</text>"#,
            y + 26.0,
            r + 1,
            left - 16.0,
            y + 26.0,
            m.freq_hz
        );
        for (j, e) in row.iter().enumerate() {
            let x = left + cell_w * j as f64;
            // White at 0 %, deep blue at 100 %.
            let s = e.clamp(0.0, 1.0);
            let shade = |a: f64| (255.0 - (255.0 - a) * s).round() as u8;
            let (cr, cg, cb) = (shade(30.0), shade(80.0), shade(170.0));
            let ink = if s > 0.55 { "white" } else { "black" };
            // -0.04 % reads as 0.0, not -0.0
            let percent = if (100.0 * e).abs() < 0.05 { 0.0 } else { 100.0 * e };
            let _ = writeln!(
                svg,
                r##"<rect x="{x:.1}" y="{y:.1}" width="{cell_w}" height="{cell_h}" fill="rgb({cr},{cg},{cb})" stroke="#bbb"/><text x="{:.1}" y="{:.1}" font-size="15" text-anchor="middle" fill="{ink}"{}>{:.1}</text>"##,
                x + cell_w / 2.0,
                y + 26.0,
                if *e == row.iter().cloned().fold(f64::NEG_INFINITY, f64::max) { r#" font-weight="bold""# } else { "" },
                percent
            );
        }
    }
    for (k, line) in note.iter().enumerate() {
        let _ = writeln!(
            svg,
            r##"<text x="16" y="{:.1}" font-size="14" fill="#444">{}</text>"##,
            top + cell_h * t.modes.len() as f64 + 30.0 + 20.0 * k as f64,
            xml_escape(line)
        );
    }
    svg.push_str("</svg>\n");
    (svg, (wi, hi))
}

/// `mode,freq_hz,<coordinate>...` with the energy fractions.
pub fn csv(t: &DecouplingTable) -> String {
    let names: Vec<String> = t.coordinates.iter().map(|c| super::export::field(c)).collect();
    let mut out = format!("mode,freq_hz,{}\n", names.join(","));
    for (k, (m, row)) in t.modes.iter().zip(&t.energy).enumerate() {
        let cells: Vec<String> = row.iter().map(|e| format!("{e}")).collect();
        let _ = writeln!(out, "{},{},{}", k + 1, m.freq_hz, cells.join(","));
    }
    out
}

/// Writes `decoupling.svg`, `.png` and `.csv` into `dir`.
pub fn write_files(title: &str, t: &DecouplingTable, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let (svg, size) = render_svg(title, t);
    let paths = [dir.join("decoupling.svg"), dir.join("decoupling.png"), dir.join("decoupling.csv")];
    let write = |p: &Path, bytes: &[u8]| {
        super::atomic::write_atomic(p, bytes).map_err(|source| PlotError::Write { path: p.to_path_buf(), source })
    };
    write(&paths[0], svg.as_bytes())?;
    write(&paths[1], &svg_to_png_bytes(&svg, size, &paths[1])?)?;
    write(&paths[2], csv(t).as_bytes())?;
    Ok(paths.to_vec())
}
