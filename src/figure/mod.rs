//! A computed figure as plain data, for every sink (Rerun recording, SVG/PNG, CSV/JSON): panels
//! named like the paper's, axes with units and ranges, series with the paper's legend keys and
//! line styles, each series in pieces that run one way in `x` (a branch that folds back is
//! split at its turning points, so nothing zig-zags when plotted against frequency).

use serde::Serialize;

pub mod observer;
pub mod space;
pub mod study;
pub mod style;

pub use observer::{FigureStart, NoRunObserver, RunObserver};
pub use style::{colour, colour_along, LineStyle, PALETTE};

/// What a series is, so that sinks can draw it distinctly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SeriesRole {
    /// Nonlinear response on the branch connected to the sweep's start (continuation).
    Nonlinear,
    /// Nonlinear response on an isolated branch (level set): drawn distinctly.
    Isolated,
    /// The slow-flow unstable segments of a nonlinear curve, drawn over it, lighter and finely
    /// dashed (a rig cannot hold them).
    Unstable,
    /// A stepped-sine record (up or down sweep), drawn over its faint continuation branch.
    Stepped,
    /// A jump of a stepped-sine record at a fold (a vertical arrow).
    Jump,
    /// A continuation branch drawn faint behind stepped-sine records.
    Branch,
    /// An uncertainty band: two pieces, its lower and its upper bound on one frequency grid,
    /// shaded between in the files and logged as two bounding series in the viewer.
    Band,
    /// Linear FRF with parameters frozen at one amplitude.
    Linear,
    /// Ad hoc spectral K(w) model.
    KOmega,
    /// Ad hoc Kelvin-Voigt model.
    KelvinVoigt,
    /// Local maxima (markers, circles as in Figs. 9, 10, 15).
    Maxima,
    /// Backbone (locus of maxima or `dG/dw = 0`).
    Backbone,
    /// Classical backbone (Duffing, asymmetric) for comparison.
    Classical,
    /// Measured or tabulated points (markers).
    Data,
    /// A fitted curve.
    Fit,
}

