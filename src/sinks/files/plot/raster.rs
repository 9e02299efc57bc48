//! The figure (or any SVG) as PNG: the SVG rendered by resvg with the bundled font, encoded with
//! the `png` crate's fast setting (fdeflate, Paeth filter).

use super::error::PlotError;
use super::font::font_options;
use super::layout::image_size;
use super::svg::render_documents;
use crate::figure::Figure;
use std::path::Path;

/// The figure as RGBA pixels (`image_size(fig)` large, row-major, opaque): its SVG rendered by
/// resvg with the bundled font, so the PNG shows exactly what the SVG does (drawn from the SVG
/// with the lines of a layer merged, the same pixels: [`super::merge`]).
pub fn render_rgba(fig: &Figure) -> Result<(Vec<u8>, (u32, u32)), PlotError> {
    let (_, raster) = render_documents(fig, true)?;
    let size = image_size(fig);
    let rgba = rasterise(raster.as_deref().unwrap_or_default(), size).map_err(|m| PlotError::Draw {
        figure: fig.id.clone(),
        what: "the PNG".into(),
        message: m,
    })?;
    Ok((rgba, size))
}

/// The figure's SVG document and its PNG file contents (`png_path` names the file in errors),
/// from one drawing: the pixels of [`render_rgba`].
pub fn render_svg_and_png(fig: &Figure, png_path: &Path) -> Result<(String, Vec<u8>), PlotError> {
    let (svg, raster) = render_documents(fig, true)?;
    let png = svg_to_png_bytes(raster.as_deref().unwrap_or_default(), image_size(fig), png_path)?;
    Ok((svg, png))
}

/// Any SVG document of the given size as RGBA pixels, rendered like the figures (resvg, the
/// bundled font, opaque white).
pub fn svg_to_rgba(svg: &str, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    rasterise(svg, size).map_err(|m| PlotError::Draw { figure: String::new(), what: "an SVG".into(), message: m })
}

