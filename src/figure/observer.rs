//! What a run reports while it works: a [`RunObserver`] gets each figure as it starts, every
//! continuation step as it happens (accepted or rejected), every finished curve, the notes and
//! the finished figure. Sinks (terminal, recording) implement it; the app drives it.

use super::{Figure, Panel, Series};
use crate::solve::continuation::StepRecord;

/// A figure about to be computed.
#[derive(Clone, Debug)]
pub struct FigureStart {
    pub id: String,
    pub title: String,
    pub caption: String,
    pub panel_count: usize,
    /// `(id, title)` of each panel to come.
    pub panels: Vec<(String, String)>,
    /// Where the figure was described (a scenario file).
    pub source: String,
}

/// What a run reports while it works.
pub trait RunObserver {
    fn figure_started(&mut self, _figure: &FigureStart) {}
    /// A continuation step as it happens; `context` says which curve (`Fig. 8(a) X_max = 1.5
    /// mm p-p`).
    fn step(&mut self, _context: &str, _record: &StepRecord) {}
    /// A curve is finished (possibly before its panel is).
    fn series_done(&mut self, _figure_id: &str, _panel: &Panel, _series: &Series) {}
    /// A note for the log (forces found, stops, isolated branches, warnings).
    fn note(&mut self, _figure_id: &str, _text: &str) {}
    fn figure_done(&mut self, _figure: &Figure) {}
    /// Asked between curves and at every continuation step: stop the run (Ctrl-C)?
    fn cancelled(&self) -> bool {
        false
    }
}

/// Watches nothing.
pub struct NoRunObserver;
impl RunObserver for NoRunObserver {}
