//! The figure as one SVG document, every series and legend its own `<g>` group.

use super::error::PlotError;
use super::font::ensure_font;
use super::frame::draw_frame;
use super::layout::layout;
use super::lines::draw_ops;
use crate::figure::Figure;
use plotters::prelude::*;
use std::path::Path;

/// The figure as an SVG document (one image, all panels).
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    ensure_font()?;
    let lay = layout(fig);
    let err = |e: String| PlotError::Draw { figure: fig.id.clone(), what: "the SVG".into(), message: e };
    let mut doc = String::new();
    let layers;
    {
        let root = SVGBackend::with_string(&mut doc, lay.size).into_drawing_area();
        layers = draw_frame(&root, fig, &lay)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let mut groups = String::new();
    for layer in &layers {
        let mut part = String::new();
        {
            let root = SVGBackend::with_string(&mut part, lay.size).into_drawing_area();
            draw_ops(&root, &layer.ops).map_err(err)?;
            root.present().map_err(|e| err(e.to_string()))?;
        }
        groups.push_str(&format!("<g id=\"{}\" class=\"{}\">\n", layer.id, layer.class));
        groups.push_str(svg_body(&part));
        groups.push_str("</g>\n");
    }
    let close = doc.rfind("</svg>").ok_or_else(|| err("plotters wrote no closing </svg>".into()))?;
    doc.insert_str(close, &groups);
    Ok(doc)
}

/// The inside of an `<svg>` document written by plotters (without its opening and closing tag).
fn svg_body(doc: &str) -> &str {
    let start = doc.find("<svg").and_then(|i| doc[i..].find('>').map(|j| i + j + 1)).unwrap_or(0);
    let end = doc.rfind("</svg>").unwrap_or(doc.len());
    doc[start..end].trim_start_matches('\n')
}

/// Writes [`render_svg`] to `path`.
pub fn write_svg(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    let svg = render_svg(fig)?;
    std::fs::write(path, svg).map_err(|source| PlotError::Write { path: path.to_path_buf(), source })
}
