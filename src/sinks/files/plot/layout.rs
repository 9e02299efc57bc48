//! Where everything goes: the panel grid, the title and caption block, the legends (shared
//! under the grid, per row or per panel) and the warnings footer, and the image size.

use super::font::{ensure_font, text_width, SIZE_CAPTION, SIZE_FOOTER};
use super::geometry::Rect;
use super::legend::{flow, legend_entries, LegendEntry, LEGEND_ROW};
use super::text::{display_text, svg_id};
use crate::figure::Figure;

/// Width of one panel cell (px).
pub const PANEL_WIDTH: u32 = 720;

/// Height of one panel cell without its legend (px).
pub const PANEL_HEIGHT: u32 = 500;

/// Spacing (px): the image margin, the title block, a footer line, between panel rows, a caption
/// line; and how many footer and caption lines are shown.
pub(super) const MARGIN: u32 = 16;
const HEADER_HEIGHT: u32 = 64;
pub(super) const FOOTER_ROW: u32 = 22;
const ROW_GAP: u32 = 16;
const MAX_FOOTER_LINES: usize = 4;
const MAX_CAPTION_LINES: usize = 2;
/// Lines one warning may wrap onto (a narrow figure's long warning).
const MAX_WARNING_LINES: usize = 3;
pub(super) const CAPTION_ROW: u32 = 22;

/// Where every part of a figure's image goes.
pub(super) struct Layout {
    pub(super) size: (u32, u32),
    /// Plot cell of each panel (title, axes, plot).
    pub(super) cells: Vec<Rect>,
    /// Legend (SVG id, box, entries) of each panel, or one shared legend.
    pub(super) legends: Vec<(String, Rect, Vec<LegendEntry>)>,
    pub(super) caption_lines: Vec<String>,
    pub(super) footer: Vec<String>,
    pub(super) footer_y: i32,
}

fn grid_cols(n: usize) -> usize {
    match n {
        0 | 1 => 1,
        2 => 2,
        3 => 3,
        4 => 2,
        _ => 3,
    }
}

/// The caption's first sentence (before the panel list or the key), wrapped at words onto at
/// most [`MAX_CAPTION_LINES`] lines of `width`, the last cut with an ellipsis when needed.
pub(super) fn caption_lines(fig: &Figure, width: f64) -> Vec<String> {
    let mut text = fig.caption.trim().to_string();
    for stop in [" Key:", ": (a)", ". (a)", " (a) "] {
        if let Some(i) = text.find(stop) {
            text.truncate(i);
        }
    }
    let text = display_text(text.trim_end_matches(['.', ':', ' ']));
    wrap(&text, SIZE_CAPTION, width, MAX_CAPTION_LINES)
}

/// `text` wrapped at words onto at most `max_lines` lines of `width` at font `size`, the last
/// cut with an ellipsis when needed.
fn wrap(text: &str, size: f64, width: f64, max_lines: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    let words: Vec<&str> = text.split_whitespace().collect();
    for (i, w) in words.iter().enumerate() {
        let trial = if cur.is_empty() { w.to_string() } else { format!("{cur} {w}") };
        if cur.is_empty() || text_width(&trial, size) <= width {
            cur = trial;
            continue;
        }
        if lines.len() + 1 == max_lines {
            // The last line: the rest, cut with an ellipsis.
            cur = fit_text(&format!("{cur} {}", words[i..].join(" ")), size, width);
            break;
        }
        lines.push(std::mem::take(&mut cur));
        cur = w.to_string();
    }
    if !cur.is_empty() {
        lines.push(fit_text(&cur, size, width));
    }
    lines
}

/// Height of the title and caption block.
fn header_height(caption_lines: usize) -> u32 {
    HEADER_HEIGHT + caption_lines.saturating_sub(1) as u32 * CAPTION_ROW
}

