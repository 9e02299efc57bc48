//! The figure as one SVG document: the frame (background, headings, grid, axes, tick labels)
//! one `<g class="frame">` drawn with crisp edges, every series and legend its own `<g>` group.
//! The rasteriser gets the same document with each run of lines of one stroke merged
//! ([`super::merge`]).

use super::error::PlotError;
use super::font::ensure_font;
use super::frame::draw_frame;
use super::layout::layout;
use super::lines::{draw_ops, Op};
use super::merge::{push_int, write_merged};
use crate::figure::Figure;
use plotters::prelude::*;
use std::fmt::Write;
use std::path::Path;

/// The figure as an SVG document (one image, all panels).
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    render_documents(fig, false).map(|(svg, _)| svg)
}

/// The figure as its SVG document and, when `raster`, the document the rasteriser draws (the
/// same picture, the lines of a layer merged by [`write_merged`]), from one drawing of the frame.
pub(super) fn render_documents(fig: &Figure, raster: bool) -> Result<(String, Option<String>), PlotError> {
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
    let frame = crisp_frame(&doc).map_err(|e| err(e.into()))?;
    let close = frame.rfind("</svg>").ok_or_else(|| err("plotters wrote no closing </svg>".into()))?;
    let document = |merge: bool| -> Result<String, PlotError> {
        let mut groups = String::new();
        for layer in &layers {
            groups.push_str(&format!("<g id=\"{}\" class=\"{}\">\n", layer.id, layer.class));
            draw_layer(&mut groups, &layer.ops, lay.size, merge).map_err(err)?;
            groups.push_str("</g>\n");
        }
        let mut doc = frame.clone();
        doc.insert_str(close, &groups);
        Ok(doc)
    };
    let svg = document(false)?;
    let raster = if raster { Some(document(true)?) } else { None };
    Ok((svg, raster))
}

/// A layer's operations, in their order, appended to `out`: its lines written here, as the
/// `<polyline>` plotters' SVG backend writes for them (the same bytes, without building each
/// point's text and then copying it character by character), or with `merge` each run of lines
/// of one stroke as [`write_merged`] writes it; the other operations drawn by plotters.
fn draw_layer(out: &mut String, ops: &[Op], size: (u32, u32), merge: bool) -> Result<(), String> {
    let mut k = 0;
    while k < ops.len() {
        if let Op::Path { colour, width, .. } = &ops[k] {
            if merge {
                let mut run = Vec::new();
                while let Some(Op::Path { points, colour: c, width: w }) = ops.get(k) {
                    if c != colour || w != width {
                        break;
                    }
                    run.push(points.iter().map(|&p| into_area(p, size)).collect());
                    k += 1;
                }
                write_merged(out, &run, *colour, *width);
                continue;
            }
        }
        if let Op::Path { points, colour, width } = &ops[k] {
            write_polyline(out, points, *colour, *width, size);
            k += 1;
            continue;
        }
        let end = ops[k..].iter().position(|op| matches!(op, Op::Path { .. })).map_or(ops.len(), |j| k + j);
        let mut part = String::new();
        {
            let root = SVGBackend::with_string(&mut part, size).into_drawing_area();
            draw_ops(&root, &ops[k..end])?;
            root.present().map_err(|e| e.to_string())?;
        }
        out.push_str(svg_body(&part));
        k = end;
    }
    Ok(())
}

/// A point moved into a root drawing area of `size` (`0..=w`, `0..=h`), as plotters moves it.
fn into_area((x, y): (i32, i32), (w, h): (u32, u32)) -> (i32, i32) {
    (x.min(w as i32).max(0), y.min(h as i32).max(0))
}

