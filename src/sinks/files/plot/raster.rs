//! The figure (or any SVG) as PNG: the SVG rendered by resvg with the bundled font, encoded with
//! the `png` crate's fast setting (fdeflate, Paeth filter).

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
    let size = image_size(fig);
    let rgba = rasterise(&svg, size).map_err(|m| PlotError::Draw {
        figure: fig.id.clone(),
        what: "the PNG".into(),
        message: m,
    })?;
    Ok((rgba, size))
}

/// An SVG document as `w x h` RGBA pixels on opaque white (premultiplied and straight alpha
/// agree there), rendered by resvg with the bundled font.
pub(super) fn rasterise(svg: &str, (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let tree = resvg::usvg::Tree::from_str(svg, font_options()).map_err(|e| e.to_string())?;
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or_else(|| format!("bad image size {w}x{h}"))?;
    // Opaque white is 255 in every byte, premultiplied or not: one memset, where
    // `Pixmap::fill(Color::WHITE)` stores it pixel by pixel (1.7 % of `paper`'s CPU).
    pixmap.data_mut().fill(u8::MAX);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    Ok(pixmap.take())
}

/// RGBA pixels as PNG file contents: fdeflate (`Compression::Fast`) with the Paeth filter on
/// every row, lossless like every PNG setting (the decoded pixels are those of any other
/// encoding). On the paper's 23 images, the `Fast` default (each row's filter chosen by trying
/// all five) took 165 ms for 4.48 MB, Paeth 111 ms for 4.67 MB, `Up` (`Fastest`) 99 ms for
/// 10.3 MB.
fn encode_png(rgba: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        enc.set_filter(png::Filter::Paeth);
        let mut writer = enc.write_header()?;
        writer.write_image_data(rgba)?;
        writer.finish()?;
    }
    Ok(out)
}

/// The figure as PNG file contents (`path_for_errors` names the file in errors).
pub fn render_png_bytes(fig: &Figure, path_for_errors: &Path) -> Result<Vec<u8>, PlotError> {
    let (rgba, size) = render_rgba(fig)?;
    encode_png(&rgba, size)
        .map_err(|e| PlotError::Encode { path: path_for_errors.to_path_buf(), message: e.to_string() })
}

/// Draws the figure into a PNG file at `path`.
pub fn render_png(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    let bytes = render_png_bytes(fig, path)?;
    std::fs::write(path, bytes).map_err(|source| PlotError::Write { path: path.to_path_buf(), source })
}

/// Any SVG document of the given size as PNG file contents, rendered like the figures (resvg,
/// the bundled font, opaque white): for a figure, `svg_to_png_bytes(&render_svg(fig)?,
/// image_size(fig), ..)` is [`render_png_bytes`] without drawing the SVG a second time;
/// `path_for_errors` names the file in errors.
pub fn svg_to_png_bytes(svg: &str, size: (u32, u32), path_for_errors: &Path) -> Result<Vec<u8>, PlotError> {
    let err = |m: String| PlotError::Encode { path: path_for_errors.to_path_buf(), message: m };
    let rgba = rasterise(svg, size).map_err(err)?;
    encode_png(&rgba, size).map_err(|e| err(e.to_string()))
}