impl SeriesRole {
    pub fn is_markers(self) -> bool {
        matches!(self, SeriesRole::Maxima | SeriesRole::Data)
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Series {
    /// Entity-safe name, unique in its panel (`x_max_1.5`, `maxima_x_max_1.5`).
    pub name: String,
    /// Legend key as the paper writes it (`X_max = 1.5 mm p-p`).
    pub label: String,
    pub role: SeriesRole,
    pub style: LineStyle,
    /// Colour index within the panel (curves of one level share it with their maxima).
    pub colour: usize,
    /// Pieces of `[x, y]` points, each monotone in `x` for lines.
    pub pieces: Vec<Vec<[f64; 2]>>,
}

impl Series {
    /// The `index`th curve of a panel: the paper's `index`th line style and colour (a level's
    /// curve, its isolated branches and its maxima share them).
    pub fn new(name: String, label: String, role: SeriesRole, index: usize, pieces: Vec<Vec<[f64; 2]>>) -> Series {
        Series { name, label, role, style: LineStyle::nth(index), colour: index, pieces }
    }

    pub fn point_count(&self) -> usize {
        self.pieces.iter().map(|p| p.len()).sum()
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Axis {
    /// Quantity, e.g. `Frequency` or `|Xc/Fe|`.
    pub label: String,
    /// Unit, e.g. `Hz`, `m/N`, `deg`, `mm p-p`.
    pub unit: String,
    pub range: [f64; 2],
    /// Logarithmic scale wanted (magnitudes).
    pub log: bool,
}

impl Axis {
    pub fn title(&self) -> String {
        if self.unit.is_empty() {
            self.label.clone()
        } else {
            format!("{} ({})", self.label, self.unit)
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Panel {
    /// Letter as in the paper (`a`, `b` ...).
    pub id: String,
    /// View name: `Fig. 8(b) Xc/Fe`.
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    /// `x` is a frequency in Hz (time-series views put it on the frequency timeline).
    pub x_is_frequency: bool,
}

/// A `(w, X)` level-set picture: every branch of `G = F` for each force level.
#[derive(Clone, Debug, Serialize)]
pub struct LevelSetPicture {
    pub title: String,
    /// One entry per force level: label and branches of `[freq_hz, x_pp_mm]`, flagged isolated.
    pub levels: Vec<LevelSetLevel>,
    pub freq_range_hz: [f64; 2],
    pub x_range_pp_mm: [f64; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct LevelSetLevel {
    pub label: String,
    pub force_n: f64,
    pub colour: usize,
    pub branches: Vec<(bool, Vec<[f64; 2]>)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Figure {
    /// `fig5`, `table2`, `sec3_7`.
    pub id: String,
    /// `Fig. 5`
    pub title: String,
    pub caption: String,
    pub panels: Vec<Panel>,
    pub level_sets: Vec<LevelSetPicture>,
    /// The figure's numbers as a markdown document (forces, peaks, ad hoc errors).
    pub markdown: String,
    /// The same numbers for scripts.
    pub summary: serde_json::Value,
    pub warnings: Vec<String>,
    /// Every nonlinear curve's check against the second solver (the level set).
    pub checks: Vec<CurveCheck>,
}

/// How one nonlinear curve agrees with the level set at its force.
#[derive(Clone, Debug, Serialize)]
pub struct CurveCheck {
    /// `Fig. 8(a) Xc/Fc X_max = 1.5 mm p-p`
    pub curve: String,
    /// Largest `|G - F| / F` over the curve's points.
    pub max_level_residual: f64,
    /// Largest `|dX| / X` of a level-set vertex against the curve.
    pub max_relative_x_difference: f64,
    pub x_max_continuation_pp_mm: f64,
    pub x_max_level_set_pp_mm: f64,
    pub within_tolerance: bool,
    /// The level set's grid was refined for this curve (`[frequencies, amplitudes]`): the
    /// first grid disagreed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refined_grid: Option<[usize; 2]>,
}

/// Splits a curve into pieces that each run one way in `x` (at every reversal the shared point
/// starts the next piece, so the pieces join).
pub fn monotone_pieces(points: &[[f64; 2]]) -> Vec<Vec<[f64; 2]>> {
    let mut pieces: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    let mut dir = 0.0f64;
    for &p in points {
        if let Some(last) = cur.last() {
            let d = (p[0] - last[0]).signum();
            if p[0] == last[0] {
                cur.push(p);
                continue;
            }
            if dir != 0.0 && d != dir {
                let joint = *last;
                pieces.push(std::mem::take(&mut cur));
                cur.push(joint);
            }
            dir = d;
        }
        cur.push(p);
    }
    if !cur.is_empty() {
        pieces.push(cur);
    }
    pieces
}

/// Splits a curve at the given indices (each index starts a new piece and ends the previous).
pub fn split_at(points: &[[f64; 2]], at: &[usize]) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    let mut start = 0;
    for &i in at {
        if i > start && i < points.len() {
            out.push(points[start..=i].to_vec());
            start = i;
        }
    }
    out.push(points[start..].to_vec());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_run_one_way_and_join() {
        let pts: Vec<[f64; 2]> =
            [0.0, 1.0, 2.0, 1.5, 1.0, 3.0, 4.0].iter().enumerate().map(|(i, &x)| [x, i as f64]).collect();
        let pieces = monotone_pieces(&pts);
        assert_eq!(pieces.len(), 3);
        for p in &pieces {
            let up = p.windows(2).all(|w| w[1][0] >= w[0][0]);
            let down = p.windows(2).all(|w| w[1][0] <= w[0][0]);
            assert!(up || down, "{p:?}");
        }
        assert_eq!(pieces[0].last(), pieces[1].first());
        assert_eq!(pieces.iter().map(|p| p.len()).sum::<usize>(), pts.len() + 2);
    }
}