/// An opaque line as plotters writes a `PathElement` of this colour and width on a root drawing
/// area of `size`: its points moved into the area (`0..=w`, `0..=h`), as plotters does.
fn write_polyline(out: &mut String, points: &[(i32, i32)], colour: RGBColor, width: u32, (w, h): (u32, u32)) {
    let RGBColor(r, g, b) = colour;
    let _ = write!(
        out,
        "<polyline fill=\"none\" opacity=\"1\" stroke=\"#{r:02X}{g:02X}{b:02X}\" stroke-width=\"{width}\" points=\""
    );
    for &p in points {
        let (x, y) = into_area(p, (w, h));
        push_int(out, x);
        out.push(',');
        push_int(out, y);
        out.push(' ');
    }
    out.push_str("\"/>\n");
}

/// The frame as one group drawn with crisp edges, its grid lines merged by [`merge_grid_lines`].
/// Every line of the frame is axis-aligned on whole pixels: anti-aliased, a 1 px line centred
/// on a pixel edge is smeared over two pixels at half strength (and cost resvg a hairline pass
/// each, 0.65 G of the 14.2 G instructions of `paper`); crisp, it is one pixel in its colour.
/// Text keeps its anti-aliasing (`shape-rendering` applies to shapes, not to text).
pub(super) fn crisp_frame(doc: &str) -> Result<String, &'static str> {
    let open = doc.find("<svg").ok_or("plotters wrote no <svg>")?;
    let body = doc[open..].find(">\n").map(|j| open + j + 2).ok_or("plotters wrote no <svg> tag")?;
    let close = doc.rfind("</svg>").ok_or("plotters wrote no closing </svg>")?;
    let mut out = String::with_capacity(doc.len());
    out.push_str(&doc[..body]);
    out.push_str("<g class=\"frame\" shape-rendering=\"crispEdges\">\n");
    out.push_str(&merge_grid_lines(&doc[body..close]));
    out.push_str("</g>\n");
    out.push_str(&doc[close..]);
    Ok(out)
}

/// The grid lines of a frame (its `<line>` elements: plotters draws the mesh, and nothing else
/// of the frame, with `draw_line`), each run of consecutive ones as one `<path>` per stroke
/// style, in the order the styles first appear. plotters draws a panel's light lines, then its
/// bold ones, so the order of painting and the pixels stay the same (the test renders both),
/// with one element to parse and fill instead of hundreds.
fn merge_grid_lines(body: &str) -> String {
    let mut out = String::with_capacity(body.len());
    // (the style's attributes, the path data of its lines) of the current run.
    let mut run: Vec<(&str, String)> = Vec::new();
    let flush = |run: &mut Vec<(&str, String)>, out: &mut String| {
        for (style, d) in run.drain(..) {
            let _ = writeln!(out, "<path fill=\"none\"{style} d=\"{d}\"/>");
        }
    };
    for element in body.split_inclusive('\n') {
        let Some((style, [x1, y1, x2, y2])) = grid_line(element) else {
            flush(&mut run, &mut out);
            out.push_str(element);
            continue;
        };
        let k = match run.iter().position(|(s, _)| *s == style) {
            Some(k) => k,
            None => {
                run.push((style, String::new()));
                run.len() - 1
            }
        };
        let _ = write!(run[k].1, "M{x1} {y1}L{x2} {y2}");
    }
    flush(&mut run, &mut out);
    out
}

