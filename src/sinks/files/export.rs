//! A figure's files for reports and scripts: every curve as CSV (long format, units in the
//! column names, values at full precision), a JSON summary with the series metadata, the
//! markdown table, and the SVG and PNG images of [`crate::sinks::files::plot`].
//!
//! Files in `dir` for a figure `id`:
//! - `{id}.csv` when every panel has the same axis units, otherwise `{id}_{panel}.csv` per panel:
//!   `panel,series,label,role,piece,<x column>,<y column>`, one row per point in order;
//! - `{id}_levelset.csv` when the figure has level-set pictures:
//!   `picture,level,label,force_n,branch,isolated,freq_hz,x_pp_mm`;
//! - `{id}.json`, `{id}.md`, `{id}.svg`, `{id}.png` (no images for a figure without panels, such
//!   as a table), and `{id}_levelset.svg`/`.png` for the level-set pictures.

use crate::figure::{Axis, Figure};
use crate::sinks::files::plot::{self, PlotError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("cannot create the output directory {path}: {source} (pick another directory, e.g. with --out, or fix its permissions)")]
    CreateDir { path: PathBuf, source: std::io::Error },
    #[error("the output path {path} exists and is not a directory (pick another directory, e.g. with --out)")]
    NotADirectory { path: PathBuf },
    #[error("cannot write {path}: {source} (check that the directory is writable and the disk not full)")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot serialise the summary of figure {figure}: {source}")]
    Json { figure: String, source: serde_json::Error },
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Column name of an axis, with its unit: `freq_hz`, `magnitude_m_per_n`, `phase_deg`,
/// `x_pp_mm`; `fallback_{unit}` for other units.
pub fn column_name(axis: &Axis, fallback: &str) -> String {
    let unit = axis.unit.trim();
    let label = axis.label.to_lowercase();
    let known = match unit {
        "Hz" => Some("freq_hz".to_string()),
        "rad/s" => Some("freq_rad_per_s".to_string()),
        "m/N" => Some("magnitude_m_per_n".to_string()),
        "deg" | "°" => Some(if label.contains("loss") { "loss_angle_deg" } else { "phase_deg" }.to_string()),
        "mm p-p" => Some("x_pp_mm".to_string()),
        "m p-p" => Some("x_pp_m".to_string()),
        "N/mm" => Some(
            if label.contains('k') || label.contains("stiff") { "stiffness_n_per_mm" } else { "y_n_per_mm" }
                .to_string(),
        ),
        "N/m" => Some("stiffness_n_per_m".to_string()),
        "N" => Some("force_n".to_string()),
        // velocity and acceleration panels: `y_accel_g_0p`, `y_velocity_mm_s_0p` ...
        u => crate::analysis::response_quantity::key_of_unit(u).map(|key| format!("{fallback}_{key}")),
    };
    known.unwrap_or_else(
        || if unit.is_empty() { fallback.to_string() } else { format!("{fallback}_{}", unit_slug(unit)) },
    )
}

/// `N s/m` -> `n_s_per_m`, `mm p-p` -> `mm_pp`.
fn unit_slug(unit: &str) -> String {
    let s = unit.replace("p-p", "pp").replace('/', " per ").to_lowercase();
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c);
        } else if !out.ends_with('_') && !out.is_empty() {
            out.push('_');
        }
    }
    out.trim_end_matches('_').to_string()
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
/// A CSV cell (RFC 4180): quoted, its quotes doubled, where it holds a comma, a quote or a line
/// break (a model's names are column names: a mount `front, left`).
pub(crate) fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn role_name<T: serde::Serialize>(v: T) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

