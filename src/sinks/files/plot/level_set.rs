//! The level-set pictures of a figure as a figure of their own.

use crate::figure::{Axis, Figure, LineStyle, Panel, Series, SeriesRole};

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
