//! The figure (or any SVG) as PNG: the SVG rendered by resvg with the bundled font.

use super::error::PlotError;
use super::font::font_options;
use super::layout::image_size;
use super::svg::render_svg;
use crate::figure::Figure;
use std::path::Path;

/// The figure as RGBA pixels (`image_size(fig)` large, row-major, opaque): [`render_svg`]
/// rendered by resvg with the bundled font, so the PNG shows exactly what the SVG does.
pub fn render_rgba(fig: &Figure) -> Result<(Vec<u8>, (u32, u32)), PlotError> {
    let svg = render_svg(fig)?;
    let err = |m: String| PlotError::Draw { figure: fig.id.clone(), what: "the PNG".into(), message: m };
    let tree = resvg::usvg::Tree::from_str(&svg, font_options()).map_err(|e| err(e.to_string()))?;
    let (w, h) = image_size(fig);
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or_else(|| err(format!("bad image size {w}x{h}")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    // Opaque white background: premultiplied and straight alpha agree.
    Ok((pixmap.take(), (w, h)))
}

/// The figure as PNG file contents (`path_for_errors` names the file in errors).
pub fn render_png_bytes(fig: &Figure, path_for_errors: &Path) -> Result<Vec<u8>, PlotError> {
    let (rgba, (w, h)) = render_rgba(fig)?;
    let enc_err =
        |e: png::EncodingError| PlotError::Encode { path: path_for_errors.to_path_buf(), message: e.to_string() };
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(enc_err)?;
        writer.write_image_data(&rgba).map_err(enc_err)?;
        writer.finish().map_err(enc_err)?;
    }
    Ok(out)
}

/// Draws the figure into a PNG file at `path`.
pub fn render_png(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    let bytes = render_png_bytes(fig, path)?;
    std::fs::write(path, bytes).map_err(|source| PlotError::Write { path: path.to_path_buf(), source })
}

/// Any SVG document of the given size as PNG file contents, rendered like the figures (resvg,
/// the bundled font, opaque white); `path_for_errors` names the file in errors.
pub fn svg_to_png_bytes(svg: &str, (w, h): (u32, u32), path_for_errors: &Path) -> Result<Vec<u8>, PlotError> {
    let err = |m: String| PlotError::Encode { path: path_for_errors.to_path_buf(), message: m };
    let tree = resvg::usvg::Tree::from_str(svg, font_options()).map_err(|e| err(e.to_string()))?;
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or_else(|| err(format!("bad image size {w}x{h}")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| err(e.to_string()))?;
        writer.write_image_data(pixmap.data()).map_err(|e| err(e.to_string()))?;
        writer.finish().map_err(|e| err(e.to_string()))?;
    }
    Ok(out)
}