/// `<line STYLE x1="a" y1="b" x2="c" y2="d"/>` as plotters writes it (on a line of its own,
/// whole-pixel coordinates): STYLE (the attributes before `x1`, with their leading space) and
/// the four coordinates; `None` for any other element, which is then kept as it is.
fn grid_line(element: &str) -> Option<(&str, [i32; 4])> {
    let rest = element.strip_prefix("<line")?.trim_end().strip_suffix("/>")?;
    if !rest.starts_with(' ') {
        return None;
    }
    let at = rest.find(" x1=\"")?;
    let (style, mut coords) = rest.split_at(at);
    let mut v = [0; 4];
    for (k, name) in ["x1", "y1", "x2", "y2"].into_iter().enumerate() {
        coords = coords.strip_prefix(' ')?.strip_prefix(name)?.strip_prefix("=\"")?;
        let end = coords.find('"')?;
        v[k] = coords[..end].parse().ok()?;
        coords = &coords[end + 1..];
    }
    coords.is_empty().then_some((style, v))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_lines_are_read_as_plotters_writes_them() {
        let line =
            "<line opacity=\"1\" stroke=\"#EEEEEE\" stroke-width=\"1\" x1=\"124\" y1=\"505\" x2=\"124\" y2=\"96\"/>\n";
        assert_eq!(
            grid_line(line),
            Some((" opacity=\"1\" stroke=\"#EEEEEE\" stroke-width=\"1\"", [124, 505, 124, 96]))
        );
        assert_eq!(grid_line("<polyline fill=\"none\" points=\"1,2 3,4 \"/>\n"), None);
        assert_eq!(grid_line("<line stroke=\"#000000\" x1=\"1.5\" y1=\"2\" x2=\"3\" y2=\"4\"/>\n"), None);
        assert_eq!(grid_line("<line stroke=\"#000000\" x1=\"1\" y1=\"2\" x2=\"3\"/>\n"), None);
    }

    #[test]
    fn runs_of_grid_lines_become_one_path_per_style_in_order() {
        let l = |c: &str, x: i32| {
            format!("<line opacity=\"1\" stroke=\"{c}\" stroke-width=\"1\" x1=\"{x}\" y1=\"9\" x2=\"{x}\" y2=\"1\"/>\n")
        };
        let body =
            [l("#EEEEEE", 1), l("#EEEEEE", 2), l("#C8C8C8", 3), "<text x=\"0\">\n7\n</text>\n".into(), l("#EEEEEE", 4)]
                .concat();
        let style = |c: &str| format!("<path fill=\"none\" opacity=\"1\" stroke=\"{c}\" stroke-width=\"1\" d=\"");
        let expected = format!(
            "{}M1 9L1 1M2 9L2 1\"/>\n{}M3 9L3 1\"/>\n<text x=\"0\">\n7\n</text>\n{}M4 9L4 1\"/>\n",
            style("#EEEEEE"),
            style("#C8C8C8"),
            style("#EEEEEE")
        );
        assert_eq!(merge_grid_lines(&body), expected);
    }

    #[test]
    fn lines_are_written_as_plotters_writes_them() {
        let ops = vec![
            Op::Path {
                points: vec![(106, 150), (-3, 149), (207, -148), (200, 200), (107, 148)],
                colour: RGBColor(0, 114, 178),
                width: 3,
            },
            Op::Circle { centre: (5, 6), radius: 4, colour: RGBColor(213, 94, 0), width: 2, filled: false },
            Op::Path { points: vec![(1, 2)], colour: RGBColor(255, 255, 255), width: 5 },
            Op::Path { points: vec![], colour: RGBColor(7, 8, 9), width: 1 },
        ];
        let mut part = String::new();
        {
            let root = SVGBackend::with_string(&mut part, (200, 200)).into_drawing_area();
            draw_ops(&root, &ops).unwrap();
            root.present().unwrap();
        }
        let mut ours = String::new();
        draw_layer(&mut ours, &ops, (200, 200), false).unwrap();
        assert_eq!(ours, svg_body(&part));
        assert_eq!(ours.matches("<polyline").count(), 3);
    }

    #[test]
    fn the_frame_is_one_crisp_group_inside_the_svg() {
        let doc = "<svg width=\"4\" height=\"4\">\n<rect x=\"0\"/>\n</svg>\n";
        assert_eq!(
            crisp_frame(doc).unwrap(),
            "<svg width=\"4\" height=\"4\">\n<g class=\"frame\" shape-rendering=\"crispEdges\">\n<rect x=\"0\"/>\n</g>\n</svg>\n"
        );
        assert!(crisp_frame("<rect/>").is_err());
    }
}
