//! Report figures: a [`Figure`] drawn as one SVG or PNG laid out like the paper's panels, with
//! plotters (its SVG backend, and its bitmap backend for PNG with the bundled DejaVu Sans, so no
//! system font is needed at run time).
//!
//! Layout: the figure title and the caption's first sentence on top; panels in a grid (1, 2 and
//! 3 panels side by side, 4 as 2 x 2, more in rows of 3), each titled like the paper (`(b) Xc/Fe`),
//! axes titled with their units, log axes where [`Axis::log`], ranges from [`Axis::range`]; the
//! legend (the paper's keys) sits below the plots, shared under the grid when every panel has the
//! same keys, otherwise under each panel, so it never hides data. Warnings go in a footer.
//!
//! Drawing: lines get the paper's dash patterns (computed here in pixels, so SVG and PNG look the
//! same), clipped to the plot; maxima are open circles, data points filled circles (measured
//! points and the model line of one colour share one key, the dot on the line); isolated
//! branches are thinner, drawn over the connected curves with open squares along them, and say
//! "isolated" in the legend. Log axes are narrowed to the data (padded to 1, 2 or 5 x 10^k), so
//! no decade stays empty; headings, caption and keys show the ASCII `w` as ω.
//! In the SVG every series is a `<g id="series-{panel}-{name}" class="series role-{role}">` group
//! (every legend a `<g class="legend">`), so scripts and tests can find them.
//!
//! Level-set pictures ([`Figure::level_sets`]) are a separate image: [`level_set_figure`] turns
//! them into a figure `{id}_levelset` with one panel per picture.

use crate::figure::{Axis, Figure, LineStyle, Panel, Series, SeriesRole};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, KeyPointWeight, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The bundled font (DejaVu Sans, Bitstream Vera licence: `assets/fonts/LICENSE-DejaVu.txt`).
static FONT_TTF: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
/// The family name under which the font is registered; SVG viewers read it as a CSS list.
const FAMILY: &str = "DejaVu Sans, sans-serif";

/// Width of one panel cell (px).
pub const PANEL_WIDTH: u32 = 720;
/// Height of one panel cell without its legend (px).
pub const PANEL_HEIGHT: u32 = 500;
const MARGIN: u32 = 16;
const HEADER_HEIGHT: u32 = 64;
const LEGEND_ROW: u32 = 28;
const LEGEND_SAMPLE: f64 = 46.0;
const LEGEND_GAP: f64 = 26.0;
const FOOTER_ROW: u32 = 22;
const ROW_GAP: u32 = 16;
const MAX_FOOTER_LINES: usize = 4;
const MAX_CAPTION_LINES: usize = 2;
const CAPTION_ROW: u32 = 22;

const SIZE_TITLE: f64 = 26.0;
const SIZE_CAPTION: f64 = 17.0;
const SIZE_PANEL_TITLE: f64 = 21.0;
const SIZE_AXIS_TITLE: f64 = 18.0;
const SIZE_TICK: f64 = 16.0;
const SIZE_LEGEND: f64 = 17.0;
const SIZE_FOOTER: f64 = 15.0;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("figure {figure}: cannot draw {what}: {message}")]
    Draw { figure: String, what: String, message: String },
    #[error("the bundled font could not be loaded (assets/fonts/DejaVuSans.ttf is damaged)")]
    Font,
    #[error("cannot write {path}: {source} (check that the directory exists and is writable)")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot encode the PNG for {path}: {message}")]
    Encode { path: PathBuf, message: String },
}

/// Registers the bundled font with plotters once per process.
fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        let a = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT_TTF).is_ok();
        let b = plotters::style::register_font(FAMILY, FontStyle::Bold, FONT_TTF).is_ok();
        a && b
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FAMILY), size, FontStyle::Normal)
}

fn text_width(text: &str, size: f64) -> f64 {
    font(size).box_size(text).map(|(w, _)| w as f64).unwrap_or(text.chars().count() as f64 * size * 0.6)
}

/// Colour index of the generic legend keys ("local maxima", "isolated branch").
const KEY_GREY: usize = usize::MAX;

/// The colour of a series colour index.
pub fn palette(index: usize) -> RGBColor {
    if index == KEY_GREY {
        return RGBColor(60, 60, 60);
    }
    let [r, g, b] = crate::figure::colour(index);
    RGBColor(r, g, b)
}

/// Dash pattern in px (on, off, on, off ...) of a line style; empty for solid.
fn dash_pattern(style: LineStyle) -> &'static [f64] {
    match style {
        LineStyle::Solid => &[],
        LineStyle::Dashed => &[11.0, 6.0],
        LineStyle::DashDot => &[13.0, 5.0, 2.5, 5.0],
        LineStyle::Dotted => &[2.5, 4.5],
        LineStyle::LongDash => &[24.0, 8.0],
        LineStyle::FineDashed => &[5.0, 4.0],
        LineStyle::DashDotDot => &[12.0, 4.0, 2.5, 4.0, 2.5, 4.0],
    }
}

fn line_width(role: SeriesRole) -> u32 {
    match role {
        SeriesRole::Isolated | SeriesRole::Jump => 2,
        SeriesRole::Branch => 1,
        SeriesRole::Nonlinear | SeriesRole::Backbone | SeriesRole::Unstable | SeriesRole::Stepped => 3,
        _ => 2,
    }
}