fn fit_text(text: &str, size: f64, width: f64) -> String {
    if text_width(text, size) <= width {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    let mut n = chars.len();
    while n > 1 {
        n -= 1;
        let s: String = chars[..n].iter().collect::<String>() + "…";
        if text_width(&s, size) <= width {
            return s;
        }
    }
    "…".into()
}

pub(super) fn layout(fig: &Figure) -> Layout {
    let n = fig.panels.len().max(1);
    let cols = grid_cols(n);
    let rows = n.div_ceil(cols);
    let width = cols as u32 * PANEL_WIDTH + 2 * MARGIN;
    let inner = (width - 2 * MARGIN) as f64;

    let per_panel: Vec<Vec<LegendEntry>> = fig.panels.iter().map(legend_entries).collect();
    let shared = per_panel.len() > 1 && per_panel.iter().all(|e| *e == per_panel[0]);

    let mut cells = Vec::new();
    let mut legends = Vec::new();
    let captions = caption_lines(fig, inner);
    let mut y = header_height(captions.len()) as i32;
    for r in 0..rows {
        let in_row = &per_panel[(r * cols).min(per_panel.len())..((r + 1) * cols).min(per_panel.len())];
        // Panels of a row with the same keys (Fig. 5's magnitude and phase) share one legend.
        let row_shared = !shared && in_row.len() > 1 && in_row.iter().all(|e| *e == in_row[0]);
        let row_width = in_row.len() as u32 * PANEL_WIDTH - 90;
        let mut row_legend_h = 0u32;
        if row_shared {
            row_legend_h = flow(&in_row[0], row_width as f64).1 as u32 * LEGEND_ROW;
        } else if !shared {
            for e in in_row {
                let (_, lr) = flow(e, PANEL_WIDTH as f64 - 90.0);
                row_legend_h = row_legend_h.max(lr as u32 * LEGEND_ROW);
            }
        }
        if row_shared && !in_row[0].is_empty() {
            legends.push((
                format!("legend-row-{}", r + 1),
                Rect { x: (MARGIN + 90) as i32, y: y + PANEL_HEIGHT as i32, w: row_width, h: row_legend_h },
                in_row[0].clone(),
            ));
        }
        for c in 0..cols {
            let i = r * cols + c;
            if i >= fig.panels.len() {
                continue;
            }
            let x = (MARGIN + c as u32 * PANEL_WIDTH) as i32;
            cells.push(Rect { x, y, w: PANEL_WIDTH, h: PANEL_HEIGHT });
            if !shared && !row_shared && !per_panel[i].is_empty() {
                // Under the plot area (which starts after the y-label area).
                legends.push((
                    format!("legend-{}", svg_id(&fig.panels[i].id)),
                    Rect { x: x + 90, y: y + PANEL_HEIGHT as i32, w: PANEL_WIDTH - 90, h: row_legend_h },
                    per_panel[i].clone(),
                ));
            }
        }
        // A gap keeps a row's x-axis title apart from the next row's panel titles.
        y += (PANEL_HEIGHT + row_legend_h + if row_legend_h > 0 { 8 } else { 0 } + ROW_GAP) as i32;
    }
    if fig.panels.is_empty() {
        y += PANEL_HEIGHT as i32;
    }
    if shared && !per_panel[0].is_empty() {
        let (_, lr) = flow(&per_panel[0], inner - 90.0);
        let h = lr as u32 * LEGEND_ROW;
        legends.push((
            "legend".to_string(),
            Rect { x: MARGIN as i32 + 90, y: y + 4, w: inner as u32 - 90, h },
            per_panel[0].clone(),
        ));
        y += h as i32 + 12;
    }
    let mut footer: Vec<String> = fig
        .warnings
        .iter()
        .take(MAX_FOOTER_LINES)
        .flat_map(|w| wrap(&format!("warning: {w}"), SIZE_FOOTER, inner, MAX_WARNING_LINES))
        .collect();
    if fig.warnings.len() > MAX_FOOTER_LINES {
        footer.push(format!("… and {} more warnings (see the figure's .md)", fig.warnings.len() - MAX_FOOTER_LINES));
    }
    let footer_y = y + 4;
    y += footer.len() as i32 * FOOTER_ROW as i32 + MARGIN as i32;
    Layout { size: (width, y as u32), cells, legends, caption_lines: captions, footer, footer_y }
}

/// Pixel size `(width, height)` of the image of a figure.
pub fn image_size(fig: &Figure) -> (u32, u32) {
    let _ = ensure_font();
    layout(fig).size
}