/// An SVG document as `w x h` RGBA pixels on opaque white (premultiplied and straight alpha
/// agree there), rendered by resvg with the bundled font.
pub(super) fn rasterise(svg: &str, (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let tree = resvg::usvg::Tree::from_str(svg, font_options()).map_err(|e| e.to_string())?;
    let bad_size = || format!("bad image size {w}x{h}");
    let size = resvg::tiny_skia::IntSize::from_wh(w, h).ok_or_else(bad_size)?;
    // Opaque white is 255 in every byte, premultiplied or not: the pixels allocated white in one
    // pass, where `Pixmap::fill(Color::WHITE)` stores it pixel by pixel (1.7 % of `paper`'s CPU)
    // and `Pixmap::new` zeroes them first (0.6 %).
    let white = vec![u8::MAX; w as usize * h as usize * 4];
    let mut pixmap = resvg::tiny_skia::Pixmap::from_vec(white, size).ok_or_else(bad_size)?;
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
/// the bundled font, opaque white); for a figure, [`render_svg_and_png`] gives its SVG and PNG
/// from one drawing. `path_for_errors` names the file in errors.
pub fn svg_to_png_bytes(svg: &str, size: (u32, u32), path_for_errors: &Path) -> Result<Vec<u8>, PlotError> {
    let err = |m: String| PlotError::Encode { path: path_for_errors.to_path_buf(), message: m };
    let rgba = rasterise(svg, size).map_err(err)?;
    encode_png(&rgba, size).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::super::svg::crisp_frame;
    use super::*;

    /// A frame of light and bold grid lines crossing each other and an axis line, as plotters
    /// writes it (12 x 12 px).
    fn small_frame() -> String {
        let mut doc = String::from(
            "<svg width=\"12\" height=\"12\" viewBox=\"0 0 12 12\" xmlns=\"http://www.w3.org/2000/svg\">\n",
        );
        let line = |c: &str, [x1, y1, x2, y2]: [i32; 4]| {
            format!("<line opacity=\"1\" stroke=\"{c}\" stroke-width=\"1\" x1=\"{x1}\" y1=\"{y1}\" x2=\"{x2}\" y2=\"{y2}\"/>\n")
        };
        for x in [3, 5, 9] {
            doc.push_str(&line("#EEEEEE", [x, 11, x, 1]));
        }
        doc.push_str(&line("#EEEEEE", [1, 4, 11, 4]));
        doc.push_str(&line("#C8C8C8", [7, 11, 7, 1]));
        doc.push_str(&line("#C8C8C8", [1, 8, 11, 8]));
        doc.push_str(
            "<polyline fill=\"none\" opacity=\"1\" stroke=\"#3C3C3C\" stroke-width=\"1\" points=\"1,1 1,11 \"/>\n",
        );
        doc.push_str("</svg>\n");
        doc
    }

    /// Lines of one stroke that cross, nearly touch, turn sharply (miters) or are hairlines, each
    /// its own `<polyline>` and merged by `write_merged`: the same pixels, in fewer elements.
    #[test]
    fn merged_lines_give_the_same_pixels() {
        use super::super::merge::write_merged;
        let mut lines: Vec<Vec<(i32, i32)>> = Vec::new();
        for k in 0..12 {
            // Dashes along a diagonal, 3 px apart: neighbours may share pixels.
            let x = 4 + 7 * k;
            lines.push(vec![(x, 10 + 2 * k), (x + 4, 14 + 2 * k)]);
        }
        // A zigzag with sharp joins, a line crossing it, the same line twice, a dot of one
        // point and one of a repeated point (both draw nothing).
        lines.push(vec![(10, 60), (20, 40), (30, 60), (40, 40), (41, 60)]);
        lines.push(vec![(5, 50), (60, 50)]);
        lines.push(vec![(70, 70), (110, 30)]);
        lines.push(vec![(70, 70), (110, 30)]);
        lines.push(vec![(90, 5)]);
        lines.push(vec![(95, 5), (95, 5)]);
        // Far from everything: the same group as the first lines.
        lines.push(vec![(100, 60), (115, 75), (100, 78)]);
        for width in [3, 2, 1] {
            let head =
                "<svg width=\"120\" height=\"80\" viewBox=\"0 0 120 80\" xmlns=\"http://www.w3.org/2000/svg\">\n";
            let mut one_by_one = String::from(head);
            for l in &lines {
                let points: String = l.iter().map(|(x, y)| format!("{x},{y} ")).collect();
                one_by_one.push_str(&format!(
                    "<polyline fill=\"none\" opacity=\"1\" stroke=\"#0072B2\" stroke-width=\"{width}\" points=\"{points}\"/>\n"
                ));
            }
            one_by_one.push_str("</svg>\n");
            let mut merged = String::from(head);
            write_merged(&mut merged, &lines, plotters::style::RGBColor(0, 0x72, 0xB2), width);
            merged.push_str("</svg>\n");
            let (a, b) = (rasterise(&one_by_one, (120, 80)).unwrap(), rasterise(&merged, (120, 80)).unwrap());
            assert!(a.iter().any(|&v| v != 255), "width {width}: something is drawn");
            assert!(a == b, "width {width}: merging the lines changed pixels");
            let paths = merged.matches("<path").count();
            assert!((2..lines.len() - 4).contains(&paths), "width {width}: {paths} paths\n{merged}");
        }
    }

    #[test]
    fn merged_grid_lines_give_the_same_pixels() {
        let doc = small_frame();
        let merged = crisp_frame(&doc).unwrap();
        assert_eq!(merged.matches("<line").count(), 0);
        assert_eq!(merged.matches("<path").count(), 2);
        // The same crisp frame with its lines kept one by one.
        let one_by_one =
            doc.replacen(">\n", ">\n<g shape-rendering=\"crispEdges\">\n", 1).replace("</svg>", "</g>\n</svg>");
        let a = rasterise(&merged, (12, 12)).unwrap();
        let b = rasterise(&one_by_one, (12, 12)).unwrap();
        assert!(a == b, "merging the grid lines changed pixels");
    }

    #[test]
    fn crisp_grid_lines_are_one_pixel_in_their_colour() {
        let px = rasterise(&crisp_frame(&small_frame()).unwrap(), (12, 12)).unwrap();
        let at = |x: usize, y: usize| px[(y * 12 + x) * 4];
        // Row 10 crosses the vertical lines only (light at 3, 5 and 9, bold at 7, the axis at 1):
        // each is one pixel wide in its full colour, the pixels beside it white.
        let row: Vec<u8> = (0..12).map(|x| at(x, 10)).collect();
        let grey = |x: usize| row[x] != 255;
        assert_eq!((0..12).filter(|&x| grey(x)).count(), 5, "{row:?}");
        for (x, v) in [(3, 0xEE), (5, 0xEE), (9, 0xEE), (7, 0xC8), (1, 0x3C)] {
            let hit = [x - 1, x].into_iter().find(|&c| grey(c)).unwrap_or_else(|| panic!("no line at {x}: {row:?}"));
            assert_eq!(row[hit], v, "line at {x}: {row:?}");
        }
    }
}
