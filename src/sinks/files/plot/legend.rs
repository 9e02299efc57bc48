//! The legend of a panel: its keys (measured points and their model line share one, generic
//! keys for maxima, isolated and unstable branches), flowed into rows and drawn as a layer.

use super::font::{text_width, SIZE_LEGEND};
use super::geometry::Rect;
use super::lines::{line_ops, marker_op, Layer, Op};
use super::style::{palette, KEY_GREY};
use super::text::{display_text, legend_label};
use crate::figure::{LineStyle, Panel, Series, SeriesRole};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A legend row's height, a key's sample line, the gap after a key (px).
pub(super) const LEGEND_ROW: u32 = 28;
const LEGEND_SAMPLE: f64 = 46.0;
const LEGEND_GAP: f64 = 26.0;

/// One legend entry: sample line (style, colour, role), optional circle on it (an open circle
/// for maxima, a filled dot for data points drawn with the line's colour), text.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct LegendEntry {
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

pub(super) fn legend_entries(panel: &Panel) -> Vec<LegendEntry> {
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
pub(super) fn flow(entries: &[LegendEntry], width: f64) -> (Vec<(usize, f64)>, usize) {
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

pub(super) fn legend_layer(id: String, rect: &Rect, entries: &[LegendEntry]) -> Layer {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::Axis;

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