fn role_name(role: SeriesRole) -> String {
    serde_json::to_value(role).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

/// Legend text of a series: the paper's key, with "isolated" said for isolated branches.
pub fn legend_label(series: &Series) -> String {
    if series.role == SeriesRole::Isolated && !series.label.to_lowercase().contains("isolated") {
        format!("{} (isolated branch)", series.label)
    } else {
        series.label.clone()
    }
}

/// Panel title as the paper prints it under a figure: `Fig. 8(b) Xc/Fe` becomes `(b) Xc/Fe`.
/// Named panels (`Fig. 4, Table 2: ...`) keep their name without the figure number; the first
/// word after the panel letter starts with a capital (`(b′) Loss angle`), symbols stay as given.
pub fn panel_heading(fig: &Figure, panel: &Panel) -> String {
    let t = panel.title.trim();
    if let Some(rest) = t.strip_prefix(fig.title.trim()) {
        let rest = rest.trim_start_matches([',', ':', ';', ' ']).trim();
        if !rest.is_empty() {
            return display_text(&capitalised(rest));
        }
    }
    let t = if t.starts_with('(') || panel.id.is_empty() { t.to_string() } else { format!("({}) {}", panel.id, t) };
    display_text(&capitalised(&t))
}

/// `(b) loss angle of ...` -> `(b) Loss angle of ...`: only a plain lowercase word of three or
/// more letters (not a symbol such as `k_u(X)` or `w`).
fn capitalised(t: &str) -> String {
    let (head, body) = match t.strip_prefix('(').and_then(|r| r.find(") ").map(|i| i + 3)) {
        Some(i) => (&t[..i], &t[i..]),
        None => ("", t),
    };
    let word: String = body.chars().take_while(|c| !c.is_whitespace()).collect();
    let plain = word.chars().count() >= 3 && word.chars().all(|c| c.is_ascii_lowercase());
    if !plain || body.len() == word.len() {
        return t.to_string();
    }
    let mut c = body.chars();
    let first = c.next().map(|f| f.to_ascii_uppercase()).unwrap_or_default();
    format!("{head}{first}{}", c.as_str())
}

/// Text as a reader sees it: the frequency symbol `w` of the ASCII labels (`K(w, X)`,
/// `cos wt`, `G(w, X)`, `dG/dw`) as ω. Data files keep the labels as they are.
pub fn display_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        match word.as_str() {
            "w" => out.push('ω'),
            "wt" => out.push_str("ωt"),
            "dw" => out.push_str("dω"),
            _ => out.push_str(word),
        }
        word.clear();
    };
    for c in text.chars() {
        if c.is_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            flush(&mut word, &mut out);
            out.push(c);
        }
    }
    flush(&mut word, &mut out);
    out
}

// ---------------------------------------------------------------------------------------------
// Layout
// ---------------------------------------------------------------------------------------------

/// One legend entry: sample line (style, colour, role), optional circle on it (an open circle
/// for maxima, a filled dot for data points drawn with the line's colour), text.
#[derive(Clone, Debug, PartialEq)]
struct LegendEntry {
    text: String,
    colour: usize,
    style: Option<LineStyle>,
    role: SeriesRole,
    circle: bool,
    dot: bool,
}

/// `X = 0.3 mm p-p, measured` and `X = 0.3 mm p-p, model` -> (`X = 0.3 mm p-p`, `measured`,
/// `model`) when the two labels differ only after their last comma.
fn split_common(a: &str, b: &str) -> Option<(String, String, String)> {
    let (ha, ta) = a.rsplit_once(", ")?;
    let (hb, tb) = b.rsplit_once(", ")?;
    (ha == hb && !ha.trim().is_empty()).then(|| (ha.to_string(), ta.to_string(), tb.to_string()))
}

fn legend_entries(panel: &Panel) -> Vec<LegendEntry> {
    let mut legend = LegendBuilder {
        panel,
        out: Vec::new(),
        any_maxima: false,
        any_isolated: false,
        any_unstable: false,
        pair_words: None,
        any_paired: false,
    };
    for s in &panel.series {
        if s.role.is_markers() {
            legend.add_markers(s);
        } else if s.role == SeriesRole::Jump
            && panel.series.iter().any(|o| o.role == SeriesRole::Stepped && o.colour == s.colour)
        {
            // The arrows of a stepped record: the caption says what they are.
        } else if s.role == SeriesRole::Unstable
            && panel
                .series
                .iter()
                .any(|o| matches!(o.role, SeriesRole::Nonlinear | SeriesRole::Branch) && o.colour == s.colour)
        {
            // One generic key says "unstable"; the colour says which level.
            legend.any_unstable = true;
        } else if s.role == SeriesRole::Isolated
            && panel
                .series
                .iter()
                .any(|o| o.role != SeriesRole::Isolated && !o.role.is_markers() && o.colour == s.colour)
        {
            // An isolated branch of a drawn level: its colour says which; one key says "isolated".
            legend.any_isolated = true;
        } else {
            legend.add_line(s);
        }
    }
    legend.finish()
}

/// The legend of one panel as it is built: its entries so far and what the generic keys at the
/// end must explain.
struct LegendBuilder<'a> {
    panel: &'a Panel,
    out: Vec<LegendEntry>,
    any_maxima: bool,
    any_isolated: bool,
    any_unstable: bool,
    /// The words that tell data points from their line (`measured`, `model`); empty when the
    /// pairs disagree.
    pair_words: Option<(String, String)>,
    any_paired: bool,
}

