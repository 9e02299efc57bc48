//! The whole image: background, title and caption, every panel's frame with the layers to
//! draw on it, the legends and the warnings.

use super::error::PlotError;
use super::font::{font, FAMILY, SIZE_CAPTION, SIZE_FOOTER, SIZE_LEGEND, SIZE_TITLE};
use super::layout::{Layout, CAPTION_ROW, FOOTER_ROW, MARGIN};
use super::legend::legend_layer;
use super::lines::Layer;
use super::panel::{frame_panel, series_layer, Mapper};
use super::text::panel_heading;
use crate::figure::{Figure, Series, SeriesRole};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Draws the frame (background, titles, axes) on `root` and returns the layers to draw on top.
pub(super) fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    lay: &Layout,
) -> Result<Vec<Layer>, PlotError> {
    let err = |what: &str, e: String| PlotError::Draw { figure: fig.id.clone(), what: what.to_string(), message: e };
    root.fill(&WHITE).map_err(|e| err("the background", e.to_string()))?;
    let title_style =
        TextStyle::from(FontDesc::new(FontFamily::Name(FAMILY), SIZE_TITLE, FontStyle::Bold)).color(&BLACK);
    root.draw_text(&fig.title, &title_style, (MARGIN as i32, 10)).map_err(|e| err("the title", e.to_string()))?;
    let cap_style = TextStyle::from(font(SIZE_CAPTION)).color(&RGBColor(70, 70, 70));
    for (i, line) in lay.caption_lines.iter().enumerate() {
        root.draw_text(line, &cap_style, (MARGIN as i32, 40 + (i as u32 * CAPTION_ROW) as i32))
            .map_err(|e| err("the caption", e.to_string()))?;
    }

    let mut layers = Vec::new();
    for (panel, cell) in fig.panels.iter().zip(&lay.cells) {
        let what = format!("panel {}", panel.title);
        let area = root.clone().shrink((cell.x, cell.y), (cell.w, cell.h));
        let heading = panel_heading(fig, panel);
        let plot = frame_panel(&area, fig, panel, &heading).map_err(|e| err(&what, e))?;
        if panel.series.iter().all(|s| s.point_count() == 0) {
            let st = TextStyle::from(font(SIZE_LEGEND))
                .color(&RGBColor(120, 120, 120))
                .pos(Pos::new(HPos::Center, VPos::Center));
            let c = (((plot.rect[0] + plot.rect[1]) / 2.0) as i32, ((plot.rect[2] + plot.rect[3]) / 2.0) as i32);
            root.draw_text("no data", &st, c).map_err(|e| err(&what, e.to_string()))?;
        }
        let mapper = Mapper::new(panel, &plot);
        // Bands under everything, lines, isolated branches over them (they often run along
        // another level's curve), markers on top.
        for s in panel.series.iter().filter(|s| s.role == SeriesRole::Band) {
            layers.push(series_layer(panel, s, &mapper));
        }
        let line = |s: &&Series| !s.role.is_markers() && !matches!(s.role, SeriesRole::Isolated | SeriesRole::Band);
        for s in panel.series.iter().filter(line) {
            layers.push(series_layer(panel, s, &mapper));
        }
        for s in panel.series.iter().filter(|s| s.role == SeriesRole::Isolated) {
            layers.push(series_layer(panel, s, &mapper));
        }
        for s in panel.series.iter().filter(|s| s.role.is_markers()) {
            layers.push(series_layer(panel, s, &mapper));
        }
    }
    for (id, rect, entries) in &lay.legends {
        layers.push(legend_layer(id.clone(), rect, entries));
    }
    let foot = TextStyle::from(font(SIZE_FOOTER)).color(&RGBColor(160, 30, 30));
    for (i, line) in lay.footer.iter().enumerate() {
        root.draw_text(line, &foot, (MARGIN as i32, lay.footer_y + i as i32 * FOOTER_ROW as i32))
            .map_err(|e| err("the warnings", e.to_string()))?;
    }
    Ok(layers)
}