/// The CSV documents of a figure: `(file name, contents)`; one per figure when every panel has
/// the same axis units, else one per panel; plus the level sets'.
pub fn csv_documents(fig: &Figure) -> Vec<(String, String)> {
    let mut docs = Vec::new();
    let same_units = fig.panels.windows(2).all(|w| w[0].x.unit == w[1].x.unit && w[0].y.unit == w[1].y.unit);
    let groups: Vec<(String, Vec<&crate::figure::Panel>)> = if same_units {
        vec![(format!("{}.csv", fig.id), fig.panels.iter().collect())]
    } else {
        fig.panels.iter().map(|p| (format!("{}_{}.csv", fig.id, file_part(&p.id)), vec![p])).collect()
    };
    for (name, panels) in groups {
        let mut text = String::new();
        let (xc, yc) = match panels.first() {
            Some(p) => {
                let (x, mut y) = (column_name(&p.x, "x"), column_name(&p.y, "y"));
                if y == x {
                    y = format!("y_{y}");
                }
                (x, y)
            }
            None => ("x".to_string(), "y".to_string()),
        };
        let _ = writeln!(text, "panel,series,label,role,piece,{xc},{yc}");
        for p in panels {
            for s in &p.series {
                let role = role_name(s.role);
                for (k, piece) in s.pieces.iter().enumerate() {
                    // The columns a piece's rows share, quoted once for all of them.
                    let prefix = format!("{},{},{},{role},{k},", field(&p.id), field(&s.name), field(&s.label));
                    for pt in piece {
                        text.push_str(&prefix);
                        let _ = writeln!(text, "{},{}", pt[0], pt[1]);
                    }
                }
            }
        }
        docs.push((name, text));
    }
    if !fig.level_sets.is_empty() {
        let mut text = String::from("picture,level,label,force_n,branch,isolated,freq_hz,x_pp_mm\n");
        for (i, ls) in fig.level_sets.iter().enumerate() {
            for (j, level) in ls.levels.iter().enumerate() {
                for (k, (iso, branch)) in level.branches.iter().enumerate() {
                    let prefix = format!("{i},{j},{},{},{k},{iso},", field(&level.label), level.force_n);
                    for pt in branch {
                        text.push_str(&prefix);
                        let _ = writeln!(text, "{},{}", pt[0], pt[1]);
                    }
                }
            }
        }
        docs.push((format!("{}_levelset.csv", fig.id), text));
    }
    docs
}