impl<'a> LegendBuilder<'a> {
    // Data points and a connected line of one colour (measured spectra and their model) share a
    // key: the line with a filled dot on it; generic keys say which is which.
    fn line_of(&self, colour: usize) -> Option<&'a Series> {
        let panel: &'a Panel = self.panel;
        panel.series.iter().find(|o| !o.role.is_markers() && o.role != SeriesRole::Isolated && o.colour == colour)
    }

    fn data_of(&self, colour: usize) -> Option<&'a Series> {
        let panel: &'a Panel = self.panel;
        panel.series.iter().find(|o| o.role == SeriesRole::Data && o.colour == colour)
    }

    fn add_markers(&mut self, s: &Series) {
        // A maximum of a drawn curve shares its colour: put the circle on that curve's key.
        let on_curve = s.role == SeriesRole::Maxima
            && self.panel.series.iter().any(|o| !o.role.is_markers() && o.colour == s.colour);
        if on_curve {
            self.any_maxima = true;
            return;
        }
        if s.role == SeriesRole::Data && self.line_of(s.colour).is_some() {
            return;
        }
        self.out.push(LegendEntry {
            text: legend_label(s),
            colour: s.colour,
            style: None,
            role: s.role,
            circle: true,
            dot: false,
        });
    }

    fn add_line(&mut self, s: &Series) {
        let panel = self.panel;
        // The circle goes on the first connected (not isolated) line of the maxima's colour.
        let first_of_colour = self.line_of(s.colour).is_some_and(|o| std::ptr::eq(o, s));
        let circle =
            first_of_colour && panel.series.iter().any(|o| o.role == SeriesRole::Maxima && o.colour == s.colour);
        let data = if first_of_colour { self.data_of(s.colour) } else { None };
        let mut text = legend_label(s);
        if let Some(d) = data {
            self.any_paired = true;
            match split_common(&d.label, &s.label) {
                Some((common, data_word, line_word)) if s.role != SeriesRole::Isolated => {
                    text = common;
                    match &self.pair_words {
                        None => self.pair_words = Some((data_word, line_word)),
                        Some(w) if *w != (data_word.clone(), line_word.clone()) => {
                            self.pair_words = Some((String::new(), String::new()))
                        }
                        _ => {}
                    }
                }
                _ => self.pair_words = Some((String::new(), String::new())),
            }
        }
        let e = LegendEntry { text, colour: s.colour, style: Some(s.style), role: s.role, circle, dot: data.is_some() };
        if !self.out.contains(&e) {
            self.out.push(e);
        }
    }

    /// The entries followed by the generic keys they need, with their display text.
    fn finish(self) -> Vec<LegendEntry> {
        let mut out = self.out;
        if self.any_paired {
            let (data_word, line_word) = match self.pair_words {
                Some((d, l)) if !d.is_empty() && !l.is_empty() => (d, l),
                _ => ("data points".to_string(), "line".to_string()),
            };
            out.push(LegendEntry {
                text: data_word,
                colour: KEY_GREY,
                style: None,
                role: SeriesRole::Data,
                circle: true,
                dot: false,
            });
            out.push(LegendEntry {
                text: line_word,
                colour: KEY_GREY,
                style: Some(LineStyle::Solid),
                role: SeriesRole::Fit,
                circle: false,
                dot: false,
            });
        }
        if self.any_isolated {
            out.push(LegendEntry {
                text: "isolated branch (in its level's colour)".into(),
                colour: KEY_GREY,
                style: Some(LineStyle::Solid),
                role: SeriesRole::Isolated,
                circle: false,
                dot: false,
            });
        }
        if self.any_unstable {
            out.push(LegendEntry {
                text: "unstable (slow flow; lighter, fine dashes)".into(),
                colour: KEY_GREY,
                style: Some(LineStyle::FineDashed),
                role: SeriesRole::Unstable,
                circle: false,
                dot: false,
            });
        }
        if self.any_maxima {
            out.push(LegendEntry {
                text: "local maxima".into(),
                colour: KEY_GREY,
                style: None,
                role: SeriesRole::Maxima,
                circle: true,
                dot: false,
            });
        }
        for e in &mut out {
            e.text = display_text(&e.text);
        }
        out
    }
}

fn entry_width(e: &LegendEntry) -> f64 {
    LEGEND_SAMPLE + 8.0 + text_width(&e.text, SIZE_LEGEND) + LEGEND_GAP
}

/// Entries placed in rows of at most `width` px: (row, x offset) for each.
fn flow(entries: &[LegendEntry], width: f64) -> (Vec<(usize, f64)>, usize) {
    let mut pos = Vec::with_capacity(entries.len());
    let (mut row, mut x) = (0usize, 0.0f64);
    for e in entries {
        let w = entry_width(e);
        if x > 0.0 && x + w > width {
            row += 1;
            x = 0.0;
        }
        pos.push((row, x));
        x += w;
    }
    let rows = if entries.is_empty() { 0 } else { row + 1 };
    (pos, rows)
}

#[derive(Clone, Debug)]
struct Rect {
    x: i32,
    y: i32,
    w: u32,
    h: u32,
}

