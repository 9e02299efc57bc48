//! The one palette and line-style table of every sink: curve `i` of a panel has the same
//! colour and key in the viewer as in the SVG/PNG (the viewer may only lighten black, which
//! would vanish on its dark background).

use serde::Serialize;

/// The paper's curves in colours that stay apart in print and on screen (Okabe-Ito order).
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [0, 0, 0],
    [140, 86, 75],
];

/// The colour of colour index `i` (cycling).
pub fn colour(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// The paper's line keys, in the order its legends use them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LineStyle {
    Solid,
    Dashed,
    DashDot,
    Dotted,
    LongDash,
    DashDotDot,
    FineDashed,
}

impl LineStyle {
    /// The style of the `i`th curve of a panel (the paper cycles —, - - -, — · —, ·····, — — —).
    pub fn nth(i: usize) -> LineStyle {
        const ORDER: [LineStyle; 7] = [
            LineStyle::Solid,
            LineStyle::Dashed,
            LineStyle::DashDot,
            LineStyle::Dotted,
            LineStyle::LongDash,
            LineStyle::FineDashed,
            LineStyle::DashDotDot,
        ];
        ORDER[i % ORDER.len()]
    }

    /// The paper's key glyph.
    pub fn glyph(self) -> &'static str {
        match self {
            LineStyle::Solid => "—",
            LineStyle::Dashed => "- - -",
            LineStyle::DashDot => "— · —",
            LineStyle::Dotted => "·····",
            LineStyle::LongDash => "— — —",
            LineStyle::FineDashed => "- - - - -",
            LineStyle::DashDotDot => "- · - · - ·",
        }
    }
}

/// The colour at `t` in `[0, 1]` along a parameter (viridis, dark blue to yellow): the family of
/// curves of a study and its colour bar in every sink.
pub fn colour_along(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 6] = [
        [68.0, 1.0, 84.0],
        [65.0, 68.0, 135.0],
        [42.0, 120.0, 142.0],
        [34.0, 168.0, 132.0],
        [122.0, 209.0, 81.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let s = t * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let f = s - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2)]
}