/// A panel id as part of a file name: `b′` (the paper's Fig. 3(b′)) -> `b_prime`, other
/// characters outside `[A-Za-z0-9_-]` -> `_`.
fn file_part(s: &str) -> String {
    let s = s.replace(['′', '\''], "_prime");
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// The JSON document: the figure's summary, its panels' axes and series (name, label, role,
/// style, colour, pieces, points, x and y extent) and the files written.
pub fn json_document(fig: &Figure, files: &[String]) -> serde_json::Value {
    let extent = |s: &crate::figure::Series, k: usize| {
        let v: Vec<f64> = s.pieces.iter().flatten().map(|p| p[k]).filter(|v| v.is_finite()).collect();
        if v.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!([
                v.iter().cloned().fold(f64::INFINITY, f64::min),
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            ])
        }
    };
    let panels: Vec<serde_json::Value> = fig
        .panels
        .iter()
        .map(|p| {
            let series: Vec<serde_json::Value> = p
                .series
                .iter()
                .map(|s| {
                    serde_json::json!({
                        "name": s.name,
                        "label": s.label,
                        "role": s.role,
                        "style": s.style,
                        "colour": s.colour,
                        "pieces": s.pieces.len(),
                        "points": s.point_count(),
                        "x_extent": extent(s, 0),
                        "y_extent": extent(s, 1),
                    })
                })
                .collect();
            serde_json::json!({
                "id": p.id,
                "title": p.title,
                "x": { "label": p.x.label, "unit": p.x.unit, "range": p.x.range, "log": p.x.log, "column": column_name(&p.x, "x") },
                "y": { "label": p.y.label, "unit": p.y.unit, "range": p.y.range, "log": p.y.log, "column": column_name(&p.y, "y") },
                "series": series,
            })
        })
        .collect();
    let level_sets: Vec<serde_json::Value> = fig
        .level_sets
        .iter()
        .map(|ls| {
            serde_json::json!({
                "title": ls.title,
                "freq_range_hz": ls.freq_range_hz,
                "x_range_pp_mm": ls.x_range_pp_mm,
                "levels": ls.levels.iter().map(|l| serde_json::json!({
                    "label": l.label,
                    "force_n": l.force_n,
                    "branches": l.branches.iter().filter(|b| !b.0).count(),
                    "isolated_branches": l.branches.iter().filter(|b| b.0).count(),
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::json!({
        "id": fig.id,
        "title": fig.title,
        "caption": fig.caption,
        "summary": fig.summary,
        "warnings": fig.warnings,
        "agreement": fig.checks,
        "panels": panels,
        "level_sets": level_sets,
        "files": files,
    })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    super::atomic::write_atomic(path, bytes).map_err(|source| ExportError::Write { path: path.to_path_buf(), source })
}

/// Writes every file of `fig` into `dir` (created when missing) and returns their paths: CSV,
/// JSON, markdown, SVG and PNG (and the level-set images when there are level sets).
pub fn write_figure_files(fig: &Figure, dir: &Path) -> Result<Vec<PathBuf>, ExportError> {
    if dir.exists() && !dir.is_dir() {
        return Err(ExportError::NotADirectory { path: dir.to_path_buf() });
    }
    std::fs::create_dir_all(dir).map_err(|source| ExportError::CreateDir { path: dir.to_path_buf(), source })?;
    let mut written: Vec<PathBuf> = Vec::new();
    for (name, text) in csv_documents(fig) {
        let path = dir.join(name);
        write(&path, text.as_bytes())?;
        written.push(path);
    }
    let md = dir.join(format!("{}.md", fig.id));
    write(&md, fig.markdown.as_bytes())?;
    written.push(md);

    // A table without panels has nothing to draw.
    let mut images: Vec<Figure> = if fig.panels.is_empty() { Vec::new() } else { vec![fig.clone()] };
    images.extend(plot::level_set_figure(fig));
    for image in &images {
        let svg_path = dir.join(format!("{}.svg", image.id));
        let png_path = dir.join(format!("{}.png", image.id));
        // The SVG and its pixels (those of `render_png_bytes`) from one drawing of the figure.
        let (svg, png) = plot::render_svg_and_png(image, &png_path)?;
        write(&svg_path, svg.as_bytes())?;
        written.push(svg_path);
        write(&png_path, &png)?;
        written.push(png_path);
    }

    let json_path = dir.join(format!("{}.json", fig.id));
    let mut names: Vec<String> =
        written.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
    names.push(format!("{}.json", fig.id));
    let json = json_document(fig, &names);
    let text =
        serde_json::to_string_pretty(&json).map_err(|source| ExportError::Json { figure: fig.id.clone(), source })?;
    write(&json_path, text.as_bytes())?;
    written.push(json_path);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_carry_units() {
        let ax =
            |label: &str, unit: &str| Axis { label: label.into(), unit: unit.into(), range: [0.0, 1.0], log: false };
        assert_eq!(column_name(&ax("Frequency", "Hz"), "x"), "freq_hz");
        assert_eq!(column_name(&ax("|Xc/Fe|", "m/N"), "y"), "magnitude_m_per_n");
        assert_eq!(column_name(&ax("Phase", "deg"), "y"), "phase_deg");
        assert_eq!(column_name(&ax("Loss angle", "deg"), "y"), "loss_angle_deg");
        assert_eq!(column_name(&ax("X", "mm p-p"), "y"), "x_pp_mm");
        assert_eq!(column_name(&ax("engine acceleration", "g 0-p"), "y"), "y_accel_g_0p");
        assert_eq!(column_name(&ax("engine acceleration", "m/s² 0-p"), "y"), "y_accel_m_s2_0p");
        assert_eq!(column_name(&ax("engine.pitch acceleration", "rad/s² 0-p"), "y"), "y_accel_rad_s2_0p");
        assert_eq!(column_name(&ax("engine velocity", "mm/s 0-p"), "y"), "y_velocity_mm_s_0p");
        assert_eq!(column_name(&ax("c", "N s/m"), "y"), "y_n_s_per_m");
        assert_eq!(column_name(&ax("ratio", ""), "y"), "y");
    }

    #[test]
    fn fields_are_quoted_when_needed() {
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(field("plain"), "plain");
    }
}