struct Layout {
    size: (u32, u32),
    /// Plot cell of each panel (title, axes, plot).
    cells: Vec<Rect>,
    /// Legend (SVG id, box, entries) of each panel, or one shared legend.
    legends: Vec<(String, Rect, Vec<LegendEntry>)>,
    caption_lines: Vec<String>,
    footer: Vec<String>,
    footer_y: i32,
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
fn caption_lines(fig: &Figure, width: f64) -> Vec<String> {
    let mut text = fig.caption.trim().to_string();
    for stop in [" Key:", ": (a)", ". (a)", " (a) "] {
        if let Some(i) = text.find(stop) {
            text.truncate(i);
        }
    }
    let text = display_text(text.trim_end_matches(['.', ':', ' ']));
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    let words: Vec<&str> = text.split_whitespace().collect();
    for (i, w) in words.iter().enumerate() {
        let trial = if cur.is_empty() { w.to_string() } else { format!("{cur} {w}") };
        if cur.is_empty() || text_width(&trial, SIZE_CAPTION) <= width {
            cur = trial;
            continue;
        }
        if lines.len() + 1 == MAX_CAPTION_LINES {
            // The last line: the rest, cut with an ellipsis.
            cur = fit_text(&format!("{cur} {}", words[i..].join(" ")), SIZE_CAPTION, width);
            break;
        }
        lines.push(std::mem::take(&mut cur));
        cur = w.to_string();
    }
    if !cur.is_empty() {
        lines.push(fit_text(&cur, SIZE_CAPTION, width));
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

fn layout(fig: &Figure) -> Layout {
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
        .map(|w| fit_text(&format!("warning: {w}"), SIZE_FOOTER, inner))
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

// ---------------------------------------------------------------------------------------------
// Drawing primitives kept as data, so one layer can become one SVG group
// ---------------------------------------------------------------------------------------------

enum Op {
    Path { points: Vec<(i32, i32)>, colour: RGBColor, width: u32 },
    Polygon { points: Vec<(i32, i32)>, colour: RGBColor },
    Circle { centre: (i32, i32), radius: u32, colour: RGBColor, width: u32, filled: bool },
    Square { centre: (i32, i32), half: i32, colour: RGBColor },
    Text { text: String, pos: (i32, i32), size: f64, colour: RGBColor, anchor: Pos },
}

struct Layer {
    id: String,
    class: String,
    ops: Vec<Op>,
}

fn draw_ops<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ops: &[Op]) -> Result<(), String> {
    for op in ops {
        let r = match op {
            Op::Path { points, colour, width } => {
                root.draw(&PathElement::new(points.clone(), ShapeStyle::from(colour).stroke_width(*width)))
            }
            Op::Polygon { points, colour } => {
                root.draw(&Polygon::new(points.clone(), ShapeStyle::from(colour).filled()))
            }
            Op::Circle { centre, radius, colour, width, filled } => {
                let mut st = ShapeStyle::from(colour).stroke_width(*width);
                if *filled {
                    st = st.filled();
                }
                root.draw(&Circle::new(*centre, *radius, st))
            }
            Op::Square { centre, half, colour } => {
                // White inside, so the marks stay visible where the branch crosses other curves.
                let (x, y) = *centre;
                let corners = [(x - half, y - half), (x + half, y + half)];
                root.draw(&Rectangle::new(corners, ShapeStyle::from(&WHITE).filled()))
                    .and_then(|_| root.draw(&Rectangle::new(corners, ShapeStyle::from(colour).stroke_width(1))))
            }
            Op::Text { text, pos, size, colour, anchor } => {
                let st = TextStyle::from(font(*size)).color(colour).pos(*anchor);
                root.draw_text(text, &st, *pos)
            }
        };
        r.map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Cuts a pixel polyline into dashes of `pattern` (on, off, ...); solid when empty.
fn dash(points: &[(f64, f64)], pattern: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if pattern.is_empty() || points.len() < 2 {
        return vec![points.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = vec![points[0]];
    let (mut k, mut left, mut on) = (0usize, pattern[0], true);
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut t0 = 0.0;
        while len - t0 > left {
            t0 += left;
            let p = (a.0 + (b.0 - a.0) * t0 / len, a.1 + (b.1 - a.1) * t0 / len);
            if on {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            on = !on;
            k = (k + 1) % pattern.len();
            left = pattern[k];
        }
        left -= len - t0;
        if on {
            cur.push(b);
        }
    }
    if on && cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Points every `spacing` px along a pixel polyline (for the marks on isolated branches).
fn marks_along(points: &[(f64, f64)], spacing: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut next = spacing / 2.0;
    let mut run = 0.0;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        while run + len >= next {
            let t = (next - run) / len.max(1e-12);
            out.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
            next += spacing;
        }
        run += len;
    }
    out
}

/// Clips the segment `a-b` to the rectangle (Liang–Barsky); `None` when outside.
fn clip_segment(a: (f64, f64), b: (f64, f64), r: [f64; 4]) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r[0]), (dx, r[1] - a.0), (-dy, a.1 - r[2]), (dy, r[3] - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    Some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

/// Clips a pixel polyline (gaps as `None`) to the rectangle: the visible runs.
fn clip_polyline(points: &[Option<(f64, f64)>], r: [f64; 4]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let inside = |p: (f64, f64)| p.0 >= r[0] && p.0 <= r[1] && p.1 >= r[2] && p.1 <= r[3];
    if points.len() == 1 {
        if let Some(p) = points[0] {
            if inside(p) {
                out.push(vec![p]);
            }
        }
        return out;
    }
    for w in points.windows(2) {
        match (w[0], w[1]) {
            (Some(a), Some(b)) => match clip_segment(a, b, r) {
                Some((ca, cb)) => {
                    if cur.is_empty() {
                        cur.push(ca);
                    } else if cur.last() != Some(&ca) {
                        out.push(std::mem::take(&mut cur));
                        cur.push(ca);
                    }
                    cur.push(cb);
                    if cb != b {
                        out.push(std::mem::take(&mut cur));
                    }
                }
                None => {
                    if !cur.is_empty() {
                        out.push(std::mem::take(&mut cur));
                    }
                }
            },
            _ => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn to_int(points: &[(f64, f64)]) -> Vec<(i32, i32)> {
    let mut v: Vec<(i32, i32)> = Vec::with_capacity(points.len());
    for p in points {
        let q = (p.0.round() as i32, p.1.round() as i32);
        if v.last() != Some(&q) {
            v.push(q);
        }
    }
    if v.len() == 1 {
        // A dot: keep it visible as a tiny segment.
        v.push((v[0].0 + 1, v[0].1));
    }
    v
}

/// Ops of a line sample (legend) or a whole line in pixels.
fn line_ops(runs: &[Vec<(f64, f64)>], style: LineStyle, role: SeriesRole, colour: RGBColor, out: &mut Vec<Op>) {
    let width = line_width(role);
    // Unstable segments: the curve under them is covered in white, then drawn lighter.
    let colour = if role == SeriesRole::Unstable {
        for run in runs.iter().filter(|r| r.len() >= 2) {
            out.push(Op::Path { points: to_int(run), colour: WHITE, width: width + 2 });
        }
        lighter(colour)
    } else if role == SeriesRole::Branch {
        lighter(lighter(colour))
    } else {
        colour
    };
    for run in runs {
        for d in dash(run, dash_pattern(style)) {
            if d.len() >= 2 {
                out.push(Op::Path { points: to_int(&d), colour, width });
            }
        }
        if role == SeriesRole::Isolated {
            for m in marks_along(run, 26.0) {
                out.push(Op::Square { centre: (m.0.round() as i32, m.1.round() as i32), half: 4, colour });
            }
        }
    }
}

/// An arrowhead at the end of each run (a jump of a stepped-sine record points where it lands).
fn arrow_heads(runs: &[Vec<(f64, f64)>], colour: RGBColor, out: &mut Vec<Op>) {
    for run in runs.iter().filter(|r| r.len() >= 2) {
        let (a, b) = (run[run.len() - 2], run[run.len() - 1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        let wing = |s: f64| (b.0 - 11.0 * ux + s * 5.0 * uy, b.1 - 11.0 * uy - s * 5.0 * ux);
        out.push(Op::Path { points: to_int(&[wing(1.0), b, wing(-1.0)]), colour, width: 2 });
    }
}

/// A colour halfway to white.
fn lighter(c: RGBColor) -> RGBColor {
    let half = |v: u8| ((v as u16 + 255) / 2) as u8;
    RGBColor(half(c.0), half(c.1), half(c.2))
}

fn marker_op(p: (f64, f64), role: SeriesRole, colour: RGBColor) -> Op {
    let centre = (p.0.round() as i32, p.1.round() as i32);
    if role == SeriesRole::Maxima {
        Op::Circle { centre, radius: 6, colour, width: 2, filled: false }
    } else {
        Op::Circle { centre, radius: 4, colour, width: 1, filled: true }
    }
}

// ---------------------------------------------------------------------------------------------
// Tick labels
// ---------------------------------------------------------------------------------------------

fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// A linear-axis tick: shortest form, no trailing zeros, no `-0`.
pub fn tick_label(v: f64) -> String {
    if v == 0.0 || v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return log_tick_label(v);
    }
    let s = format!("{:.6}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A log-axis tick: `10⁻⁶` for a power of ten, `2×10⁻⁶` otherwise.
pub fn log_tick_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let sign = if v < 0.0 { "-" } else { "" };
    let e = v.abs().log10().floor() as i32;
    let m = v.abs() / 10f64.powi(e);
    let m_round = (m * 100.0).round() / 100.0;
    if (m_round - 1.0).abs() < 1e-9 {
        format!("{sign}10{}", superscript(e))
    } else if (m_round - 10.0).abs() < 1e-9 {
        format!("{sign}10{}", superscript(e + 1))
    } else {
        let ms = format!("{m_round:.2}");
        let ms = ms.trim_end_matches('0').trim_end_matches('.');
        format!("{sign}{ms}×10{}", superscript(e))
    }
}

/// Tick positions at multiples of 45° or 90° for a phase axis (degrees).
fn degree_ticks(range: [f64; 2]) -> Option<Vec<f64>> {
    let (lo, hi) = (range[0].min(range[1]), range[0].max(range[1]));
    let span = hi - lo;
    if !(span.is_finite() && span >= 90.0) {
        return None;
    }
    let step = if span <= 360.0 {
        45.0
    } else if span <= 720.0 {
        90.0
    } else {
        180.0
    };
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + 1e-9 {
        out.push(v);
        v += step;
    }
    Some(out)
}

fn is_degrees(axis: &Axis) -> bool {
    let u = axis.unit.trim().to_lowercase();
    u == "deg" || u == "°" || u == "degree" || u == "degrees"
}

/// A usable range: finite, ordered, positive for log axes, not empty.
fn sane_range(axis: &Axis) -> (f64, f64) {
    let (mut lo, mut hi) = (axis.range[0].min(axis.range[1]), axis.range[0].max(axis.range[1]));
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = if axis.log { (1e-9, 1.0) } else { (0.0, 1.0) };
    }
    if axis.log {
        if hi <= 0.0 {
            hi = 1.0;
        }
        if lo <= 0.0 {
            lo = hi * 1e-6;
        }
        if lo == hi {
            (lo, hi) = (lo / 10.0, hi * 10.0);
        }
    } else if lo == hi {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo, hi) = (lo - d, hi + d);
    }
    (lo, hi)
}

/// The largest of 1, 2, 5 x 10^k not above `v` (`up`: the smallest not below).
fn round_125(v: f64, up: bool) -> f64 {
    let e = v.log10().floor();
    let p = 10f64.powf(e);
    let m = v / p;
    let steps = [1.0, 2.0, 5.0, 10.0];
    let k = if up {
        steps.iter().copied().find(|&s| s >= m * (1.0 - 1e-9)).unwrap_or(10.0)
    } else {
        steps.iter().copied().rev().find(|&s| s <= m * (1.0 + 1e-9)).unwrap_or(1.0)
    };
    k * p
}

/// The axes a panel is drawn with. A log axis is narrowed to its data, padded to the next
/// 1, 2 or 5 x 10^k, so that no empty decade is left (the range given stays the outer limit);
/// linear axes keep their range. The flags say whether every value on the axis is a whole
/// number (a polynomial order, a count), which then gets whole-number ticks. Panels of the
/// figure with the same axes as this one (Fig. 6's two amplitudes) are narrowed together, so
/// that they stay comparable.
fn view_axes(fig: &Figure, panel: &Panel) -> (Axis, Axis, bool, bool) {
    let (x0, x1) = sane_range(&panel.x);
    let (y0, y1) = sane_range(&panel.y);
    let inside = |v: f64, lo: f64, hi: f64, log: bool| v.is_finite() && (!log || v > 0.0) && v >= lo && v <= hi;
    let same = |a: &Axis, b: &Axis| a.label == b.label && a.unit == b.unit && a.log == b.log && a.range == b.range;
    let points_of = |p: &Panel| -> Vec<[f64; 2]> {
        p.series
            .iter()
            .flat_map(|s| s.pieces.iter().flatten().copied())
            .filter(|q| inside(q[0], x0, x1, panel.x.log) && inside(q[1], y0, y1, panel.y.log))
            .collect()
    };
    let points: Vec<[f64; 2]> = points_of(panel);
    let shared: Vec<[f64; 2]> = fig
        .panels
        .iter()
        .filter(|p| std::ptr::eq(*p, panel) || (same(&p.x, &panel.x) && same(&p.y, &panel.y)))
        .flat_map(points_of)
        .collect();
    let shared = if shared.is_empty() { points.clone() } else { shared };
    let narrowed = |axis: &Axis, (lo, hi): (f64, f64), k: usize| {
        let mut a = Axis { range: [lo, hi], ..axis.clone() };
        if axis.log && !shared.is_empty() {
            let dmin = shared.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
            let dmax = shared.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
            // A little room so that curves do not run along the frame.
            let (nlo, nhi) = (round_125(dmin * 0.97, false).max(lo), round_125(dmax * 1.03, true).min(hi));
            if nlo < nhi && nlo <= dmin && nhi >= dmax {
                a.range = [nlo, nhi];
            }
        }
        a
    };
    let whole = |k: usize| {
        points.len() >= 2
            && points.iter().all(|p| (p[k] - p[k].round()).abs() < 1e-9 && p[k].abs() < 1e6)
            && points.iter().any(|p| p[k] != points[0][k])
    };
    (narrowed(&panel.x, (x0, x1), 0), narrowed(&panel.y, (y0, y1), 1), whole(0), whole(1))
}

// ---------------------------------------------------------------------------------------------
// Panels
// ---------------------------------------------------------------------------------------------

/// What a panel's frame pass found: where its plot lies in pixels.
struct PlotBox {
    /// Left, right, top, bottom (px): where the axis ranges' ends fall.
    rect: [f64; 4],
}

/// One axis for plotters: linear or log, with the ticks chosen here (nice steps, powers of ten,
/// multiples of 45 degrees for phases).
#[derive(Clone, Debug)]
struct AxisCoord {
    lo: f64,
    hi: f64,
    log: bool,
    ticks: Vec<f64>,
    light: Vec<f64>,
}

impl AxisCoord {
    fn new(axis: &Axis, whole: bool) -> Self {
        let (lo, hi) = sane_range(axis);
        let (ticks, light) = if axis.log {
            log_ticks(lo, hi)
        } else if is_degrees(axis) {
            match degree_ticks([lo, hi]) {
                Some(t) => {
                    let step = if t.len() > 1 { t[1] - t[0] } else { 90.0 };
                    let minor = if step == 45.0 {
                        15.0
                    } else if step == 90.0 {
                        30.0
                    } else {
                        45.0
                    };
                    (t, multiples(lo, hi, minor))
                }
                None => linear_ticks(lo, hi),
            }
        } else {
            let (t, l) = linear_ticks(lo, hi);
            if whole && t.len() > 1 && t[1] - t[0] < 1.0 {
                // Polynomial orders 1 ... 4: no ticks at 1.5.
                (multiples(lo, hi, 1.0), Vec::new())
            } else {
                (t, l)
            }
        };
        AxisCoord { lo, hi, log: axis.log, ticks, light }
    }

    fn u(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }
}

impl Ranged for AxisCoord {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (self.u(*value) - self.u(self.lo)) / (self.u(self.hi) - self.u(self.lo));
        let p = limit.0 as f64 + t * (limit.1 - limit.0) as f64;
        if p.is_finite() {
            p.clamp(-1e7, 1e7).round() as i32
        } else {
            limit.0
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        match hint.weight() {
            KeyPointWeight::Bold => self.ticks.clone(),
            KeyPointWeight::Any => self.light.clone(),
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let tol = step * 1e-9;
    let mut k = (lo / step - 1e-9).ceil();
    let mut out = Vec::new();
    while k * step <= hi + tol {
        let v = k * step;
        // Snap to the step's decimal grid so labels and CSV readers see 0.3, not 0.30000000000000004.
        out.push(if v.abs() < tol { 0.0 } else { v });
        k += 1.0;
    }
    out
}

/// About 8 ticks at 1, 2 or 5 x 10^k, with finer unlabelled grid lines.
fn linear_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let raw = (hi - lo) / 8.0;
    let mag = 10f64.powf(raw.log10().floor());
    let (step, minor) = [(1.0, 0.2), (2.0, 0.5), (2.5, 0.5), (5.0, 1.0), (10.0, 2.0)]
        .iter()
        .map(|&(m, n)| (m * mag, n * mag))
        .find(|&(st, _)| st >= raw * 0.999)
        .unwrap_or((10.0 * mag, 2.0 * mag));
    (multiples(lo, hi, step), multiples(lo, hi, minor))
}

/// Powers of ten (every few when there are many decades) with 2..9 between; 1-2-5 when the
/// range spans little more than a decade.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (e0, e1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let decades = (hi / lo).log10();
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let mut ticks = Vec::new();
    let mut light = Vec::new();
    let every = ((decades / 8.0).ceil() as i32).max(1);
    for e in e0..=e1 {
        let p = 10f64.powi(e);
        for m in 1..10 {
            light.push(m as f64 * p);
        }
        if decades >= 1.5 {
            if e.rem_euclid(every) == 0 {
                ticks.push(p);
            }
        } else {
            ticks.extend([p, 2.0 * p, 5.0 * p]);
        }
    }
    ticks.retain(inside);
    if decades >= 1.5 && ticks.len() < 3 {
        // Only two powers of ten in a range narrowed to the data: label 2 and 5 x 10^k too.
        ticks = (e0..=e1).flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e))).filter(inside).collect();
    }
    light.retain(inside);
    if ticks.len() < 3 {
        // Less than half a decade: plain nice steps read better.
        let (t, _) = linear_ticks(lo, hi);
        ticks = t.into_iter().filter(|v| *v > 0.0).collect();
    }
    (ticks, light)
}

fn frame_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    panel: &Panel,
    heading: &str,
) -> Result<PlotBox, String> {
    let (x_axis, y_axis, x_whole, y_whole) = view_axes(fig, panel);
    let xc = AxisCoord::new(&x_axis, x_whole);
    let yc = AxisCoord::new(&y_axis, y_whole);
    let corners = ([xc.lo, yc.lo], [xc.hi, yc.hi]);
    let x_log = panel.x.log;
    let y_log = panel.y.log;
    let mut chart = ChartBuilder::on(area)
        .margin_top(6)
        .margin_right(22)
        .margin_left(4)
        .x_label_area_size(58)
        .y_label_area_size(86)
        .caption(heading, font(SIZE_PANEL_TITLE))
        .build_cartesian_2d(xc, yc)
        .map_err(|e| e.to_string())?;
    let xf = move |v: &f64| if x_log { log_tick_label(*v) } else { tick_label(*v) };
    let yf = move |v: &f64| if y_log { log_tick_label(*v) } else { tick_label(*v) };
    chart
        .configure_mesh()
        .x_desc(panel.x.title())
        .y_desc(panel.y.title())
        .axis_desc_style(font(SIZE_AXIS_TITLE))
        .label_style(font(SIZE_TICK))
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .bold_line_style(RGBColor(200, 200, 200).stroke_width(1))
        .light_line_style(RGBColor(238, 238, 238).stroke_width(1))
        .axis_style(RGBColor(60, 60, 60).stroke_width(1))
        .draw()
        .map_err(|e| e.to_string())?;
    let (l, b) = chart.backend_coord(&(corners.0[0], corners.0[1]));
    let (r, t) = chart.backend_coord(&(corners.1[0], corners.1[1]));
    Ok(PlotBox { rect: [l as f64, r as f64, t as f64, b as f64] })
}

/// Maps data to pixels like the panel's axes (affine in `x` or `log10 x`).
struct Mapper {
    rect: [f64; 4],
    x: (f64, f64, bool),
    y: (f64, f64, bool),
}

impl Mapper {
    fn new(fig: &Figure, panel: &Panel, plot: &PlotBox) -> Self {
        let (x_axis, y_axis, _, _) = view_axes(fig, panel);
        let (x0, x1) = sane_range(&x_axis);
        let (y0, y1) = sane_range(&y_axis);
        let u = |v: f64, log: bool| if log { v.log10() } else { v };
        Mapper {
            rect: plot.rect,
            x: (u(x0, panel.x.log), u(x1, panel.x.log), panel.x.log),
            y: (u(y0, panel.y.log), u(y1, panel.y.log), panel.y.log),
        }
    }

    fn map(&self, p: [f64; 2]) -> Option<(f64, f64)> {
        let u = |v: f64, log: bool| {
            if log {
                if v > 0.0 {
                    Some(v.log10())
                } else {
                    None
                }
            } else {
                Some(v)
            }
        };
        let ux = u(p[0], self.x.2)?;
        let uy = u(p[1], self.y.2)?;
        if !ux.is_finite() || !uy.is_finite() {
            return None;
        }
        let [l, r, t, b] = self.rect;
        let px = l + (ux - self.x.0) / (self.x.1 - self.x.0) * (r - l);
        let py = b - (uy - self.y.0) / (self.y.1 - self.y.0) * (b - t);
        // Far-away points stay finite for the clipper.
        Some((px.clamp(-1e7, 1e7), py.clamp(-1e7, 1e7)))
    }
}

/// The shaded area between a band's lower and upper piece, in its colour a quarter strong.
fn band_ops(series: &Series, mapper: &Mapper, colour: RGBColor) -> Vec<Op> {
    let (Some(lower), Some(upper)) = (series.pieces.first(), series.pieces.get(1)) else { return Vec::new() };
    let [l, r, t, b] = mapper.rect;
    let clip = |q: (f64, f64)| ((q.0.clamp(l, r)).round() as i32, (q.1.clamp(t, b)).round() as i32);
    let mut points: Vec<(i32, i32)> = lower.iter().filter_map(|&p| mapper.map(p)).map(clip).collect();
    points.extend(upper.iter().rev().filter_map(|&p| mapper.map(p)).map(clip));
    let light = |c: u8| (c as f64 * 0.25 + 255.0 * 0.75).round() as u8;
    let shade = RGBColor(light(colour.0), light(colour.1), light(colour.2));
    if points.len() < 3 {
        return Vec::new();
    }
    vec![Op::Polygon { points, colour: shade }]
}

fn series_layer(panel: &Panel, series: &Series, mapper: &Mapper) -> Layer {
    let colour = palette(series.colour);
    let mut ops = Vec::new();
    if series.role == SeriesRole::Band {
        ops = band_ops(series, mapper, colour);
    } else if series.role.is_markers() {
        let [l, r, t, b] = mapper.rect;
        for piece in &series.pieces {
            for &p in piece {
                if let Some(q) = mapper.map(p) {
                    if q.0 >= l - 0.5 && q.0 <= r + 0.5 && q.1 >= t - 0.5 && q.1 <= b + 0.5 {
                        ops.push(marker_op(q, series.role, colour));
                    }
                }
            }
        }
    } else {
        for piece in &series.pieces {
            let pix: Vec<Option<(f64, f64)>> = piece.iter().map(|&p| mapper.map(p)).collect();
            let runs = clip_polyline(&pix, mapper.rect);
            line_ops(&runs, series.style, series.role, colour, &mut ops);
            if series.role == SeriesRole::Jump {
                arrow_heads(&runs, colour, &mut ops);
            }
        }
    }
    Layer {
        id: format!("series-{}-{}", svg_id(&panel.id), svg_id(&series.name)),
        class: format!("series role-{}", role_name(series.role)),
        ops,
    }
}

fn legend_layer(id: String, rect: &Rect, entries: &[LegendEntry]) -> Layer {
    let (pos, _) = flow(entries, rect.w as f64);
    let mut ops = Vec::new();
    for (e, (row, dx)) in entries.iter().zip(pos) {
        let x = rect.x as f64 + dx;
        let y = rect.y as f64 + row as f64 * LEGEND_ROW as f64 + LEGEND_ROW as f64 / 2.0;
        let colour = palette(e.colour);
        if let Some(style) = e.style {
            line_ops(&[vec![(x, y), (x + LEGEND_SAMPLE, y)]], style, e.role, colour, &mut ops);
        }
        if e.dot {
            ops.push(marker_op((x + LEGEND_SAMPLE / 2.0, y), SeriesRole::Data, colour));
        }
        if e.circle {
            // White inside, so the key reads as a circle on the line, as the paper's.
            let c = ((x + LEGEND_SAMPLE / 2.0).round() as i32, y.round() as i32);
            if e.role != SeriesRole::Data {
                ops.push(Op::Circle { centre: c, radius: 6, colour: WHITE, width: 1, filled: true });
            }
            ops.push(marker_op(
                (x + LEGEND_SAMPLE / 2.0, y),
                if e.style.is_some() { SeriesRole::Maxima } else { e.role },
                colour,
            ));
        }
        ops.push(Op::Text {
            text: e.text.clone(),
            pos: ((x + LEGEND_SAMPLE + 8.0) as i32, y as i32),
            size: SIZE_LEGEND,
            colour: RGBColor(20, 20, 20),
            anchor: Pos::new(HPos::Left, VPos::Center),
        });
    }
    Layer { id, class: "legend".into(), ops }
}

/// An SVG-safe id fragment.
fn svg_id(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' }).collect()
}

/// Draws the frame (background, titles, axes) on `root` and returns the layers to draw on top.
fn draw_frame<DB: DrawingBackend>(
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
        let mapper = Mapper::new(fig, panel, &plot);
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

// ---------------------------------------------------------------------------------------------
// Public API
// ---------------------------------------------------------------------------------------------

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

/// The font database of the PNG renderer: the bundled font only, as every generic family.
fn font_options() -> &'static resvg::usvg::Options<'static> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut opt = resvg::usvg::Options { font_family: "DejaVu Sans".into(), ..Default::default() };
        let db = opt.fontdb_mut();
        db.load_font_data(FONT_TTF.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        db.set_monospace_family("DejaVu Sans");
        opt
    })
}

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

/// The level-set pictures of a figure as a figure of their own (`{id}_levelset`, one panel per
/// picture, frequency in Hz against X in mm p-p): connected branches solid in the level's colour,
/// isolated branches thin and marked, labelled "isolated". `None` when there are none.
pub fn level_set_figure(fig: &Figure) -> Option<Figure> {
    if fig.level_sets.is_empty() {
        return None;
    }
    let letters = "abcdefghijklmnopqrstuvwxyz";
    let panels = fig
        .level_sets
        .iter()
        .enumerate()
        .map(|(i, ls)| {
            let id = letters.chars().nth(i).map(String::from).unwrap_or_else(|| format!("{i}"));
            let mut series = Vec::new();
            for (j, level) in ls.levels.iter().enumerate() {
                // The style follows the colour (the level's place in the figure), as in the
                // response panels, even when a level in between is left out.
                let style = LineStyle::nth(level.colour);
                let connected: Vec<Vec<[f64; 2]>> =
                    level.branches.iter().filter(|(iso, _)| !iso).map(|(_, b)| b.clone()).collect();
                let isolated: Vec<Vec<[f64; 2]>> =
                    level.branches.iter().filter(|(iso, _)| *iso).map(|(_, b)| b.clone()).collect();
                if !connected.is_empty() {
                    series.push(Series {
                        name: format!("level_{j}"),
                        label: level.label.clone(),
                        role: SeriesRole::Nonlinear,
                        style,
                        colour: level.colour,
                        pieces: connected,
                    });
                }
                if !isolated.is_empty() {
                    series.push(Series {
                        name: format!("level_{j}_isolated"),
                        label: format!("{} (isolated branch)", level.label),
                        role: SeriesRole::Isolated,
                        style,
                        colour: level.colour,
                        pieces: isolated,
                    });
                }
            }
            // "Fig. 5(c) Xe/Fe, nonlinear (w, X) level set: every branch of G(w, X) = F": the
            // caption says what a level set is; the heading names the panel it comes from.
            let mut title = ls.title.clone();
            if let Some(i) = title.find(" (w, X) level set") {
                let head = title[..i].trim_end_matches([',', ':', ';', ' ']);
                if !head.is_empty() && head != fig.title.trim() {
                    title = head.to_string();
                }
            }
            Panel {
                id: id.clone(),
                title: if title.starts_with(fig.title.trim()) { title } else { format!("({id}) {title}") },
                x: Axis { label: "Frequency".into(), unit: "Hz".into(), range: ls.freq_range_hz, log: false },
                y: Axis { label: "X".into(), unit: "mm p-p".into(), range: ls.x_range_pp_mm, log: false },
                series,
                x_is_frequency: true,
            }
        })
        .collect();
    Some(Figure {
        id: format!("{}_levelset", fig.id),
        title: fig.title.clone(),
        caption: format!(
            "Level sets G(w, X) = F of {}: every branch for each force level, isolated ones marked",
            fig.title
        ),
        panels,
        level_sets: Vec::new(),
        markdown: String::new(),
        summary: serde_json::Value::Null,
        warnings: Vec::new(),
        checks: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick_label(-180.0), "-180");
        assert_eq!(tick_label(0.5), "0.5");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(log_tick_label(1e-6), "10⁻⁶");
        assert_eq!(log_tick_label(2e-6), "2×10⁻⁶");
        assert_eq!(log_tick_label(1e2), "10²");
        assert_eq!(degree_ticks([-180.0, 0.0]).unwrap(), vec![-180.0, -135.0, -90.0, -45.0, 0.0]);
    }

    #[test]
    fn dashes_cover_the_line_in_pattern() {
        let d = dash(&[(0.0, 0.0), (34.0, 0.0)], &[10.0, 6.0]);
        assert_eq!(d.len(), 3);
        assert_eq!(d[0], vec![(0.0, 0.0), (10.0, 0.0)]);
        assert_eq!(d[1], vec![(16.0, 0.0), (26.0, 0.0)]);
        assert_eq!(d[2], vec![(32.0, 0.0), (34.0, 0.0)]);
    }

    #[test]
    fn clipping_keeps_the_inside() {
        let r = [0.0, 10.0, 0.0, 10.0];
        let runs = clip_polyline(
            &[Some((-5.0, 5.0)), Some((5.0, 5.0)), Some((15.0, 5.0)), None, Some((1.0, 1.0)), Some((2.0, 2.0))],
            r,
        );
        assert_eq!(runs, vec![vec![(0.0, 5.0), (5.0, 5.0), (10.0, 5.0)], vec![(1.0, 1.0), (2.0, 2.0)]]);
    }

    #[test]
    fn panel_headings_drop_the_figure_number() {
        let p = Panel {
            id: "b".into(),
            title: "Fig. 8(b) Xc/Fe".into(),
            x: Axis { label: "f".into(), unit: "Hz".into(), range: [0.0, 1.0], log: false },
            y: Axis { label: "y".into(), unit: "".into(), range: [0.0, 1.0], log: false },
            series: vec![],
            x_is_frequency: true,
        };
        let fig = Figure {
            id: "fig8".into(),
            title: "Fig. 8".into(),
            caption: String::new(),
            panels: vec![],
            level_sets: vec![],
            markdown: String::new(),
            summary: serde_json::Value::Null,
            warnings: vec![],
            checks: Vec::new(),
        };
        assert_eq!(panel_heading(&fig, &p), "(b) Xc/Fe");
        let named = Panel { title: "Fig. 8, Table 2: polynomial coefficients".into(), ..p.clone() };
        assert_eq!(panel_heading(&fig, &named), "Table 2: polynomial coefficients");
        let lower = Panel { title: "Fig. 8(b′) loss angle of K(w, X)".into(), ..p.clone() };
        assert_eq!(panel_heading(&fig, &lower), "(b′) Loss angle of K(ω, X)");
        let symbol = Panel { title: "Fig. 8(a) k_u(X)".into(), ..p };
        assert_eq!(panel_heading(&fig, &symbol), "(a) k_u(X)");
    }

    #[test]
    fn omega_only_where_it_stands_alone() {
        assert_eq!(display_text("f_e = Fe cos wt, G(w, X) = F, dG/dw = 0"), "f_e = Fe cos ωt, G(ω, X) = F, dG/dω = 0");
        assert_eq!(display_text("with the inertia track; wt%"), "with the inertia track; ωt%");
    }

    #[test]
    fn log_ranges_round_to_1_2_5() {
        assert_eq!(round_125(9.1e-8, false), 5e-8);
        assert!((round_125(5.6e-6, true) - 1e-5).abs() < 1e-20);
        assert!((round_125(1.2e-4, true) - 2e-4).abs() < 1e-18);
    }

    #[test]
    fn paired_data_and_line_share_a_key() {
        let ax = Axis { label: "y".into(), unit: "".into(), range: [0.0, 1.0], log: false };
        let s = |name: &str, label: &str, role, colour| Series {
            name: name.into(),
            label: label.into(),
            role,
            style: LineStyle::Solid,
            colour,
            pieces: vec![vec![[0.1, 0.2], [0.5, 0.6]]],
        };
        let panel = Panel {
            id: "a".into(),
            title: "(a) |K|".into(),
            x: ax.clone(),
            y: ax,
            series: vec![
                s("m0", "X = 0.3 mm p-p, measured", SeriesRole::Data, 0),
                s("f0", "X = 0.3 mm p-p, model", SeriesRole::Fit, 0),
                s("m1", "X = 1 mm p-p, measured", SeriesRole::Data, 1),
                s("f1", "X = 1 mm p-p, model", SeriesRole::Fit, 1),
            ],
            x_is_frequency: true,
        };
        let e = legend_entries(&panel);
        let texts: Vec<&str> = e.iter().map(|e| e.text.as_str()).collect();
        assert_eq!(texts, ["X = 0.3 mm p-p", "X = 1 mm p-p", "measured", "model"]);
        assert!(e[0].dot && e[1].dot && !e[2].dot);
    }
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
